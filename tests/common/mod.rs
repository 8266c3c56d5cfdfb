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
