//! Helpers shared by the command-line tests.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::Command;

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
