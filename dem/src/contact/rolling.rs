//! Optional rolling resistance for spheres: an elastic-plastic rolling spring (the "type C"
//! model of Ai, Chen, Rotter and Ooi, Powder Technology 206, 2011, without its viscous part).
//!
//! Spheres roll far more freely than angular sand grains; a resisting moment M_r with stiffness
//! k_r = k_s R_eff^2, capped at mu_r R_eff F_n, stands in for the interlocking of real shapes.
//! The engine is generic over [`Rolling`]: a scene without rolling resistance is compiled with
//! [`NoRolling`], a zero-sized history, so it pays neither memory nor flops for it.

use super::linear::rotate_into_plane;
use crate::math::V3;

/// Per-contact rolling history and its update.
pub trait Rolling: Copy + Default + Send + Sync + 'static {
    const ENABLED: bool;
    /// The same history seen from the other body (contact re-ordered at a neighbour rebuild).
    fn flipped(self) -> Self;
    /// Update the rolling spring and return the moment on B, the slip work and the stored energy.
    /// `dtheta`: relative rotation of B against A over the step; `k_r`, `m_max`: rolling stiffness
    /// and moment cap.
    fn update(&mut self, n: &V3, dtheta: &V3, k_r: f64, m_max: f64) -> (V3, f64, f64);
    /// Energy released when the contact opens.
    fn release(&self, k_r: f64) -> f64;
    /// The history as a vector, and back (checkpoints).
    fn to_v3(&self) -> V3;
    fn from_v3(v: V3) -> Self;
}

/// No rolling resistance: zero-sized, every method compiles away.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NoRolling;

impl Rolling for NoRolling {
    const ENABLED: bool = false;
    #[inline(always)]
    fn flipped(self) -> Self {
        self
    }
    #[inline(always)]
    fn update(&mut self, _: &V3, _: &V3, _: f64, _: f64) -> (V3, f64, f64) {
        (V3::zeros(), 0.0, 0.0)
    }
    #[inline(always)]
    fn release(&self, _: f64) -> f64 {
        0.0
    }
    fn to_v3(&self) -> V3 {
        V3::zeros()
    }
    fn from_v3(_: V3) -> Self {
        NoRolling
    }
}

/// Elastic-plastic rolling spring: the stored moment on B.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RollingSpring(pub V3);

impl Rolling for RollingSpring {
    const ENABLED: bool = true;
    fn flipped(self) -> Self {
        RollingSpring(-self.0)
    }
    #[inline]
    fn update(&mut self, n: &V3, dtheta: &V3, k_r: f64, m_max: f64) -> (V3, f64, f64) {
        rotate_into_plane(&mut self.0, n);
        // rolling part of the relative rotation: its tangential component (twist is free)
        let roll = *dtheta - *n * dtheta.dot(n);
        let old = self.0;
        let trial = old - roll * k_r;
        let t2 = trial.norm_squared();
        let mut slip = 0.0;
        if t2 > m_max * m_max {
            let new = trial * (m_max / t2.sqrt());
            let dslip = roll - (old - new) / k_r;
            slip = -0.5 * (old + new).dot(&dslip);
            self.0 = new;
        } else {
            self.0 = trial;
        }
        (self.0, slip, 0.5 * self.0.norm_squared() / k_r)
    }
    fn release(&self, k_r: f64) -> f64 {
        0.5 * self.0.norm_squared() / k_r
    }
    fn to_v3(&self) -> V3 {
        self.0
    }
    fn from_v3(v: V3) -> Self {
        RollingSpring(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rolling_moment_capped() {
        let mut r = RollingSpring::default();
        let n = V3::z();
        let mut slip = 0.0;
        let (k_r, m_max) = (10.0, 0.05);
        let mut m = V3::zeros();
        for _ in 0..100 {
            let (mm, s, _) = r.update(&n, &V3::new(1e-3, 0.0, 0.0), k_r, m_max);
            m = mm;
            slip += s;
        }
        assert!((m.norm() - m_max).abs() < 1e-12);
        // 0.1 rad rolled, 0.005 rad elastic: slip work = m_max * 0.095
        assert!((slip - m_max * 0.095).abs() < 1e-9);
        // twist about the normal is not resisted
        let mut r = RollingSpring::default();
        let (m, _, _) = r.update(&n, &V3::new(0.0, 0.0, 0.1), k_r, m_max);
        assert_eq!(m.norm(), 0.0);
    }
}
