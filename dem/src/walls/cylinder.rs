//! The housing (inside of a cylinder) and the piston rod (outside of a cylinder), both on the z axis.

use crate::math::V3;
use serde::Serialize;

/// Radial unit vector of `c`; on the axis itself any radial direction will do.
#[inline]
fn radial(c: &V3) -> (f64, V3) {
    let rho = (c.x * c.x + c.y * c.y).sqrt();
    if rho > 0.0 {
        (rho, V3::new(c.x / rho, c.y / rho, 0.0))
    } else {
        (0.0, V3::x())
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Housing {
    /// Inner radius D/2 (m).
    pub radius: f64,
}

impl Housing {
    #[inline]
    pub fn surface(&self, c: &V3) -> (f64, V3) {
        let (rho, e) = radial(c);
        (self.radius - rho, -e)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Rod {
    /// Rod radius (m).
    pub radius: f64,
}

impl Rod {
    #[inline]
    pub fn surface(&self, c: &V3) -> (f64, V3) {
        let (rho, e) = radial(c);
        (rho - self.radius, e)
    }
}
