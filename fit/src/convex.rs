//! Convex stage: Pi_SD and the Phi_u coefficients by constrained least squares (clarabel).
//!
//! With the hysteretic variable z_k of every sample given (saturated sgn(v) at first, then the
//! Bouc-Wen prediction), the law is linear in a_j = Pi_SD c_j:
//!
//! ```text
//! F_k / (P(p) R^2) = M_k z_k sum_j a_j B_j(|u_k| / (R x_max)),   P(p) = p_ref (p / p_ref)^alpha
//! ```
//!
//! (M_k z_k is the law's hysteretic factor, given; alpha and p_ref are the law's.)
//!
//! with B_j the Bernstein basis. Minimize the weighted squared error (each case weighs 1 in
//! total, each published peak `peak_weight`) plus a small second-difference smoothing, subject to
//! a_0 > 0 (Pi_SD > 0) and a_{j+1} >= a_j (Phi_u nondecreasing). Then Pi_SD = a_0 and
//! c_j = a_j / a_0, so Phi_u(0) = 1.

use crate::data::{Case, Peak};
use crate::law::DamperLaw;
use crate::phi::{bernstein_basis, Phi};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};

pub struct StrengthFit {
    pub pi_sd: f64,
    pub phi: Phi,
    /// The toward-centre branch (with `direction`).
    pub phi_toward: Option<Phi>,
    /// Largest violation of the QP's constraints in the solution (should be ~0).
    pub constraint_violation: f64,
}

/// Fit Pi_SD and Phi_u given the hysteretic factor M z for every sample of every case
/// (`z[c][k]`); at the published peaks (first-cycle peaks) z is saturated and M is that after
/// a travel u0. `law` gives alpha, p_ref and M. With `direction`, two branches: the samples
/// moving away from the centre (u z >= 0) fit `phi` (nondecreasing), those returning fit
/// `phi_toward` (>= 0), both 1 at u = 0 (one shared a_0 = Pi_SD). `smoothing` weighs the
/// second differences of the coefficients against the data (relative to the normal matrix's
/// mean diagonal): it keeps Phi_u from inventing a spike at the stroke end.
#[allow(clippy::too_many_arguments)]
pub fn fit_strength(
    cases: &[Case],
    z: &[Vec<f64>],
    peaks: &[Peak],
    law: &DamperLaw,
    peak_weight: f64,
    degree: usize,
    x_max: f64,
    direction: bool,
    smoothing: f64,
) -> Result<StrengthFit, String> {
    let m = degree + 1;
    let branches = if direction { 2 } else { 1 };
    let nx = m * branches;
    let mut ata = DMatrix::<f64>::zeros(nx, nx);
    let mut aty = DVector::<f64>::zeros(nx);
    // one sample: basis values b on branch `toward`, factor zk, target y, weight w
    let mut add = |b: &[f64], toward: bool, zk: f64, y: f64, w: f64| {
        let off = if toward && direction { m } else { 0 };
        for i in 0..m {
            aty[off + i] += w * b[i] * zk * y;
            for j in 0..m {
                ata[(off + i, off + j)] += w * b[i] * b[j] * zk * zk;
            }
        }
    };
    let mut rows = 0;
    for (c, zc) in cases.iter().zip(z) {
        let scale = law.pressure_scale(c.conditions.pressure) * c.conditions.radius.powi(2);
        let w = 1.0 / c.u.len().max(1) as f64;
        for ((u, f), zk) in c.u.iter().zip(&c.f).zip(zc) {
            let b = bernstein_basis(degree, u.abs() / c.conditions.radius / x_max);
            add(&b, u * zk < 0.0, *zk, f / scale, w);
            rows += 1;
        }
    }
    for p in peaks {
        let scale = law.pressure_scale(p.conditions.pressure) * p.conditions.radius.powi(2);
        let b = bernstein_basis(degree, p.u0 / p.conditions.radius / x_max);
        let z_peak = law.memory(&p.conditions).first_stroke_factor(p.u0);
        add(&b, false, z_peak, p.force / scale, peak_weight);
        rows += 1;
    }
    if rows == 0 {
        return Err("calibrate: no data (give DEM runs, loop CSVs or peaks)".into());
    }
    // smoothing: lambda sum (a_{j+1} - 2 a_j + a_{j-1})^2 per branch, lambda relative to the
    // data's scale
    let lambda = smoothing * ata.trace().max(1e-300);
    for off in (0..branches).map(|b| b * m) {
        for j in 1..m.saturating_sub(1) {
            let idx = [off + j - 1, off + j, off + j + 1];
            let coef = [1.0, -2.0, 1.0];
            for a in 0..3 {
                for b in 0..3 {
                    ata[(idx[a], idx[b])] += lambda * coef[a] * coef[b];
                }
            }
        }
    }
    // clarabel: min 1/2 x'Px + q'x  s.t. Gx + s = b, s in K
    let p_mat = CscMatrix::from(&to_rows(&ata));
    let q: Vec<f64> = aty.iter().map(|v| -v).collect();
    let mut g: Vec<Vec<f64>> = Vec::new();
    let mut b = Vec::new();
    let row = |pairs: &[(usize, f64)]| {
        let mut r = vec![0.0; nx];
        for &(i, v) in pairs {
            r[i] = v;
        }
        r
    };
    // the shared a_0 of the two branches: b_0 - a_0 = 0 (zero cone, first)
    let zeros = if direction { 1 } else { 0 };
    if direction {
        g.push(row(&[(m, 1.0), (0, -1.0)]));
        b.push(0.0);
    }
    // a_0 >= eps: -a_0 + s = -eps
    g.push(row(&[(0, -1.0)]));
    b.push(-1e-9);
    // away branch nondecreasing: a_j - a_{j+1} <= 0
    for j in 0..m - 1 {
        g.push(row(&[(j, 1.0), (j + 1, -1.0)]));
        b.push(0.0);
    }
    // toward branch >= 0
    if direction {
        for j in 1..m {
            g.push(row(&[(m + j, -1.0)]));
            b.push(0.0);
        }
    }
    let a_mat = CscMatrix::from(&g);
    let mut cones = Vec::new();
    if zeros > 0 {
        cones.push(SupportedConeT::ZeroConeT(zeros));
    }
    cones.push(SupportedConeT::NonnegativeConeT(g.len() - zeros));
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
    let mut c: Vec<f64> = a[..m].iter().map(|v| v / pi).collect();
    // clean round-off so the stored Phi is exactly normalized and monotone
    c[0] = 1.0;
    for j in 1..m {
        c[j] = c[j].max(c[j - 1]);
    }
    let phi_toward = direction.then(|| {
        let mut t: Vec<f64> = a[m..].iter().map(|v| (v / pi).max(0.0)).collect();
        viol = viol.max((a[m] - a[0]).abs() / pi);
        t[0] = 1.0;
        Phi {
            x_max,
            coefficients: t,
        }
    });
    Ok(StrengthFit {
        pi_sd: pi,
        phi: Phi {
            x_max,
            coefficients: c,
        },
        phi_toward,
        constraint_violation: viol,
    })
}

fn to_rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}
