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

use super::lanes::{Real, P3};
#[cfg(target_arch = "x86_64")]
use super::lanes::{F4, LANES};
use super::template::Topology;
use super::{MAX_VERTICES, VERTEX_NORM};
use crate::math::{bits, V3};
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

/// Most feature pairs a contact keeps for the next steps ([`Candidates`]).
pub const CANDIDATES: usize = 48;

/// The feature pairs of a contact nearer than a reach (r plus a skin) when they were found,
/// in the order the search visits them: vertex of B on face of A, vertex of A on face of B,
/// edge of A on edge of B. While no point of either body has moved by more than the skin
/// (relative to the other), every feature pair within r is among them, and summing them in
/// this order gives the search's sums bit for bit ([`contact_of`]).
///
/// The search visits the three kinds one after the other, so a pair is two feature indices
/// (`first << 8 | second`: faces, vertices and edges of a hull of at most `MAX_VERTICES`
/// vertices all count below 256) and the kinds are the runs `ids[..ends[0]]`,
/// `ids[ends[0]..ends[1]]`, `ids[ends[1]..n]`: 100 B (without the margins below), where a
/// kind in every id took 196 B that each listed pair carried through the pair pass
/// ([`super::PairCache`]).
///
/// Each kept pair also keeps how far beyond r it was, in 255ths of the skin (rounded down):
/// margin_k = floor(255 (d_k - r) / (reach - r)). A pair whose distance d_k was r + m beyond
/// can come within r only once the bodies' points have moved by m relative to each other, so
/// the sum skips it until then ([`contact_of`]): a pair beyond r adds nothing to the search's
/// sums either, so the skipped pairs change no bit, and a step sums only the pairs that can
/// touch, however wide the skin. With them a contact keeps 148 B; on coarse-4-poly they skip
/// 14 % of the kept pairs summed (9.5 of 11.0 million over 1,000 steps) and a fifth of the
/// branch mispredictions (reports/performance.md).
///
/// A contact with more pairs within the reach than there is room for keeps the first
/// `CANDIDATES` in the search's order and the least margin of the others (`cut`): those are
/// skipped by their margins for as long as the motion stays below it, so the kept pairs hold
/// for that part of the skin ([`Candidates::hold`]). On coarse-4-poly 20 deep contacts a step
/// overflowed and were searched at every step (reports/performance.md, twelfth sitting).
#[derive(Clone, Copy, Debug)]
pub struct Candidates {
    n: u8,
    ends: [u8; 2],
    /// The least margin of the pairs that did not fit; `u8::MAX` if all fitted (a kept
    /// margin is at most 254: the pairs lie within the reach).
    cut: u8,
    ids: [u16; CANDIDATES],
    margins: [u8; CANDIDATES],
}

impl Default for Candidates {
    fn default() -> Self {
        Candidates::NONE
    }
}

impl Candidates {
    /// No feature pair.
    pub const NONE: Candidates = Candidates {
        n: 0,
        ends: [0; 2],
        cut: u8::MAX,
        ids: [0; CANDIDATES],
        margins: [0; CANDIDATES],
    };

    /// No feature pair, the slots left as they are (they are read only below `n`).
    pub fn clear(&mut self) {
        (self.n, self.ends, self.cut) = (0, [0; 2], u8::MAX);
    }

    /// How far (m) the bodies' points may move relative to each other from where the pairs
    /// were found with reach r + `skin`, while the kept pairs hold every pair within r: the
    /// skin if every pair fitted; if some did not, the part of the skin below their least
    /// margin, cut / 255 of it less a relative 1e-6, so that [`margin_level`] of any motion
    /// below it stays below `cut` (the level adds 1e-9 of the skin); zero where a pair within r,
    /// or less than 1/255 of the skin beyond it, did not fit (`cut` 0).
    pub fn hold(&self, skin: f64) -> f64 {
        match self.cut {
            u8::MAX => skin,
            cut => skin * (f64::from(cut) / MARGIN_STEPS) * (1.0 - 1e-6),
        }
    }

    /// Keep a feature pair of `kind` that lies `margin` 255ths of the skin beyond r; kinds
    /// come in the search's order (never decreasing).
    #[inline(always)]
    fn push(&mut self, kind: u32, id: u16, margin: u8) {
        if (self.n as usize) < CANDIDATES {
            self.ids[self.n as usize] = id;
            self.margins[self.n as usize] = margin;
            self.n += 1;
            // the runs of the kinds before and at `kind` end here so far
            for end in &mut self.ends[kind as usize..] {
                *end = self.n;
            }
        } else {
            self.cut = self.cut.min(margin);
        }
    }

    /// No feature pair within the reach.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The kept pairs that may be within r after the bodies' points have moved by up to
    /// `moved` 255ths of the skin relative to each other (`margin <= moved`), as (kind, first
    /// feature, second feature), in the search's order.
    fn pairs(&self, moved: u8) -> impl Iterator<Item = (u32, usize, usize)> + '_ {
        let (e0, e1) = (self.ends[0] as usize, self.ends[1] as usize);
        let n = self.n as usize;
        self.ids[..n]
            .iter()
            .zip(&self.margins[..n])
            .enumerate()
            .filter(move |(_, (_, &margin))| margin <= moved)
            .map(move |(k, (&id, _))| {
                let kind = if k < e0 {
                    VERTEX_B_ON_FACE_A
                } else if k < e1 {
                    VERTEX_A_ON_FACE_B
                } else {
                    EDGE_ON_EDGE
                };
                (kind, (id >> 8) as usize, (id & 0xff) as usize)
            })
    }
}

/// Candidate kinds, in the order the search visits them.
const VERTEX_B_ON_FACE_A: u32 = 0;
const VERTEX_A_ON_FACE_B: u32 = 1;
const EDGE_ON_EDGE: u32 = 2;

/// A feature pair of one kind: the first feature (a face, or A's edge) and the second (a
/// vertex, or B's edge).
#[derive(Clone, Copy)]
struct Pair {
    kind: u32,
    id: u16,
}

#[inline(always)]
fn candidate(kind: u32, first: usize, second: usize) -> Pair {
    Pair {
        kind,
        id: (first as u16) << 8 | second as u16,
    }
}

/// Sums of the sub-contacts (overlaps relative to r, so that nothing underflows).
struct Sums<'c> {
    r: f64,
    /// Distance within which feature pairs are searched for and recorded (>= r).
    reach: f64,
    rec: Option<&'c mut Candidates>,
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

impl<'c> Sums<'c> {
    fn new(r: f64, reach: f64, rec: Option<&'c mut Candidates>, origin: V3) -> Self {
        Sums {
            r,
            reach,
            rec,
            origin,
            s8: 0.0,
            wn: V3::zeros(),
            moment: V3::zeros(),
            wp: V3::zeros(),
            w: 0.0,
            twist: V3::zeros(),
        }
    }

    /// Keep feature pair `id` at squared distance d2 if it is within the reach, with its
    /// margin beyond r in 255ths of the skin, rounded down and less a relative 1e-9 for the
    /// round-off of d (1e-16 relative), so that it never claims more than the pair had.
    #[inline(always)]
    fn record(&mut self, id: Pair, d2: f64) {
        if let Some(rec) = self.rec.as_deref_mut() {
            if d2 < self.reach * self.reach {
                let beyond = (d2.sqrt() - self.r) / (self.reach - self.r);
                // NaN (a reach of r: no skin) and negative both give margin 0
                let margin = (beyond * (1.0 - 1e-9) * MARGIN_STEPS).clamp(0.0, MARGIN_STEPS);
                rec.push(id.kind, id.id, margin as u8);
            }
        }
    }

    /// Vertex p against the face polygon `face` (indices into the world vertices `v`,
    /// outward normal n): a sub-contact if nearer than r, a candidate if nearer than the
    /// reach. A point at least the distance above the face's plane is at least that far from
    /// the face.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn vertex_on_face(&mut self, p: &V3, face: &[u16], v: &[V3], n: &V3, pts_is_b: bool, id: Pair) {
        let plane = if face.len() > 2 {
            n.dot(&(p - v[face[0] as usize]))
        } else {
            f64::NEG_INFINITY
        };
        if plane >= self.reach {
            return;
        }
        let c = on_polygon(p, face, v, n, plane);
        let d2 = (p - c).norm_squared();
        self.record(id, d2);
        if plane < self.r && d2 < self.r * self.r && d2 > 0.0 {
            let d = d2.sqrt();
            if pts_is_b {
                self.add(&c, p, d, 1.0, V3::zeros());
            } else {
                self.add(p, &c, d, 1.0, V3::zeros());
            }
        }
    }

    /// Edge p0-p1 of A (along la, unit da) against edge q0-q1 of B: a sub-contact weighted by
    /// the angle if nearer than r, a candidate if nearer than the reach (and always when
    /// they are parallel now: they may not be at the next step).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn edge_on_edge(&mut self, p0: &V3, p1: &V3, la: &V3, da: &V3, q0: &V3, q1: &V3, id: Pair) {
        // the segments are no nearer than their lines: |(p0 - q0).(a x b)| / |a x b|
        let c = la.cross(&(q1 - q0));
        let w = (p0 - q0).dot(&c);
        let (w2, c2) = (w * w, c.norm_squared());
        if w2 >= self.reach * self.reach * c2 {
            return;
        }
        let db = (q1 - q0).normalize();
        let cross = da.cross(&db);
        let s2 = cross.norm_squared();
        if s2 < 1e-24 {
            self.record(id, 0.0);
            return;
        }
        let (pa, pb) = segments(&p0.into(), &p1.into(), &q0.into(), &q1.into());
        let d2 = (pb - pa).norm_squared();
        self.record(id, d2);
        let r2 = self.r * self.r;
        if w2 >= r2 * c2 || d2 >= r2 || d2 == 0.0 {
            return;
        }
        let (sigma, dsigma) = angle_weight(&da.into(), &P3::from(&db), &P3::from(&cross), s2);
        self.add(&pa.into(), &pb.into(), d2.sqrt(), sigma, dsigma.into());
    }

    /// The edge-edge sub-contacts of the pairs of `batch`, evaluated together, as
    /// [`Sums::edge_on_edge`] finds each (with the reach r, recording nothing: the kept sums'
    /// case), added in lane order: each lane runs edge_on_edge's formulas through every step
    /// and the tests that would have returned early keep it out of the sums, so the sums get
    /// the bits the pairs one at a time give ([`super::lanes`]). Only in code built for AVX.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn edge_lanes(&mut self, batch: &EdgeBatch) {
        let n = batch.ends.len();
        let first = batch.ends[0];
        let end = |k: usize| {
            let at = |i: usize| batch.ends.get(i).unwrap_or(&first)[k];
            P3::gather([at(0), at(1), at(2), at(3)])
        };
        let (p0, p1, q0, q1) = (end(0), end(1), end(2), end(3));
        let r = F4::splat(self.r);
        let (la, lb) = (p1 - p0, q1 - q0);
        let c = la.cross(&lb);
        let w = (p0 - q0).dot(&c);
        let (w2, c2) = (w * w, c.norm_squared());
        let (da, db) = (la.normalize(), lb.normalize());
        let cross = da.cross(&db);
        let s2 = cross.norm_squared();
        let (pa, pb) = segments(&p0, &p1, &q0, &q1);
        let d2 = (pb - pa).norm_squared();
        let (sigma, dsigma) = angle_weight(&da, &db, &cross, s2);
        let t = terms(
            &pa,
            &pb,
            d2.sqrt(),
            sigma,
            &dsigma,
            r,
            &P3::splat(&self.origin),
        );
        let r2 = r * r;
        let skip = w2.ge(r2 * c2)
            | s2.lt(F4::splat(1e-24))
            | d2.ge(r2)
            | d2.eq(F4::splat(0.0))
            | t.e.lt(F4::splat(1e-30));
        let t = t.store();
        for i in 0..n {
            if skip & (1 << i) == 0 {
                self.take(&t.lane(i));
            }
        }
    }

    /// The contact of the sums: None when no sub-contact overlaps. The returned arms are
    /// from `xa` and `xb`, the bodies' centres; `Geom::couple` is per unit normal stiffness.
    fn finish(self, xa: &V3, xb: &V3) -> Option<Geom> {
        let (s, r, origin) = (&self, self.r, self.origin);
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

    /// A sub-contact at distance d between A's point `pa` and B's point `pb` (n from A to B),
    /// weighted by sigma, whose derivative with respect to B's rotation is `dsigma`.
    #[inline]
    fn add(&mut self, pa: &V3, pb: &V3, d: f64, sigma: f64, dsigma: V3) {
        let (pa, pb, origin) = (pa.into(), pb.into(), (&self.origin).into());
        let t = terms(&pa, &pb, d, sigma, &(&dsigma).into(), self.r, &origin);
        if t.e < 1e-30 {
            return;
        }
        self.take(&t);
    }

    /// Add one sub-contact's terms.
    #[inline(always)]
    fn take(&mut self, t: &Terms<f64>) {
        self.s8 += t.s8;
        self.wn += V3::from(t.wn);
        self.moment += V3::from(t.moment);
        self.wp += V3::from(t.wp);
        self.w += t.w;
        self.twist += V3::from(t.twist);
    }
}

/// What one sub-contact adds to the sums ([`Sums`]), for a number or for lanes.
struct Terms<T> {
    /// e = sigma (1 - d / r)
    e: T,
    s8: T,
    wn: P3<T>,
    moment: P3<T>,
    wp: P3<T>,
    w: T,
    twist: P3<T>,
}

/// [`Terms`] of four lanes, stored: each term's lanes in a row.
#[cfg(target_arch = "x86_64")]
struct StoredTerms {
    e: [f64; LANES],
    s8: [f64; LANES],
    w: [f64; LANES],
    wn: [V3; LANES],
    moment: [V3; LANES],
    wp: [V3; LANES],
    twist: [V3; LANES],
}

#[cfg(target_arch = "x86_64")]
impl Terms<F4> {
    #[inline(always)]
    fn store(&self) -> StoredTerms {
        StoredTerms {
            e: self.e.store(),
            s8: self.s8.store(),
            w: self.w.store(),
            wn: self.wn.store(),
            moment: self.moment.store(),
            wp: self.wp.store(),
            twist: self.twist.store(),
        }
    }
}

#[cfg(target_arch = "x86_64")]
impl StoredTerms {
    /// Lane `i`'s terms.
    #[inline(always)]
    fn lane(&self, i: usize) -> Terms<f64> {
        Terms {
            e: self.e[i],
            s8: self.s8[i],
            wn: (&self.wn[i]).into(),
            moment: (&self.moment[i]).into(),
            wp: (&self.wp[i]).into(),
            w: self.w[i],
            twist: (&self.twist[i]).into(),
        }
    }
}

/// The terms of a sub-contact at distance d between A's point `pa` and B's point `pb` (n from
/// A to B, the moments about `origin`), weighted by sigma, whose derivative with respect to
/// B's rotation is `dsigma`: with e = sigma (1 - d / r) and w = e^7 sigma, e^8, w n,
/// w (p - origin) x n, w (p - origin), w and e^7 (1 - d / r) r dsigma, p the midpoint.
#[inline(always)]
fn terms<T: Real>(
    pa: &P3<T>,
    pb: &P3<T>,
    d: T,
    sigma: T,
    dsigma: &P3<T>,
    r: T,
    origin: &P3<T>,
) -> Terms<T> {
    let gap = T::splat(1.0) - d / r;
    let e = sigma * gap;
    let n = (*pb - *pa) / d;
    // e^(VERTEX_NORM - 1) = e^7 as the compiler expands `powi(e, 7)`: (e e^2) (e^2 e^2)
    const _: () = assert!(VERTEX_NORM == 8);
    let e2 = e * e;
    let e7 = e * e2 * (e2 * e2);
    let w = e7 * sigma;
    let p = (*pa + *pb) * T::splat(0.5) - *origin;
    Terms {
        e,
        s8: e7 * e,
        wn: n * w,
        moment: p.cross(&n) * w,
        wp: p * w,
        w,
        twist: *dsigma * (e7 * gap * r),
    }
}

/// The angle weight of an edge-edge sub-contact, sigma = s2 / (s2 + S0^2), and its derivative
/// with respect to B's rotation, from the edges' unit directions, their cross product and its
/// squared length s2: d(s2)/d(theta_B) = 2 (da.db) (da x db).
#[inline(always)]
fn angle_weight<T: Real>(da: &P3<T>, db: &P3<T>, cross: &P3<T>, s2: T) -> (T, P3<T>) {
    let k = T::splat(S0 * S0);
    let sigma = s2 / (s2 + k);
    let dsigma = *cross * (T::splat(2.0) * da.dot(db) * k / ((s2 + k) * (s2 + k)));
    (sigma, dsigma)
}

/// Kept edge-edge pairs gathered to be evaluated together ([`Sums::edge_lanes`]): A's edge
/// p0-p1 and B's edge q0-q1 of each pair, as `[p0, p1, q0, q1]`; the lanes past the last
/// pair evaluate the first again (their results are not taken).
#[cfg(target_arch = "x86_64")]
struct EdgeBatch<'v> {
    ends: ArrayVec<[&'v V3; 4], LANES>,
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

/// Nearest point to p of the convex polygon `face` (indices into the world vertices `v`,
/// counter-clockwise about the outward normal `n`; one vertex: a point, two: a segment),
/// `plane` being p's height above the polygon's plane, n . (p - v[face[0]]) (read only for a
/// polygon: its caller has it already, and the same product gives the same bits).
/// Read in place, where each vertex-face pair used to copy its face's vertices out first (a
/// step of reports/performance.md's third sitting, measured with the pair cache's layout).
#[inline]
fn on_polygon(p: &V3, face: &[u16], v: &[V3], n: &V3, plane: f64) -> V3 {
    let at = |k: usize| &v[face[k] as usize];
    match face.len() {
        1 => return *at(0),
        2 => return on_segment(p, at(0), at(1)),
        _ => {}
    }
    let q = p - n * plane;
    let mut best: Option<(f64, V3)> = None;
    for k in 0..face.len() {
        let (a, b) = (at(k), at((k + 1) % face.len()));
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

/// Nearest points of segments p0-p1 and q0-q1 (Ericson 2005, 5.1.9), with selects for its
/// branches so that lanes take them too: s on A's segment from the lines' nearest points
/// (0 for parallel lines), t on B's from s; where t falls outside [0, 1] it is clamped and s
/// found again from that end.
#[inline(always)]
fn segments<T: Real>(p0: &P3<T>, p1: &P3<T>, q0: &P3<T>, q1: &P3<T>) -> (P3<T>, P3<T>) {
    let (d1, d2, r) = (*p1 - *p0, *q1 - *q0, *p0 - *q0);
    let (a, e, f) = (d1.norm_squared(), d2.norm_squared(), d2.dot(&r));
    let c = d1.dot(&r);
    let b = d1.dot(&d2);
    let denom = a * e - b * b;
    let (zero, one) = (T::splat(0.0), T::splat(1.0));
    let s = denom.if_gt(zero, ((b * f - c * e) / denom).clamp_unit(), zero);
    let t = (b * s + f) / e;
    let s = t.if_lt(
        zero,
        (-c / a).clamp_unit(),
        t.if_gt(one, ((b - c) / a).clamp_unit(), s),
    );
    (*p0 + d1 * s, *q0 + d2 * t.clamp_unit())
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

// a kept feature pair is two feature indices of a byte each (`Candidates`); the faces are
// the bits of a u128 (`Near::faces`), at most 2 V - 4 of them
const _: () = assert!(MAX_EDGES < 256 && 2 * MAX_VERTICES - 4 <= 128);
// and the vertices in the band are the bits of a u64 (`Near::fill`)
const _: () = assert!(MAX_VERTICES <= 64);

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

    /// Project the vertices of `body` on `n` (kept in `depth` until [`Near::fill`] makes them
    /// depths), and return their extreme by `pick` (`f64::max`: the top, `f64::min`: the
    /// bottom): the projections are made once a contact, for its band and its depths.
    #[inline]
    fn project(&mut self, body: &Posed, n: &V3, pick: fn(f64, f64) -> f64, from: f64) -> f64 {
        self.depth.clear();
        self.depth.extend(body.v.iter().map(|p| p.dot(n)));
        self.depth.iter().copied().fold(from, pick)
    }

    /// Fill with the vertices of `body` within `band` of the extreme `at` along the normal
    /// the vertices were projected on ([`Near::project`]; `sign` +1: at the top, -1: at the
    /// bottom). In place: the table holds up to 8 kB, and returning it by value copied it
    /// twice a contact (`memmove`, 6.5 % of a polyhedron run).
    #[inline]
    fn fill(&mut self, body: &Posed, at: f64, band: f64, sign: f64) {
        let o = self;
        o.verts.clear();
        o.faces = 0;
        o.edges.clear();
        // which vertices and edges are in the band, as bits first (no branch on a depth),
        // then taken in index order: a depth is on either side of the band by chance, and
        // branching on each was a fifth of a search's branch mispredictions (cachegrind)
        let mut near = 0u64;
        for (k, d) in o.depth.iter_mut().enumerate() {
            let depth = sign * (at - *d);
            *d = depth;
            near |= ((depth <= band) as u64) << k;
        }
        for k in bits(near) {
            o.verts.push(k as u8);
            o.faces |= body.topo.vertex_faces[k];
        }
        let mut edges = [0u64; MAX_EDGES.div_ceil(64)];
        for (k, e) in body.topo.edges.iter().enumerate() {
            let (t0, t1) = (o.depth[e[0] as usize], o.depth[e[1] as usize]);
            edges[k / 64] |= ((t0.min(t1) <= band) as u64) << (k % 64);
        }
        for (word, &w) in edges.iter().enumerate() {
            for k in bits(w).map(|b| 64 * word + b) {
                let e = body.topo.edges[k];
                let (t0, t1) = (o.depth[e[0] as usize], o.depth[e[1] as usize]);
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
    let kind = if pts_is_b {
        VERTEX_B_ON_FACE_A
    } else {
        VERTEX_A_ON_FACE_B
    };
    let mut todo = fnear.faces;
    while todo != 0 {
        let f = todo.trailing_zeros() as usize;
        todo &= todo - 1;
        let ids = faces.topo.face(f);
        let ball = fnear.face_ball(faces, ids, band);
        let mut n = None;
        for &k in pn.verts() {
            let p = &pts.v[k as usize];
            if apart(&Ball { c: *p, r: 0.0 }, &ball, s.reach) {
                continue;
            }
            let n = n.get_or_insert_with(|| faces.q.transform_vector(&faces.topo.normals[f]));
            let id = candidate(kind, f, k as usize);
            s.vertex_on_face(p, ids, faces.v, n, pts_is_b, id);
        }
    }
}

/// Edge-edge sub-contacts of the near edges of A and B.
#[inline]
fn edge_edge(s: &mut Sums, a: &Posed, na: &Near, b: &Posed, nb: &Near) {
    for (ka, ball_a) in &na.edges {
        let ea = a.topo.edges[*ka as usize];
        let (p0, p1) = (&a.v[ea[0] as usize], &a.v[ea[1] as usize]);
        let (la, da) = (p1 - p0, (p1 - p0).normalize());
        for (kb, ball_b) in &nb.edges {
            if apart(ball_a, ball_b, s.reach) {
                continue;
            }
            let eb = b.topo.edges[*kb as usize];
            let (q0, q1) = (&b.v[eb[0] as usize], &b.v[eb[1] as usize]);
            let id = candidate(EDGE_ON_EDGE, *ka as usize, *kb as usize);
            s.edge_on_edge(p0, p1, &la, &da, q0, q1, id);
        }
    }
}

/// The contact of A and B, tried along the unit normal `n` (A to B), with the bodies'
/// centres `xa` and `xb` (the moments are taken about their midpoint); None when no
/// sub-contact overlaps. The returned arms are from `xa` and `xb`; `Geom::couple` is per unit
/// normal stiffness.
pub fn contact(a: &Posed, b: &Posed, n: &V3, xa: &V3, xb: &V3) -> Option<Geom> {
    contact_recorded(a, b, n, xa, xb, a.round + b.round, None)
}

/// [`contact`], searching every feature pair within `reach` (>= the two roundings) and
/// recording them in `rec` ([`Candidates`]); the contact is the same whatever the reach.
pub fn contact_recorded(
    a: &Posed,
    b: &Posed,
    n: &V3,
    xa: &V3,
    xb: &V3,
    reach: f64,
    rec: Option<&mut Candidates>,
) -> Option<Geom> {
    let (mut na, mut nb) = (Near::new(), Near::new());
    let top = na.project(a, n, f64::max, f64::NEG_INFINITY);
    let bottom = nb.project(b, n, f64::min, f64::INFINITY);
    let band = reach - (bottom - top);
    if band <= 0.0 {
        return None;
    }
    na.fill(a, top, band, 1.0);
    nb.fill(b, bottom, band, -1.0);
    in_band(a, &na, b, &nb, band, xa, xb, reach, rec)
}

/// The contact of A and B from their features within `band` of A's top and B's bottom
/// (`na`, `nb`).
#[allow(clippy::too_many_arguments)]
fn in_band(
    a: &Posed,
    na: &Near,
    b: &Posed,
    nb: &Near,
    band: f64,
    xa: &V3,
    xb: &V3,
    reach: f64,
    rec: Option<&mut Candidates>,
) -> Option<Geom> {
    let mut s = Sums::new(a.round + b.round, reach, rec, (xa + xb) * 0.5);
    vertex_face(&mut s, band, b, nb, a, na, true);
    vertex_face(&mut s, band, a, na, b, nb, false);
    edge_edge(&mut s, a, na, b, nb);
    s.finish(xa, xb)
}

/// Steps of a kept pair's margin over the skin ([`Candidates`]).
const MARGIN_STEPS: f64 = 255.0;

/// The largest margin (255ths of `skin`) a kept pair may have and still be within r after the
/// bodies' points have moved by `moved` relative to each other: a pair of margin m is beyond r
/// while m skin / 255 > moved, that is while m > floor(moved 255 / skin); a relative 1e-9 of
/// the skin more for the round-off.
fn margin_level(moved: f64, skin: f64) -> u8 {
    ((moved / skin + 1e-9) * MARGIN_STEPS).clamp(0.0, MARGIN_STEPS) as u8
}

/// The contact of A and B from the feature pairs in `cands` alone, in their order, after the
/// bodies' points have moved by at most `moved` (m) relative to each other since the pairs
/// were found with reach r + `skin`: the search's contact bit for bit while the candidates
/// hold every feature pair within r ([`Candidates`]). The pairs whose margin beyond r exceeds
/// `moved` are skipped: they are still beyond r.
pub fn contact_of(
    a: &Posed,
    b: &Posed,
    xa: &V3,
    xb: &V3,
    cands: &Candidates,
    moved: f64,
    skin: f64,
) -> Option<Geom> {
    let q = KeptQuery {
        a,
        b,
        xa,
        xb,
        cands,
        moved,
        skin,
    };
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX, the one feature the function is built for.
        return unsafe { kept_sum_avx(&q) };
    }
    kept_sum::<false>(&q)
}

/// [`contact_of`]'s arguments.
struct KeptQuery<'q, 'p> {
    a: &'q Posed<'p>,
    b: &'q Posed<'p>,
    xa: &'q V3,
    xb: &'q V3,
    cands: &'q Candidates,
    moved: f64,
    skin: f64,
}

/// [`kept_sum`] built for AVX, whose registers hold the four lanes of an edge batch (the same
/// IEEE operations as SSE2's two-lane ones; no FMA).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn kept_sum_avx(q: &KeptQuery) -> Option<Geom> {
    kept_sum::<true>(q)
}

/// [`contact_of`]'s sum: the vertex-face pairs one at a time, then the edge-edge pairs (the
/// last run of the candidates, so the sums' order is kept), in batches of four lanes where
/// `IN_LANES` (code built for AVX), one at a time where not.
#[inline(always)]
fn kept_sum<const IN_LANES: bool>(q: &KeptQuery) -> Option<Geom> {
    let KeptQuery {
        a,
        b,
        xa,
        xb,
        cands,
        moved,
        skin,
    } = *q;
    let r = a.round + b.round;
    let mut s = Sums::new(r, r, None, (xa + xb) * 0.5);
    #[cfg(target_arch = "x86_64")]
    let mut batch = EdgeBatch {
        ends: ArrayVec::new(),
    };
    for (kind, first, second) in cands.pairs(margin_level(moved, skin)) {
        match kind {
            EDGE_ON_EDGE => {
                let (ea, eb) = (a.topo.edges[first], b.topo.edges[second]);
                let (p0, p1) = (&a.v[ea[0] as usize], &a.v[ea[1] as usize]);
                let (q0, q1) = (&b.v[eb[0] as usize], &b.v[eb[1] as usize]);
                #[cfg(target_arch = "x86_64")]
                if IN_LANES {
                    batch.ends.push([p0, p1, q0, q1]);
                    if batch.ends.is_full() {
                        s.edge_lanes(&batch);
                        batch.ends.clear();
                    }
                    continue;
                }
                let (la, da) = (p1 - p0, (p1 - p0).normalize());
                let id = candidate(kind, first, second);
                s.edge_on_edge(p0, p1, &la, &da, q0, q1, id);
            }
            kind => {
                let id = candidate(kind, first, second);
                let pts_is_b = kind == VERTEX_B_ON_FACE_A;
                let (pts, faces) = if pts_is_b { (b, a) } else { (a, b) };
                let n = faces.q.transform_vector(&faces.topo.normals[first]);
                let face = faces.topo.face(first);
                s.vertex_on_face(&pts.v[second], face, faces.v, &n, pts_is_b, id);
            }
        }
    }
    #[cfg(target_arch = "x86_64")]
    if IN_LANES && !batch.ends.is_empty() {
        s.edge_lanes(&batch);
    }
    s.finish(xa, xb)
}

#[cfg(test)]
mod tests {
    use super::super::template::{library, Template, TemplateSpec};
    use super::*;
    use crate::math::Rng;

    /// Six sand-grain templates (12-20 vertices, rounding 0.15).
    fn sand() -> Vec<Template> {
        library(&TemplateSpec::sand(6, 11)).unwrap()
    }

    fn rot(rng: &mut Rng) -> UnitQuaternion<f64> {
        UnitQuaternion::from_euler_angles(
            rng.range(0.0, 6.3),
            rng.range(0.0, 6.3),
            rng.range(0.0, 6.3),
        )
    }

    fn unit(rng: &mut Rng) -> V3 {
        V3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        )
        .normalize()
    }

    /// Two templates of `lib`, two orientations and a unit direction, all at random.
    fn random_pair<'a>(
        rng: &mut Rng,
        lib: &'a [Template],
    ) -> (
        &'a Template,
        &'a Template,
        UnitQuaternion<f64>,
        UnitQuaternion<f64>,
        V3,
    ) {
        let (ta, tb) = (
            &lib[rng.next_u64() as usize % lib.len()],
            &lib[rng.next_u64() as usize % lib.len()],
        );
        (ta, tb, rot(rng), rot(rng), unit(rng))
    }

    fn posed<'a>(t: &'a Template, v: &'a [V3], q: &'a UnitQuaternion<f64>) -> Posed<'a> {
        Posed {
            topo: &t.topo,
            v,
            q,
            round: t.rounding,
        }
    }

    /// World vertices of template t's core at x, turned by q.
    fn world(t: &Template, q: &UnitQuaternion<f64>, x: V3) -> Vec<V3> {
        t.vertices
            .iter()
            .map(|v| x + q.transform_vector(&(v * t.core)))
            .collect()
    }

    /// Culling is exact: along trial normals from the contact's own to half a radian off it,
    /// the contact is the one that takes every feature pair (an infinite band), for random
    /// pairs of sand grains at overlaps from 1 % to 150 % of the two roundings; and the
    /// tight normals do cull (fewer near vertices than all).
    #[test]
    fn culling_along_a_trial_normal_keeps_every_sub_contact() {
        let lib = sand();
        let mut rng = Rng::new(4);
        let (mut compared, mut culled) = (0, 0);
        for _ in 0..100 {
            let (ta, tb, qa, qb, dir) = random_pair(&mut rng, &lib);
            let va = world(ta, &qa, V3::zeros());
            let a = posed(ta, &va, &qa);
            let all = |sep: f64| {
                let vb = world(tb, &qb, dir * sep);
                let b = posed(tb, &vb, &qb);
                let (mut na, mut nb) = (Near::new(), Near::new());
                na.project(&a, &dir, f64::max, 0.0);
                nb.project(&b, &dir, f64::min, 0.0);
                na.fill(&a, 0.0, f64::INFINITY, 1.0);
                nb.fill(&b, 0.0, f64::INFINITY, -1.0);
                let r = a.round + b.round;
                in_band(
                    &a,
                    &na,
                    &b,
                    &nb,
                    f64::INFINITY,
                    &V3::zeros(),
                    &(dir * sep),
                    r,
                    None,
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
            let b = posed(tb, &vb, &qb);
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
                let (mut near, mut below) = (Near::new(), Near::new());
                let top = near.project(&a, &n, f64::max, f64::NEG_INFINITY);
                let bottom = below.project(&b, &n, f64::min, f64::INFINITY);
                let band = r - (bottom - top);
                near.fill(&a, top, band, 1.0);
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

    /// What [`compare_kept_with_search`] counted.
    #[derive(Debug, Default)]
    struct KeptCounts {
        compared: usize,
        /// of them kept for less than the skin: more pairs within the reach than room
        partly: usize,
        touching: usize,
        /// touching contacts the motion changed
        moved: usize,
        kept_pairs: usize,
        summed_pairs: usize,
    }

    /// For 300 random pairs of sand grains at overlaps from 0 to 150 % of r and at separations
    /// just beyond r (where the contact appears): the feature pairs a contact records within
    /// r (1 + skin) give the search's contact bit for bit after B has moved every point by
    /// less than what they hold for ([`Candidates::hold`]: skin r, or less where pairs did not
    /// fit) by a random turn and shift, summing only the pairs whose margin the motion's bound
    /// can cross; both the lanes' sum (where the CPU has AVX) and the one-at-a-time sum.
    fn compare_kept_with_search(skin: f64, seed: u64) -> KeptCounts {
        let lib = sand();
        let mut rng = Rng::new(seed);
        let mut n = KeptCounts::default();
        for _ in 0..300 {
            let (ta, tb, qa, qb, dir) = random_pair(&mut rng, &lib);
            let r = ta.rounding + tb.rounding;
            let va = world(ta, &qa, V3::zeros());
            let a = posed(ta, &va, &qa);
            // the separation where the support gap along dir is r (1 - overlap)
            let top = va
                .iter()
                .map(|p| p.dot(&dir))
                .fold(f64::NEG_INFINITY, f64::max);
            let low = world(tb, &qb, V3::zeros())
                .iter()
                .map(|p| p.dot(&dir))
                .fold(f64::INFINITY, f64::min);
            let sep = top - low + r * (1.0 - rng.range(-0.05, 1.5));
            let xb = dir * sep;
            let vb = world(tb, &qb, xb);
            let b = posed(tb, &vb, &qb);
            let mut kept = Candidates::default();
            let found = contact_recorded(
                &a,
                &b,
                &dir,
                &V3::zeros(),
                &xb,
                (1.0 + skin) * r,
                Some(&mut kept),
            );
            let plain = contact(&a, &b, &dir, &V3::zeros(), &xb);
            assert_eq!(
                format!("{found:?}"),
                format!("{plain:?}"),
                "the reach changes no contact"
            );
            let hold = kept.hold(skin * r);
            if hold == 0.0 {
                // pairs within r (or 1/255 of the skin beyond it) did not fit
                continue;
            }
            // B turned by phi about a random axis and shifted: each point moves by at most
            // |shift| + 2 sin(phi / 2) |arm| < hold
            let bound = tb.bound;
            let phi = rng.range(0.0, 0.45 * hold / bound);
            let turn = UnitQuaternion::from_axis_angle(
                &nalgebra::Unit::new_normalize(unit(&mut rng)),
                phi,
            );
            let shift = unit(&mut rng) * rng.range(0.0, 0.45 * hold);
            let (qb2, xb2) = (turn * qb, xb + shift);
            let vb2 = world(tb, &qb2, xb2);
            let b2 = posed(tb, &vb2, &qb2);
            let search = contact(&a, &b2, &dir, &V3::zeros(), &xb2);
            let travel = shift.norm() + phi * bound;
            let from_kept = contact_of(&a, &b2, &V3::zeros(), &xb2, &kept, travel, skin * r);
            assert_eq!(format!("{search:?}"), format!("{from_kept:?}"));
            // the sum one pair at a time (a CPU without AVX) is the same too
            let one_at_a_time = kept_sum::<false>(&KeptQuery {
                a: &a,
                b: &b2,
                xa: &V3::zeros(),
                xb: &xb2,
                cands: &kept,
                moved: travel,
                skin: skin * r,
            });
            assert_eq!(format!("{search:?}"), format!("{one_at_a_time:?}"));
            n.compared += 1;
            n.partly += (hold < skin * r) as usize;
            n.kept_pairs += kept.n as usize;
            n.summed_pairs += kept.pairs(margin_level(travel, skin * r)).count();
            if search.is_some() {
                n.touching += 1;
                if format!("{search:?}") != format!("{plain:?}") {
                    n.moved += 1;
                }
            }
        }
        n
    }

    /// [`compare_kept_with_search`] at a skin of 0.02: most contacts fit, most of them touch,
    /// the motion changes them, and the margins do skip pairs.
    #[test]
    fn kept_feature_pairs_give_the_search_contact_within_the_skin() {
        let n = compare_kept_with_search(0.02, 9);
        // measured (2026-12-17): 236 of 300 fit (the deepest overlaps hold more than
        // CANDIDATES pairs within r and 1/255 of the skin), 136 of them touch, and the motion changes all 136
        // contacts; 3,183 of the 3,242 kept pairs are summed (the motion is up to 0.9 skins)
        assert!(n.compared >= 200, "{n:?}");
        assert!(n.summed_pairs < n.kept_pairs, "{n:?}");
        assert!(n.touching >= 100 && n.moved * 10 >= n.touching * 9, "{n:?}");
    }

    /// [`compare_kept_with_search`] at a skin of 0.6, where many shallow contacts have more
    /// pairs within the reach than room and are kept for part of the skin.
    #[test]
    fn a_contact_that_overflows_is_kept_for_part_of_the_skin() {
        let n = compare_kept_with_search(0.6, 10);
        // measured (2026-12-18): 131 compared, 27 of them kept for part of the skin, 48
        // touching, all changed by the motion; 1,365 of the 3,771 kept pairs summed
        assert!(n.partly >= 20, "{n:?}");
        assert!(n.touching >= 40 && n.moved * 10 >= n.touching * 9, "{n:?}");
    }

    #[test]
    fn nearest_points_of_segments_and_polygons() {
        let segments = |p0: &V3, p1: &V3, q0: &V3, q1: &V3| {
            let (a, b) = segments(&p0.into(), &p1.into(), &q0.into(), &q1.into());
            (V3::from(a), V3::from(b))
        };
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
        let (z, face) = (V3::z(), [0, 1, 2, 3]);
        let near = |p: V3| on_polygon(&p, &face, &square, &z, z.dot(&(p - square[0])));
        let inside = near(V3::new(0.3, 0.6, 2.0));
        assert!((inside - V3::new(0.3, 0.6, 0.0)).norm() < 1e-15);
        let edge = near(V3::new(1.5, 0.5, 1.0));
        assert!((edge - V3::new(1.0, 0.5, 0.0)).norm() < 1e-15);
        let corner = near(V3::new(-1.0, -2.0, -1.0));
        assert!(corner.norm() < 1e-15);
    }
}
