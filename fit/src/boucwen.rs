//! The normalized Bouc-Wen hysteretic variable z (|z| <= 1) and its integration.
//!
//! ```text
//! u_y dz/du = A - nu |z|^n (gamma + beta sgn(du z)),   A = 1,  beta + gamma = 1
//! ```
//!
//! so the saturated |z| is nu^(-1/n) <= 1. beta in [0.5, 60] (gamma = 1 - beta in [-59, 0.5])
//! keeps it well posed (-beta <= gamma <= beta); beta = gamma = 0.5 is the CSI Wen link and
//! unloads elastically. nu = 1 + dnu eps grows with the normalized dissipated energy eps, so the
//! strength falls cycle by cycle (OpenSees' deltaNu).
//!
//! Integration: implicit sub-steps (trapezoidal where they resolve the dynamics, backward Euler
//! where they cannot), each solved by a safeguarded Newton iteration. The implicit residual is
//! strictly increasing in z for either direction of du (shown in `solve_substep`), so the root is
//! unique and bracketed: stable for any step size, any n and any small u_y.

use serde::{Deserialize, Serialize};

/// Largest sub-step, in units of u_y, while at most `MAX_SUBSTEPS` sub-steps cover an increment.
pub const H_MAX: f64 = 0.25;
/// Beyond this many sub-steps an increment is split evenly: backward Euler stays stable for
/// any sub-step, and a step of hundreds of u_y saturates z anyway. The unloading branch is
/// stiff (dz/du = 2 beta / u_y at a reversal); on the isotropic DEM fit's shape (beta 26,
/// n 2.4, 200 samples a cycle at 60 mm) the rms error of z against a fine RK4 reference is
/// 2.0e-3 with 8 sub-steps and 1.9e-3 with 16 (the test below), far under the DEM's force
/// noise (NRMSE 0.03); with 8, calibrate on the default data takes about 8 s on one core
/// against 12 s with 16, and its held-out errors are the same to 1e-4 (2026-12-17). Only
/// unloading steps are bounded by that stiffness: a loading step's (z du >= 0) is nu n.
pub const MAX_SUBSTEPS: f64 = 8.0;

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoucWen {
    /// Yield displacement u_y (m).
    pub uy: f64,
    /// Exponent n >= 1 (sharpness of yield).
    pub n: f64,
    /// beta of the normalized form; gamma = 1 - beta.
    pub beta: f64,
}

impl BoucWen {
    pub fn gamma(&self) -> f64 {
        1.0 - self.beta
    }

    pub fn validate(&self) -> Result<(), String> {
        if !(self.uy.is_finite() && self.uy > 0.0) {
            return Err(format!("yield displacement = {}: must be > 0", self.uy));
        }
        if !(self.n.is_finite() && (1.0..=50.0).contains(&self.n)) {
            return Err(format!("n = {}: must be in [1, 50]", self.n));
        }
        if !(self.beta.is_finite() && (0.5..=60.0).contains(&self.beta)) {
            return Err(format!(
                "beta = {}: must be in [0.5, 60] (gamma = 1 - beta must not exceed beta)",
                self.beta
            ));
        }
        Ok(())
    }

    /// Upper bound of |d/dz| of the right-hand side for |z| <= 1 (in units of 1/u_y).
    fn stiffness(&self, nu: f64) -> f64 {
        nu * self.n * (self.beta + self.gamma().abs())
    }

    /// Advance z over the displacement increment du with strength factor nu.
    pub fn step(&self, z: f64, du: f64, nu: f64) -> f64 {
        self.step_cached(z, du, nu, &mut Saturation::default())
    }

    /// [`BoucWen::step`] with the saturated |z| taken from `cache` (a predictor keeps one).
    ///
    /// The result is a continuous function of du, so that Newton in an FE code, which tries
    /// displacements nanometres apart near a reversal, sees no jump (a switch of the sub-step
    /// count or of the rule is a jump of the discretization error: up to 70 N on the default
    /// law, where Newton then cycled). Two regimes, equal where they meet:
    /// - resolved: sub-steps of h_r = min(`H_MAX`, 1 / k) u_y (k the stiffness bound of the
    ///   step's branch, below), as many as fit, then
    ///   the remainder, all by the trapezoidal rule (second order), while they number at most
    ///   `MAX_SUBSTEPS`;
    /// - beyond: `MAX_SUBSTEPS` equal sub-steps h_s by the theta rule with
    ///   theta = max(1/2, 1 - 1 / (2 k h_s)): 1/2 where the sub-steps still resolve the
    ///   stiffness k, tending to backward Euler (L-stable, for the stiff unloading branch, stiff
    ///   exponents and tiny u_y) as they grow.
    ///
    /// Once z is saturated and the motion keeps loading, z stays: the fast path of the plateau.
    #[inline]
    pub fn step_cached(&self, z: f64, du: f64, nu: f64, cache: &mut Saturation) -> f64 {
        if du == 0.0 {
            return z;
        }
        let sat = cache.at(nu, self.n);
        if z * du > 0.0 && z.abs() >= sat * (1.0 - 1e-13) {
            // saturated and still loading: z stays at (or, when degradation has just lowered
            // the strength, relaxes within a fraction of u_y to) the saturated value
            return sat.copysign(z);
        }
        self.integrate(z, du, nu, sat)
    }

    /// The ODE's own path of z over du, with no plateau shortcut: where degradation has just
    /// lowered the saturation below |z|, z relaxes down to it over about u_y / n, as in
    /// OpenSees' BoucWen, where `step_cached` snaps to it. The same within the lag, dnu u_y / R
    /// of the strength for a law's nu = 1 + dnu eps; what the two-part card's fast-fading
    /// virgin part needs (dnu about 4: 8 % of its force 10 mm into the first stroke).
    pub fn step_tracking(&self, z: f64, du: f64, nu: f64) -> f64 {
        if du == 0.0 {
            return z;
        }
        self.integrate(z, du, nu, nu.powf(-1.0 / self.n).max(z.abs()))
    }

    /// Sub-steps of the theta rule over du from z (the regimes of `step_cached`); the result
    /// is clamped to |z| <= `bound`, which the exact solution never passes.
    #[inline]
    fn integrate(&self, z: f64, du: f64, nu: f64, bound: f64) -> f64 {
        let h = du.abs() / self.uy;
        // k bounds |f'| over the step. Loading from z on du's side (or from 0) stays on the
        // loading branch, whose bracket is beta + gamma = 1: k = nu n. Only an unloading step
        // meets beta - gamma (`stiffness`). With the unloading bound everywhere (before
        // 2026-12-17) every loading step of a stiff law (beta 26) took 8 theta sub-steps where
        // one trapezoidal one resolves it: the default law ran at 2.7-3.0e6 steps/s, now
        // 5.8-6.0e6, and the rms error of z against RK4 fell (2.04e-3 -> 1.89e-3 on its shape)
        let k = if z * du >= 0.0 {
            nu * self.n
        } else {
            self.stiffness(nu)
        };
        let resolved = H_MAX.min(1.0 / k);
        let (hs, count, rest, theta) = if h <= MAX_SUBSTEPS * resolved {
            let full = (h / resolved).floor();
            (resolved, full as usize, h - full * resolved, 0.5)
        } else {
            let hs = h / MAX_SUBSTEPS;
            let theta = (1.0 - 0.5 / (hs * k)).max(0.5);
            (hs, MAX_SUBSTEPS as usize, 0.0, theta)
        };
        // for du < 0 the mirror image y = -z obeys the same equation with -du
        let sign = du.signum();
        let mut y = sign * z;
        let mut f = self.rhs(y, nu).0;
        for _ in 0..count {
            (y, f) = self.solve_substep(y, f, hs, nu, theta);
        }
        if rest > 0.0 {
            (y, _) = self.solve_substep(y, f, rest, nu, theta);
        }
        // the exact solution never passes the bound; the trapezoidal rule can by round-off
        (sign * y).clamp(-bound, bound)
    }

    /// Right-hand side f(z) = 1 - nu |z|^n (gamma + beta sgn z) for du > 0, and |z|^(n-1).
    #[inline]
    fn rhs(&self, z: f64, nu: f64) -> (f64, f64, f64) {
        let a = z.abs();
        let c = if z >= 0.0 {
            1.0
        } else {
            self.gamma() - self.beta
        };
        let an1 = if self.n == 1.0 {
            1.0
        } else if self.n == 2.0 {
            a
        } else {
            a.powf(self.n - 1.0)
        };
        (1.0 - nu * an1 * a * c, an1, c)
    }

    /// One theta-method sub-step for h = du/u_y > 0 from z0, where f(z0) = f0:
    /// g(z) = z - z0 - h ((1 - theta) f0 + theta f(z)) = 0.
    /// For z >= 0 the bracket of f is beta + gamma = 1 and for z < 0 it is gamma - beta <= 0,
    /// so f decreases in z on both sides and g' = 1 - h theta f'(z) >= 1: g increases strictly
    /// and the root is unique. Newton from the explicit predictor, safeguarded by bisection.
    /// Returns the root and f there (from the last Newton evaluation, moved by f' times the
    /// last step of at most 1e-15: the next sub-step's f0 without another power of |z|).
    #[inline]
    fn solve_substep(&self, z0: f64, f0: f64, h: f64, nu: f64, theta: f64) -> (f64, f64) {
        let n = self.n;
        let explicit = z0 + h * (1.0 - theta) * f0;
        let eval = |z: f64| -> (f64, f64, f64) {
            let (f, an1, c) = self.rhs(z, nu);
            // d/dz (|z|^n) = n |z|^(n-1) sgn(z)
            let df = -nu * c * n * an1 * z.signum();
            (z - explicit - h * theta * f, 1.0 - h * theta * df, f)
        };
        // root bounds: below min(z0, 0) g < 0 and above max(z0, 1) + h g > 0
        let (mut lo, mut hi) = (z0.min(0.0) - 1e-12, z0.max(1.0) + h * (1.0 - theta) + 1e-12);
        let mut z = (z0 + h * f0).clamp(lo, hi);
        let mut f = f0;
        for _ in 0..100 {
            let (r, dr, fz) = eval(z);
            f = fz;
            let step = r / dr;
            if step.abs() <= 1e-15 * (1.0 + z.abs()) {
                // f' = (1 - dr) / (h theta)
                return (z - step, fz - (1.0 - dr) / (h * theta) * step);
            }
            if r > 0.0 {
                hi = z;
            } else {
                lo = z;
            }
            let newton = z - step;
            // Newton inside the bracket, else bisection (rtsafe): converges for any exponent
            z = if newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
            if hi - lo <= 1e-15 * (1.0 + z.abs()) {
                return (z, self.rhs(z, nu).0);
            }
        }
        (z, f)
    }
}

/// The saturated |z| = nu^(-1/n), cached by the caller: nu = 1 + dnu eps creeps up by a small
/// amount each step, and a power of nu costs more than the rest of a plateau step.
///
/// Anchored at the last nu where the power was taken: for nu = nu_a (1 + d) with |d| <= 1e-2,
/// (1 + d)^(-a) = sum_k C(-a, k) d^k (a = 1/n <= 1, so |C(-a, k)| <= 1) to k = 8 leaves out
/// less than |d|^9 / (1 - |d|) ~ 1e-18: the power to round-off, and never drifting, because
/// the anchor is exact.
#[derive(Clone, Copy, Debug)]
pub struct Saturation {
    nu: f64,
    sat: f64,
    /// The exponent n the series is for (0: not yet set).
    n: f64,
    /// C(-1/n, k), k = 0..=8.
    series: [f64; SERIES_TERMS],
}

const SERIES_TERMS: usize = 9;
/// Largest |nu / nu_a - 1| the series serves.
const SERIES_RANGE: f64 = 1e-2;

impl Default for Saturation {
    fn default() -> Self {
        Saturation {
            nu: 1.0,
            sat: 1.0,
            n: 0.0,
            series: [0.0; SERIES_TERMS],
        }
    }
}

impl Saturation {
    /// nu^(-1/n) for the exponent n of the Bouc-Wen this cache serves.
    #[inline]
    pub fn at(&mut self, nu: f64, n: f64) -> f64 {
        if n != self.n {
            // the binomial coefficients of (1 + d)^(-a): c_k = c_(k-1) (-a - k + 1) / k
            let a = 1.0 / n;
            self.series[0] = 1.0;
            for k in 1..SERIES_TERMS {
                self.series[k] = self.series[k - 1] * (-a - (k - 1) as f64) / k as f64;
            }
            self.n = n;
        }
        let d = nu / self.nu - 1.0;
        if d == 0.0 {
            return self.sat;
        }
        if d.abs() <= SERIES_RANGE {
            let f = self.series.iter().rev().fold(0.0, |acc, &c| acc * d + c);
            return self.sat * f;
        }
        self.nu = nu;
        self.sat = nu.powf(-1.0 / n);
        self.sat
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    /// A reference with a tiny step, integrated by classical RK4 on the ODE.
    fn reference(bw: &BoucWen, us: &[f64]) -> Vec<f64> {
        let f = |z: f64, du: f64| {
            let s = if du * z >= 0.0 { 1.0 } else { -1.0 };
            du / bw.uy * (1.0 - z.abs().powf(bw.n) * (bw.gamma() + bw.beta * s))
        };
        let mut z = 0.0;
        let mut out = vec![0.0];
        for w in us.windows(2) {
            let sub = 2000;
            let du = (w[1] - w[0]) / sub as f64;
            for _ in 0..sub {
                let k1 = f(z, du);
                let k2 = f(z + 0.5 * k1, du);
                let k3 = f(z + 0.5 * k2, du);
                let k4 = f(z + k3, du);
                z += (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0;
            }
            out.push(z);
        }
        out
    }

    /// Above a saturation that degradation has lowered (nu = 2, |z|max 1/2), loading at n = 1:
    /// dz/dx = 1 - nu z, x = u / u_y, so z(x) = 1/nu + (z0 - 1/nu) exp(-nu x). step_tracking
    /// follows that relaxation; step_cached's plateau shortcut snaps to 1/nu at once.
    #[test]
    fn tracking_relaxes_down_to_a_lowered_saturation() {
        let bw = BoucWen {
            uy: 0.004,
            n: 1.0,
            beta: 26.0,
        };
        let (nu, z0) = (2.0f64, 0.9f64);
        // increments of u_y / 100, as the two-part card's virgin part takes them
        let mut z = z0;
        for k in 1..=300 {
            z = bw.step_tracking(z, 0.01 * bw.uy, nu);
            let x = 0.01 * k as f64;
            let exact = 1.0 / nu + (z0 - 1.0 / nu) * (-nu * x).exp();
            assert!((z - exact).abs() < 1e-5, "x {x}: {z} vs {exact}");
        }
        assert_eq!(bw.step(z0, 0.01 * bw.uy, nu), 0.5, "the shortcut snaps");
        // below the saturation, the two are the same path
        for x in [0.05, 0.5, 3.0] {
            assert_eq!(
                bw.step_tracking(0.1, x * bw.uy, nu),
                bw.step(0.1, x * bw.uy, nu)
            );
        }
    }

    fn history(steps_per_cycle: usize, amp: f64) -> Vec<f64> {
        (0..=3 * steps_per_cycle)
            .map(|k| amp * (2.0 * std::f64::consts::PI * k as f64 / steps_per_cycle as f64).sin())
            .collect()
    }

    #[test]
    fn matches_fine_reference_and_stays_bounded() {
        for (n, beta, uy, per_cycle, amp) in [
            (1.0, 0.5, 2e-3, 400, 0.04),
            (2.0, 0.8, 1e-3, 400, 0.04),
            (20.0, 0.5, 1e-5, 400, 0.04),
            (5.0, 2.0, 3e-4, 400, 0.04),
            // the isotropic DEM fit's stiff unloading at 60 mm, 200 samples a cycle
            (2.4, 26.0, 3.1e-3, 200, 0.06),
        ] {
            let bw = BoucWen { uy, n, beta };
            let us = history(per_cycle, amp);
            let zr = reference(&bw, &us);
            let mut z = 0.0;
            let mut err2 = 0.0;
            for (k, w) in us.windows(2).enumerate() {
                z = bw.step(z, w[1] - w[0], 1.0);
                assert!(z.abs() <= 1.0 + 1e-12, "n {n}: |z| = {z}");
                err2 += (z - zr[k + 1]).powi(2);
            }
            let rms = (err2 / us.len() as f64).sqrt();
            assert!(rms < 5e-3, "n {n} beta {beta} uy {uy}: rms error {rms}");
        }
    }

    /// z after an increment is continuous in the increment: across every point where the
    /// sub-step count changes and where the regime changes, from a loading and from an
    /// unloading state, the jump over a relative 1e-9 of the increment is what the slope
    /// dz/du <= 2 beta / u_y allows (a switch of the count or of the rule used to jump by the
    /// discretization error, 1e-4-1e-3 in z on this shape, and Newton in OpenSees cycled).
    #[test]
    fn the_step_is_continuous_in_the_increment() {
        let bw = BoucWen {
            uy: 3.1e-3,
            n: 2.4,
            beta: 26.0,
        };
        for nu in [1.0, 1.3] {
            for (z0, sign) in [(0.3, 1.0), (0.0, -1.0), (0.97, -1.0), (-0.5, 1.0)] {
                // the switch points of the step's branch: loading (z du >= 0) or unloading
                let k = if z0 * sign >= 0.0 {
                    nu * bw.n
                } else {
                    bw.stiffness(nu)
                };
                let resolved = H_MAX.min(1.0 / k);
                let edges: Vec<f64> = (1..=MAX_SUBSTEPS as usize)
                    .map(|j| j as f64 * resolved * bw.uy)
                    .collect();
                for &e in &edges {
                    let du = sign * e;
                    let (a, b) = (
                        bw.step(z0, du * (1.0 - 1e-9), nu),
                        bw.step(z0, du * (1.0 + 1e-9), nu),
                    );
                    let allowed = 2.0 * bw.beta * 2e-9 * e / bw.uy + 1e-13;
                    assert!(
                        (a - b).abs() <= allowed,
                        "z0 {z0}, du {du}: jump {} > {allowed}",
                        (a - b).abs()
                    );
                }
            }
        }
    }

    /// One huge step (100 000 u_y) with a stiff exponent lands on the saturated value.
    #[test]
    fn stiff_huge_steps_are_stable() {
        let bw = BoucWen {
            uy: 1e-6,
            n: 20.0,
            beta: 0.5,
        };
        let z = bw.step(0.0, 0.1, 1.0);
        assert!((z - 1.0).abs() < 1e-6, "{z}");
        let z = bw.step(z, -0.2, 1.0);
        assert!((z + 1.0).abs() < 1e-6, "{z}");
        // with degradation the saturated value is nu^(-1/n)
        let z = bw.step(0.0, 0.1, 1.5);
        assert!((z - 1.5f64.powf(-1.0 / 20.0)).abs() < 1e-6);
    }
}

#[cfg(test)]
mod extreme {
    use super::*;

    /// Extreme shapes and random histories with steps from 1e-6 to 1e4 u_y: z stays finite and
    /// within its saturation bound, and a tiny-step run and a coarse run end in agreement where
    /// both saturate.
    #[test]
    fn extreme_parameters_and_steps_stay_bounded() {
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for &(n, beta, uy) in &[
            (1.0, 0.5, 1e-8),
            (50.0, 0.5, 1e-3),
            (50.0, 5.0, 1e-7),
            (2.0, 60.0, 1e-3),
            (1.0, 5.0, 10.0),
            (3.7, 0.5, 1e-5),
        ] {
            let bw = BoucWen { uy, n, beta };
            for nu in [1.0f64, 3.0, 100.0] {
                let sat = nu.powf(-1.0 / n);
                let mut z = 0.0;
                for _ in 0..3000 {
                    let scale = 10f64.powf(-6.0 + 10.0 * rnd());
                    let du = (rnd() - 0.5) * scale * uy;
                    z = bw.step(z, du, nu);
                    assert!(z.is_finite(), "n {n} beta {beta} uy {uy}: z {z}");
                    assert!(z.abs() <= sat * (1.0 + 1e-12), "n {n}: |z| {z} > {sat}");
                }
                // a long monotone push saturates whatever the step
                let z1 = bw.step(z, 1e4 * uy, nu);
                assert!(
                    (z1 - sat).abs() < 1e-6 * sat.max(1e-300) + 1e-9,
                    "n {n} nu {nu}: {z1} vs {sat}"
                );
            }
        }
    }

    #[test]
    fn cached_saturation_is_the_power_to_round_off() {
        // nu creeping up in steps from 1e-9 to 1e-2 (the anchor moves only past 1e-2), and
        // jumping back down: the cache follows nu^(-1/n) to a few ulp throughout
        for n in [1.0, 2.0, 5.3, 8.0] {
            let mut cache = Saturation::default();
            let mut nu = 1.0;
            for k in 0..4000 {
                nu += 10f64.powf(-9.0 + 7.0 * ((k % 97) as f64 / 96.0));
                if k % 1000 == 999 {
                    nu = 1.0 + 0.5 * (nu - 1.0);
                }
                let exact = nu.powf(-1.0 / n);
                let cached = cache.at(nu, n);
                assert!(
                    (cached - exact).abs() <= 4.0 * f64::EPSILON * exact,
                    "n = {n}, nu = {nu}: {cached} against {exact}"
                );
            }
        }
    }
}
