//! The damper's walls: the housing, the two end plates, the rod and the piston bodies, in the
//! order the system holds them.

use crate::resolve::Resolved;
use crate::walls::{cylinder, plate, ContactClass, Group, Wall, WallShape};

fn wall(
    name: &str,
    shape: WallShape,
    group: Group,
    class: ContactClass,
    p: crate::contact::ContactParams,
    z: f64,
) -> Wall {
    Wall {
        name: name.into(),
        shape,
        group,
        class,
        params: p,
        z,
        vz: 0.0,
    }
}

/// Walls of the damper: housing, bottom and top plates, rod, then the piston bodies.
pub fn damper_walls(res: &Resolved) -> Vec<Wall> {
    let half = res.length / 2.0;
    let mut walls = vec![
        wall(
            "housing",
            WallShape::Housing(cylinder::Housing {
                radius: res.housing_radius,
            }),
            Group::Fixed,
            ContactClass::GrainHousing,
            res.grain_housing,
            0.0,
        ),
        wall(
            "plate_bottom",
            WallShape::Plate(plate::Plate { up: true }),
            Group::PlateBottom,
            ContactClass::GrainHousing,
            res.grain_plate,
            -half,
        ),
        wall(
            "plate_top",
            WallShape::Plate(plate::Plate { up: false }),
            Group::PlateTop,
            ContactClass::GrainHousing,
            res.grain_plate,
            half,
        ),
        wall(
            "rod",
            WallShape::Rod(cylinder::Rod {
                radius: res.rod_radius,
            }),
            Group::Piston,
            ContactClass::GrainPiston,
            res.grain_rod,
            0.0,
        ),
    ];
    for (k, b) in res.bodies.iter().enumerate() {
        walls.push(wall(
            &format!("body{k}"),
            b.shape,
            Group::Piston,
            ContactClass::GrainPiston,
            b.params,
            0.0,
        ));
    }
    walls
}
