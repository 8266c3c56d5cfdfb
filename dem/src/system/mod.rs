//! The step loop: grains, walls, neighbour list, contact history and ledger of one DEM system.
//!
//! A step at time t (positions x(t), half-step velocities v(t - dt/2), walls at z(t)):
//! 1. rebuild the neighbour list if the displacement criterion asks for it;
//! 2. pair pass (parallel over fixed chunks of pairs): each grain-grain pair evaluates the
//!    contact law once and writes its force and the two torques to its own slot;
//! 3. grain pass (parallel over fixed chunks of grains): each grain gathers its pair slots in a
//!    fixed order, adds its wall contacts (history in per-grain slots), and takes one leapfrog
//!    step, v(t + dt/2) = v(t - dt/2) + a(t) dt, x(t + dt) = x(t) + v(t + dt/2) dt;
//! 4. per-chunk partial sums (energy, wall forces) are added in chunk order.
//!
//! Chunk sizes are constants, never derived from the thread count, so every floating-point sum
//! is formed in the same order whatever the number of threads: results are bitwise identical.
//! Nothing is allocated in a step once the buffers have grown to size.

use crate::contact::linear;
use crate::contact::rolling::Rolling;
use crate::contact::{ContactEnergy, ContactParams};
use crate::grains::{permute_into, Grains, Scratch};
use crate::ledger::{Ledger, ZoneEnergy, Zones};
use crate::math::V3;
use crate::neighbor::{transpose, CellSort, Grid};
use crate::poly::rigid;
use crate::shape::{Geom, Shape};
use crate::walls::{Group, Wall};
use rayon::prelude::*;

mod state_io;

pub const PAIR_CHUNK: usize = 2048;
pub const GRAIN_CHUNK: usize = 256;
/// Most walls a system can hold (wall masks are 16-bit).
pub const MAX_WALLS: usize = 16;
/// Wall contacts a grain can carry history for at once (a grain touches at most three walls in
/// any damper geometry: e.g. rod, plate and a piston body).
pub const WALL_SLOTS: usize = 4;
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
    /// Keep each touching pair's [`PairContact`] ([`System::contacts`]), for the blow-up guard
    /// and the measurement spheres, which would otherwise re-run the narrow phase.
    pub contacts: bool,
}

impl Record {
    /// Move the grains only.
    pub const NONE: Record = Record {
        energy: false,
        contacts: false,
    };
    /// Refresh the ledger's stored energies.
    pub const ENERGY: Record = Record {
        energy: true,
        contacts: false,
    };
}

#[derive(Clone, Copy, Debug)]
pub struct WallSlot<R> {
    pub wall: u8,
    pub shear: V3,
    pub roll: R,
}

impl<R: Default> Default for WallSlot<R> {
    fn default() -> Self {
        Self {
            wall: FREE,
            shear: V3::zeros(),
            roll: R::default(),
        }
    }
}

/// Per-chunk partial sums of the grain pass.
#[derive(Clone, Debug)]
struct GrainAcc {
    energy: ZoneEnergy,
    kinetic: f64,
    max_disp2: f64,
    wall_force: [V3; MAX_WALLS],
    wall_normal: [f64; MAX_WALLS],
    wall_contacts: [u32; MAX_WALLS],
    overflow: u64,
    nonfinite: u64,
}

impl Default for GrainAcc {
    fn default() -> Self {
        Self {
            energy: ZoneEnergy::default(),
            kinetic: 0.0,
            max_disp2: 0.0,
            wall_force: [V3::zeros(); MAX_WALLS],
            wall_normal: [0.0; MAX_WALLS],
            wall_contacts: [0; MAX_WALLS],
            overflow: 0,
            nonfinite: 0,
        }
    }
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
    /// Wall contacts computed without history because a grain's slots were full.
    pub slot_overflows: u64,
    /// Touching pairs that a rebuild did not find again (must stay 0: the skin was too small).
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
    /// Each pair's contact point and overlap from the last step's pair pass, kept only on a
    /// step that asked for them ([`Record::contacts`]); `contacts_valid` until the next step.
    contact: Vec<PairContact>,
    contacts_valid: bool,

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
    out: Vec<PairOut>,
    slots: Vec<[WallSlot<R>; WALL_SLOTS]>,
    wall_mask: Vec<u16>,
    x_ref: Vec<V3>,
    wall_z_ref: Vec<f64>,
    scale_ref: f64,
    max_disp: f64,
    built: bool,
    pair_acc: Vec<ZoneEnergy>,
    grain_acc: Vec<GrainAcc>,
    remap: Vec<(u64, PairHist<R>, S::PairCache)>,
    scratch: Scratch,
    scratch_slots: Vec<[WallSlot<R>; WALL_SLOTS]>,
}

/// Critical time step sqrt(m_min / k_max): the stability limit of the stiffest single contact
/// with the grain's rotation coupled in (2 / sqrt(3.5) sqrt(m/k) for a solid sphere), rounded
/// down; several simultaneous contacts are covered by the safety factor.
pub fn critical_dt(m_min: f64, k_max: f64) -> f64 {
    (m_min / k_max).sqrt()
}

impl<S: Shape, R: Rolling> System<S, R> {
    pub fn new(
        shape: S,
        grains: Grains,
        walls: Vec<Wall>,
        gg: ContactParams,
        zones: Zones,
        dt: f64,
        skin: f64,
    ) -> Self {
        assert!(walls.len() <= MAX_WALLS, "at most {MAX_WALLS} walls");
        let n = grains.len();
        let nw = walls.len();
        let r_max = grains.max_radius();
        Self {
            x_ref: grains.x.clone(),
            slots: vec![[WallSlot::default(); WALL_SLOTS]; n],
            force: vec![V3::zeros(); n],
            torque: vec![V3::zeros(); n],
            shape,
            wall_mask: vec![0; n],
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
            out: Vec::new(),
            scale_ref: 1.0,
            max_disp: 0.0,
            built: false,
            pair_acc: Vec::new(),
            grain_acc: Vec::new(),
            remap: Vec::new(),
            scratch: Scratch::default(),
            scratch_slots: Vec::new(),
            contact: Vec::new(),
            contacts_valid: false,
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
    /// overlap, as the last step's pair pass saw them (in a probe: this step's); None unless
    /// that step recorded them ([`Record::contacts`]).
    #[allow(clippy::type_complexity)]
    pub fn contacts(
        &self,
    ) -> Option<impl Iterator<Item = (usize, usize, &PairOut, &PairContact)> + '_> {
        self.contacts_valid.then(|| {
            self.pairs
                .iter()
                .zip(&self.hist)
                .zip(&self.out)
                .zip(&self.contact)
                .filter(|(((_, h), _), _)| h.touching)
                .map(|(((p, _), o), c)| (p[0] as usize, p[1] as usize, o, c))
        })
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

    /// Sum of the contact-force magnitudes on each grain (grain-grain and walls), for snapshots.
    pub fn contact_force_magnitudes(&self) -> Vec<f64> {
        let n = self.grains.len();
        let mut f = vec![0.0; n];
        for (i, j, o) in self.touching_pairs() {
            let m = o.f.norm();
            f[i] += m;
            f[j] += m;
        }
        for (i, slots) in self.slots.iter().enumerate() {
            for s in slots.iter().filter(|s| s.wall != FREE) {
                let w = &self.walls[s.wall as usize];
                if let Some(geom) = self.shape.wall(&self.grains, i, w) {
                    f[i] += w.params.kn * geom.delta;
                }
            }
        }
        f
    }

    fn needs_rebuild(&self) -> bool {
        if !self.built {
            return true;
        }
        let grow = self.r_max * (self.radius_scale - self.scale_ref).max(0.0);
        let wall = self
            .walls
            .iter()
            .zip(&self.wall_z_ref)
            .map(|(w, z0)| (w.z - z0).abs())
            .fold(0.0, f64::max);
        let d = self.max_disp + grow;
        2.0 * d > self.skin || d + wall > self.skin
    }

    /// Rebuild the neighbour list: sort grains by cell, carry contact history over, find pairs.
    pub fn rebuild(&mut self) {
        let n = self.grains.len();
        self.diag.rebuilds += 1;
        let r_max = self.r_max;
        let (mut lo, mut hi) = (V3::repeat(f64::INFINITY), V3::repeat(f64::NEG_INFINITY));
        for p in &self.grains.x {
            if p.iter().all(|c| c.is_finite()) {
                lo = lo.inf(p);
                hi = hi.sup(p);
            }
        }
        if n == 0 || !lo.x.is_finite() {
            lo = V3::zeros();
            hi = V3::zeros();
        }
        // grains expanded past their full size (isotropic preparation) reach further
        let h = 2.0 * r_max * self.radius_scale.max(1.0) + self.skin;
        let grid = Grid::covering(lo, hi.add_scalar(1e-12), h, (8 * n).max(64));
        self.sort.sort(&self.grains.x, grid);
        let inv = &self.sort.inv;

        // contact history, renumbered to the new order (i < j), sorted by key; the caches of
        // oriented grains' pairs go with it whether they touch or not
        self.remap.clear();
        for ((p, h), c) in self.pairs.iter().zip(&self.hist).zip(&self.cache) {
            if !h.touching && !S::ORIENTED {
                continue;
            }
            let (a, b) = (inv[p[0] as usize] as u64, inv[p[1] as usize] as u64);
            let e = if a < b {
                ((a << 32) | b, *h, *c)
            } else {
                (
                    (b << 32) | a,
                    PairHist {
                        shear: -h.shear,
                        roll: h.roll.flipped(),
                        touching: h.touching,
                    },
                    S::flip_cache(*c),
                )
            };
            self.remap.push(e);
        }
        self.remap.sort_unstable_by_key(|e| e.0);

        let perm = &self.sort.perm;
        self.grains.permute(perm, &mut self.scratch);
        permute_into(&mut self.slots, perm, &mut self.scratch_slots);

        self.sort.pairs(
            &self.grains.x,
            &self.grains.r,
            self.skin,
            &mut self.pairs,
            &mut self.row_start,
        );
        let np = self.pairs.len();
        self.hist.clear();
        self.hist.resize(np, PairHist::default());
        self.cache.clear();
        self.cache.resize(np, S::PairCache::default());
        self.out.clear();
        self.out.resize(np, PairOut::default());
        let mut q = 0;
        for (k, p) in self.pairs.iter().enumerate() {
            let key = ((p[0] as u64) << 32) | p[1] as u64;
            while q < self.remap.len() && self.remap[q].0 < key {
                self.diag.lost_contacts += self.remap[q].1.touching as u64;
                q += 1;
            }
            if q < self.remap.len() && self.remap[q].0 == key {
                (_, self.hist[k], self.cache[k]) = self.remap[q];
                q += 1;
            }
        }
        for e in &self.remap[q..] {
            self.diag.lost_contacts += e.1.touching as u64;
        }

        let m = &self.grains.m;
        self.cn.clear();
        self.cn.extend(self.pairs.iter().map(|p| {
            let (mi, mj) = (m[p[0] as usize], m[p[1] as usize]);
            self.gg.normal_dashpot(mi * mj / (mi + mj))
        }));
        transpose(
            n,
            &self.pairs,
            &mut self.rev_start,
            &mut self.rev_idx,
            &mut self.scratch.u32,
        );

        let skin = self.skin;
        let walls = &self.walls;
        self.wall_mask.clear();
        self.wall_mask
            .extend(self.grains.x.iter().zip(&self.grains.r).map(|(x, r)| {
                walls.iter().enumerate().fold(0u16, |mask, (k, w)| {
                    if w.surface(x).0 - r < skin {
                        mask | (1 << k)
                    } else {
                        mask
                    }
                })
            }));
        self.x_ref.clear();
        self.x_ref.extend_from_slice(&self.grains.x);
        self.wall_z_ref.clear();
        self.wall_z_ref.extend(self.walls.iter().map(|w| w.z));
        self.scale_ref = self.radius_scale;
        self.max_disp = 0.0;
        self.pair_acc
            .resize(np.div_ceil(PAIR_CHUNK), ZoneEnergy::default());
        self.grain_acc
            .resize(n.div_ceil(GRAIN_CHUNK), GrainAcc::default());
        self.built = true;
    }

    /// One step. `record` says what it keeps besides the motion (the ledger's stored energies,
    /// the contact points); `probe` is called with the contact forces of this step, before the
    /// grains move.
    pub fn step(&mut self, record: Record, probe: Option<&mut dyn FnMut(&Self)>) {
        if self.needs_rebuild() {
            self.rebuild();
        }
        self.contacts_valid = false;
        self.pair_pass(record);
        if let Some(p) = probe {
            p(self);
        }
        self.gather_pass(record.energy);
        self.integrate_pass();
        self.reduce(record.energy);
        self.time += self.dt;
        self.steps += 1;
    }

    /// The pair pass over fixed chunks of pairs, keeping each pair's contact point and overlap
    /// where `record.contacts` asks for them.
    fn pair_pass(&mut self, record: Record) {
        let ctx = PairCtx {
            p: self.gg,
            zones: self.zones,
            g: &self.grains,
            shape: &self.shape,
            roll_on: R::ENABLED && self.gg.rolling_friction > 0.0,
            shear_ratio: self.gg.shear_dashpot_ratio(),
            dt: self.dt,
            sample: record.energy,
        };
        let chunks = self
            .out
            .par_chunks_mut(PAIR_CHUNK)
            .zip(self.hist.par_chunks_mut(PAIR_CHUNK))
            .zip(self.cache.par_chunks_mut(PAIR_CHUNK))
            .zip(self.pairs.par_chunks(PAIR_CHUNK))
            .zip(self.cn.par_chunks(PAIR_CHUNK))
            .zip(self.pair_acc.par_iter_mut());
        if record.contacts {
            self.contact
                .resize(self.pairs.len(), PairContact::default());
            chunks
                .zip(self.contact.par_chunks_mut(PAIR_CHUNK))
                .for_each(|((((((out, hist), cache), pairs), cn), acc), contact)| {
                    ctx.chunk(out, hist, cache, pairs, cn, acc, Some(contact))
                });
            self.contacts_valid = true;
        } else {
            chunks.for_each(|(((((out, hist), cache), pairs), cn), acc)| {
                ctx.chunk(out, hist, cache, pairs, cn, acc, None)
            });
        }
    }

    /// Sum the pair slots of every grain in a fixed order and add its wall contacts.
    fn gather_pass(&mut self, sample: bool) {
        let dt = self.dt;
        let zones = self.zones;
        let walls = &self.walls;
        let shape = &self.shape;
        let g = &self.grains;
        let (out, row_start, rev_start, rev_idx) =
            (&self.out, &self.row_start, &self.rev_start, &self.rev_idx);
        let mask = &self.wall_mask;
        self.force
            .par_chunks_mut(GRAIN_CHUNK)
            .zip(self.torque.par_chunks_mut(GRAIN_CHUNK))
            .zip(self.slots.par_chunks_mut(GRAIN_CHUNK))
            .zip(self.grain_acc.par_iter_mut())
            .enumerate()
            .for_each(|(ci, (((fs, ts), slots), acc))| {
                *acc = GrainAcc::default();
                for l in 0..fs.len() {
                    let gi = ci * GRAIN_CHUNK + l;
                    let mut f = V3::zeros();
                    let mut t = V3::zeros();
                    for o in &out[row_start[gi] as usize..row_start[gi + 1] as usize] {
                        f -= o.f;
                        t += o.ti;
                    }
                    for &k in &rev_idx[rev_start[gi] as usize..rev_start[gi + 1] as usize] {
                        f += out[k as usize].f;
                        t += out[k as usize].tj;
                    }
                    let mut bits = mask[gi];
                    while bits != 0 {
                        let wi = bits.trailing_zeros() as usize;
                        bits &= bits - 1;
                        let geom = shape.wall(g, gi, &walls[wi]);
                        if S::COUPLED {
                            if let Some(c) = &geom {
                                t += c.couple * walls[wi].params.kn;
                            }
                        }
                        let (df, dtq) = wall_contact(
                            &walls[wi],
                            wi,
                            geom,
                            g,
                            gi,
                            &mut slots[l],
                            dt,
                            &zones,
                            sample,
                            acc,
                        );
                        f += df;
                        t += dtq;
                    }
                    fs[l] = f;
                    ts[l] = t;
                }
            });
    }

    /// Leapfrog step of every grain: v(t + dt/2) = v(t - dt/2) + a(t) dt, x(t + dt) = x(t) +
    /// v(t + dt/2) dt; the spin of a sphere the same way, an oriented grain by [`rigid`].
    fn integrate_pass(&mut self) {
        let dt = self.dt;
        let n_chunks = self.grains.len().div_ceil(GRAIN_CHUNK);
        if S::ORIENTED {
            // the rotation state moves out of `grains` for the pass (no copy, no allocation)
            let g = &mut self.grains;
            let (mut q, mut l, ib) = (
                std::mem::take(&mut g.q),
                std::mem::take(&mut g.l),
                std::mem::take(&mut g.ib),
            );
            let extra = q
                .par_chunks_mut(GRAIN_CHUNK)
                .zip(l.par_chunks_mut(GRAIN_CHUNK));
            self.integrate_with(extra, |(qs, ls), k, gi, w, t| {
                let (w_new, rot) = rigid::leapfrog(&mut qs[k], &mut ls[k], &ib[gi], &t, dt);
                *w = w_new;
                rot
            });
            let g = &mut self.grains;
            (g.q, g.l, g.ib) = (q, l, ib);
        } else {
            let inv_i = std::mem::take(&mut self.grains.inv_i);
            self.integrate_with(rayon::iter::repeat_n((), n_chunks), |_, _, gi, w, t| {
                let w_new = *w + t * (inv_i[gi] * dt);
                let rot = 0.5 * w.dot(&w_new) / inv_i[gi];
                *w = w_new;
                rot
            });
            self.grains.inv_i = inv_i;
        }
    }

    /// The translational leapfrog and local damping of every grain, with `rot` turning grain
    /// `gi` (index `k` in its chunk; `extra` is its chunk's rotation state) under torque `t` and
    /// returning its rotational kinetic energy in the leapfrog product form.
    fn integrate_with<X: Send, E, F>(&mut self, extra: E, rot: F)
    where
        E: IndexedParallelIterator<Item = X>,
        F: Fn(&mut X, usize, usize, &mut V3, V3) -> f64 + Sync,
    {
        let dt = self.dt;
        let damping = self.local_damping;
        let x_ref = &self.x_ref;
        let Grains {
            x, v, w, m, inv_m, ..
        } = &mut self.grains;
        let (m, inv_m) = (&*m, &*inv_m);
        x.par_chunks_mut(GRAIN_CHUNK)
            .zip(v.par_chunks_mut(GRAIN_CHUNK))
            .zip(w.par_chunks_mut(GRAIN_CHUNK))
            .zip(self.force.par_chunks(GRAIN_CHUNK))
            .zip(self.torque.par_chunks(GRAIN_CHUNK))
            .zip(self.grain_acc.par_iter_mut())
            .zip(extra)
            .enumerate()
            .for_each(|(ci, ((((((xs, vs), ws), fs), ts), acc), mut ex))| {
                for k in 0..xs.len() {
                    let gi = ci * GRAIN_CHUNK + k;
                    let (mut f, mut t) = (fs[k], ts[k]);
                    if damping > 0.0 {
                        for c in 0..3 {
                            f[c] -= damping * f[c].abs() * vs[k][c].signum();
                            t[c] -= damping * t[c].abs() * ws[k][c].signum();
                        }
                    }
                    let v_new = vs[k] + f * (inv_m[gi] * dt);
                    acc.kinetic +=
                        0.5 * m[gi] * vs[k].dot(&v_new) + rot(&mut ex, k, gi, &mut ws[k], t);
                    vs[k] = v_new;
                    xs[k] += v_new * dt;
                    if !xs[k].iter().all(|c| c.is_finite()) {
                        acc.nonfinite += 1;
                    }
                    acc.max_disp2 = acc.max_disp2.max((xs[k] - x_ref[gi]).norm_squared());
                }
            });
    }

    /// Add the chunk sums in chunk order and book the step in the ledger.
    fn reduce(&mut self, sample: bool) {
        let mut step = ZoneEnergy::default();
        for a in &self.pair_acc {
            step.accumulate(a);
        }
        let nw = self.walls.len();
        let mut kinetic = 0.0;
        let mut disp2: f64 = 0.0;
        let mut force = [V3::zeros(); MAX_WALLS];
        let mut normal = [0.0; MAX_WALLS];
        let mut contacts = [0u32; MAX_WALLS];
        for a in &self.grain_acc {
            step.accumulate(&a.energy);
            kinetic += a.kinetic;
            disp2 = disp2.max(a.max_disp2);
            for k in 0..nw {
                force[k] += a.wall_force[k];
                normal[k] += a.wall_normal[k];
                contacts[k] += a.wall_contacts[k];
            }
            self.diag.slot_overflows += a.overflow;
            self.diag.nonfinite += a.nonfinite;
        }
        self.max_disp = disp2.sqrt();
        for k in 0..nw {
            // trapezoidal boundary work over the wall's last move
            let l = &mut self.ledger;
            l.wall_work[k] += 0.5 * (l.prev_wall_force[k].z + force[k].z) * l.wall_dz[k];
            l.wall_dz[k] = 0.0;
            l.prev_wall_force[k] = force[k];
            self.wall_force[k] = force[k];
            self.wall_normal[k] = normal[k];
            self.wall_contacts[k] = contacts[k];
        }
        self.ledger.book_step(&step, kinetic, sample);
    }
}

/// One grain against one wall: contact law with the grain's slot history, the wall's force sum
/// and the ledger. Returns the force and torque on the grain.
#[allow(clippy::too_many_arguments)]
#[inline]
fn wall_contact<R: Rolling>(
    wall: &Wall,
    wi: usize,
    geom: Option<Geom>,
    g: &Grains,
    i: usize,
    slots: &mut [WallSlot<R>; WALL_SLOTS],
    dt: f64,
    zones: &Zones,
    sample: bool,
    acc: &mut GrainAcc,
) -> (V3, V3) {
    let (x, v, w, r) = (&g.x[i], &g.v[i], &g.w[i], g.r[i]);
    let held = slots.iter().position(|s| s.wall == wi as u8);
    let Some(geom) = geom else {
        if let Some(s) = held {
            let p = &wall.params;
            let e = ContactEnergy {
                slip: linear::release_on_separation(p, &slots[s].shear)
                    + slots[s]
                        .roll
                        .release(p.rolling_stiffness(wall.rolling_radius(r))),
                ..Default::default()
            };
            acc.energy
                .book(wall.class as usize, zones.index(x), &e, false);
            slots[s] = WallSlot::default();
        }
        return (V3::zeros(), V3::zeros());
    };
    let mut spare = WallSlot::<R>::default();
    let slot = match held.or_else(|| slots.iter().position(|s| s.wall == FREE)) {
        Some(s) => {
            slots[s].wall = wi as u8;
            &mut slots[s]
        }
        None => {
            acc.overflow += 1;
            &mut spare
        }
    };
    let p = &wall.params;
    let n = geom.n;
    let arm = geom.arm_b;
    let vrel = v + w.cross(&arm) - wall.velocity();
    let cn = p.normal_dashpot(g.m[i]);
    let cs = cn * p.shear_dashpot_ratio();
    let law = linear::evaluate(
        p,
        &n,
        geom.delta,
        geom.gain,
        &vrel,
        &mut slot.shear,
        cn,
        cs,
        dt,
    );
    let mut e = law.energy;
    let mut t = arm.cross(&law.force);
    if R::ENABLED && p.rolling_friction > 0.0 {
        let reff = wall.rolling_radius(r);
        let (mr, s, st) = slot.roll.update(
            &n,
            &(w * dt),
            p.rolling_stiffness(reff),
            p.rolling_friction * reff * law.normal_spring,
        );
        t += mr;
        e.slip += s;
        e.strain += st;
    }
    acc.wall_force[wi] += law.force;
    acc.wall_normal[wi] += law.normal_spring;
    acc.wall_contacts[wi] += 1;
    acc.energy
        .book(wall.class as usize, zones.index(&(x + arm)), &e, sample);
    (law.force, t)
}

/// What every pair of the pair pass shares.
struct PairCtx<'a, S> {
    p: ContactParams,
    zones: Zones,
    g: &'a Grains,
    shape: &'a S,
    roll_on: bool,
    shear_ratio: f64,
    dt: f64,
    sample: bool,
}

impl<S: Shape> PairCtx<'_, S> {
    /// One chunk of pairs: each pair evaluates the contact law once and writes its force and
    /// the two torques to its own slot (and, with `contact`, its contact point and overlap).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn chunk<R: Rolling>(
        &self,
        out: &mut [PairOut],
        hist: &mut [PairHist<R>],
        cache: &mut [S::PairCache],
        pairs: &[[u32; 2]],
        cn: &[f64],
        acc: &mut ZoneEnergy,
        mut contact: Option<&mut [PairContact]>,
    ) {
        let (p, zones, g, dt) = (&self.p, &self.zones, self.g, self.dt);
        *acc = ZoneEnergy::default();
        for k in 0..out.len() {
            let (i, j) = (pairs[k][0] as usize, pairs[k][1] as usize);
            let h = &mut hist[k];
            let Some(geom) = self.shape.pair_cached(g, i, j, &mut cache[k]) else {
                if h.touching {
                    let reff = g.r[i] * g.r[j] / (g.r[i] + g.r[j]);
                    let e = ContactEnergy {
                        slip: linear::release_on_separation(p, &h.shear)
                            + h.roll.release(p.rolling_stiffness(reff)),
                        ..Default::default()
                    };
                    acc.book(0, zones.index(&(0.5 * (g.x[i] + g.x[j]))), &e, false);
                    *h = PairHist::default();
                }
                out[k] = PairOut::default();
                if let Some(c) = contact.as_deref_mut() {
                    c[k] = PairContact::default();
                }
                continue;
            };
            let n = geom.n;
            let vi = g.v[i] + g.w[i].cross(&geom.arm_a);
            let vj = g.v[j] + g.w[j].cross(&geom.arm_b);
            let (c_n, c_s) = (cn[k], cn[k] * self.shear_ratio);
            let law = linear::evaluate(
                p,
                &n,
                geom.delta,
                geom.gain,
                &(vj - vi),
                &mut h.shear,
                c_n,
                c_s,
                dt,
            );
            h.touching = true;
            let mut e = law.energy;
            let (mut ti, mut tj) = (geom.arm_a.cross(&-law.force), geom.arm_b.cross(&law.force));
            if S::COUPLED {
                let c = geom.couple * p.kn;
                ti -= c;
                tj += c;
            }
            if self.roll_on {
                let reff = g.r[i] * g.r[j] / (g.r[i] + g.r[j]);
                let (m, s, st) = h.roll.update(
                    &n,
                    &((g.w[j] - g.w[i]) * dt),
                    p.rolling_stiffness(reff),
                    p.rolling_friction * reff * law.normal_spring,
                );
                ti -= m;
                tj += m;
                e.slip += s;
                e.strain += st;
            }
            let point = g.x[i] + geom.arm_a;
            acc.book(0, zones.index(&point), &e, self.sample);
            out[k] = PairOut {
                f: law.force,
                ti,
                tj,
            };
            if let Some(c) = contact.as_deref_mut() {
                c[k] = PairContact {
                    point,
                    overlap: geom.delta,
                };
            }
        }
    }
}
