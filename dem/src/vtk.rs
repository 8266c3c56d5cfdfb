//! VTK XML PolyData snapshots for ParaView: grains as points (radius, velocity, contact force,
//! zone; render with the Glyph filter scaled by radius) and the walls as triangle meshes.

use crate::math::V3;
use crate::protocol::Snapshot;
use crate::walls::WallShape;
use std::f64::consts::PI;
use std::fmt::Write;

fn data_array(out: &mut String, name: &str, comps: usize, values: impl Iterator<Item = f64>) {
    let _ = write!(
        out,
        "<DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"ascii\">"
    );
    for v in values {
        let _ = write!(out, "{v} ");
    }
    out.push_str("</DataArray>\n");
}

fn poly(points: &[V3], point_data: &str, verts: bool, tris: &[[usize; 3]]) -> String {
    let n = points.len();
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"0.1\" byte_order=\"LittleEndian\">\n<PolyData>\n",
    );
    let (nv, np) = if verts { (n, 0) } else { (0, tris.len()) };
    let _ = writeln!(
        s,
        "<Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{nv}\" NumberOfPolys=\"{np}\">"
    );
    s.push_str("<PointData>\n");
    s.push_str(point_data);
    s.push_str("</PointData>\n<Points>\n");
    data_array(
        &mut s,
        "Points",
        3,
        points.iter().flat_map(|p| [p.x, p.y, p.z]),
    );
    s.push_str("</Points>\n");
    let cells = |s: &mut String, tag: &str, conn: Vec<usize>, per: usize| {
        let _ = write!(
            s,
            "<{tag}>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">"
        );
        for c in &conn {
            let _ = write!(s, "{c} ");
        }
        s.push_str("</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">");
        for k in 1..=conn.len() / per {
            let _ = write!(s, "{} ", k * per);
        }
        let _ = write!(s, "</DataArray>\n</{tag}>\n");
    };
    if verts {
        cells(&mut s, "Verts", (0..n).collect(), 1);
    } else {
        cells(&mut s, "Polys", tris.iter().flatten().cloned().collect(), 3);
    }
    s.push_str("</Piece>\n</PolyData>\n</VTKFile>\n");
    s
}

pub fn grains(s: &Snapshot) -> String {
    let mut pd = String::new();
    data_array(&mut pd, "radius", 1, s.r.iter().cloned());
    data_array(
        &mut pd,
        "velocity",
        3,
        s.v.iter().flat_map(|v| [v.x, v.y, v.z]),
    );
    data_array(&mut pd, "contact_force", 1, s.force.iter().cloned());
    data_array(&mut pd, "zone", 1, s.zone.iter().map(|&z| z as f64));
    poly(s.x, &pd, true, &[])
}

/// Triangulated surface of revolution z -> radius, `seg` segments around the axis.
fn revolve(profile: &[(f64, f64)], seg: usize, pts: &mut Vec<V3>, tris: &mut Vec<[usize; 3]>) {
    let base = pts.len();
    for &(z, r) in profile {
        for k in 0..seg {
            let a = 2.0 * PI * k as f64 / seg as f64;
            pts.push(V3::new(r * a.cos(), r * a.sin(), z));
        }
    }
    for i in 0..profile.len() - 1 {
        for k in 0..seg {
            let (a, b) = (base + i * seg + k, base + i * seg + (k + 1) % seg);
            let (c, d) = (a + seg, b + seg);
            tris.push([a, b, d]);
            tris.push([a, d, c]);
        }
    }
}

pub fn walls(s: &Snapshot) -> String {
    let (zb, zt) = s.housing_length;
    let (mut pts, mut tris) = (Vec::new(), Vec::new());
    let rod_r = s
        .walls
        .iter()
        .find_map(|w| match w.shape {
            WallShape::Rod(r) => Some(r.radius),
            _ => None,
        })
        .unwrap_or(0.0);
    for w in s.walls {
        match w.shape {
            WallShape::Housing(h) => {
                revolve(&[(zb, h.radius), (zt, h.radius)], 48, &mut pts, &mut tris)
            }
            WallShape::Rod(r) => {
                let ext = 0.25 * (zt - zb);
                revolve(
                    &[(zb - ext + w.z, r.radius), (zt + ext + w.z, r.radius)],
                    24,
                    &mut pts,
                    &mut tris,
                )
            }
            WallShape::Plate(_) => {
                let rh = s
                    .walls
                    .iter()
                    .find_map(|w| match w.shape {
                        WallShape::Housing(h) => Some(h.radius),
                        _ => None,
                    })
                    .unwrap_or(2.0 * rod_r);
                revolve(&[(w.z, rod_r), (w.z, rh)], 48, &mut pts, &mut tris)
            }
            WallShape::Sphere(b) => {
                let zc = w.z + b.offset;
                let profile: Vec<(f64, f64)> = (0..=16)
                    .map(|k| {
                        let a = PI * k as f64 / 16.0;
                        (zc - b.radius * a.cos(), b.radius * a.sin())
                    })
                    .collect();
                revolve(&profile, 32, &mut pts, &mut tris)
            }
            WallShape::Cube(c) => {
                let o = V3::new(0.0, 0.0, w.z + c.offset);
                let base = pts.len();
                for k in 0..8 {
                    let sgn = |b: usize| if k & b != 0 { c.half } else { -c.half };
                    pts.push(o + V3::new(sgn(1), sgn(2), sgn(4)));
                }
                for f in [
                    [0, 1, 3, 2],
                    [4, 6, 7, 5],
                    [0, 4, 5, 1],
                    [2, 3, 7, 6],
                    [0, 2, 6, 4],
                    [1, 5, 7, 3],
                ] {
                    tris.push([base + f[0], base + f[1], base + f[2]]);
                    tris.push([base + f[0], base + f[2], base + f[3]]);
                }
            }
        }
    }
    poly(&pts, "", false, &tris)
}

/// A ParaView collection (.pvd) of time-stamped files.
pub fn pvd<'a>(frames: impl Iterator<Item = (f64, &'a str)>) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n",
    );
    for (t, f) in frames {
        let _ = writeln!(s, "<DataSet timestep=\"{t}\" file=\"{f}\"/>");
    }
    s.push_str("</Collection>\n</VTKFile>\n");
    s
}
