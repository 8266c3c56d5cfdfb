//! Measurement spheres: porosity, average stress and strain rate inside a fixed sphere.
//!
//! - porosity: 1 - (solid volume inside) / (sphere volume), with the exact lens volume of every
//!   grain that the sphere cuts (a polyhedron counts as the sphere of its volume at its centroid);
//! - stress (compression positive, Pa): sigma = (1/V) sum over grain-grain contacts whose contact
//!   point lies inside, of f (x) l, with f the force on grain j and l = x_j - x_i the branch
//!   vector (Love-Weber);
//! - strain rate (1/s): the symmetric part of the velocity gradient fitted by least squares to
//!   the velocities of the grains whose centre lies inside.

use crate::contact::rolling::Rolling;
use crate::math::{sphere_overlap_volume, V3};
use crate::shape::Shape;
use crate::system::System;
use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ProbeSample {
    pub porosity: f64,
    /// Stress tensor (xx, yy, zz, xy, yz, xz), Pa, compression positive.
    pub stress: [f64; 6],
    /// Strain-rate tensor (xx, yy, zz, xy, yz, xz), 1/s.
    pub strain_rate: [f64; 6],
    pub grains: usize,
}

fn sym6(m: &Matrix3<f64>) -> [f64; 6] {
    [
        m[(0, 0)],
        m[(1, 1)],
        m[(2, 2)],
        0.5 * (m[(0, 1)] + m[(1, 0)]),
        0.5 * (m[(1, 2)] + m[(2, 1)]),
        0.5 * (m[(0, 2)] + m[(2, 0)]),
    ]
}

/// Sample every measurement sphere (centres `centres`, common radius `radius`), from inside a
/// step that records its contacts ([`crate::system::Record::contacts`]): the contact points
/// are those the pair pass computed the forces at.
pub fn sample<S: Shape, R: Rolling>(
    sys: &System<S, R>,
    centres: &[V3],
    radius: f64,
) -> Vec<ProbeSample> {
    let g = sys.grains();
    let vol = 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
    let mut out = Vec::with_capacity(centres.len());
    for c in centres {
        let mut solid = 0.0;
        let mut count = 0usize;
        let (mut xm, mut vm) = (V3::zeros(), V3::zeros());
        for i in 0..g.len() {
            let d = (g.x[i] - c).norm();
            solid += sphere_overlap_volume(radius, sys.shape().volume_radius(g, i), d);
            if d < radius {
                count += 1;
                xm += g.x[i];
                vm += g.v[i];
            }
        }
        let mut rate = Matrix3::zeros();
        if count >= 4 {
            xm /= count as f64;
            vm /= count as f64;
            let (mut a, mut b) = (Matrix3::zeros(), Matrix3::zeros());
            for i in 0..g.len() {
                if (g.x[i] - c).norm() < radius {
                    let dx = g.x[i] - xm;
                    a += dx * dx.transpose();
                    b += (g.v[i] - vm) * dx.transpose();
                }
            }
            if let Some(inv) = a.try_inverse() {
                rate = b * inv;
            }
        }
        let mut s = Matrix3::zeros();
        let contacts = sys.contacts().expect("a probe step records its contacts");
        for (i, j, o, contact) in contacts {
            if (contact.point - c).norm_squared() < radius * radius {
                s += o.f * (g.x[j] - g.x[i]).transpose();
            }
        }
        s /= vol;
        out.push(ProbeSample {
            porosity: 1.0 - solid / vol,
            stress: sym6(&s),
            strain_rate: sym6(&rate),
            grains: count,
        });
    }
    out
}
