//! The damper law and its evaluation for any displacement history.
//!
//! ```text
//! F(t) = Q Phi_u(|u|/R) M(s) z(t) + c v(t),   Q = Pi_SD p_ref R^2 (p / p_ref)^alpha
//! M(s) = 1 + a_v (p / p_ref)^(-kappa) exp(-s / (l_v R))
//! ```
//!
//! With alpha = 1 and M = 1 this is the Makris law F = Pi_SD p R^2 Phi_u(|u|/R) z (the
//! `--law makris` family and the reading of every law.json written before these terms).
//!
//! - u: piston displacement from the centre (m), positive in the direction of the force axis;
//!   v = du/dt (m/s); F: the force the actuator applies to the piston (N), positive along +u,
//!   so a dissipative loop runs clockwise in the (u, F) plane;
//! - p: axial sand pressure (Pa); R: sphere radius (m); Pi_SD: dimensionless strength for the
//!   housing geometry the data came from (D/R = 6.3 in the reference damper);
//! - Phi_u: nondecreasing in |u|/R with Phi_u(0) = 1 ([`crate::phi::Phi`]);
//! - z: normalized Bouc-Wen variable, |z| <= 1, with yield displacement u_y = (u_y/R) R, exponent
//!   n and the beta/gamma split ([`crate::boucwen::BoucWen`]);
//! - degradation: nu = 1 + dnu eps, eps = (1/R) integral Phi_u z du, the dissipated energy of the
//!   hysteretic part over Q R, so the first cycle peaks highest;
//! - alpha: the pressure exponent (the DEM's peak and energy grow as p^0.6-0.9, not p), with
//!   p_ref the pressure at which Q = Pi_SD p_ref R^2 (stated in law.json, the data's
//!   geometric-mean pressure);
//! - M(s) = 1 + a_v exp(-s / (l_v R)): virgin loading, s = integral |du| the piston's travel
//!   since the sand was consolidated; the first excursion into undisturbed sand is stronger
//!   by up to 1 + a_v, and the excess fades over a travel of l_v R (integrated exactly: s is
//!   a sum of |du|);
//! - territory (with `virgin_far_side_over_r` = l_f): the memory remembers where the piston
//!   has been, not only how far it has travelled. Dense sand ahead of a front the sphere has
//!   not pushed before shows a peak strength and softens to its critical state as the front
//!   advances; ground the piston has swept is at critical state. Each side (u > 0, u < 0) has
//!   a front at the farthest point reached and a freshness y_f (1 in the consolidated sand);
//!   the excess y (0 at rest) follows, per metre of travel s,
//!   ```text
//!   beyond the front on side k:  dy/ds = (y_f,k - y) / (l_v R),  dy_f,k/ds = -y_f,k / (l_v R)
//!   on swept ground:             dy/ds = -y / (l_v R)
//!   any travel but side k's own advance:  dy_f,k/ds = -y_f,k / (l_f R)
//!   M = 1 + a_v e y
//!   ```
//!   so a fresh front gives the hump a_v e (d / l_v R) exp(-d / l_v R), peaking at 1 + a_v a
//!   depth d = l_v R into new ground (the DEM's cycle-1 loop peaks 20 mm past the centre on
//!   both sides, at 40 and at 60 mm alike); the far side is less fresh by the travel spent
//!   elsewhere (l_f), and once both ends are reached the later cycles settle. Each step is
//!   integrated exactly (its swept and its new part are linear systems with constant
//!   coefficients). Without it the travel memory M = 1 + a_v exp(-s / (l_v R));
//! - kappa: the memory's pressure exponent. The virgin gain scales as (p / p_ref)^(-kappa):
//!   the first stroke's excess over the later cycles falls with the pressure (in the isotropic
//!   DEM set, cycle 1 over cycles 2-3 is 1.6-1.9 at 1-2 MPa and 1.2-1.3 at 4-5 MPa), as the
//!   peak-to-critical strength ratio of dense sand falls with its confinement; kappa = 0 is a
//!   memory independent of p (the `memory` family before `+kappa`);
//! - direction: with `phi_toward`, Phi_u is `phi` while the piston moves away from the centre
//!   (u z > 0: the sand ahead is pushed towards an end plate and stiffens, reference section
//!   4 "the slope steepens as the piston nears its stroke ends") and `phi_toward` while it
//!   returns (u z < 0); both are 1 at u = 0, and the switch happens where z changes sign, so F
//!   stays continuous. Without it (the Makris law) one Phi_u serves both;
//! - c: optional viscous coefficient (N s/m), 0 when the data show no rate effect.

use crate::boucwen::{BoucWen, Saturation};
use crate::phi::{Phi, PhiEval};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DamperLaw {
    /// Pi_SD (dimensionless).
    pub pi_sd: f64,
    pub phi: Phi,
    /// Phi_u while the piston returns towards the centre (u z < 0); none: `phi` both ways.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phi_toward: Option<Phi>,
    /// Yield displacement over the sphere radius, u_y / R.
    pub uy_over_r: f64,
    /// Bouc-Wen exponent n.
    pub n: f64,
    /// Bouc-Wen beta (gamma = 1 - beta).
    pub beta: f64,
    /// Strength degradation per unit normalized dissipated energy.
    pub dnu: f64,
    /// Viscous coefficient c (N s/m).
    pub viscous_c_ns_per_m: f64,
    /// Pressure exponent alpha (1: Q proportional to p, the Makris law).
    #[serde(default = "one")]
    pub alpha: f64,
    /// Reference pressure p_ref (Pa) of Q = Pi_SD p_ref R^2 (p / p_ref)^alpha.
    #[serde(default = "one_mpa")]
    pub p_ref_pa: f64,
    /// Virgin-loading gain a_v of M(s) = 1 + a_v exp(-s / (l_v R)) (0: no memory).
    #[serde(default)]
    pub virgin_gain: f64,
    /// Virgin-loading fade length over the sphere radius, l_v.
    #[serde(default = "one")]
    pub virgin_travel_over_r: f64,
    /// Pressure exponent kappa of the virgin gain, a_v (p / p_ref)^(-kappa) (0: independent of p).
    #[serde(default)]
    pub virgin_pressure_exponent: f64,
    /// Territory memory: the travel over the sphere radius, l_f, over which a front's
    /// freshness fades while the piston is elsewhere (none: the travel memory M(s)).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub virgin_far_side_over_r: Option<f64>,
}

fn one() -> f64 {
    1.0
}

fn one_mpa() -> f64 {
    1e6
}

impl Default for DamperLaw {
    /// The plain Makris law with a constant Phi_u and neutral shape: a starting point.
    fn default() -> Self {
        DamperLaw {
            pi_sd: 1.0,
            phi: Phi::constant(),
            phi_toward: None,
            uy_over_r: 0.02,
            n: 2.0,
            beta: 0.5,
            dnu: 0.0,
            viscous_c_ns_per_m: 0.0,
            alpha: 1.0,
            p_ref_pa: 1e6,
            virgin_gain: 0.0,
            virgin_travel_over_r: 1.0,
            virgin_pressure_exponent: 0.0,
            virgin_far_side_over_r: None,
        }
    }
}

/// The operating point a law is evaluated at.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Conditions {
    /// Axial pressure p (Pa).
    pub pressure: f64,
    /// Sphere radius R (m).
    pub radius: f64,
}

impl DamperLaw {
    /// Q = Pi_SD p_ref R^2 (p / p_ref)^alpha (N).
    pub fn strength(&self, c: &Conditions) -> f64 {
        self.pi_sd * self.pressure_scale(c.pressure) * c.radius * c.radius
    }

    /// p_ref (p / p_ref)^alpha (Pa): the pressure Q is proportional to.
    pub fn pressure_scale(&self, p: f64) -> f64 {
        if self.alpha == 1.0 {
            p
        } else {
            self.p_ref_pa * (p / self.p_ref_pa).powf(self.alpha)
        }
    }

    /// The virgin-loading memory M(s) at an operating point: its gain at this pressure and its
    /// fade length at this radius.
    pub fn memory(&self, c: &Conditions) -> Memory {
        let scale = if self.virgin_pressure_exponent == 0.0 {
            1.0
        } else {
            (c.pressure / self.p_ref_pa).powf(-self.virgin_pressure_exponent)
        };
        Memory {
            gain: self.virgin_gain * scale,
            length: self.virgin_travel_over_r * c.radius,
            far_side: self.virgin_far_side_over_r.map(|l| l * c.radius),
        }
    }

    pub fn boucwen(&self, c: &Conditions) -> BoucWen {
        BoucWen {
            uy: self.uy_over_r * c.radius,
            n: self.n,
            beta: self.beta,
        }
    }

    pub fn validate(&self) -> Result<(), String> {
        // Pi_SD = Q / (p R^2) is of order 10 for sand (reference section 3); 1e4 is far beyond
        // any granular strength and keeps Q finite for every pressure and radius
        if !(self.pi_sd.is_finite() && self.pi_sd > 0.0 && self.pi_sd <= 1e4) {
            return Err(format!(
                "law.pi_sd = {:e}: must be in (0, 1e4] (Q / (p R^2), about 20 for sand)",
                self.pi_sd
            ));
        }
        self.phi.validate().map_err(|e| format!("law.{e}"))?;
        if let Some(t) = &self.phi_toward {
            t.validate_as("phi_toward", false)
                .map_err(|e| format!("law.{e}"))?;
        }
        if !(self.uy_over_r.is_finite() && self.uy_over_r > 0.0 && self.uy_over_r < 10.0) {
            return Err(format!(
                "law.uy_over_r = {}: must be in (0, 10)",
                self.uy_over_r
            ));
        }
        BoucWen {
            uy: self.uy_over_r,
            n: self.n,
            beta: self.beta,
        }
        .validate()
        .map_err(|e| format!("law.{e}"))?;
        if !(self.dnu.is_finite() && (0.0..=1e3).contains(&self.dnu)) {
            return Err(format!("law.dnu = {:e}: must be in [0, 1e3]", self.dnu));
        }
        if !(self.viscous_c_ns_per_m.is_finite() && (0.0..=1e12).contains(&self.viscous_c_ns_per_m))
        {
            return Err(format!(
                "law.viscous_c_ns_per_m = {:e}: must be in [0, 1e12] N s/m",
                self.viscous_c_ns_per_m
            ));
        }
        if !(self.alpha.is_finite() && (0.1..=2.0).contains(&self.alpha)) {
            return Err(format!("law.alpha = {}: must be in [0.1, 2]", self.alpha));
        }
        if !(self.p_ref_pa.is_finite() && (1e3..=1e9).contains(&self.p_ref_pa)) {
            return Err(format!(
                "law.p_ref_pa = {}: must be a pressure in [1e3, 1e9] Pa",
                self.p_ref_pa
            ));
        }
        if !(self.virgin_gain.is_finite() && (0.0..=10.0).contains(&self.virgin_gain)) {
            return Err(format!(
                "law.virgin_gain = {}: must be in [0, 10]",
                self.virgin_gain
            ));
        }
        if !(self.virgin_travel_over_r.is_finite()
            && (1e-3..=1e3).contains(&self.virgin_travel_over_r))
        {
            return Err(format!(
                "law.virgin_travel_over_r = {}: must be in [1e-3, 1e3]",
                self.virgin_travel_over_r
            ));
        }
        if !(self.virgin_pressure_exponent.is_finite()
            && (-3.0..=3.0).contains(&self.virgin_pressure_exponent))
        {
            return Err(format!(
                "law.virgin_pressure_exponent = {}: must be in [-3, 3]",
                self.virgin_pressure_exponent
            ));
        }
        if let Some(l) = self.virgin_far_side_over_r {
            if !(l.is_finite() && (1e-3..=1e3).contains(&l)) {
                return Err(format!(
                    "law.virgin_far_side_over_r = {l}: must be in [1e-3, 1e3] (or absent: the \
                     travel memory)"
                ));
            }
        }
        Ok(())
    }

    pub fn predictor(&self, c: &Conditions) -> Predictor<'_> {
        Predictor {
            law: self,
            q: self.strength(c),
            radius: c.radius,
            memory: self.memory(c),
            bw: self.boucwen(c),
            u: 0.0,
            z: 0.0,
            eps: 0.0,
            history: MemoryState::default(),
            phi: self.phi.evaluator(),
            phi_toward: self.phi_toward.as_ref().map(Phi::evaluator),
            saturation: Saturation::default(),
        }
    }

    /// Forces for a displacement history starting from rest at u[0] with z = 0.
    pub fn simulate(&self, c: &Conditions, u: &[f64], v: Option<&[f64]>) -> Vec<f64> {
        let mut p = self.predictor(c);
        p.u = u.first().copied().unwrap_or(0.0);
        u.iter()
            .enumerate()
            .map(|(k, &uk)| p.step(uk, v.map(|v| v[k]).unwrap_or(0.0)))
            .collect()
    }
}

/// The memory at one operating point: the gain g = a_v (p / p_ref)^(-kappa) (-), the fade
/// length L = l_v R (m) and, for the territory memory, the far-side length l_f R (m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Memory {
    pub gain: f64,
    pub length: f64,
    pub far_side: Option<f64>,
}

/// Where a history has taken the memory: the travel s = integral |du| (m); for the
/// territory memory the excess y, each side's freshness y_f and front (the farthest
/// displacement reached, m, >= 0), positive side first.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MemoryState {
    pub travel: f64,
    pub excess: f64,
    pub fresh: [f64; 2],
    pub front: [f64; 2],
}

impl Default for MemoryState {
    /// The consolidated sand: no travel, no excess yet, both fronts fresh at the centre.
    fn default() -> Self {
        MemoryState {
            travel: 0.0,
            excess: 0.0,
            fresh: [1.0, 1.0],
            front: [0.0, 0.0],
        }
    }
}

impl Memory {
    /// The travel memory M(s) = 1 + g exp(-s / L) after a travel s (m).
    #[inline]
    pub fn factor(&self, travel: f64) -> f64 {
        if self.gain == 0.0 {
            1.0
        } else {
            1.0 + self.gain * (-travel / self.length).exp()
        }
    }

    /// M in a state: the travel memory's M(s), or the territory memory's 1 + g e y.
    #[inline]
    pub fn factor_in(&self, s: &MemoryState) -> f64 {
        match self.far_side {
            _ if self.gain == 0.0 => 1.0,
            None => self.factor(s.travel),
            Some(_) => 1.0 + self.gain * std::f64::consts::E * s.excess,
        }
    }

    /// M at the end of a first stroke of length u0 (m) from rest: the first-cycle peak's.
    pub fn first_stroke_factor(&self, u0: f64) -> f64 {
        self.factor_in(&self.advanced(MemoryState::default(), 0.0, u0))
    }

    /// The state after the piston moves from `from` to `to` (m) in one monotone increment.
    /// Territory memory, for du > 0 (du < 0 is its mirror image in -u, side 1): the part up
    /// to the front r is swept ground, `a = clamp(r - from, 0, du)`, the rest `b = du - a` is
    /// new. Over a: y -> y exp(-a / L), both y_f -> y_f exp(-a / l_f). Over b (x = b / L):
    /// y -> (y + y_f x) exp(-x), the side's own y_f -> y_f exp(-x), the other side's
    /// y_f -> y_f exp(-b / l_f): the exact solutions of the linear equations in the module
    /// docs.
    #[inline]
    pub fn advanced(&self, mut s: MemoryState, from: f64, to: f64) -> MemoryState {
        let du = to - from;
        s.travel += du.abs();
        if let (Some(far), true) = (self.far_side, du != 0.0) {
            let side = (du < 0.0) as usize;
            let sign = if side == 0 { 1.0 } else { -1.0 };
            let (a0, a1) = (sign * from, sign * to);
            let swept = (s.front[side] - a0).clamp(0.0, a1 - a0);
            let new = a1 - a0 - swept;
            if swept > 0.0 {
                s.excess *= (-swept / self.length).exp();
                let fade = (-swept / far).exp();
                s.fresh = s.fresh.map(|f| f * fade);
            }
            if new > 0.0 {
                let x = new / self.length;
                let decay = (-x).exp();
                s.excess = (s.excess + s.fresh[side] * x) * decay;
                s.fresh[side] *= decay;
                s.fresh[1 - side] *= (-new / far).exp();
                s.front[side] = a1;
            }
        }
        s
    }
}

/// Incremental evaluation of a law: one call per displacement sample.
#[derive(Clone)]
pub struct Predictor<'a> {
    law: &'a DamperLaw,
    q: f64,
    radius: f64,
    memory: Memory,
    bw: BoucWen,
    pub u: f64,
    pub z: f64,
    /// Normalized dissipated energy of the hysteretic part.
    pub eps: f64,
    /// The memory's state: travel, virgin fraction, reach.
    pub history: MemoryState,
    phi: PhiEval,
    phi_toward: Option<PhiEval>,
    saturation: Saturation,
}

impl Predictor<'_> {
    /// Move to displacement u with velocity v; returns the force.
    #[inline]
    pub fn step(&mut self, u: f64, v: f64) -> f64 {
        let du = u - self.u;
        let nu = 1.0 + self.law.dnu * self.eps.max(0.0);
        let z_old = self.z;
        self.z = self.bw.step_cached(self.z, du, nu, &mut self.saturation);
        let branch = match &self.phi_toward {
            Some(t) if u * self.z < 0.0 => t,
            _ => &self.phi,
        };
        let phi = branch.eval(u / self.radius);
        self.eps += phi * 0.5 * (z_old + self.z) * du / self.radius;
        self.history = self.memory.advanced(self.history, self.u, u);
        self.u = u;
        let m = self.memory.factor_in(&self.history);
        self.q * phi * m * self.z + self.law.viscous_c_ns_per_m * v
    }

    /// The factor the force has besides Q Phi_u: M(s) z (the convex stage's regressor).
    pub fn hysteretic_factor(&self) -> f64 {
        self.memory.factor_in(&self.history) * self.z
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn law() -> DamperLaw {
        DamperLaw {
            pi_sd: 10.0,
            phi: Phi {
                x_max: 2.0,
                coefficients: vec![1.0, 1.1, 1.5],
            },
            uy_over_r: 0.02,
            n: 2.0,
            beta: 0.5,
            dnu: 0.0,
            viscous_c_ns_per_m: 0.0,
            ..Default::default()
        }
    }

    /// Q scales as p R^2: doubling p doubles F, doubling R (and the stroke) quadruples it.
    #[test]
    fn strength_scales_with_pressure_and_radius_squared() {
        let l = law();
        let us: Vec<f64> = (0..400).map(|k| 0.04 * (k as f64 * 0.05).sin()).collect();
        let c1 = Conditions {
            pressure: 1e6,
            radius: 0.03,
        };
        let f1 = l.simulate(&c1, &us, None);
        let f2 = l.simulate(
            &Conditions {
                pressure: 2e6,
                ..c1
            },
            &us,
            None,
        );
        let us2: Vec<f64> = us.iter().map(|u| 2.0 * u).collect();
        let f3 = l.simulate(
            &Conditions {
                pressure: 1e6,
                radius: 0.06,
            },
            &us2,
            None,
        );
        for k in 0..us.len() {
            assert!((f2[k] - 2.0 * f1[k]).abs() < 1e-6 * f1[k].abs().max(1.0));
            assert!((f3[k] - 4.0 * f1[k]).abs() < 1e-6 * f1[k].abs().max(1.0));
        }
        // saturated force at u = 0 on the way up is Q = Pi p R^2
        let q = l.strength(&c1);
        assert!((q - 9000.0).abs() < 1e-9);
    }

    /// The virgin gain scales as (p / p_ref)^(-kappa); the fade length as R.
    #[test]
    fn memory_gain_scales_with_pressure_and_fades_with_travel() {
        let l = DamperLaw {
            virgin_gain: 0.3,
            virgin_travel_over_r: 2.0,
            virgin_pressure_exponent: 0.8,
            p_ref_pa: 2e6,
            ..law()
        };
        let at = |p: f64, r: f64| {
            l.memory(&Conditions {
                pressure: p,
                radius: r,
            })
        };
        let m = at(2e6, 0.03);
        assert_eq!(m.factor(0.0), 1.3);
        assert!((m.factor(0.06) - (1.0 + 0.3 * (-1.0f64).exp())).abs() < 1e-15);
        // at p = p_ref / 2 the gain is 2^0.8 times larger; at twice R the fade twice as long
        let g = 2f64.powf(0.8);
        for travel in [0.0, 0.01, 0.05] {
            let excess = |m: &Memory, s: f64| m.factor(s) - 1.0;
            assert!((excess(&at(1e6, 0.03), travel) - g * excess(&m, travel)).abs() < 1e-13);
            assert!((excess(&at(2e6, 0.06), 2.0 * travel) - excess(&m, travel)).abs() < 1e-15);
        }
    }

    /// The territory memory is exact for any step size and follows its equations: a fresh
    /// front's hump 1 + g e x exp(-x) (x = d / L) peaking at 1 + g one length in; on swept
    /// ground the excess fades as exp(-a / L) and the fronts' freshness as exp(-a / l_f); the
    /// far side's new ground starts from that freshness; once both ends are reached, a cycle
    /// of the same amplitude finds no new ground and the excess keeps falling.
    #[test]
    fn territory_memory_peaks_in_new_ground_and_not_on_swept_ground() {
        let (g, l, lf, u0) = (0.6, 0.01, 0.09, 0.04);
        let m = Memory {
            gain: g,
            length: l,
            far_side: Some(lf),
        };
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1.0);
        let hump = |x: f64| 1.0 + g * std::f64::consts::E * x * (-x).exp();
        // one step or a thousand: the same state
        let one = m.advanced(MemoryState::default(), 0.0, u0);
        let mut many = MemoryState::default();
        for k in 0..1000 {
            many = m.advanced(many, u0 * k as f64 / 1000.0, u0 * (k + 1) as f64 / 1000.0);
        }
        assert!(close(many.excess, one.excess) && close(many.fresh[0], one.fresh[0]));
        assert!(close(m.factor_in(&one), hump(u0 / l)));
        let at_l = m.advanced(MemoryState::default(), 0.0, l);
        assert!(close(m.factor_in(&at_l), 1.0 + g));
        assert_eq!(m.first_stroke_factor(u0), m.factor_in(&one));
        // back to the centre over swept ground
        let back = m.advanced(one, u0, 0.0);
        assert!(close(back.excess, one.excess * (-u0 / l).exp()));
        assert!(close(back.fresh[1], (-2.0 * u0 / lf).exp()));
        assert_eq!(back.front, [u0, 0.0]);
        // into the far side's new ground, depth d, in two steps
        let d = 0.015;
        let mid = m.advanced(back, 0.0, -0.005);
        let far = m.advanced(mid, -0.005, -d);
        let x = d / l;
        let want = (back.excess + back.fresh[1] * x) * (-x).exp();
        assert!(close(far.excess, want), "{} vs {want}", far.excess);
        assert!(close(far.fresh[0], back.fresh[0] * (-d / lf).exp()));
        // a step across the centre: swept up to the front, new beyond it
        let across = m.advanced(back, 0.0, u0 + d);
        let swept = m.advanced(back, 0.0, u0);
        assert!(close(across.excess, m.advanced(swept, u0, u0 + d).excess));
        // both ends reached: later cycles sweep old ground only
        let mut s = m.advanced(m.advanced(one, u0, -u0), -u0, u0);
        let fronts = s.front;
        let mut last = s.excess;
        for _ in 0..3 {
            s = m.advanced(m.advanced(s, u0, -u0), -u0, u0);
            assert_eq!(s.front, fronts);
            assert!(s.excess < last);
            last = s.excess;
        }
        // the travel memory is the same as before: M(s) = 1 + g exp(-s / L)
        let travel = Memory {
            far_side: None,
            ..m
        };
        let t = travel.advanced(travel.advanced(MemoryState::default(), 0.0, u0), u0, -u0);
        assert_eq!(travel.factor_in(&t), 1.0 + g * (-3.0 * u0 / l).exp());
    }

    #[test]
    fn degradation_lowers_later_cycles() {
        let mut l = law();
        l.dnu = 0.5;
        let c = Conditions {
            pressure: 1e6,
            radius: 0.03,
        };
        let us: Vec<f64> = (0..=600)
            .map(|k| 0.04 * (2.0 * std::f64::consts::PI * k as f64 / 200.0).sin())
            .collect();
        let f = l.simulate(&c, &us, None);
        let peak = |a: usize, b: usize| f[a..b].iter().cloned().fold(f64::MIN, f64::max);
        let (p1, p2, p3) = (peak(0, 200), peak(200, 400), peak(400, 601));
        assert!(p1 > p2 && p2 > p3, "{p1} {p2} {p3}");
    }
}
