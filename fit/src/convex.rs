//! Convex stage: Pi_SD and the Phi_u coefficients by constrained least squares (clarabel).
//!
//! With the hysteretic variable z_k of every sample given (saturated sgn(v) at first, then the
//! Bouc-Wen prediction), the law is linear in a_j = Pi_SD c_j:
//!
//! ```text
//! F_k / (p R^2) = z_k sum_j a_j B_j(|u_k| / (R x_max))
//! ```
//!
//! with B_j the Bernstein basis. Minimize the weighted squared error (each case weighs 1 in
//! total, each published peak `peak_weight`) plus a small second-difference smoothing, subject to
//! a_0 > 0 (Pi_SD > 0) and a_{j+1} >= a_j (Phi_u nondecreasing). Then Pi_SD = a_0 and
//! c_j = a_j / a_0, so Phi_u(0) = 1.

use crate::data::{Case, Peak};
use crate::phi::{bernstein_basis, Phi};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};

pub struct StrengthFit {
    pub pi_sd: f64,
    pub phi: Phi,
    /// Largest violation of the QP's constraints in the solution (should be ~0).
    pub constraint_violation: f64,
}

/// Fit Pi_SD and Phi_u given z for every sample of every case (`z[c][k]`) and the value of z at
/// the published peaks (`z_peak`, the saturated value).
pub fn fit_strength(
    cases: &[Case],
    z: &[Vec<f64>],
    peaks: &[Peak],
    z_peak: f64,
    peak_weight: f64,
    degree: usize,
    x_max: f64,
) -> Result<StrengthFit, String> {
    let m = degree + 1;
    let mut ata = DMatrix::<f64>::zeros(m, m);
    let mut aty = DVector::<f64>::zeros(m);
    let mut add = |row: &[f64], y: f64, w: f64| {
        for i in 0..m {
            aty[i] += w * row[i] * y;
            for j in 0..m {
                ata[(i, j)] += w * row[i] * row[j];
            }
        }
    };
    let mut rows = 0;
    for (c, zc) in cases.iter().zip(z) {
        let scale = c.conditions.pressure * c.conditions.radius.powi(2);
        let w = 1.0 / c.u.len().max(1) as f64;
        for ((u, f), zk) in c.u.iter().zip(&c.f).zip(zc) {
            let b = bernstein_basis(degree, u.abs() / c.conditions.radius / x_max);
            let row: Vec<f64> = b.iter().map(|v| v * zk).collect();
            add(&row, f / scale, w);
            rows += 1;
        }
    }
    for p in peaks {
        let scale = p.conditions.pressure * p.conditions.radius.powi(2);
        let b = bernstein_basis(degree, p.u0 / p.conditions.radius / x_max);
        let row: Vec<f64> = b.iter().map(|v| v * z_peak).collect();
        add(&row, p.force / scale, peak_weight);
        rows += 1;
    }
    if rows == 0 {
        return Err("calibrate: no data (give DEM runs, loop CSVs or peaks)".into());
    }
    // smoothing: lambda sum (a_{j+1} - 2 a_j + a_{j-1})^2, lambda relative to the data's scale
    let lambda = 1e-6 * ata.trace().max(1e-300);
    for j in 1..m.saturating_sub(1) {
        let idx = [j - 1, j, j + 1];
        let coef = [1.0, -2.0, 1.0];
        for a in 0..3 {
            for b in 0..3 {
                ata[(idx[a], idx[b])] += lambda * coef[a] * coef[b];
            }
        }
    }
    // clarabel: min 1/2 x'Px + q'x  s.t. Gx + s = b, s >= 0
    let p_mat = CscMatrix::from(&to_rows(&ata));
    let q: Vec<f64> = aty.iter().map(|v| -v).collect();
    let mut g = vec![vec![0.0; m]; m];
    let mut b = vec![0.0; m];
    // a_0 >= eps: -a_0 + s = -eps
    g[0][0] = -1.0;
    b[0] = -1e-9;
    // a_j - a_{j+1} <= 0
    for j in 0..m - 1 {
        g[j + 1][j] = 1.0;
        g[j + 1][j + 1] = -1.0;
    }
    let a_mat = CscMatrix::from(&g);
    let cones = [SupportedConeT::NonnegativeConeT(m)];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .build()
        .map_err(|e| format!("clarabel settings: {e:?}"))?;
    let mut solver = DefaultSolver::new(&p_mat, &q, &a_mat, &b, &cones, settings)
        .map_err(|e| format!("clarabel: {e:?}"))?;
    solver.solve();
    if solver.solution.status != SolverStatus::Solved
        && solver.solution.status != SolverStatus::AlmostSolved
    {
        return Err(format!(
            "calibrate: the strength QP did not solve ({:?})",
            solver.solution.status
        ));
    }
    let a = solver.solution.x.clone();
    let mut viol: f64 = (-a[0]).max(0.0);
    for j in 0..m - 1 {
        viol = viol.max(a[j] - a[j + 1]);
    }
    let pi = a[0].max(1e-300);
    let mut c: Vec<f64> = a.iter().map(|v| v / pi).collect();
    // clean round-off so the stored Phi is exactly normalized and monotone
    c[0] = 1.0;
    for j in 1..m {
        c[j] = c[j].max(c[j - 1]);
    }
    Ok(StrengthFit {
        pi_sd: pi,
        phi: Phi {
            x_max,
            coefficients: c,
        },
        constraint_violation: viol,
    })
}

fn to_rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}
