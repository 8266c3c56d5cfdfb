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

    /// Fast evaluation into a caller's scratch buffer (no allocation), for the law's hot loop.
    #[inline]
    pub fn eval_with(&self, x: f64, scratch: &mut [f64]) -> f64 {
        let m = self.coefficients.len();
        if m == 1 {
            return self.coefficients[0];
        }
        let t = (x.abs() / self.x_max).min(1.0);
        let b = &mut scratch[..m];
        b.copy_from_slice(&self.coefficients);
        for r in 1..m {
            for k in 0..m - r {
                b[k] = b[k] * (1.0 - t) + b[k + 1] * t;
            }
        }
        b[0]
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
        if self.coefficients.is_empty() || self.coefficients.len() > 40 {
            return Err(format!("{name}.coefficients: give 1 to 40 coefficients"));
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
        let mut scratch = [0.0; 8];
        for k in 0..200 {
            let x = k as f64 * 0.01;
            let v = phi.eval(x);
            assert!(v >= last - 1e-12);
            assert!((v - phi.eval_with(x, &mut scratch)).abs() < 1e-14);
            let direct: f64 = bernstein_basis(4, x / 2.0)
                .iter()
                .zip(&phi.coefficients)
                .map(|(b, c)| b * c)
                .sum();
            assert!((v - direct).abs() < 1e-12);
            last = v;
        }
    }
}
