//! Contact of two sphero-polytopes: convex cores swept by spheres (Alonso-Marroquin 2008,
//! Galindo-Torres and Pedroso 2010), with one smooth contact energy.
//!
//! A grain touches as its core (the hull scaled by `Template::core`) rounded by
//! `Template::rounding`; the rod is a segment rounded by its radius, a piston sphere a point
//! rounded by its radius, a piston cube a polytope with no rounding. Between bodies A and B,
//! rounded by r_a and r_b, every feature pair closer than r = r_a + r_b is a sub-contact of
//! overlap r - d: each vertex against each face of the other body (the distance to the face
//! polygon, edges and corners included) and each edge against each edge (the segment
//! distance, weighted by sigma = s^2 / (s^2 + S0^2), s the sine of the angle between the
//! edges). Each of these is a continuously differentiable function of the two poses: the
//! distance from a point to a convex polygon, and between two segments that are not parallel,
//! is, and the weight takes away the kink of two parallel edges, where the nearest points
//! jump from one end to the other (the vertex-face terms hold that contact).
//!
//! The sub-contacts act through one effective overlap, the vertex norm of the walls
//! (`VERTEX_NORM` = 8):
//! delta_e = (sum e_i^8)^(1/8), e_i = sigma_i (r - d_i), energy 1/2 k delta_e^2. The force and
//! torques are its exact gradient, so the contact neither makes nor loses energy whatever
//! face meets whatever face: no kink where the deepest feature changes, which is what pumped
//! energy into a face on a face with the deepest-feature contact (EPA). The force is
//! returned as one force through one point, along its own direction, plus the couple that the
//! sub-contacts' lines of action leave over (`Geom::couple`).
//!
//! The features considered are culled along a trial normal n: a point of A at depth t_a below
//! A's extreme along n and a point of B at depth t_b above B's are at least
//! (r - band) + t_a + t_b apart, band = r - h (h the gap of the supports along n), so the
//! nearest points of two features within r both lie within the band. Only vertices in the
//! band, the faces that hold them and the edges that reach it are visited, and a pair whose
//! parts in the band (as balls) are r apart is skipped. The culling is exact for any n
//! (tested against the sum over every feature pair); a good n (the last contact normal, or
//! GJK's axis) keeps it to the few features at the contact.

use super::template::Topology;
use super::{MAX_VERTICES, VERTEX_NORM};
use crate::math::V3;
use crate::shape::Geom;
use arrayvec::ArrayVec;
use nalgebra::UnitQuaternion;

/// Angle weight of edge-edge sub-contacts: sine at which sigma = 1/2 (about 6 degrees).
const S0: f64 = 0.1;

/// A body posed for one query: its features, its world vertices, the rotation that takes its
/// body-frame normals to the world, its rounding radius.
pub struct Posed<'a> {
    pub topo: &'a Topology,
    pub v: &'a [V3],
    pub q: &'a UnitQuaternion<f64>,
    pub round: f64,
}

/// Sums of the sub-contacts (overlaps relative to r, so that nothing underflows).
struct Sums {
    r: f64,
    origin: V3,
    /// sum of e^8
    s8: f64,
    /// sum of w n, w = e^7 sigma
    wn: V3,
    /// sum of w (p - origin) x n
    moment: V3,
    /// sum of w (p - origin) and of w
    wp: V3,
    w: f64,
    /// sum of e^7 (r - d) dsigma/dtheta_B (r - d in metres): the weight's own torque
    twist: V3,
}

impl Sums {
    /// A sub-contact at distance d between A's point `pa` and B's point `pb` (n from A to B),
    /// weighted by sigma, whose derivative with respect to B's rotation is `dsigma`.
    #[inline]
    fn add(&mut self, pa: &V3, pb: &V3, d: f64, sigma: f64, dsigma: V3) {
        let gap = 1.0 - d / self.r;
        let e = sigma * gap;
        if e < 1e-30 {
            return;
        }
        let n = (pb - pa) / d;
        let e7 = e.powi(VERTEX_NORM - 1);
        let w = e7 * sigma;
        let p = (pa + pb) * 0.5 - self.origin;
        self.s8 += e7 * e;
        self.wn += n * w;
        self.moment += p.cross(&n) * w;
        self.wp += p * w;
        self.w += w;
        self.twist += dsigma * (e7 * gap * self.r);
    }
}

/// Nearest point of the segment a-b to p.
#[inline]
fn on_segment(p: &V3, a: &V3, b: &V3) -> V3 {
    let ab = b - a;
    let l2 = ab.norm_squared();
    let t = if l2 > 0.0 {
        ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    a + ab * t
}

/// Nearest point to p of the convex polygon `poly` (world vertices, counter-clockwise about
/// the outward normal `n`; one vertex: a point, two: a segment).
#[inline]
fn on_polygon(p: &V3, poly: &[V3], n: &V3) -> V3 {
    match poly.len() {
        1 => return poly[0],
        2 => return on_segment(p, &poly[0], &poly[1]),
        _ => {}
    }
    let q = p - n * n.dot(&(p - poly[0]));
    let mut best: Option<(f64, V3)> = None;
    for k in 0..poly.len() {
        let (a, b) = (&poly[k], &poly[(k + 1) % poly.len()]);
        if (b - a).cross(&(q - a)).dot(n) < 0.0 {
            // outside this edge: the nearest point is on the boundary
            let c = on_segment(p, a, b);
            let d = (p - c).norm_squared();
            if best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, c));
            }
        }
    }
    best.map_or(q, |(_, c)| c)
}

/// Nearest points of segments p0-p1 and q0-q1 (Ericson 2005, 5.1.9).
#[inline]
fn segments(p0: &V3, p1: &V3, q0: &V3, q1: &V3) -> (V3, V3) {
    let (d1, d2, r) = (p1 - p0, q1 - q0, p0 - q0);
    let (a, e, f) = (d1.norm_squared(), d2.norm_squared(), d2.dot(&r));
    let c = d1.dot(&r);
    let b = d1.dot(&d2);
    let denom = a * e - b * b;
    let mut s = if denom > 0.0 {
        ((b * f - c * e) / denom).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mut t = (b * s + f) / e;
    if t < 0.0 {
        t = 0.0;
        s = (-c / a).clamp(0.0, 1.0);
    } else if t > 1.0 {
        t = 1.0;
        s = ((b - c) / a).clamp(0.0, 1.0);
    }
    (p0 + d1 * s, q0 + d2 * t)
}

/// A ball holding a feature's part within the band.
#[derive(Clone, Copy)]
struct Ball {
    c: V3,
    r: f64,
}

/// Whether balls `a` and `b` are at least `r` apart (with a relative slack of 1e-12 against
/// rounding, so that the cull stays exact: what it keeps in error has overlaps of 1e-12 r).
#[inline]
fn apart(a: &Ball, b: &Ball, r: f64) -> bool {
    let reach = (a.r + b.r + r) * (1.0 + 1e-12);
    (a.c - b.c).norm_squared() >= reach * reach
}

/// The part of the segment p0-p1 (end depths t0, t1, one of them within `band`) within
/// depth `band`, as a ball.
#[inline]
fn clip_ball(p0: &V3, p1: &V3, t0: f64, t1: f64, band: f64) -> Ball {
    let clip = |t: f64, tx: f64, px: &V3, p: &V3| {
        // the end p (depth t) is out of the band: move it to where depth = band
        if t <= band {
            *p
        } else {
            px + (p - px) * ((band - tx) / (t - tx))
        }
    };
    let (a, b) = (clip(t0, t1, p1, p0), clip(t1, t0, p0, p1));
    Ball {
        c: (a + b) * 0.5,
        r: (b - a).norm() * 0.5,
    }
}

/// The vertices of one body within the band of its extreme along the trial normal, as
/// depths below the extreme (every vertex) and as a list, and the edges with an end in it,
/// with balls round their parts in the band.
///
/// This culls exactly: a point of A at depth t_a and a point of B at depth t_b are at least
/// (r - band) + t_a + t_b apart along the normal, so the nearest points of two features
/// within r of each other both lie in the band, and features whose parts in the band are
/// r apart have no sub-contact.
struct Near {
    depth: ArrayVec<f64, MAX_VERTICES>,
    verts: ArrayVec<u8, MAX_VERTICES>,
    /// The faces with a vertex in the band, as bits.
    faces: u128,
    edges: ArrayVec<(u16, Ball), MAX_EDGES>,
}

/// Most edges of a hull (3 V - 6).
const MAX_EDGES: usize = 3 * MAX_VERTICES - 6;

impl Near {
    #[inline]
    fn new() -> Near {
        Near {
            depth: ArrayVec::new(),
            verts: ArrayVec::new(),
            faces: 0,
            edges: ArrayVec::new(),
        }
    }

    /// Fill with the vertices of `body` within `band` of the extreme `at` along `n` (`sign` +1:
    /// at the top, -1: at the bottom). In place: the table holds up to 8 kB, and returning it
    /// by value copied it twice a contact (`memmove`, 6.5 % of a polyhedron run).
    #[inline]
    fn fill(&mut self, body: &Posed, n: &V3, at: f64, band: f64, sign: f64) {
        let o = self;
        o.depth.clear();
        o.verts.clear();
        o.faces = 0;
        o.edges.clear();
        for (k, p) in body.v.iter().enumerate() {
            let depth = sign * (at - p.dot(n));
            o.depth.push(depth);
            if depth <= band {
                o.verts.push(k as u8);
                o.faces |= body.topo.vertex_faces[k];
            }
        }
        for (k, e) in body.topo.edges.iter().enumerate() {
            let (t0, t1) = (o.depth[e[0] as usize], o.depth[e[1] as usize]);
            if t0.min(t1) <= band {
                let (p0, p1) = (&body.v[e[0] as usize], &body.v[e[1] as usize]);
                o.edges.push((k as u16, clip_ball(p0, p1, t0, t1, band)));
            }
        }
    }

    /// The part of face `ids` (vertex indices, in order round it) within the band, as the
    /// ball round its bounding box (a face with a vertex in the band).
    #[inline]
    fn face_ball(&self, body: &Posed, ids: &[u16], band: f64) -> Ball {
        let (mut lo, mut hi) = (V3::repeat(f64::INFINITY), V3::repeat(f64::NEG_INFINITY));
        let mut take = |p: &V3| {
            lo = lo.inf(p);
            hi = hi.sup(p);
        };
        for (j, &k) in ids.iter().enumerate() {
            let next = ids[(j + 1) % ids.len()];
            let (t, tn) = (self.depth[k as usize], self.depth[next as usize]);
            let (p, pn) = (&body.v[k as usize], &body.v[next as usize]);
            if t <= band {
                take(p);
            }
            if (t <= band) != (tn <= band) {
                take(&(p + (pn - p) * ((band - t) / (tn - t))));
            }
        }
        Ball {
            c: (lo + hi) * 0.5,
            r: (hi - lo).norm() * 0.5,
        }
    }

    fn verts(&self) -> &[u8] {
        &self.verts
    }
}

/// Vertex-face sub-contacts of the near vertices of `pts` against the faces of `faces` with
/// a near vertex; `pts_is_b`: the vertices are B's (the normal runs from the face to the
/// vertex).
#[inline]
fn vertex_face(
    s: &mut Sums,
    band: f64,
    pts: &Posed,
    pn: &Near,
    faces: &Posed,
    fnear: &Near,
    pts_is_b: bool,
) {
    let r2 = s.r * s.r;
    let mut poly: ArrayVec<V3, MAX_VERTICES> = ArrayVec::new();
    let mut todo = fnear.faces;
    while todo != 0 {
        let f = todo.trailing_zeros() as usize;
        todo &= todo - 1;
        let ids = faces.topo.face(f);
        let ball = fnear.face_ball(faces, ids, band);
        poly.clear();
        let mut n = V3::zeros();
        for &k in pn.verts() {
            let p = &pts.v[k as usize];
            if apart(&Ball { c: *p, r: 0.0 }, &ball, s.r) {
                continue;
            }
            if poly.is_empty() {
                poly.extend(ids.iter().map(|&k| faces.v[k as usize]));
                n = faces.q.transform_vector(&faces.topo.normals[f]);
            }
            // a point at least r above the face's plane is at least r from the face
            if ids.len() > 2 && n.dot(&(p - poly[0])) >= s.r {
                continue;
            }
            let c = on_polygon(p, &poly, &n);
            let d2 = (p - c).norm_squared();
            if d2 < r2 && d2 > 0.0 {
                let d = d2.sqrt();
                if pts_is_b {
                    s.add(&c, p, d, 1.0, V3::zeros());
                } else {
                    s.add(p, &c, d, 1.0, V3::zeros());
                }
            }
        }
    }
}

/// Edge-edge sub-contacts of the near edges of A and B.
#[inline]
fn edge_edge(s: &mut Sums, a: &Posed, na: &Near, b: &Posed, nb: &Near) {
    let r2 = s.r * s.r;
    for (ea, ball_a) in &na.edges {
        let ea = a.topo.edges[*ea as usize];
        let (p0, p1) = (&a.v[ea[0] as usize], &a.v[ea[1] as usize]);
        let (la, da) = (p1 - p0, (p1 - p0).normalize());
        for (eb, ball_b) in &nb.edges {
            if apart(ball_a, ball_b, s.r) {
                continue;
            }
            let eb = b.topo.edges[*eb as usize];
            let (q0, q1) = (&b.v[eb[0] as usize], &b.v[eb[1] as usize]);
            // the segments are no nearer than their lines: |(p0 - q0).(a x b)| / |a x b|
            let c = la.cross(&(q1 - q0));
            let w = (p0 - q0).dot(&c);
            if w * w >= r2 * c.norm_squared() {
                continue;
            }
            let db = (q1 - q0).normalize();
            let cross = da.cross(&db);
            let s2 = cross.norm_squared();
            if s2 < 1e-24 {
                continue;
            }
            let (pa, pb) = segments(p0, p1, q0, q1);
            let d2 = (pb - pa).norm_squared();
            if d2 >= r2 || d2 == 0.0 {
                continue;
            }
            // sigma = s2 / (s2 + S0^2); d(s2)/d(theta_B) = 2 (da.db) (da x db)
            let k = S0 * S0;
            let sigma = s2 / (s2 + k);
            let dsigma = cross * (2.0 * da.dot(&db) * k / ((s2 + k) * (s2 + k)));
            s.add(&pa, &pb, d2.sqrt(), sigma, dsigma);
        }
    }
}

/// The contact of A and B, tried along the unit normal `n` (A to B), with `origin` a point
/// near both (the moments are taken about it); None when no sub-contact overlaps. The
/// returned arms are from `xa` and `xb`, the bodies' centres; `Geom::couple` is per unit
/// normal stiffness.
pub fn contact(a: &Posed, b: &Posed, n: &V3, xa: &V3, xb: &V3) -> Option<Geom> {
    let r = a.round + b.round;
    let top =
        a.v.iter()
            .map(|p| p.dot(n))
            .fold(f64::NEG_INFINITY, f64::max);
    let bottom = b.v.iter().map(|p| p.dot(n)).fold(f64::INFINITY, f64::min);
    let band = r - (bottom - top);
    if band <= 0.0 {
        return None;
    }
    in_band(a, b, n, top, bottom, band, xa, xb)
}

/// The contact of A and B from the features within `band` of A's top and B's bottom along n.
#[allow(clippy::too_many_arguments)]
fn in_band(
    a: &Posed,
    b: &Posed,
    n: &V3,
    top: f64,
    bottom: f64,
    band: f64,
    xa: &V3,
    xb: &V3,
) -> Option<Geom> {
    let r = a.round + b.round;
    let (mut na, mut nb) = (Near::new(), Near::new());
    na.fill(a, n, top, band, 1.0);
    nb.fill(b, n, bottom, band, -1.0);
    let origin = (xa + xb) * 0.5;
    let mut s = Sums {
        r,
        origin,
        s8: 0.0,
        wn: V3::zeros(),
        moment: V3::zeros(),
        wp: V3::zeros(),
        w: 0.0,
        twist: V3::zeros(),
    };
    vertex_face(&mut s, band, b, &nb, a, &na, true);
    vertex_face(&mut s, band, a, &na, b, &nb, false);
    edge_edge(&mut s, a, &na, b, &nb);
    if s.s8 <= 0.0 || s.w <= 0.0 {
        return None;
    }
    // delta_e = r s8^(1/8); force over k = delta_e sum (e_i / delta_e)^7 sigma_i n_i
    let norm = s.s8.powf(1.0 / VERTEX_NORM as f64);
    let delta = r * norm;
    let scale = r / norm.powi(VERTEX_NORM - 2);
    let f = s.wn * scale;
    let f_norm = f.norm();
    if f_norm <= 0.0 {
        return None;
    }
    let c = s.wp / s.w;
    // torque on B over k: scale (moment - twist) about the origin; the force through c
    // carries c x f of it
    let couple = (s.moment - s.twist) * scale - c.cross(&f);
    let c = c + origin;
    Some(Geom {
        n: f / f_norm,
        delta,
        gain: f_norm / delta,
        arm_a: c - xa,
        arm_b: c - xb,
        couple,
    })
}

#[cfg(test)]
mod tests {
    use super::super::template::{library, Template, TemplateSpec};
    use super::*;
    use crate::math::Rng;

    /// Culling is exact: along trial normals from the contact's own to half a radian off it,
    /// the contact is the one that takes every feature pair (an infinite band), for random
    /// pairs of sand grains at overlaps from 1 % to 150 % of the two roundings; and the
    /// tight normals do cull (fewer near vertices than all).
    #[test]
    fn culling_along_a_trial_normal_keeps_every_sub_contact() {
        let lib = library(&TemplateSpec {
            count: 6,
            vertices: [12, 20],
            aspect: [1.0, 0.8, 0.6],
            roughness: 0.1,
            rounding: 0.15,
            seed: 11,
        })
        .unwrap();
        let mut rng = Rng::new(4);
        let rot = |rng: &mut Rng| {
            UnitQuaternion::from_euler_angles(
                rng.range(0.0, 6.3),
                rng.range(0.0, 6.3),
                rng.range(0.0, 6.3),
            )
        };
        let (mut compared, mut culled) = (0, 0);
        for _ in 0..100 {
            let (ta, tb) = (
                &lib[rng.next_u64() as usize % 6],
                &lib[rng.next_u64() as usize % 6],
            );
            let (qa, qb) = (rot(&mut rng), rot(&mut rng));
            let dir = V3::new(
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            )
            .normalize();
            let world = |t: &Template, q: &UnitQuaternion<f64>, x: V3| -> Vec<V3> {
                t.vertices
                    .iter()
                    .map(|v| x + q.transform_vector(&(v * t.core)))
                    .collect()
            };
            let va = world(ta, &qa, V3::zeros());
            let a = Posed {
                topo: &ta.topo,
                v: &va,
                q: &qa,
                round: ta.rounding,
            };
            let all = |sep: f64| {
                let vb = world(tb, &qb, dir * sep);
                let b = Posed {
                    topo: &tb.topo,
                    v: &vb,
                    q: &qb,
                    round: tb.rounding,
                };
                in_band(
                    &a,
                    &b,
                    &dir,
                    0.0,
                    0.0,
                    f64::INFINITY,
                    &V3::zeros(),
                    &(dir * sep),
                )
            };
            // bisect for the separation of the target overlap
            let r = ta.rounding + tb.rounding;
            let target = r * rng.range(0.01, 1.5);
            let (mut lo, mut hi) = (0.0, 2.0 * (ta.bound + tb.bound));
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                match all(mid) {
                    Some(g) if g.delta > target => lo = mid,
                    _ => hi = mid,
                }
            }
            let Some(full) = all(hi) else { continue };
            let vb = world(tb, &qb, dir * hi);
            let b = Posed {
                topo: &tb.topo,
                v: &vb,
                q: &qb,
                round: tb.rounding,
            };
            for tilt in [0.0, 1e-3, 1e-2, 0.1, 0.5] {
                let side = full
                    .n
                    .cross(&V3::new(rng.range(-1.0, 1.0), 1.0, 0.3))
                    .normalize();
                let n = (full.n + side * tilt).normalize();
                let c = contact(&a, &b, &n, &V3::zeros(), &(dir * hi)).expect("a contact");
                let close = |x: &V3, y: &V3, scale: f64| (x - y).norm() <= 1e-12 * scale;
                assert!(
                    (c.delta - full.delta).abs() <= 1e-12 * full.delta,
                    "{c:?} {full:?}"
                );
                assert!((c.gain - full.gain).abs() <= 1e-12 * full.gain);
                assert!(close(&c.n, &full.n, 1.0) && close(&c.arm_a, &full.arm_a, ta.bound));
                assert!(close(
                    &c.couple,
                    &full.couple,
                    full.couple.norm() + full.delta
                ));
                compared += 1;
                let top = va
                    .iter()
                    .map(|p| p.dot(&n))
                    .fold(f64::NEG_INFINITY, f64::max);
                let bottom = vb.iter().map(|p| p.dot(&n)).fold(f64::INFINITY, f64::min);
                let band = r - (bottom - top);
                let mut near = Near::new();
                near.fill(&a, &n, top, band, 1.0);
                if tilt < 0.05 && near.verts.len() < va.len() {
                    culled += 1;
                }
            }
        }
        assert!(compared >= 400, "{compared} contacts compared");
        assert!(
            culled >= 250,
            "the tight normals culled only {culled} times"
        );
    }

    #[test]
    fn nearest_points_of_segments_and_polygons() {
        let (a, b) = segments(
            &V3::new(0.0, 0.0, 0.0),
            &V3::new(2.0, 0.0, 0.0),
            &V3::new(1.0, -1.0, 0.5),
            &V3::new(1.0, 1.0, 0.5),
        );
        assert!((a - V3::new(1.0, 0.0, 0.0)).norm() < 1e-15);
        assert!((b - V3::new(1.0, 0.0, 0.5)).norm() < 1e-15);
        // beyond an end
        let (a, b) = segments(
            &V3::zeros(),
            &V3::x(),
            &V3::new(3.0, 1.0, 0.0),
            &V3::new(3.0, 2.0, 0.0),
        );
        assert!((a - V3::x()).norm() < 1e-15 && (b - V3::new(3.0, 1.0, 0.0)).norm() < 1e-15);
        let square = [
            V3::new(0.0, 0.0, 0.0),
            V3::new(1.0, 0.0, 0.0),
            V3::new(1.0, 1.0, 0.0),
            V3::new(0.0, 1.0, 0.0),
        ];
        let z = V3::z();
        let inside = on_polygon(&V3::new(0.3, 0.6, 2.0), &square, &z);
        assert!((inside - V3::new(0.3, 0.6, 0.0)).norm() < 1e-15);
        let edge = on_polygon(&V3::new(1.5, 0.5, 1.0), &square, &z);
        assert!((edge - V3::new(1.0, 0.5, 0.0)).norm() < 1e-15);
        let corner = on_polygon(&V3::new(-1.0, -2.0, -1.0), &square, &z);
        assert!(corner.norm() < 1e-15);
    }
}
