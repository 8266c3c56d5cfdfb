//! The damper protocol: build the system from a resolved scene, prepare the sample (fill, grow,
//! servo to pressure), then drive the piston u(t) = u0 sin(2 pi f t) and record the trace, the
//! zone energies and the measurement spheres.

mod fill;
mod preparation;
mod servo;

pub use preparation::PrepReport;

use crate::checkpoint::{Reader, Writer};
use crate::contact::rolling::{NoRolling, Rolling, RollingSpring};
use crate::grains::Grains;
use crate::ledger::ZoneEnergy;
use crate::math::V3;
use crate::measure::{self, ProbeSample};
use crate::poly::Polyhedra;
use crate::resolve::Resolved;
use crate::scene::{PlateMode, Scene, SceneError};
use crate::shape::{Shape, Spheres};
use crate::system::{Diagnostics, Friction, Record, System, WallId};
use crate::walls::{cylinder, plate, ContactClass, Group, Wall, WallShape};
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
    /// Receives the checkpoint bytes (store them; [`resume`] continues from them).
    fn checkpoint(&mut self, _bytes: &[u8]) {}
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
/// stage finds them, and the checkpoint from which [`resume`] loads exactly this sample. An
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
    reader: Reader<'a>,
    obs: &'o mut dyn Observer,
}

impl Job for Resume<'_, '_> {
    type Out = RunResult;
    fn go<S: Shape, R: Rolling>(
        mut self,
        res: Resolved,
        shape: S,
    ) -> Result<RunResult, SceneError> {
        let bad = |e: String| SceneError(format!("checkpoint: {e}"));
        Protocol::<S, R>::restore(self.scene, res, shape, &mut self.reader)
            .map_err(bad)?
            .load(self.state, 0.0, self.obs, None)
    }
}

/// What the loading loop has produced so far (saved in checkpoints).
#[derive(Serialize, Deserialize)]
struct LoadingState {
    /// Next loading step.
    k: u64,
    trace: Vec<TraceRow>,
    zones: Vec<ZoneRow>,
    measure: Vec<MeasureRow>,
    peaks: Vec<CyclePeak>,
    preparation: PrepReport,
    prep_steps: u64,
    /// Wall time spent so far, all of it and in loading.
    elapsed_s: f64,
    loading_elapsed_s: f64,
    /// The force average of the trace row `avg_row` so far: sum of the piston force (N) over
    /// `avg_steps` steps.
    #[serde(default)]
    avg_sum_n: f64,
    #[serde(default)]
    avg_steps: u64,
    #[serde(default)]
    avg_row: Option<usize>,
}

impl LoadingState {
    /// Close the force window of the row waiting for its average.
    fn close_force_window(&mut self) {
        if let Some(i) = self.avg_row.take() {
            self.trace[i].force_avg_kn = self.avg_sum_n / self.avg_steps.max(1) as f64 / 1e3;
        }
        self.avg_sum_n = 0.0;
        self.avg_steps = 0;
    }
}

/// Continue a run from checkpoint bytes (written through [`Observer::checkpoint`]).
/// The scene a checkpoint holds (its format version and checksum checked), without resuming.
pub fn checkpoint_scene(bytes: &[u8]) -> Result<Scene, SceneError> {
    let bad = |e: String| SceneError(format!("checkpoint: {e}"));
    let mut r = Reader::new(bytes).map_err(bad)?;
    Scene::from_toml(&r.str().map_err(bad)?)
}

pub fn resume(bytes: &[u8], obs: &mut dyn Observer) -> Result<RunResult, SceneError> {
    let bad = |e: String| SceneError(format!("checkpoint: {e}"));
    let mut r = Reader::new(bytes).map_err(bad)?;
    let scene = Scene::from_toml(&r.str().map_err(bad)?)?;
    let state: LoadingState = serde_json::from_str(&r.str().map_err(bad)?)
        .map_err(|e| bad(format!("loading state: {e}")))?;
    let res = Resolved::new(&scene)?;
    dispatch(
        res,
        Resume {
            scene: &scene,
            state,
            reader: r,
            obs,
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

fn wall(
    name: &str,
    shape: WallShape,
    group: Group,
    class: ContactClass,
    p: crate::contact::ContactParams,
    z: f64,
) -> Wall {
    Wall {
        name: name.into(),
        shape,
        group,
        class,
        params: p,
        z,
        vz: 0.0,
    }
}

/// Walls of the damper: housing, bottom and top plates, rod, then the piston bodies.
pub fn damper_walls(res: &Resolved) -> Vec<Wall> {
    let half = res.length / 2.0;
    let mut walls = vec![
        wall(
            "housing",
            WallShape::Housing(cylinder::Housing {
                radius: res.housing_radius,
            }),
            Group::Fixed,
            ContactClass::GrainHousing,
            res.grain_housing,
            0.0,
        ),
        wall(
            "plate_bottom",
            WallShape::Plate(plate::Plate { up: true }),
            Group::PlateBottom,
            ContactClass::GrainHousing,
            res.grain_plate,
            -half,
        ),
        wall(
            "plate_top",
            WallShape::Plate(plate::Plate { up: false }),
            Group::PlateTop,
            ContactClass::GrainHousing,
            res.grain_plate,
            half,
        ),
        wall(
            "rod",
            WallShape::Rod(cylinder::Rod {
                radius: res.rod_radius,
            }),
            Group::Piston,
            ContactClass::GrainPiston,
            res.grain_rod,
            0.0,
        ),
    ];
    for (k, b) in res.bodies.iter().enumerate() {
        walls.push(wall(
            &format!("body{k}"),
            b.shape,
            Group::Piston,
            ContactClass::GrainPiston,
            b.params,
            0.0,
        ));
    }
    walls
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

    /// The largest grain-grain overlap over what its contact allows
    /// ([`Shape::overlap_limit`]), from the last step's pair pass, which must have recorded
    /// its contacts ([`Record::contacts`]).
    fn max_overlap_ratio(&self) -> f64 {
        let (g, shape) = (self.sys.grains(), self.sys.shape());
        self.sys
            .contacts()
            .expect("the step before an overlap check records its contacts")
            .map(|(i, j, _, c)| c.overlap / shape.overlap_limit(g, i, j))
            .fold(0.0, f64::max)
    }

    fn piston_force(&self) -> f64 {
        self.sys.group_force_z(Group::Piston)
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
            resolved: self.res,
        })
    }

    /// Prepare the sample and set the loading stage up: no local damping, a fresh ledger, the
    /// piston at u(0) moving at its loading speed.
    fn start_loading(&mut self, obs: &mut dyn Observer) -> Result<LoadingState, SceneError> {
        let preparation = self.prepare(obs)?;
        let prep_steps = self.sys.steps();
        self.sys.set_local_damping(0.0);
        self.sys.reset_ledger();
        let dt = self.sys.dt();
        let u0 = self.piston_position(0.0);
        self.sys
            .place_group(Group::Piston, u0, (u0 - self.piston_position(-dt)) / dt);
        let state = LoadingState {
            k: 0,
            trace: Vec::new(),
            zones: Vec::new(),
            measure: Vec::new(),
            peaks: (0..self.res.cycles)
                .map(|c| CyclePeak::unreached(c + 1))
                .collect(),
            preparation,
            prep_steps,
            elapsed_s: 0.0,
            loading_elapsed_s: 0.0,
            avg_sum_n: 0.0,
            avg_steps: 0,
            avg_row: None,
        };
        Ok(state)
    }

    /// Stop a run that has gone unphysical, with a message that says what to change: a
    /// non-finite position, a grain outside the housing or beyond a plate, or an overlap as
    /// large as `Shape::overlap_limit` (spheres: the smaller radius, one centre at the other's
    /// surface; polyhedra: the two roundings, where the cores meet): the spring law has lost
    /// its meaning. Overlaps of tens of percent do occur without blow-up in coarse samples
    /// under the piston's full thrust (a 1e7 N/m spring carrying tens of kN), so the
    /// limit sits at the radius, not below it.
    fn blow_up_check(&self, t: f64) -> Result<(), SceneError> {
        let g = self.sys.grains();
        let fix = "lower numerics.dt_safety, or raise the contact stiffness for this pressure";
        if self.sys.diagnostics().nonfinite > 0 {
            return Err(SceneError(format!(
                "the run blew up at t = {t:.6} s (non-finite grain positions): {fix}"
            )));
        }
        let (zb, zt) = (self.sys.wall(self.bottom).z, self.sys.wall(self.top).z);
        let rh = self.res.housing_radius;
        for i in 0..g.len() {
            let p = &g.x[i];
            let rho = (p.x * p.x + p.y * p.y).sqrt();
            if rho > rh + g.r[i] || p.z < zb - g.r[i] || p.z > zt + g.r[i] {
                return Err(SceneError(format!(
                    "the run blew up at t = {t:.6} s: grain {} left the housing at ({:.1}, {:.1}, \
                     {:.1}) mm: {fix}",
                    g.id[i],
                    p.x * 1e3,
                    p.y * 1e3,
                    p.z * 1e3
                )));
            }
        }
        let worst = self.max_overlap_ratio();
        if worst > 1.0 {
            return Err(SceneError(format!(
                "the run blew up at t = {t:.6} s: two grains overlap by {:.0} % of what their \
                 contact allows (the smaller radius of two spheres, the two roundings of two \
                 polyhedra): {fix}; for polyhedra, raise grains.polyhedron.rounding",
                100.0 * worst
            )));
        }
        Ok(())
    }

    fn piston_position(&self, t: f64) -> f64 {
        self.res.amplitude * (2.0 * PI * self.res.frequency * t).sin()
    }

    /// The loading loop from `state.k` on; checkpoints and interruption go through `obs`.
    fn load(
        mut self,
        mut state: LoadingState,
        prep_s: f64,
        obs: &mut dyn Observer,
        stop: Option<u64>,
    ) -> Result<RunResult, SceneError> {
        let res = self.res.clone();
        let dt = self.sys.dt();
        let full = (res.cycles as f64 / res.frequency / dt).ceil() as u64;
        let n_steps = stop.map(|s| s.min(full)).unwrap_or(full);
        let loading_start = Instant::now();
        let (elapsed0, loading0) = (state.elapsed_s + prep_s, state.loading_elapsed_s);
        let sample_every = ((res.sample_interval / dt).round() as u64).max(1);
        let half_window = sample_every / 2;
        let snap_every = obs.snapshot_every();
        while state.k < n_steps {
            let k = state.k;
            if k.is_multiple_of(100) && k > 0 {
                let stop_now = obs.interrupted();
                if stop_now || obs.checkpoint_due() {
                    let spent = loading_start.elapsed().as_secs_f64();
                    state.elapsed_s = elapsed0 + spent;
                    state.loading_elapsed_s = loading0 + spent;
                    obs.checkpoint(&self.checkpoint(&state));
                    if stop_now {
                        return Err(SceneError(format!(
                            "{INTERRUPTED} at loading step {k} of {n_steps}; the checkpoint \
                             holds the run: continue it with `psd-fit simulate --resume DIR`"
                        )));
                    }
                }
            }
            let t = k as f64 * dt;
            let sample = k.is_multiple_of(sample_every) || k + 1 == n_steps;
            let guard = k.is_multiple_of(100);
            let probing = sample && !res.probes.is_empty();
            let record = Record {
                energy: sample,
                contacts: guard || probing,
            };
            let mut probes: Option<Vec<ProbeSample>> = None;
            if probing {
                let mut take = |s: &System<S, R>| {
                    probes = Some(measure::sample(s, &res.probes, res.probe_radius));
                };
                self.sys.step(record, Some(&mut take));
            } else {
                self.sys.step(record, None);
            }
            if guard || self.sys.diagnostics().nonfinite > 0 {
                if let Err(e) = self.blow_up_check(t) {
                    // keep the state for a look (VTK, the checkpoint's arrays): never garbage
                    // in trace.csv, never silence
                    obs.checkpoint(&self.checkpoint(&state));
                    return Err(SceneError(format!(
                        "{e}; the state at that moment is in the checkpoint"
                    )));
                }
            }
            let force_kn = self.piston_force() / 1e3;
            let peaks = &mut state.peaks;
            let cycle = contract::cycle_of(t, res.frequency, peaks.len() as u32);
            peaks[cycle].max_kn = peaks[cycle].max_kn.max(force_kn);
            peaks[cycle].min_kn = peaks[cycle].min_kn.min(force_kn);
            if let Some(p) = probes {
                state.measure.push(MeasureRow { t_s: t, samples: p });
            }
            if sample {
                // a sample off the grid (the last step) cuts the window before it
                state.close_force_window();
                state.avg_row = Some(state.trace.len());
                state.trace.push(self.trace_row(t, force_kn));
                state.zones.push(ZoneRow {
                    t_s: t,
                    energy: self.sys.ledger().zones,
                });
            }
            // the window of the sample at k_s holds the steps k_s - h ..= k_s + n - h - 1
            state.avg_sum_n += force_kn * 1e3;
            state.avg_steps += 1;
            if (k + half_window + 1).is_multiple_of(sample_every) {
                state.close_force_window();
            }
            if let Some(every) = snap_every {
                if k.is_multiple_of(every) {
                    obs.snapshot(&self.snapshot(t));
                }
            }
            if k.is_multiple_of(200) {
                obs.progress(&Progress {
                    phase: Phase::Loading,
                    step: k,
                    total: n_steps,
                    force_kn,
                });
            }
            let next = self.piston_position(t + dt);
            self.sys.set_group_position(Group::Piston, next);
            if res.plates == PlateMode::Servo {
                self.servo_mean();
            }
            state.k += 1;
        }
        state.close_force_window();
        let spent = loading_start.elapsed().as_secs_f64();
        let n = self.sys.grains().len() as f64;
        let contacts = self.sys.touching_pairs().count() as f64;
        let l = self.sys.ledger();
        Ok(RunResult {
            scene_toml: self.scene.to_toml(),
            preparation: state.preparation,
            trace: state.trace,
            zones: state.zones,
            measure: state.measure,
            peaks: state.peaks,
            prep_steps: state.prep_steps,
            loading_steps: n_steps,
            grain_steps: n * self.sys.steps() as f64,
            dissipated_j: l.dissipated(),
            energy_closure: l.closure(),
            diagnostics: self.sys.diagnostics().clone(),
            wall_s: elapsed0 + spent,
            loading_wall_s: loading0 + spent,
            loading_grain_steps: n * n_steps as f64,
            pairs_per_grain: self.sys.n_pairs() as f64 / n,
            contacts_per_grain: contacts / n,
            dissipation_by_class_j: {
                let z = &self.sys.ledger().zones;
                std::array::from_fn(|c| z.slip[c].iter().chain(&z.dashpot[c]).sum())
            },
            rolling: R::ENABLED,
            resolved: self.res,
        })
    }

    /// The trace row of loading time `t` (s) with the piston force `force_kn` (kN, its window
    /// average filled in when the window closes): the piston u = u0 sin(omega t) and
    /// v = omega u0 cos(omega t), the plates, the pressures and the ledger.
    fn trace_row(&self, t: f64, force_kn: f64) -> TraceRow {
        let omega = 2.0 * PI * self.res.frequency;
        let (pb, pt, ph) = self.pressures();
        let l = self.sys.ledger();
        TraceRow {
            t_s: t,
            u_mm: self.piston_position(t) * 1e3,
            v_m_s: omega * self.res.amplitude * (omega * t).cos(),
            force_kn,
            force_avg_kn: force_kn,
            z_plate_bottom_mm: self.sys.wall(self.bottom).z * 1e3,
            z_plate_top_mm: self.sys.wall(self.top).z * 1e3,
            p_bottom_mpa: pb / 1e6,
            p_top_mpa: pt / 1e6,
            housing_radial_mpa: Some(ph / 1e6),
            w_piston_j: self.sys.group_work(Group::Piston),
            w_plate_bottom_j: self.sys.group_work(Group::PlateBottom),
            w_plate_top_j: self.sys.group_work(Group::PlateTop),
            w_housing_j: self.sys.group_work(Group::Fixed),
            w_in_j: l.input_work(),
            e_kinetic_j: l.kinetic,
            e_strain_j: Some(l.zones.total_strain()),
            e_slip_j: Some(l.zones.total_slip()),
            e_dashpot_j: Some(l.zones.total_dashpot()),
            residual_j: Some(l.residual()),
            closure: Some(l.closure()),
        }
    }

    /// Checkpoint bytes: the scene, the loading state, the system.
    fn checkpoint(&self, state: &LoadingState) -> Vec<u8> {
        let mut w = Writer::new();
        w.str(&self.scene.to_toml());
        w.str(&serde_json::to_string(state).expect("the loading state serializes"));
        self.sys.save(&mut w);
        w.finish()
    }

    fn snapshot(&self, t: f64) -> Snapshot<'_> {
        let g = self.sys.grains();
        Snapshot {
            time: t,
            x: &g.x,
            v: &g.v,
            r: &g.r,
            force: self.sys.contact_force_magnitudes(),
            zone: g
                .x
                .iter()
                .map(|p| self.sys.zones().index(p) as u8 + 1)
                .collect(),
            walls: self.sys.walls(),
            housing_length: (self.sys.wall(self.bottom).z, self.sys.wall(self.top).z),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::CyclePeak;

    /// A checkpoint written before the last cycle holds that cycle's unreached peaks and must
    /// read them back (infinities became JSON nulls, and a 3-cycle run could not resume).
    #[test]
    fn unreached_cycle_peaks_survive_a_checkpoint() {
        let p = CyclePeak::unreached(3);
        let json = serde_json::to_string(&p).unwrap();
        let back: CyclePeak = serde_json::from_str(&json).unwrap();
        assert_eq!((back.max_kn, back.min_kn), (p.max_kn, p.min_kn));
        // the first sample of the cycle replaces both bounds
        assert_eq!((back.max_kn.max(-5.0), back.min_kn.min(-5.0)), (-5.0, -5.0));
    }
}
