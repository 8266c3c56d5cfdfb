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
//! - the law, here: the committed default law (data/law/default.json, `psd-fit calibrate
//!   --variants --out data/law/default.json`) against each of the nine runs it was fitted on
//!   (`psd-fit check`), with bounds 1.3 times that case's gap measured when the law was made
//!   (MEASURED), the energy bound never above 15 % (the cap) except for the cases the
//!   law misses the cap on when it was made (OVER_CAP: they are bounded at 1.3 times their
//!   gap, so a regression there fails too, and the test fails once one of them meets the cap,
//!   so the list cannot go stale). (The K = 4 `ci` scene against a K = 1.5 law, the guard
//!   before 2026-12-16, could not see a regression: its bounds had to cover the resolution
//!   gap, NRMSE 0.26 and 75 % energy.)

mod common;
use common::bin;

/// Train NRMSE and largest energy-per-cycle error of data/law/default.json on each default
/// run when it was made (2026-12-17, family makris+memory+direction+kappa, from law.json's
/// `cases`).
const MEASURED: [(&str, f64, f64); 9] = [
    ("p1-u40", 0.0467, 0.250),
    ("p1-u60", 0.0376, 0.073),
    ("p2-u40", 0.0332, 0.159),
    ("p2-u60", 0.0303, 0.075),
    ("p3-u40", 0.0288, 0.089),
    ("p4-u40", 0.0275, 0.033),
    ("p4-u60", 0.0352, 0.075),
    ("p5-u40", 0.0291, 0.030),
    ("p5-u60", 0.0419, 0.100),
];
const MARGIN: f64 = 1.3;
const ENERGY_CAP: f64 = 0.15;
/// Runs whose energy error exceeded the cap when the law was made. p1-u40: the DEM's cycle 2
/// (2.91 kJ) dissipates less than its cycle 3 (3.07 kJ), which no law whose strength only
/// degrades can follow (the law: +25.0 % in cycle 2); p2-u40: +15.9 % in cycle 3. The dip is
/// partly the DEM's seed scatter: on seed 2 of the same case (data/dem/k1.5-seeds/p1-u40-s2,
/// not fitted) the law's worst cycle misses by 14.5 %.
const OVER_CAP: [&str; 2] = ["p1-u40", "p2-u40"];

/// The energy bound of a case: 1.3 times its measured gap, never above the cap except for the
/// cases OVER_CAP lists.
fn energy_bound(name: &str, energy: f64) -> f64 {
    let over = OVER_CAP.contains(&name);
    assert_eq!(
        over,
        energy > ENERGY_CAP,
        "{name}: OVER_CAP must list exactly the runs whose measured energy error exceeds the cap"
    );
    if over {
        energy * MARGIN
    } else {
        (energy * MARGIN).min(ENERGY_CAP)
    }
}

/// The cases with replicates (data/dem/k1.5-seeds: seeds 2 and 3).
const REPLICATED: [&str; 3] = ["p1-u40", "p1-u60", "p5-u60"];

/// The DEM's scatter as the law's noise floor: on each case with replicates the default law's
/// force NRMSE must be within max(0.03, 1.5 x the force NRMSE between the three seeds)
/// (`psd-fit check --seeds`, issue 13): the law follows its DEM as closely as one seed
/// follows another. When the law was made: 0.047 against 0.066 (p1-u40), 0.038 against 0.062
/// (p1-u60), 0.042 against 0.043 (p5-u60).
#[test]
fn default_law_is_within_the_dem_seed_scatter() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let law = root.join("data/law/default.json");
    for name in REPLICATED {
        let energy = MEASURED.iter().find(|m| m.0 == name).unwrap().2;
        let o = bin()
            .arg("check")
            .arg(&law)
            .arg(root.join("data/dem/k1.5").join(name))
            .arg("--seeds")
            .args([2, 3].map(|s| root.join(format!("data/dem/k1.5-seeds/{name}-s{s}"))))
            .args(["--max-energy-err", &energy_bound(name, energy).to_string()])
            .output()
            .unwrap();
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.code() == Some(0) && out.starts_with("noise floor: max(0.03, 1.5 x "),
            "{name}: the default law is not within the DEM's seed scatter:\n{out}{}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
}

#[test]
fn default_law_follows_its_dem_runs() {
    let root = env!("CARGO_MANIFEST_DIR");
    let runs = std::path::Path::new(root).join("data/dem/k1.5");
    let law = format!("{root}/data/law/default.json");
    let mut misses = Vec::new();
    for (name, nrmse, energy) in MEASURED {
        let energy_bound = energy_bound(name, energy);
        let o = bin()
            .args(["check", &law])
            .arg(runs.join(name))
            .args([
                "--max-nrmse",
                &(nrmse * MARGIN).to_string(),
                "--max-energy-err",
                &energy_bound.to_string(),
            ])
            .output()
            .unwrap();
        let table = String::from_utf8_lossy(&o.stdout).into_owned();
        println!("{table}");
        if o.status.code() != Some(0) {
            misses.push(format!(
                "{name}:\n{table}{}",
                String::from_utf8_lossy(&o.stderr)
            ));
        }
    }
    assert!(
        misses.is_empty(),
        "the default law left its DEM runs:\n{}",
        misses.join("\n")
    );
}
