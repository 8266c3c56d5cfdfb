//! Calibration: alternate the convex stage (Pi_SD, Phi_u) and the nonlinear stage (Bouc-Wen
//! shape, degradation), then report metrics, uncertainties, warnings, the validity envelope and
//! leave-one-case-out validation. The result is a [`LawFile`], the contents of law.json.

use crate::convex::fit_strength;
use crate::data::{Case, Peak};
use crate::law::DamperLaw;
use crate::metrics::Metrics;
use crate::nonlinear::{self, fit_shape, SearchOptions};
use crate::uncertainty;
use crate::validation;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// law.json's schema lives in `crate::lawfile`; these names stay reachable from here.
pub use crate::lawfile::{
    CaseReport, Correlations, LawFile, Parameter, Provenance, Range, Validity, EQUATIONS,
    LAW_VERSION,
};

#[derive(Clone, Debug)]
pub struct Options {
    /// Degree of the Bernstein polynomial Phi_u.
    pub degree: usize,
    /// Weight of each published peak against a whole loop (1: a peak counts like a case).
    pub peak_weight: f64,
    pub seed: u64,
    /// The global swarm of round 0: 16 particles x 20 iterations (320 evaluations). On the
    /// legacy and the isotropic K = 1.5 data its best start never won round 0 against the
    /// starts at n = 1.5, 3, 5; 24 x 30 gave the same full fits and extrapolation rows within
    /// 1.4 points of peak error, at 1.3-1.45 times the user time (2026-12-16).
    pub particles: usize,
    pub swarm_iterations: u64,
    /// Most Jacobians of each Levenberg-Marquardt polish.
    pub polish_jacobians: usize,
    /// Run leave-one-case-out validation.
    pub leave_one_out: bool,
    /// Which extensions of the Makris law to fit.
    pub family: Family,
    /// Weight of Phi_u's second differences (see `convex::fit_strength`).
    pub smoothing: f64,
    /// Fit the published peaks too (else they are scored only: they disagree with the DEM by
    /// up to 50 %, and a law fitted to both follows neither).
    pub fit_peaks: bool,
    /// Refit on p <= 3 MPa to predict the rest, and on the smallest stroke to predict the rest.
    pub extrapolation: bool,
    /// Fit and validate every law family (`validation::variants`), stored in law.json.
    pub variants: bool,
}

/// The law family: the Makris law F = Pi_SD p R^2 Phi_u z with each extension switchable.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Family {
    /// Fit the pressure exponent alpha (else alpha = 1).
    pub alpha: bool,
    /// Fit the virgin-loading memory M(s) (else M = 1).
    pub memory: bool,
    /// Fit Phi_u apart for the strokes away from and towards the centre (else one Phi_u).
    pub direction: bool,
    /// Fit the memory's pressure exponent kappa, a_v (p / p_ref)^(-kappa) (else kappa = 0);
    /// only with `memory`. Absent in law files written before it: off.
    #[serde(default)]
    pub kappa: bool,
    /// Make the memory a territory memory (`DamperLaw::virgin_far_side_over_r`: a peak where
    /// the piston pushes into ground it has not swept, none on swept ground) instead of a
    /// travel memory; only with `memory`. Absent in law files written before it:
    /// off.
    #[serde(default)]
    pub territory: bool,
}

impl Family {
    pub const MAKRIS: Family = Family {
        alpha: false,
        memory: false,
        direction: false,
        kappa: false,
        territory: false,
    };
    /// alpha, memory and direction: the `full` of law files written before kappa.
    pub const FULL: Family = Family {
        alpha: true,
        memory: true,
        direction: true,
        kappa: false,
        territory: false,
    };
    /// Every extension.
    pub const FULL_KAPPA: Family = Family {
        kappa: true,
        ..Family::FULL
    };
    /// The default: the variants table's choice on the nine isotropic K = 1.5 runs
    /// (2026-12-17: held-out NRMSE 0.0384 against 0.0383 for full+kappa, with one parameter
    /// fewer; alpha fits 1.09 and does not lower the held-out error).
    pub const DEFAULT: Family = Family {
        alpha: false,
        ..Family::FULL_KAPPA
    };

    /// Every family: Makris, each extension alone, pairs, ..., all (the variants table's rows);
    /// kappa and territory only with the memory they shape.
    pub fn all() -> Vec<Family> {
        (0..32)
            .map(|k| Family {
                alpha: k & 1 != 0,
                memory: k & 2 != 0,
                direction: k & 4 != 0,
                kappa: k & 8 != 0,
                territory: k & 16 != 0,
            })
            .filter(|f| f.memory || !(f.kappa || f.territory))
            .collect()
    }

    /// The name `calibrate --law` takes: makris, makris+alpha, ..., full, full+kappa.
    pub fn name(self) -> String {
        if self == Family::FULL {
            return "full".into();
        }
        if self == Family::FULL_KAPPA {
            return "full+kappa".into();
        }
        let mut n = String::from("makris");
        for (on, part) in [
            (self.alpha, "+alpha"),
            (self.memory, "+memory"),
            (self.direction, "+direction"),
            (self.kappa, "+kappa"),
            (self.territory, "+territory"),
        ] {
            if on {
                n.push_str(part);
            }
        }
        n
    }

    /// Parameters the family adds to the Makris law (Phi_u's coefficients for direction).
    pub fn extra_parameters(self, degree: usize) -> usize {
        self.alpha as usize
            + 2 * self.memory as usize
            + self.kappa as usize
            + self.territory as usize
            + self.direction as usize * degree
    }

    pub fn parse(s: &str) -> Result<Family, String> {
        Family::all()
            .into_iter()
            .find(|f| f.name() == s)
            .ok_or_else(|| {
                let names: Vec<String> = Family::all().into_iter().map(|f| f.name()).collect();
                format!("--law {s}: give one of {}", names.join(", "))
            })
    }
}

impl Default for Options {
    fn default() -> Self {
        Options {
            degree: 6,
            peak_weight: 1.0,
            seed: 1,
            particles: 16,
            swarm_iterations: 20,
            polish_jacobians: 30,
            leave_one_out: true,
            family: Family::DEFAULT,
            smoothing: 1e-6,
            fit_peaks: false,
            extrapolation: true,
            variants: false,
        }
    }
}

/// The starting law: Makris' form, its strength referred to `p_ref` (Pa).
fn initial_law(p_ref: f64) -> DamperLaw {
    DamperLaw {
        p_ref_pa: p_ref,
        ..Default::default()
    }
}

/// The geometric-mean pressure of the data (Pa): the reference pressure of Q, at which Pi_SD
/// and alpha are least correlated.
fn reference_pressure(cases: &[Case], peaks: &[Peak]) -> f64 {
    let p: Vec<f64> = cases
        .iter()
        .map(|c| c.conditions.pressure)
        .chain(peaks.iter().map(|p| p.conditions.pressure))
        .collect();
    (p.iter().map(|x| x.ln()).sum::<f64>() / p.len().max(1) as f64).exp()
}

/// M(s) z of every sample of a case under a law (Pi_SD and c do not matter): the regressor
/// the convex stage multiplies by Phi_u.
fn z_history(law: &DamperLaw, c: &Case) -> Vec<f64> {
    let mut p = law.predictor(&c.conditions);
    p.u = c.u.first().copied().unwrap_or(0.0);
    c.u.iter()
        .map(|&u| {
            p.step(u, 0.0);
            p.hysteretic_factor()
        })
        .collect()
}

fn range(v: impl Iterator<Item = f64> + Clone) -> Range {
    Range {
        min: v.clone().fold(f64::INFINITY, f64::min),
        max: v.fold(f64::NEG_INFINITY, f64::max),
    }
}

/// Predicted first-cycle peak of a law at a published peak's conditions.
pub fn predicted_peak(law: &DamperLaw, p: &Peak) -> f64 {
    let case = Case::sinusoid("peak", p.conditions, p.u0, 1.0, 1, crate::export::PER_CYCLE);
    law.simulate(&case.conditions, &case.u, None)
        .into_iter()
        .fold(f64::NEG_INFINITY, f64::max)
}

/// Fit the law (no validation, no reports): used for the full fit and, warm-started from it
/// (`start`, no global search), for each held-out fold.
pub(crate) fn fit_law(
    cases: &[Case],
    peaks: &[Peak],
    opt: &Options,
    free: &[usize],
    start: Option<&DamperLaw>,
) -> Result<DamperLaw, String> {
    let x_max = cases
        .iter()
        .map(|c| c.u0 / c.conditions.radius)
        .chain(peaks.iter().map(|p| p.u0 / p.conditions.radius))
        .fold(0.0, f64::max);
    if x_max.is_nan() || x_max <= 0.0 {
        return Err("calibrate: the data have no stroke (u0 = 0)".into());
    }
    let mut law = start
        .cloned()
        .unwrap_or_else(|| initial_law(reference_pressure(cases, peaks)));
    // free_parameters frees the far-side length only for a territory family
    if free.contains(&nonlinear::VIRGIN_FAR_SIDE) {
        law.virgin_far_side_over_r
            .get_or_insert(nonlinear::START_FAR_SIDE_OVER_R);
    }
    let search = SearchOptions {
        seed: opt.seed,
        particles: opt.particles,
        swarm_iterations: opt.swarm_iterations,
        polish_jacobians: opt.polish_jacobians,
    };
    // a fit from scratch alternates three times; a warm start (a held-out fold, from the full
    // law) is one round: its z history is already close
    let full = start.is_none();
    let rounds = if full { 3 } else { 1 };
    for round in 0..rounds {
        let z: Vec<Vec<f64>> = cases.iter().map(|c| z_history(&law, c)).collect();
        let s = fit_strength(
            cases,
            &z,
            peaks,
            &law,
            opt.peak_weight,
            opt.degree,
            x_max,
            opt.family.direction,
            opt.smoothing,
        )?;
        law.pi_sd = s.pi_sd;
        law.phi = s.phi;
        law.phi_toward = s.phi_toward;
        if cases.is_empty() {
            break;
        }
        // the global search and the starts at other exponents n in the first round only: the
        // polish converges, and later rounds refine the basin the first one found
        let first = round == 0 && full;
        law = fit_shape(&law, cases, free, &search, first, first)?;
    }
    Ok(law)
}

/// Every k-th sample, so that a cycle keeps about 200 samples (the default DEM trace density).
fn decimate(c: &Case) -> Case {
    let per_cycle = c.u.len() / c.cycles.max(1) as usize;
    let k = (per_cycle / 200).max(1);
    if k == 1 {
        return c.clone();
    }
    let pick = |v: &Vec<f64>| v.iter().step_by(k).cloned().collect::<Vec<f64>>();
    Case {
        t: pick(&c.t),
        u: pick(&c.u),
        v: pick(&c.v),
        f: pick(&c.f),
        cycle: c.cycle.iter().step_by(k).cloned().collect(),
        ..c.clone()
    }
}

/// Residuals per sample (force error over half the case's range) and their Jacobian with
/// respect to Pi_SD and the free shape parameters, by central differences.
fn jacobian(
    law: &DamperLaw,
    cases: &[Case],
    free: &[usize],
) -> (Vec<f64>, DMatrix<f64>, Vec<String>) {
    let residuals = |l: &DamperLaw| -> Vec<f64> {
        cases
            .iter()
            .flat_map(|c| nonlinear::case_residuals(l, c))
            .collect()
    };
    let r0 = residuals(law);
    let mut names = vec!["pi_sd".to_string()];
    names.extend(free.iter().map(|&i| nonlinear::NAMES[i].to_string()));
    let mut j = DMatrix::zeros(r0.len(), names.len());
    for col in 0..names.len() {
        let (mut a, mut b) = (law.clone(), law.clone());
        let h;
        if col == 0 {
            h = 1e-4 * law.pi_sd;
            a.pi_sd += h;
            b.pi_sd -= h;
        } else {
            let i = free[col - 1];
            let mut pa = nonlinear::get(law);
            let mut pb = pa;
            h = 1e-4 * pa[i].abs().max(1e-2);
            pa[i] += h;
            pb[i] -= h;
            nonlinear::set(&mut a, &pa);
            nonlinear::set(&mut b, &pb);
        }
        let (ra, rb) = (residuals(&a), residuals(&b));
        for k in 0..r0.len() {
            j[(k, col)] = (ra[k] - rb[k]) / (2.0 * h);
        }
    }
    (r0, j, names)
}

/// Which shape parameters the data can identify, of those the family has.
pub(crate) fn free_parameters(
    cases: &[Case],
    family: Family,
    warnings: &mut Vec<String>,
) -> Vec<usize> {
    if cases.is_empty() {
        warnings.push(
            "only peak forces, no loops: the Bouc-Wen shape (u_y/R, n, beta) and the degradation \
             are not identified and keep their defaults; add DEM runs or digitized loops"
                .into(),
        );
        return vec![];
    }
    let mut free = vec![0, 1, 2];
    let several_cycles = cases.iter().any(|c| c.cycles >= 2);
    if several_cycles {
        free.push(nonlinear::DNU);
    } else {
        warnings.push(
            "every loop has one cycle: the cycle degradation dnu is not identifiable and is held at 0"
                .into(),
        );
    }
    if family.alpha {
        if distinct(cases.iter().map(|c| c.conditions.pressure).collect()) >= 2 {
            free.push(nonlinear::ALPHA);
        } else {
            warnings.push(
                "the loops have one pressure: the pressure exponent alpha is held at 1".into(),
            );
        }
    }
    if family.memory {
        if several_cycles {
            free.extend([nonlinear::VIRGIN_GAIN, nonlinear::VIRGIN_TRAVEL]);
        } else {
            warnings.push(
                "every loop has one cycle: the virgin-loading memory is not identifiable and is off"
                    .into(),
            );
        }
    }
    // kappa scales the memory's gain with p: it needs the memory and two pressures
    if family.kappa && free.contains(&nonlinear::VIRGIN_GAIN) {
        if distinct(cases.iter().map(|c| c.conditions.pressure).collect()) >= 2 {
            free.push(nonlinear::MEMORY_PRESSURE);
        } else {
            warnings.push(
                "the loops have one pressure: the memory's pressure exponent kappa is held at 0"
                    .into(),
            );
        }
    }
    if family.territory && free.contains(&nonlinear::VIRGIN_GAIN) {
        free.push(nonlinear::VIRGIN_FAR_SIDE);
    }
    free
}

/// Whether a displacement history changes direction at least once.
fn reverses(u: &[f64]) -> bool {
    let mut last = 0.0;
    for w in u.windows(2) {
        let d = w[1] - w[0];
        if d * last < 0.0 {
            return true;
        }
        if d != 0.0 {
            last = d;
        }
    }
    false
}

/// Number of distinct values (relative tolerance 1e-9).
fn distinct(mut v: Vec<f64>) -> usize {
    v.sort_by(f64::total_cmp);
    v.dedup_by(|a, b| (*a - *b).abs() <= 1e-9 * b.abs().max(1.0));
    v.len()
}

pub fn calibrate(cases: &[Case], peaks: &[Peak], opt: &Options) -> Result<LawFile, String> {
    if cases.is_empty() && peaks.is_empty() {
        return Err(
            "calibrate: no data: give RUN_DIRs or loop CSVs, or use the default data".into(),
        );
    }
    for c in cases {
        if c.f.iter().any(|f| !f.is_finite()) || c.u.iter().any(|u| !u.is_finite()) {
            return Err(format!("calibrate: case {} has non-finite samples", c.name));
        }
        let (lo, hi) =
            c.f.iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                    (a.min(x), b.max(x))
                });
        if hi - lo <= 0.0 {
            return Err(format!(
                "calibrate: case {} has a constant force: a loop is needed to fit a hysteretic law",
                c.name
            ));
        }
    }
    let mut warnings = Vec::new();
    for c in cases {
        if !reverses(&c.u) {
            warnings.push(format!(
                "case {} never reverses its motion: the unloading branch (beta, the loop's \
                 width) is not in its data",
                c.name
            ));
        }
    }
    let free = free_parameters(cases, opt.family, &mut warnings);
    // fit on at most about 200 samples a cycle; metrics use every sample
    let thin: Vec<Case> = cases.iter().map(decimate).collect();
    // peak forces alone can only be fitted
    let train_peaks = if opt.fit_peaks || cases.is_empty() {
        peaks
    } else {
        &[]
    };
    let law = fit_law(&thin, train_peaks, opt, &free, None)?;

    let mut reports: Vec<CaseReport> = cases
        .iter()
        .map(|c| validation::report(&law, c, "train"))
        .collect();
    for p in peaks {
        let m = predicted_peak(&law, p);
        reports.push(CaseReport {
            name: format!(
                "published p={} MPa u0={} mm",
                p.conditions.pressure / 1e6,
                p.u0 * 1e3
            ),
            set: "peak".into(),
            pressure_mpa: p.conditions.pressure / 1e6,
            u0_mm: p.u0 * 1e3,
            metrics: Metrics {
                peak_error_pos: vec![(m - p.force) / p.force],
                data_peak_pos_kn: vec![p.force / 1e3],
                ..Default::default()
            },
            noise_floor: None,
        });
    }

    if opt.leave_one_out && cases.len() >= 2 {
        reports.extend(validation::leave_one_out(
            &law,
            cases,
            &thin,
            train_peaks,
            opt,
        )?);
    }
    if opt.extrapolation {
        let low_p = |c: &Case| c.conditions.pressure <= 3e6 * (1.0 + 1e-9);
        reports.extend(validation::extrapolate(
            cases,
            &thin,
            train_peaks,
            opt,
            low_p,
            "extrapolate_p",
        )?);
        let u_min = cases.iter().map(|c| c.u0).fold(f64::INFINITY, f64::min);
        let small = |c: &Case| c.u0 <= u_min * (1.0 + 1e-9);
        reports.extend(validation::extrapolate(
            cases,
            &thin,
            train_peaks,
            opt,
            small,
            "extrapolate_u0",
        )?);
    }
    let variants = if opt.variants && cases.len() >= 2 {
        validation::variants(cases, &thin, train_peaks, opt)?
    } else {
        vec![]
    };

    // uncertainties and correlations (fit/src/uncertainty.rs): parameters at a bound are held
    // there (a constrained optimum: the data push them out of the box) and left out
    let at_bound = |i: usize| {
        let (lo, hi) = (nonlinear::LOWER[i], nonlinear::UPPER[i]);
        let x = nonlinear::get(&law)[i];
        x - lo < 1e-3 * (hi - lo) || hi - x < 1e-3 * (hi - lo)
    };
    let interior: Vec<usize> = free.iter().copied().filter(|&i| !at_bound(i)).collect();
    let mut se = std::collections::BTreeMap::new();
    let mut correlations = None;
    if !cases.is_empty() {
        let (r, j, names) = jacobian(&law, cases, &interior);
        let mut series = Vec::new();
        let mut at = 0;
        for c in cases {
            series.push(&r[at..at + c.u.len()]);
            at += c.u.len();
        }
        let u = uncertainty::from_jacobian(&j, &series, &names);
        for (name, e) in names.iter().zip(&u.std_errors) {
            if let Some(e) = e {
                se.insert(name.clone(), *e);
            }
        }
        for name in &u.unidentifiable {
            warnings.push(format!(
                "the data do not identify {name} (a singular direction of the Jacobian, rank {} \
                 of {}): its value is one of many that fit equally",
                u.rank,
                names.len()
            ));
        }
        let m = &u.correlations;
        for a in 0..names.len() {
            for b in a + 1..names.len() {
                if m[a][b].abs() > 0.95 {
                    warnings.push(format!(
                        "{} and {} are strongly correlated ({:.3}): the data do not separate them",
                        names[a], names[b], m[a][b]
                    ));
                }
            }
        }
        warnings.push(format!(
            "standard errors allow for the serial correlation of loop residuals: the {} samples \
             count as {:.0} independent ones (AR(1) effective sample size), the covariance \
             grows {:.1} times",
            r.len(),
            r.len() as f64 / u.inflation,
            u.inflation
        ));
        correlations = Some(Correlations {
            names,
            matrix: u.correlations,
        });
    }
    let shape = nonlinear::get(&law);
    let mut parameters = vec![Parameter {
        name: "pi_sd".into(),
        value: law.pi_sd,
        unit: "-".into(),
        std_error: se.get("pi_sd").copied(),
        identified: true,
    }];
    for (i, &value) in shape.iter().enumerate() {
        let fitted = free.contains(&i);
        // a travel memory has no far-side length to state
        if i == nonlinear::VIRGIN_FAR_SIDE && law.virgin_far_side_over_r.is_none() {
            continue;
        }
        let (lo, hi) = (nonlinear::LOWER[i], nonlinear::UPPER[i]);
        // dnu and the virgin gain rest at 0 where the data show no such effect
        if fitted
            && i != nonlinear::DNU
            && i != nonlinear::VIRGIN_GAIN
            && (value - lo < 1e-3 * (hi - lo) || hi - value < 1e-3 * (hi - lo))
        {
            warnings.push(format!(
                "{} = {:.4} sits at its bound [{lo}, {hi}] and is held there (no standard \
                 error): the data ask for a loop shape the law cannot make; read the fit \
                 metrics before using the law",
                nonlinear::NAMES[i],
                value
            ));
        }
        let std_error = se.get(nonlinear::NAMES[i]).copied();
        if let Some(s) = std_error {
            let rel = s / value.abs().max(1e-12);
            if rel > 0.5 && i != 0 {
                warnings.push(format!(
                    "{} = {:.4} is poorly identified (standard error {:.2} of its value)",
                    nonlinear::NAMES[i],
                    value,
                    rel
                ));
            }
        }
        parameters.push(Parameter {
            name: nonlinear::NAMES[i].into(),
            value,
            unit: nonlinear::UNITS[i].into(),
            std_error,
            identified: fitted,
        });
    }
    let all_u0 = cases.iter().map(|c| c.u0).chain(peaks.iter().map(|p| p.u0));
    let all_p = cases
        .iter()
        .map(|c| c.conditions.pressure)
        .chain(peaks.iter().map(|p| p.conditions.pressure));
    if distinct(cases.iter().map(|c| c.u0 / c.conditions.radius).collect()) == 1 {
        warnings.push(
            "the loops have one stroke amplitude only: Phi_u is identified up to that amplitude, \
             and its shape there is partly confounded with the Bouc-Wen transition"
                .into(),
        );
    }
    if distinct(all_p.clone().collect()) == 1 {
        warnings.push(
            "the data have one pressure only: the proportionality of the force to p is assumed, not checked"
                .into(),
        );
    }
    let freqs: Vec<f64> = cases.iter().filter_map(|c| c.freq).collect();
    let validity = Validity {
        pressure_mpa: range(all_p.map(|p| p / 1e6)),
        u0_mm: range(all_u0.map(|u| u * 1e3)),
        radius_mm: range(
            cases
                .iter()
                .map(|c| c.conditions.radius * 1e3)
                .chain(peaks.iter().map(|p| p.conditions.radius * 1e3)),
        ),
        freq_hz: if freqs.is_empty() {
            None
        } else {
            Some(range(freqs.iter().cloned()))
        },
        cycles: range(
            cases
                .iter()
                .map(|c| c.cycles as f64)
                .chain(std::iter::once(1.0)),
        ),
    };
    let provenance = cases
        .iter()
        .map(|c| Provenance {
            name: c.name.clone(),
            kind: format!("{:?}", c.kind).to_lowercase(),
            source: c.source.clone(),
            pressure_mpa: c.conditions.pressure / 1e6,
            u0_mm: c.u0 * 1e3,
            radius_mm: c.conditions.radius * 1e3,
        })
        .chain(peaks.iter().map(|p| Provenance {
            name: format!("peak p={} u0={}", p.conditions.pressure / 1e6, p.u0 * 1e3),
            kind: "published_peak".into(),
            source: p.source.clone(),
            pressure_mpa: p.conditions.pressure / 1e6,
            u0_mm: p.u0 * 1e3,
            radius_mm: p.conditions.radius * 1e3,
        }))
        .collect();
    Ok(LawFile {
        law_version: LAW_VERSION,
        psd_version: env!("CARGO_PKG_VERSION").into(),
        equations: EQUATIONS.into(),
        law,
        parameters,
        correlations,
        validity,
        provenance,
        cases: reports,
        warnings,
        family: opt.family.name(),
        variants,
    })
}
