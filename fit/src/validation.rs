//! Validation of a fitted law on data it was not fitted to: leave one case out, extrapolation
//! in pressure and in stroke, and the table of law variants (each extension of the Makris law
//! kept only where it lowers the held-out error).

use crate::calibrate::{fit_law, free_parameters, CaseReport, Family, Options};
use crate::data::{Case, Peak};
use crate::law::DamperLaw;
use crate::metrics::{compare, Metrics};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The report of one case under a law, in the set `set`.
pub fn report(law: &DamperLaw, c: &Case, set: &str) -> CaseReport {
    let f = law.simulate(&c.conditions, &c.u, Some(&c.v));
    CaseReport {
        name: c.name.clone(),
        set: set.into(),
        pressure_mpa: c.conditions.pressure / 1e6,
        u0_mm: c.u0 * 1e3,
        metrics: compare(c, &f),
        noise_floor: None,
    }
}

/// The force NRMSE between case `c` and its replicates (`metrics::seed_nrmse`); None without
/// replicates or where it is not finite (a constant force).
pub fn seed_scatter(c: &Case, replicates: &[&Case]) -> Option<f64> {
    let forces: Vec<&[f64]> = std::iter::once(c)
        .chain(replicates.iter().copied())
        .map(|x| x.f.as_slice())
        .collect();
    crate::metrics::seed_nrmse(&forces).filter(|x| x.is_finite())
}

/// The DEM's scatter as each case's noise floor: every replicate in `seeds` is scored under
/// `law` (set "seed") once, and it and every report of the case it replicates get that case's
/// floor, `noise_floor` of the force NRMSE between the case and all its replicates. Where
/// fitted cases replicate each other (the same damper fitted from two seeds), a seed of them
/// counts in each one's floor and is reported with the first's. A replicate of none of
/// `cases` is an error that names it.
pub fn score_seeds(
    law: &DamperLaw,
    cases: &[Case],
    seeds: &[Case],
    reports: &mut Vec<CaseReport>,
) -> Result<(), String> {
    if let Some(s) = seeds
        .iter()
        .find(|s| !cases.iter().any(|c| c.is_replicate_of(s)))
    {
        return Err(format!(
            "--seeds {}: a replicate of none of the fitted cases (same p, R, u0, frequency and cycles)",
            s.name
        ));
    }
    let mut scored = vec![false; seeds.len()];
    for c in cases {
        let mine: Vec<&Case> = seeds.iter().filter(|s| c.is_replicate_of(s)).collect();
        if mine.is_empty() {
            continue;
        }
        let floor = seed_scatter(c, &mine).map(crate::metrics::noise_floor);
        let same = |r: &CaseReport| {
            r.name == c.name
                && r.set != "peak"
                && (r.pressure_mpa - c.conditions.pressure / 1e6).abs() < 1e-9
                && (r.u0_mm - c.u0 * 1e3).abs() < 1e-9
        };
        for r in reports.iter_mut().filter(|r| same(r)) {
            r.noise_floor = floor;
        }
        for (s, done) in seeds.iter().zip(&mut scored) {
            if c.is_replicate_of(s) && !std::mem::replace(done, true) {
                reports.push(CaseReport {
                    noise_floor: floor,
                    ..report(law, s, "seed")
                });
            }
        }
    }
    Ok(())
}

/// Refit without case k (warm-started from `law`) and score case k, for every k.
/// `cases` are scored at full density, `thin` (the same cases decimated) are fitted.
pub fn leave_one_out(
    law: &DamperLaw,
    cases: &[Case],
    thin: &[Case],
    peaks: &[Peak],
    opt: &Options,
) -> Result<Vec<CaseReport>, String> {
    (0..cases.len())
        .into_par_iter()
        .map(|k| {
            let train: Vec<Case> = thin
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != k)
                .map(|(_, c)| c.clone())
                .collect();
            let free = free_parameters(&train, opt.family, &mut Vec::new());
            let l = fit_law(&train, peaks, opt, &free, Some(law))?;
            Ok(report(&l, &cases[k], "held_out"))
        })
        .collect()
}

/// Fit on the cases `keep` selects (from scratch) and score the others in the set `set`;
/// nothing when either side is empty.
pub fn extrapolate(
    cases: &[Case],
    thin: &[Case],
    peaks: &[Peak],
    opt: &Options,
    keep: impl Fn(&Case) -> bool,
    set: &str,
) -> Result<Vec<CaseReport>, String> {
    let train: Vec<Case> = thin.iter().filter(|c| keep(c)).cloned().collect();
    let test: Vec<&Case> = cases.iter().filter(|c| !keep(c)).collect();
    if train.is_empty() || test.is_empty() {
        return Ok(vec![]);
    }
    let free = free_parameters(&train, opt.family, &mut Vec::new());
    let l = fit_law(&train, peaks, opt, &free, None)?;
    Ok(test.into_iter().map(|c| report(&l, c, set)).collect())
}

/// One row of the variants table: a law family and its held-out errors over the cases.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct VariantRow {
    pub family: String,
    /// Parameters the family fits besides the Makris law's (Phi_u coefficients included).
    pub extra_parameters: usize,
    pub train_nrmse_mean: f64,
    pub held_out_nrmse_mean: f64,
    pub held_out_nrmse_max: f64,
    /// Largest |relative error| of the cycle-1 peaks (either sign) and of any cycle's energy.
    pub held_out_peak1_max: f64,
    pub held_out_energy_max: f64,
    /// Whether calibrate's chosen family is this one.
    pub chosen: bool,
}

fn summary(m: &[&Metrics]) -> (f64, f64, f64, f64) {
    let n = m.len().max(1) as f64;
    let mean = m.iter().map(|x| x.nrmse).sum::<f64>() / n;
    let max = m.iter().map(|x| x.nrmse).fold(0.0, f64::max);
    let peak = m
        .iter()
        .flat_map(|x| {
            x.peak_error_pos
                .first()
                .into_iter()
                .chain(x.peak_error_neg.first())
        })
        .fold(0.0f64, |a, e| a.max(e.abs()));
    let energy = m
        .iter()
        .map(|x| x.max_abs_energy_error())
        .fold(0.0, f64::max);
    (mean, max, peak, energy)
}

/// The variants table: every law family fitted and validated by leaving one case out. The
/// smallest family whose mean held-out NRMSE is within 2 % of the best is marked chosen: an
/// extension stays only if it lowers the held-out error.
pub fn variants(
    cases: &[Case],
    thin: &[Case],
    peaks: &[Peak],
    opt: &Options,
) -> Result<Vec<VariantRow>, String> {
    let mut rows = Vec::new();
    for family in Family::all() {
        let o = Options {
            family,
            ..opt.clone()
        };
        let free = free_parameters(thin, family, &mut Vec::new());
        let law = fit_law(thin, peaks, &o, &free, None)?;
        let train: Vec<CaseReport> = cases.iter().map(|c| report(&law, c, "train")).collect();
        let held = leave_one_out(&law, cases, thin, peaks, &o)?;
        let t: Vec<&Metrics> = train.iter().map(|r| &r.metrics).collect();
        let h: Vec<&Metrics> = held.iter().map(|r| &r.metrics).collect();
        let (train_mean, ..) = summary(&t);
        let (mean, max, peak, energy) = summary(&h);
        rows.push(VariantRow {
            family: family.name(),
            extra_parameters: family.extra_parameters(opt.degree),
            train_nrmse_mean: train_mean,
            held_out_nrmse_mean: mean,
            held_out_nrmse_max: max,
            held_out_peak1_max: peak,
            held_out_energy_max: energy,
            chosen: false,
        });
    }
    let best = rows
        .iter()
        .map(|r| r.held_out_nrmse_mean)
        .fold(f64::INFINITY, f64::min);
    if let Some(k) = (0..rows.len())
        .filter(|&k| rows[k].held_out_nrmse_mean <= 1.02 * best)
        .min_by_key(|&k| rows[k].extra_parameters)
    {
        rows[k].chosen = true;
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::law::Conditions;

    /// Loops of `law` at 1 MPa and R = 30 mm: the named amplitudes (mm), one cycle each.
    fn cases(law: &DamperLaw, named: &[(&str, f64)]) -> Vec<Case> {
        let cond = Conditions {
            pressure: 1e6,
            radius: 0.03,
        };
        named
            .iter()
            .map(|&(name, u0)| {
                let mut c = Case::sinusoid(name, cond, u0 * 1e-3, 1.0, 1, 200);
                c.f = law.simulate(&cond, &c.u, Some(&c.v));
                c
            })
            .collect()
    }

    /// A seed is scored once, however many fitted cases it replicates; each fitted case gets
    /// the floor of its own replicates; a seed of no fitted case is refused by name.
    #[test]
    fn each_seed_is_scored_once() {
        let law = crate::synth::stroke_dependent_law();
        // two fitted runs of the same 40 mm damper, and one of 60 mm
        let fitted = cases(&law, &[("a-u40", 40.0), ("b-u40", 40.0), ("u60", 60.0)]);
        let mut seeds = cases(&law, &[("s-u40", 40.0), ("s-u60", 60.0)]);
        for s in &mut seeds {
            // another seed's scatter: 2 % of the peak on every sample
            let peak = s.f.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            s.f.iter_mut().for_each(|f| *f += 0.02 * peak);
        }
        let mut reports: Vec<CaseReport> = fitted.iter().map(|c| report(&law, c, "fit")).collect();
        score_seeds(&law, &fitted, &seeds, &mut reports).unwrap();
        let named = |n: &str| reports.iter().filter(|r| r.name == n).count();
        assert_eq!((named("s-u40"), named("s-u60")), (1, 1), "{reports:?}");
        assert_eq!(reports.len(), 5);
        assert!(reports.iter().all(|r| r.noise_floor.is_some()));
        let stray = cases(&law, &[("s-u50", 50.0)]);
        let err = score_seeds(&law, &fitted, &stray, &mut reports).unwrap_err();
        assert!(err.contains("s-u50"), "{err}");
    }
}
