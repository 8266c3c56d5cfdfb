//! Helpers shared by the command-line tests.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::Command;

/// The number printed in `text` between `before` and `after`; panics, naming the text, if
/// there is none.
pub fn number_between(text: &str, before: &str, after: &str) -> f64 {
    text.split(before)
        .nth(1)
        .and_then(|x| x.split(after).next())
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("no number between {before:?} and {after:?} in {text}"))
}

/// The psd-fit binary under test.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_psd-fit"))
}

/// A fresh, empty temporary directory unique to this test process.
pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("psd-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Run the `ci` preset into `out` on `threads` threads with `extra` arguments; panics on failure.
pub fn simulate_ci(out: &std::path::Path, threads: &str, extra: &[&str]) {
    simulate_preset("ci", out, threads, extra);
}

/// Run `preset` into `out` on `threads` threads with `extra` arguments; panics on failure.
pub fn simulate_preset(preset: &str, out: &std::path::Path, threads: &str, extra: &[&str]) {
    let st = bin()
        .args([
            "simulate",
            "--preset",
            preset,
            "--quiet",
            "--threads",
            threads,
        ])
        .args(extra)
        .arg("--out")
        .arg(out)
        .status()
        .unwrap();
    assert!(st.success(), "psd-fit simulate --preset {preset} failed");
}

/// A minimal valid law file (Makris' form, one pressure and stroke), for tests that edit it.
pub fn good_law() -> serde_json::Value {
    serde_json::json!({
        "law_version": 1, "psd_version": "t", "equations": "",
        "law": {"pi_sd": 10.0, "phi": {"x_max": 2.0, "coefficients": [1.0, 1.2]},
                "uy_over_r": 0.02, "n": 2.0, "beta": 0.5, "dnu": 0.0, "viscous_c_ns_per_m": 0.0},
        "parameters": [], "correlations": null,
        "validity": {"pressure_mpa": {"min": 1.0, "max": 1.0}, "u0_mm": {"min": 40.0, "max": 40.0},
                     "radius_mm": {"min": 30.0, "max": 30.0}, "freq_hz": null, "cycles": {"min": 1.0, "max": 3.0}},
        "provenance": [], "cases": [], "warnings": []
    })
}

/// `predict LAW` for one 40 mm cycle at 1 MPa and 1 Hz into `out`.
pub fn predict_args(law: &str, out: &str) -> Vec<String> {
    [
        "predict",
        law,
        "--p-mpa",
        "1",
        "--u0-mm",
        "40",
        "--freq-hz",
        "1",
        "--cycles",
        "1",
        "--out",
        out,
    ]
    .map(String::from)
    .to_vec()
}
