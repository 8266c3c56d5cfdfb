//! The fitting commands: `calibrate`, `predict`, `export`, `check`. Each parses its arguments,
//! calls the `fit` crate and prints; file outputs are written atomically.

use crate::limits;
use dem::output::write_atomic;
use dem::resolve::short;
use fit::calibrate::{calibrate, LawFile, Options};
use fit::data::{parse_peaks, read_loop_csv, read_run_dir, Case, Peak, PUBLISHED_PEAKS};
use fit::export::{self, DesignRow};
use fit::law::Conditions;
use std::path::{Path, PathBuf};

/// Where the committed reference data live: ./data when run from the repository, else the
/// repository this binary was built from.
pub fn data_dir() -> PathBuf {
    let local = PathBuf::from("data");
    if local.join("published").is_dir() {
        local
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("data")
    }
}

/// The reference DEM set `calibrate` uses by default: one resolution (data/dem/README.md says
/// why this one), every finished run in it.
pub const DEFAULT_RUNS: &str = "dem/k1.5";

/// The default calibration data: every finished run under data/dem/k1.5, the nine isotropic
/// (p, u0) trials at K = 1.5 (the frictional set before 2026-12-17 is data/dem/legacy/k1.5).
fn default_runs() -> Vec<PathBuf> {
    crate::rundata::dirs_with(&data_dir().join(DEFAULT_RUNS), "run.json", 3).unwrap_or_default()
}

/// The replicates of the default set (seeds 2 and 3 of three of its cases): scored, never
/// fitted, whenever `calibrate` uses the default data, so each of those cases carries its noise
/// floor.
pub const DEFAULT_SEEDS: &str = "dem/k1.5-seeds";

/// The finest DEM run of the damper (K = 1, the resolution ladder's reference): scored, never
/// fitted, whenever `calibrate` uses the default data, so every law.json says how far the law
/// is from the DEM's best answer as well as from the runs it was fitted to.
pub const REFERENCE_RUN: &str = "dem/ladder/k1";

pub fn load_inputs(inputs: &[PathBuf]) -> Result<Vec<Case>, String> {
    inputs
        .iter()
        .map(|p| {
            if p.is_dir() {
                read_run_dir(p)
            } else if p.extension().map(|e| e == "csv").unwrap_or(false) {
                read_loop_csv(p)
            } else {
                Err(format!(
                    "{}: give a simulate output directory (with run.json) or a loop .csv",
                    p.display()
                ))
            }
        })
        .collect()
}

#[derive(clap::Args)]
pub struct CalibrateArgs {
    /// simulate output directories and digitized loop CSVs; none: the committed reference runs
    /// in data/dem/k1.5 and the published peaks.
    inputs: Vec<PathBuf>,
    /// Where to write the law.
    #[arg(long)]
    out: PathBuf,
    /// Published peak forces to fit as well (CSV); default: the four of the reference.
    #[arg(long)]
    peaks: Option<PathBuf>,
    /// Leave the published peaks out.
    #[arg(long)]
    no_peaks: bool,
    /// Degree of the Bernstein polynomial Phi_u.
    #[arg(long, default_value_t = 6)]
    degree: usize,
    /// Weight of each published peak against a whole loop.
    #[arg(long, default_value_t = 1.0)]
    peak_weight: f64,
    /// Seed of the global search.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Skip the leave-one-case-out validation.
    #[arg(long)]
    no_loo: bool,
    /// The law family: makris (F = Pi_SD p R^2 Phi_u(|u|/R) z), or makris with any of +alpha
    /// (Q ~ p^alpha), +memory (virgin loading), +direction (Phi_u apart away from and towards
    /// the centre), +kappa (the memory's gain ~ p^-kappa; with +memory), +territory (the
    /// memory's peak where the piston pushes into ground it has not swept, on each side, none
    /// on swept ground; with +memory), in that order (e.g. makris+alpha+direction); full: alpha, memory and direction; full+kappa: all four. The
    /// default is the variants table's choice on the default data (README).
    #[arg(long, default_value = "makris+memory+direction+kappa")]
    law: String,
    /// Weight of Phi_u's second differences against the data (larger: smoother Phi_u).
    #[arg(long, default_value_t = 1e-6)]
    smoothing: f64,

    /// Fit the published peaks as well as the loops (by default they are scored only).
    #[arg(long)]
    fit_peaks: bool,
    /// Also fit and validate every law family (leave one case out each; minutes) and store
    /// the table in law.json.
    #[arg(long)]
    variants: bool,
    /// Design amplitudes of the printed table (mm).
    #[arg(long, default_value = "20,40,60", value_delimiter = ',')]
    amplitudes_mm: Vec<f64>,
    /// Runs or loop CSVs to score the law on without fitting them (set "reference" in the
    /// table and law.json); default with the default data: the K = 1 run, data/dem/ladder/k1.
    #[arg(long, num_args = 1..)]
    reference: Vec<PathBuf>,
    /// Replicates of fitted runs (the same damper, other seeds), scored without fitting (set
    /// "seed"): each fitted case with replicates gets its noise floor, max(0.03, 1.5 x the
    /// force NRMSE between it and them), in the table and law.json; default with the default
    /// data: every run in data/dem/k1.5-seeds.
    #[arg(long, num_args = 1..)]
    seeds: Vec<PathBuf>,
}

/// The variants table: each law family's parameter count and held-out errors.
fn variants_table(f: &LawFile) -> String {
    let mut s = format!(
        "{:<28} {:>6} {:>11} {:>11} {:>10} {:>10} {:>10}\n",
        "law family", "extra", "train NRMSE", "held NRMSE", "held max", "peak1 max", "ED max"
    );
    for v in &f.variants {
        s += &format!(
            "{:<28} {:>6} {:>11.4} {:>11.4} {:>10.4} {:>9.1}% {:>9.1}%{}\n",
            v.family,
            v.extra_parameters,
            v.train_nrmse_mean,
            v.held_out_nrmse_mean,
            v.held_out_nrmse_max,
            100.0 * v.held_out_peak1_max,
            100.0 * v.held_out_energy_max,
            if v.chosen {
                "  <- smallest within 2 % of the best"
            } else {
                ""
            }
        );
    }
    s
}

fn fit_table(f: &LawFile) -> String {
    let mut s = format!(
        "{:<34} {:>9} {:>6} {:>6} {:>8} {:>9} {:>9} {:>9} {:>7}\n",
        "case", "set", "p MPa", "u0 mm", "NRMSE", "F+1 err", "F-1 err", "ED err", "floor"
    );
    for c in &f.cases {
        let m = &c.metrics;
        let pct = |v: Option<&f64>| {
            v.map(|x| format!("{:+.1}%", 100.0 * x))
                .unwrap_or("-".into())
        };
        s += &format!(
            "{:<34} {:>9} {:>6} {:>6} {:>8} {:>9} {:>9} {:>9} {:>7}\n",
            c.name.chars().take(34).collect::<String>(),
            c.set,
            c.pressure_mpa,
            c.u0_mm,
            if c.set == "peak" {
                "-".into()
            } else {
                format!("{:.4}", m.nrmse)
            },
            pct(m.peak_error_pos.first()),
            pct(m.peak_error_neg.first()),
            if m.energy_error.is_empty() {
                "-".into()
            } else {
                format!("{:.1}%", 100.0 * m.max_abs_energy_error())
            },
            c.noise_floor
                .map(|x| format!("{x:.4}"))
                .unwrap_or("-".into())
        );
    }
    s
}

/// Most law samples one command simulates (about 1 s and 0.5 GB of history).
pub const MAX_SAMPLES: u64 = 20_000_000;

/// Refuse a simulation of more than MAX_SAMPLES samples before allocating it.
fn check_samples(n: u64, what: &str) -> Result<(), String> {
    if n > MAX_SAMPLES {
        return Err(format!(
            "{what}: {n} law samples asked for, more than {MAX_SAMPLES}; give fewer cycles"
        ));
    }
    Ok(())
}

fn check_amplitudes(a: &[f64]) -> Result<Vec<f64>, String> {
    if a.is_empty() {
        return Err("--amplitudes-mm: give positive amplitudes in mm, e.g. 20,40,60".into());
    }
    a.iter()
        .map(|&v| {
            limits::in_range("--amplitudes-mm", v, limits::AMPLITUDE_MM, "mm").map(|v| v * 1e-3)
        })
        .collect()
}

/// The design point: the given pressure and radius, or the data's smallest pressure and radius.
pub fn design_conditions(
    f: &LawFile,
    p_mpa: Option<f64>,
    r_mm: Option<f64>,
) -> Result<Conditions, String> {
    let p = p_mpa.unwrap_or(f.validity.pressure_mpa.min);
    let r = r_mm.unwrap_or(f.validity.radius_mm.min);
    let p = limits::in_range("--p-mpa", p, limits::PRESSURE_MPA, "MPa")?;
    let r = limits::in_range("--radius-mm", r, limits::RADIUS_MM, "mm")?;
    Ok(Conditions {
        pressure: p * 1e6,
        radius: r * 1e-3,
    })
}

fn rows(f: &LawFile, c: &Conditions, amps: &[f64], cycles: u32) -> Vec<DesignRow> {
    amps.iter()
        .map(|&a| export::design_row(&f.law, c, a, cycles))
        .collect()
}

pub fn run_calibrate(a: CalibrateArgs) -> Result<(), String> {
    let amps = check_amplitudes(&a.amplitudes_mm)?;
    if a.degree > 20 {
        return Err(format!("--degree {}: at most 20", a.degree));
    }
    if !(a.smoothing.is_finite() && (0.0..=1e6).contains(&a.smoothing)) {
        return Err(format!(
            "--smoothing {}: must be a weight in [0, 1e6]",
            a.smoothing
        ));
    }
    if !(a.peak_weight.is_finite() && a.peak_weight >= 0.0) {
        return Err(format!("--peak-weight {}: must be >= 0", a.peak_weight));
    }
    let inputs = if a.inputs.is_empty() {
        default_runs()
    } else {
        a.inputs.clone()
    };
    let cases = load_inputs(&inputs)?;
    let peaks: Vec<Peak> = if a.no_peaks {
        vec![]
    } else if let Some(p) = &a.peaks {
        let text = std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
        parse_peaks(&text, &p.display().to_string())?
    } else {
        parse_peaks(PUBLISHED_PEAKS, "data/published/peaks.csv")?
    };
    let opt = Options {
        degree: a.degree,
        peak_weight: a.peak_weight,
        seed: a.seed,
        leave_one_out: !a.no_loo,
        family: fit::calibrate::Family::parse(&a.law)?,
        smoothing: a.smoothing,
        fit_peaks: a.fit_peaks,
        variants: a.variants,
        ..Options::default()
    };
    let reference = if !a.reference.is_empty() {
        load_inputs(&a.reference)?
    } else if a.inputs.is_empty() && data_dir().join(REFERENCE_RUN).join("run.json").exists() {
        load_inputs(&[data_dir().join(REFERENCE_RUN)])?
    } else {
        vec![]
    };
    let seeds = if !a.seeds.is_empty() {
        load_inputs(&a.seeds)?
    } else if a.inputs.is_empty() {
        let dirs = crate::rundata::dirs_with(&data_dir().join(DEFAULT_SEEDS), "run.json", 3)
            .unwrap_or_default();
        load_inputs(&dirs)?
    } else {
        vec![]
    };
    let start = std::time::Instant::now();
    let mut file = calibrate(&cases, &peaks, &opt)?;
    file.cases.extend(
        reference
            .iter()
            .map(|c| fit::validation::report(&file.law, c, "reference")),
    );
    fit::validation::score_seeds(&file.law, &cases, &seeds, &mut file.cases)?;
    let elapsed = start.elapsed().as_secs_f64();
    let json = serde_json::to_vec_pretty(&file).map_err(|e| e.to_string())?;
    write_atomic(&a.out, &json)?;
    println!(
        "calibrated on {} loops and {} published peaks in {:.2} s -> {}",
        cases.len(),
        peaks.len(),
        elapsed,
        a.out.display()
    );
    let l = &file.law;
    println!(
        "law {}: Pi_SD = {:.4} (p_ref = {:.3} MPa, alpha = {:.3}), Phi_u coefficients {:?} on |u|/R <= {:.3}, u_y/R = {:.4}, n = {:.3}, beta = {:.3}, dnu = {:.4}, virgin gain {:.3} over {:.3} R (gain ~ (p / p_ref)^-{:.3}){}",
        opt.family.name(),
        l.pi_sd,
        l.p_ref_pa / 1e6,
        l.alpha,
        l.phi.coefficients.iter().map(|c| (c * 1e4).round() / 1e4).collect::<Vec<_>>(),
        l.phi.x_max,
        l.uy_over_r,
        l.n,
        l.beta,
        l.dnu,
        l.virgin_gain,
        l.virgin_travel_over_r,
        l.virgin_pressure_exponent,
        l.virgin_far_side_over_r
            .map(|g| format!(", territory: far side fades over {g:.3} R"))
            .unwrap_or_default()
    );
    print!("\n{}", fit_table(&file));
    if !file.variants.is_empty() {
        print!(
            "\nlaw variants (leave one case out each):\n{}",
            variants_table(&file)
        );
    }
    for w in &file.warnings {
        println!("warning: {w}");
    }
    let c = design_conditions(&file, None, None)?;
    let cycles = (file.validity.cycles.max as u32).max(1);
    println!(
        "\ndesign table at p = {} MPa, R = {} mm, {} cycles:",
        c.pressure / 1e6,
        c.radius * 1e3,
        cycles
    );
    print!("{}", export::design_table(&rows(&file, &c, &amps, cycles)));
    Ok(())
}

pub fn read_law(path: &Path) -> Result<LawFile, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    LawFile::from_json(&text, &path.display().to_string())
}

#[derive(clap::Args)]
pub struct PredictArgs {
    law: PathBuf,
    #[arg(long)]
    p_mpa: f64,
    #[arg(long)]
    u0_mm: Option<f64>,
    #[arg(long)]
    freq_hz: Option<f64>,
    #[arg(long)]
    cycles: Option<u32>,
    /// Sphere radius (default: the radius of the calibration data).
    #[arg(long)]
    radius_mm: Option<f64>,
    /// Displacement history (CSV with t_s, u_mm) instead of a sinusoid.
    #[arg(long)]
    history: Option<PathBuf>,
    /// Samples per cycle of the sinusoid.
    #[arg(long, default_value_t = fit::export::PER_CYCLE)]
    per_cycle: usize,
    #[arg(long)]
    out: PathBuf,
}

pub fn run_predict(a: PredictArgs) -> Result<(), String> {
    let file = read_law(&a.law)?;
    let c = design_conditions(&file, Some(a.p_mpa), a.radius_mm)?;
    let (t, u) = match &a.history {
        Some(h) => fit::data::read_history(h)?,
        None => {
            let u0 = a
                .u0_mm
                .ok_or("--u0-mm: give the amplitude (mm) or --history")?;
            let f = a
                .freq_hz
                .ok_or("--freq-hz: give the frequency (Hz) or --history")?;
            let n = a
                .cycles
                .ok_or("--cycles: give the number of cycles or --history")?;
            let u0 = limits::in_range("--u0-mm", u0, limits::AMPLITUDE_MM, "mm")?;
            let f = limits::in_range("--freq-hz", f, limits::FREQ_HZ, "Hz")?;
            if n == 0 {
                return Err("--cycles 0: give at least one cycle".into());
            }
            if a.per_cycle < 8 {
                return Err("--per-cycle: at least 8 samples per cycle".into());
            }
            check_samples(n as u64 * a.per_cycle as u64, "--cycles x --per-cycle")?;
            let case = Case::sinusoid("predict", c, u0 * 1e-3, f, n, a.per_cycle);
            (case.t, case.u)
        }
    };
    let u0 = u.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let cycles = a.cycles.unwrap_or(1);
    for w in file.envelope_warnings(&c, u0, a.freq_hz, cycles) {
        eprintln!("warning: {w}");
    }
    let v = fit::data::velocity(&t, &u);
    let mut p = file.law.predictor(&c);
    p.u = u[0];
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(["t_s", "u_mm", "v_m_s", "force_kn", "z"])
        .map_err(|e| e.to_string())?;
    for k in 0..u.len() {
        let f = p.step(u[k], v[k]);
        let row = [t[k], u[k] * 1e3, v[k], f / 1e3, p.z];
        if row.iter().any(|x| !x.is_finite()) {
            return Err(format!(
                "predict: not written: the law gives a non-finite value at sample {k} (t = {} s, \
                 u = {} mm): the law's parameters or the inputs are outside any physical range",
                short(t[k]),
                short(u[k] * 1e3)
            ));
        }
        w.write_record(row.map(|x| x.to_string()))
            .map_err(|e| e.to_string())?;
    }
    write_atomic(&a.out, &w.into_inner().map_err(|e| e.to_string())?)
}

#[derive(clap::Args)]
pub struct ExportArgs {
    law: PathBuf,
    /// opensees-tcl, opensees-py, csi-wen, json or csv.
    #[arg(long)]
    format: String,
    #[arg(long, default_value = "20,40,60", value_delimiter = ',')]
    amplitudes_mm: Vec<f64>,
    /// Design pressure (default: the smallest pressure of the calibration data).
    #[arg(long)]
    p_mpa: Option<f64>,
    #[arg(long)]
    radius_mm: Option<f64>,
    /// Cycles of the design simulations (default: the most in the calibration data).
    #[arg(long)]
    cycles: Option<u32>,
    /// First OpenSees material tag (cards take tag-base, tag-base + 1, ...).
    #[arg(long, default_value_t = 1)]
    tag_base: u32,
    /// Design frequency of CSI's linear effective stiffness and damping (Hz).
    #[arg(long, default_value_t = 1.0)]
    freq_hz: f64,
    /// Write here instead of standard output.
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run_export(a: ExportArgs) -> Result<(), String> {
    let file = read_law(&a.law)?;
    let amps = check_amplitudes(&a.amplitudes_mm)?;
    let c = design_conditions(&file, a.p_mpa, a.radius_mm)?;
    let cycles = a.cycles.unwrap_or((file.validity.cycles.max as u32).max(1));
    if cycles == 0 {
        return Err("--cycles 0: at least 1".into());
    }
    check_samples(
        cycles as u64 * export::PER_CYCLE as u64 * amps.len() as u64,
        "--cycles (or the law's validity.cycles.max) x amplitudes",
    )?;
    for &amp in &amps {
        for w in file.envelope_warnings(&c, amp, None, cycles) {
            eprintln!("warning: {w}");
        }
    }
    if a.tag_base == 0 || a.tag_base > 2_000_000_000 {
        return Err(format!(
            "--tag-base {}: give a material tag in 1..2000000000",
            a.tag_base
        ));
    }
    if !(a.freq_hz.is_finite() && a.freq_hz > 0.0 && a.freq_hz <= 1e3) {
        return Err(format!(
            "--freq-hz {}: give a design frequency in (0, 1000] Hz",
            a.freq_hz
        ));
    }
    let rows = rows(&file, &c, &amps, cycles);
    limits::finite_fields("export", &rows)?;
    let text = match a.format.as_str() {
        "opensees-tcl" => export::opensees_tcl(&file, &c, &rows, a.tag_base),
        "opensees-py" => export::opensees_py(&file, &c, &rows, a.tag_base),
        "csi-wen" => export::csi_wen(&file, &c, &rows, a.freq_hz),
        "csv" => export::design_csv(&rows)?,
        "json" => serde_json::to_string_pretty(&serde_json::json!({
            "law": &file,
            "design_pressure_mpa": c.pressure / 1e6,
            "design_radius_mm": c.radius * 1e3,
            "design": &rows,
        }))
        .map_err(|e| e.to_string())?,
        other => {
            return Err(format!(
                "--format {other}: use opensees-tcl, opensees-py, csi-wen, json or csv"
            ))
        }
    };
    match &a.out {
        Some(p) => write_atomic(p, text.as_bytes()),
        None => {
            print!("{text}");
            Ok(())
        }
    }
}

#[derive(clap::Args)]
pub struct CheckArgs {
    law: PathBuf,
    /// simulate output directories (or loop CSVs) to check the law against.
    #[arg(required = true)]
    runs: Vec<PathBuf>,
    /// Largest force NRMSE; with `--seeds` the smaller of it and the noise floor applies.
    #[arg(long, required_unless_present = "seeds")]
    max_nrmse: Option<f64>,
    /// Largest relative error of the energy per cycle.
    #[arg(long)]
    max_energy_err: f64,
    /// Replicates of the one run checked (the same damper with other seeds): the NRMSE bound
    /// becomes the DEM's noise floor, max(0.03, 1.5 x the largest force NRMSE between the run
    /// and its replicates), or `--max-nrmse` where that is smaller.
    #[arg(long, num_args = 1.., value_name = "RUN")]
    seeds: Vec<PathBuf>,
}

/// The NRMSE bound of `check`: `--max-nrmse`, the noise floor of the replicates, or the
/// smaller of the two; with replicates, also the seed NRMSE it came from.
fn nrmse_bound(a: &CheckArgs, cases: &[Case]) -> Result<(f64, Option<f64>), String> {
    if a.seeds.is_empty() {
        let bound = a.max_nrmse.ok_or("give --max-nrmse or --seeds")?;
        return Ok((bound, None));
    }
    let [run] = cases else {
        return Err(format!(
            "--seeds: give one run to check against its replicates, not {}",
            cases.len()
        ));
    };
    let seeds = load_inputs(&a.seeds)?;
    for (s, path) in seeds.iter().zip(&a.seeds) {
        if !run.is_replicate_of(s) {
            return Err(format!(
                "--seeds {}: not a replicate of {} (p, u0, R, frequency and cycles must be the same; only the seed may differ)",
                path.display(),
                run.name
            ));
        }
    }
    let replicates: Vec<&Case> = seeds.iter().collect();
    let scatter = fit::validation::seed_scatter(run, &replicates).ok_or_else(|| {
        format!(
            "--seeds: the force NRMSE between {} and its replicates is not finite (a run with a constant force?)",
            run.name
        )
    })?;
    let floor = fit::metrics::noise_floor(scatter);
    Ok((a.max_nrmse.map_or(floor, |m| m.min(floor)), Some(scatter)))
}

/// Returns Ok(true) when every case is within the bounds.
pub fn run_check(a: CheckArgs) -> Result<bool, String> {
    for (name, v) in [
        ("--max-nrmse", a.max_nrmse),
        ("--max-energy-err", Some(a.max_energy_err)),
    ] {
        match v {
            Some(v) if !(v.is_finite() && v > 0.0) => {
                return Err(format!("{name} {v}: must be > 0 (a fraction, e.g. 0.15)"));
            }
            _ => {}
        }
    }
    let file = read_law(&a.law)?;
    let cases = load_inputs(&a.runs)?;
    let (max_nrmse, scatter) = nrmse_bound(&a, &cases)?;
    if let Some(s) = scatter {
        println!(
            "noise floor: max({}, {} x {s:.4}, the force NRMSE between the {} seeds) = {:.4}; NRMSE bound {max_nrmse:.4}",
            fit::metrics::FLOOR_MIN,
            fit::metrics::FLOOR_FACTOR,
            a.seeds.len() + 1,
            fit::metrics::noise_floor(s)
        );
    }
    let mut ok = true;
    println!(
        "{:<40} {:>6} {:>6} {:>8} {:>9} {:>6}",
        "case", "p MPa", "u0 mm", "NRMSE", "ED err", "pass"
    );
    for c in &cases {
        for w in file.envelope_warnings(&c.conditions, c.u0, c.freq, c.cycles) {
            eprintln!("warning: {}: {w}", c.name);
        }
        let f = file.law.simulate(&c.conditions, &c.u, Some(&c.v));
        let m = fit::metrics::compare(c, &f);
        let pass = m.nrmse <= max_nrmse && m.max_abs_energy_error() <= a.max_energy_err;
        ok &= pass;
        println!(
            "{:<40} {:>6} {:>6} {:>8.4} {:>8.1}% {:>6}",
            c.name,
            c.conditions.pressure / 1e6,
            c.u0 * 1e3,
            m.nrmse,
            100.0 * m.max_abs_energy_error(),
            if pass { "ok" } else { "FAIL" }
        );
    }
    Ok(ok)
}
