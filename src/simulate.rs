//! `psd-fit simulate`: run a scene (a preset or a TOML file) and write its outputs.

use crate::progress::Bar;
use crate::runlock::RunLock;
use dem::output::write_atomic;
use dem::protocol::Snapshot;
use dem::scene::{Scene, PRESETS};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Once;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    /// Scene file (TOML); see `psd-fit scene --preset base` for every field.
    #[arg(required_unless_present_any = ["preset", "resume"], conflicts_with_all = ["preset", "resume"])]
    scene: Option<PathBuf>,
    /// Built-in preset: base, coarse-2, coarse-3, coarse-4, ci, the coarse ones with -poly
    /// (polyhedra), and ci-poly (a short polyhedron damper, about 20 s on one core).
    #[arg(long, conflicts_with = "resume")]
    preset: Option<String>,
    /// Output directory.
    #[arg(long, required_unless_present = "resume")]
    out: Option<PathBuf>,
    /// Continue the interrupted run in DIR from its checkpoint.bin.
    #[arg(long, value_name = "DIR")]
    resume: Option<PathBuf>,
    /// Minutes between checkpoints during loading (also written on SIGINT/SIGTERM).
    #[arg(long, default_value_t = 10.0)]
    checkpoint_every_min: f64,
    #[command(flatten)]
    run: RunOptions,
    /// Refuse a run whose loading would take more grain-steps than this (expected grains x
    /// cycles / (f dt)); 1e13 is about a month on one core. Raise it deliberately for a long run.
    #[arg(long, default_value_t = DEFAULT_MAX_GRAIN_STEPS)]
    max_grain_steps: f64,
    /// Write grain and wall snapshots (VTK XML, ParaView) every N loading steps to OUT/vtk/.
    #[arg(long)]
    vtk_every: Option<u64>,
}

/// The options of every command that prepares and runs a sample (`simulate`,
/// `export-liggghts`).
#[derive(clap::Args)]
pub struct RunOptions {
    /// Override the number of loading cycles.
    #[arg(long)]
    pub cycles: Option<u32>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl RunOptions {
    /// Refuse `--cycles 0`.
    pub fn check_cycles(&self) -> Result<(), String> {
        if self.cycles == Some(0) {
            return Err("--cycles 0: give at least 1 cycle".into());
        }
        Ok(())
    }
}

pub fn load_scene(path: Option<&PathBuf>, preset: Option<&str>) -> Result<Scene, String> {
    match (path, preset) {
        (_, Some(p)) => Scene::preset(p).map_err(|e| e.to_string()),
        (Some(path), None) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| format!("reading scene {}: {e}", path.display()))?;
            Scene::from_toml(&text).map_err(|e| format!("{}: {e}", path.display()))
        }
        (None, None) => Err("give a scene file or --preset NAME".into()),
    }
}

pub fn run(a: Args) -> Result<(), String> {
    if let Some(dir) = &a.resume {
        return resume(dir, &a);
    }
    let out = a.out.clone().expect("clap requires --out without --resume");
    let scene = load_scene(a.scene.as_ref(), a.preset.as_deref())?;
    a.run.check_cycles()?;
    // validate before any output is touched
    let plan = dem::protocol::Plan::new(&scene, a.run.cycles).map_err(|e| e.to_string())?;
    check_budget(&plan.resolved, a.max_grain_steps)?;
    let (threads, pool) = thread_pool(a.run.threads)?;
    check_observer_args(&a)?;
    std::fs::create_dir_all(&out).map_err(|e| format!("creating {}: {e}", out.display()))?;
    let _lock = RunLock::acquire(&out)?;
    // a stale run.json or checkpoint would make an interrupted run look complete or resumable
    for stale in [out.join("run.json"), out.join(CHECKPOINT)] {
        if stale.exists() {
            std::fs::remove_file(&stale)
                .map_err(|e| format!("removing {}: {e}", stale.display()))?;
        }
    }
    record_command(&out, false)?;
    let mut bar = observer(&a, &out)?;
    let result = pool.install(|| plan.run(None, &mut bar));
    finish(bar, result, &out, threads)
}

/// Run `scene` into `out` as `simulate` does (checkpoints every 10 minutes), for commands
/// that build runs themselves (`ladder`).
pub fn simulate_scene(
    scene: &Scene,
    out: &Path,
    threads: Option<usize>,
    quiet: bool,
) -> Result<(), String> {
    let plan = dem::protocol::Plan::new(scene, None).map_err(|e| e.to_string())?;
    check_budget(&plan.resolved, DEFAULT_MAX_GRAIN_STEPS)?;
    let (threads, pool) = thread_pool(threads)?;
    let _lock = RunLock::acquire(out)?;
    record_command(out, false)?;
    let mut bar = Bar::new(quiet);
    bar.checkpoints = Some(Checkpoints::new(out.join(CHECKPOINT), 10.0));
    let result = pool.install(|| plan.run(None, &mut bar));
    finish(bar, result, out, threads)
}

/// Default `--max-grain-steps`: 1e13, about a month on one core at `PLANNING_SPEED` (the
/// committed K = 1 reference run takes 2.5e10).
pub const DEFAULT_MAX_GRAIN_STEPS: f64 = 1e13;

/// Grain-steps per second of one core that the budget's message converts to days (spheres
/// run 1e6 to 5e6).
const PLANNING_SPEED: f64 = 4e6;

/// Refuse a run whose loading (the resolved scene's cycles) would take more than `budget`
/// grain-steps, before anything is allocated, with the estimate.
fn check_budget(r: &dem::resolve::Resolved, budget: f64) -> Result<(), String> {
    let cycles = r.cycles;
    if !(budget.is_finite() && budget > 0.0) {
        return Err(format!(
            "--max-grain-steps {budget}: give a positive number of grain-steps"
        ));
    }
    let planned = r.planned_grain_steps(cycles);
    if planned > budget {
        return Err(format!(
            "the loading would take about {planned:.2e} grain-steps ({:.2e} grains x {:.2e} \
             steps: {cycles} cycles at {} Hz with dt = {:.3e} s), above --max-grain-steps \
             {budget:.0e} (about {:.0} days on one core): raise loading.frequency_hz or the grain \
             size, lower loading.cycles, or raise --max-grain-steps deliberately",
            r.expected_grains(),
            planned / r.expected_grains(),
            r.frequency,
            r.dt,
            planned / PLANNING_SPEED / 86400.0
        ));
    }
    Ok(())
}

/// Largest energy-ledger closure a run may end with (spheres reach 1e-4).
const MAX_CLOSURE: f64 = 0.01;

/// The checkpoint file in a run directory.
pub const CHECKPOINT: &str = "checkpoint.bin";

/// The command that started a run, kept beside its checkpoint until the run finishes, so that
/// the run.json of a resumed run names it (and each resume after it).
const COMMAND_FILE: &str = "command.txt";

/// This process's command line, as run.json and command.txt record it.
fn this_command() -> String {
    std::env::args().collect::<Vec<_>>().join(" ")
}

/// Record the command that starts a run (`simulate`, `ladder`), or append a resume to it.
fn record_command(out: &Path, resume: bool) -> Result<(), String> {
    let path = out.join(COMMAND_FILE);
    let this = this_command();
    let text = match (resume, std::fs::read_to_string(&path)) {
        (true, Ok(chain)) => format!("{}; resumed: {this}", chain.trim()),
        (true, Err(_)) => format!("(started before psd recorded it); resumed: {this}"),
        (false, _) => this,
    };
    write_atomic(&path, format!("{text}\n").as_bytes()).map_err(|e| e.to_string())
}

/// At most this many worker threads per available core (more only adds switching).
const THREADS_PER_CORE: usize = 4;

pub fn thread_pool(threads: Option<usize>) -> Result<(usize, rayon::ThreadPool), String> {
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let threads = match threads {
        Some(0) => return Err("--threads 0: give at least 1 thread".into()),
        Some(n) if n > THREADS_PER_CORE * cores => {
            return Err(format!(
                "--threads {n}: this machine has {cores} cores; give at most {}",
                THREADS_PER_CORE * cores
            ))
        }
        Some(n) => n,
        None => cores,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| format!("thread pool: {e}"))?;
    Ok((threads, pool))
}

fn check_observer_args(a: &Args) -> Result<(), String> {
    if !(a.checkpoint_every_min.is_finite() && a.checkpoint_every_min > 0.0) {
        return Err(format!(
            "--checkpoint-every-min {}: give a positive number of minutes",
            a.checkpoint_every_min
        ));
    }
    if a.vtk_every == Some(0) {
        return Err("--vtk-every 0: give a step interval >= 1".into());
    }
    Ok(())
}

fn observer(a: &Args, out: &Path) -> Result<Bar, String> {
    check_observer_args(a)?;
    let mut bar = Bar::new(a.run.quiet);
    bar.checkpoints = Some(Checkpoints::new(
        out.join(CHECKPOINT),
        a.checkpoint_every_min,
    ));
    if let Some(every) = a.vtk_every {
        bar.snapshots = Some(VtkWriter::new(out.join("vtk"), every)?);
    }
    Ok(bar)
}

fn resume(dir: &Path, a: &Args) -> Result<(), String> {
    // the checkpoint carries the scene and its cycles: flags that would change them cannot
    // be honoured
    if a.run.cycles.is_some() || a.out.is_some() {
        return Err(
            "--resume continues the run in DIR as its checkpoint holds it: --cycles and --out \
             cannot change it (start a new run for that)"
                .into(),
        );
    }
    if dir.join("run.json").exists() {
        return Err(format!(
            "{}: holds a finished run (run.json); nothing to resume",
            dir.display()
        ));
    }
    let path = dir.join(CHECKPOINT);
    if let Err(e) = std::fs::metadata(&path) {
        return Err(format!(
            "{}: {e} (nothing to resume: a run checkpoints only in its loading stage)",
            path.display()
        ));
    }
    let (threads, pool) = thread_pool(a.run.threads)?;
    // opened under the lock: a run still going in DIR may finish and drop its checkpoint
    // until then, and a checkpoint opened before would continue that finished run
    let _lock = RunLock::acquire(dir)?;
    let checkpoint =
        dem::protocol::open_checkpoint(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    check_same_scene(dir, &checkpoint.scene)?;
    record_command(dir, true)?;
    let mut bar = observer(a, dir)?;
    let result = pool.install(|| checkpoint.resume(&mut bar));
    finish(bar, result, dir, threads)
}

/// A checkpoint copied into another run's directory would continue that other run there: where
/// DIR has a scene.toml, the checkpoint's scene must be the same scene (defaults filled in).
fn check_same_scene(dir: &Path, ck: &Scene) -> Result<(), String> {
    let path = dir.join("scene.toml");
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(());
    };
    let here = Scene::from_toml(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    if here != *ck {
        let (a, b) = (here.to_toml(), ck.to_toml());
        let first = a
            .lines()
            .zip(b.lines())
            .find(|(x, y)| x != y)
            .map(|(x, y)| format!(" (scene.toml `{x}`, checkpoint `{y}`)"))
            .unwrap_or_default();
        return Err(format!(
            "{}: the checkpoint holds a run of another scene than {}{first}: resume it in its \
             own directory, or remove it to start this scene afresh",
            dir.join(CHECKPOINT).display(),
            path.display()
        ));
    }
    Ok(())
}

/// Write the outputs of a finished run (or report an interruption) and drop its checkpoint.
fn finish(
    mut bar: Bar,
    result: Result<dem::protocol::RunResult, dem::scene::SceneError>,
    out: &Path,
    threads: usize,
) -> Result<(), String> {
    bar.finish();
    // a failed periodic checkpoint costs the ability to resume, never a finished run
    if let Some(e) = bar.checkpoints.as_ref().and_then(|c| c.error.clone()) {
        if result.is_err() {
            return Err(e);
        }
        eprintln!("warning: {e} (the run finished; its outputs are written)");
    }
    if result.is_err() && !out.join(CHECKPOINT).exists() {
        // nothing to resume: the record of the start goes with it
        let _ = std::fs::remove_file(out.join(COMMAND_FILE));
    }
    let result = result.map_err(|e| e.to_string().replace("DIR", &out.display().to_string()))?;
    if let Some(v) = bar.snapshots.take() {
        v.finish()?;
    }
    // the command that started the run and each resume (`record_command`)
    let started = out.join(COMMAND_FILE);
    let command = match std::fs::read_to_string(&started) {
        Ok(chain) => chain.trim().to_string(),
        Err(_) => this_command(),
    };
    let scene = dem::scene::Scene::from_toml(&result.scene_toml).map_err(|e| e.to_string())?;
    dem::output::write_run(out, &scene, &result, command, threads)?;
    for done in [out.join(CHECKPOINT), started] {
        if done.exists() {
            std::fs::remove_file(&done).map_err(|e| format!("removing {}: {e}", done.display()))?;
        }
    }
    // a ledger that does not close is a run outside its own tolerance: its outputs stay for a
    // look (run.json says energy_closure), the exit says so
    if result.energy_closure.is_nan() || result.energy_closure > MAX_CLOSURE {
        return Err(format!(
            "the energy ledger closed to {:.2e} only (limit {MAX_CLOSURE}): the run's forces are \
             not trustworthy; lower numerics.dt_safety (outputs in {})",
            result.energy_closure,
            out.display()
        ));
    }
    // the isotropic preparation stops before loading when it misses its state; the other
    // consolidations load anyway (their state is the user's choice), but a sample whose plates
    // ended outside the tolerance is not at the pressure the run is labelled with
    let prep = &result.preparation;
    let (p, tol) = (result.resolved.pressure / 1e6, result.resolved.tolerance);
    let off = |x: f64| {
        let e = (x / p - 1.0).abs();
        e.is_nan() || e > tol
    };
    if !prep.servo_converged {
        let plates = format!(
            "{:.3} / {:.3} MPa against p = {p} MPa",
            prep.pressure_bottom_mpa, prep.pressure_top_mpa
        );
        if off(prep.pressure_bottom_mpa) || off(prep.pressure_top_mpa) {
            return Err(format!(
                "the plates did not hold p = {p} MPa within {} % in \
                 preparation.max_servo_time_s (they carried {plates}): the loading ran in a \
                 sample at another pressure; raise preparation.max_servo_time_s, or check that \
                 the grains can carry p (outputs in {}, run.json says servo_converged: false)",
                100.0 * tol,
                out.display()
            ));
        }
        eprintln!(
            "warning: the plates ended within {} % of p ({plates}) but never held there for the \
             servo's hold window (run.json: servo_converged false); a longer \
             preparation.max_servo_time_s settles them",
            100.0 * tol
        );
    }
    if !bar.quiet {
        let p = &result.preparation;
        eprintln!(
            "{} grains, porosity {:.3} -> {:.3}, plates {:.3}/{:.3} MPa, housing {:.3} MPa",
            p.grains,
            p.porosity_filled,
            p.porosity_final,
            p.pressure_bottom_mpa,
            p.pressure_top_mpa,
            p.housing_radial_mpa
        );
        for c in &result.peaks {
            eprintln!(
                "cycle {}: F+ {:8.2} kN, F- {:8.2} kN",
                c.cycle, c.max_kn, c.min_kn
            );
        }
        eprintln!(
            "dissipated {:.1} J, closure {:.2e}, {:.0} s, {:.3e} grain-steps/s -> {}",
            result.dissipated_j,
            result.energy_closure,
            result.wall_s,
            result.grain_steps / result.wall_s.max(1e-9),
            out.display()
        );
    }
    Ok(())
}

#[derive(clap::Args)]
pub struct BenchArgs {
    /// Scene file (TOML).
    #[arg(required_unless_present_any = ["preset", "from"], conflicts_with_all = ["preset", "from"])]
    scene: Option<PathBuf>,
    /// Built-in preset.
    #[arg(long, conflicts_with = "from")]
    preset: Option<String>,
    /// Time the loading from a run directory's checkpoint.bin instead of preparing a sample
    /// (a polyhedron preparation takes half an hour); nothing in DIR is written.
    #[arg(long, value_name = "DIR", conflicts_with = "vs_liggghts")]
    from: Option<PathBuf>,
    /// Loading steps to time after the preparation (or from the checkpoint).
    #[arg(long, default_value_t = 500)]
    steps: u64,
    /// Thread counts to time, comma separated (the sample is prepared once per count).
    #[arg(long, default_value = "1")]
    threads: String,
    /// Also time LIGGGHTS 3.8 on the same damper (`export-liggghts`' deck, as many MPI ranks
    /// as threads) and print psd / LIGGGHTS; says so where LIGGGHTS is not installed.
    #[arg(long)]
    vs_liggghts: bool,
    /// Sum each step in chunks of this many grains (`numerics.sum_chunk_grains`) instead of
    /// the scene's or the checkpoint's, to time the chunks on one state: the run's sums then
    /// differ from the scene's in round-off.
    #[arg(long, value_name = "GRAINS")]
    sum_chunk_grains: Option<usize>,
}

/// `psd-fit bench`: prepare the scene, time a number of loading steps, print grain-steps/s.
pub fn bench(a: BenchArgs) -> Result<(), String> {
    if a.steps == 0 {
        return Err("--steps 0: give at least 1 step".into());
    }
    let counts = thread_counts(&a.threads)?;
    if let Some(grains) = a.sum_chunk_grains {
        dem::resolve::sum_chunks(grains)
            .map_err(|e| format!("--sum-chunk-grains {grains}: {e}"))?;
    }
    if let Some(dir) = &a.from {
        return bench_from(dir, a.steps, &counts, a.sum_chunk_grains);
    }
    let mut scene = load_scene(a.scene.as_ref(), a.preset.as_deref())?;
    if let Some(grains) = a.sum_chunk_grains {
        scene.numerics.sum_chunk_grains = grains;
    }
    dem::resolve::Resolved::new(&scene).map_err(|e| e.to_string())?;
    let mut psd = Vec::new();
    for &threads in &counts {
        let (_, pool) = thread_pool(Some(threads))?;
        let limits = dem::protocol::RunLimits {
            cycles: None,
            loading_steps: Some(a.steps),
        };
        let mut bar = Bar::new(true);
        let r = pool
            .install(|| dem::protocol::run(&scene, limits, &mut bar))
            .map_err(|e| e.to_string())?;
        let speed = r.loading_grain_steps / r.loading_wall_s.max(1e-9);
        let mut line = loading_line(threads, &r, r.loading_steps, r.loading_wall_s, speed);
        line.extend([
            ("prep_steps".into(), r.prep_steps.into()),
            ("prep_wall_s".into(), (r.wall_s - r.loading_wall_s).into()),
            (
                "prep_grain_steps_per_s".into(),
                ((r.grain_steps - r.loading_grain_steps) / (r.wall_s - r.loading_wall_s).max(1e-9))
                    .into(),
            ),
        ]);
        println!("{}", serde_json::Value::Object(line));
        psd.push(speed);
    }
    if a.vs_liggghts {
        match crate::liggghts::bench(&scene, a.steps, &counts) {
            Ok(speeds) => {
                for ((n, l), p) in counts.iter().zip(&speeds).zip(&psd) {
                    let line = serde_json::json!({
                        "threads_or_ranks": n,
                        "liggghts_grain_steps_per_s": l,
                        "psd_grain_steps_per_s": p,
                        "psd_over_liggghts": p / l,
                    });
                    println!("{line}");
                }
            }
            Err(e) => println!("{}", serde_json::json!({ "liggghts": e })),
        }
    }
    Ok(())
}

/// `--threads 1,2` as thread counts.
fn thread_counts(list: &str) -> Result<Vec<usize>, String> {
    list.split(',')
        .map(|t| {
            t.trim()
                .parse()
                .ok()
                .filter(|&n: &usize| n > 0)
                .ok_or_else(|| format!("--threads {t}: give positive integers, e.g. 1,2"))
        })
        .collect()
}

/// What a bench line says of the loading it timed: `steps` steps in `wall_s` seconds at
/// `speed` grain-steps/s, the neighbour pairs and contacts a grain, the memory.
fn loading_line(
    threads: usize,
    r: &dem::protocol::RunResult,
    steps: u64,
    wall_s: f64,
    speed: f64,
) -> serde_json::Map<String, serde_json::Value> {
    let fields = [
        ("threads", threads.into()),
        ("grains", r.preparation.grains.into()),
        ("loading_steps", steps.into()),
        ("loading_wall_s", wall_s.into()),
        ("grain_steps_per_s", speed.into()),
        ("pairs_per_grain", r.pairs_per_grain.into()),
        ("contacts_per_grain", r.contacts_per_grain.into()),
        ("memory", serde_json::json!(dem::output::Memory::new(r))),
        ("rebuilds", r.diagnostics.rebuilds.into()),
        ("sum_chunk_grains", r.resolved.chunks.grains.into()),
        ("preparation", serde_json::json!(r.preparation)),
    ];
    fields
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect()
}

/// `psd-fit bench --from DIR`: the loading resumed from DIR's checkpoint, `steps` steps per
/// thread count, timed without the restore (the loading's own clock, less what the
/// checkpoint had already spent).
fn bench_from(
    dir: &Path,
    steps: u64,
    counts: &[usize],
    sum_chunk: Option<usize>,
) -> Result<(), String> {
    let path = dir.join("checkpoint.bin");
    let bytes = std::fs::read(&path).map_err(|e| {
        format!(
            "--from {}: cannot read {} ({e}); give a run directory that holds a checkpoint \
             (an interrupted `psd-fit simulate`)",
            dir.display(),
            path.display()
        )
    })?;
    let (k0, spent0) = dem::protocol::checkpoint_progress(&bytes)
        .map_err(|e| format!("--from {}: {e}", dir.display()))?;
    for &threads in counts {
        let (_, pool) = thread_pool(Some(threads))?;
        let mut bar = Bar::new(true);
        let r = pool
            .install(|| dem::protocol::resume_for(&bytes, Some(steps), sum_chunk, &mut bar))
            .map_err(|e| format!("--from {}: {e}", dir.display()))?;
        let ran = r.loading_steps.saturating_sub(k0);
        if ran == 0 {
            return Err(format!(
                "--from {}: the checkpoint is at the run's last loading step ({k0}); give one \
                 of an unfinished run",
                dir.display()
            ));
        }
        let wall = (r.loading_wall_s - spent0).max(1e-9);
        let speed = r.loading_grain_steps / r.loading_steps as f64 * ran as f64 / wall;
        let mut line = loading_line(threads, &r, ran, wall, speed);
        line.insert("from".into(), dir.display().to_string().into());
        line.insert("from_step".into(), k0.into());
        println!("{}", serde_json::Value::Object(line));
    }
    Ok(())
}

pub fn print_scene(preset: Option<&str>) -> Result<(), String> {
    match preset {
        None => {
            for p in PRESETS {
                println!("{p}");
            }
            Ok(())
        }
        Some(p) => {
            let s = Scene::preset(p).map_err(|e| e.to_string())?;
            print!("{}", s.to_toml());
            Ok(())
        }
    }
}

/// Set by SIGINT/SIGTERM. One flag for the process, since a process has one handler: every
/// run in it (`ladder` makes several) sees the signal.
static STOP: AtomicBool = AtomicBool::new(false);

/// Whether SIGINT or SIGTERM has come (the handler is installed on the first call).
pub fn stop_requested() -> bool {
    static HANDLER: Once = Once::new();
    HANDLER.call_once(|| {
        // a failure leaves the default action (the process ends at once, no checkpoint)
        let _ = ctrlc::set_handler(|| STOP.store(true, Ordering::SeqCst));
    });
    STOP.load(Ordering::SeqCst)
}

/// Checkpoint timing.
pub struct Checkpoints {
    path: PathBuf,
    every_s: f64,
    last: Instant,
    pub error: Option<String>,
}

impl Checkpoints {
    fn new(path: PathBuf, minutes: f64) -> Checkpoints {
        stop_requested();
        Checkpoints {
            path,
            every_s: minutes * 60.0,
            last: Instant::now(),
            error: None,
        }
    }

    pub fn due(&mut self) -> bool {
        self.last.elapsed().as_secs_f64() >= self.every_s
    }

    /// Write the checkpoint through `write` to the file (atomically: a reader never sees half).
    pub fn write(&mut self, write: &mut dem::output::WriteFn<'_>) {
        self.last = Instant::now();
        if let Err(e) = dem::output::write_atomic_with(&self.path, write) {
            self.error = Some(e);
        }
    }
}

/// Streams VTK snapshots during loading; the .pvd series files are written at the end.
pub struct VtkWriter {
    pub every: u64,
    dir: PathBuf,
    frames: Vec<(f64, String, String)>,
    error: Option<String>,
}

impl VtkWriter {
    fn new(dir: PathBuf, every: u64) -> Result<Self, String> {
        std::fs::create_dir_all(&dir).map_err(|e| format!("creating {}: {e}", dir.display()))?;
        Ok(VtkWriter {
            every,
            dir,
            frames: Vec::new(),
            error: None,
        })
    }

    pub fn write(&mut self, s: &Snapshot) {
        if self.error.is_some() {
            return;
        }
        let k = self.frames.len();
        let g = format!("grains_{k:05}.vtp");
        let w = format!("walls_{k:05}.vtp");
        let r = dem::output::write_atomic(&self.dir.join(&g), dem::vtk::grains(s).as_bytes())
            .and_then(|_| {
                dem::output::write_atomic(&self.dir.join(&w), dem::vtk::walls(s).as_bytes())
            });
        match r {
            Ok(()) => self.frames.push((s.time, g, w)),
            Err(e) => self.error = Some(e),
        }
    }

    fn finish(self) -> Result<(), String> {
        if let Some(e) = self.error {
            return Err(e);
        }
        let series = |pick: fn(&(f64, String, String)) -> &String| {
            dem::vtk::pvd(self.frames.iter().map(|f| (f.0, pick(f).as_str())))
        };
        dem::output::write_atomic(&self.dir.join("grains.pvd"), series(|f| &f.1).as_bytes())?;
        dem::output::write_atomic(&self.dir.join("walls.pvd"), series(|f| &f.2).as_bytes())
    }
}
