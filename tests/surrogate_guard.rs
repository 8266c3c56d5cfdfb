//! CI guard of the surrogate: the `ci` DEM scene against the committed default law
//! (data/law/default.json, made by `psd-fit calibrate --out data/law/default.json` on the
//! default data). A change to the engine or the fitting that moves the DEM away from the law,
//! or the law away from the DEM, trips it.
//!
//! The bounds come from the gap measured on 2026-12-15 (`psd-fit simulate --preset ci --out DIR`
//! then `psd-fit check data/law/default.json DIR --max-nrmse 9 --max-energy-err 9`: NRMSE 0.202,
//! energy error 57.6 %, see MEASURED). The gap is large and that is expected: the law is fitted
//! on K = 1.5 runs (grains 3-6 mm) and the ci scene has K = 4 grains (8-16 mm) and one cycle,
//! and the resolution ladder (reports/ladder) puts the K = 4 cycle-1 peak at +115 % and its
//! energy at +85 % of the converged DEM. (Against the earlier K = 3 law the same run gave 0.160
//! and 40 %.) The bounds sit 30 % above the gap: room for round-off-level changes, not for a
//! broken force law, a lost cycle or a ledger that books work twice.

mod common;
use common::{bin, tmp};

/// Gap measured when the bounds were set: NRMSE and the largest energy-per-cycle error.
const MEASURED: (f64, f64) = (0.2017, 0.576);
const MARGIN: f64 = 1.3;

#[test]
fn ci_scene_stays_near_the_default_law() {
    let dir = tmp("guard");
    common::simulate_ci(&dir, "2", &[]);
    let law = concat!(env!("CARGO_MANIFEST_DIR"), "/data/law/default.json");
    let (nrmse, energy) = (MEASURED.0 * MARGIN, MEASURED.1 * MARGIN);
    let o = bin()
        .args(["check", law])
        .arg(&dir)
        .args([
            "--max-nrmse",
            &nrmse.to_string(),
            "--max-energy-err",
            &energy.to_string(),
        ])
        .output()
        .unwrap();
    let table = String::from_utf8_lossy(&o.stdout);
    println!("{table}");
    assert_eq!(
        o.status.code(),
        Some(0),
        "the ci run left the law's envelope:\n{table}"
    );
    let _ = std::fs::remove_dir_all(dir);
}
