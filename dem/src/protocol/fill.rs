//! The sample fill: random sequential insertion of grains, at a reduced radius and without
//! overlap, into the free space between rod, housing, plates and piston bodies.

use crate::grains::Grains;
use crate::math::{Rng, V3};
use crate::resolve::Resolved;
use crate::scene::SceneError;
use crate::shape::Shape;
use crate::walls::{Group, Wall};
use std::f64::consts::PI;

/// Random sequential insertion of grains at a reduced radius into the damper's free space.
pub(super) fn fill<S: Shape>(
    res: &Resolved,
    walls: &[Wall],
    seed: u64,
    scale: f64,
    shape: &S,
) -> Result<Grains, SceneError> {
    let mut rng = Rng::new(seed);
    let target = (1.0 - res.porosity) * res.free_volume;
    let vol = |r: f64| 4.0 / 3.0 * PI * r.powi(3);
    let mut radii = Vec::new();
    let mut solid = 0.0;
    loop {
        let r = rng.range(res.r_min, res.r_max);
        if solid + 0.5 * vol(r) > target {
            break;
        }
        solid += vol(r);
        radii.push(r);
    }
    radii.sort_by(|a, b| b.total_cmp(a));
    let (rh, rr, half) = (res.housing_radius, res.rod_radius, res.length / 2.0);
    let cell = 2.0 * scale * res.r_max;
    let dims = [
        (2.0 * rh / cell).ceil() as usize + 1,
        (2.0 * rh / cell).ceil() as usize + 1,
        (2.0 * half / cell).ceil() as usize + 1,
    ];
    let cell_of = |p: &V3| {
        [
            ((p.x + rh) / cell) as usize,
            ((p.y + rh) / cell) as usize,
            ((p.z + half) / cell) as usize,
        ]
    };
    let mut cells: Vec<Vec<u32>> = vec![Vec::new(); dims[0] * dims[1] * dims[2]];
    let bodies: Vec<&Wall> = walls.iter().filter(|w| w.group == Group::Piston).collect();
    let mut g = Grains::default();
    for (k, &r) in radii.iter().enumerate() {
        // bounding radius at full size (the equivalent radius r for a sphere)
        let rb = r * shape.bound_ratio(k);
        let rs = scale * rb;
        let mut placed = false;
        for _ in 0..5000 {
            let z = rng.range(-half + rs, half - rs);
            let rho = rng.range((rr + rs).powi(2), (rh - rs).powi(2)).sqrt();
            let a = rng.range(0.0, 2.0 * PI);
            let p = V3::new(rho * a.cos(), rho * a.sin(), z);
            if bodies.iter().any(|w| w.surface(&p).0 < rs) {
                continue;
            }
            let c = cell_of(&p);
            let mut free = true;
            'search: for dz in -1i64..=1 {
                for dy in -1i64..=1 {
                    for dx in -1i64..=1 {
                        let q = [c[0] as i64 + dx, c[1] as i64 + dy, c[2] as i64 + dz];
                        if (0..3).any(|i| q[i] < 0 || q[i] as usize >= dims[i]) {
                            continue;
                        }
                        let idx =
                            (q[2] as usize * dims[1] + q[1] as usize) * dims[0] + q[0] as usize;
                        for &o in &cells[idx] {
                            let o = o as usize;
                            if (g.x[o] - p).norm() < g.r[o] + rs {
                                free = false;
                                break 'search;
                            }
                        }
                    }
                }
            }
            if free {
                cells[(c[2] * dims[1] + c[1]) * dims[0] + c[0]].push(g.len() as u32);
                g.push(p, V3::zeros(), rb, rs, res.density);
                shape.dress(&mut g, k, res.density);
                placed = true;
                break;
            }
        }
        if !placed {
            return Err(SceneError(format!(
                "preparation: could not insert grain {k} of {} at preparation.insertion_scale = \
                 {scale}; lower it (e.g. 0.6) or raise grains.porosity",
                radii.len()
            )));
        }
    }
    Ok(g)
}
