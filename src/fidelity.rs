//! The report's account of the DEM itself: the stress state each run was loaded from, which
//! published features (reference section 4) the runs reproduce and where the first stroke
//! puts its peak, the loading-rate check, and the seed-to-seed scatter of replicate runs, the
//! noise floor a law cannot go below.
//!
//! Published features checked: the four peaks (the report's "DEM against the published
//! peaks"), the amplitude effect F(60 mm) / F(40 mm) = 60/30 = 2.0 at 1 MPa and 100/80 = 1.25
//! at 2 MPa, and the growth of the peak with p (peak ~ p^alpha: alpha = ln(80/30) / ln 2 = 1.42
//! at 40 mm and ln(100/60) / ln 2 = 0.74 at 60 mm between the published 1 and 2 MPa). A feature
//! counts as reproduced within 15 %.

use crate::rundata::Run;
use fit::data::Peak;
use std::fmt::Write;

/// Within this relative difference a DEM figure reproduces a published one.
const AGREES: f64 = 0.15;

/// The state after preparation of each run: the radial stress over p, both plates, the
/// porosity and the coordination, and whether the run reached its preparation's state.
pub fn stress_state(md: &mut String, runs: &[Run]) {
    let _ = writeln!(
        md,
        "\n### Stress state after preparation\n\n| run | consolidation | sigma_r / p | plates / p | porosity | coordination | state reached |\n|---|---|---|---|---|---|---|"
    );
    for r in runs {
        let (p, s) = (r.summary.pressure_mpa, &r.summary.preparation);
        let opt = |v: Option<f64>| v.map(|x| format!("{x:.2}")).unwrap_or("-".into());
        let _ = writeln!(
            md,
            "| {} | {} | {:.3} | {:.3} / {:.3} | {:.3} | {} | {} |",
            r.name,
            s.consolidation
                .as_deref()
                .unwrap_or("frictional (before 2026-12-16)"),
            s.housing_radial_mpa / p,
            s.pressure_bottom_mpa / p,
            s.pressure_top_mpa / p,
            s.porosity_final,
            opt(s.coordination),
            match s.state_reached {
                Some(true) => "yes",
                Some(false) => "no",
                None => "-",
            }
        );
    }
}

/// (first, last) cycle F+ (kN) of the base-configuration run at (p, u0), if there is one.
fn peaks_at(runs: &[Run], p: f64, u0: f64) -> Option<(f64, f64)> {
    let r = runs.iter().find(|r| {
        r.configuration() == "base"
            && (r.summary.pressure_mpa - p).abs() < 1e-6
            && (r.summary.u0_mm - u0).abs() < 1e-6
    })?;
    let pk = r.peaks();
    Some((pk.first()?.1, pk.last()?.1))
}

/// The published peak at p (MPa) and u0 (mm), if the reference gives one.
pub fn published_peak(peaks: &[Peak], p: f64, u0: f64) -> Option<&Peak> {
    peaks
        .iter()
        .find(|x| (x.conditions.pressure / 1e6 - p).abs() < 1e-6 && (x.u0 * 1e3 - u0).abs() < 1e-6)
}

/// Its force (kN).
fn published(peaks: &[Peak], p: f64, u0: f64) -> Option<f64> {
    published_peak(peaks, p, u0).map(|x| x.force / 1e3)
}

fn verdict(dem: f64, published: f64) -> &'static str {
    if (dem / published - 1.0).abs() <= AGREES {
        "reproduced"
    } else {
        "not reproduced"
    }
}

/// One row of the features table: the published figure, the DEM's in cycle 1 and the last
/// cycle, and the verdict of each.
fn feature_row(md: &mut String, feature: &str, published: f64, (first, last): (f64, f64)) {
    let _ = writeln!(
        md,
        "| {feature} | {published:.2} | {first:.2} | {last:.2} | {} / {} |",
        verdict(first, published),
        verdict(last, published)
    );
}

/// The published features against the runs: amplitude effect and pressure exponent, each
/// with its verdict.
pub fn published_features(md: &mut String, runs: &[Run], peaks: &[Peak]) {
    let _ = writeln!(
        md,
        "\n### Published features\n\nA feature counts as reproduced within {:.0} % of the published figure.\n\n| feature | published | DEM cycle 1 | DEM last cycle | verdict (cycle 1 / last) |\n|---|---|---|---|---|",
        100.0 * AGREES
    );
    let mut rows = 0;
    for p in [1.0, 2.0] {
        let (Some(a), Some(b)) = (published(peaks, p, 60.0), published(peaks, p, 40.0)) else {
            continue;
        };
        let (Some(big), Some(small)) = (peaks_at(runs, p, 60.0), peaks_at(runs, p, 40.0)) else {
            continue;
        };
        let label = format!("F(60 mm) / F(40 mm) at {p} MPa");
        feature_row(md, &label, a / b, (big.0 / small.0, big.1 / small.1));
        rows += 1;
    }
    for u0 in [40.0, 60.0] {
        let (Some(f1), Some(f2)) = (published(peaks, 1.0, u0), published(peaks, 2.0, u0)) else {
            continue;
        };
        let (Some(d1), Some(d2)) = (peaks_at(runs, 1.0, u0), peaks_at(runs, 2.0, u0)) else {
            continue;
        };
        let alpha = |lo: f64, hi: f64| (hi / lo).ln() / 2f64.ln();
        let label = format!("alpha of peak ~ p^alpha, 1 -> 2 MPa, {u0} mm");
        feature_row(
            md,
            &label,
            alpha(f1, f2),
            (alpha(d1.0, d2.0), alpha(d1.1, d2.1)),
        );
        rows += 1;
    }
    if rows == 0 {
        let _ = writeln!(
            md,
            "| (none: needs base runs at 1 and 2 MPa with 40 and 60 mm) | | | | |"
        );
    }
    // the exponent over every pressure of the runs: a power-law fit per amplitude and cycle
    let _ = writeln!(md);
    for u0 in [40.0, 60.0] {
        for (c, label) in [(0usize, "cycle 1"), (usize::MAX, "last cycle")] {
            let pts: Vec<(f64, f64)> = crate::rundata::peak_vs_p(runs, u0, c)
                .into_iter()
                .filter(|&(p, f)| p > 0.0 && f > 0.0)
                .map(|(p, f)| (p.ln(), f.ln()))
                .collect();
            if crate::analysis::distinct_x(&pts) >= 3 {
                let (_, alpha, r2) = crate::analysis::line_fit(&pts);
                let _ = writeln!(
                    md,
                    "- u0 = {u0} mm, {label}: peak ~ p^{alpha:.2} over {} runs (R^2 of the log-log line {r2:.3})",
                    pts.len()
                );
            }
        }
    }
}

/// Where each base run's first outward stroke reaches its force (`analysis::first_stroke`), and
/// for each pressure with a 60 mm run the cycle-1 amplitude ratio its stroke can give against
/// the published one: why the runs do or do not reproduce the amplitude effect.
pub fn first_strokes(md: &mut String, runs: &[Run], peaks: &[Peak]) -> Result<(), String> {
    let _ = writeln!(
        md,
        "\n### The first stroke: where the cycle-1 peak is reached\n\nForce averaged over each sample interval where the trace has it. Strokes of 40 and 60 mm travel the same first 40 mm, so a 60 mm stroke's peak over its peak within 40 mm is the cycle-1 F(60 mm) / F(40 mm) its sample can give.\n\n| run | u0 mm | first-stroke peak kN | at u mm | peak within 40 mm / peak | stroke end / peak |\n|---|---|---|---|---|---|"
    );
    let mut implied = Vec::new();
    for r in runs.iter().filter(|r| r.configuration() == "base") {
        let f = r.force_kn()?;
        let (u, v) = (r.trace.col("u_mm")?, r.trace.col("v_m_s")?);
        let Some(s) = crate::analysis::first_stroke(&u, &v, &f) else {
            continue;
        };
        let within = s.within_40_over_peak;
        let _ = writeln!(
            md,
            "| {} | {:.0} | {:.1} | {:.1} | {} | {:.2} |",
            r.name,
            r.summary.u0_mm,
            s.peak_kn,
            s.u_at_peak_mm,
            within.map(|x| format!("{x:.2}")).unwrap_or("-".into()),
            s.end_over_peak
        );
        if let Some(w) = within.filter(|_| (r.summary.u0_mm - 60.0).abs() < 1e-6) {
            implied.push((
                r.summary.pressure_mpa,
                r.name.clone(),
                s.u_at_peak_mm,
                1.0 / w,
            ));
        }
    }
    let _ = writeln!(md);
    for (p, name, at, ratio) in implied {
        let Some(publ) = published(peaks, p, 60.0).zip(published(peaks, p, 40.0)) else {
            continue;
        };
        let _ = writeln!(
            md,
            "- {p} MPa ({name}): the stroke peaks at u = {at:.1} mm; its peak over its peak within 40 mm is {ratio:.2}, against the published F(60 mm) / F(40 mm) = {:.2}: {}.",
            publ.0 / publ.1,
            verdict(ratio, publ.0 / publ.1)
        );
    }
    Ok(())
}

/// Runs loaded at another frequency than the most common one among the runs of the same
/// damper (configuration, p, u0, grains, piston; of equally common ones the highest), against
/// the mean of the runs at that frequency: the rate check. Quasi-static dry sand is
/// rate-independent, so a difference beyond the seed-to-seed spread of the reference runs is
/// the DEM's own rate effect (the grains' inertia, the contact dashpots).
pub fn loading_rate(md: &mut String, runs: &[Run]) -> Result<(), String> {
    let same_damper = |a: &Run, b: &Run| {
        a.configuration() == b.configuration()
            && a.summary.pressure_mpa == b.summary.pressure_mpa
            && a.summary.u0_mm == b.summary.u0_mm
            && a.json["scene"]["grains"] == b.json["scene"]["grains"]
            && a.json["scene"]["piston"] == b.json["scene"]["piston"]
    };
    let mut rows = Vec::new();
    for r in runs {
        let group: Vec<&Run> = runs.iter().filter(|b| same_damper(r, b)).collect();
        let count = |f: f64| group.iter().filter(|b| b.summary.freq_hz == f).count();
        // the reference frequency: the most runs, and of equally many the highest
        let common = group
            .iter()
            .map(|b| b.summary.freq_hz)
            .max_by(|&a, &b| count(a).cmp(&count(b)).then(a.total_cmp(&b)))
            .unwrap_or(r.summary.freq_hz);
        if r.summary.freq_hz == common {
            continue;
        }
        let refs: Vec<&Run> = group
            .into_iter()
            .filter(|b| b.summary.freq_hz == common)
            .collect();
        rows.push((r, refs, common));
    }
    if rows.is_empty() {
        return Ok(());
    }
    let _ = writeln!(
        md,
        "\n### Loading rate\n\nEach run against the mean of the runs of the same damper at the most common frequency (of equally common ones the highest); their spread is (max - min) / mean over them, per cycle.\n\n| run | f Hz | against | their f Hz | F+ per cycle against their mean | energy per cycle against their mean | their spread per cycle |\n|---|---|---|---|---|---|---|"
    );
    for (r, refs, f) in rows {
        let ref_peaks: Vec<Vec<f64>> = refs.iter().map(|x| x.peaks_pos()).collect();
        let ref_energy = refs
            .iter()
            .map(|x| x.energy_per_cycle())
            .collect::<Result<Vec<_>, _>>()?;
        let against = |own: &[f64], others: &[Vec<f64>]| -> Vec<f64> {
            let n = others
                .iter()
                .map(Vec::len)
                .chain([own.len()])
                .min()
                .unwrap_or(0);
            (0..n)
                .map(|c| {
                    let mean = others.iter().map(|o| o[c]).sum::<f64>() / others.len() as f64;
                    own[c] / mean - 1.0
                })
                .collect()
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} |",
            r.name,
            r.summary.freq_hz,
            refs.iter()
                .map(|x| x.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            f,
            percents(&against(&r.peaks_pos(), &ref_peaks), true),
            percents(&against(&r.energy_per_cycle()?, &ref_energy), true),
            if refs.len() < 2 {
                "one run: none".to_string()
            } else {
                format!(
                    "F+ {}; energy {}",
                    percents(&spread(&ref_peaks), false),
                    percents(&spread(&ref_energy), false)
                )
            },
        );
    }
    Ok(())
}

/// Runs that differ only in their seed, grouped (the scene in run.json without `seed`); a run
/// seen twice (a linked directory) counts once.
fn replicate_groups(runs: &[Run]) -> Vec<Vec<&Run>> {
    let key = |r: &Run| {
        let mut s = r.json["scene"].clone();
        if let Some(o) = s.as_object_mut() {
            o.remove("seed");
        }
        s
    };
    let mut groups: Vec<(serde_json::Value, Vec<&Run>)> = Vec::new();
    for r in runs {
        let k = key(r);
        let seed = r.summary.seed;
        match groups.iter_mut().find(|g| g.0 == k) {
            Some(g) if g.1.iter().any(|x| x.summary.seed == seed) => {}
            Some(g) => g.1.push(r),
            None => groups.push((k, vec![r])),
        }
    }
    groups
        .into_iter()
        .map(|g| g.1)
        .filter(|g| g.len() >= 2)
        .collect()
}

/// Fractions as percentages to one decimal, one per cycle, joined by " / " (with their sign
/// where `signed`: differences; without: spreads).
fn percents(v: &[f64], signed: bool) -> String {
    v.iter()
        .map(|x| {
            if signed {
                format!("{:+.1}%", 100.0 * x)
            } else {
                format!("{:.1}%", 100.0 * x)
            }
        })
        .collect::<Vec<_>>()
        .join(" / ")
}

/// (max - min) / mean of each cycle's value over the runs of a group (0 for one run).
fn spread(per_run: &[Vec<f64>]) -> Vec<f64> {
    let n = per_run.iter().map(Vec::len).min().unwrap_or(0);
    (0..n)
        .map(|c| {
            let v: Vec<f64> = per_run.iter().map(|x| x[c]).collect();
            let (lo, hi) = v
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                    (a.min(x), b.max(x))
                });
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            (hi - lo) / mean.abs()
        })
        .collect()
}

/// The seed-to-seed scatter of each group of replicates: the spread of the peak force and the
/// energy per cycle, and the largest force NRMSE between two seeds' traces (the force on the
/// same sample times, over the range of the first).
pub fn scatter(md: &mut String, runs: &[Run]) -> Result<(), String> {
    let _ = writeln!(md, "\n## DEM scatter\n");
    let groups = replicate_groups(runs);
    if groups.is_empty() {
        let _ = writeln!(
            md,
            "No replicates among these runs (runs whose scenes differ only in `seed`): the \
             seed-to-seed scatter is not measured here."
        );
        return Ok(());
    }
    let _ = writeln!(
        md,
        "Spread = (max - min) / mean over the seeds, per cycle. The law's noise floor is max({}, {} x the force NRMSE between seeds): the NRMSE a law is held to on that case (`psd-fit check --seeds`).\n\n| runs | seeds | F+ spread per cycle | energy spread per cycle | force NRMSE between seeds, max | law noise floor |\n|---|---|---|---|---|---|",
        fit::metrics::FLOOR_MIN,
        fit::metrics::FLOOR_FACTOR
    );
    for g in groups {
        let peaks: Vec<Vec<f64>> = g.iter().map(|r| r.peaks_pos()).collect();
        let energy = g
            .iter()
            .map(|r| r.energy_per_cycle())
            .collect::<Result<Vec<_>, _>>()?;
        let forces = g
            .iter()
            .map(|r| r.force_kn())
            .collect::<Result<Vec<_>, _>>()?;
        let slices: Vec<&[f64]> = forces.iter().map(Vec::as_slice).collect();
        let worst = fit::metrics::seed_nrmse(&slices).unwrap_or(0.0);
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {worst:.3} | {:.3} |",
            g.iter()
                .map(|r| r.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            g.iter()
                .map(|r| r.summary.seed.to_string())
                .collect::<Vec<_>>()
                .join(", "),
            percents(&spread(&peaks), false),
            percents(&spread(&energy), false),
            fit::metrics::noise_floor(worst),
        );
    }
    Ok(())
}
