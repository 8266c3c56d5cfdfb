//! The reference configurations (psd-reference.md, the piston bodies of the published tests):
//! the name a run reports, set by the scene or recognized from its geometry.

use crate::resolve::WALL_FRICTION;
use crate::scene::{Body, Scene, SceneError};

pub const CONFIGURATIONS: [&str; 9] = [
    "base",
    "two-spheres",
    "three-spheres",
    "large-sphere",
    "rough-sphere",
    "cube-60",
    "cube-48",
    "grains-1-5",
    "custom",
];

/// The scene's configuration: the one it names (checked against [`CONFIGURATIONS`]), or the
/// reference configuration its geometry is, or "custom".
pub fn name(s: &Scene, piston_friction: f64) -> Result<String, SceneError> {
    match &s.configuration {
        Some(c) if CONFIGURATIONS.contains(&c.as_str()) => Ok(c.clone()),
        Some(c) => Err(SceneError(format!(
            "configuration = \"{c}\": must be one of {}",
            CONFIGURATIONS.join(", ")
        ))),
        None => Ok(infer(s, piston_friction).to_string()),
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-3 * b.abs().max(1.0)
}

/// The reference configuration a scene is, or "custom".
fn infer(s: &Scene, piston_friction: f64) -> &'static str {
    let ratio = s.grains.radius_max_mm / s.grains.radius_min_mm;
    let spheres: Vec<(f64, f64, f64)> = s
        .piston
        .bodies
        .iter()
        .filter_map(|b| match b {
            Body::Sphere {
                radius_mm,
                offset_mm,
                friction,
            } => Some((*radius_mm, *offset_mm, friction.unwrap_or(piston_friction))),
            _ => None,
        })
        .collect();
    let cubes: Vec<(f64, f64)> = s
        .piston
        .bodies
        .iter()
        .filter_map(|b| match b {
            Body::Cube {
                edge_mm, offset_mm, ..
            } => Some((*edge_mm, *offset_mm)),
            _ => None,
        })
        .collect();
    let smooth = |f: f64| close(f, WALL_FRICTION);
    let standard = close(s.housing.diameter_mm, 189.0)
        && close(s.housing.length_mm, 620.0)
        && close(s.rod.diameter_mm, 40.0);
    if !standard {
        return "custom";
    }
    let one_at_origin = |r: f64| {
        spheres.len() == 1 && cubes.is_empty() && close(spheres[0].0, r) && spheres[0].1 == 0.0
    };
    if close(ratio, 5.0) {
        return if one_at_origin(30.0) && smooth(spheres[0].2) {
            "grains-1-5"
        } else {
            "custom"
        };
    }
    if !close(ratio, 2.0) {
        return "custom";
    }
    if one_at_origin(30.0) {
        return if smooth(spheres[0].2) {
            "base"
        } else if close(spheres[0].2, 0.9) {
            "rough-sphere"
        } else {
            "custom"
        };
    }
    if one_at_origin(33.18) && smooth(spheres[0].2) {
        return "large-sphere";
    }
    let mut offsets: Vec<f64> = spheres.iter().map(|s| s.1).collect();
    offsets.sort_by(f64::total_cmp);
    let all_30 = spheres.iter().all(|s| close(s.0, 30.0) && smooth(s.2));
    if cubes.is_empty() && all_30 {
        if offsets.len() == 2 && close(offsets[0], -120.0) && close(offsets[1], 120.0) {
            return "two-spheres";
        }
        if offsets.len() == 3
            && close(offsets[0], -120.0)
            && offsets[1] == 0.0
            && close(offsets[2], 120.0)
        {
            return "three-spheres";
        }
    }
    if spheres.is_empty() && cubes.len() == 1 && cubes[0].1 == 0.0 {
        if close(cubes[0].0, 60.0) {
            return "cube-60";
        }
        if close(cubes[0].0, 48.4) {
            return "cube-48";
        }
    }
    "custom"
}
