//! Irregular convex polyhedral grains (the reference's "rigid blocks").
//!
//! Each grain is one of a library of templates ([`template`]) scaled to its equivalent-volume
//! radius and turned by its own orientation; it rotates as a rigid body with its principal
//! inertia ([`rigid`]). The neighbour list runs on bounding spheres (`Grains::r` is the
//! bounding radius).
//!
//! Contacts: a grain touches as a sphero-polyhedron, its hull's core (scaled by
//! `Template::core`) rounded by `Template::rounding` of its radius
//! (`grains.polyhedron.rounding`), which lies inside the hull and keeps its nearest face.
//! Grain pairs, the rod, the piston spheres and cubes go through [`sphero`]: every vertex-face and edge-edge pair of features closer than the two
//! roundings is a sub-contact, and all of them act through one smooth effective overlap, so
//! that the contact energy is a smooth function of the poses and the forces are its exact
//! gradient. A contact at the deepest feature alone (EPA's penetration depth) has a V-shaped
//! rocking potential where two faces meet, and the leapfrog pumps energy into it (measured
//! with EPA: a cube rocking on a cube spun up from 32 to 34,000 rad/s in 10 ms).
//! A pair that does not touch is proved apart by a separating axis, cached from step to step;
//! GJK (parry3d-f64) gives the first axis and a contact normal to cull features with.
//!
//! Plates and the housing: every core vertex within the rounding of the wall acts through
//! the same vertex norm ([`vertex_contact`]); that is exact for them, since the distance to
//! a plane, and beyond a cylinder from inside, are convex functions of position and so are
//! extreme at a vertex.

mod lanes;
pub mod rigid;
pub mod sphero;
pub mod template;

use crate::grains::Grains;
use crate::math::Quat;
use crate::math::V3;
use crate::shape::{Geom, RotationPass, Shape};
use crate::walls::{Wall, WallShape};
use arrayvec::ArrayVec;
use lanes::{Real, P3};
#[cfg(target_arch = "x86_64")]
use lanes::{F4, LANES};
use nalgebra::Unit;
use parry3d_f64::math::Isometry;
use parry3d_f64::query::gjk::{self, CSOPoint, GJKResult, VoronoiSimplex};
use rayon::prelude::*;
use sphero::Posed;
use template::{Scaled, Template, Topology};

/// The polyhedron shape: the template library every grain refers to.
pub struct Polyhedra {
    pub templates: Vec<Template>,
    /// Largest template bounding ratio (bounding radius over equivalent radius).
    pub max_bound: f64,
    seed: u64,
    /// The features of a piston cube (corners at +-1), of a point and of a segment.
    cube: Template,
    point: Topology,
    segment: Topology,
}

impl Polyhedra {
    pub fn new(templates: Vec<Template>, seed: u64) -> Self {
        let max_bound = templates.iter().map(|t| t.bound).fold(1.0, f64::max);
        let corners: Vec<V3> = (0..8)
            .map(|k| {
                let s = |bit: usize| if k >> bit & 1 == 1 { 1.0 } else { -1.0 };
                V3::new(s(0), s(1), s(2))
            })
            .collect();
        Polyhedra {
            templates,
            max_bound,
            seed,
            cube: Template::from_convex(&corners, 0.0).expect("a cube is a convex hull"),
            point: Topology::point(),
            segment: Topology::segment(),
        }
    }

    /// Contact core of grain i as a support map, and its rounding radius.
    #[inline]
    fn core<'a>(&'a self, g: &Grains, i: usize) -> (Scaled<'a>, f64) {
        let t = &self.templates[g.tmpl[i] as usize];
        let r_eq = g.r[i] / t.bound;
        (
            Scaled {
                t,
                s: r_eq * t.core,
            },
            r_eq * t.rounding,
        )
    }

    /// Template of new grain k and its orientation: a hash of the seed and k, so that the
    /// choice does not touch the sample generator's stream.
    fn pick(&self, k: usize) -> (u16, Quat) {
        let mut rng =
            crate::math::Rng::new(self.seed ^ (k as u64).wrapping_mul(0xA24B_AED4_963E_E407));
        let t = (rng.next_u64() % self.templates.len() as u64) as u16;
        // uniform random rotation (Shoemake 1992)
        let (u1, u2, u3) = (rng.uniform(), rng.uniform(), rng.uniform());
        let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
        let tau = 2.0 * std::f64::consts::PI;
        let q = nalgebra::Quaternion::new(
            a * (tau * u2).sin(),
            a * (tau * u2).cos(),
            b * (tau * u3).sin(),
            b * (tau * u3).cos(),
        );
        (t, Quat::from_quaternion(q))
    }

    /// Contact of grains i and j with the pair's cached axis, their world vertices from
    /// `world` (the step's table, or computed for a query outside a step). The cached axis
    /// is tried first (a separating axis proves the pair apart: two support points), then
    /// the line of centres; a touching pair's features are culled along the cached contact
    /// normal, or GJK's axis for a new contact. The cache changes no contact, only how fast
    /// it is found.
    ///
    /// A contact keeps its feature pairs within the two roundings plus a skin
    /// ([`sphero::Candidates`]); while the bound on how far the two grains' points have moved
    /// relative to each other since ([`Kept::holds`]) is less than the skin, the contact is
    /// summed from them alone, bit for bit the search's, and a pair proved apart by a
    /// separating axis stays apart while the bound is less than its margin. The feature
    /// pairs are recorded only where the radii did not change since the pair's last search
    /// (a growing sample would search again at every step), and only within a step
    /// (`motion`: the step's table; None outside one).
    #[inline(always)]
    fn pair_with<'w>(
        &self,
        g: &Grains,
        i: usize,
        j: usize,
        cache: &mut PairCache,
        world: impl Fn(usize) -> Vertices<'w>,
        motion: Option<&WorldTable>,
    ) -> Option<Geom> {
        let d = g.x[j] - g.x[i];
        let reach = g.r[i] + g.r[j];
        if d.norm_squared() >= reach * reach {
            return None;
        }
        let radii = [g.r[i], g.r[j]];
        let kept = motion.and_then(|m| cache.holds(g, m, i, j, &d, reach));
        if kept.is_some() && cache.kept.features.is_empty() {
            // most listed pairs: kept apart, and no template read for them
            return None;
        }
        let ((ci, ri), (cj, rj)) = (self.core(g, i), self.core(g, j));
        let round = ri + rj;
        let posed = |k: usize, topo, v, round| Posed {
            topo,
            v,
            q: &g.q[k],
            round,
        };
        if let Some(moved) = kept {
            let (wi, wj) = (world(i), world(j));
            let (a, b) = (
                posed(i, &ci.t.topo, wi.as_slice(), ri),
                posed(j, &cj.t.topo, wj.as_slice(), rj),
            );
            let kept = &cache.kept;
            let c = sphero::contact_of(&a, &b, &g.x[i], &g.x[j], &kept.features, moved, kept.skin);
            if let Some(c) = &c {
                cache.axis = c.n;
            }
            return c;
        }
        cache.kept.forget();
        let settled = cache.radii == radii;
        cache.radii = radii;
        let (pi, pj) = (iso(&g.x[i], &g.q[i]), iso(&g.x[j], &g.q[j]));
        // a separating axis n proves the pair apart by its margin: the pair is kept apart
        // until a grain has moved a point by that much
        let proves_apart = |cache: &mut PairCache, n: V3| {
            let gap = gap(&pi, &ci, &pj, &cj, &n);
            if gap < round {
                return false;
            }
            cache.axis = n;
            if let Some(m) = motion {
                cache
                    .kept
                    .keep(m, m.turns(i, j), &d, gap - round, gap - round);
            }
            true
        };
        let cached = cache.axis;
        if cached != V3::zeros() && proves_apart(cache, cached) {
            return None;
        }
        let centres = d / d.norm();
        if proves_apart(cache, centres) {
            return None;
        }
        if cached == V3::zeros() {
            cache.axis = gjk_axis(&pi, &ci, &pj, &cj, centres);
            if proves_apart(cache, cache.axis) {
                return None;
            }
        }
        let axis = &cache.axis;
        let (wi, wj) = (world(i), world(j));
        let (a, b) = (
            posed(i, &ci.t.topo, wi.as_slice(), ri),
            posed(j, &cj.t.topo, wj.as_slice(), rj),
        );
        let found = if let (true, Some(m)) = (settled, motion) {
            let (turn, xi, xj) = (m.turns(i, j), &g.x[i], &g.x[j]);
            cache.kept.search(m, turn, &d, &a, &b, axis, xi, xj)
        } else {
            sphero::contact(&a, &b, axis, &g.x[i], &g.x[j])
        };
        let axis = &mut cache.axis;
        match found {
            Some(c) => {
                *axis = c.n;
                Some(c)
            }
            None => {
                // close but apart: an axis that proves it next time
                *axis = gjk_axis(&pi, &ci, &pj, &cj, centres);
                None
            }
        }
    }

    /// Contact of wall and grain i, the grain's world vertices from `world`; within a step
    /// with the grain's cache for the wall and the step's table (`kept`), which the rod and
    /// the piston bodies use ([`WallCache`]).
    #[inline(always)]
    fn wall_with<'w>(
        &self,
        g: &Grains,
        i: usize,
        wall: &Wall,
        world: impl FnOnce() -> Vertices<'w>,
        kept: Option<(&mut WallCache, &WorldTable)>,
    ) -> Option<Geom> {
        let x = &g.x[i];
        let (d, hint) = wall.surface(x);
        if d >= g.r[i] {
            return None;
        }
        let (core, round) = self.core(g, i);
        let world = world();
        let grain = Posed {
            topo: &core.t.topo,
            v: world.as_slice(),
            q: &g.q[i],
            round,
        };
        let at = V3::new(0.0, 0.0, wall.z);
        let one = Quat::identity();
        // the wall is body A, posed by its world vertices; `rel` is the grain's centre
        // relative to it, as far as the contact depends on it
        let obstacle = |topo: &Topology, v: &[V3], r: f64, centre: V3, rel: V3| {
            let a = Posed {
                topo,
                v,
                q: &one,
                round: r,
            };
            match kept {
                Some((cache, m)) => cache.contact(m, g, i, &rel, &a, &grain, &hint, &centre),
                None => sphero::contact(&a, &grain, &hint, &centre, x),
            }
        };
        match &wall.shape {
            WallShape::Housing(h) => {
                // a vertex within (R - rounding)(1 - 1e-9) of the axis is clear of the
                // housing: its distance R - rho less the rounding is then at least 1e-9 of
                // R - rounding (a rounding or two of 1e-16 from exact), so its square root
                // and normal are not needed
                let clear = ((h.radius - round) * (1.0 - 1e-9)).max(0.0);
                vertex_contact(world.as_slice(), x, |p| {
                    (p.x * p.x + p.y * p.y >= clear * clear).then(|| {
                        let (d, n) = wall.surface(p);
                        (d - round, n)
                    })
                })
            }
            WallShape::Plate(_) => vertex_contact(world.as_slice(), x, |p| {
                let (d, n) = wall.surface(p);
                Some((d - round, n))
            }),
            WallShape::Rod(r) => {
                // the axis over the grain's reach
                let h = 2.0 * g.r[i];
                let axis = [V3::new(0.0, 0.0, x.z - h), V3::new(0.0, 0.0, x.z + h)];
                // a line for the grain: only its centre's place across the axis counts
                let across = V3::new(x.x, x.y, 0.0);
                obstacle(
                    &self.segment,
                    &axis,
                    r.radius,
                    V3::new(0.0, 0.0, x.z),
                    across,
                )
            }
            WallShape::Sphere(s) => {
                let centre = at + V3::new(0.0, 0.0, s.offset);
                obstacle(&self.point, &[centre], s.radius, centre, x - centre)
            }
            WallShape::Cube(b) => {
                let centre = at + V3::new(0.0, 0.0, b.offset);
                let mut corners = [V3::zeros(); 8];
                for (c, v) in corners.iter_mut().zip(&self.cube.vertices) {
                    *c = centre + v * b.half;
                }
                obstacle(&self.cube.topo, &corners, 0.0, centre, x - centre)
            }
        }
    }
}

/// Skin of a contact's kept feature pairs, over the two roundings. Only how often a contact
/// is searched again depends on it, never the contact. 0.01 against 0.02: 1.04-1.12x on
/// coarse-4-poly (four sittings, 17 of 20 alternations faster), 0.955x on the small ci-poly
/// damper (reports/performance.md): the sum over fewer kept pairs outweighs the more frequent
/// searches where grains move little in a step; 0.005 and 0.05 were no faster.
const FEATURE_SKIN: f64 = 0.01;

/// What a grain pair keeps from one step to the next to find its contact faster. It changes
/// no contact, only how fast one is found.
///
/// Laid out in this order (`repr(C)`) so that what every listed pair reads at every step
/// (the radii, the kept centres, turns, skin, hold and epoch, and the count of kept feature
/// pairs: 84 B) comes first, and the feature pairs and the axis, which only a touching pair or
/// a search reads, after it: the compiler's own order put the `Option` tag 265 B from the
/// radii, a third cache line per pair and a third of the pair entry's time in its load (perf
/// annotate, reports/performance.md).
#[derive(Clone, Copy, Debug)]
#[repr(C)]
pub struct PairCache {
    /// The radii at the last search.
    radii: [f64; 2],
    /// The feature pairs of the last search, if it recorded them ([`Kept::NONE`] if not).
    kept: Kept,
    /// The last separating axis or contact normal, A to B.
    axis: V3,
}

impl Default for PairCache {
    fn default() -> Self {
        PairCache {
            radii: [0.0; 2],
            kept: Kept::NONE,
            axis: V3::zeros(),
        }
    }
}

impl PairCache {
    /// The motion since the last search where what it kept still holds for grains i and j
    /// (centres `d` = x_j - x_i apart, bounding spheres `reach`): the same radii and
    /// [`Kept::holds`].
    #[inline(always)]
    fn holds(
        &self,
        g: &Grains,
        m: &WorldTable,
        i: usize,
        j: usize,
        d: &V3,
        reach: f64,
    ) -> Option<f64> {
        if self.radii != [g.r[i], g.r[j]] {
            return None;
        }
        self.kept.holds(m, m.turns(i, j), d, reach)
    }
}

/// What a neighbour-list rebuild carries of a [`PairCache`] ([`Shape::carry`]): 40 B, where
/// the whole cache is 256 B.
#[derive(Clone, Copy, Debug, Default)]
pub struct Carried {
    radii: [f64; 2],
    axis: V3,
}

/// A pair's feature pairs within a skin (none: the pair is apart by more than the skin), and
/// the line between the two grains' centres and their turn travels when they were found
/// ([`WorldTable`]).
#[derive(Clone, Copy, Debug)]
#[repr(C)]
struct Kept {
    /// x_j - x_i when they were found (m).
    centres: V3,
    /// The two grains' turn travels when they were found (m).
    turn: [f64; 2],
    /// m: the skin the features were found with (their margins are 255ths of it).
    skin: f64,
    /// m: the features hold while the grains' points have moved by less than this: the skin,
    /// or the part of it below the margins of the pairs that did not fit
    /// ([`sphero::Candidates::hold`]). Stored, where it could be derived from the skin and
    /// the features, because every listed pair tests it at every step: derived there, it cost
    /// coarse-4-poly 0.5 % more instructions and 2.7 % more mispredictions a step (counted).
    hold: f64,
    /// The table's epoch they were found in; `u64::MAX`, which no table reaches: nothing kept.
    epoch: u64,
    features: sphero::Candidates,
}

impl Kept {
    /// Nothing kept: holds in no epoch.
    const NONE: Kept = Kept {
        centres: V3::new(0.0, 0.0, 0.0),
        turn: [0.0; 2],
        skin: 0.0,
        hold: 0.0,
        epoch: u64::MAX,
        features: sphero::Candidates::NONE,
    };

    /// Keep what is in `features`, found with the skin `skin` (m; none: the pair is apart by
    /// more than it), while the bodies' points move by less than `hold` (m, at most the skin)
    /// relative to each other from here, the bodies' turn travels `turn` now
    /// ([`WorldTable::turns`]; a wall does not turn). In place: a copy of the features would
    /// move their 148 B a search.
    fn keep(&mut self, m: &WorldTable, turn: [f64; 2], centres: &V3, skin: f64, hold: f64) {
        self.centres = *centres;
        self.turn = turn;
        self.epoch = m.epoch;
        self.skin = skin;
        self.hold = hold;
    }

    /// The contact of `a` and `b` by a search along `n` (their centres `xa` and `xb`), which
    /// records the feature pairs within the two roundings plus [`FEATURE_SKIN`] of them and
    /// keeps them ([`Kept::keep`], with the relative position `centres` and the turn travels
    /// `turn` now) for as long as they hold every pair within the roundings: the skin if they
    /// all fitted, less if some did not ([`sphero::Candidates::hold`]); or keeps nothing,
    /// where pairs within the roundings (or 1/255 of the skin beyond) did not fit. One search for the grain pairs and
    /// for the rod and the piston bodies ([`WallCache`]). The search appends to the features,
    /// so its callers [`Kept::forget`] them first.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn search(
        &mut self,
        m: &WorldTable,
        turn: [f64; 2],
        centres: &V3,
        a: &Posed,
        b: &Posed,
        n: &V3,
        xa: &V3,
        xb: &V3,
    ) -> Option<Geom> {
        let round = a.round + b.round;
        let reach = (1.0 + FEATURE_SKIN) * round;
        let c = sphero::contact_recorded(a, b, n, xa, xb, reach, Some(&mut self.features));
        let skin = FEATURE_SKIN * round;
        let hold = self.features.hold(skin);
        if hold > 0.0 {
            self.keep(m, turn, centres, skin, hold);
        } else {
            self.forget();
        }
        c
    }

    /// Keep nothing (what [`Kept::NONE`] holds, without writing its empty feature slots).
    fn forget(&mut self) {
        self.epoch = u64::MAX;
        self.features.clear();
    }

    /// How far (m) the points of grain j may have moved relative to grain i since, if less
    /// than what is kept holds for (`hold`; None if not), `centres` being x_j - x_i now,
    /// `reach` at least its length then and now (the sum of the bounding radii) and `turn` the
    /// grains' turn travels now ([`WorldTable::turns`]). A point of B at arm b (|b| <= r_j)
    /// moves relative to one of A at arm a by
    /// (dx_j - dx_i) + (R_j' - R_j) b - (R_i' - R_i) a, so by at most
    /// |(x_j - x_i)' - (x_j - x_i)| + turn_i + turn_j, the turns being the grains' turn travels
    /// since ([`WorldTable`]); feature distances changed by less. The grains' own paths,
    /// which the bound summed before, count the sample's flow past the pair twice: the
    /// pairs of coarse-4-poly were searched 70 times a step, where they were 80
    /// (reports/performance.md).
    #[inline(always)]
    fn holds(&self, m: &WorldTable, turn: [f64; 2], centres: &V3, reach: f64) -> Option<f64> {
        // x_j - x_i is one rounding from exact (|x_j - x_i| < reach), both times
        let shift = (centres - self.centres).norm() + 4.0 * f64::EPSILON * reach;
        let moved = shift + (turn[0] - self.turn[0]) + (turn[1] - self.turn[1]);
        // less a relative 1e-12 for the round-off of the turns, the distances and the gaps
        // the pair was kept by (1e-16 relative)
        (self.epoch == m.epoch && moved < self.hold * (1.0 - 1e-12)).then_some(moved)
    }
}

/// What a grain keeps of its contact with the rod or a piston body from one step to the next
/// ([`Shape::WallCache`]): the feature pairs of the last search within the two roundings
/// plus a skin, kept as a grain pair keeps them ([`Kept`]; none: apart by more than the
/// skin), and the grain's radius at that search. The contact is summed from them alone, bit
/// for bit the search's, while the grain's points have moved by less than the skin relative
/// to the obstacle's: the obstacles do not turn, and the rod is a line for the grain (its
/// segment follows the grain's height, two bounding radii each way), so they have moved by at
/// most the shift of the grain's centre relative to the obstacle (across the axis, for the
/// rod) plus the grain's turn travel ([`WorldTable`]). On coarse-4-poly 195 grains a step are
/// within reach of the rod or the sphere, 72 of them touching, and each was searched at
/// every step (reports/performance.md, tenth sitting).
#[derive(Clone, Copy, Debug)]
#[repr(C)]
pub struct WallCache {
    /// The grain's bounding radius at the last search.
    radius: f64,
    kept: Kept,
}

impl Default for WallCache {
    fn default() -> Self {
        WallCache {
            radius: 0.0,
            kept: Kept::NONE,
        }
    }
}

impl WallCache {
    /// The contact of obstacle `a` (centre `xa`) and grain i (`b`), with `rel` the grain's
    /// centre relative to the obstacle as far as the contact depends on it and `n` a trial
    /// normal for a search. The feature pairs are recorded only where the radius did not
    /// change since the last search (a growing sample would search again at every step).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn contact(
        &mut self,
        m: &WorldTable,
        g: &Grains,
        i: usize,
        rel: &V3,
        a: &Posed,
        b: &Posed,
        n: &V3,
        xa: &V3,
    ) -> Option<Geom> {
        let xb = &g.x[i];
        // the obstacle does not turn
        let turn = [m.turn[i], 0.0];
        let settled = self.radius == g.r[i];
        if settled {
            // |rel| now and then bound the round-off of rel, both times
            let reach = rel.norm() + self.kept.centres.norm();
            if let Some(moved) = self.kept.holds(m, turn, rel, reach) {
                let kept = &self.kept;
                if kept.features.is_empty() {
                    return None;
                }
                return sphero::contact_of(a, b, xa, xb, &kept.features, moved, kept.skin);
            }
        }
        self.kept.forget();
        self.radius = g.r[i];
        if !settled {
            return sphero::contact(a, b, n, xa, xb);
        }
        self.kept.search(m, turn, rel, a, b, n, xa, xb)
    }
}

/// A grain's world vertices for one contact: a slice of the step's table, or computed for a
/// query outside a step. The computed ones stay on the stack (1.5 kB at most) for the one
/// contact: boxing them would allocate at every query.
#[allow(clippy::large_enum_variant)]
enum Vertices<'a> {
    Table(&'a [V3]),
    Own(WorldVertices),
}

impl Vertices<'_> {
    #[inline(always)]
    fn as_slice(&self) -> &[V3] {
        match self {
            Vertices::Table(v) => v,
            Vertices::Own(w) => w.as_slice(),
        }
    }
}

#[inline]
fn iso(x: &V3, q: &Quat) -> Isometry<f64> {
    Isometry::from_parts((*x).into(), *q)
}

/// Most hull vertices (the template generator's limit).
pub const MAX_VERTICES: usize = 64;

/// World position of core vertex `v` (body frame, unit template) of a core scaled by `s`
/// at centre `x` and orientation `q`: x + q (s v), nalgebra's
/// `x + q.transform_vector(&(v * s))` bit for bit (`world_point`).
#[inline(always)]
fn world_vertex(v: &V3, s: f64, x: &V3, q: &Quat) -> V3 {
    let (u, w) = quaternion_parts(q);
    world_point(&v.into(), s, &x.into(), &u, w).into()
}

/// x + q (s v) for a vertex or four lanes of vertices, `u` and `w` the vector and scalar
/// parts of q: the one formula for the step's table (four at a time where the CPU has AVX)
/// and for a query outside a step, so both give the same bits.
#[inline(always)]
fn world_point<T: Real>(v: &P3<T>, s: T, x: &P3<T>, u: &P3<T>, w: T) -> P3<T> {
    *x + (*v * s).turned(u, w)
}

/// The vector and the scalar part of a unit quaternion.
#[inline(always)]
fn quaternion_parts(q: &Quat) -> (P3<f64>, f64) {
    let c = &q.quaternion().coords;
    (P3::from(&V3::new(c[0], c[1], c[2])), c[3])
}

/// Grain vertices `out` in the world frame from the template's `body` ([`world_vertex`]
/// each), four at a time in AVX lanes where the CPU has them.
#[inline]
fn fill_world(out: &mut [V3], body: &[V3], s: f64, x: &V3, q: &Quat) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX, the one feature the function is built for.
        return unsafe { fill_world_avx(out, body, s, x, q) };
    }
    fill_world_one_by_one(out, body, s, x, q);
}

/// [`fill_world`] one vertex at a time: a CPU without AVX, or a body of fewer than four.
#[inline]
fn fill_world_one_by_one(out: &mut [V3], body: &[V3], s: f64, x: &V3, q: &Quat) {
    for (o, v) in out.iter_mut().zip(body) {
        *o = world_vertex(v, s, x, q);
    }
}

/// [`fill_world`] built for AVX: fours of vertices in the lanes, the last four ending at the
/// last vertex (overlapping the four before where the count is not a multiple of four: the
/// same formula writes the same bits again), so each grain runs one loop; a body of fewer
/// than four vertices one at a time.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn fill_world_avx(out: &mut [V3], body: &[V3], s: f64, x: &V3, q: &Quat) {
    let n = body.len().min(out.len());
    if n < LANES {
        return fill_world_one_by_one(out, body, s, x, q);
    }
    let (u, w) = quaternion_parts(q);
    let (u4, w4, s4, x4) = (
        P3::splat(&V3::from(u)),
        F4::splat(w),
        F4::splat(s),
        P3::splat(x),
    );
    let mut k = 0;
    while k < n {
        let at = k.min(n - LANES);
        if let (Some(v), Some(o)) = (
            body[at..].first_chunk::<LANES>(),
            out[at..].first_chunk_mut::<LANES>(),
        ) {
            world_point(&P3::load(v), s4, &x4, &u4, w4).store_to(o);
        }
        k += LANES;
    }
}

/// World positions of a hull's vertices, on the stack (a query outside a step).
struct WorldVertices(ArrayVec<V3, MAX_VERTICES>);

impl WorldVertices {
    #[inline]
    fn of(h: &Scaled, x: &V3, q: &Quat) -> Self {
        WorldVertices(
            h.t.vertices
                .iter()
                .map(|v| world_vertex(v, h.s, x, q))
                .collect(),
        )
    }

    fn as_slice(&self) -> &[V3] {
        &self.0
    }
}

/// Grains per piece of the table's parallel fill. Each vertex is one formula of its own
/// grain's pose and nothing is summed across grains, so the piece changes no bit: 64 lets
/// two threads share coarse-4-poly's 1,231 grains evenly (20 pieces), where 256 made five,
/// three for one thread and two for the other (reports/performance.md, sixth sitting).
const TABLE_CHUNK: usize = 64;

/// Every grain's core vertices in the world frame, filled once a step ([`Shape::frame`]).
/// A grain sits in about six listed pairs and near a wall or two, and each of them
/// transformed its vertices again and copied them by value: 13.5 % of a polyhedron run
/// (`memmove` and `ArrayVec::from_iter`, reports/performance.md).
///
/// And each grain's turn travel, what its kept pairs check their turning against (their
/// shift they take from the centres, [`Kept::holds`]): the sum over the steps of
/// 2 sin(dphi / 2) r (m), which bounds how far the turn can have moved any point of the grain
/// (at most the bounding radius r from its centre) since any earlier step (a turn by dphi
/// moves a point at arm b by 2 sin(dphi / 2) |b|, sin(dphi / 2) the vector part of
/// q q_last^-1). One quaternion product a grain and step, where a bound of each pair's own
/// took two a pair.
#[derive(Default)]
pub struct WorldTable {
    /// Grain i's vertices are `v[start[i]..start[i + 1]]`.
    start: Vec<u32>,
    v: Vec<V3>,
    /// `start` at every TABLE_CHUNK-th grain: the pieces of the parallel fill.
    bounds: Vec<u32>,
    turn: Vec<f64>,
    last_q: Vec<Quat>,
    /// The grain ids in the order the turns are kept in.
    ids: Vec<u32>,
    /// Counts the restarts of the turns (a new grain order or count): pairs kept in
    /// another epoch do not hold.
    epoch: u64,
}

impl WorldTable {
    /// Add the step's turn to every grain's turn travel; restart it where the grains were
    /// reordered (a neighbour-list rebuild) or their number changed, and lay the vertex
    /// table out again for the new order (`vertices(t)`: template t's vertex count), which
    /// only then changes.
    fn advance(&mut self, g: &Grains, vertices: impl Fn(u16) -> usize) {
        if self.ids != g.id {
            self.ids.clone_from(&g.id);
            self.turn.clear();
            self.turn.resize(g.len(), 0.0);
            self.last_q.clone_from(&g.q);
            self.epoch += 1;
            self.lay_out(g, vertices);
            return;
        }
        self.turn
            .par_iter_mut()
            .zip(self.last_q.par_iter_mut())
            .enumerate()
            .with_min_len(TABLE_CHUNK)
            .for_each(|(i, (t, q))| {
                let turn = g.q[i].quaternion() * q.quaternion().conjugate();
                *t += 2.0 * turn.imag().norm() * g.r[i];
                *q = g.q[i];
            });
    }

    /// Each grain's slice of the vertex table, in grain order, and the pieces of its fill.
    fn lay_out(&mut self, g: &Grains, vertices: impl Fn(u16) -> usize) {
        let n = g.len();
        self.start.clear();
        self.start.push(0);
        let mut total = 0u32;
        for &k in &g.tmpl {
            total += vertices(k) as u32;
            self.start.push(total);
        }
        self.bounds.clear();
        let start = &self.start;
        self.bounds
            .extend((0..=n.div_ceil(TABLE_CHUNK)).map(|c| start[(c * TABLE_CHUNK).min(n)]));
        self.v.resize(total as usize, V3::zeros());
    }

    /// The turn travels of grains i and j (m).
    #[inline(always)]
    fn turns(&self, i: usize, j: usize) -> [f64; 2] {
        [self.turn[i], self.turn[j]]
    }

    #[inline(always)]
    fn of(&self, i: usize) -> &[V3] {
        &self.v[self.start[i] as usize..self.start[i + 1] as usize]
    }
}

/// Gap between cores `a` at `pa` and `b` at `pb` along n (A to B): B's lowest support point
/// above A's highest. A gap of at least the two roundings proves them apart.
#[inline]
fn gap(pa: &Isometry<f64>, a: &Scaled, pb: &Isometry<f64>, b: &Scaled, n: &V3) -> f64 {
    let top = a.s * a.t.extent(&pa.inverse_transform_vector(n));
    let bottom = -b.s * b.t.extent(&pb.inverse_transform_vector(&-n));
    (pb.translation.vector - pa.translation.vector).dot(n) + bottom - top
}

/// A good unit axis (A to B) for cores `a` and `b`: GJK's direction of their nearest points,
/// or its separating direction, with the sign that separates more; `fallback` when the cores
/// intersect.
fn gjk_axis(pa: &Isometry<f64>, a: &Scaled, pb: &Isometry<f64>, b: &Scaled, fallback: V3) -> V3 {
    let n = gjk_direction(pa, a, pb, b, fallback).normalize();
    if gap(pa, a, pb, b, &n) >= gap(pa, a, pb, b, &-n) {
        n
    } else {
        -n
    }
}

/// GJK's direction between cores `a` and `b` (any sign, any length), `fallback` if they meet.
fn gjk_direction(
    pa: &Isometry<f64>,
    a: &Scaled,
    pb: &Isometry<f64>,
    b: &Scaled,
    fallback: V3,
) -> V3 {
    let pab = pa.inv_mul(pb);
    let dir = Unit::try_new(pab.translation.vector, 1e-300).unwrap_or(V3::x_axis());
    let mut simplex = VoronoiSimplex::new();
    simplex.reset(CSOPoint::from_shapes(&pab, a, b, &dir));
    match gjk::closest_points(&pab, a, b, f64::MAX, true, &mut simplex) {
        GJKResult::ClosestPoints(_, _, n) => pa * n.into_inner(),
        GJKResult::NoIntersection(d) | GJKResult::Proximity(d) => pa * d.into_inner(),
        GJKResult::Intersection => fallback,
    }
}

impl Shape for Polyhedra {
    const ORIENTED: bool = true;
    type PairCache = PairCache;
    const COUPLED: bool = true;
    type Frame = WorldTable;
    type WallCache = WallCache;

    /// The world vertices of every grain, in parallel over fixed pieces of grains (the same
    /// bits whatever the thread count: each vertex is one formula of its own grain's pose).
    fn frame(&self, g: &Grains, t: &mut WorldTable) {
        t.advance(g, |k| self.templates[k as usize].vertices.len());
        let n = g.len();
        let start = &t.start;
        crate::system::pieces::pieces_mut(&mut t.v, &t.bounds)
            .enumerate()
            .for_each(|(c, piece)| {
                let first = c * TABLE_CHUNK;
                for i in first..(first + TABLE_CHUNK).min(n) {
                    let core = self.core(g, i).0;
                    let at = (start[i] - start[first]) as usize;
                    let out = &mut piece[at..at + core.t.vertices.len()];
                    fill_world(out, &core.t.vertices, core.s, &g.x[i], &g.q[i]);
                }
            });
    }

    fn frame_bytes(t: &WorldTable) -> usize {
        crate::buffers::heap_bytes(&t.start)
            + crate::buffers::heap_bytes(&t.v)
            + crate::buffers::heap_bytes(&t.bounds)
            + crate::buffers::heap_bytes(&t.turn)
            + crate::buffers::heap_bytes(&t.last_q)
            + crate::buffers::heap_bytes(&t.ids)
    }

    fn pair(&self, g: &Grains, i: usize, j: usize) -> Option<Geom> {
        let fresh = |k: usize| {
            let core = self.core(g, k).0;
            Vertices::Own(WorldVertices::of(&core, &g.x[k], &g.q[k]))
        };
        self.pair_with(g, i, j, &mut PairCache::default(), fresh, None)
    }

    type Carried = Carried;

    /// The radii and the axis (swapped and turned round with A and B); the kept features go,
    /// since the renumbering restarts the grains' turn travels ([`WorldTable`]).
    fn carry(c: &PairCache, flip: bool) -> Carried {
        let [ri, rj] = c.radii;
        match flip {
            false => Carried {
                radii: [ri, rj],
                axis: c.axis,
            },
            true => Carried {
                radii: [rj, ri],
                axis: -c.axis,
            },
        }
    }

    fn restore(c: Carried) -> PairCache {
        PairCache {
            radii: c.radii,
            axis: c.axis,
            ..PairCache::default()
        }
    }

    #[inline(always)]
    fn kept_apart(
        &self,
        g: &Grains,
        frame: &WorldTable,
        i: usize,
        j: usize,
        c: &PairCache,
    ) -> bool {
        let d = g.x[j] - g.x[i];
        let reach = g.r[i] + g.r[j];
        c.kept.features.is_empty()
            && d.norm_squared() < reach * reach
            && c.holds(g, frame, i, j, &d, reach).is_some()
    }

    #[inline]
    fn pair_cached(
        &self,
        g: &Grains,
        frame: &WorldTable,
        i: usize,
        j: usize,
        cache: &mut PairCache,
    ) -> Option<Geom> {
        self.pair_with(
            g,
            i,
            j,
            cache,
            |k| Vertices::Table(frame.of(k)),
            Some(frame),
        )
    }

    fn wall(&self, g: &Grains, i: usize, wall: &Wall) -> Option<Geom> {
        let fresh = || {
            let core = self.core(g, i).0;
            Vertices::Own(WorldVertices::of(&core, &g.x[i], &g.q[i]))
        };
        self.wall_with(g, i, wall, fresh, None)
    }

    #[inline]
    fn wall_framed(
        &self,
        g: &Grains,
        frame: &WorldTable,
        i: usize,
        wall: &Wall,
        cache: &mut WallCache,
    ) -> Option<Geom> {
        let world = || Vertices::Table(frame.of(i));
        self.wall_with(g, i, wall, world, Some((cache, frame)))
    }

    fn volume_radius(&self, g: &Grains, i: usize) -> f64 {
        g.r[i] / self.templates[g.tmpl[i] as usize].bound
    }

    fn contact_volume_ratio(&self, g: &Grains, i: usize) -> f64 {
        self.templates[g.tmpl[i] as usize].contact_volume / (4.0 / 3.0 * std::f64::consts::PI)
    }

    /// The cores meet when a sub-contact's overlap reaches the two roundings.
    fn overlap_limit(&self, g: &Grains, i: usize, j: usize) -> f64 {
        self.core(g, i).1 + self.core(g, j).1
    }

    fn insertion_scale(&self, s: f64) -> f64 {
        s / self.max_bound
    }

    fn bound_ratio(&self, k: usize) -> f64 {
        self.templates[self.pick(k).0 as usize].bound
    }

    fn dress(&self, g: &mut Grains, k: usize, density: f64) {
        let (t, q) = self.pick(k);
        let tp = &self.templates[t as usize];
        // push() made a sphere of radius r_eq * bound: keep its size as the bounding radius,
        // give it the polyhedron's mass (= the sphere of radius r_eq) and inertia
        let r_eq = g.r_full[k] / tp.bound;
        let m = density * 4.0 / 3.0 * std::f64::consts::PI * r_eq.powi(3);
        g.m[k] = m;
        g.inv_m[k] = 1.0 / m;
        g.inv_i[k] = 0.0;
        g.q.push(q);
        g.tmpl.push(t);
        g.ib.push(tp.inertia * (density * r_eq.powi(5)));
        g.l.push(V3::zeros());
    }

    /// A rigid body's rotation ([`rigid::leapfrog`]): the orientation q and the angular
    /// momentum l move out of `g` for the pass (no copy, no allocation).
    #[inline]
    fn rotate_with<P: RotationPass>(&self, g: &mut Grains, dt: f64, pass: P) {
        let (mut q, mut l, ib) = (
            std::mem::take(&mut g.q),
            std::mem::take(&mut g.l),
            std::mem::take(&mut g.ib),
        );
        let size = pass.chunk();
        let chunks = q.par_chunks_mut(size).zip(l.par_chunks_mut(size));
        pass.run(g, chunks, |(qs, ls), k, gi, w, t| {
            let (w_new, rot) = rigid::leapfrog(&mut qs[k], &mut ls[k], &ib[gi], &t, dt);
            *w = w_new;
            rot
        });
        (g.q, g.l, g.ib) = (q, l, ib);
    }
}

/// Exponent of the vertex norm of [`vertex_contact`].
pub const VERTEX_NORM: i32 = 8;

/// Contact of a core (world vertices, centre `x`) with a smooth surface given by its signed
/// distance less the rounding and its inward normal at each point (`surface`, as
/// [`Wall::surface`]; None for a vertex the surface's caller has already found clear of
/// it, whose distance less the rounding would be positive).
///
/// Every vertex below the surface acts, through one effective overlap, the vertex norm
/// delta_e = (sum delta_v^8)^(1/8): the contact energy 1/2 k delta_e^2 is then a smooth
/// function of the grain's pose, and the force and the contact point are its exact gradient
/// (force k delta_e sum w_v n_v, w_v = (delta_v / delta_e)^7; the point is the w-weighted
/// centroid of the vertices). A lone vertex acts at its own depth, as the single-spring law
/// wants; a face flat on a plate (N vertices level) is stiffer by N^(1/4) (1.41 for four;
/// the normal dashpot follows, `Geom::gain`).
/// Why not the deepest vertex alone: under pressure its rocking potential is V-shaped, and
/// the leapfrog pumps energy into a grain rocking on a face at every crossing of the kink
/// (measured: a cube squeezed between two plates gained 1e6 times its energy in 10 ms at
/// dt = 0.2 sqrt(m/k); dem/tests/polyhedra.rs).
///
/// Only the vertices below the surface are kept for the sums (in vertex order, as the sums
/// take them): a vertex at or above it adds nothing to them and cannot be the deepest of a
/// contact, so leaving it out, or not measuring it at all, changes no bit.
///
/// The housing's normals differ from vertex to vertex (they are radial): one force through
/// one point then carries the torque to O(grain size / housing radius).
#[inline]
fn vertex_contact(
    world: &[V3],
    x: &V3,
    surface: impl Fn(&V3) -> Option<(f64, V3)>,
) -> Option<Geom> {
    let mut below = ArrayVec::<(f64, V3, V3), MAX_VERTICES>::new();
    let mut deepest = f64::NEG_INFINITY;
    for p in world {
        if let Some((d, n)) = surface(p) {
            if d < 0.0 {
                below.push((d, n, *p));
                deepest = deepest.max(-d);
            }
        }
    }
    if deepest <= 0.0 {
        return None;
    }
    // powers of depth / deepest, so nothing under- or overflows
    let (mut s8, mut wn, mut wp, mut w) = (0.0, V3::zeros(), V3::zeros(), 0.0);
    for (d, n, p) in &below {
        let r = -d / deepest;
        let r7 = r.powi(VERTEX_NORM - 1);
        s8 += r7 * r;
        wn += n * r7;
        wp += p * r7;
        w += r7;
    }
    let norm = s8.powf(1.0 / VERTEX_NORM as f64);
    // force k delta_e sum w_v n_v with w_v = r_v^7 / norm^7 and delta_e = deepest * norm
    let f = wn * (deepest / norm.powi(VERTEX_NORM - 2));
    let (f_norm, delta) = (f.norm(), deepest * norm);
    Some(Geom {
        gain: f_norm / delta,
        ..wall_geom(f / f_norm, delta, wp / w, x)
    })
}

/// A wall contact at world point `c` on grain centre `x`: the wall is body A and takes no
/// arm (its velocity is a rigid translation).
#[inline]
fn wall_geom(n: V3, delta: f64, c: V3, x: &V3) -> Geom {
    Geom {
        n,
        delta,
        gain: 1.0,
        arm_a: V3::zeros(),
        arm_b: c - x,
        couple: V3::zeros(),
    }
}

#[cfg(test)]
mod tests {
    use super::template::{library, TemplateSpec};
    use super::*;

    /// Two sand grains of equivalent radius 2 mm touching along x, turned at random.
    fn touching_pair(shape: &Polyhedra) -> Grains {
        let mut g = Grains::default();
        for k in 0..2 {
            let rb = 2e-3 * shape.bound_ratio(k);
            g.push(V3::zeros(), V3::zeros(), rb, rb, 2660.0);
            shape.dress(&mut g, k, 2660.0);
        }
        // from the bounding spheres touching inwards, to the first separation that overlaps
        let mut sep = g.r[0] + g.r[1];
        while {
            g.x[1] = V3::new(sep, 0.0, 0.0);
            shape.pair(&g, 0, 1).is_none_or(|c| c.delta < 1e-5)
        } {
            sep *= 0.99;
        }
        g
    }

    /// A step's frame and the cached contact of grains 0 and 1, with whether it summed the
    /// kept feature pairs (no search); it is the uncached contact bit for bit.
    fn step(shape: &Polyhedra, g: &Grains, t: &mut WorldTable, c: &mut PairCache) -> bool {
        shape.frame(g, t);
        let before = (c.kept.centres, c.kept.turn);
        let cached = shape.pair_cached(g, t, 0, 1, c);
        assert_eq!(format!("{cached:?}"), format!("{:?}", shape.pair(g, 0, 1)));
        assert!(cached.is_some());
        // a search keeps the pair's centres and turns of now
        (c.kept.centres, c.kept.turn) == before && c.kept.epoch == t.epoch
    }

    /// A fixed wall of `shape` at height 0.
    fn wall(shape: WallShape) -> Wall {
        Wall {
            name: "wall".into(),
            shape,
            group: crate::walls::Group::Fixed,
            class: crate::walls::ContactClass::GrainHousing,
            params: crate::contact::ContactParams {
                kn: 1e8,
                ks: 1e8,
                friction: 0.3,
                damping_ratio: 0.1,
                rolling_friction: 0.0,
            },
            z: 0.0,
            vz: 0.0,
        }
    }

    /// A grain that rocks against the rod, a piston sphere and a piston cube while the piston
    /// moves: the contact from its wall cache is the uncached contact bit for bit at every
    /// step, most steps sum the kept feature pairs (or keep the grain apart), and a motion
    /// past the skin searches again.
    #[test]
    fn the_rod_and_the_piston_bodies_keep_their_feature_pairs() {
        use crate::walls::{cylinder::Rod, piston::CubeBody, piston::SphereBody};
        let shape = Polyhedra::new(library(&TemplateSpec::sand(2, 5)).unwrap(), 3);
        // each with its rounding
        let obstacles = [
            (WallShape::Rod(Rod { radius: 0.01 }), 0.01),
            (
                WallShape::Sphere(SphereBody {
                    radius: 0.02,
                    offset: 0.003,
                }),
                0.02,
            ),
            (
                WallShape::Cube(CubeBody {
                    half: 0.015,
                    offset: -0.002,
                }),
                0.0,
            ),
        ];
        for (obstacle, rounding) in obstacles {
            let mut w = wall(obstacle);
            let mut g = Grains::default();
            let rb = 2e-3 * shape.bound_ratio(0);
            g.push(V3::zeros(), V3::zeros(), rb, rb, 2660.0);
            shape.dress(&mut g, 0, 2660.0);
            // from the bounding sphere touching, inwards along x to an overlap
            let out = V3::new(1.0, 0.3, 0.2).normalize();
            let mut at = 0.03;
            while {
                g.x[0] = out * at;
                shape.wall(&g, 0, &w).is_none_or(|c| c.delta < 2e-5)
            } {
                at *= 0.995;
            }
            let x0 = g.x[0];
            let skin = FEATURE_SKIN * (rounding + shape.core(&g, 0).1);
            let (mut t, mut cache) = (WorldTable::default(), WallCache::default());
            let (mut kept, mut searched, mut touching) = (0, 0, 0);
            for step in 0..600 {
                // a rocking across the contact and along the axis of 0.6 skins each way, a
                // slide along the surface of 4 skins, a turn whose travel is a skin in about
                // 300 steps, the piston 0.3 skins
                let s = step as f64 * 0.02;
                let rock = out * s.sin() + V3::new(0.0, 0.0, 0.5 * s.cos());
                let slide = out.cross(&V3::z()).normalize() * (4.0 * (s / 12.0).sin());
                g.x[0] = x0 + (rock * 0.6 + slide) * skin;
                let turn = skin / (200.0 * g.r[0]) * (0.7 * s).sin();
                g.q[0] = Quat::from_axis_angle(&V3::y_axis(), turn) * g.q[0];
                w.z = 0.3 * skin * (0.3 * s).sin();
                shape.frame(&g, &mut t);
                let before = (cache.kept.centres, cache.kept.epoch);
                let cached = shape.wall_framed(&g, &t, 0, &w, &mut cache);
                let fresh = shape.wall(&g, 0, &w);
                assert_eq!(
                    format!("{cached:?}"),
                    format!("{fresh:?}"),
                    "{obstacle:?} {step}"
                );
                touching += cached.is_some() as usize;
                if (cache.kept.centres, cache.kept.epoch) == before && before.1 == t.epoch {
                    kept += 1;
                } else {
                    searched += 1;
                }
            }
            assert!(
                touching > 300 && kept > 400 && searched > 3,
                "{obstacle:?}: {touching} touching, {kept} kept, {searched} searched"
            );
        }
    }

    /// The housing's contact, which measures only the vertices beyond (R - rounding)(1 -
    /// 1e-9) of the axis, is the contact of every vertex measured, bit for bit: sand grains
    /// at random turns, from clear of the housing to deep in it, and grains as wide as the
    /// housing, whose vertices reach across it.
    #[test]
    fn the_housing_measures_only_the_vertices_that_can_touch_it() {
        use crate::walls::cylinder::Housing;
        let shape = Polyhedra::new(library(&TemplateSpec::sand(6, 7)).unwrap(), 5);
        let radius = 0.05;
        let housing = wall(WallShape::Housing(Housing { radius }));
        // ten sand grains (templates picked by index) and two as wide as the housing
        let mut g = Grains::default();
        for k in 0..12 {
            let rb = if k < 10 {
                4e-3 * shape.bound_ratio(k)
            } else {
                radius
            };
            g.push(V3::zeros(), V3::zeros(), rb, rb, 2660.0);
            shape.dress(&mut g, k, 2660.0);
        }
        let mut rng = crate::math::Rng::new(17);
        let (mut touching, mut culled) = (0, 0);
        for n in 0..3000 {
            let i = n % 12;
            g.q[i] = Quat::from_euler_angles(
                rng.range(0.0, 6.3),
                rng.range(0.0, 6.3),
                rng.range(0.0, 6.3),
            );
            // the centre from a bounding radius inside the housing to half of one beyond it
            let rho = radius - g.r[i] * rng.range(-0.5, 1.0);
            let phi = rng.range(0.0, 6.3);
            g.x[i] = V3::new(rho * phi.cos(), rho * phi.sin(), rng.range(-0.1, 0.1));
            let (core, round) = shape.core(&g, i);
            let world = WorldVertices::of(&core, &g.x[i], &g.q[i]);
            let every = vertex_contact(world.as_slice(), &g.x[i], |p| {
                let (d, n) = housing.surface(p);
                Some((d - round, n))
            });
            let clear = (radius - round) * (1.0 - 1e-9);
            culled += world
                .as_slice()
                .iter()
                .filter(|p| p.x * p.x + p.y * p.y < clear * clear)
                .count();
            touching += every.is_some() as usize;
            let culled_contact = shape.wall(&g, i, &housing);
            assert_eq!(
                format!("{culled_contact:?}"),
                format!("{every:?}"),
                "grain {n}"
            );
        }
        assert!(
            touching > 1000 && culled > 10_000,
            "{touching} touching, {culled} culled"
        );
    }

    /// Kept feature pairs follow the grains' relative motion: a shift both grains share keeps
    /// them however long it is (a hundred skins), a shift of one grain by more than the skin
    /// searches again, and a turn counts its travel at the bounding radius.
    #[test]
    fn kept_feature_pairs_hold_while_the_grains_move_together() {
        let shape = Polyhedra::new(library(&TemplateSpec::sand(2, 5)).unwrap(), 3);
        let mut g = touching_pair(&shape);
        let (mut t, mut c) = (WorldTable::default(), PairCache::default());
        // the first step sets the radii, the second searches and keeps
        assert!(!step(&shape, &g, &mut t, &mut c));
        assert!(!step(&shape, &g, &mut t, &mut c));
        assert!(step(&shape, &g, &mut t, &mut c), "kept when nothing moved");
        let skin = c.kept.skin;
        assert!(skin > 0.0 && !c.kept.features.is_empty());
        for _ in 0..10 {
            let shared = V3::new(3.0, -7.0, 5.0).normalize() * (10.0 * skin);
            g.x[0] += shared;
            g.x[1] += shared;
            assert!(step(&shape, &g, &mut t, &mut c), "a shared shift searched");
        }
        // grain 1 alone by 0.4 skins: kept; by 0.7 more (1.1 in all): searched
        g.x[1] += V3::new(0.0, 0.4 * skin, 0.0);
        assert!(step(&shape, &g, &mut t, &mut c));
        g.x[1] += V3::new(0.0, 0.7 * skin, 0.0);
        assert!(
            !step(&shape, &g, &mut t, &mut c),
            "a relative shift of 1.1 skins kept"
        );
        assert!(step(&shape, &g, &mut t, &mut c));
        // a turn of grain 0 that moves its bounding sphere's points by 1.1 skins
        let phi = 1.1 * skin / g.r[0];
        g.q[0] = Quat::from_axis_angle(&V3::z_axis(), phi) * g.q[0];
        assert!(
            !step(&shape, &g, &mut t, &mut c),
            "a turn of 1.1 skins kept"
        );
    }

    /// The step's world vertices, four at a time in AVX lanes, and a query's one at a time
    /// are nalgebra's x + q (s v) bit for bit, for bodies of 4 to 20 vertices (whole fours
    /// and the overlapping last four) and of fewer than four.
    #[test]
    fn world_vertices_are_nalgebras_transform_bit_for_bit() {
        let mut rng = crate::math::Rng::new(23);
        let mut checked = 0;
        for n in 0..2000 {
            let count = 1 + n % 20;
            let body: Vec<V3> = (0..count)
                .map(|_| {
                    V3::new(
                        rng.range(-1.5, 1.5),
                        rng.range(-1.5, 1.5),
                        rng.range(-1.5, 1.5),
                    )
                })
                .collect();
            let q = Quat::from_euler_angles(
                rng.range(0.0, 6.3),
                rng.range(0.0, 6.3),
                rng.range(0.0, 6.3),
            );
            let x = V3::new(
                rng.range(-0.1, 0.1),
                rng.range(-0.1, 0.1),
                rng.range(0.0, 0.5),
            );
            let s = rng.range(1e-3, 5e-3);
            let mut out = vec![V3::repeat(f64::NAN); count];
            fill_world(&mut out, &body, s, &x, &q);
            for (k, v) in body.iter().enumerate() {
                let want = x + q.transform_vector(&(v * s));
                let one = world_vertex(v, s, &x, &q);
                for c in 0..3 {
                    assert_eq!(
                        out[k][c].to_bits(),
                        want[c].to_bits(),
                        "{count} vertices, vertex {k}"
                    );
                    assert_eq!(one[c].to_bits(), want[c].to_bits(), "one vertex {k}");
                }
                checked += 1;
            }
        }
        assert_eq!(checked, 100 * (1..=20).sum::<usize>());
    }
}
