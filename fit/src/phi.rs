//! Phi_u: the stroke function of the damper law, a Bernstein polynomial in x = |u|/R on
//! [0, x_max] with nondecreasing coefficients (so Phi_u is nondecreasing in |u|) and c_0 = 1
//! (so Phi_u(0) = 1 and Pi_SD alone carries the strength). Beyond x_max it stays at c_m.

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Phi {
    /// Upper end of the polynomial's domain in x = |u|/R.
    pub x_max: f64,
    /// Bernstein coefficients c_0 = 1 <= c_1 <= ... <= c_m.
    pub coefficients: Vec<f64>,
}

/// Binomial coefficients C(m, k) for k = 0..=m.
fn binomials(m: usize) -> Vec<f64> {
    let mut c = vec![1.0; m + 1];
    for k in 1..=m {
        c[k] = c[k - 1] * (m + 1 - k) as f64 / k as f64;
    }
    c
}

/// The m + 1 Bernstein basis values at t in [0, 1].
pub fn bernstein_basis(m: usize, t: f64) -> Vec<f64> {
    let t = t.clamp(0.0, 1.0);
    let b = binomials(m);
    (0..=m)
        .map(|k| b[k] * t.powi(k as i32) * (1.0 - t).powi((m - k) as i32))
        .collect()
}

impl Phi {
    /// Phi_u = 1 everywhere: the stroke-independent law (a plain Bouc-Wen damper).
    pub fn constant() -> Phi {
        Phi {
            x_max: 1.0,
            coefficients: vec![1.0],
        }
    }

    /// Phi_u(x), x = |u|/R >= 0 (de Casteljau: stable for any degree).
    pub fn eval(&self, x: f64) -> f64 {
        let t = (x.abs() / self.x_max).min(1.0);
        let mut b = self.coefficients.clone();
        let m = b.len();
        for r in 1..m {
            for k in 0..m - r {
                b[k] = b[k] * (1.0 - t) + b[k + 1] * t;
            }
        }
        b[0]
    }

    /// The evaluator of the law's hot loop (see [`PhiEval`]).
    pub fn evaluator(&self) -> PhiEval {
        PhiEval::new(self)
    }

    /// Checks a law file's Phi: finite, c_0 = 1, nondecreasing, x_max > 0.
    pub fn validate(&self) -> Result<(), String> {
        self.validate_as("phi", true)
    }

    /// The checks of [`Phi::validate`] for the field `name`; the toward-centre branch of a
    /// direction-dependent law need not grow with |u| (`nondecreasing` false), only stay >= 0.
    pub fn validate_as(&self, name: &str, nondecreasing: bool) -> Result<(), String> {
        if !(self.x_max.is_finite() && self.x_max > 0.0) {
            return Err(format!(
                "{name}.x_max = {}: must be a finite number > 0",
                self.x_max
            ));
        }
        if self.coefficients.is_empty() || self.coefficients.len() > MAX_COEFFICIENTS {
            return Err(format!(
                "{name}.coefficients: give 1 to {MAX_COEFFICIENTS} coefficients"
            ));
        }
        if self.coefficients.iter().any(|c| !c.is_finite()) {
            return Err(format!(
                "{name}.coefficients: every coefficient must be finite"
            ));
        }
        if (self.coefficients[0] - 1.0).abs() > 1e-9 {
            return Err(format!(
                "{name}.coefficients[0] = {}: must be 1 (Phi_u(0) = 1 normalizes the law)",
                self.coefficients[0]
            ));
        }
        if nondecreasing && self.coefficients.windows(2).any(|w| w[1] < w[0] - 1e-9) {
            return Err(format!(
                "{name}.coefficients: must be nondecreasing (Phi_u grows with |u|)"
            ));
        }
        if self.coefficients.iter().any(|&c| c < 0.0) {
            return Err(format!(
                "{name}.coefficients: must be >= 0 (a force opposing the motion)"
            ));
        }
        Ok(())
    }
}

/// Most Bernstein coefficients a law file may give (checked by [`Phi::validate`]).
pub const MAX_COEFFICIENTS: usize = 40;

/// Phi_u prepared for the law's hot loop: O(m) per evaluation, no allocation.
///
/// With b_k = c_k C(m, k) and s = t / (1 - t),
/// Phi = sum_k c_k C(m,k) t^k (1-t)^(m-k) = (1-t)^m sum_k b_k s^k (Horner in s) for t <= 1/2,
/// and t^m sum_k b_k (1/s)^(m-k) (Horner in 1/s from the other end) for t > 1/2 (Volk and
/// Schumaker's scheme). Both variables are <= 1 and the b_k >= 0 (validated), so every term is
/// positive: no cancellation, the accuracy of de Casteljau at m multiplications instead of
/// m^2 / 2.
#[derive(Clone, Debug)]
pub struct PhiEval {
    x_max: f64,
    /// b_k = c_k C(m, k), k = 0..=m (the first `len` entries).
    scaled: [f64; MAX_COEFFICIENTS],
    len: usize,
}

impl PhiEval {
    pub fn new(phi: &Phi) -> PhiEval {
        let len = phi.coefficients.len().min(MAX_COEFFICIENTS);
        let mut scaled = [0.0; MAX_COEFFICIENTS];
        let c = binomials(len.max(1) - 1);
        for k in 0..len {
            scaled[k] = phi.coefficients[k] * c[k];
        }
        PhiEval {
            x_max: phi.x_max,
            scaled,
            len,
        }
    }

    /// Phi_u(x), x = |u|/R (held at c_m beyond x_max).
    #[inline]
    pub fn eval(&self, x: f64) -> f64 {
        let b = &self.scaled[..self.len];
        if b.len() <= 1 {
            return b.first().copied().unwrap_or(1.0);
        }
        let m = (b.len() - 1) as i32;
        let t = (x.abs() / self.x_max).min(1.0);
        if t <= 0.5 {
            let s = t / (1.0 - t);
            let h = b.iter().rev().fold(0.0, |acc, &bk| acc * s + bk);
            h * (1.0 - t).powi(m)
        } else {
            let s = (1.0 - t) / t;
            let h = b.iter().fold(0.0, |acc, &bk| acc * s + bk);
            h * t.powi(m)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bernstein_partition_of_unity_and_monotone() {
        for m in [1, 3, 8] {
            let s: f64 = bernstein_basis(m, 0.37).iter().sum();
            assert!((s - 1.0).abs() < 1e-12);
        }
        let phi = Phi {
            x_max: 2.0,
            coefficients: vec![1.0, 1.2, 1.2, 2.0, 3.5],
        };
        assert!((phi.eval(0.0) - 1.0).abs() < 1e-12);
        assert!((phi.eval(2.0) - 3.5).abs() < 1e-12);
        assert_eq!(phi.eval(5.0), phi.eval(2.0));
        let mut last = 0.0;
        let fast = phi.evaluator();
        for k in 0..=250 {
            let x = k as f64 * 0.01;
            let v = phi.eval(x);
            assert!(v >= last - 1e-12);
            assert!((v - fast.eval(x)).abs() < 1e-14, "x = {x}");
            let direct: f64 = bernstein_basis(4, x / 2.0)
                .iter()
                .zip(&phi.coefficients)
                .map(|(b, c)| b * c)
                .sum();
            assert!((v - direct).abs() < 1e-12);
            last = v;
        }
    }

    #[test]
    fn fast_evaluator_matches_de_casteljau_at_every_degree() {
        for m in [1usize, 2, 6, 12, 39] {
            let coefficients: Vec<f64> = (0..=m)
                .map(|k| 1.0 + (k as f64 * 0.7).sin().abs() * k as f64)
                .scan(0.0f64, |top, c| {
                    *top = top.max(c);
                    Some(*top)
                })
                .collect();
            let phi = Phi {
                x_max: 1.7,
                coefficients,
            };
            let fast = phi.evaluator();
            for k in 0..=400 {
                let x = k as f64 * 0.005;
                let (a, b) = (phi.eval(x), fast.eval(x));
                assert!(
                    (a - b).abs() <= 1e-13 * a,
                    "m = {m}, x = {x}: {a} against {b}"
                );
            }
        }
        assert_eq!(Phi::constant().evaluator().eval(0.3), 1.0);
    }
}
