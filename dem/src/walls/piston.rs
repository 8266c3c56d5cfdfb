//! Piston bodies fixed on the rod: spheres and axis-aligned cubes, each at an axial offset from
//! the rod centre. The rod passes through them, so the volume they take from the sand is their
//! volume outside the rod.

use crate::math::V3;
use serde::Serialize;
use std::f64::consts::PI;

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SphereBody {
    pub radius: f64,
    /// Axial offset of the centre from the rod centre (m).
    pub offset: f64,
}

impl SphereBody {
    #[inline]
    pub fn surface(&self, c: &V3) -> (f64, V3) {
        let d = V3::new(c.x, c.y, c.z - self.offset);
        let len = d.norm();
        let n = if len > 0.0 { d / len } else { V3::x() };
        (len - self.radius, n)
    }

    /// Sphere volume outside a coaxial cylinder of radius a: (4 pi / 3) (R^2 - a^2)^(3/2).
    pub fn volume_outside_rod(&self, a: f64) -> f64 {
        let h2 = (self.radius * self.radius - a * a).max(0.0);
        4.0 / 3.0 * PI * h2.powf(1.5)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CubeBody {
    /// Half the edge (m).
    pub half: f64,
    pub offset: f64,
}

impl CubeBody {
    /// Exact distance to an axis-aligned box: outside, to the nearest point of the box; inside,
    /// to the nearest face (negative), with that face's normal.
    #[inline]
    pub fn surface(&self, c: &V3) -> (f64, V3) {
        let p = V3::new(c.x, c.y, c.z - self.offset);
        let q = V3::new(
            p.x.abs() - self.half,
            p.y.abs() - self.half,
            p.z.abs() - self.half,
        );
        let outside = V3::new(q.x.max(0.0), q.y.max(0.0), q.z.max(0.0));
        let out_len = outside.norm();
        if out_len > 0.0 {
            let n = V3::new(
                outside.x * p.x.signum(),
                outside.y * p.y.signum(),
                outside.z * p.z.signum(),
            ) / out_len;
            (out_len, n)
        } else {
            // inside: nearest face
            let k = if q.x >= q.y && q.x >= q.z {
                0
            } else if q.y >= q.z {
                1
            } else {
                2
            };
            let mut n = V3::zeros();
            n[k] = if p[k] >= 0.0 { 1.0 } else { -1.0 };
            (q[k], n)
        }
    }

    /// Cube volume minus the rod segment through it (the rod is inside the cube's cross-section).
    pub fn volume_outside_rod(&self, a: f64) -> f64 {
        let e = 2.0 * self.half;
        e * e * e - PI * a * a * e
    }
}
