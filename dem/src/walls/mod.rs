//! Analytic walls: every wall is a signed distance function of the grain centre.
//!
//! `surface(c)` returns the distance `d` from the wall surface to the point `c` (positive on the
//! side where grains live) and the unit normal `n` pointing from the wall into that side. A grain
//! of radius r touches the wall when d < r, with overlap delta = r - d; the wall is body A of the
//! contact law and the grain body B. Walls move only along the axis (z), as a group: the piston
//! (rod and bodies) or one end plate.

pub mod cylinder;
pub mod piston;
pub mod plate;

use crate::contact::ContactParams;
use crate::math::V3;
use serde::Serialize;

/// Which moving group a wall belongs to; the damper protocol sets each group's position.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Group {
    Fixed,
    Piston,
    PlateBottom,
    PlateTop,
}

/// Contact class for the dissipation split of the ledger.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum ContactClass {
    GrainGrain = 0,
    GrainPiston = 1,
    GrainHousing = 2,
}

pub const N_CLASSES: usize = 3;

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum WallShape {
    /// Inside of the housing cylinder (grains live inside).
    Housing(cylinder::Housing),
    /// Outside of the piston rod (grains live outside).
    Rod(cylinder::Rod),
    /// End plate (infinite plane; the rod fills its hole).
    Plate(plate::Plate),
    /// Sphere fixed on the rod.
    Sphere(piston::SphereBody),
    /// Axis-aligned cube fixed on the rod.
    Cube(piston::CubeBody),
}

#[derive(Clone, Debug, Serialize)]
pub struct Wall {
    pub name: String,
    pub shape: WallShape,
    pub group: Group,
    pub class: ContactClass,
    pub params: ContactParams,
    /// Current axial position of the wall's group (m); shapes are defined relative to it.
    pub z: f64,
    /// Axial velocity over the last step (m/s): enters the relative velocity at contacts.
    pub vz: f64,
}

impl Wall {
    /// Signed distance from the wall surface to `c` and the normal into the grain side.
    #[inline]
    pub fn surface(&self, c: &V3) -> (f64, V3) {
        let local = V3::new(c.x, c.y, c.z - self.z);
        match &self.shape {
            WallShape::Housing(h) => h.surface(&local),
            WallShape::Rod(r) => r.surface(&local),
            WallShape::Plate(p) => p.surface(&local),
            WallShape::Sphere(s) => s.surface(&local),
            WallShape::Cube(b) => b.surface(&local),
        }
    }

    /// Effective rolling radius of a grain of radius r against this wall.
    pub fn rolling_radius(&self, r: f64) -> f64 {
        match &self.shape {
            WallShape::Sphere(s) => r * s.radius / (r + s.radius),
            _ => r,
        }
    }

    /// Velocity of the wall material (rigid axial translation).
    #[inline]
    pub fn velocity(&self) -> V3 {
        V3::new(0.0, 0.0, self.vz)
    }

    /// Solid volume this wall takes out of the space between rod, housing and plates
    /// (piston bodies only; the rod's part of a body is not counted twice).
    pub fn body_volume_outside_rod(&self, rod_radius: f64) -> f64 {
        match &self.shape {
            WallShape::Sphere(s) => s.volume_outside_rod(rod_radius),
            WallShape::Cube(b) => b.volume_outside_rod(rod_radius),
            _ => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::ContactParams;

    fn wall(shape: WallShape) -> Wall {
        Wall {
            name: "w".into(),
            shape,
            group: Group::Fixed,
            class: ContactClass::GrainHousing,
            params: ContactParams {
                kn: 1e8,
                ks: 1e8,
                friction: 0.15,
                damping_ratio: 0.1,
                rolling_friction: 0.0,
            },
            z: 0.0,
            vz: 0.0,
        }
    }

    /// Each wall's normal is the gradient of its distance (checked by central differences).
    #[test]
    fn normals_are_distance_gradients() {
        let shapes = [
            WallShape::Housing(cylinder::Housing { radius: 0.1 }),
            WallShape::Rod(cylinder::Rod { radius: 0.02 }),
            WallShape::Plate(plate::Plate { up: true }),
            WallShape::Plate(plate::Plate { up: false }),
            WallShape::Sphere(piston::SphereBody {
                radius: 0.03,
                offset: 0.01,
            }),
            WallShape::Cube(piston::CubeBody {
                half: 0.03,
                offset: -0.02,
            }),
        ];
        let points = [
            V3::new(0.05, 0.02, 0.04),
            V3::new(-0.03, 0.045, -0.07),
            V3::new(0.02, -0.05, 0.01),
        ];
        for s in shapes {
            let w = wall(s);
            for p in &points {
                let (d, n) = w.surface(p);
                let h = 1e-7;
                let mut g = V3::zeros();
                for k in 0..3 {
                    let mut a = *p;
                    let mut b = *p;
                    a[k] += h;
                    b[k] -= h;
                    g[k] = (w.surface(&a).0 - w.surface(&b).0) / (2.0 * h);
                }
                assert!(
                    (g - n).norm() < 1e-5,
                    "{s:?} at {p:?}: grad {g:?} n {n:?} d {d}"
                );
                assert!((n.norm() - 1.0).abs() < 1e-12);
            }
        }
    }
}
