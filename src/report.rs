//! `psd-fit report`: a Markdown report with PNG and SVG plots of DEM runs, the fitted law and
//! the published peaks: loops by cycle, energy histories, dissipation by zone and contact class,
//! measurement-sphere shear loops, Phi_u, peak force against pressure, fit metrics, and the
//! fidelity section (DEM against the published peaks, loop-shape features, configurations).

use crate::analysis;
use crate::fitcli::{data_dir, read_law, DEFAULT_RUNS};
use crate::plots::{self, Bars, Chart, Series, PALETTE};
use crate::rundata::{expand, Run};
use dem::output::write_atomic;
use fit::calibrate::LawFile;
use fit::data::{parse_peaks, read_run_dir, Peak, PUBLISHED_PEAKS};
use std::fmt::Write;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct ReportArgs {
    /// Run directories (or folders of runs); none: the default calibration set
    /// (data/dem/k1.5).
    runs: Vec<PathBuf>,
    /// Law to draw and score against the runs; default: data/law/default.json (`--law none`
    /// for none).
    #[arg(long)]
    law: Option<String>,
    /// Output directory (report.md and plots/).
    #[arg(long)]
    out: PathBuf,
}

const LAW_COLOR: plotters::style::RGBColor = plotters::style::RGBColor(0, 0, 0);

pub fn run_report(a: ReportArgs) -> Result<(), String> {
    let inputs = if a.runs.is_empty() {
        vec![data_dir().join(DEFAULT_RUNS)]
    } else {
        a.runs.clone()
    };
    let dirs = expand(&inputs)?;
    let runs: Vec<Run> = dirs
        .iter()
        .map(|d| Run::read(d))
        .collect::<Result<_, _>>()?;
    let law = match a.law.as_deref() {
        Some("none") => None,
        Some(p) => Some(read_law(Path::new(p))?),
        None => {
            let p = data_dir().join("law/default.json");
            Some(read_law(&p)?)
        }
    };
    let peaks = parse_peaks(PUBLISHED_PEAKS, "data/published/peaks.csv")?;
    let plots_dir = a.out.join("plots");
    std::fs::create_dir_all(&plots_dir)
        .map_err(|e| format!("creating {}: {e}", plots_dir.display()))?;

    let mut md = String::new();
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let _ = writeln!(
        md,
        "# psd report\n\nMade by `{command}` (psd {}). Every number below is read from the run \
         directories listed; the plots are in `plots/` as PNG and SVG.\n",
        env!("CARGO_PKG_VERSION")
    );
    runs_table(&mut md, &runs)?;
    if let Some(l) = &law {
        let _ = writeln!(
            md,
            "Law: Pi_SD = {:.3}, u_y/R = {:.4}, n = {:.2}, beta = {:.2}, dnu = {:.3} (law file \
             `{}`).\n",
            l.law.pi_sd,
            l.law.uy_over_r,
            l.law.n,
            l.law.beta,
            l.law.dnu,
            a.law.as_deref().unwrap_or("data/law/default.json")
        );
    }
    let _ = writeln!(md, "## Each run\n");
    for r in &runs {
        run_section(&mut md, &plots_dir, r, law.as_ref(), &peaks)?;
    }
    summary_plots(&mut md, &plots_dir, &runs, law.as_ref(), &peaks)?;
    if let Some(l) = &law {
        metrics_table(&mut md, &dirs, l)?;
    }
    fidelity(&mut md, &runs, &peaks)?;
    crate::fidelity::scatter(&mut md, &runs)?;
    let path = a.out.join("report.md");
    write_atomic(&path, md.as_bytes()).map_err(|e| format!("writing {}: {e}", path.display()))?;
    eprintln!("report: {} ({} runs)", path.display(), runs.len());
    Ok(())
}

fn slug(r: &Run) -> String {
    r.name.replace(['/', ' ', '.'], "_")
}

fn runs_table(md: &mut String, runs: &[Run]) -> Result<(), String> {
    let _ = writeln!(
        md,
        "| run | configuration | grains | shape | r_min mm | p MPa | u0 mm | f Hz | wall s | \
         closure | F+ per cycle kN | E per cycle kJ |\n|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for r in runs {
        let peaks: Vec<String> = r.peaks().iter().map(|p| format!("{:.1}", p.1)).collect();
        let e: Vec<String> = r
            .energy_per_cycle()?
            .iter()
            .map(|e| format!("{:.2}", e / 1e3))
            .collect();
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {:.0} | {} | {} | {} |",
            r.name,
            r.configuration(),
            (r.summary.grains as f64),
            r.shape(),
            r.r_min_mm(),
            r.summary.pressure_mpa,
            r.summary.u0_mm,
            r.summary.freq_hz,
            r.summary.wall_s,
            crate::rundata::closure_cell(r.summary.energy_closure),
            peaks.join(" / "),
            e.join(" / ")
        );
    }
    let _ = writeln!(md);
    Ok(())
}

fn run_section(
    md: &mut String,
    dir: &Path,
    r: &Run,
    law: Option<&LawFile>,
    peaks: &[Peak],
) -> Result<(), String> {
    let s = slug(r);
    let _ = writeln!(md, "### {}\n", r.name);
    // loops by cycle, the law, the published peaks of the same (p, u0)
    let u = r.trace.col("u_mm")?;
    let f = r.trace.col("force_kn")?;
    let cyc = r.cycle_of_samples()?;
    let n = r.cycles();
    let mut series = Vec::new();
    for c in 0..n {
        let pts = (0..u.len())
            .filter(|&i| cyc[i] == c)
            .map(|i| (u[i], f[i]))
            .collect();
        series.push(Series::line(
            format!("DEM cycle {}", c + 1),
            pts,
            plots::color(c),
        ));
    }
    // the law applies to one-sphere pistons only (read_run_dir refuses the others)
    if let (Some(l), Ok(case)) = (law, read_run_dir(&r.dir)) {
        let fl = l.law.simulate(&case.conditions, &case.u, Some(&case.v));
        let pts = case
            .u
            .iter()
            .zip(&fl)
            .map(|(u, f)| (u * 1e3, f / 1e3))
            .collect();
        series.push(Series::line("law", pts, LAW_COLOR));
    }
    let pub_pts: Vec<(f64, f64)> = matching_peaks(r, peaks)
        .map(|p| vec![(p.u0 * 1e3, p.force / 1e3), (-p.u0 * 1e3, -p.force / 1e3)])
        .unwrap_or_default();
    if !pub_pts.is_empty() {
        series.push(Series::markers("published peak", pub_pts, PALETTE[7]));
    }
    let stem = dir.join(format!("{s}-loops"));
    plots::lines(
        &stem,
        &Chart {
            title: &format!("{}: force-displacement", r.name),
            x: "piston displacement u (mm)",
            y: "force F (kN)",
            series,
            log_x: false,
        },
    )?;
    // the energy ledger and the zones: psd runs keep them, an imported LIGGGHTS run does not
    let ledger = match &r.zones {
        Some(zones) => Some(ledger_plots(dir, r, zones, &s)?),
        None => None,
    };
    // shear stress-strain loops of the measurement spheres (sigma_xz against gamma_xz)
    let mut shear = Vec::new();
    if let Some(m) = &r.measure {
        for (q, pts) in analysis::shear_loops(m, 8)? {
            shear.push(Series::line(
                format!("sphere {q}"),
                pts,
                plots::color(q - 1),
            ));
        }
        plots::lines(
            &dir.join(format!("{s}-shear")),
            &Chart {
                title: &format!("{}: measurement spheres, shear", r.name),
                x: "radial-axial shear strain gamma_rz (%)",
                y: "radial-axial shear stress tau_rz (kPa)",
                series: shear,
                log_x: false,
            },
        )?;
    }
    match ledger {
        Some((slip, classes)) => {
            let _ = writeln!(
                md,
                "![loops](plots/{s}-loops.png) ![energy](plots/{s}-energy.png)\n\n\
                 ![zones](plots/{s}-zones.png) ![classes](plots/{s}-classes.png) \
                 ![shear](plots/{s}-shear.png)\n\n\
                 Slip dissipation by zone (kJ, zones 1-3 at the piston from the rod outwards, \
                 4-9 the bands beside it): {}. By contact class (slip + dashpot, kJ): {}.\n",
                slip.iter()
                    .map(|v| format!("{v:.2}"))
                    .collect::<Vec<_>>()
                    .join(", "),
                classes
            );
        }
        None => {
            let engine = r.summary.engine.as_deref().unwrap_or("psd");
            let _ = writeln!(
                md,
                "![loops](plots/{s}-loops.png)\n\nA run of {engine}: no energy ledger and no \
                 zones (psd keeps them; the work of the piston is in trace.csv).\n"
            );
        }
    }
    Ok(())
}

/// The energy-ledger history and the dissipation by zone and by contact class of a psd run;
/// returns the slip by zone and the class line for the text.
fn ledger_plots(
    dir: &Path,
    r: &Run,
    zones: &crate::rundata::Table,
    s: &str,
) -> Result<(Vec<f64>, String), String> {
    // energy histories
    let t = r.trace.col("t_s")?;
    let names = [
        ("w_in_j", "input work"),
        ("e_slip_j", "slip"),
        ("e_dashpot_j", "dashpot"),
        ("e_strain_j", "strain (stored)"),
        ("e_kinetic_j", "kinetic"),
        ("residual_j", "closure residual"),
    ];
    let mut es = Vec::new();
    for (i, (col, label)) in names.iter().enumerate() {
        let v = r.trace.col(col)?;
        es.push(Series::line(
            *label,
            t.iter().zip(&v).map(|(t, v)| (*t, v / 1e3)).collect(),
            PALETTE[i],
        ));
    }
    plots::lines(
        &dir.join(format!("{s}-energy")),
        &Chart {
            title: &format!("{}: energy ledger", r.name),
            x: "time t (s)",
            y: "energy (kJ)",
            series: es,
            log_x: false,
        },
    )?;
    // dissipation by zone and by contact class (slip, dashpot) at the end
    let last = zones.rows.last().ok_or("zones.csv: no rows")?;
    let col = |name: String| -> Result<f64, String> {
        let k = zones
            .header
            .iter()
            .position(|h| *h == name)
            .ok_or(format!("zones.csv: {name} missing"))?;
        Ok(last[k] / 1e3)
    };
    let split = |prefixes: &[String]| -> Result<(Vec<f64>, Vec<f64>), String> {
        let slip = prefixes.iter().map(|p| col(format!("{p}_slip_j")));
        let dash = prefixes.iter().map(|p| col(format!("{p}_dashpot_j")));
        Ok((
            slip.collect::<Result<_, _>>()?,
            dash.collect::<Result<_, _>>()?,
        ))
    };
    let (slip, dash) = split(&(1..=9).map(|z| format!("zone{z}")).collect::<Vec<_>>())?;
    let (class_slip, class_dash) = split(&CLASSES.map(|c| c.0.to_string()))?;
    for (name, title, labels, slip, dash) in [
        (
            "zones",
            "dissipation by zone",
            (1..=9).map(|z| format!("{z}")).collect(),
            slip.clone(),
            dash,
        ),
        (
            "classes",
            "dissipation by contact class",
            CLASSES.map(|c| c.1.to_string()).to_vec(),
            class_slip.clone(),
            class_dash.clone(),
        ),
    ] {
        plots::bars(
            &dir.join(format!("{s}-{name}")),
            &Bars {
                title: &format!("{}: {title}", r.name),
                y: "energy (kJ)",
                labels,
                groups: vec![
                    ("slip".into(), PALETTE[0], slip),
                    ("dashpot".into(), PALETTE[1], dash),
                ],
            },
        )?;
    }
    let classes = CLASSES
        .iter()
        .zip(class_slip.iter().zip(&class_dash))
        .map(|(c, (a, b))| format!("{} {:.2}", c.1, a + b))
        .collect::<Vec<_>>()
        .join(", ");
    Ok((slip, classes))
}

/// Contact classes of zones.csv: column prefix (the run contract's names) and label.
const CLASSES: [(&str, &str); 3] = [
    (contract::CLASS_NAMES[0], "grain-grain"),
    (contract::CLASS_NAMES[1], "grain-piston"),
    (contract::CLASS_NAMES[2], "grain-housing and plates"),
];

fn matching_peaks<'a>(r: &Run, peaks: &'a [Peak]) -> Option<&'a Peak> {
    if r.configuration() != "base" {
        return None;
    }
    crate::fidelity::published_peak(peaks, r.summary.pressure_mpa, r.summary.u0_mm)
}

fn summary_plots(
    md: &mut String,
    dir: &Path,
    runs: &[Run],
    law: Option<&LawFile>,
    peaks: &[Peak],
) -> Result<(), String> {
    let _ = writeln!(md, "## Across runs\n");
    if let Some(l) = law {
        let pts = (0..=100)
            .map(|i| {
                let x = 2.5 * i as f64 / 100.0;
                (x, l.law.phi.eval(x))
            })
            .collect();
        plots::lines(
            &dir.join("phi_u"),
            &Chart {
                title: "Phi_u(u/R) of the law",
                x: "u / R",
                y: "Phi_u",
                series: vec![Series::line("Phi_u", pts, LAW_COLOR)],
                log_x: false,
            },
        )?;
        let _ = writeln!(md, "![Phi_u](plots/phi_u.png)\n");
    }
    // peak force against p, by amplitude and cycle, base configuration only
    let mut series = Vec::new();
    let mut k = 0;
    for u0 in [40.0, 60.0] {
        if crate::rundata::peak_vs_p(runs, u0, 0).is_empty() {
            continue;
        }
        for (c, label) in [(0usize, "cycle 1"), (usize::MAX, "last cycle")] {
            let mut pts = crate::rundata::peak_vs_p(runs, u0, c);
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            series.push(Series::markers(
                format!("DEM u0 {u0} mm, {label}"),
                pts,
                plots::color(k),
            ));
            k += 1;
        }
        let published: Vec<(f64, f64)> = peaks
            .iter()
            .filter(|p| (p.u0 * 1e3 - u0).abs() < 1e-6)
            .map(|p| (p.conditions.pressure / 1e6, p.force / 1e3))
            .collect();
        if !published.is_empty() {
            series.push(Series::markers(
                format!("published u0 {u0} mm"),
                published,
                plots::color(k + 4),
            ));
        }
        if let Some(l) = law {
            // the law at its data's sphere radius, frequency and cycle count
            let v = &l.validity;
            let freq = v.freq_hz.as_ref().map(|f| f.min).unwrap_or(20.0);
            let cycles = v.cycles.max.round().max(1.0) as u32;
            let pts = (1..=5)
                .map(|p| {
                    let c = fit::law::Conditions {
                        pressure: p as f64 * 1e6,
                        radius: v.radius_mm.min * 1e-3,
                    };
                    let case = fit::data::Case::sinusoid(
                        "law",
                        c,
                        u0 * 1e-3,
                        freq,
                        cycles,
                        fit::export::PER_CYCLE,
                    );
                    let f = l.law.simulate(&c, &case.u, Some(&case.v));
                    (p as f64, f.iter().fold(0.0f64, |a, b| a.max(*b)) / 1e3)
                })
                .collect();
            series.push(Series::line(
                format!("law u0 {u0} mm"),
                pts,
                plots::color(k + 5),
            ));
        }
    }
    if !series.is_empty() {
        plots::lines(
            &dir.join("peak_vs_p"),
            &Chart {
                title: "Peak force against pressure (base configuration)",
                x: "pressure p (MPa)",
                y: "peak force (kN)",
                series,
                log_x: false,
            },
        )?;
        let _ = writeln!(md, "![peak vs p](plots/peak_vs_p.png)\n");
    }
    Ok(())
}

fn metrics_table(md: &mut String, dirs: &[PathBuf], l: &LawFile) -> Result<(), String> {
    let _ = writeln!(
        md,
        "## The law against each run\n\n| run | NRMSE | F+ error per cycle | energy error per cycle |\n|---|---|---|---|"
    );
    for d in dirs {
        let Ok(case) = read_run_dir(d) else {
            let _ = writeln!(
                md,
                "| {} | the law is for one-sphere pistons | | |",
                crate::rundata::run_name(d)
            );
            continue;
        };
        let f = l.law.simulate(&case.conditions, &case.u, Some(&case.v));
        let m = fit::metrics::compare(&case, &f);
        let pct = |v: &[f64]| {
            v.iter()
                .map(|e| format!("{:+.1}%", 100.0 * e))
                .collect::<Vec<_>>()
                .join(" / ")
        };
        let _ = writeln!(
            md,
            "| {} | {:.3} | {} | {} |",
            crate::rundata::run_name(d),
            m.nrmse,
            pct(&m.peak_error_pos),
            pct(&m.energy_error)
        );
    }
    let _ = writeln!(md);
    Ok(())
}

fn fidelity(md: &mut String, runs: &[Run], peaks: &[Peak]) -> Result<(), String> {
    let _ = writeln!(
        md,
        "## Fidelity\n\n### DEM against the published peaks\n\n| run | published kN | DEM F+ per cycle kN | error per cycle |\n|---|---|---|---|"
    );
    for r in runs {
        if let Some(p) = matching_peaks(r, peaks) {
            let pf = p.force / 1e3;
            let pk = r.peaks_pos();
            let list = |f: &dyn Fn(f64) -> String| {
                pk.iter().map(|&v| f(v)).collect::<Vec<_>>().join(" / ")
            };
            let _ = writeln!(
                md,
                "| {} | {:.0} | {} | {} |",
                r.name,
                pf,
                list(&|v| format!("{v:.1}")),
                list(&|v| format!("{:+.0}%", 100.0 * (v - pf) / pf)),
            );
        }
    }
    crate::fidelity::published_features(md, runs, peaks);
    crate::fidelity::first_strokes(md, runs, peaks)?;
    crate::fidelity::stress_state(md, runs);
    let _ = writeln!(
        md,
        "\n### Loop shape\n\n| run | cycle-1 F+ / later mean | end stiffening: mean F at u > 0.9 u0 over mean F at 0.3-0.6 u0, loading branch, last cycle |\n|---|---|---|"
    );
    for r in runs {
        let pk = r.peaks();
        let ratio = if pk.len() > 1 {
            let later = pk[1..].iter().map(|c| c.1).sum::<f64>() / (pk.len() - 1) as f64;
            format!("{:.2}", pk[0].1 / later)
        } else {
            "one cycle".into()
        };
        let _ = writeln!(
            md,
            "| {} | {} | {:.2} |",
            r.name,
            ratio,
            analysis::end_stiffening(r)?
        );
    }
    // peak against p: R^2 of a line, per amplitude
    let _ = writeln!(md, "\n### Peak force against pressure\n");
    let mut fitted = false;
    for u0 in [40.0, 60.0] {
        for (c, label) in [(0usize, "cycle 1"), (usize::MAX, "last cycle")] {
            let pts = crate::rundata::peak_vs_p(runs, u0, c);
            if analysis::distinct_x(&pts) >= 3 {
                fitted = true;
                let (a, b, r2) = analysis::line_fit(&pts);
                let _ = writeln!(
                    md,
                    "- u0 = {u0} mm, {label}: F = {a:.1} + {b:.1} p kN (p in MPa), R^2 = {r2:.3} ({} runs)",
                    pts.len()
                );
            }
        }
    }
    if !fitted {
        let _ = writeln!(
            md,
            "No line: it needs base-configuration runs at three or more pressures with one u0 \
             (40 or 60 mm)."
        );
    }
    crate::fidelity::loading_rate(md, runs)?;
    // configurations against the base run of the same p, u0, frequency and grains
    let _ = writeln!(
        md,
        "\n### Piston configurations against the base case\n\n| run | configuration | base run | F+ cycle 1 | F+ last | energy per cycle (mean) |\n|---|---|---|---|---|---|"
    );
    for r in runs.iter().filter(|r| r.configuration() != "base") {
        // the base run of the same p, u0 and grains; for a grain-size configuration, the one
        // of the same mean radius (1-5 mm against 2-4 mm, both 3 mm, at any scale K)
        let mean_r = |x: &Run| {
            let g = &x.summary.scene.grains;
            g.radius_min_mm + g.radius_max_mm
        };
        let same_point = |b: &&Run| {
            b.configuration() == "base"
                && b.summary.pressure_mpa == r.summary.pressure_mpa
                && b.summary.u0_mm == r.summary.u0_mm
                && b.summary.freq_hz == r.summary.freq_hz
        };
        let base = runs
            .iter()
            .filter(same_point)
            .find(|b| b.json["scene"]["grains"] == r.json["scene"]["grains"])
            .or_else(|| {
                runs.iter()
                    .filter(same_point)
                    .find(|b| mean_r(b) == mean_r(r))
            });
        let Some(base) = base else {
            let _ = writeln!(
                md,
                "| {} | {} | none with the same p, u0 and grains | | | |",
                r.name,
                r.configuration()
            );
            continue;
        };
        let (pr, pb) = (r.peaks(), base.peaks());
        let rel = |a: f64, b: f64| format!("{:+.0}%", 100.0 * (a - b) / b);
        let mean = |v: Vec<f64>| v.iter().sum::<f64>() / v.len().max(1) as f64;
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} |",
            r.name,
            r.configuration(),
            base.name,
            rel(pr[0].1, pb[0].1),
            rel(pr[pr.len() - 1].1, pb[pb.len() - 1].1),
            rel(mean(r.energy_per_cycle()?), mean(base.energy_per_cycle()?))
        );
    }
    let _ = writeln!(md);
    Ok(())
}
