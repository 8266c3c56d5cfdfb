//! Parameter uncertainty from the Jacobian J of the scaled force residuals r (n samples, p
//! parameters), by the SVD (faer):
//!
//! ```text
//! J D = U S V^T,   D = diag(1 / |J_k|)          (columns to unit length: a scale-free rank)
//! cov = s^2 (n / n_eff) D V S^-2 V^T D,         s^2 = r.r / (n - p)
//! ```
//!
//! over the singular values above `RANK_TOL` times the largest; a direction below it is not
//! identifiable from the data and is named by the parameter that dominates it. Loop samples
//! are serially correlated (a residual follows its neighbour), so the n samples carry the
//! information of fewer independent ones: per case, with lag-1 autocorrelation rho of its
//! residuals, n_eff = sum_c n_c (1 - rho_c) / (1 + rho_c) (the AR(1) effective sample size),
//! and the covariance grows by n / n_eff.

use faer::Mat;
use nalgebra::DMatrix;

/// Singular values below this fraction of the largest span unidentifiable directions.
pub const RANK_TOL: f64 = 1e-7;

pub struct Uncertainty {
    /// Standard error per parameter (None: in an unidentifiable direction).
    pub std_errors: Vec<Option<f64>>,
    pub correlations: Vec<Vec<f64>>,
    /// Rank of the column-scaled Jacobian.
    pub rank: usize,
    /// The parameter that dominates each unidentifiable direction.
    pub unidentifiable: Vec<String>,
    /// n / n_eff: the covariance inflation for serially correlated residuals.
    pub inflation: f64,
}

/// Lag-1 autocorrelation of a residual series, in [0, 0.999].
fn lag1(r: &[f64]) -> f64 {
    if r.len() < 3 {
        return 0.0;
    }
    let mean = r.iter().sum::<f64>() / r.len() as f64;
    let var: f64 = r.iter().map(|x| (x - mean).powi(2)).sum();
    if var <= 0.0 {
        return 0.0;
    }
    let cov: f64 = r.windows(2).map(|w| (w[0] - mean) * (w[1] - mean)).sum();
    (cov / var).clamp(0.0, 0.999)
}

/// The AR(1) effective sample size of residual series (one per case).
pub fn effective_samples(cases: &[&[f64]]) -> f64 {
    cases
        .iter()
        .map(|r| {
            let rho = lag1(r);
            r.len() as f64 * (1.0 - rho) / (1.0 + rho)
        })
        .sum()
}

/// Uncertainty of the parameters `names` from the Jacobian `j` of the residuals, whose
/// per-case series are `cases` (their concatenation is the residual vector).
pub fn from_jacobian(j: &DMatrix<f64>, cases: &[&[f64]], names: &[String]) -> Uncertainty {
    let (n, p) = (j.nrows(), j.ncols());
    let scale: Vec<f64> = (0..p)
        .map(|k| {
            let norm = j.column(k).norm();
            if norm > 0.0 && norm.is_finite() {
                1.0 / norm
            } else {
                0.0
            }
        })
        .collect();
    let js = Mat::<f64>::from_fn(n, p, |i, k| j[(i, k)] * scale[k]);
    let rss: f64 = cases.iter().flat_map(|r| r.iter()).map(|x| x * x).sum();
    let s2 = rss / (n as f64 - p as f64).max(1.0);
    let n_eff = effective_samples(cases).max(p as f64 + 1.0);
    let inflation = (n as f64 / n_eff).max(1.0);
    let none = || Uncertainty {
        std_errors: vec![None; p],
        correlations: vec![vec![0.0; p]; p],
        rank: 0,
        unidentifiable: names.to_vec(),
        inflation,
    };
    let Ok(svd) = js.thin_svd() else {
        return none();
    };
    let s: Vec<f64> = (0..p).map(|k| svd.S()[k]).collect();
    let v = svd.V();
    let s_max = s.iter().cloned().fold(0.0, f64::max);
    if !(s_max > 0.0 && s_max.is_finite()) {
        return none();
    }
    let kept: Vec<usize> = (0..p).filter(|&k| s[k] > RANK_TOL * s_max).collect();
    let mut unidentifiable = Vec::new();
    let mut weak = vec![false; p];
    for k in (0..p).filter(|k| !kept.contains(k)) {
        let dominant = (0..p)
            .max_by(|&a, &b| v[(a, k)].abs().total_cmp(&v[(b, k)].abs()))
            .unwrap_or(0);
        weak[dominant] = true;
        unidentifiable.push(names[dominant].clone());
    }
    // cov = s2 inflation D V_r S_r^-2 V_r^T D
    let mut cov = vec![vec![0.0; p]; p];
    for a in 0..p {
        for b in 0..p {
            let sum: f64 = kept
                .iter()
                .map(|&k| v[(a, k)] * v[(b, k)] / (s[k] * s[k]))
                .sum();
            cov[a][b] = s2 * inflation * scale[a] * scale[b] * sum;
        }
    }
    let std_errors: Vec<Option<f64>> = (0..p)
        .map(|a| (!weak[a] && scale[a] > 0.0).then(|| cov[a][a].max(0.0).sqrt()))
        .collect();
    let correlations = (0..p)
        .map(|a| {
            (0..p)
                .map(|b| {
                    let d = (cov[a][a] * cov[b][b]).sqrt();
                    if d > 0.0 {
                        cov[a][b] / d
                    } else {
                        0.0
                    }
                })
                .collect()
        })
        .collect();
    Uncertainty {
        std_errors,
        correlations,
        rank: kept.len(),
        unidentifiable,
        inflation,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A straight-line fit y = a + b x with independent noise: the SVD's standard errors are
    /// the textbook ones, sigma sqrt((X'X)^-1); a duplicated column is named unidentifiable.
    #[test]
    fn line_fit_errors_and_a_dependent_column() {
        let n = 50;
        let x: Vec<f64> = (0..n).map(|k| k as f64 / n as f64).collect();
        // alternating residuals: lag-1 autocorrelation negative, clamped to 0 (no inflation)
        let r: Vec<f64> = (0..n)
            .map(|k| if k % 2 == 0 { 0.1 } else { -0.1 })
            .collect();
        let j = DMatrix::from_fn(n, 2, |i, k| if k == 0 { 1.0 } else { x[i] });
        let names = vec!["a".to_string(), "b".to_string()];
        let u = from_jacobian(&j, &[&r], &names);
        assert_eq!(u.rank, 2);
        assert_eq!(u.inflation, 1.0);
        let xtx = j.transpose() * &j;
        let inv = xtx.try_inverse().unwrap();
        let s2 = 0.01 * n as f64 / (n as f64 - 2.0);
        for k in 0..2 {
            let want = (s2 * inv[(k, k)]).sqrt();
            let got = u.std_errors[k].unwrap();
            assert!((got - want).abs() < 1e-9 * want, "{got} {want}");
        }
        // b duplicated: rank 2 of 3, one direction unidentifiable
        let j3 = DMatrix::from_fn(n, 3, |i, k| if k == 0 { 1.0 } else { x[i] });
        let names3 = vec!["a".into(), "b".into(), "b2".into()];
        let u3 = from_jacobian(&j3, &[&r], &names3);
        assert_eq!(u3.rank, 2);
        assert_eq!(u3.unidentifiable.len(), 1);
        assert!(u3.unidentifiable[0].starts_with('b'));
    }

    /// Smooth (strongly autocorrelated) residuals carry fewer independent samples.
    #[test]
    fn correlated_residuals_inflate_the_covariance() {
        let r: Vec<f64> = (0..400).map(|k| (k as f64 * 0.02).sin()).collect();
        let n_eff = effective_samples(&[&r]);
        assert!(n_eff < 10.0, "{n_eff}");
        let white: Vec<f64> = (0..400)
            .map(|k| ((k * 7919 % 401) as f64 / 401.0) - 0.5)
            .collect();
        assert!(effective_samples(&[&white]) > 200.0);
    }
}
