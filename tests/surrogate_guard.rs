//! CI guard of the surrogate: the `ci` DEM scene against the committed default law
//! (data/law/default.json, made by `psd-fit calibrate --out data/law/default.json` on the
//! default data). A change to the engine or the fitting that moves the DEM away from the law,
//! or the law away from the DEM, trips it.
//!
//! The bounds come from the gap measured on 2026-12-14 (`psd-fit simulate --preset ci` then
//! `psd-fit check data/law/default.json DIR ...`: NRMSE 0.160, energy error 40 %, see MEASURED):
//! the ci scene is coarser (K = 4) than
//! the runs the law was fitted on (K = 3) and has one cycle, so the gap is large; the bounds
//! sit 30 % above it, room for round-off-level changes but not for a broken force or ledger.

mod common;
use common::{bin, tmp};

/// Gap measured when the bounds were set: NRMSE and the largest energy-per-cycle error.
const MEASURED: (f64, f64) = (0.1602, 0.400);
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
