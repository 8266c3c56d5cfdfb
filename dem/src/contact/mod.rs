//! Contact mechanics: the per-contact force law and its energy bookkeeping.
//!
//! A contact joins body A and body B. Its normal `n` points from A to B, the overlap `delta` is
//! positive in contact, and every function here returns the force *on B* (A gets the opposite).
//! For a grain-wall contact the wall is A and the grain is B, so the same law serves both.

pub mod linear;
pub mod rolling;

use serde::{Deserialize, Serialize};

/// Parameters of the linear spring-dashpot-slider law for one material pair.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContactParams {
    /// Normal stiffness k_n (N/m).
    pub kn: f64,
    /// Shear stiffness k_s (N/m).
    pub ks: f64,
    /// Coulomb friction coefficient mu.
    pub friction: f64,
    /// Viscous damping ratio beta (fraction of critical), normal and shear alike.
    pub damping_ratio: f64,
    /// Rolling-resistance coefficient mu_r (spheres only; 0 disables it).
    pub rolling_friction: f64,
}

impl ContactParams {
    /// Normal dashpot coefficient c_n = 2 beta sqrt(m_eff k_n).
    pub fn normal_dashpot(&self, m_eff: f64) -> f64 {
        2.0 * self.damping_ratio * (m_eff * self.kn).sqrt()
    }

    /// Ratio c_s / c_n = sqrt(k_s / k_n): both dashpots use the same damping ratio.
    pub fn shear_dashpot_ratio(&self) -> f64 {
        (self.ks / self.kn).sqrt()
    }

    /// Rolling stiffness k_r = k_s R_eff^2 (elastic-plastic rolling spring, Ai et al. 2011).
    pub fn rolling_stiffness(&self, r_eff: f64) -> f64 {
        self.ks * r_eff * r_eff
    }
}

/// Energy a contact dissipated or stores, booked where the force is computed.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactEnergy {
    /// Work done against the Coulomb slider (and the rolling slider) this step, >= 0.
    pub slip: f64,
    /// Work done by the dashpots this step, >= 0.
    pub dashpot: f64,
    /// Elastic energy now stored in the contact springs.
    pub strain: f64,
}
