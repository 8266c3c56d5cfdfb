//! `psd-fit export-liggghts` and `psd-fit import-liggghts`: the same damper in LIGGGHTS 3.8,
//! the path past one machine (LIGGGHTS runs the deck under MPI on a cluster), and back into a
//! run directory that `calibrate`, `check` and `report` read.
//!
//! The export prepares the sample with psd (or takes a run directory's scene and prepares it
//! again: the preparation is deterministic for a seed) and writes, beside the deck, `psd/`: a
//! run directory holding the checkpoint of that sample at loading step 0, so that
//! `psd-fit simulate --resume DIR/psd` loads the very sample LIGGGHTS loads; and
//! `psd-released/`, the same sample with every contact's shear spring released, which is how
//! LIGGGHTS starts it (its data file carries no contact history): psd from there against
//! LIGGGHTS checks the deck like for like, psd from `psd/` against it adds the history's effect.

mod deck;
mod import;
pub mod stl;

use crate::progress::Bar;
use dem::output::write_atomic;
use std::path::{Path, PathBuf};

pub use import::{import, ImportArgs};

#[derive(clap::Args)]
pub struct ExportArgs {
    /// A scene file (TOML) or a run directory (the scene its run.json records, or its
    /// scene.toml, is prepared again: the preparation is deterministic for a seed).
    #[arg(required_unless_present = "preset", conflicts_with = "preset")]
    source: Option<PathBuf>,
    /// Built-in preset instead of a scene file.
    #[arg(long)]
    preset: Option<String>,
    /// Output directory of the deck.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    run: crate::simulate::RunOptions,
}

/// The scene of a source: a preset, a scene file, or a run directory's scene.toml.
fn source_scene(a: &ExportArgs) -> Result<(dem::scene::Scene, Option<PathBuf>), String> {
    match (&a.source, &a.preset) {
        (Some(dir), None) if dir.is_dir() => {
            // the scene as the run ran it (run.json), else the scene it was started from
            let (json, toml) = (dir.join("run.json"), dir.join("scene.toml"));
            let scene = if json.is_file() {
                let v: serde_json::Value = serde_json::from_slice(
                    &std::fs::read(&json).map_err(|e| format!("{}: {e}", json.display()))?,
                )
                .map_err(|e| format!("{}: {e}", json.display()))?;
                serde_json::from_value(v["scene"].clone())
                    .map_err(|e| format!("{}: scene: {e}", json.display()))?
            } else if toml.is_file() {
                crate::simulate::load_scene(Some(&toml), None)?
            } else {
                return Err(format!(
                    "{}: not a run directory (neither run.json nor scene.toml): give a run \
                     directory, a scene file or --preset NAME",
                    dir.display()
                ));
            };
            Ok((scene, Some(dir.clone())))
        }
        (path, preset) => Ok((
            crate::simulate::load_scene(path.as_ref(), preset.as_deref())?,
            None,
        )),
    }
}

/// A run directory's own preparation must be the one the export made again.
fn check_same_preparation(
    dir: &Path,
    sample: &dem::protocol::PreparedSample,
) -> Result<(), String> {
    let Ok(summary) = contract::RunSummary::read(dir) else {
        return Ok(()); // an unfinished run: no run.json to compare with
    };
    let p = &summary.preparation;
    let here = &sample.preparation;
    let same = summary.grains == here.grains
        && p.porosity_final == here.porosity_final
        && p.pressure_bottom_mpa == here.pressure_bottom_mpa
        && p.pressure_top_mpa == here.pressure_top_mpa;
    if !same {
        return Err(format!(
            "{}: preparing its scene again gave another sample ({} grains, porosity {:.6}, \
             plates {:.4} / {:.4} MPa) than its run.json records ({} grains, porosity {:.6}, \
             plates {:.4} / {:.4} MPa): the run was made by another psd version; export its \
             scene.toml with this version and compare against a run of this version",
            dir.display(),
            here.grains,
            here.porosity_final,
            here.pressure_bottom_mpa,
            here.pressure_top_mpa,
            summary.grains,
            p.porosity_final,
            p.pressure_bottom_mpa,
            p.pressure_top_mpa
        ));
    }
    Ok(())
}

pub fn export(a: ExportArgs) -> Result<(), String> {
    let (scene, run_dir) = source_scene(&a)?;
    a.run.check_cycles()?;
    // refuse what LIGGGHTS cannot run before the preparation is paid for
    let plan = dem::protocol::Plan::new(&scene, a.run.cycles).map_err(|e| e.to_string())?;
    deck::refuse_unsupported(&plan.resolved)?;
    let (_, pool) = crate::simulate::thread_pool(a.run.threads)?;
    let mut bar = Bar::new(a.run.quiet);
    let sample = pool
        .install(|| plan.prepare(&mut bar))
        .map_err(|e| e.to_string())?;
    bar.finish();
    if let Some(dir) = &run_dir {
        check_same_preparation(dir, &sample)?;
    }
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let deck = deck::build(&sample, &command, None)?;
    write_deck(&a.out, &deck)?;
    let out = &a.out;
    // psd's own run of the same sample, and of the sample as LIGGGHTS starts it (its data file
    // carries no contact history): run directories at loading step 0
    let psd = out.join("psd");
    let what = "prepared by the export; loaded with psd-fit simulate --resume";
    write_run_dir(
        &psd,
        &sample,
        &sample.checkpoint,
        &format!("{command} ({what})"),
    )?;
    let released = format!(
        "{command} ({what}; every contact's shear spring released, {:.3} J booked as slip, as \
         LIGGGHTS' data file starts the sample)",
        sample.released_shear_j
    );
    write_run_dir(
        &out.join("psd-released"),
        &sample,
        &sample.checkpoint_released,
        &released,
    )?;
    if !a.run.quiet {
        let p = &sample.preparation;
        eprintln!(
            "{} grains, porosity {:.3}, plates {:.3} / {:.3} MPa, housing {:.3} MPa -> {}\n\
             LIGGGHTS: cd {} && mpirun -np 2 liggghts -in in.psd -log log.liggghts > screen.txt\n\
             psd, the same sample: psd-fit simulate --resume {} (as LIGGGHTS starts it, no \
             shear springs: --resume {})",
            p.grains,
            p.porosity_final,
            p.pressure_bottom_mpa,
            p.pressure_top_mpa,
            p.housing_radial_mpa,
            out.display(),
            out.display(),
            psd.display(),
            out.join("psd-released").display()
        );
    }
    Ok(())
}

/// A run directory at loading step 0: the scene, the command that made it, the checkpoint.
fn write_run_dir(
    dir: &Path,
    sample: &dem::protocol::PreparedSample,
    checkpoint: &[u8],
    command: &str,
) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("creating {}: {e}", dir.display()))?;
    write_atomic(&dir.join("scene.toml"), sample.scene.to_toml().as_bytes())?;
    write_atomic(&dir.join("command.txt"), format!("{command}\n").as_bytes())?;
    write_atomic(&dir.join(crate::simulate::CHECKPOINT), checkpoint)
}

/// Write a deck's files and export.json into `out`.
fn write_deck(out: &Path, deck: &deck::Deck) -> Result<(), String> {
    std::fs::create_dir_all(out.join("meshes"))
        .map_err(|e| format!("creating {}: {e}", out.join("meshes").display()))?;
    for (name, bytes) in &deck.files {
        write_atomic(&out.join(name), bytes)?;
    }
    let json = serde_json::to_vec_pretty(&deck.info).map_err(|e| e.to_string())?;
    write_atomic(&out.join("export.json"), &json)
}

/// Whether `liggghts` (and, for several ranks, `mpirun`) can be started.
fn installed(program: &str) -> bool {
    std::process::Command::new(program)
        .arg("--version")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .stdin(std::process::Stdio::null())
        .status()
        .is_ok()
}

/// LIGGGHTS' speed on `scene`'s damper for `steps` loading steps on each of `ranks` MPI ranks,
/// in grain-steps/s (the loop time of its log): `psd-fit bench --vs-liggghts`. Err with what
/// to install where LIGGGHTS is missing.
pub fn bench(scene: &dem::scene::Scene, steps: u64, ranks: &[usize]) -> Result<Vec<f64>, String> {
    if !installed("liggghts") {
        return Err("liggghts is not installed (Debian: apt-get install liggghts)".into());
    }
    if ranks.iter().any(|&r| r > 1) && !installed("mpirun") {
        return Err("mpirun is not installed (Debian: apt-get install openmpi-bin)".into());
    }
    let plan = dem::protocol::Plan::new(scene, None).map_err(|e| e.to_string())?;
    deck::refuse_unsupported(&plan.resolved)?;
    let sample = plan
        .prepare(&mut dem::protocol::Silent)
        .map_err(|e| e.to_string())?;
    let deck = deck::build(&sample, "psd-fit bench --vs-liggghts", Some(steps))?;
    let dir = std::env::temp_dir().join(format!("psd-bench-liggghts-{}", std::process::id()));
    write_deck(&dir, &deck)?;
    let mut speeds = Vec::new();
    for &n in ranks {
        let log = format!("log.{n}");
        let screen = std::fs::File::create(dir.join(format!("screen.{n}")))
            .map_err(|e| format!("{}: {e}", dir.display()))?;
        let mut cmd = if n > 1 {
            let mut c = std::process::Command::new("mpirun");
            // SAFETY: geteuid has no preconditions.
            if unsafe { libc::geteuid() } == 0 {
                c.arg("--allow-run-as-root");
            }
            c.args(["-np", &n.to_string(), "liggghts"]);
            c
        } else {
            std::process::Command::new("liggghts")
        };
        // the Debian build segfaults with STL meshes under `-screen none`: screen to a file
        let st = cmd
            .args(["-in", "in.psd", "-log", &log])
            .current_dir(&dir)
            .stdout(screen)
            .stderr(std::process::Stdio::null())
            .status()
            .map_err(|e| format!("starting liggghts: {e}"))?;
        let text = std::fs::read_to_string(dir.join(&log)).unwrap_or_default();
        let Some((wall, _, done)) = import::loop_time(&text).filter(|_| st.success()) else {
            return Err(format!(
                "liggghts failed on {n} ranks (exit {st}); its output is in {}",
                dir.display()
            ));
        };
        speeds.push(sample.x.len() as f64 * done as f64 / wall.max(1e-9));
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(speeds)
}
