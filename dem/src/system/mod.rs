//! The step loop: grains, walls, neighbour list, contact history and ledger of one DEM system.
//!
//! A step at time t (positions x(t), half-step velocities v(t - dt/2), walls at z(t)):
//! 1. rebuild the neighbour list if the displacement criterion asks for it;
//! 2. pair pass (parallel over fixed chunks of pairs): each grain-grain pair evaluates the
//!    contact law once and writes its force and the two torques to its own slot;
//! 3. grain pass (parallel over fixed chunks of grains): each grain gathers its pair slots in a
//!    fixed order, adds its wall contacts (a history for each wall within reach), and takes one
//!    leapfrog step, v(t + dt/2) = v(t - dt/2) + a(t) dt, x(t + dt) = x(t) + v(t + dt/2) dt;
//! 4. per-chunk partial sums (energy, wall forces) are added in chunk order.
//!
//! Chunk sizes are the scene's ([`Chunks`]), never derived from the thread count, so every
//! floating-point sum is formed in the same order whatever the number of threads: results are
//! bitwise identical. Nothing is allocated in a step once the buffers have grown to size.

use crate::contact::rolling::Rolling;
use crate::contact::ContactParams;
use crate::grains::{Grains, Scratch};
use crate::ledger::{Ledger, Zones};
use crate::math::{bits, V3};
use crate::neighbor::CellSort;
use crate::shape::Shape;
use crate::walls::{Group, Wall};
use passes::{GrainAcc, PairAcc};

mod passes;
pub(crate) mod pieces;
mod rebuild;
mod state_io;

/// The fixed chunks of a step's passes and partial sums (`numerics.sum_chunk_grains`): each
/// chunk of grains or pairs sums its own in their order, and the chunks' sums are added in
/// chunk order, so a chunk is what fixes the round-off of every sum (the ledger, the kinetic
/// energy, the wall forces) and a thread takes whole chunks. Smaller chunks share a small
/// sample more evenly between threads; each one costs a partial ledger to zero and add.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Chunks {
    /// Grains a chunk of the gather and the leapfrog.
    pub grains: usize,
    /// Pairs a chunk of the pair pass: [`Chunks::PAIRS_PER_GRAIN`] times the grains.
    pub pairs: usize,
}

impl Chunks {
    /// Pairs a pair chunk holds for each grain a grain chunk holds (a grain has 3-9 listed
    /// pairs, each listed once).
    pub const PAIRS_PER_GRAIN: usize = 8;

    pub fn of_grains(grains: usize) -> Chunks {
        Chunks {
            grains,
            pairs: Self::PAIRS_PER_GRAIN * grains,
        }
    }
}

impl Default for Chunks {
    /// A new scene's chunks: 128 grains, 1,024 pairs. Two threads were 1.22x faster on
    /// coarse-4-poly with them than with 256 and 2,048, the chunks before 2026-12-18, and
    /// the same on coarse-2 (reports/performance.md, sixth sitting).
    fn default() -> Self {
        Chunks::of_grains(128)
    }
}
/// Most walls a system can hold (wall masks are 16-bit).
pub const MAX_WALLS: usize = 16;
/// Wall contacts of a grain a checkpoint records (its format: a grain touches at most three
/// walls in any damper geometry, e.g. rod, plate and a piston body).
pub const WALL_SLOTS: usize = 4;
/// The wall id of an empty checkpoint slot.
const FREE: u8 = u8::MAX;

/// History of one grain-grain pair, carried across steps and neighbour rebuilds.
#[derive(Clone, Copy, Debug, Default)]
pub struct PairHist<R> {
    pub shear: V3,
    pub roll: R,
    pub touching: bool,
}

/// What the pair pass leaves for the gather: force on j, torques on i and j.
#[derive(Clone, Copy, Debug, Default)]
pub struct PairOut {
    pub f: V3,
    pub ti: V3,
    pub tj: V3,
}

/// A grain-grain contact as the pair pass saw it: the contact point (m) and the overlap
/// delta (m) its force came from.
#[derive(Clone, Copy, Debug, Default)]
pub struct PairContact {
    pub point: V3,
    pub overlap: f64,
}

/// What a step records besides moving the grains.
#[derive(Clone, Copy, Debug, Default)]
pub struct Record {
    /// Refresh the ledger's stored strain and kinetic energy (state functions, needed only
    /// where the ledger is read).
    pub energy: bool,
    /// Give the step's probe each touching pair's [`PairContact`] ([`System::contacts`]), for
    /// the measurement spheres. Oriented shapes keep them in a buffer (32 bytes a listed pair,
    /// allocated once a step asks for it); spheres find them again, exactly, for free.
    pub contacts: bool,
    /// Find the largest grain-grain overlap over its limit ([`System::max_overlap_ratio`]),
    /// for the blow-up guard: a per-chunk maximum, no per-pair buffer.
    pub overlap: bool,
}

impl Record {
    /// Move the grains only.
    pub const NONE: Record = Record {
        energy: false,
        contacts: false,
        overlap: false,
    };
    /// Refresh the ledger's stored energies.
    pub const ENERGY: Record = Record {
        energy: true,
        contacts: false,
        overlap: false,
    };
}

/// History of one grain's contact with one wall within its reach (a bit of its wall mask),
/// carried across steps and neighbour rebuilds.
#[derive(Clone, Copy, Debug, Default)]
pub struct WallHist<R> {
    pub shear: V3,
    pub roll: R,
    pub touching: bool,
}

/// Heap held by a system's buffers (bytes, by capacity: what the process holds), split by what
/// sizes them, so that a memory budget per grain can be read off a run: the per-pair buffers
/// scale with the listed pairs (3.4-3.8 a grain in the isotropic ci, coarse-2 and base samples),
/// the rest with the grains.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HeapUse {
    /// Buffers sized by the grains: state, forces, wall histories, neighbour sort, scratch.
    pub grain_bytes: usize,
    /// Buffers sized by the listed pairs: pairs, history, outputs, dashpots, transposition,
    /// contact points, and the history carried across a rebuild.
    pub pair_bytes: usize,
}

/// A wall of a system by its position, found by name once ([`System::wall_id`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WallId(usize);

/// The friction coefficient of every contact: grain-grain, and each wall's in wall order.
#[derive(Clone, Debug, PartialEq)]
pub struct Friction {
    pub grains: f64,
    pub walls: Vec<f64>,
}

/// Counters a run reports (and tests assert on).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Diagnostics {
    pub rebuilds: u64,
    /// Wall contacts computed without history because a grain's slots were full (none since
    /// 2026-12-17: every wall within a grain's reach has its own history; kept for run.json).
    pub slot_overflows: u64,
    /// Touching contacts (grain pairs, grains on walls) that a rebuild did not find again (must
    /// stay 0: the skin was too small).
    pub lost_contacts: u64,
    /// Grain-steps that produced a non-finite position.
    pub nonfinite: u64,
}

/// One DEM system. The protocol and the tests drive it through methods: its state is read
/// through accessors, and the few settings a protocol changes between stages (time step, local
/// damping, friction, wall positions, radius scale) have setters that keep the derived state
/// (neighbour list, ledger) consistent.
pub struct System<S: Shape, R: Rolling> {
    shape: S,
    grains: Grains,
    walls: Vec<Wall>,
    /// Grain-grain contact parameters.
    gg: ContactParams,
    zones: Zones,
    dt: f64,
    /// Verlet skin (m).
    skin: f64,
    /// Non-viscous local damping (PFC style), used only while a sample is prepared.
    local_damping: f64,
    ledger: Ledger,
    time: f64,
    steps: u64,
    diag: Diagnostics,
    /// Total force of each wall on the grains at the last step, the sum of its contacts' normal
    /// spring forces (the static pressure the servo and the read-outs use: the dashpot part
    /// follows the plate's own velocity and would close an unstable loop), and its contact count.
    wall_force: Vec<V3>,
    wall_normal: Vec<f64>,
    wall_contacts: Vec<u32>,
    /// Each pair's contact point and overlap from this step's pair pass, kept only for oriented
    /// shapes on a step that asked for them ([`Record::contacts`]); `contacts_valid` only
    /// inside that step's probe.
    contact: Vec<PairContact>,
    contacts_valid: bool,
    /// The largest overlap ratio of the last step, where it asked for it ([`Record::overlap`]).
    max_overlap: Option<f64>,

    radius_scale: f64,
    /// Largest full grain radius.
    r_max: f64,
    sort: CellSort,
    pairs: Vec<[u32; 2]>,
    row_start: Vec<u32>,
    rev_start: Vec<u32>,
    rev_idx: Vec<u32>,
    cn: Vec<f64>,
    force: Vec<V3>,
    torque: Vec<V3>,
    hist: Vec<PairHist<R>>,
    /// Each pair's shape cache (empty-sized for spheres); not checkpointed, since it only
    /// speeds up the contact search.
    cache: Vec<S::PairCache>,
    /// The shape's per-step frame ([`Shape::frame`]), filled at the start of every step; not
    /// checkpointed, since it is derived from the poses.
    frame: S::Frame,
    out: Vec<PairOut>,
    /// The walls within reach of each grain at the last rebuild (bit k: wall k).
    wall_mask: Vec<u16>,
    /// Each grain's wall histories, one per bit of its mask in bit order, at
    /// `wall_hist[wall_start[i]..wall_start[i + 1]]` (only the grains near a wall have any,
    /// where four fixed slots a grain and their permutation scratch cost 256 bytes each).
    wall_start: Vec<u32>,
    wall_hist: Vec<WallHist<R>>,
    /// Each wall history's cache ([`Shape::WallCache`]), slot for slot: what finds the
    /// contact faster and changes none, so it is neither carried across a rebuild nor
    /// written to a checkpoint.
    wall_cache: Vec<S::WallCache>,
    /// `wall_start` at each grain chunk's first grain (the gather's pieces).
    chunk_walls: Vec<u32>,
    chunks: Chunks,
    x_ref: Vec<V3>,
    wall_z_ref: Vec<f64>,
    scale_ref: f64,
    max_disp: f64,
    built: bool,
    pair_acc: Vec<PairAcc>,
    grain_acc: Vec<GrainAcc>,
    remap: Vec<(u64, PairHist<R>, S::Carried)>,
    scratch: Scratch,
    /// The wall tables before a rebuild, while it carries their histories over.
    old_mask: Vec<u16>,
    old_start: Vec<u32>,
    old_hist: Vec<WallHist<R>>,
}

/// `start` (a table's first entry of each grain, one more than the grains) at each grain
/// chunk's first grain, and its end: the bounds of the chunks' pieces of that table.
fn chunk_bounds(start: &[u32], grains: usize, bounds: &mut Vec<u32>) {
    let n = start.len() - 1;
    bounds.clear();
    bounds.extend((0..=n.div_ceil(grains)).map(|c| start[(c * grains).min(n)]));
}

/// The grain and the wall of each slot of the wall-history table, in the table's order (grain
/// by grain, each grain's walls in wall order, `mask`: each grain's walls within reach).
fn wall_slots(mask: &[u16]) -> impl Iterator<Item = (usize, usize)> + '_ {
    mask.iter()
        .enumerate()
        .flat_map(|(i, &m)| bits(m as u64).map(move |w| (i, w)))
}

/// Critical time step sqrt(m_min / k_max): the stability limit of the stiffest single contact
/// with the grain's rotation coupled in (2 / sqrt(3.5) sqrt(m/k) for a solid sphere), rounded
/// down; several simultaneous contacts are covered by the safety factor.
pub fn critical_dt(m_min: f64, k_max: f64) -> f64 {
    (m_min / k_max).sqrt()
}

impl<S: Shape, R: Rolling> System<S, R> {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        shape: S,
        grains: Grains,
        walls: Vec<Wall>,
        gg: ContactParams,
        zones: Zones,
        dt: f64,
        skin: f64,
        chunks: Chunks,
    ) -> Self {
        assert!(walls.len() <= MAX_WALLS, "at most {MAX_WALLS} walls");
        let n = grains.len();
        let nw = walls.len();
        let r_max = grains.max_radius();
        Self {
            x_ref: grains.x.clone(),
            force: vec![V3::zeros(); n],
            torque: vec![V3::zeros(); n],
            shape,
            wall_mask: vec![0; n],
            wall_start: vec![0; n + 1],
            wall_hist: Vec::new(),
            wall_cache: Vec::new(),
            chunk_walls: vec![0; n.div_ceil(chunks.grains) + 1],
            chunks,
            grains,
            wall_z_ref: walls.iter().map(|w| w.z).collect(),
            ledger: Ledger::new(nw),
            wall_force: vec![V3::zeros(); nw],
            wall_normal: vec![0.0; nw],
            wall_contacts: vec![0; nw],
            walls,
            gg,
            zones,
            dt,
            skin,
            local_damping: 0.0,
            time: 0.0,
            steps: 0,
            diag: Diagnostics::default(),
            radius_scale: 1.0,
            r_max,
            sort: CellSort::default(),
            pairs: Vec::new(),
            row_start: Vec::new(),
            rev_start: Vec::new(),
            rev_idx: Vec::new(),
            cn: Vec::new(),
            hist: Vec::new(),
            cache: Vec::new(),
            frame: S::Frame::default(),
            out: Vec::new(),
            scale_ref: 1.0,
            max_disp: 0.0,
            built: false,
            pair_acc: Vec::new(),
            grain_acc: Vec::new(),
            remap: Vec::new(),
            scratch: Scratch::default(),
            old_mask: Vec::new(),
            old_start: Vec::new(),
            old_hist: Vec::new(),
            contact: Vec::new(),
            contacts_valid: false,
            max_overlap: None,
        }
    }

    /// Largest stiffness of any contact the system can form.
    pub fn max_stiffness(&self) -> f64 {
        self.walls
            .iter()
            .map(|w| w.params.kn.max(w.params.ks))
            .fold(self.gg.kn.max(self.gg.ks), f64::max)
    }

    pub fn critical_dt(&self) -> f64 {
        critical_dt(self.grains.min_mass(), self.max_stiffness())
    }

    /// Solid volume of the grains at their current size.
    pub fn solid_volume(&self) -> f64 {
        (0..self.grains.len())
            .map(|i| {
                4.0 / 3.0 * std::f64::consts::PI * self.shape.volume_radius(&self.grains, i).powi(3)
            })
            .sum()
    }

    /// Solid volume of the grains' contact bodies at their current size (the solid volume for
    /// spheres; for polyhedra the rounded cores, which lie inside the hulls).
    pub fn contact_solid_volume(&self) -> f64 {
        (0..self.grains.len())
            .map(|i| {
                4.0 / 3.0
                    * std::f64::consts::PI
                    * self.shape.volume_radius(&self.grains, i).powi(3)
                    * self.shape.contact_volume_ratio(&self.grains, i)
            })
            .sum()
    }

    /// Grow or shrink all grains to `s` times their full radius (sample preparation).
    pub fn set_radius_scale(&mut self, s: f64) {
        self.radius_scale = s;
        self.grains.set_radius_scale(s);
    }

    /// Make the present radius scale s the grains' full size: radii r_full s, masses s^3,
    /// moments of inertia s^5 (the density stays the scene's), scale 1 from here on.
    pub fn commit_radius_scale(&mut self) {
        let s = self.radius_scale;
        if s == 1.0 {
            return;
        }
        self.grains.commit_radius_scale(s);
        self.r_max *= s;
        self.radius_scale = 1.0;
        self.scale_ref = 1.0;
        self.built = false;
    }

    pub fn radius_scale(&self) -> f64 {
        self.radius_scale
    }

    /// Move every wall of `group` to axial position z; its velocity over the coming step and
    /// its displacement for the boundary work follow from the move.
    pub fn set_group_position(&mut self, group: Group, z: f64) {
        for (k, w) in self.walls.iter_mut().enumerate() {
            if w.group == group {
                let dz = z - w.z;
                w.vz = dz / self.dt;
                w.z = z;
                self.ledger.wall_dz[k] += dz;
            }
        }
    }

    /// Set a group's position without booking work or velocity (before a run starts).
    pub fn place_group(&mut self, group: Group, z: f64, vz: f64) {
        for w in self.walls.iter_mut().filter(|w| w.group == group) {
            w.z = z;
            w.vz = vz;
        }
        self.built = false;
    }

    pub fn shape(&self) -> &S {
        &self.shape
    }

    pub fn grains(&self) -> &Grains {
        &self.grains
    }

    pub fn walls(&self) -> &[Wall] {
        &self.walls
    }

    /// The wall called `name` (the names [`Wall::name`] carries), as a handle for the
    /// per-wall read-outs.
    pub fn wall_id(&self, name: &str) -> Option<WallId> {
        self.walls.iter().position(|w| w.name == name).map(WallId)
    }

    pub fn wall(&self, id: WallId) -> &Wall {
        &self.walls[id.0]
    }

    /// Sum of the normal spring forces of a wall's contacts at the last step (N).
    pub fn wall_normal(&self, id: WallId) -> f64 {
        self.wall_normal[id.0]
    }

    /// Total force of the grains on a wall at the last step (N).
    pub fn wall_force(&self, id: WallId) -> V3 {
        self.wall_force[id.0]
    }

    /// Contacts of a wall at the last step.
    pub fn wall_contacts(&self, id: WallId) -> u32 {
        self.wall_contacts[id.0]
    }

    /// Axial force of the grains on a group's walls at the last step (N, +z).
    pub fn group_force_z(&self, group: Group) -> f64 {
        self.walls
            .iter()
            .zip(&self.wall_force)
            .filter(|(w, _)| w.group == group)
            .map(|(_, f)| f.z)
            .sum()
    }

    /// Work done on the grains by a group's walls since the ledger's reset (J).
    pub fn group_work(&self, group: Group) -> f64 {
        self.walls
            .iter()
            .zip(&self.ledger.wall_work)
            .filter(|(w, _)| w.group == group)
            .map(|(_, e)| e)
            .sum()
    }

    /// Grain-grain contact parameters.
    pub fn grain_grain(&self) -> &ContactParams {
        &self.gg
    }

    /// The friction coefficient of every contact, to restore after [`System::set_friction`].
    pub fn friction(&self) -> Friction {
        Friction {
            grains: self.gg.friction,
            walls: self.walls.iter().map(|w| w.params.friction).collect(),
        }
    }

    /// Set the friction coefficient of every contact (grain-grain and each wall's, in the
    /// order of [`System::friction`]); the contact histories stay as they are.
    pub fn set_friction(&mut self, f: &Friction) {
        assert_eq!(f.walls.len(), self.walls.len(), "one friction per wall");
        self.gg.friction = f.grains;
        for (w, &mu) in self.walls.iter_mut().zip(&f.walls) {
            w.params.friction = mu;
        }
    }

    pub fn zones(&self) -> &Zones {
        &self.zones
    }

    /// Time step (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Set the time step (s); the caller keeps it below [`System::critical_dt`].
    pub fn set_dt(&mut self, dt: f64) {
        self.dt = dt;
    }

    /// Set the non-viscous local damping coefficient (0: none, as in loading).
    pub fn set_local_damping(&mut self, c: f64) {
        self.local_damping = c;
    }

    pub fn ledger(&self) -> &Ledger {
        &self.ledger
    }

    /// Start the energy ledger afresh (the loading stage books its own energies).
    pub fn reset_ledger(&mut self) {
        self.ledger.reset();
    }

    /// Release every touching contact's shear spring, grain pairs and walls, as a contact
    /// that opens releases it (`linear::release_on_separation`: s^2 / 2 k_s, booked as slip
    /// work in the contact's zone, so the ledger still closes); the contacts stay touching and
    /// their springs build up again from zero. This is the state a LIGGGHTS data file starts
    /// from (it carries positions and velocities, no contact history): `export-liggghts`
    /// writes the released sample beside the real one, for the like-for-like check of the
    /// deck. Rolling histories are left alone (the export refuses rolling resistance).
    /// Returns the energy released (J).
    pub fn release_shear_springs(&mut self) -> f64 {
        let (g, zones) = (&self.grains, &self.zones);
        let mut released = 0.0;
        for (p, h) in self.pairs.iter().zip(&mut self.hist) {
            if h.touching {
                let e = crate::contact::linear::release_on_separation(&self.gg, &h.shear);
                let mid = 0.5 * (g.x[p[0] as usize] + g.x[p[1] as usize]);
                self.ledger.zones.slip[0][zones.index(&mid)] += e;
                released += e;
                h.shear = V3::zeros();
            }
        }
        for ((i, wi), h) in wall_slots(&self.wall_mask).zip(&mut self.wall_hist) {
            if h.touching {
                let w = &self.walls[wi];
                let e = crate::contact::linear::release_on_separation(&w.params, &h.shear);
                self.ledger.zones.slip[w.class as usize][zones.index(&g.x[i])] += e;
                released += e;
                h.shear = V3::zeros();
            }
        }
        released
    }

    /// Simulated time since the system was built (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Steps taken since the system was built.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    pub fn diagnostics(&self) -> &Diagnostics {
        &self.diag
    }

    /// The touching grain-grain pairs with their force on j and their contact point and
    /// overlap, as this step's pair pass saw them; Some only inside the probe of a step that
    /// asked for them ([`Record::contacts`]), before the grains move. A sphere pair's contact is
    /// a pure function of the two positions and radii, so it is found again here, exactly;
    /// an oriented shape's narrow phase starts from its pair cache, which the pass has moved
    /// on, so its pass keeps the contacts in a buffer.
    #[allow(clippy::type_complexity)]
    pub fn contacts(
        &self,
    ) -> Option<impl Iterator<Item = (usize, usize, &PairOut, PairContact)> + '_> {
        self.contacts_valid.then(|| {
            self.pairs
                .iter()
                .zip(&self.hist)
                .zip(&self.out)
                .enumerate()
                .filter(|(_, ((_, h), _))| h.touching)
                .filter_map(|(k, ((p, _), o))| {
                    let (i, j) = (p[0] as usize, p[1] as usize);
                    let c = if S::ORIENTED {
                        self.contact[k]
                    } else {
                        let geom = self.shape.pair(&self.grains, i, j)?;
                        PairContact {
                            point: self.grains.x[i] + geom.arm_a,
                            overlap: geom.delta,
                        }
                    };
                    Some((i, j, o, c))
                })
        })
    }

    /// The largest grain-grain overlap over its limit ([`Shape::overlap_limit`]) in the last
    /// step's pair pass; None unless that step asked for it ([`Record::overlap`]).
    pub fn max_overlap_ratio(&self) -> Option<f64> {
        self.max_overlap
    }

    /// Give back the spare capacity of every buffer (the preparation's grown grains list more
    /// pairs than the loading keeps; a grain list built by pushes holds up to twice its size).
    /// Nothing changes but the memory held; a later rebuild grows what it needs again. The
    /// freed pages go back to the system ([`crate::buffers::give_back_freed_memory`]).
    pub fn trim(&mut self) {
        self.grains.shrink_to_fit();
        self.scratch = Scratch::default();
        self.old_mask = Vec::new();
        self.old_start = Vec::new();
        self.old_hist = Vec::new();
        self.remap = Vec::new();
        self.contact.shrink_to_fit();
        for v in [&mut self.force, &mut self.torque, &mut self.x_ref] {
            v.shrink_to_fit();
        }
        self.pairs.shrink_to_fit();
        self.hist.shrink_to_fit();
        self.cache.shrink_to_fit();
        self.out.shrink_to_fit();
        self.cn.shrink_to_fit();
        self.rev_idx.shrink_to_fit();
        self.wall_hist.shrink_to_fit();
        self.wall_cache.shrink_to_fit();
        self.sort.shrink_to_fit();
        crate::buffers::give_back_freed_memory();
    }

    /// Heap bytes of the system's buffers ([`HeapUse`]).
    pub fn heap_use(&self) -> HeapUse {
        use crate::buffers::heap_bytes as b;
        HeapUse {
            grain_bytes: self.grains.heap_bytes()
                + self.scratch.heap_bytes()
                + self.sort.heap_bytes()
                + b(&self.force)
                + b(&self.torque)
                + b(&self.wall_mask)
                + b(&self.wall_start)
                + b(&self.wall_hist)
                + b(&self.wall_cache)
                + b(&self.chunk_walls)
                + b(&self.old_mask)
                + b(&self.old_start)
                + b(&self.old_hist)
                + b(&self.x_ref)
                + b(&self.row_start)
                + b(&self.rev_start)
                + b(&self.grain_acc)
                + S::frame_bytes(&self.frame),
            pair_bytes: b(&self.pairs)
                + b(&self.hist)
                + b(&self.cache)
                + b(&self.out)
                + b(&self.cn)
                + b(&self.rev_idx)
                + b(&self.contact)
                + b(&self.remap)
                + b(&self.pair_acc),
        }
    }

    pub fn n_pairs(&self) -> usize {
        self.pairs.len()
    }

    /// Grain-grain contacts now touching, with their force on j.
    pub fn touching_pairs(&self) -> impl Iterator<Item = (usize, usize, &PairOut)> + '_ {
        self.pairs
            .iter()
            .zip(&self.hist)
            .zip(&self.out)
            .filter(|((_, h), _)| h.touching)
            .map(|((p, _), o)| (p[0] as usize, p[1] as usize, o))
    }

    /// Grain i's wall histories with their walls' indices, in wall order.
    fn wall_histories(&self, i: usize) -> impl Iterator<Item = (usize, &WallHist<R>)> + '_ {
        let hist = &self.wall_hist[self.wall_start[i] as usize..self.wall_start[i + 1] as usize];
        bits(self.wall_mask[i] as u64).zip(hist)
    }

    /// Sum of the contact-force magnitudes on each grain (grain-grain and walls), for snapshots.
    pub fn contact_force_magnitudes(&self) -> Vec<f64> {
        let n = self.grains.len();
        let mut f = vec![0.0; n];
        for (i, j, o) in self.touching_pairs() {
            let m = o.f.norm();
            f[i] += m;
            f[j] += m;
        }
        for (i, f) in f.iter_mut().enumerate() {
            for (wi, h) in self.wall_histories(i) {
                if h.touching {
                    let w = &self.walls[wi];
                    if let Some(geom) = self.shape.wall(&self.grains, i, w) {
                        *f += w.params.kn * geom.delta;
                    }
                }
            }
        }
        f
    }
    /// One step. `record` says what it keeps besides the motion (the ledger's stored energies,
    /// the contact points); `probe` is called with the contact forces of this step, before the
    /// grains move.
    pub fn step(&mut self, record: Record, probe: Option<&mut dyn FnMut(&Self)>) {
        if self.needs_rebuild() {
            self.rebuild();
        }
        self.max_overlap = None;
        self.shape.frame(&self.grains, &mut self.frame);
        self.pair_pass(record);
        if let Some(p) = probe {
            self.contacts_valid = record.contacts;
            p(self);
            self.contacts_valid = false;
        }
        self.gather_pass(record.energy);
        self.integrate_pass();
        self.reduce(record.energy, record.overlap);
        self.time += self.dt;
        self.steps += 1;
    }
}
