//! Polyhedral grains through the whole damper protocol, on the `ci-poly` preset (100 mm
//! housing, 130 coarse polyhedra, one 3 mm cycle at 200 Hz: about 20 s on one core): outputs
//! are byte-identical on 1 and 2 threads, as for spheres, and the energy ledger closes.

mod common;
use common::{bin, tmp};
use std::path::PathBuf;

/// Run `ci-poly` on `threads` threads into a fresh directory.
fn run(name: &str, threads: &str) -> PathBuf {
    let out = tmp(name).join("out");
    let o = bin()
        .args([
            "simulate",
            "--preset",
            "ci-poly",
            "--quiet",
            "--threads",
            threads,
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

fn run_json(out: &std::path::Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(out.join("run.json")).unwrap()).unwrap()
}

#[test]
fn polyhedra_are_deterministic_across_thread_counts() {
    let outs = [run("poly-t1", "1"), run("poly-t2", "2")];
    let j = run_json(&outs[0]);
    assert_eq!(j["scene"]["grains"]["shape"], "polyhedron");
    assert_eq!(j["diagnostics"]["nonfinite"], 0);
    let peak = j["peak_force_kn"][0]["max_kn"].as_f64().unwrap();
    assert!(peak > 0.0 && peak.is_finite(), "peak {peak}");
    for f in ["trace.csv", "zones.csv", "measure.csv"] {
        let (a, b) = (
            std::fs::read(outs[0].join(f)).unwrap(),
            std::fs::read(outs[1].join(f)).unwrap(),
        );
        assert!(a == b, "{f} differs between 1 and 2 threads");
    }
    assert_eq!(j["energy_closure"], run_json(&outs[1])["energy_closure"]);
    // Measured 1.1e-4 (2026-12-15), as for spheres; 0.053 with the deepest-feature (EPA)
    // contact, whose face-on-face rocking the leapfrog pumped. The bound leaves a factor of
    // ten for round-off-level changes, not for a contact that makes energy.
    let closure = j["energy_closure"].as_f64().unwrap();
    assert!(closure < 1e-3, "ledger closure {closure}");
}
