//! The damper protocol: build the system from a resolved scene, prepare the sample (fill, grow,
//! servo to pressure), then drive the piston u(t) = u0 sin(2 pi f t) and record the trace, the
//! zone energies and the measurement spheres.

mod fill;
mod loading;
mod preparation;
mod servo;
mod walls;

use loading::LoadingState;
pub use preparation::PrepReport;
pub use walls::damper_walls;

use crate::checkpoint::Reader;
use crate::contact::rolling::{NoRolling, Rolling, RollingSpring};
use crate::grains::Grains;
use crate::ledger::ZoneEnergy;
use crate::math::V3;
use crate::measure::ProbeSample;
use crate::poly::Polyhedra;
use crate::resolve::Resolved;
use crate::scene::{Scene, SceneError};
use crate::shape::{Shape, Spheres};
use crate::system::{Diagnostics, Friction, System, WallId};
use crate::walls::Wall;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::time::Instant;

/// How the error of an interrupted run begins (the CLI exits 130 on it).
pub const INTERRUPTED: &str = "interrupted";

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Phase {
    Growth,
    Servo,
    Loading,
}

#[derive(Clone, Debug)]
pub struct Progress {
    pub phase: Phase,
    pub step: u64,
    pub total: u64,
    pub force_kn: f64,
}

/// Everything a snapshot writer needs about the present state.
pub struct Snapshot<'a> {
    pub time: f64,
    pub x: &'a [V3],
    pub v: &'a [V3],
    pub r: &'a [f64],
    pub force: Vec<f64>,
    pub zone: Vec<u8>,
    pub walls: &'a [Wall],
    pub housing_length: (f64, f64),
}

/// Callbacks of a run: progress reports, grain snapshots and checkpoints (all optional).
pub trait Observer {
    /// Asked every 100 loading steps: write a checkpoint now?
    fn checkpoint_due(&mut self) -> bool {
        false
    }
    /// Asked every 100 loading steps (stop after a checkpoint) and every 500 preparation
    /// steps (stop at once): stop now?
    fn interrupted(&self) -> bool {
        false
    }
    /// Asked to store a checkpoint: `write` writes it to the sink it is given (a file, where
    /// it is written through without a copy in memory); [`open_checkpoint`] continues from that file.
    fn checkpoint(&mut self, _write: &mut crate::output::WriteFn<'_>) {}
    fn progress(&mut self, _p: &Progress) {}
    /// Steps between snapshots during loading; None: no snapshots.
    fn snapshot_every(&self) -> Option<u64> {
        None
    }
    fn snapshot(&mut self, _s: &Snapshot) {}
}

/// An observer that does nothing.
pub struct Silent;
impl Observer for Silent {}

/// Report preparation progress, and stop on the observer's request: preparation keeps no
/// checkpoint, so an interrupted one is started over.
fn prep_progress(
    obs: &mut dyn Observer,
    phase: Phase,
    step: u64,
    total: u64,
) -> Result<(), SceneError> {
    if obs.interrupted() {
        return Err(SceneError(format!(
            "{INTERRUPTED} in preparation ({phase:?} step {step}); preparation keeps no \
             checkpoint: run the scene again to start over"
        )));
    }
    obs.progress(&Progress {
        phase,
        step,
        total,
        force_kn: 0.0,
    });
    Ok(())
}

/// trace.csv's rows and run.json's cycle peaks: the run contract's types.
pub use contract::{CyclePeak, TraceRow};

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ZoneRow {
    pub t_s: f64,
    pub energy: ZoneEnergy,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct MeasureRow {
    pub t_s: f64,
    pub samples: Vec<ProbeSample>,
}

#[derive(Clone, Debug, Serialize)]
pub struct RunResult {
    /// The scene as run (cycles override applied), as TOML.
    pub scene_toml: String,
    pub resolved: Resolved,
    pub preparation: PrepReport,
    pub trace: Vec<TraceRow>,
    pub zones: Vec<ZoneRow>,
    pub measure: Vec<MeasureRow>,
    pub peaks: Vec<CyclePeak>,
    pub prep_steps: u64,
    pub loading_steps: u64,
    pub grain_steps: f64,
    pub dissipated_j: f64,
    pub energy_closure: f64,
    pub diagnostics: Diagnostics,
    pub wall_s: f64,
    /// Wall time and grain-steps of the loading stage alone.
    pub loading_wall_s: f64,
    pub loading_grain_steps: f64,
    /// Grain-grain pairs in the neighbour list and in contact at the end, per grain.
    pub pairs_per_grain: f64,
    pub contacts_per_grain: f64,
    /// Heap held by the system's buffers at the end ([`HeapUse`]).
    pub heap: crate::system::HeapUse,
    /// The process's resident set when the loading ended, the system's buffers still held
    /// (kB; None where /proc is not there): read here, since after the run they are freed.
    pub rss_kb: Option<u64>,
    pub rolling: bool,
    /// Slip plus dashpot work by contact class (grain-grain, grain-piston, grain-housing and
    /// plates), J.
    pub dissipation_by_class_j: [f64; 3],
}

/// How far a run goes.
#[derive(Clone, Copy, Debug, Default)]
pub struct RunLimits {
    /// Override the scene's number of loading cycles.
    pub cycles: Option<u32>,
    /// Stop after this many loading steps (benchmarks).
    pub loading_steps: Option<u64>,
}

/// A scene resolved for one run, the cycles override applied: what a command checks before it
/// writes anything (the planned grain-steps, what an export refuses), and what the run then
/// uses, so a scene is resolved, and a polyhedron scene's template library built, once.
pub struct Plan {
    pub scene: Scene,
    pub resolved: Resolved,
}

impl Plan {
    pub fn new(scene: &Scene, cycles: Option<u32>) -> Result<Plan, SceneError> {
        let mut scene = scene.clone();
        if let Some(c) = cycles {
            scene.loading.cycles = c;
        }
        let resolved = Resolved::new(&scene)?;
        Ok(Plan { scene, resolved })
    }

    /// Preparation, then loading for the plan's cycles (or `loading_steps` steps).
    pub fn run(
        self,
        loading_steps: Option<u64>,
        obs: &mut dyn Observer,
    ) -> Result<RunResult, SceneError> {
        dispatch(
            self.resolved,
            NewRun {
                scene: &self.scene,
                obs,
                stop: loading_steps,
            },
        )
    }

    /// Prepare the sample and stop where loading would start (see [`PreparedSample`]).
    pub fn prepare(self, obs: &mut dyn Observer) -> Result<PreparedSample, SceneError> {
        dispatch(
            self.resolved,
            Prepare {
                scene: &self.scene,
                obs,
            },
        )
    }
}

/// Run a scene: preparation, then loading for the scene's cycles (or as `limits` says).
pub fn run(
    scene: &Scene,
    limits: RunLimits,
    obs: &mut dyn Observer,
) -> Result<RunResult, SceneError> {
    Plan::new(scene, limits.cycles)?.run(limits.loading_steps, obs)
}

/// A sample prepared for loading, at loading step 0: the grains and plates as the loading
/// stage finds them, and the checkpoint from which [`resume_for`] loads exactly this sample. An
/// export to another engine (LIGGGHTS) starts from it, and psd's own run of the same sample
/// resumes it, so that the two engines load one sample.
pub struct PreparedSample {
    /// The scene as it will load (cycles override applied).
    pub scene: Scene,
    pub resolved: Resolved,
    pub preparation: PrepReport,
    /// Grain centres (m), leapfrog half-step velocities (m/s) and angular velocities (rad/s),
    /// radii (m) and masses (kg), in the system's order.
    pub x: Vec<V3>,
    pub v: Vec<V3>,
    pub w: Vec<V3>,
    pub r: Vec<f64>,
    pub m: Vec<f64>,
    /// Plate positions along the axis (m).
    pub plate_bottom_z: f64,
    pub plate_top_z: f64,
    /// Mean grain contacts of the two plates: the servo law divides its correction by it.
    pub plate_contacts: f64,
    pub prep_steps: u64,
    /// Checkpoint bytes at loading step 0 (a run directory's `checkpoint.bin`).
    pub checkpoint: Vec<u8>,
    /// The same with every contact's shear spring released
    /// ([`crate::system::System::release_shear_springs`]): what a LIGGGHTS data file, which
    /// carries no contact history, starts from.
    pub checkpoint_released: Vec<u8>,
    /// The shear-spring energy that release took out (J), booked as slip.
    pub released_shear_j: f64,
}

/// Prepare a scene's sample and stop where loading would start (see [`PreparedSample`]).
pub fn prepare(
    scene: &Scene,
    cycles: Option<u32>,
    obs: &mut dyn Observer,
) -> Result<PreparedSample, SceneError> {
    Plan::new(scene, cycles)?.prepare(obs)
}

struct Prepare<'a, 'o> {
    scene: &'a Scene,
    obs: &'o mut dyn Observer,
}

impl Job for Prepare<'_, '_> {
    type Out = PreparedSample;
    fn go<S: Shape, R: Rolling>(
        self,
        res: Resolved,
        shape: S,
    ) -> Result<PreparedSample, SceneError> {
        Protocol::<S, R>::new(self.scene, res, shape)?.prepared(self.obs)
    }
}

/// A run to start with the shape and rolling model a scene asks for: a sphere scene compiles
/// no polyhedron code and a scene without rolling resistance no rolling state.
trait Job {
    type Out;
    fn go<S: Shape, R: Rolling>(self, res: Resolved, shape: S) -> Result<Self::Out, SceneError>;
}

fn dispatch<J: Job>(mut res: Resolved, job: J) -> Result<J::Out, SceneError> {
    if let (Some(lib), Some(spec)) = (res.templates.take(), &res.polyhedra) {
        let shape = Polyhedra::new(lib, spec.seed);
        return job.go::<Polyhedra, NoRolling>(res, shape);
    }
    if uses_rolling(&res) {
        job.go::<Spheres, RollingSpring>(res, Spheres)
    } else {
        job.go::<Spheres, NoRolling>(res, Spheres)
    }
}

struct NewRun<'a, 'o> {
    scene: &'a Scene,
    obs: &'o mut dyn Observer,
    stop: Option<u64>,
}

impl Job for NewRun<'_, '_> {
    type Out = RunResult;
    fn go<S: Shape, R: Rolling>(self, res: Resolved, shape: S) -> Result<RunResult, SceneError> {
        Protocol::<S, R>::new(self.scene, res, shape)?.run(self.obs, self.stop)
    }
}

struct Resume<'a, 'o> {
    scene: &'a Scene,
    state: LoadingState,
    /// The checkpoint, at the system's state (after the scene and the loading state).
    reader: Reader<'a>,
    obs: &'o mut dyn Observer,
    /// Loading step to stop at (None: the scene's end).
    stop: Option<u64>,
}

impl Job for Resume<'_, '_> {
    type Out = RunResult;
    fn go<S: Shape, R: Rolling>(self, res: Resolved, shape: S) -> Result<RunResult, SceneError> {
        let bad = |e: String| SceneError(format!("checkpoint: {e}"));
        let mut reader = self.reader;
        let protocol =
            Protocol::<S, R>::restore(self.scene, res, shape, &mut reader).map_err(bad)?;
        // a file's reader holds only its buffer; let it go before the loading goes on
        drop(reader);
        protocol.load(self.state, 0.0, self.obs, self.stop)
    }
}

/// Where a checkpoint stands: the loading steps done and the loading wall time spent (s), so
/// that a benchmark resumed from it can time only the steps it runs.
pub fn checkpoint_progress(bytes: &[u8]) -> Result<(u64, f64), SceneError> {
    let (_, state, _) = read_checkpoint(bytes)?;
    Ok((state.k, state.loading_elapsed_s))
}

fn read_checkpoint(bytes: &[u8]) -> Result<(Scene, LoadingState, Reader<'_>), SceneError> {
    let mut r = Reader::new(bytes).map_err(|e| SceneError(format!("checkpoint: {e}")))?;
    let (scene, state) = read_header(&mut r)?;
    Ok((scene, state, r))
}

/// The scene and the loading state at a checkpoint's head.
fn read_header(r: &mut Reader) -> Result<(Scene, LoadingState), SceneError> {
    let bad = |e: String| SceneError(format!("checkpoint: {e}"));
    let scene = Scene::from_toml(&r.str().map_err(bad)?)?;
    let state: LoadingState = serde_json::from_str(&r.str().map_err(bad)?)
        .map_err(|e| bad(format!("loading state: {e}")))?;
    Ok((scene, state))
}

/// A checkpoint file opened to resume its run: its format version and checksum checked (one
/// pass over the file), its scene and loading state read; the rest is read as
/// [`OpenCheckpoint::resume`] restores the system, never held whole. A caller that checks the
/// scene first (that the file belongs to the run directory it sits in) reads the file once
/// more, not twice: 50 MB for the 79,460 grains of `base`.
pub struct OpenCheckpoint {
    /// The scene of the checkpointed run.
    pub scene: Scene,
    state: LoadingState,
    reader: Reader<'static>,
}

/// Open the checkpoint file at `path` (written through [`Observer::checkpoint`]).
pub fn open_checkpoint(path: &std::path::Path) -> Result<OpenCheckpoint, SceneError> {
    let mut reader = Reader::open(path).map_err(|e| SceneError(format!("checkpoint: {e}")))?;
    let (scene, state) = read_header(&mut reader)?;
    Ok(OpenCheckpoint {
        scene,
        state,
        reader,
    })
}

impl OpenCheckpoint {
    /// Continue the run to its scene's end.
    pub fn resume(self, obs: &mut dyn Observer) -> Result<RunResult, SceneError> {
        resume_from(self.scene, self.state, self.reader, None, None, obs)
    }
}

/// Continue a run from checkpoint bytes for at most `steps` more loading steps (None: to the
/// scene's end), its partial sums in chunks of `sum_chunk` grains where given instead of the
/// scene's (`numerics.sum_chunk_grains`: for timing other chunks on the same state; the
/// sums then differ from the run's in round-off).
pub fn resume_for(
    bytes: &[u8],
    steps: Option<u64>,
    sum_chunk: Option<usize>,
    obs: &mut dyn Observer,
) -> Result<RunResult, SceneError> {
    let (scene, state, reader) = read_checkpoint(bytes)?;
    resume_from(scene, state, reader, steps, sum_chunk, obs)
}

fn resume_from(
    mut scene: Scene,
    state: LoadingState,
    reader: Reader,
    steps: Option<u64>,
    sum_chunk: Option<usize>,
    obs: &mut dyn Observer,
) -> Result<RunResult, SceneError> {
    if let Some(grains) = sum_chunk {
        scene.numerics.sum_chunk_grains = grains;
    }
    let res = Resolved::new(&scene)?;
    let stop = steps.map(|s| state.k.saturating_add(s));
    dispatch(
        res,
        Resume {
            scene: &scene,
            state,
            reader,
            obs,
            stop,
        },
    )
}

/// Whether any contact of the scene has rolling resistance (the engine then carries the
/// rolling state; an export to LIGGGHTS refuses it).
pub fn uses_rolling(res: &Resolved) -> bool {
    [
        res.grain_grain,
        res.grain_housing,
        res.grain_plate,
        res.grain_rod,
    ]
    .iter()
    .chain(res.bodies.iter().map(|b| &b.params))
    .any(|p| p.rolling_friction > 0.0)
}

struct Protocol<S: Shape, R: Rolling> {
    scene: Scene,
    res: Resolved,
    sys: System<S, R>,
    seed_grains: usize,
    growth_friction: f64,
    prep: crate::scene::Preparation,
    plate_area: f64,
    /// Handles of the walls the servo and the read-out address (found by name).
    bottom: WallId,
    top: WallId,
    housing: WallId,
    /// The scene's friction, saved when the walls are built: the preparation changes it and
    /// restores it from here (`set_friction`), whatever the walls' order.
    scene_friction: Friction,
}

impl<S: Shape, R: Rolling> Protocol<S, R> {
    fn new(scene: &Scene, res: Resolved, shape: S) -> Result<Self, SceneError> {
        let walls = damper_walls(&res);
        let prep = scene.preparation.clone();
        let insertion = shape.insertion_scale(prep.insertion_scale);
        let grains = fill::fill(&res, &walls, scene.seed, insertion, &shape)?;
        let seed_grains = grains.len();
        let mut sys = System::new(
            shape,
            grains,
            walls,
            res.grain_grain,
            res.zones,
            res.dt,
            res.skin,
            res.chunks,
        );
        sys.set_radius_scale(insertion);
        Ok(Protocol::assemble(scene, res, sys, seed_grains))
    }

    /// A protocol around a system restored from a checkpoint (no sample preparation).
    fn restore(scene: &Scene, res: Resolved, shape: S, r: &mut Reader) -> Result<Self, String> {
        let walls = damper_walls(&res);
        let mut sys = System::new(
            shape,
            Grains::default(),
            walls,
            res.grain_grain,
            res.zones,
            res.dt,
            res.skin,
            res.chunks,
        );
        sys.restore(r)?;
        if !r.finished() {
            return Err("trailing bytes after the system state".into());
        }
        let n = sys.grains().len();
        Ok(Protocol::assemble(scene, res, sys, n))
    }

    fn assemble(scene: &Scene, res: Resolved, sys: System<S, R>, seed_grains: usize) -> Self {
        let prep = scene.preparation.clone();
        let plate_area = PI * (res.housing_radius.powi(2) - res.rod_radius.powi(2));
        let handle = |name: &str| {
            sys.wall_id(name)
                .expect("damper_walls builds every named wall")
        };
        let (bottom, top, housing) = (
            handle("plate_bottom"),
            handle("plate_top"),
            handle("housing"),
        );
        let scene_friction = sys.friction();
        Protocol {
            scene: scene.clone(),
            growth_friction: prep.growth_friction,
            prep,
            res,
            sys,
            seed_grains,
            plate_area,
            bottom,
            top,
            housing,
            scene_friction,
        }
    }

    fn plate_gap(&self) -> f64 {
        self.sys.wall(self.top).z - self.sys.wall(self.bottom).z
    }

    /// Volume between the plates, housing, rod and piston bodies (m^3).
    fn free_volume(&self) -> f64 {
        let bodies: f64 = self
            .sys
            .walls()
            .iter()
            .map(|w| w.body_volume_outside_rod(self.res.rod_radius))
            .sum();
        self.plate_area * self.plate_gap() - bodies
    }

    fn porosity(&self) -> f64 {
        1.0 - self.sys.solid_volume() / self.free_volume()
    }

    fn pressures(&self) -> (f64, f64, f64) {
        let s = &self.sys;
        let side = 2.0 * PI * self.res.housing_radius * self.plate_gap();
        (
            s.wall_normal(self.bottom) / self.plate_area,
            s.wall_normal(self.top) / self.plate_area,
            s.wall_normal(self.housing) / side,
        )
    }

    fn run(mut self, obs: &mut dyn Observer, stop: Option<u64>) -> Result<RunResult, SceneError> {
        let start = Instant::now();
        let state = self.start_loading(obs)?;
        let prep_s = start.elapsed().as_secs_f64();
        self.load(state, prep_s, obs, stop)
    }

    /// Prepare the sample and hand it over at loading step 0, with its checkpoint.
    fn prepared(mut self, obs: &mut dyn Observer) -> Result<PreparedSample, SceneError> {
        let start = Instant::now();
        let mut state = self.start_loading(obs)?;
        state.elapsed_s = start.elapsed().as_secs_f64();
        let checkpoint = self.checkpoint(&state);
        // the release touches the contact histories only, not the grains read below
        let released_shear_j = self.sys.release_shear_springs();
        let checkpoint_released = self.checkpoint(&state);
        let s = &self.sys;
        let g = s.grains();
        let contacts = 0.5 * (s.wall_contacts(self.bottom) + s.wall_contacts(self.top)) as f64;
        Ok(PreparedSample {
            scene: self.scene.clone(),
            preparation: state.preparation,
            x: g.x.clone(),
            v: g.v.clone(),
            w: g.w.clone(),
            r: g.r.clone(),
            m: g.m.clone(),
            plate_bottom_z: s.wall(self.bottom).z,
            plate_top_z: s.wall(self.top).z,
            plate_contacts: contacts,
            prep_steps: state.prep_steps,
            checkpoint,
            checkpoint_released,
            released_shear_j,
            resolved: self.res,
        })
    }
}
