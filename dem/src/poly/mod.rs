//! Irregular convex polyhedral grains (the reference's "rigid blocks").
//!
//! Each grain is one of a library of templates ([`template`]) scaled to its equivalent-volume
//! radius and turned by its own orientation; it rotates as a rigid body with its principal
//! inertia ([`rigid`]). The neighbour list runs on bounding spheres (`Grains::r` is the
//! bounding radius); a pair whose bounding spheres overlap goes to GJK, and to EPA when the
//! hulls interpenetrate (parry3d-f64), which give the penetration depth, the normal and a
//! witness point on each hull.
//!
//! Contact point: the centre of the contact patch ([`manifold`]), which for the small
//! overlaps of a DEM is the centroid of the overlap volume the reference uses. EPA's witness
//! points alone would put a face-to-face contact at an arbitrary point of the patch, with a
//! spurious lever arm (measured: two aligned cubes hitting face to face spun up to 3.7 rad/s
//! with witness points; with the patch centre they do not spin).
//!
//! Walls: plates and the housing are evaluated at the hull's vertices, which is exact for them
//! (the depth below a plane, and the distance beyond a cylinder from inside, are convex
//! functions of position and so peak at a vertex). Every vertex below the wall acts through
//! one effective overlap, a smooth norm of the vertex depths ([`vertex_contact`]), so that a
//! face on a plate has a smooth rocking potential.
//! The rod, piston spheres and cubes are convex obstacles the hull can straddle without a
//! vertex inside: they go through GJK/EPA like a grain pair.

pub mod manifold;
pub mod rigid;
pub mod template;

use crate::grains::Grains;
use crate::math::V3;
use crate::shape::{Geom, Shape};
use crate::walls::{Wall, WallShape};
use nalgebra::Unit;
use parry3d_f64::math::{Isometry, Point};
use parry3d_f64::query::epa::EPA;
use parry3d_f64::query::gjk::{self, CSOPoint, GJKResult, VoronoiSimplex};
use parry3d_f64::shape::{Ball, Cuboid, SupportMap};
use rigid::Quat;
use std::cell::RefCell;
use template::{Scaled, Template};

/// The polyhedron shape: the template library every grain refers to.
pub struct Polyhedra {
    pub templates: Vec<Template>,
    /// Largest template bounding ratio (bounding radius over equivalent radius).
    pub max_bound: f64,
    seed: u64,
}

impl Polyhedra {
    pub fn new(templates: Vec<Template>, seed: u64) -> Self {
        let max_bound = templates.iter().map(|t| t.bound).fold(1.0, f64::max);
        Polyhedra {
            templates,
            max_bound,
            seed,
        }
    }

    /// Template and scale of grain i.
    #[inline]
    fn hull<'a>(&'a self, g: &Grains, i: usize) -> Scaled<'a> {
        let t = &self.templates[g.tmpl[i] as usize];
        Scaled {
            t,
            s: g.r[i] / t.bound,
        }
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
}

#[inline]
fn iso(x: &V3, q: &Quat) -> Isometry<f64> {
    Isometry::from_parts((*x).into(), *q)
}

/// A z-aligned cylinder segment: the rod near one grain.
struct ZCylinder {
    radius: f64,
    half: f64,
}

impl SupportMap for ZCylinder {
    #[inline]
    fn local_support_point(&self, d: &V3) -> Point<f64> {
        let h = (d.x * d.x + d.y * d.y).sqrt();
        let (x, y) = if h > 0.0 {
            (self.radius * d.x / h, self.radius * d.y / h)
        } else {
            (0.0, 0.0)
        };
        Point::new(x, y, self.half.copysign(d.z))
    }
}

/// Most hull vertices (the template generator's limit).
pub const MAX_VERTICES: usize = 64;

/// World positions of a hull's vertices, on the stack.
struct WorldVertices {
    v: [V3; MAX_VERTICES],
    n: usize,
}

impl WorldVertices {
    #[inline]
    fn of(h: &Scaled, x: &V3, q: &Quat) -> Self {
        let mut w = WorldVertices {
            v: [V3::zeros(); MAX_VERTICES],
            n: h.t.vertices.len(),
        };
        for (o, v) in w.v.iter_mut().zip(&h.t.vertices) {
            *o = x + q.transform_vector(&(v * h.s));
        }
        w
    }

    fn as_slice(&self) -> &[V3] {
        &self.v[..self.n]
    }
}

thread_local! {
    /// EPA keeps its polytope in vectors: one per worker thread, reused, so that a contact
    /// query allocates nothing once warm.
    static EPA_WORK: RefCell<EPA> = RefCell::new(EPA::new());
}

/// World support point of support map `m` at `p` in direction `d`.
#[inline]
fn support<M: SupportMap>(p: &Isometry<f64>, m: &M, d: &V3) -> V3 {
    (p * m.local_support_point(&p.inverse_transform_vector(d))).coords
}

/// Lists candidate separating axes (A to B) by calling the given function on each.
type Axes<'a> = dyn Fn(&mut dyn FnMut(V3)) + 'a;

/// Contact of support map `a` at `pa` with `b` at `pb`: normal (A to B), depth and a point
/// in the middle of the overlap along the normal; None when they are apart.
///
/// GJK decides whether they touch; EPA gives the normal. The depth is the overlap of the
/// supports along that normal (the separating-axis measure, equal to EPA's depth when EPA is
/// right). EPA fails on degenerate configurations (aligned cubes: a body diagonal as normal
/// with a third of the depth, or no answer): when its normal's overlap disagrees with its own
/// depth, or it gives none, the other candidates are `hint` (the line of centres, or the wall
/// normal) and the face normals `axes` lists (the separating-axis test over faces, exact for
/// vertex-face contacts), and the smallest overlap wins (any axis overestimates the true
/// depth, so the smallest is the best bound).
///
/// `axis` is the pair's cache: the last axis that separated the two, or the last contact
/// normal (zero: none yet). Pairs in the neighbour list that do not touch mostly stay apart
/// along the same axis from step to step, so testing it first (two support points) spares GJK;
/// a separating axis proves the bodies apart, so the cache never changes the answer.
fn touch<A: SupportMap, B: SupportMap>(
    pa: &Isometry<f64>,
    a: &A,
    pb: &Isometry<f64>,
    b: &B,
    hint: V3,
    axes: &Axes,
    axis: &mut V3,
) -> Option<(V3, f64, V3)> {
    let overlap = |n: V3| {
        let (sa, sb) = (support(pa, a, &n).dot(&n), support(pb, b, &-n).dot(&n));
        (sa - sb, 0.5 * (sa + sb))
    };
    if *axis != V3::zeros() && overlap(*axis).0 <= 0.0 {
        return None;
    }
    // then the line of centres: most pairs whose bounding spheres overlap are apart along it
    let (hint_depth, hint_h) = overlap(hint);
    if hint_depth <= 0.0 {
        *axis = hint;
        return None;
    }
    let pab = pa.inv_mul(pb);
    let dir = Unit::try_new(pab.translation.vector, 1e-300).unwrap_or(V3::x_axis());
    let mut simplex = VoronoiSimplex::new();
    simplex.reset(CSOPoint::from_shapes(&pab, a, b, &dir));
    let epa = match gjk::closest_points(&pab, a, b, 0.0, true, &mut simplex) {
        GJKResult::Intersection => {
            EPA_WORK.with(|e| e.borrow_mut().closest_points(&pab, a, b, &simplex))
        }
        GJKResult::ClosestPoints(p1, p2, n) => Some((p1, p2, n)),
        GJKResult::NoIntersection(d) | GJKResult::Proximity(d) => {
            // GJK's separating direction, with whichever sign separates
            let d = pa * d.into_inner();
            *axis = if overlap(d).0 <= 0.0 { d } else { -d };
            return None;
        }
    };
    let lateral = |p: V3, n: &V3, h: f64| p + n * (h - p.dot(n));
    let mut best = None;
    if let Some((p1, p2, n)) = epa {
        let claimed = (p1 - p2).dot(&n);
        let n = pa * n.into_inner();
        let (depth, h) = overlap(n);
        let mid = lateral(pa * ((p1.coords + p2.coords) * 0.5), &n, h);
        *axis = n;
        if depth <= claimed.max(0.0) * (1.0 + 1e-6) + 1e-12 {
            return (depth > 0.0).then_some((n, depth, mid));
        }
        best = Some((n, depth, mid));
    }
    let centre = (pa.translation.vector + pb.translation.vector) * 0.5;
    if best.is_none_or(|b: (V3, f64, V3)| hint_depth < b.1) {
        best = Some((hint, hint_depth, lateral(centre, &hint, hint_h)));
    }
    let mut consider = |n: V3| {
        let (depth, h) = overlap(n);
        if best.is_none_or(|b: (V3, f64, V3)| depth < b.1) {
            best = Some((n, depth, lateral(centre, &n, h)));
        }
    };
    axes(&mut consider);
    let best = best?;
    *axis = best.0;
    (best.1 > 0.0).then_some(best)
}

/// [`touch`] of a wall body `a` at `pa` with a grain hull `h` at `grain` (B); wall contacts
/// keep no separating-axis cache.
fn touch_grain<A: SupportMap>(
    pa: &Isometry<f64>,
    a: &A,
    grain: &Isometry<f64>,
    h: &Scaled,
    hint: V3,
    axes: &Axes,
) -> Option<(V3, f64, V3)> {
    touch(pa, a, grain, h, hint, axes, &mut V3::zeros())
}

/// A contact at world point `c` between bodies centred at `xa` and `xb`.
#[inline]
fn geom(n: V3, delta: f64, c: V3, xa: &V3, xb: &V3) -> Geom {
    Geom {
        n,
        delta,
        gain: 1.0,
        arm_a: c - xa,
        arm_b: c - xb,
    }
}

impl Polyhedra {
    /// A wall contact acting at the centre of the patch between the wall's feature `wall`
    /// (world points) and grain i's hull.
    #[allow(clippy::too_many_arguments)]
    fn patch_geom(
        &self,
        wall: &[V3],
        h: &Scaled,
        g: &Grains,
        i: usize,
        n: V3,
        delta: f64,
        mid: V3,
    ) -> Geom {
        let hull = WorldVertices::of(h, &g.x[i], &g.q[i]);
        let c = manifold::patch_centre(wall, hull.as_slice(), &n, mid, g.r[i]);
        wall_geom(n, delta, c, &g.x[i])
    }
}

impl Shape for Polyhedra {
    const ORIENTED: bool = true;
    /// The pair's last separating axis or contact normal, A to B (see [`touch`]).
    type PairCache = V3;

    fn pair(&self, g: &Grains, i: usize, j: usize) -> Option<Geom> {
        self.pair_cached(g, i, j, &mut V3::zeros())
    }

    fn flip_cache(axis: V3) -> V3 {
        -axis
    }

    #[inline]
    fn pair_cached(&self, g: &Grains, i: usize, j: usize, axis: &mut V3) -> Option<Geom> {
        let d = g.x[j] - g.x[i];
        let reach = g.r[i] + g.r[j];
        if d.norm_squared() >= reach * reach {
            return None;
        }
        let (hi, hj) = (self.hull(g, i), self.hull(g, j));
        let (n, delta, mid) = touch(
            &iso(&g.x[i], &g.q[i]),
            &hi,
            &iso(&g.x[j], &g.q[j]),
            &hj,
            d / d.norm(),
            &|f: &mut dyn FnMut(V3)| {
                // A's faces point from A to B; B's the other way
                for n in &hi.t.normals {
                    f(g.q[i].transform_vector(n));
                }
                for n in &hj.t.normals {
                    f(-g.q[j].transform_vector(n));
                }
            },
            axis,
        )?;
        let c = manifold::patch_centre(
            WorldVertices::of(&hi, &g.x[i], &g.q[i]).as_slice(),
            WorldVertices::of(&hj, &g.x[j], &g.q[j]).as_slice(),
            &n,
            mid,
            g.r[i].min(g.r[j]),
        );
        Some(geom(n, delta, c, &g.x[i], &g.x[j]))
    }

    fn wall(&self, g: &Grains, i: usize, wall: &Wall) -> Option<Geom> {
        let x = &g.x[i];
        let (d, hint) = wall.surface(x);
        if d >= g.r[i] {
            return None;
        }
        let h = self.hull(g, i);
        let at = V3::new(0.0, 0.0, wall.z);
        let grain = iso(x, &g.q[i]);
        // the grain is body B: its face normals point towards the wall
        let grain_axes = |f: &mut dyn FnMut(V3)| {
            for n in &h.t.normals {
                f(-g.q[i].transform_vector(n));
            }
        };
        match &wall.shape {
            WallShape::Housing(_) | WallShape::Plate(_) => {
                let world = WorldVertices::of(&h, x, &g.q[i]);
                vertex_contact(world.as_slice(), x, |p| wall.surface(p))
            }
            WallShape::Rod(r) => {
                let seg = ZCylinder {
                    radius: r.radius,
                    half: 2.0 * g.r[i],
                };
                let pa = iso(&V3::new(0.0, 0.0, x.z), &Quat::identity());
                let (n, delta, mid) = touch_grain(&pa, &seg, &grain, &h, hint, &grain_axes)?;
                // the rod touches along its generator at the normal's azimuth: a segment
                let radial = V3::new(n.x, n.y, 0.0);
                let p0 = radial / radial.norm().max(1e-300) * r.radius + V3::new(0.0, 0.0, x.z);
                let line = [
                    p0 - V3::new(0.0, 0.0, seg.half),
                    p0 + V3::new(0.0, 0.0, seg.half),
                ];
                Some(self.patch_geom(&line, &h, g, i, n, delta, mid))
            }
            WallShape::Sphere(s) => {
                let centre = at + V3::new(0.0, 0.0, s.offset);
                let pa = iso(&centre, &Quat::identity());
                let ball = Ball::new(s.radius);
                let (n, delta, mid) = touch_grain(&pa, &ball, &grain, &h, hint, &grain_axes)?;
                // a point contact at the sphere's surface
                Some(self.patch_geom(&[centre + n * s.radius], &h, g, i, n, delta, mid))
            }
            WallShape::Cube(b) => {
                let centre = at + V3::new(0.0, 0.0, b.offset);
                let pa = iso(&centre, &Quat::identity());
                let cube = Cuboid::new(V3::repeat(b.half));
                let (n, delta, mid) = touch_grain(&pa, &cube, &grain, &h, hint, &grain_axes)?;
                // flat faces: the patch centre, as between two grains
                let mut corners = [V3::zeros(); 8];
                for (k, c) in corners.iter_mut().enumerate() {
                    let s = |bit: usize| if k >> bit & 1 == 1 { b.half } else { -b.half };
                    *c = centre + V3::new(s(0), s(1), s(2));
                }
                Some(self.patch_geom(&corners, &h, g, i, n, delta, mid))
            }
        }
    }

    fn volume_radius(&self, g: &Grains, i: usize) -> f64 {
        g.r[i] / self.templates[g.tmpl[i] as usize].bound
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
}

/// Exponent of the vertex norm of [`vertex_contact`].
pub const VERTEX_NORM: i32 = 8;

/// Contact of a hull (world vertices, centre `x`) with a smooth surface given by its signed
/// distance and inward normal at each point (`surface`, as [`Wall::surface`]).
///
/// Every vertex below the surface acts, through one effective overlap, the vertex norm
/// delta_e = (sum delta_v^8)^(1/8): the contact energy 1/2 k delta_e^2 is then a smooth
/// function of the grain's pose, and the force and the contact point are its exact gradient
/// (force k delta_e sum w_v n_v, w_v = (delta_v / delta_e)^7; the point is the w-weighted
/// centroid of the vertices). A lone vertex acts at its own depth, as the single-spring law
/// wants; a face flat on a plate (N vertices level) is stiffer by N^(1/4) (1.41 for four).
/// Why not the deepest vertex alone: under pressure its rocking potential is V-shaped, and
/// the leapfrog pumps energy into a grain rocking on a face at every crossing of the kink
/// (measured: a cube squeezed between two plates gained 1e6 times its energy in 10 ms at
/// dt = 0.2 sqrt(m/k); dem/tests/polyhedra.rs).
///
/// The housing's normals differ from vertex to vertex (they are radial): one force through
/// one point then carries the torque to O(grain size / housing radius).
fn vertex_contact(world: &[V3], x: &V3, surface: impl Fn(&V3) -> (f64, V3)) -> Option<Geom> {
    let mut at = [(0.0, V3::zeros()); MAX_VERTICES];
    let mut deepest = f64::NEG_INFINITY;
    for (a, p) in at.iter_mut().zip(world) {
        *a = surface(p);
        deepest = deepest.max(-a.0);
    }
    if deepest <= 0.0 {
        return None;
    }
    // powers of depth / deepest, so nothing under- or overflows
    let (mut s8, mut wn, mut wp, mut w) = (0.0, V3::zeros(), V3::zeros(), 0.0);
    for (&(d, n), p) in at.iter().zip(world) {
        if d < 0.0 {
            let r = -d / deepest;
            let r7 = r.powi(VERTEX_NORM - 1);
            s8 += r7 * r;
            wn += n * r7;
            wp += p * r7;
            w += r7;
        }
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
    }
}
