//! End plates: planes normal to the axis. The rod passes through their holes and fills them, so a
//! grain can never reach the hole and the plate acts as a full plane.

use crate::math::V3;
use serde::Serialize;

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Plate {
    /// True for the bottom plate (grains above it, normal +z), false for the top plate.
    pub up: bool,
}

impl Plate {
    #[inline]
    pub fn surface(&self, c: &V3) -> (f64, V3) {
        if self.up {
            (c.z, V3::z())
        } else {
            (-c.z, -V3::z())
        }
    }
}
