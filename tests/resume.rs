//! Checkpoint and restart: a run interrupted by SIGINT (clean stop with a checkpoint) and then
//! killed with SIGKILL while resuming, resumed again, ends with the same trace, zones and
//! measurement files, byte for byte, as an uninterrupted run: for the sphere `ci` damper (the
//! uninterrupted run is the committed one-thread reference data/dem/ci-reference), and for the
//! polyhedron `ci-poly` one over two cycles (interrupted before its last cycle, whose peaks are
//! not yet reached; the uninterrupted run is the committed one-thread reference
//! data/dem/ci-poly-reference). The interrupted run's pieces run on
//! 2, 1 and 2 threads, so the same comparison shows that results do not depend on the thread
//! count, for polyhedra as for spheres.

mod common;
use common::{bin, tmp};

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Wait until the child has written a checkpoint newer than `after` (or has exited).
fn wait_for_checkpoint(child: &mut Child, dir: &Path, after: Option<std::time::SystemTime>) {
    let start = Instant::now();
    loop {
        if let Ok(m) = std::fs::metadata(dir.join("checkpoint.bin")) {
            let t = m.modified().unwrap();
            if after.map(|a| t > a).unwrap_or(true) {
                return;
            }
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before a checkpoint"
        );
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no checkpoint within 2 minutes"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// SIGINT the child and wait for it: it must exit with code 130. Returns its stderr.
fn interrupt(child: Child) -> String {
    let st = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(130), "{err}");
    err
}

fn spawn(args: &[&str]) -> Child {
    bin()
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

#[test]
fn interrupted_and_killed_run_resumes_bit_for_bit() {
    let reference = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/dem/ci-reference"
    ));
    resumes_bit_for_bit("ci", &[], reference);
}

/// Also the polyhedron damper's end-to-end check: outputs free of non-finite values, a
/// positive peak and the ledger closed. The uninterrupted run is the committed one-thread
/// reference data/dem/ci-poly-reference (`psd-fit simulate --preset ci-poly --cycles 2 --out
/// data/dem/ci-poly-reference --quiet --threads 1`, made by the engine before the polyhedra's
/// kept feature pairs and world-vertex table, 2026-12-17): a change of the polyhedron physics,
/// or a cache that changes a contact, shows here.
#[test]
fn interrupted_polyhedron_run_resumes_bit_for_bit() {
    let a = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/dem/ci-poly-reference"
    ));
    let j = resumes_bit_for_bit("ci-poly", &["--cycles", "2"], a);
    assert_eq!(j["scene"]["grains"]["shape"], "polyhedron");
    assert_eq!(j["diagnostics"]["nonfinite"], 0);
    let peak = j["peak_force_kn"][0]["max_kn"].as_f64().unwrap();
    assert!(peak > 0.0 && peak.is_finite(), "peak {peak}");
    // Measured 1.1e-4 (2026-12-15), as for spheres; 0.053 with the deepest-feature (EPA)
    // contact, whose face-on-face rocking the leapfrog pumped. The bound leaves a factor of
    // ten for round-off-level changes, not for a contact that makes energy.
    let closure = j["energy_closure"].as_f64().unwrap();
    assert!(closure < 1e-3, "ledger closure {closure}");
}

/// Interrupt, kill and resume a run of `preset` with `extra` arguments; its outputs must equal
/// those of the uninterrupted run in `a`. Returns the resumed run's run.json.
fn resumes_bit_for_bit(preset: &str, extra: &[&str], a: &Path) -> serde_json::Value {
    let b = tmp(&format!("broken-{preset}"));

    let bs = b.to_str().unwrap();
    let every = "0.005"; // minutes: a checkpoint every 0.3 s
    let mut args = vec![
        "simulate",
        "--preset",
        preset,
        "--quiet",
        "--threads",
        "2",
        "--checkpoint-every-min",
        every,
        "--out",
        bs,
    ];
    args.extend(extra);
    let mut child = spawn(&args);
    wait_for_checkpoint(&mut child, &b, None);
    // SIGINT: the run writes a checkpoint and stops with exit code 130
    let err = interrupt(child);
    assert!(err.contains("--resume"), "{err}");
    assert!(b.join("checkpoint.bin").exists());
    assert!(
        !b.join("run.json").exists(),
        "an interrupted run must not look complete"
    );
    bench_from_checkpoint(&b);

    // resume on one thread, and SIGKILL it after its next checkpoint
    let first = std::fs::metadata(b.join("checkpoint.bin"))
        .unwrap()
        .modified()
        .unwrap();
    let mut child = spawn(&[
        "simulate",
        "--resume",
        bs,
        "--quiet",
        "--threads",
        "1",
        "--checkpoint-every-min",
        every,
    ]);
    wait_for_checkpoint(&mut child, &b, Some(first));
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(!b.join("run.json").exists());

    // resume to the end
    let st = bin()
        .args(["simulate", "--resume", bs, "--quiet", "--threads", "2"])
        .status()
        .unwrap();
    assert!(st.success());
    assert!(
        !b.join("checkpoint.bin").exists(),
        "a finished run drops its checkpoint"
    );
    for f in ["trace.csv", "zones.csv", "measure.csv"] {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(x == y, "{f} differs after interruption and resume");
    }
    let ja: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("run.json")).unwrap()).unwrap();
    let jb: serde_json::Value =
        serde_json::from_slice(&std::fs::read(b.join("run.json")).unwrap()).unwrap();
    for k in [
        "energy_closure",
        "dissipated_j",
        "peak_force_kn",
        "steps",
        "seed",
        "grains",
    ] {
        assert_eq!(ja[k], jb[k], "run.json {k}");
    }
    // run.json names the command that started the run, then each of the two resumes
    let command = jb["command"].as_str().unwrap();
    assert!(
        command.contains(&format!("--preset {preset}"))
            && command.matches("; resumed: ").count() == 2,
        "run.json command: {command}"
    );
    assert!(
        !b.join("command.txt").exists(),
        "a finished run drops its command record"
    );
    let _ = std::fs::remove_dir_all(b);
    jb
}

/// `bench --from DIR` times 40 loading steps from the checkpoint in DIR and leaves DIR as
/// it was (the checkpoint byte for byte, no run.json): the steps it reports are the ones it
/// ran, from the checkpoint's step.
fn bench_from_checkpoint(dir: &Path) {
    let before = std::fs::read(dir.join("checkpoint.bin")).unwrap();
    let out = bin()
        .args(["bench", "--from", dir.to_str().unwrap(), "--steps", "40"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let line: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(line["loading_steps"], 40, "{line}");
    assert!(line["from_step"].as_u64().unwrap() > 0, "{line}");
    let speed = line["grain_steps_per_s"].as_f64().unwrap();
    assert!(speed.is_finite() && speed > 0.0, "{line}");
    assert_eq!(std::fs::read(dir.join("checkpoint.bin")).unwrap(), before);
    assert!(!dir.join("run.json").exists());
}

/// SIGINT in preparation, which keeps no checkpoint, stops the run at once with exit code 130
/// and leaves neither a checkpoint nor a run.json (the coarse-4 damper prepares for seconds).
#[test]
fn interrupted_preparation_stops_without_a_checkpoint() {
    let dir = tmp("prep-interrupted");
    let child = spawn(&[
        "simulate",
        "--preset",
        "coarse-4",
        "--quiet",
        "--threads",
        "1",
        "--out",
        dir.to_str().unwrap(),
    ]);
    // past the start-up, where the handler is installed; well before loading begins
    std::thread::sleep(Duration::from_millis(1500));
    let err = interrupt(child);
    assert!(err.contains("in preparation"), "{err}");
    assert!(!dir.join("checkpoint.bin").exists());
    assert!(!dir.join("run.json").exists());
    let _ = std::fs::remove_dir_all(dir);
}

/// A checkpoint copied into the directory of another scene is refused before anything runs,
/// with the first field that differs; with its own scene beside it, it passes that check.
#[test]
fn a_checkpoint_of_another_scene_is_refused() {
    let dir = tmp("foreign");
    let ds = dir.to_str().unwrap();
    let mut child = spawn(&[
        "simulate",
        "--preset",
        "ci",
        "--quiet",
        "--threads",
        "1",
        "--checkpoint-every-min",
        "0.005",
        "--out",
        ds,
    ]);
    wait_for_checkpoint(&mut child, &dir, None);
    interrupt(child);
    let ci = bin().args(["scene", "--preset", "ci"]).output().unwrap();
    std::fs::write(dir.join("scene.toml"), &ci.stdout).unwrap();
    // its own scene: the check passes and the run stops at the next flag (--threads 0)
    let o = bin()
        .args(["simulate", "--resume", ds, "--threads", "0"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("--threads 0"));
    let other = String::from_utf8_lossy(&ci.stdout).replace("seed = 1", "seed = 7");
    std::fs::write(dir.join("scene.toml"), other).unwrap();
    let o = bin()
        .args(["simulate", "--resume", ds, "--quiet"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("another scene") && err.contains("seed = 7"),
        "{err}"
    );
    assert!(!dir.join("run.json").exists());
    let _ = std::fs::remove_dir_all(dir);
}
