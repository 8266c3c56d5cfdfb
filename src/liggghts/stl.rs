//! Triangulated surfaces of the damper's walls for LIGGGHTS meshes (ASCII STL, metres).
//!
//! psd's walls are exact surfaces (cylinder, plane, sphere, box); LIGGGHTS meets grains with
//! triangles. The facets of a cylinder of radius a with n segments sit at distance a from the
//! axis and their edges at a / cos(pi / n): the edges stand a (1 / cos(pi / n) - 1) proud
//! (0.1 mm for the 20 mm rod at n = 32, along the axis the grains slide on; the deck's
//! counts and why are in `deck.rs`). A sphere is an icosahedron subdivided `level` times, with
//! its vertices at the radius that puts the facets' planes at the sphere's radius on average.

use std::f64::consts::PI;

pub type P3 = [f64; 3];

/// A triangle soup with outward normals (right-handed vertex order).
#[derive(Default)]
pub struct Mesh {
    pub triangles: Vec<[P3; 3]>,
}

fn sub(a: P3, b: P3) -> P3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: P3, b: P3) -> P3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn norm(a: P3) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

fn scale(a: P3, s: f64) -> P3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// Unit normal of a triangle from its vertex order.
pub fn normal(t: &[P3; 3]) -> P3 {
    let n = cross(sub(t[1], t[0]), sub(t[2], t[0]));
    scale(n, 1.0 / norm(n))
}

impl Mesh {
    /// Add triangle (a, b, c) so that its normal points along `outward` (flipped otherwise).
    fn add(&mut self, a: P3, b: P3, c: P3, outward: P3) {
        let n = cross(sub(b, a), sub(c, a));
        let dot = n[0] * outward[0] + n[1] * outward[1] + n[2] * outward[2];
        self.triangles
            .push(if dot >= 0.0 { [a, b, c] } else { [a, c, b] });
    }

    /// ASCII STL text (LIGGGHTS reads it with `fix mesh/surface file`).
    pub fn to_stl(&self, name: &str) -> String {
        let mut s = format!("solid {name}\n");
        for t in &self.triangles {
            let n = normal(t);
            s += &format!(
                "  facet normal {:e} {:e} {:e}\n    outer loop\n",
                n[0], n[1], n[2]
            );
            for v in t {
                s += &format!("      vertex {:e} {:e} {:e}\n", v[0], v[1], v[2]);
            }
            s += "    endloop\n  endfacet\n";
        }
        s + &format!("endsolid {name}\n")
    }
}

/// Vertex radius that puts the flats of an n-gon at distance `a` from its centre.
fn polygon_radius(a: f64, n: usize) -> f64 {
    a / (PI / n as f64).cos()
}

/// Outside of a cylinder of radius `a` about the z axis from z0 to z1 (no caps), normals
/// pointing away from the axis: the rod.
pub fn tube(a: f64, z0: f64, z1: f64, segments: usize, rings: usize) -> Mesh {
    let rv = polygon_radius(a, segments);
    let mut m = Mesh::default();
    let at = |k: usize, z: f64| {
        let phi = 2.0 * PI * k as f64 / segments as f64;
        [rv * phi.cos(), rv * phi.sin(), z]
    };
    for j in 0..rings {
        let (za, zb) = (
            z0 + (z1 - z0) * j as f64 / rings as f64,
            z0 + (z1 - z0) * (j + 1) as f64 / rings as f64,
        );
        for k in 0..segments {
            let phi = 2.0 * PI * (k as f64 + 0.5) / segments as f64;
            let out = [phi.cos(), phi.sin(), 0.0];
            let (a0, a1, b0, b1) = (at(k, za), at(k + 1, za), at(k, zb), at(k + 1, zb));
            m.add(a0, a1, b1, out);
            m.add(a0, b1, b0, out);
        }
    }
    m
}

/// An annulus in the plane z = `z` between radii `inner` (the rod's hole) and `outer` (the
/// housing), normal along `up` (+1: +z), the side the grains are on.
pub fn annulus(inner: f64, outer: f64, z: f64, up: f64, segments: usize, rings: usize) -> Mesh {
    let mut m = Mesh::default();
    let out = [0.0, 0.0, up.signum()];
    // the hole's edge is a polygon around the rod's faceted tube; the outer edge reaches the
    // housing's radius at its vertices
    let radius = |j: usize| inner + (outer - inner) * j as f64 / rings as f64;
    let at = |k: usize, r: f64| {
        let phi = 2.0 * PI * k as f64 / segments as f64;
        [r * phi.cos(), r * phi.sin(), z]
    };
    for j in 0..rings {
        let (ra, rb) = (radius(j), radius(j + 1));
        for k in 0..segments {
            let (a0, a1, b0, b1) = (at(k, ra), at(k + 1, ra), at(k, rb), at(k + 1, rb));
            m.add(a0, a1, b1, out);
            m.add(a0, b1, b0, out);
        }
    }
    m
}

/// A sphere of radius `r` centred at (0, 0, `zc`): an icosahedron subdivided `level` times,
/// vertices projected onto radius r / c, where c is the mean over the facets of the ratio of
/// a facet's centre distance to its vertex radius.
pub fn sphere(r: f64, zc: f64, level: u32) -> Mesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let v: Vec<P3> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|p| scale(*p, 1.0 / norm(*p)))
    .collect();
    let faces: [[usize; 3]; 20] = [
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    let mut tris: Vec<[P3; 3]> = faces.iter().map(|f| [v[f[0]], v[f[1]], v[f[2]]]).collect();
    let unit = |p: P3| scale(p, 1.0 / norm(p));
    for _ in 0..level {
        let mut next = Vec::with_capacity(tris.len() * 4);
        for [a, b, c] in tris {
            let mid = |p: P3, q: P3| {
                unit([
                    (p[0] + q[0]) / 2.0,
                    (p[1] + q[1]) / 2.0,
                    (p[2] + q[2]) / 2.0,
                ])
            };
            let (ab, bc, ca) = (mid(a, b), mid(b, c), mid(c, a));
            next.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
        }
        tris = next;
    }
    // mean distance of a facet's plane from the centre, on the unit sphere
    let c: f64 = tris
        .iter()
        .map(|t| {
            let n = normal(t);
            (n[0] * t[0][0] + n[1] * t[0][1] + n[2] * t[0][2]).abs()
        })
        .sum::<f64>()
        / tris.len() as f64;
    let rv = r / c;
    let mut m = Mesh::default();
    for [a, b, cc] in tris {
        let place = |p: P3| [p[0] * rv, p[1] * rv, p[2] * rv + zc];
        let centre = unit([
            a[0] + b[0] + cc[0],
            a[1] + b[1] + cc[1],
            a[2] + b[2] + cc[2],
        ]);
        m.add(place(a), place(b), place(cc), centre);
    }
    m
}

/// An axis-aligned cube of half edge `h` centred at (0, 0, `zc`): 12 triangles.
pub fn cube(h: f64, zc: f64) -> Mesh {
    let mut m = Mesh::default();
    for axis in 0..3 {
        for side in [-1.0, 1.0] {
            let (u, w) = ((axis + 1) % 3, (axis + 2) % 3);
            let corner = |a: f64, b: f64| {
                let mut p = [0.0; 3];
                p[axis] = side * h;
                p[u] = a * h;
                p[w] = b * h;
                p[2] += zc;
                p
            };
            let mut out = [0.0; 3];
            out[axis] = side;
            let (p00, p10, p11, p01) = (
                corner(-1.0, -1.0),
                corner(1.0, -1.0),
                corner(1.0, 1.0),
                corner(-1.0, 1.0),
            );
            m.add(p00, p10, p11, out);
            m.add(p00, p11, p01, out);
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Signed volume by the divergence theorem: a closed surface with outward normals has the
    /// volume it encloses.
    fn volume(m: &Mesh) -> f64 {
        m.triangles
            .iter()
            .map(|t| {
                let c = cross(t[1], t[2]);
                (t[0][0] * c[0] + t[0][1] * c[1] + t[0][2] * c[2]) / 6.0
            })
            .sum()
    }

    #[test]
    fn the_faceted_sphere_encloses_the_sphere_volume_and_faces_out() {
        let r = 0.03;
        let m = sphere(r, 0.0, 4);
        assert_eq!(m.triangles.len(), 20 * 4usize.pow(4));
        let exact = 4.0 / 3.0 * PI * r.powi(3);
        let v = volume(&m);
        // facets at the radius on average: the volume is within 0.1 % of the sphere's
        assert!((v / exact - 1.0).abs() < 1e-3, "{v} vs {exact}");
        for t in &m.triangles {
            let n = normal(t);
            let c = [
                (t[0][0] + t[1][0] + t[2][0]) / 3.0,
                (t[0][1] + t[1][1] + t[2][1]) / 3.0,
                (t[0][2] + t[1][2] + t[2][2]) / 3.0,
            ];
            assert!(n[0] * c[0] + n[1] * c[1] + n[2] * c[2] > 0.0);
            let d = norm(c);
            assert!((d / r - 1.0).abs() < 2e-3, "facet centre at {d}");
        }
    }

    #[test]
    fn the_cube_encloses_its_volume() {
        let m = cube(0.02, 0.1);
        assert!((volume(&m) / 0.04f64.powi(3) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn tube_facets_sit_at_the_rod_radius_facing_out() {
        let a = 0.02;
        let m = tube(a, -0.3, 0.3, 96, 4);
        assert_eq!(m.triangles.len(), 96 * 4 * 2);
        for t in &m.triangles {
            let n = normal(t);
            assert!(n[2].abs() < 1e-12);
            // the plane of each facet is at distance a from the axis
            let d = n[0] * t[0][0] + n[1] * t[0][1];
            assert!((d / a - 1.0).abs() < 1e-9, "{d}");
        }
    }

    #[test]
    fn plates_face_the_grains_and_cover_the_annulus() {
        let (a, rh) = (0.02, 0.0945);
        for up in [1.0, -1.0] {
            let m = annulus(a, rh, 0.31, up, 96, 3);
            let mut area = 0.0;
            for t in &m.triangles {
                assert!((normal(t)[2] - up).abs() < 1e-12, "{:?}", normal(t));
                area += 0.5 * norm(cross(sub(t[1], t[0]), sub(t[2], t[0])));
            }
            // the inscribed polygon's area, within 0.1 % of the exact annulus
            let exact = PI * (rh * rh - a * a);
            assert!((area / exact - 1.0).abs() < 1e-3, "{area} vs {exact}");
        }
    }
}
