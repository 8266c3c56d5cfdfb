//! Arithmetic written once for one number and for four lanes of numbers, so that the kept
//! edge-edge pairs of a polyhedron contact are evaluated four at a time ([`super::sphero`])
//! by the very formulas the search evaluates one at a time, and the step's world vertices
//! four at a time by the formula a query outside a step uses ([`super`]'s `world_point`).
//!
//! Why: a kept edge-edge pair is a chain of about sixteen divisions and three square roots
//! that depend on one another (the edges' directions, the nearest points, the normal), so one
//! pair at a time waits on their latency, and an AVX division or square root takes four lanes
//! through the divider about as fast as a scalar one takes one. Four independent pairs fill
//! the lanes (reports/performance.md, "eleventh sitting", for what it bought and what did
//! not pay: the vertex-face pairs, the search, the spheres).
//!
//! Bits: every operation of [`F4`] is the IEEE operation of each lane (add, subtract, multiply,
//! divide, square root, compare-and-select), so a lane gives bit for bit what the same formula
//! gives on one f64. The formulas are generic over [`Real`] and take their operands in the
//! order nalgebra does (`dot`: (x x' + y y') + z z'; `cross`: y z' - z y', ...; a vector
//! divided by a number: each component divided), so the scalar code that uses nalgebra and
//! these agree. Rust never fuses a * b + c, and no FMA is enabled, so no lane rounds once where
//! the scalar code rounds twice.

use crate::math::V3;
use std::ops::{Add, Div, Mul, Neg, Sub};

#[cfg(target_arch = "x86_64")]
mod avx;
#[cfg(target_arch = "x86_64")]
pub use avx::{F4, LANES};

/// A number or four lanes of numbers, with per-lane selects in place of branches.
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    fn splat(v: f64) -> Self;
    fn sqrt(self) -> Self;
    /// `then` in the lanes where `self < bound`, `otherwise` in the others (a NaN lane takes
    /// `otherwise`, as `if self < bound` does).
    fn if_lt(self, bound: Self, then: Self, otherwise: Self) -> Self;
    /// `then` in the lanes where `self > bound`, `otherwise` in the others.
    fn if_gt(self, bound: Self, then: Self, otherwise: Self) -> Self;

    /// `f64::clamp(self, 0, 1)` lane by lane: below 0 is 0, above 1 is 1, anything else
    /// (a NaN, a -0) as it is.
    #[inline(always)]
    fn clamp_unit(self) -> Self {
        let (zero, one) = (Self::splat(0.0), Self::splat(1.0));
        let x = self.if_lt(zero, zero, self);
        x.if_gt(one, one, x)
    }
}

impl Real for f64 {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn if_lt(self, bound: Self, then: Self, otherwise: Self) -> Self {
        if self < bound {
            then
        } else {
            otherwise
        }
    }
    #[inline(always)]
    fn if_gt(self, bound: Self, then: Self, otherwise: Self) -> Self {
        if self > bound {
            then
        } else {
            otherwise
        }
    }
}

/// A 3-vector of numbers or of lanes (one vector a lane), with nalgebra's order of operations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct P3<T> {
    pub x: T,
    pub y: T,
    pub z: T,
}

impl<T: Real> P3<T> {
    #[inline(always)]
    pub fn dot(&self, o: &P3<T>) -> T {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    #[inline(always)]
    pub fn norm_squared(&self) -> T {
        self.dot(self)
    }

    #[inline(always)]
    pub fn cross(&self, o: &P3<T>) -> P3<T> {
        P3 {
            x: self.y * o.z - self.z * o.y,
            y: self.z * o.x - self.x * o.z,
            z: self.x * o.y - self.y * o.x,
        }
    }

    /// This vector turned by the unit quaternion (w, u) (`u` its vector part): q v q^-1 =
    /// v + w t + u x t with t = 2 u x v, in nalgebra's order for `UnitQuaternion * Vector3`,
    /// (t w + u x t) + v with t = (u x v) 2.
    #[inline(always)]
    pub fn turned(&self, u: &P3<T>, w: T) -> P3<T> {
        let t = u.cross(self) * T::splat(2.0);
        (t * w + u.cross(&t)) + *self
    }

    /// This vector over its length (nalgebra's `normalize`: each component divided).
    #[inline(always)]
    pub fn normalize(&self) -> P3<T> {
        *self / self.norm_squared().sqrt()
    }
}

impl<T: Real> Add for P3<T> {
    type Output = P3<T>;
    #[inline(always)]
    fn add(self, o: P3<T>) -> P3<T> {
        P3 {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }
}

impl<T: Real> Sub for P3<T> {
    type Output = P3<T>;
    #[inline(always)]
    fn sub(self, o: P3<T>) -> P3<T> {
        P3 {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }
}

impl<T: Real> Mul<T> for P3<T> {
    type Output = P3<T>;
    #[inline(always)]
    fn mul(self, s: T) -> P3<T> {
        P3 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }
}

impl<T: Real> Div<T> for P3<T> {
    type Output = P3<T>;
    #[inline(always)]
    fn div(self, s: T) -> P3<T> {
        P3 {
            x: self.x / s,
            y: self.y / s,
            z: self.z / s,
        }
    }
}

impl From<&V3> for P3<f64> {
    #[inline(always)]
    fn from(v: &V3) -> Self {
        P3 {
            x: v.x,
            y: v.y,
            z: v.z,
        }
    }
}

impl From<P3<f64>> for V3 {
    #[inline(always)]
    fn from(p: P3<f64>) -> Self {
        V3::new(p.x, p.y, p.z)
    }
}
