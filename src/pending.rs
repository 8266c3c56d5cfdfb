//! `psd-fit pending DIR...`: one `psd-fit simulate` line per run not yet made, so that a set of
//! reference runs goes to GNU parallel or a Slurm array unchanged. A run is a directory with a
//! `scene.toml`; it is made when its run.json exists, in progress when a checkpoint holds it
//! (then the line resumes it: a fresh start would throw the checkpoint away).

use crate::simulate::CHECKPOINT;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct PendingArgs {
    /// Run directories, or folders of them (searched one level down).
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Threads for each line (default: psd's, all cores).
    #[arg(long)]
    threads: Option<usize>,
}

/// The command that makes (or continues) the run in `dir`; None when it is made.
pub fn run_command(dir: &Path, threads: Option<usize>) -> Option<String> {
    if dir.join("run.json").exists() {
        return None;
    }
    let threads = threads
        .map(|t| format!(" --threads {t}"))
        .unwrap_or_default();
    let d = dir.display();
    Some(if dir.join(CHECKPOINT).exists() {
        format!("psd-fit simulate --resume {d} --quiet{threads}")
    } else {
        format!("psd-fit simulate {d}/scene.toml --out {d} --quiet{threads}")
    })
}

/// The run directories in `dir`: itself if it holds a scene, else its subdirectories that do
/// (links followed: a set may name a run of another set), in name order.
fn runs_in(dir: &Path) -> Result<Vec<PathBuf>, String> {
    let runs = crate::rundata::dirs_with(dir, "scene.toml", 1)?;
    if runs.is_empty() {
        return Err(format!(
            "{}: no scene.toml in it or in its subdirectories",
            dir.display()
        ));
    }
    Ok(runs)
}

pub fn run_pending(a: PendingArgs) -> Result<(), String> {
    if a.threads == Some(0) {
        return Err("--threads 0: give at least 1 thread".into());
    }
    let mut seen = std::collections::BTreeSet::new();
    for d in &a.dirs {
        for run in runs_in(d)? {
            // a linked run (k1.5/p1-u60 -> ladder/k1.5) is listed once
            let key = run.canonicalize().unwrap_or_else(|_| run.clone());
            if !seen.insert(key) {
                continue;
            }
            if let Some(line) = run_command(&run, a.threads) {
                println!("{line}");
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn made_in_progress_and_new_runs() {
        let root = std::env::temp_dir().join(format!("psd-pending-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        for (name, files) in [
            ("a", &["scene.toml", "run.json"][..]),
            ("b", &["scene.toml", CHECKPOINT][..]),
            ("c", &["scene.toml"][..]),
        ] {
            std::fs::create_dir_all(root.join(name)).unwrap();
            for f in files {
                std::fs::write(root.join(name).join(f), "").unwrap();
            }
        }
        assert_eq!(run_command(&root.join("a"), None), None);
        let b = run_command(&root.join("b"), Some(1)).unwrap();
        assert!(b.contains("--resume") && b.ends_with("--threads 1"), "{b}");
        let c = run_command(&root.join("c"), None).unwrap();
        assert!(
            c.contains("c/scene.toml --out") && !c.contains("--resume"),
            "{c}"
        );
        assert_eq!(runs_in(&root).unwrap().len(), 3);
        let _ = std::fs::remove_dir_all(root);
    }
}
