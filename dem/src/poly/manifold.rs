//! Contact point of two touching hulls: the centre of the contact patch.
//!
//! EPA returns the penetration depth, the normal and one witness point on each hull; for two
//! faces pressed together the witnesses are an arbitrary pair of points of the patch, and a
//! force applied there has a lever arm the contact does not have (two aligned cubes hitting
//! face to face would start to spin). The patch is found from the hulls' features: the
//! vertices of each hull within the penetration depth of its extreme along the normal (a
//! vertex, an edge or a face), projected on the contact plane and intersected: a vertex acts
//! at itself; an edge against a face at the middle of the part of the edge inside the face; a
//! face against a face at the centroid of their overlap polygon (Sutherland-Hodgman). Edge
//! against edge is a point contact, where the witness midpoint is already right. This is the
//! centroid of the overlap volume of the reference for the small overlaps of a DEM, computed
//! without clipping polyhedra. Everything lives on the stack (no allocation per contact).

use crate::math::V3;

/// Most feature vertices considered on one hull (a face of these hulls has 3 to 8).
const MAX_FEATURE: usize = 12;
/// Most vertices of a clipped polygon.
const MAX_POLY: usize = 2 * MAX_FEATURE + 4;

type V2 = [f64; 2];

/// Up to `MAX_FEATURE` points on the contact plane.
struct Feature {
    p: [V2; MAX_FEATURE],
    n: usize,
}

impl Feature {
    /// Vertices `world` (iterator of world points) whose height along `dir` is within `depth`
    /// of the largest, in plane coordinates (t1, t2).
    fn collect(pts: &[V3], dir: &V3, depth: f64, t1: &V3, t2: &V3) -> Option<Feature> {
        let top = pts
            .iter()
            .map(|p| p.dot(dir))
            .fold(f64::NEG_INFINITY, f64::max);
        let mut f = Feature {
            p: [[0.0; 2]; MAX_FEATURE],
            n: 0,
        };
        for p in pts {
            if p.dot(dir) >= top - depth {
                if f.n == MAX_FEATURE {
                    return None;
                }
                f.p[f.n] = [p.dot(t1), p.dot(t2)];
                f.n += 1;
            }
        }
        Some(f)
    }

    /// The points as a counter-clockwise convex polygon (gift wrapping; a handful of points).
    fn hull(&self, out: &mut [V2; MAX_POLY]) -> usize {
        let pts = &self.p[..self.n];
        let start = (0..self.n)
            .min_by(|&a, &b| {
                pts[a][0]
                    .total_cmp(&pts[b][0])
                    .then(pts[a][1].total_cmp(&pts[b][1]))
            })
            .unwrap_or(0);
        let mut m = 0;
        let mut cur = start;
        loop {
            out[m] = pts[cur];
            m += 1;
            let mut next = (cur + 1) % self.n;
            for k in 0..self.n {
                if cross(&pts[cur], &pts[next], &pts[k]) < 0.0 {
                    next = k;
                }
            }
            cur = next;
            if cur == start || m == MAX_POLY || m == self.n {
                break;
            }
        }
        m
    }
}

/// z of (b - a) x (c - a): > 0 when c is left of a -> b.
#[inline]
fn cross(a: &V2, b: &V2, c: &V2) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// Clip the convex polygon `poly` (len n) by the half-plane left of a -> b, into `out`.
fn clip(poly: &[V2], a: &V2, b: &V2, out: &mut [V2; MAX_POLY]) -> usize {
    let mut m = 0;
    for k in 0..poly.len() {
        let (p, q) = (&poly[k], &poly[(k + 1) % poly.len()]);
        let (sp, sq) = (cross(a, b, p), cross(a, b, q));
        if sp >= 0.0 && m < MAX_POLY {
            out[m] = *p;
            m += 1;
        }
        if (sp >= 0.0) != (sq >= 0.0) && m < MAX_POLY {
            let t = sp / (sp - sq);
            out[m] = [p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])];
            m += 1;
        }
    }
    m
}

/// Area centroid of a polygon (falls back to the vertex mean for a degenerate one).
fn centroid(poly: &[V2]) -> Option<V2> {
    if poly.is_empty() {
        return None;
    }
    let (mut a, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for k in 0..poly.len() {
        let (p, q) = (&poly[k], &poly[(k + 1) % poly.len()]);
        let c = p[0] * q[1] - q[0] * p[1];
        a += c;
        cx += (p[0] + q[0]) * c;
        cy += (p[1] + q[1]) * c;
    }
    if a.abs() > 1e-30 {
        Some([cx / (3.0 * a), cy / (3.0 * a)])
    } else {
        let n = poly.len() as f64;
        Some([
            poly.iter().map(|p| p[0]).sum::<f64>() / n,
            poly.iter().map(|p| p[1]).sum::<f64>() / n,
        ])
    }
}

/// Middle of the part of segment s0 -> s1 inside the convex CCW polygon.
fn clip_segment(s0: &V2, s1: &V2, poly: &[V2]) -> Option<V2> {
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for k in 0..poly.len() {
        let (a, b) = (&poly[k], &poly[(k + 1) % poly.len()]);
        let (f0, f1) = (cross(a, b, s0), cross(a, b, s1));
        if f0 < 0.0 && f1 < 0.0 {
            return None;
        }
        if f0 < 0.0 {
            lo = lo.max(f0 / (f0 - f1));
        } else if f1 < 0.0 {
            hi = hi.min(f0 / (f0 - f1));
        }
    }
    (lo <= hi).then(|| {
        let t = 0.5 * (lo + hi);
        [s0[0] + t * (s1[0] - s0[0]), s0[1] + t * (s1[1] - s0[1])]
    })
}

/// Where two edges (projected on the contact plane) cross; for parallel edges, the middle of
/// their midpoints (a line contact).
fn crossing(a0: &V2, a1: &V2, b0: &V2, b1: &V2) -> V2 {
    let (da, db) = (
        [a1[0] - a0[0], a1[1] - a0[1]],
        [b1[0] - b0[0], b1[1] - b0[1]],
    );
    let den = da[0] * db[1] - da[1] * db[0];
    let scale = (da[0] * da[0] + da[1] * da[1]) * (db[0] * db[0] + db[1] * db[1]);
    if den * den <= 1e-12 * scale {
        return [
            0.25 * (a0[0] + a1[0] + b0[0] + b1[0]),
            0.25 * (a0[1] + a1[1] + b0[1] + b1[1]),
        ];
    }
    let w = [b0[0] - a0[0], b0[1] - a0[1]];
    let t = ((w[0] * db[1] - w[1] * db[0]) / den).clamp(0.0, 1.0);
    [a0[0] + t * da[0], a0[1] + t * da[1]]
}

/// Centre of the contact patch between hull A (world vertices `a`) and hull B (`b`), normal
/// `n` from A to B; `mid` is a point halfway through the overlap along `n` (the result takes its
/// height along `n`, and is `mid` itself when no patch is found); `size` is the smaller body's
/// radius.
pub fn patch_centre(a: &[V3], b: &[V3], n: &V3, mid: V3, size: f64) -> V3 {
    // the deepest feature only, to a tolerance: EPA's normal is exact to about 1e-8, and a face
    // parallel to it within that counts whole (otherwise one corner of a flat face would take
    // the whole force). Not the whole overlap band: a face tilted by more than the tolerance
    // acts at its deepest vertex, which keeps the force the gradient of 1/2 k delta^2 (a band
    // of the penetration depth made the ledger gain energy: +2 % in the collision test, 8 %
    // residual in a damper cycle)
    let band = 1e-6 * size;
    let t1 = if n.x.abs() < 0.9 { V3::x() } else { V3::y() };
    let t1 = (t1 - n * n.dot(&t1)).normalize();
    let t2 = n.cross(&t1);
    let (Some(fa), Some(fb)) = (
        Feature::collect(a, n, band, &t1, &t2),
        Feature::collect(b, &-n, band, &t1, &t2),
    ) else {
        return mid;
    };
    let c2 = match (fa.n, fb.n) {
        (1, _) => Some(fa.p[0]),
        (_, 1) => Some(fb.p[0]),
        (2, 2) => Some(crossing(&fa.p[0], &fa.p[1], &fb.p[0], &fb.p[1])),
        (2, _) => {
            let mut pb = [[0.0; 2]; MAX_POLY];
            let m = fb.hull(&mut pb);
            clip_segment(&fa.p[0], &fa.p[1], &pb[..m])
        }
        (_, 2) => {
            let mut pa = [[0.0; 2]; MAX_POLY];
            let m = fa.hull(&mut pa);
            clip_segment(&fb.p[0], &fb.p[1], &pa[..m])
        }
        _ => {
            let (mut pa, mut pb) = ([[0.0; 2]; MAX_POLY], [[0.0; 2]; MAX_POLY]);
            let (mut na, nb) = (fa.hull(&mut pa), fb.hull(&mut pb));
            let mut tmp = [[0.0; 2]; MAX_POLY];
            for k in 0..nb {
                let m = clip(&pa[..na], &pb[k], &pb[(k + 1) % nb], &mut tmp);
                pa[..m].copy_from_slice(&tmp[..m]);
                na = m;
                if na == 0 {
                    break;
                }
            }
            centroid(&pa[..na])
        }
    };
    match c2 {
        Some(c) => t1 * c[0] + t2 * c[1] + n * n.dot(&mid),
        None => mid,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(c: V3, h: f64, z: f64) -> Vec<V3> {
        vec![
            V3::new(c.x - h, c.y - h, z),
            V3::new(c.x + h, c.y - h, z),
            V3::new(c.x + h, c.y + h, z),
            V3::new(c.x - h, c.y + h, z),
        ]
    }

    /// Two offset squares face to face: the centre of their overlap rectangle.
    #[test]
    fn face_on_face_acts_at_the_overlap_centroid() {
        let mut a = square(V3::zeros(), 1.0, 0.0);
        a.extend(square(V3::zeros(), 1.0, -2.0));
        let mut b = square(V3::new(1.0, 0.5, 0.0), 1.0, -0.01);
        b.extend(square(V3::new(1.0, 0.5, 0.0), 1.0, 2.0));
        let c = patch_centre(&a, &b, &V3::z(), V3::new(0.3, -0.7, -0.005), 1.0);
        // overlap x in [0, 1], y in [-0.5, 1]
        assert!((c - V3::new(0.5, 0.25, -0.005)).norm() < 1e-12, "{c:?}");
    }

    /// A vertex on a face acts at the vertex; an edge across a face at the middle of its
    /// inside part.
    #[test]
    fn vertex_and_edge_contacts() {
        let b = square(V3::zeros(), 1.0, 0.0);
        let a = vec![
            V3::new(0.2, 0.3, 0.001),
            V3::new(0.0, 0.0, -1.0),
            V3::new(1.0, 0.0, -1.0),
        ];
        let c = patch_centre(&a, &b, &V3::z(), V3::zeros(), 1e-3);
        assert!((c - V3::new(0.2, 0.3, 0.0)).norm() < 1e-12, "{c:?}");
        let edge = vec![
            V3::new(0.5, 0.0, 0.001),
            V3::new(2.5, 0.0, 0.001),
            V3::new(1.0, 0.0, -1.0),
        ];
        let c = patch_centre(&edge, &b, &V3::z(), V3::zeros(), 1e-3);
        assert!((c - V3::new(0.75, 0.0, 0.0)).norm() < 1e-12, "{c:?}");
    }
}
