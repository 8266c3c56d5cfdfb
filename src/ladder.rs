//! `psd-fit ladder`: what resolution, grain shape and loading frequency cost and how far each
//! moves the answer. The base damper at p = 1 MPa, u0 = 60 mm (the amplitude of the
//! configuration study of reference section 1) at grain-radius scale K = 4, 3, 2, 1.5, 1; at
//! K = 3 also spheres with rolling resistance, polyhedra, and 10 and 5 Hz; at K = 4 rolling
//! resistance and polyhedra again (polyhedra cost tens of times more per grain-step). Each variant is a
//! scene; a run directory already holding a finished run of exactly that scene is reused, a
//! missing one is run (with `--run`), so the ladder can be built over several sessions. The
//! finest sphere run present is the reference; errors are in the cycle-1 peak force and the
//! cycle-1 energy (the finest run may have one cycle only), plus the fitted law's error and
//! evaluation time against the same reference.

use crate::fitcli::{data_dir, read_law};
use crate::plots::{self, Chart, Series};
use crate::rundata::Run;
use dem::output::write_atomic;
use dem::scene::{Consolidation, Scene, Shape};
use std::fmt::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(clap::Args)]
pub struct LadderArgs {
    /// Where the ladder's runs live (one directory per variant).
    #[arg(long, default_value = "data/dem/ladder")]
    runs: PathBuf,
    /// Run the variants that have no finished run yet (long: hours for K = 1).
    #[arg(long)]
    run: bool,
    /// Only these variants (comma separated names, e.g. k4,k3).
    #[arg(long, value_delimiter = ',')]
    only: Vec<String>,
    /// Worker threads for the runs.
    #[arg(long)]
    threads: Option<usize>,
    /// Law to score against the reference run; default data/law/default.json.
    #[arg(long)]
    law: Option<PathBuf>,
    /// Write the scene of each chosen variant that has no finished run into its directory and
    /// print one `psd-fit simulate` line per run (for GNU parallel, a Slurm array or nohup),
    /// then stop.
    #[arg(long)]
    print_commands: bool,
    /// Output directory of the table and the Pareto plot.
    #[arg(long, default_value = "reports/ladder")]
    out: PathBuf,
}

/// A ladder variant: name, what it is, and its scene.
pub struct Variant {
    pub name: &'static str,
    pub what: &'static str,
    pub scene: Scene,
}

/// The base damper at grain-radius scale K, at the porosity its grains can reach
/// (`dem::scene::coarse_porosity`: 0.41 at K = 4, 0.40 finer).
fn base(k: f64, freq: f64, cycles: u32) -> Scene {
    let mut s = Scene::default();
    // the committed rungs (data/dem/ladder) sum in the chunks before 2026-12-18, and a rung
    // is reused only where its scene is this one
    s.numerics.sum_chunk_grains = dem::scene::Numerics::sum_chunk_before_2026_12_18();
    s.grains.radius_min_mm = 2.0 * k;
    s.grains.radius_max_mm = 4.0 * k;
    s.grains.porosity = dem::scene::coarse_porosity(k);
    s.loading.amplitude_mm = 60.0;
    s.loading.frequency_hz = freq;
    s.loading.cycles = cycles;
    s
}

fn rolling(k: f64) -> Scene {
    let mut s = base(k, 20.0, 3);
    s.contact.grain_grain.rolling_friction = Some(0.1);
    s
}

/// Polyhedra rounded by 0.3 of their radius: coarse grains under the piston's thrust overlap
/// by tens of percent of a radius (a 1e7 N/m contact carrying kN), and at the default rounding
/// 0.15 the cores of two K = 4 grains met within the second cycle (k4-poly blew up at
/// t = 0.054 s).
fn poly(k: f64) -> Scene {
    let mut s = base(k, 20.0, 3);
    s.grains.shape = Shape::Polyhedron;
    s.grains.polyhedron.rounding = 0.3;
    s
}

pub fn variants() -> Vec<Variant> {
    vec![
        Variant {
            name: "k4",
            what: "spheres, K = 4",
            scene: base(4.0, 20.0, 3),
        },
        Variant {
            name: "k3",
            what: "spheres, K = 3",
            scene: base(3.0, 20.0, 3),
        },
        Variant {
            name: "k2",
            what: "spheres, K = 2",
            scene: base(2.0, 20.0, 3),
        },
        Variant {
            name: "k1.5",
            what: "spheres, K = 1.5",
            scene: base(1.5, 20.0, 3),
        },
        Variant {
            name: "k1",
            what: "spheres, K = 1 (the reference's grains), one cycle",
            scene: base(1.0, 20.0, 1),
        },
        Variant {
            name: "k3-rolling",
            what: "spheres with rolling resistance mu_r = 0.1, K = 3",
            scene: rolling(3.0),
        },
        Variant {
            name: "k3-poly",
            what: "polyhedra (rounding 0.3), K = 3",
            scene: poly(3.0),
        },
        Variant {
            name: "k4-rolling",
            what: "spheres with rolling resistance mu_r = 0.1, K = 4",
            scene: rolling(4.0),
        },
        Variant {
            name: "k4-poly",
            what: "polyhedra (rounding 0.3), K = 4",
            scene: poly(4.0),
        },
        Variant {
            name: "k4-poly-iso",
            what: "polyhedra (rounding 0.3), K = 4, consolidated without friction",
            scene: {
                let mut s = poly(4.0);
                s.preparation.consolidation = Consolidation::Frictionless;
                s
            },
        },
        Variant {
            name: "k3-f10",
            what: "spheres, K = 3, 10 Hz",
            scene: base(3.0, 10.0, 3),
        },
        Variant {
            name: "k3-f5",
            what: "spheres, K = 3, 5 Hz",
            scene: base(3.0, 5.0, 3),
        },
    ]
}

/// Write a variant's scene to DIR/scene.toml (with a header line saying what made it).
fn write_scene(dir: &Path, scene: &Scene) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("creating {}: {e}", dir.display()))?;
    write_atomic(&dir.join("scene.toml"), scene.to_toml().as_bytes())
        .map_err(|e| format!("writing {}: {e}", dir.display()))
}

/// The finished run of exactly this scene in `dir`, if there is one.
fn finished(dir: &Path, scene: &Scene) -> Option<Run> {
    let run = Run::read(dir).ok()?;
    let stored: Scene = serde_json::from_value(run.json["scene"].clone()).ok()?;
    (stored == *scene).then_some(run)
}

pub fn run_ladder(a: LadderArgs) -> Result<(), String> {
    let all = variants();
    for o in &a.only {
        if !all.iter().any(|v| v.name == o) {
            let names: Vec<&str> = all.iter().map(|v| v.name).collect();
            return Err(format!(
                "--only {o}: no such variant; the variants are {}",
                names.join(", ")
            ));
        }
    }
    let chosen: Vec<&Variant> = all
        .iter()
        .filter(|v| a.only.is_empty() || a.only.iter().any(|o| o == v.name))
        .collect();
    let mut rows: Vec<(&Variant, Run)> = Vec::new();
    for v in &chosen {
        let dir = a.runs.join(v.name);
        if let Some(r) = finished(&dir, &v.scene) {
            rows.push((v, r));
            continue;
        }
        if a.print_commands {
            // a run in progress keeps its scene and is resumed, not restarted
            if !dir.join(crate::simulate::CHECKPOINT).exists() {
                write_scene(&dir, &v.scene)?;
            }
            if let Some(line) = crate::pending::run_command(&dir, a.threads) {
                println!("{line}");
            }
            continue;
        }
        if !a.run {
            eprintln!(
                "ladder: {}: no finished run in {} (add --run to make it)",
                v.name,
                dir.display()
            );
            continue;
        }
        write_scene(&dir, &v.scene)?;
        eprintln!("ladder: running {} ({})", v.name, v.what);
        crate::simulate::simulate_scene(&v.scene, &dir, a.threads, true)?;
        rows.push((v, Run::read(&dir)?));
    }
    if a.print_commands {
        return Ok(());
    }
    if rows.is_empty() {
        return Err("ladder: no finished runs to compare".into());
    }
    let law_path = a
        .law
        .clone()
        .unwrap_or_else(|| data_dir().join("law/default.json"));
    let law = read_law(&law_path)?;
    table_and_plot(&a.out, &rows, &law, &law_path)
}

fn table_and_plot(
    out: &Path,
    rows: &[(&Variant, Run)],
    law: &fit::calibrate::LawFile,
    law_path: &Path,
) -> Result<(), String> {
    // the reference: the finest sphere run at 20 Hz without rolling resistance
    let reference = rows
        .iter()
        .filter(|(v, _)| !v.name.contains('-'))
        .min_by(|a, b| a.1.r_min_mm().total_cmp(&b.1.r_min_mm()))
        .ok_or("ladder: no plain sphere run to use as the reference")?;
    let ref_peak = reference.1.peaks()[0].1;
    let ref_e = reference.1.energy_per_cycle()?[0];
    let mut md = String::new();
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let _ = writeln!(
        md,
        "# Resolution ladder\n\nMade by `{command}` (psd {}). The base damper (one sphere R = 30 mm) \
         at p = 1 MPa, u0 = 60 mm. Reference: `{}` ({}). Errors are of the cycle-1 peak force F+ \
         and the cycle-1 input work (= energy dissipated in the cycle) against the reference. \
         Wall times are those in each run.json (this machine, 1 thread, other work sharing the \
         two cores), grain-steps the machine-independent cost. The ledger closure is |W_in - dE - \
         dissipation| / W_in: 1e-4 for spheres; a run far above it is not trustworthy.\n",
        env!("CARGO_PKG_VERSION"),
        reference.0.name,
        reference.0.what
    );
    let _ = writeln!(
        md,
        "| variant | what | grains | steps | grain-steps | wall s | ledger closure | F+ per cycle kN | E per cycle kJ | F+1 error | E1 error |\n|---|---|---|---|---|---|---|---|---|---|---|"
    );
    let mut series = Vec::new();
    for (k, (v, r)) in rows.iter().enumerate() {
        let pk = r.peaks();
        let e = r.energy_per_cycle()?;
        let (pe, ee) = ((pk[0].1 - ref_peak) / ref_peak, (e[0] - ref_e) / ref_e);
        let gs = (r.summary.grains as f64) * (r.summary.steps as f64);
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {:.2e} | {:.0} | {} | {} | {} | {:+.1}% | {:+.1}% |",
            v.name,
            v.what,
            (r.summary.grains as f64),
            (r.summary.steps as f64),
            gs,
            r.summary.wall_s,
            crate::rundata::closure_cell(r.summary.energy_closure),
            pk.iter()
                .map(|c| format!("{:.1}", c.1))
                .collect::<Vec<_>>()
                .join(" / "),
            e.iter()
                .map(|e| format!("{:.2}", e / 1e3))
                .collect::<Vec<_>>()
                .join(" / "),
            100.0 * pe,
            100.0 * ee
        );
        series.push(Series::markers(
            format!("{} peak", v.name),
            vec![(r.summary.wall_s, 100.0 * pe.abs())],
            plots::color(k),
        ));
    }
    // the law against the reference run: error and evaluation time
    let case = fit::data::read_run_dir(&reference.1.dir)?;
    let reps = 20;
    let start = Instant::now();
    let mut f = Vec::new();
    for _ in 0..reps {
        f = law.law.simulate(&case.conditions, &case.u, Some(&case.v));
    }
    let eval_s = start.elapsed().as_secs_f64() / reps as f64;
    let m = fit::metrics::compare(&case, &f);
    let _ = writeln!(
        md,
        "\nThe fitted law (`{}`) against the reference run: NRMSE {:.3}, cycle-1 peak error {:+.1}%, \
         cycle-1 energy error {:+.1}%, evaluated in {:.2e} s ({} samples).\n",
        law_path.display(),
        m.nrmse,
        100.0 * m.peak_error_pos[0],
        100.0 * m.energy_error[0],
        eval_s,
        case.u.len()
    );
    series.push(Series::markers(
        "law peak",
        vec![(eval_s, 100.0 * m.peak_error_pos[0].abs())],
        plotters::style::RGBColor(0, 0, 0),
    ));
    for (k, (v, r)) in rows.iter().enumerate() {
        let ee = (r.energy_per_cycle()?[0] - ref_e) / ref_e;
        let mut s = Series::rings(
            format!("{} energy", v.name),
            vec![(r.summary.wall_s, 100.0 * ee.abs())],
            plots::color(k),
        );
        s.name.clear(); // one legend entry per variant
        series.push(s);
    }
    std::fs::create_dir_all(out).map_err(|e| format!("creating {}: {e}", out.display()))?;
    plots::lines(
        &out.join("pareto"),
        &Chart {
            title: "Error against run time (cycle 1, vs the finest run)",
            x: "wall time (s, log)",
            y: "|error| (%)",
            series,
            log_x: true,
        },
    )?;
    let _ = writeln!(md, "![pareto](pareto.png)\n\nEach variant's dot is its peak-force error, the ring in its colour its energy error.\n");
    write_atomic(&out.join("ladder.md"), md.as_bytes())
        .map_err(|e| format!("writing {}: {e}", out.display()))?;
    eprintln!(
        "ladder: {} ({} variants)",
        out.join("ladder.md").display(),
        rows.len()
    );
    Ok(())
}
