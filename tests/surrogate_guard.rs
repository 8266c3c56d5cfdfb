//! CI guards, one per link of the chain, so a regression in either fails CI:
//!
//! - the DEM: the `ci` scene run now (two threads, VTK snapshots on) against its committed
//!   reference run (data/dem/ci-reference, made by `psd-fit simulate --preset ci --out
//!   data/dem/ci-reference --quiet --threads 1`): trace, zones and probes must be
//!   byte-identical (psd's results do not depend on the thread count, and the engine is
//!   deterministic); a change that moves any number in them is a change of results and must
//!   come with a new reference run and a note of why. That run is
//!   tests/simulate_cli.rs::ci_scene_closes_ledger_and_is_thread_independent, which checks its
//!   ledger and contract fields too (one run of the scene serves both checks);
//! - the law, here: the committed default law (data/law/default.json, `psd-fit calibrate --out
//!   data/law/default.json`) against the runs it was fitted on (`psd-fit check`), with bounds
//!   1.3 times the gap measured when the law was made (MEASURED), never above 15 % energy
//!   error. (The K = 4 `ci` scene against a K = 1.5 law, the guard before 2026-12-16, could not
//!   see a regression: its bounds had to cover the resolution gap, NRMSE 0.26 and 75 % energy.)

mod common;
use common::bin;

/// Largest train NRMSE and energy-per-cycle error of data/law/default.json over the default
/// runs when it was made (2026-12-16: p1-u60 0.0570, p1-u60 14.3 %).
const MEASURED: (f64, f64) = (0.0570, 0.143);
const MARGIN: f64 = 1.3;
const ENERGY_CAP: f64 = 0.15;

#[test]
fn default_law_follows_its_dem_runs() {
    let root = env!("CARGO_MANIFEST_DIR");
    let runs = std::path::Path::new(root).join("data/dem/k1.5");
    let mut dirs: Vec<_> = std::fs::read_dir(&runs)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("run.json").exists())
        .collect();
    dirs.sort();
    assert_eq!(dirs.len(), 9, "the nine default runs");
    let (nrmse, energy) = (MEASURED.0 * MARGIN, (MEASURED.1 * MARGIN).min(ENERGY_CAP));
    let o = bin()
        .args(["check", &format!("{root}/data/law/default.json")])
        .args(&dirs)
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
        "the default law left its DEM runs:\n{table}"
    );
}
