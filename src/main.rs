//! `psd-fit`: the psd command line. It parses arguments, calls the engine and the fitting
//! layer, and prints; the work itself lives in the `dem` crate.

mod progress;
mod simulate;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "psd-fit",
    version,
    about = "Pressurized sand damper: DEM runs and damper-law calibration"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Prepare a damper sample and cycle the piston; writes trace.csv, zones.csv, measure.csv, run.json.
    Simulate(simulate::Args),
    /// Time the engine: prepare a scene, then run a number of loading steps; prints grain-steps/s.
    Bench(simulate::BenchArgs),
    /// List the built-in presets, or print one as a scene file to start from.
    Scene {
        /// Preset to print as TOML (all fields, defaults filled in).
        #[arg(long)]
        preset: Option<String>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate(a) => simulate::run(a),
        Command::Bench(a) => simulate::bench(a),
        Command::Scene { preset } => simulate::print_scene(preset.as_deref()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
