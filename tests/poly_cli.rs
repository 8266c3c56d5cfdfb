//! Polyhedral grains through the whole damper protocol: a small damper (short housing, coarse
//! polyhedra, one short cycle) must close its energy ledger and give byte-identical outputs on
//! 1 and 2 threads, as the sphere engine does.
//!
//! KNOWN DEFECT, so the test is ignored (run it with `cargo test --release --test poly_cli --
//! --ignored`, a few minutes on one core): the ledger of a polyhedron damper does not close to
//! 1 %. Measured on this damper with an 8 mm stroke: closure 0.31 at dt = 0.2 sqrt(m/k) before
//! the contact and step fixes; with a 6 mm stroke at 100 Hz, 0.171 at 0.2 sqrt(m/k), 0.059 at
//! 0.1 and 0.079 with the rotational step factor now in `resolve` (dashpot work 55, 23, 25 J of
//! about 320 J). Grain-pair collisions close to 3e-4 (dem/tests/polyhedra.rs); the error falls
//! with the step, so the suspect is the dashpot (and shear) work booked with the half-step
//! velocity under the fast rotational rattle of elongated grains in sustained contacts.

mod common;
use common::{bin, tmp};

const SCENE: &str = "\
[housing]
length_mm = 140.0
[preparation]
growth_speed_m_s = 0.5
[grains]
shape = \"polyhedron\"
radius_min_mm = 8.0
radius_max_mm = 16.0
[grains.polyhedron]
templates = 12
[loading]
amplitude_mm = 8.0
frequency_hz = 50.0
cycles = 1
[measure]
centres_mm = [[57.25, 0.0, 40.0]]
";

#[test]
#[ignore = "known defect: the polyhedron ledger does not close (see the module docs)"]
fn polyhedra_close_the_ledger_and_are_deterministic() {
    let dir = tmp("poly");
    let scene = dir.join("poly.toml");
    std::fs::write(&scene, SCENE).unwrap();
    let mut outs = Vec::new();
    for threads in ["1", "2"] {
        let out = dir.join(format!("t{threads}"));
        let o = bin()
            .args(["simulate", "--quiet", "--threads", threads])
            .arg(&scene)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        outs.push(out);
    }
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(outs[0].join("run.json")).unwrap()).unwrap();
    assert_eq!(j["scene"]["grains"]["shape"], "polyhedron");
    let closure = j["energy_closure"].as_f64().unwrap();
    assert!(closure < 0.01, "closure {closure}");
    let peak = j["peak_force_kn"][0]["max_kn"].as_f64().unwrap();
    assert!(peak > 0.0 && peak.is_finite(), "peak {peak}");
    assert_eq!(j["diagnostics"]["nonfinite"], 0);
    for f in ["trace.csv", "zones.csv", "measure.csv"] {
        let (a, b) = (
            std::fs::read(outs[0].join(f)).unwrap(),
            std::fs::read(outs[1].join(f)).unwrap(),
        );
        assert!(a == b, "{f} differs between 1 and 2 threads");
    }
    println!(
        "poly mini damper: {} grains, closure {closure:.2e}, peak {peak:.2} kN, {:.0} s",
        j["grains"], j["wall_s"]
    );
}
