//! Grain templates: seeded convex hulls of perturbed ellipsoids, in their principal frame.
//!
//! A template is normalized to an equivalent-volume radius of 1 (volume 4 pi / 3), centred on
//! its centroid, with its principal axes of inertia along x, y, z. A grain of equivalent radius
//! r is the template scaled by r: the same mass as a sphere of radius r (so a polyhedron scene
//! has the grain masses and porosity bookkeeping of the sphere scene with the same radii), and
//! inertia r^5 times the template's. A library of a few dozen templates serves any number of
//! grains, each with its own orientation.

use crate::math::{Rng, V3};
use parry3d_f64::mass_properties::MassProperties;
use parry3d_f64::math::Point;
use parry3d_f64::shape::{ConvexPolyhedron, SupportMap};
use std::f64::consts::PI;

/// Parameters of the template generator (validated by `resolve`).
#[derive(Clone, Debug, PartialEq)]
pub struct TemplateSpec {
    pub count: usize,
    /// Hull vertex count range (inclusive).
    pub vertices: [usize; 2],
    /// Semi-axis ratios of the ellipsoid the points are drawn on (largest first).
    pub aspect: [f64; 3],
    /// Relative radial perturbation of each point, uniform in [-roughness, roughness].
    pub roughness: f64,
    /// Rounding radius over the equivalent radius ([`Template::rounding`]).
    pub rounding: f64,
    pub seed: u64,
}

impl TemplateSpec {
    /// `count` templates of the scene's default grain, angular sand
    /// ([`crate::scene::PolyhedronSpec`]'s defaults: 12-20 vertices on a 1 : 0.8 : 0.6
    /// ellipsoid, roughness 0.1, rounding 0.15), from `seed`.
    pub fn sand(count: usize, seed: u64) -> Self {
        let d = crate::scene::PolyhedronSpec::default();
        TemplateSpec {
            count,
            vertices: [d.vertices_min, d.vertices_max],
            aspect: d.aspect,
            roughness: d.roughness,
            rounding: d.rounding,
            seed,
        }
    }
}

#[derive(Clone, Debug)]
pub struct Template {
    /// Hull vertices at equivalent radius 1, principal frame.
    pub vertices: Vec<V3>,
    /// Triangles of the hull (for snapshots).
    pub faces: Vec<[u32; 3]>,
    /// Polygonal faces and edges: what the sub-contacts of [`super::sphero`] run over.
    pub topo: Topology,
    /// Largest vertex distance from the centroid: the bounding radius at equivalent radius 1.
    pub bound: f64,
    /// The contact core's scale: the grain touches as its hull scaled by `core` about the
    /// centroid and rounded by `rounding` (both at equivalent radius 1), which keeps the
    /// nearest face plane where it is and every other point inside the hull.
    pub core: f64,
    pub rounding: f64,
    /// Principal moments of inertia at equivalent radius 1 and unit density.
    pub inertia: V3,
    /// Volume of the contact body (the core rounded by `rounding`) at equivalent radius 1; the
    /// hull's is 4/3 pi. Steiner's formula for a convex body K swept by a ball of radius rho:
    /// V = V_K + S_K rho + M_K rho^2 + 4/3 pi rho^3, M_K = 1/2 sum over edges of length x
    /// exterior angle; the core (the hull scaled by `core`) has c^3 V, c^2 S, c M.
    pub contact_volume: f64,
}

/// The features of a convex body: polygonal faces (coplanar triangles merged), counter-
/// clockwise about their outward normals, and the edges between them. A point is one face of
/// one vertex; a segment one face of two vertices and one edge.
#[derive(Clone, Debug, Default)]
pub struct Topology {
    /// Face f has vertices `face_verts[face_start[f]..face_start[f + 1]]`.
    pub face_start: Vec<u16>,
    pub face_verts: Vec<u16>,
    /// Outward unit normals of the faces, body frame (zero for a point or a segment).
    pub normals: Vec<V3>,
    pub edges: Vec<[u16; 2]>,
    /// Per vertex, the faces that hold it, as bits (a hull of 64 vertices has at most 124
    /// faces): the sub-contacts visit only the faces of vertices near the contact.
    pub vertex_faces: Vec<u128>,
}

impl Topology {
    /// A single point (a piston sphere's centre).
    pub fn point() -> Self {
        Topology {
            face_start: vec![0, 1],
            face_verts: vec![0],
            normals: vec![V3::zeros()],
            edges: vec![],
            vertex_faces: vec![1],
        }
    }

    /// A segment from vertex 0 to vertex 1 (the rod's axis).
    pub fn segment() -> Self {
        Topology {
            face_start: vec![0, 2],
            face_verts: vec![0, 1],
            normals: vec![V3::zeros()],
            edges: vec![[0, 1]],
            vertex_faces: vec![1, 1],
        }
    }

    /// The faces and edges of the convex hull `hull` of `points` (`points` in hull order).
    fn of_hull(points: &[V3], hull: &ConvexPolyhedron) -> Self {
        let mut t = Topology::default();
        let adj = hull.vertices_adj_to_face();
        t.face_start.push(0);
        for f in hull.faces() {
            let n = f.normal.into_inner();
            let first = f.first_vertex_or_edge as usize;
            let mut ids: Vec<u16> = adj[first..first + f.num_vertices_or_edges as usize]
                .iter()
                .map(|&k| k as u16)
                .collect();
            // counter-clockwise about n: sort by angle around the face's centroid
            let c: V3 = ids.iter().map(|&k| points[k as usize]).sum::<V3>() / ids.len() as f64;
            let u = (points[ids[0] as usize] - c).normalize();
            let w = n.cross(&u);
            let angle = |k: &u16| {
                let d = points[*k as usize] - c;
                d.dot(&w).atan2(d.dot(&u))
            };
            ids.sort_by(|a, b| angle(a).total_cmp(&angle(b)));
            for (k, &a) in ids.iter().enumerate() {
                let b = ids[(k + 1) % ids.len()];
                let e = [a.min(b), a.max(b)];
                if !t.edges.contains(&e) {
                    t.edges.push(e);
                }
            }
            t.face_verts.extend(&ids);
            t.face_start.push(t.face_verts.len() as u16);
            t.normals.push(n);
        }
        assert!(t.face_count() <= 128, "a hull of at most 64 vertices");
        let mut vertex_faces = vec![0; points.len()];
        for f in 0..t.face_count() {
            for &k in t.face(f) {
                vertex_faces[k as usize] |= 1 << f;
            }
        }
        t.vertex_faces = vertex_faces;
        t
    }

    /// Surface area and the edge term M = 1/2 sum_e L_e theta_e (theta_e the angle between the
    /// normals of the edge's two faces) of the hull with these vertices.
    fn area_and_edge_curvature(&self, points: &[V3]) -> (f64, f64) {
        let area: f64 = (0..self.face_count())
            .map(|f| {
                let ids = self.face(f);
                let p0 = points[ids[0] as usize];
                let twice: V3 = (1..ids.len() - 1)
                    .map(|k| {
                        (points[ids[k] as usize] - p0).cross(&(points[ids[k + 1] as usize] - p0))
                    })
                    .sum();
                0.5 * twice.dot(&self.normals[f]).abs()
            })
            .sum();
        let m: f64 = self
            .edges
            .iter()
            .map(|&[a, b]| {
                let both = self.vertex_faces[a as usize] & self.vertex_faces[b as usize];
                let (f1, f2) = (
                    both.trailing_zeros() as usize,
                    127 - both.leading_zeros() as usize,
                );
                let angle = self.normals[f1]
                    .dot(&self.normals[f2])
                    .clamp(-1.0, 1.0)
                    .acos();
                0.5 * (points[a as usize] - points[b as usize]).norm() * angle
            })
            .sum();
        (area, m)
    }

    pub fn face_count(&self) -> usize {
        self.normals.len()
    }

    /// Vertex indices of face f.
    #[inline]
    pub fn face(&self, f: usize) -> &[u16] {
        &self.face_verts[self.face_start[f] as usize..self.face_start[f + 1] as usize]
    }
}

impl Template {
    /// The template of the convex hull of `points` as given (no normalization), rounded by
    /// `rounding` (over the equivalent radius 1): a test's cube, or a normalized point set
    /// from [`library`]. None if the hull is degenerate or too thin for the rounding.
    pub fn from_convex(points: &[V3], rounding: f64) -> Option<Template> {
        let pts: Vec<Point<f64>> = points.iter().map(|p| Point::from(*p)).collect();
        let hull = ConvexPolyhedron::from_convex_hull(&pts)?;
        let vertices: Vec<V3> = hull.points().iter().map(|p| p.coords).collect();
        let (v, idx) = hull.to_trimesh();
        let mp = MassProperties::from_convex_polyhedron(1.0, &v, &idx);
        if mp.mass().is_nan() || mp.mass() <= 0.0 {
            return None;
        }
        let index_of = |p: &Point<f64>| hull.points().iter().position(|q| q == p);
        let faces = idx
            .iter()
            .filter_map(|t| {
                Some([
                    index_of(&v[t[0] as usize])? as u32,
                    index_of(&v[t[1] as usize])? as u32,
                    index_of(&v[t[2] as usize])? as u32,
                ])
            })
            .collect();
        let topo = Topology::of_hull(&vertices, &hull);
        // distance of the nearest face plane from the centroid (the origin here)
        let inradius = (0..topo.face_count())
            .map(|f| topo.normals[f].dot(&vertices[topo.face(f)[0] as usize]))
            .fold(f64::INFINITY, f64::min);
        if inradius <= 2.0 * rounding {
            return None;
        }
        let bound = vertices.iter().map(|v| v.norm()).fold(0.0, f64::max);
        let inertia = mp.reconstruct_inertia_matrix().diagonal();
        let core = 1.0 - rounding / inradius;
        let (area, mean_breadth) = topo.area_and_edge_curvature(&vertices);
        let contact_volume = core.powi(3) * mp.mass()
            + core.powi(2) * area * rounding
            + core * mean_breadth * rounding.powi(2)
            + 4.0 / 3.0 * PI * rounding.powi(3);
        Some(Template {
            vertices,
            faces,
            topo,
            bound,
            core,
            rounding,
            inertia,
            contact_volume,
        })
    }

    /// Vertex of largest projection on `dir` (body frame, unit size).
    #[inline]
    pub fn support(&self, dir: &V3) -> V3 {
        let mut best = self.vertices[0];
        let mut best_d = best.dot(dir);
        for v in &self.vertices[1..] {
            let d = v.dot(dir);
            if d > best_d {
                best_d = d;
                best = *v;
            }
        }
        best
    }

    /// Largest projection of a vertex on `dir` (body frame, unit size).
    #[inline]
    pub fn extent(&self, dir: &V3) -> f64 {
        self.vertices
            .iter()
            .map(|v| v.dot(dir))
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// A template scaled (to a grain's contact core), as a support map for GJK (body frame).
pub struct Scaled<'a> {
    pub t: &'a Template,
    pub s: f64,
}

impl SupportMap for Scaled<'_> {
    #[inline]
    fn local_support_point(&self, dir: &V3) -> Point<f64> {
        Point::from(self.t.support(dir) * self.s)
    }
}

/// Why a template library could not be made.
#[derive(Debug)]
pub struct TemplateError(pub String);

/// Generate the template library of `spec`: deterministic for a given spec.
pub fn library(spec: &TemplateSpec) -> Result<Vec<Template>, TemplateError> {
    let mut rng = Rng::new(spec.seed ^ 0x504F_4C59_4845_4452);
    let mut out = Vec::with_capacity(spec.count);
    let mut tries = 0;
    while out.len() < spec.count {
        tries += 1;
        if tries > 100 * spec.count + 100 {
            return Err(TemplateError(format!(
                "grains.polyhedron: could not make hulls with {}-{} vertices from these points, \
                 each at least four roundings thick; widen grains.polyhedron.vertices, lower \
                 grains.polyhedron.roughness or grains.polyhedron.rounding, or make \
                 grains.polyhedron.aspect less flat",
                spec.vertices[0], spec.vertices[1]
            )));
        }
        let span = spec.vertices[1] - spec.vertices[0] + 1;
        let n = spec.vertices[0] + (rng.next_u64() % span as u64) as usize;
        if let Some(t) = one(spec, n, &mut rng) {
            if (spec.vertices[0]..=spec.vertices[1]).contains(&t.vertices.len()) {
                out.push(t);
            }
        }
    }
    Ok(out)
}

/// One hull of `n` points drawn on the perturbed ellipsoid (None if degenerate).
fn one(spec: &TemplateSpec, n: usize, rng: &mut Rng) -> Option<Template> {
    // directions spread evenly (a jittered Fibonacci lattice: independent uniform directions
    // leave gaps that make slivers), then a radial perturbation
    let golden = PI * (3.0 - 5f64.sqrt());
    let phase = rng.range(0.0, 2.0 * PI);
    let pts: Vec<Point<f64>> = (0..n)
        .map(|k| {
            let z =
                (1.0 - (2.0 * k as f64 + 1.0 + rng.range(-0.5, 0.5)) / n as f64).clamp(-1.0, 1.0);
            let a = phase + golden * k as f64 + rng.range(-0.5, 0.5) * golden;
            let s = (1.0 - z * z).sqrt();
            let rad = 1.0 + spec.roughness * rng.range(-1.0, 1.0);
            Point::new(
                spec.aspect[0] * rad * s * a.cos(),
                spec.aspect[1] * rad * s * a.sin(),
                spec.aspect[2] * rad * z,
            )
        })
        .collect();
    let hull = ConvexPolyhedron::from_convex_hull(&pts)?;
    let (v, idx) = hull.to_trimesh();
    let mp = MassProperties::from_convex_polyhedron(1.0, &v, &idx);
    let volume = mp.mass();
    if volume.is_nan() || volume <= 0.0 {
        return None;
    }
    // to the principal frame, then to equivalent radius 1
    let scale = (4.0 / 3.0 * PI / volume).cbrt();
    let frame = mp.principal_inertia_local_frame;
    let vertices: Vec<V3> = hull
        .points()
        .iter()
        .map(|p| frame.inverse_transform_vector(&(p - mp.local_com)) * scale)
        .collect();
    Template::from_convex(&vertices, spec.rounding)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> TemplateSpec {
        TemplateSpec::sand(16, 7)
    }

    /// The contact body's volume of a rounded cube (edge 2, inradius 1, rounding rho: a core
    /// cube of edge 2 (1 - rho)) by hand: core + six face slabs + twelve quarter cylinders +
    /// eight ball octants.
    #[test]
    fn contact_volume_of_a_rounded_cube() {
        let mut pts = Vec::new();
        for k in 0..8 {
            pts.push(V3::new(
                if k & 1 == 0 { -1.0 } else { 1.0 },
                if k & 2 == 0 { -1.0 } else { 1.0 },
                if k & 4 == 0 { -1.0 } else { 1.0 },
            ));
        }
        let rho = 0.2;
        let t = Template::from_convex(&pts, rho).unwrap();
        let e = 2.0 * (1.0 - rho);
        let by_hand = e.powi(3)
            + 6.0 * e * e * rho
            + 12.0 * e * PI / 4.0 * rho * rho
            + 4.0 / 3.0 * PI * rho.powi(3);
        assert!(
            (t.contact_volume - by_hand).abs() < 1e-12,
            "{} {by_hand}",
            t.contact_volume
        );
        // inside the hull: smaller than the cube's 8
        assert!(t.contact_volume < 8.0);
    }

    /// Templates are normalized: unit equivalent radius, centroid at the origin, inertia
    /// diagonal in the body frame (checked against an independent tetrahedron decomposition).
    #[test]
    fn templates_are_normalized_and_principal() {
        let lib = library(&spec()).unwrap();
        assert_eq!(lib.len(), 16);
        for t in &lib {
            assert!((12..=20).contains(&t.vertices.len()));
            let (mut vol, mut first, mut second) = (0.0, V3::zeros(), nalgebra::Matrix3::zeros());
            // integrate over tetrahedra (origin, a, b, c): volume, first and second moments
            for f in &t.faces {
                let (a, b, c) = (
                    t.vertices[f[0] as usize],
                    t.vertices[f[1] as usize],
                    t.vertices[f[2] as usize],
                );
                let v = a.dot(&b.cross(&c)) / 6.0;
                vol += v;
                first += v * (a + b + c) / 4.0;
                let s = a + b + c;
                second += v / 20.0
                    * (a * a.transpose()
                        + b * b.transpose()
                        + c * c.transpose()
                        + s * s.transpose());
            }
            assert!((vol - 4.0 / 3.0 * PI).abs() < 1e-9, "volume {vol}");
            assert!(first.norm() < 1e-9, "centroid {first:?}");
            let inertia = nalgebra::Matrix3::identity() * second.trace() - second;
            for i in 0..3 {
                assert!((inertia[(i, i)] - t.inertia[i]).abs() < 1e-9 * t.inertia.max());
                for j in 0..3 {
                    if i != j {
                        assert!(inertia[(i, j)].abs() < 1e-9 * t.inertia.max());
                    }
                }
            }
            assert!(t.bound > 1.0 && t.bound < 2.0, "bound {}", t.bound);
        }
    }

    #[test]
    fn the_library_is_deterministic_and_seeded() {
        let a = library(&spec()).unwrap();
        let b = library(&spec()).unwrap();
        assert!(a.iter().zip(&b).all(|(x, y)| x.vertices == y.vertices));
        let c = library(&TemplateSpec { seed: 8, ..spec() }).unwrap();
        assert!(a[0].vertices != c[0].vertices);
    }
}
