//! Levenberg-Marquardt for a small least-squares problem min_w |r(w)|^2, the local stage of the
//! shape identification (fit/src/nonlinear.rs).
//!
//! ```text
//! (J^T J + lambda diag(J^T J)) dw = -J^T r,   accepted when |r(w + dw)|^2 < |r(w)|^2
//! ```
//!
//! J by forward differences (step `H` in w: one evaluation a column). Marquardt's diagonal
//! scaling makes the step independent of each coordinate's units; lambda follows Nielsen's
//! schedule: after an accepted step lambda *= max(1/3, 1 - (2 rho - 1)^3), rho the actual over
//! the model's decrease, after a rejected one lambda *= nu, nu doubling. Against the simplex this is
//! the right tool once the basin is known: the problem is a sum of squares, the Gauss-Newton
//! model of it is good near the optimum, and it converges in tens of Jacobians where the
//! simplex, in eight dimensions, needs hundreds of evaluations and still creeps.

use nalgebra::{DMatrix, DVector};

/// Forward-difference step in w (sigmoid coordinates: 1e-6 of a logit).
const H: f64 = 1e-6;
/// Converged when an accepted step lowers the cost by less than this fraction.
const GAIN_TOL: f64 = 1e-8;

/// Minimize |r(w)|^2 from `w0` with at most `max_jacobians` Jacobians; returns w and its cost.
/// A residual vector with a non-finite entry counts as an infinite cost (the step is refused).
pub fn minimize(
    r: impl Fn(&[f64]) -> Vec<f64>,
    w0: &[f64],
    max_jacobians: usize,
) -> (Vec<f64>, f64) {
    let cost = |v: &[f64]| -> f64 {
        let s: f64 = v.iter().map(|x| x * x).sum();
        if s.is_finite() {
            s
        } else {
            f64::INFINITY
        }
    };
    let d = w0.len();
    let mut w = w0.to_vec();
    let mut res = r(&w);
    let mut c = cost(&res);
    if !c.is_finite() || d == 0 {
        return (w, c);
    }
    let (mut lambda, mut nu) = (1e-3, 2.0);
    for _ in 0..max_jacobians {
        let mut j = DMatrix::zeros(res.len(), d);
        for k in 0..d {
            let mut a = w.clone();
            a[k] += H;
            let ra = r(&a);
            for i in 0..res.len() {
                j[(i, k)] = (ra[i] - res[i]) / H;
            }
        }
        if !j.iter().all(|x| x.is_finite()) {
            break;
        }
        let jtj = j.transpose() * &j;
        let g = j.transpose() * DVector::from_column_slice(&res);
        // Marquardt's scale: the diagonal of J^T J, floored so a flat coordinate stays damped
        let floor = 1e-12 * jtj.diagonal().max().max(1e-300);
        let scale = jtj.diagonal().map(|x| x.max(floor));
        let mut accepted = false;
        while lambda < 1e10 {
            let mut a = jtj.clone();
            for k in 0..d {
                a[(k, k)] += lambda * scale[k];
            }
            let Some(step) = a.cholesky().map(|ch| ch.solve(&(-&g))) else {
                lambda *= nu;
                nu *= 2.0;
                continue;
            };
            let trial: Vec<f64> = w.iter().zip(step.iter()).map(|(x, s)| x + s).collect();
            let rt = r(&trial);
            let ct = cost(&rt);
            // the Gauss-Newton model's decrease of |r|^2: -g.dw + lambda dw.D.dw
            let predicted = -g.dot(&step) + lambda * step.component_mul(&step).dot(&scale);
            if ct < c && predicted > 0.0 {
                let rho = (c - ct) / predicted;
                let gain = (c - ct) / c;
                w = trial;
                res = rt;
                c = ct;
                lambda *= (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0);
                lambda = lambda.max(1e-12);
                nu = 2.0;
                accepted = true;
                if gain < GAIN_TOL {
                    return (w, c);
                }
                break;
            }
            lambda *= nu;
            nu *= 2.0;
        }
        if !accepted {
            break;
        }
    }
    (w, c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fits_an_exponential_decay_to_its_exact_parameters() {
        // y = a exp(-b t) sampled without noise: the minimum is (a, b) with zero cost
        let t: Vec<f64> = (0..40).map(|k| k as f64 * 0.1).collect();
        let (a, b) = (2.5, 1.3);
        let r = |w: &[f64]| -> Vec<f64> {
            t.iter()
                .map(|&t| w[0] * (-w[1] * t).exp() - a * (-b * t).exp())
                .collect()
        };
        let (w, c) = minimize(r, &[1.0, 0.2], 100);
        assert!(c < 1e-20, "cost {c}");
        assert!((w[0] - a).abs() < 1e-8 && (w[1] - b).abs() < 1e-8, "{w:?}");
    }

    #[test]
    fn the_rosenbrock_valley_is_followed_to_its_minimum() {
        let r = |w: &[f64]| vec![10.0 * (w[1] - w[0] * w[0]), 1.0 - w[0]];
        let (w, c) = minimize(r, &[-1.2, 1.0], 200);
        assert!(c < 1e-16 && (w[0] - 1.0).abs() < 1e-7, "{w:?} {c}");
    }

    #[test]
    fn a_non_finite_start_is_returned_unchanged() {
        let (w, c) = minimize(|_| vec![f64::NAN], &[0.5], 10);
        assert_eq!(w, vec![0.5]);
        assert!(c.is_infinite());
    }
}
