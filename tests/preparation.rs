//! The isotropic preparation (reference section 2: the sample consolidated isotropically to p
//! before loading), on the coarse `ci` damper: the state it reaches, and the refusal, with
//! what to change, of a state it cannot reach.

use dem::protocol::{run, RunLimits, Silent};
use dem::scene::Scene;

fn prepared(scene: &Scene) -> Result<dem::protocol::PrepReport, String> {
    let limits = RunLimits {
        cycles: None,
        loading_steps: Some(1),
    };
    run(scene, limits, &mut Silent)
        .map(|r| r.preparation)
        .map_err(|e| e.to_string())
}

/// Both plates and the housing carry p within 5 %, the porosity is the scene's within 0.01,
/// the sample is at rest; at 1 and at 3 MPa (the two preparations side by side, one a core).
#[test]
fn ci_sample_is_isotropic_at_the_target_pressure() {
    let scene = |p: f64| {
        let mut s = Scene::preset("ci").unwrap();
        s.pressure.pressure_mpa = p;
        s
    };
    let reports = std::thread::scope(|t| {
        let high = t.spawn(|| prepared(&scene(3.0)));
        [(1.0, prepared(&scene(1.0))), (3.0, high.join().unwrap())]
    });
    for (p, r) in reports {
        let s = scene(p);
        let r = r.unwrap();
        println!("{p} MPa: {r:?}");
        assert!(r.state_reached);
        for v in [
            r.pressure_bottom_mpa,
            r.pressure_top_mpa,
            r.housing_radial_mpa,
        ] {
            assert!((v / p - 1.0).abs() <= 0.05, "{p} MPa: {v}");
        }
        assert!((r.radial_to_axial - r.housing_radial_mpa / p).abs() < 1e-12);
        assert!(
            (r.porosity_final - s.grains.porosity).abs() <= 0.01,
            "{r:?}"
        );
        assert!(r.kinetic_to_strain <= 0.01);
        assert!(r.coordination > 2.0);
        assert_eq!(r.consolidation, "isotropic");
    }
}

/// A porosity the grains cannot pack to is refused, naming the field to change.
#[test]
fn unreachable_porosity_stops_with_what_to_change() {
    // K = 4 grains jam in growth at porosity 0.417: 0.38 is out of reach
    let mut s = Scene::preset("ci").unwrap();
    s.grains.porosity = 0.38;
    let e = prepared(&s).unwrap_err();
    assert!(e.contains("did not reach the isotropic state"), "{e}");
    assert!(e.contains("grains.porosity"), "{e}");
}
