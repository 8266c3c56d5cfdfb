//! Grain shapes: the contact geometry the engine is generic over.
//!
//! The pair and wall passes ask a [`Shape`] for the geometry of a contact (normal, overlap,
//! lever arms) and hand it to the same contact law and ledger whatever the shape. The neighbour
//! list works on bounding spheres (`Grains::r`). A sphere scene is compiled with [`Spheres`], a
//! zero-sized type, so it carries no other shape's data or code.

use crate::grains::Grains;
use crate::math::V3;
use crate::walls::Wall;
use rayon::iter::IndexedParallelIterator;

/// The step loop's integrate pass as a shape's rotation sees it ([`Shape::rotate_with`]): a
/// parallel pass over fixed chunks of [`RotationPass::chunk`] grains that moves each grain's
/// centre and calls the shape's rule for its rotation.
pub trait RotationPass {
    /// Grains per chunk.
    fn chunk(&self) -> usize;
    /// Run the pass over `g`: `extra` yields each chunk's rotation state, and
    /// `turn(state, k, gi, w, t)` turns grain `gi` (index `k` in its chunk) under the world
    /// torque `t` (N m) over the step, sets its angular velocity `w` (rad/s) to
    /// omega(t + dt/2) and returns its rotational kinetic energy (J) in the leapfrog product
    /// form.
    fn run<X, E, F>(self, g: &mut Grains, extra: E, turn: F)
    where
        X: Send,
        E: IndexedParallelIterator<Item = X>,
        F: Fn(&mut X, usize, usize, &mut V3, V3) -> f64 + Sync;
}

/// Geometry of one contact between body A and body B.
#[derive(Clone, Copy, Debug)]
pub struct Geom {
    /// Unit normal from A to B.
    pub n: V3,
    /// Overlap (> 0): the contact's strain energy is 1/2 k delta^2.
    pub delta: f64,
    /// Normal spring force over k delta: 1 for a contact at one feature; above 1 where several
    /// vertices act through one effective overlap (polyhedra on walls, `poly::vertex_contact`).
    pub gain: f64,
    /// From A's centre to the contact point (unused for a wall).
    pub arm_a: V3,
    /// From B's centre to the contact point.
    pub arm_b: V3,
    /// Torque on B (and minus it on A) over the normal stiffness k that the normal spring
    /// force adds to its moment through the contact point: a contact of several sub-contacts
    /// whose lines of action do not meet in one point (`poly::sphero`). Zero, and not read
    /// (`Shape::COUPLED`), for spheres.
    pub couple: V3,
}

pub trait Shape: Send + Sync + 'static {
    /// Grains carry an orientation and a full inertia tensor (rigid-body rotation); a sphere's
    /// spin needs neither.
    const ORIENTED: bool;
    /// What a grain pair keeps from one step to the next to find its contact faster (a
    /// sphere needs nothing: `()`). It must change no contact, only how fast one is found: the
    /// polyhedra keep an axis, and a separating axis proves a pair apart.
    type PairCache: Copy + Default + Send + Sync;
    /// Contacts carry a couple ([`Geom::couple`]).
    const COUPLED: bool;
    /// The pair pass finds the geometry of a run of pairs before it evaluates their laws
    /// (`system::passes`). A sphere pair's geometry is short (a square root and a division)
    /// and the law waits on it: apart, the geometries of consecutive pairs overlap (coarse-2
    /// 1.10x on one thread, reports/performance.md, ninth sitting). A polyhedron pair's
    /// search or kept-pair sum is long and overlaps within itself, and handing its geometry
    /// through a table cost coarse-4-poly 1-2 %.
    const GEOMETRY_FIRST: bool = false;
    /// What the shape derives from the grains' poses once a step for the step's contacts, so
    /// that a grain in several contacts does not derive it again in each (polyhedra: every
    /// grain's world vertices; spheres: nothing, `()`).
    type Frame: Default + Send + Sync;
    /// Fill `frame` from the poses and sizes in `g` (the step loop calls it at the start of
    /// every step, before any contact of the step).
    #[inline(always)]
    fn frame(&self, _g: &Grains, _frame: &mut Self::Frame) {}
    /// Heap bytes the frame holds.
    fn frame_bytes(_frame: &Self::Frame) -> usize {
        0
    }
    /// Contact of grains i (A) and j (B), or None when they do not touch.
    fn pair(&self, g: &Grains, i: usize, j: usize) -> Option<Geom>;
    /// The pair's cache proves grains i and j apart without a look at their shapes (the
    /// polyhedra's pairs kept apart since their last search, most listed pairs): then
    /// [`Shape::pair_cached`] returns None and leaves the cache as it is, and the pair pass
    /// takes such a pair out of its run before any other pair's contact (a short test a pair,
    /// whose square roots then overlap). False for spheres, whose pass tests the distance.
    #[inline(always)]
    fn kept_apart(
        &self,
        _g: &Grains,
        _frame: &Self::Frame,
        _i: usize,
        _j: usize,
        _cache: &Self::PairCache,
    ) -> bool {
        false
    }
    /// [`Shape::pair`] for a pair of the neighbour list within a step, with its cache and the
    /// step's frame (filled from `g`). It returns exactly what `pair` returns, and None, its
    /// cache untouched, where the spheres of radii `g.r` round the two grains are apart: the
    /// pair pass calls it only for the pairs whose spheres overlap or that touched.
    #[inline(always)]
    fn pair_cached(
        &self,
        g: &Grains,
        _frame: &Self::Frame,
        i: usize,
        j: usize,
        _cache: &mut Self::PairCache,
    ) -> Option<Geom> {
        self.pair(g, i, j)
    }
    /// What of a pair's cache a neighbour-list rebuild carries over to the renumbered pair
    /// (`()` for spheres). A rebuild renumbers the grains, which restarts what a cache kept of
    /// their motion, so only what still holds is carried, and the rebuild holds no second
    /// copy of the caches.
    type Carried: Copy + Default + Send + Sync;
    /// What a rebuild carries of cache `c`, for the same pair with A and B swapped if `flip`.
    fn carry(c: &Self::PairCache, flip: bool) -> Self::Carried;
    /// The cache a rebuild starts the renumbered pair with from what it carried.
    fn restore(c: Self::Carried) -> Self::PairCache;
    /// What a grain keeps from one step to the next of its contact with one wall within its
    /// reach, to find that contact faster (spheres: nothing, `()`). Like
    /// [`Shape::PairCache`] it must change no contact, only how fast one is found (the
    /// polyhedra keep the feature pairs of their contacts with the rod and the piston
    /// bodies). A neighbour-list rebuild starts every wall cache afresh.
    type WallCache: Copy + Default + Send + Sync;
    /// Contact of wall (A) and grain i (B), or None.
    fn wall(&self, g: &Grains, i: usize, wall: &Wall) -> Option<Geom>;
    /// [`Shape::wall`] within a step, with the step's frame (filled from `g`) and the
    /// grain's cache for this wall. It returns exactly what `wall` returns.
    #[inline(always)]
    fn wall_framed(
        &self,
        g: &Grains,
        _frame: &Self::Frame,
        i: usize,
        wall: &Wall,
        _cache: &mut Self::WallCache,
    ) -> Option<Geom> {
        self.wall(g, i, wall)
    }
    /// Radius of the sphere with grain i's current volume.
    fn volume_radius(&self, g: &Grains, i: usize) -> f64 {
        g.r[i]
    }
    /// Volume of grain i's contact body over its volume (1 for spheres; polyhedra touch as a
    /// rounded core inside the hull, whose volume is the grain's).
    fn contact_volume_ratio(&self, _g: &Grains, _i: usize) -> f64 {
        1.0
    }
    /// Overlap of grains i and j at which the contact model no longer holds (a run that gets
    /// there has blown up): the smaller radius for spheres.
    fn overlap_limit(&self, g: &Grains, i: usize, j: usize) -> f64 {
        self.volume_radius(g, i).min(self.volume_radius(g, j))
    }
    /// System radius scale at which grains inserted at `s` times their equivalent radius
    /// have bounding spheres no larger than that.
    fn insertion_scale(&self, s: f64) -> f64 {
        s
    }
    /// Bounding radius over equivalent radius of new grain k.
    fn bound_ratio(&self, _k: usize) -> f64 {
        1.0
    }
    /// Turn the sphere `Grains::push` just made for new grain k into a grain of this shape.
    fn dress(&self, _g: &mut Grains, _k: usize, _density: f64) {}
    /// One leapfrog step of every grain's rotation, inside `pass` (which moves the centres):
    /// the shape takes its rotation state out of `g` for the pass, hands `pass` the rule that
    /// turns one grain, and puts the state back.
    fn rotate_with<P: RotationPass>(&self, g: &mut Grains, dt: f64, pass: P);
}

/// Spherical grains: the contact point is the middle of the overlap along the line of centres.
#[derive(Clone, Copy, Debug, Default)]
pub struct Spheres;

impl Shape for Spheres {
    const ORIENTED: bool = false;
    type PairCache = ();
    const COUPLED: bool = false;
    const GEOMETRY_FIRST: bool = true;
    type Frame = ();
    type Carried = ();
    type WallCache = ();

    fn carry(_: &(), _: bool) {}

    fn restore(_: ()) {}

    #[inline(always)]
    fn pair(&self, g: &Grains, i: usize, j: usize) -> Option<Geom> {
        let d = g.x[j] - g.x[i];
        let reach = g.r[i] + g.r[j];
        let d2 = d.norm_squared();
        if d2 >= reach * reach {
            return None;
        }
        let dist = d2.sqrt();
        let n = d / dist;
        let delta = reach - dist;
        Some(Geom {
            n,
            delta,
            gain: 1.0,
            arm_a: n * (g.r[i] - 0.5 * delta),
            arm_b: n * -(g.r[j] - 0.5 * delta),
            couple: V3::zeros(),
        })
    }

    #[inline(always)]
    fn wall(&self, g: &Grains, i: usize, wall: &Wall) -> Option<Geom> {
        let (d, n) = wall.surface(&g.x[i]);
        let delta = g.r[i] - d;
        if delta <= 0.0 {
            return None;
        }
        Some(Geom {
            n,
            delta,
            gain: 1.0,
            arm_a: V3::zeros(),
            arm_b: n * -(g.r[i] - 0.5 * delta),
            couple: V3::zeros(),
        })
    }

    /// A sphere's spin: omega(t + dt/2) = omega(t - dt/2) + t dt / I, kinetic energy
    /// 1/2 I omega- . omega+.
    #[inline]
    fn rotate_with<P: RotationPass>(&self, g: &mut Grains, dt: f64, pass: P) {
        let inv_i = std::mem::take(&mut g.inv_i);
        let chunks = rayon::iter::repeat_n((), g.len().div_ceil(pass.chunk()));
        pass.run(g, chunks, |_, _, gi, w, t| {
            let w_new = *w + t * (inv_i[gi] * dt);
            let rot = 0.5 * w.dot(&w_new) / inv_i[gi];
            *w = w_new;
            rot
        });
        g.inv_i = inv_i;
    }
}
