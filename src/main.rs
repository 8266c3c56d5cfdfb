//! `psd-fit`: the psd command line. It parses arguments, calls the engine and the fitting
//! layer, and prints; the work itself lives in the `dem` crate.

mod analysis;
mod design;
mod fidelity;
mod fitcli;
mod ladder;
mod liggghts;
mod limits;
mod opensees_server;
mod pending;
mod plots;
mod progress;
mod report;
mod rundata;
mod runlock;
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
    /// Fit the damper law to DEM runs, digitized loops and published peaks; writes law.json.
    Calibrate(fitcli::CalibrateArgs),
    /// Evaluate a law for a sinusoid or a displacement history; writes a loop CSV.
    Predict(fitcli::PredictArgs),
    /// Export a law for structural analysis (OpenSees, CSI) with its design table.
    Export(fitcli::ExportArgs),
    /// Size a damper: the pressure that meets a target peak force or Q_d at a design stroke,
    /// inside the law's envelope, with the law's uncertainty and the OpenSees card.
    Design(design::DesignArgs),
    /// Serve the whole law to OpenSees `genericClient` elements over TCP: Phi_u(|u|), memory and
    /// degradation included, for any displacement history.
    ServeOpensees(opensees_server::ServeArgs),
    /// Write a LIGGGHTS 3.8 deck of the same damper (grains in psd's prepared state, walls as
    /// STL meshes, the same contact law, servo and sinusoid), and beside it psd's own run of
    /// that sample (DIR/psd, to `simulate --resume`).
    ExportLiggghts(liggghts::ExportArgs),
    /// Turn a LIGGGHTS run of an exported deck into a run directory (trace.csv, run.json with
    /// "engine": "liggghts") that calibrate, check and report read.
    ImportLiggghts(liggghts::ImportArgs),
    /// Check a law against runs; exits 1 when a case exceeds a bound.
    Check(fitcli::CheckArgs),
    /// Write a Markdown report with PNG/SVG plots of runs, the law and the published peaks.
    Report(report::ReportArgs),
    /// The resolution / shape / frequency ladder: table and Pareto plot of error against run time.
    Ladder(ladder::LadderArgs),
    /// Print one `psd-fit simulate` line per run not yet made under the given directories
    /// (`--resume` where a checkpoint holds one), for GNU parallel or a Slurm array.
    Pending(pending::PendingArgs),
    /// List the built-in presets, or print one as a scene file to start from.
    Scene {
        /// Preset to print as TOML (all fields, defaults filled in).
        #[arg(long)]
        preset: Option<String>,
    },
}

fn main() -> ExitCode {
    // a closed pipe (`psd-fit export ... | head`) ends the program quietly, like other Unix
    // tools, instead of a panic in println!
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate(a) => simulate::run(a),
        Command::Bench(a) => simulate::bench(a),
        Command::Calibrate(a) => fitcli::run_calibrate(a),
        Command::Predict(a) => fitcli::run_predict(a),
        Command::Export(a) => fitcli::run_export(a),
        Command::Design(a) => design::run_design(a),
        Command::ServeOpensees(a) => opensees_server::run_serve(a),
        Command::ExportLiggghts(a) => liggghts::export(a),
        Command::ImportLiggghts(a) => liggghts::import(a),
        Command::Check(a) => match fitcli::run_check(a) {
            Ok(true) => Ok(()),
            Ok(false) => return ExitCode::from(1),
            Err(e) => Err(e),
        },
        Command::Report(a) => report::run_report(a),
        Command::Ladder(a) => ladder::run_ladder(a),
        Command::Pending(a) => pending::run_pending(a),
        Command::Scene { preset } => simulate::print_scene(preset.as_deref()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", limits::shorten(&e));
            if e.starts_with(dem::protocol::INTERRUPTED) {
                ExitCode::from(130)
            } else {
                ExitCode::from(2)
            }
        }
    }
}
