//! `psd-fit simulate` end to end: the ci scene's ledger and servo, and determinism across
//! thread counts (bad scenes: tests/bad_input.rs).

mod common;
use common::{bin, tmp};

use std::path::Path;

fn simulate_ci_json(out: &Path, threads: &str, extra: &[&str]) -> serde_json::Value {
    common::simulate_ci(out, threads, extra);
    serde_json::from_slice(&std::fs::read(out.join("run.json")).unwrap()).unwrap()
}

/// The one-thread run of the ci scene is committed (data/dem/ci-reference, `psd-fit simulate
/// --preset ci --out data/dem/ci-reference --quiet --threads 1`; tests/surrogate_guard.rs
/// reruns it): a two-thread run that also writes VTK snapshots must match it byte for byte.
#[test]
fn ci_scene_closes_ledger_and_is_thread_independent() {
    let a = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/dem/ci-reference"
    ));
    let b = tmp("t2");
    // VTK snapshots must not change the results
    let ja = simulate_ci_json(&b, "2", &["--vtk-every", "10000"]);
    let pvd = std::fs::read_to_string(b.join("vtk/grains.pvd")).unwrap();
    let frames = pvd.matches("<DataSet ").count();
    assert!(frames >= 3, "{frames} frames in grains.pvd");
    let first = std::fs::read_to_string(b.join("vtk/grains_00000.vtp")).unwrap();
    assert!(
        first.contains("<VTKFile type=\"PolyData\"") && first.contains("Name=\"contact_force\"")
    );
    assert!(std::fs::read_to_string(b.join("vtk/walls_00000.vtp"))
        .unwrap()
        .contains("NumberOfPolys"));
    for f in ["trace.csv", "zones.csv", "measure.csv"] {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(!x.is_empty());
        assert!(
            x == y,
            "{f} on 2 threads differs from the 1-thread reference data/dem/ci-reference/{f}"
        );
    }
    let jr: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("run.json")).unwrap()).unwrap();
    assert_eq!(jr["threads"], 1);
    let closure = ja["energy_closure"].as_f64().unwrap();
    assert!(closure < 0.005, "ledger closure {closure}");
    assert_eq!(ja["energy_closure"], jr["energy_closure"]);
    let prep = &ja["preparation"];
    for k in ["pressure_bottom_mpa", "pressure_top_mpa"] {
        let p = prep[k].as_f64().unwrap();
        assert!((p - 1.0).abs() < 0.01, "{k} = {p} MPa, target 1 MPa");
    }
    assert_eq!(prep["servo_converged"], true);
    assert_eq!(ja["diagnostics"]["lost_contacts"], 0);
    // the contract fields of run.json
    for k in [
        "scene",
        "version",
        "seed",
        "grains",
        "steps",
        "dt_s",
        "wall_s",
        "grain_steps_per_s",
        "energy_closure",
        "peak_force_kn",
        "configuration",
        "pressure_mpa",
        "u0_mm",
        "freq_hz",
        "cycles",
        "dissipated_j",
    ] {
        assert!(!ja[k].is_null(), "run.json lacks {k}");
    }
    assert_eq!(ja["configuration"], "base");
    assert_eq!(ja["cycles"], 1);
    let peaks = ja["peak_force_kn"].as_array().unwrap();
    assert_eq!(peaks.len(), 1);
    assert!(peaks[0]["max_kn"].as_f64().unwrap() > 0.0);
    assert!(peaks[0]["min_kn"].as_f64().unwrap() < 0.0);
    let dissipated = ja["dissipated_j"].as_f64().unwrap();
    let work = ja["input_work_j"].as_f64().unwrap();
    // most of the work is dissipated (the rest changes the stored energy of the sample)
    assert!(
        dissipated > 0.5 * work,
        "dissipated {dissipated} J of {work} J"
    );
    let trace = std::fs::read_to_string(b.join("trace.csv")).unwrap();
    // the reference: slip is by far the main dissipation, the dashpots are orders smaller
    let cols: Vec<&str> = trace.lines().next().unwrap().split(',').collect();
    let last: Vec<f64> = trace
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    let col = |name: &str| last[cols.iter().position(|c| *c == name).unwrap()];
    assert!(col("e_slip_j") > 10.0 * col("e_dashpot_j"));
    let head = trace.lines().next().unwrap();
    for col in [
        "t_s",
        "u_mm",
        "v_m_s",
        "force_kn",
        "p_bottom_mpa",
        "p_top_mpa",
        "w_in_j",
        "e_slip_j",
        "closure",
    ] {
        assert!(head.split(',').any(|c| c == col), "trace.csv lacks {col}");
    }
    let _ = std::fs::remove_dir_all(b);
}

/// The partial sums' chunks (`numerics.sum_chunk_grains`) change the round-off of the step's
/// sums and nothing else. The ci scene at 128 grains a chunk (10 chunks of its 1,231 grains,
/// where the reference's 256 made 5): one and two threads give the same bytes, as at 256,
/// and against the committed 256-chunk reference data/dem/ci-reference the run is the same
/// physics, not the same bits. The plates' servo feeds on the wall-force sums, so their
/// round-off grows through the granular contacts like any 1-ulp change; measured
/// (2026-12-18): dissipation 6,002 -> 6,056 J (+0.9 %), the peaks 73.088 kN (equal) and
/// -89.06 -> -88.67 kN (0.44 %), the ledger closed to 7.6e-5 in both. The bounds, 3 % and a
/// closure below 1e-3, sit under the scatter between seeds of one K = 1.5 case (dissipation
/// 0.6-7 %, peaks 2-12 %: data/dem/k1.5 against data/dem/k1.5-seeds), so a chunk that lost
/// or doubled a grain's or a pair's sum fails them.
#[test]
fn sum_chunks_change_round_off_not_physics() {
    let reference = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/dem/ci-reference"
    ));
    let mut scene = dem::scene::Scene::preset("ci").unwrap();
    assert_eq!(
        scene.numerics.sum_chunk_grains, 256,
        "the ci reference's chunks"
    );
    scene.numerics.sum_chunk_grains = 128;
    let dir = tmp("chunks");
    let file = dir.join("ci-128.toml");
    std::fs::write(&file, scene.to_toml()).unwrap();
    let run = |threads: &str| {
        let out = dir.join(format!("t{threads}"));
        let st = bin()
            .arg("simulate")
            .arg(&file)
            .args(["--quiet", "--threads", threads, "--out"])
            .arg(&out)
            .status()
            .unwrap();
        assert!(st.success());
        let j: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("run.json")).unwrap()).unwrap();
        assert_eq!(j["scene"]["numerics"]["sum_chunk_grains"], 128);
        (out, j)
    };
    let ((one, j), (two, _)) = (run("1"), run("2"));
    for f in ["trace.csv", "zones.csv", "measure.csv"] {
        let (x, y) = (
            std::fs::read(one.join(f)).unwrap(),
            std::fs::read(two.join(f)).unwrap(),
        );
        assert!(
            x == y,
            "{f} differs between one and two threads at 128 grains a chunk"
        );
    }
    assert!(
        std::fs::read(one.join("trace.csv")).unwrap()
            != std::fs::read(reference.join("trace.csv")).unwrap(),
        "the chunks changed no bit of the trace: were they used?"
    );
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(reference.join("run.json")).unwrap()).unwrap();
    let near = |what: &str, a: f64, b: f64| {
        let rel = (a - b).abs() / b.abs();
        assert!(
            rel < 0.03,
            "{what}: {a} at 128 grains a chunk, {b} at 256 ({rel:.3})"
        );
    };
    let num = |v: &serde_json::Value| v.as_f64().unwrap();
    near(
        "dissipated_j",
        num(&j["dissipated_j"]),
        num(&r["dissipated_j"]),
    );
    for (c, (a, b)) in j["peak_force_kn"]
        .as_array()
        .unwrap()
        .iter()
        .zip(r["peak_force_kn"].as_array().unwrap())
        .enumerate()
    {
        near(
            &format!("cycle {} F+", c + 1),
            num(&a["max_kn"]),
            num(&b["max_kn"]),
        );
        near(
            &format!("cycle {} F-", c + 1),
            num(&a["min_kn"]),
            num(&b["min_kn"]),
        );
    }
    let closure = num(&j["energy_closure"]);
    assert!(closure < 1e-3, "ledger closure {closure}");
    let _ = std::fs::remove_dir_all(dir);
}

/// A frictional preparation whose servo runs out of time (2 ms) with the plates outside the
/// tolerance loads anyway, as the user's consolidation asked, but the run ends with exit 2 and
/// a message naming preparation.max_servo_time_s, and its run.json says servo_converged:
/// false: a run not at the pressure it is labelled with never looks like a good one. (Plates
/// that end within the tolerance without having held it for the hold window only warn.)
#[test]
fn an_unconverged_servo_fails_the_run() {
    let dir = tmp("servo");
    let scene = dir.join("short-servo.toml");
    std::fs::write(
        &scene,
        "[grains]\nradius_min_mm = 8.0\nradius_max_mm = 16.0\n[housing]\nlength_mm = 310.0\n\
         [loading]\ncycles = 1\namplitude_mm = 5.0\nfrequency_hz = 50.0\n\
         [preparation]\nconsolidation = \"frictional\"\nmax_servo_time_s = 0.002\n",
    )
    .unwrap();
    let out = dir.join("out");
    let o = common::bin()
        .args(["simulate", "--quiet", "--threads", "1"])
        .arg(&scene)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("did not hold p = 1 MPa") && err.contains("preparation.max_servo_time_s"),
        "{err}"
    );
    let run: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["preparation"]["servo_converged"], false);
    let plate = run["preparation"]["pressure_top_mpa"].as_f64().unwrap();
    assert!(
        (plate - 1.0).abs() > 0.01,
        "the plates are off: {plate} MPa"
    );
    let _ = std::fs::remove_dir_all(dir);
}

/// scripts/build-long-run-pgo (the long-run build with profile-guided optimization) is valid
/// bash, and where this toolchain's llvm-profdata is missing it stops before it builds
/// anything, saying how to get it. Its build and its replay of the committed references are
/// too long for the tests (two full builds: 8 min 34 s on two cores); reports/performance.md,
/// "twelfth sitting", has a run of it.
#[test]
fn the_pgo_build_says_how_to_get_llvm_profdata() {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/build-long-run-pgo");
    let syntax = std::process::Command::new("bash")
        .arg("-n")
        .arg(&script)
        .output()
        .unwrap();
    assert!(
        syntax.status.success(),
        "{}",
        String::from_utf8_lossy(&syntax.stderr)
    );
    let o = std::process::Command::new("bash")
        .arg(&script)
        .env("LLVM_PROFDATA", "/nonexistent/llvm-profdata")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("/nonexistent/llvm-profdata")
            && err.contains("rustup component add llvm-tools")
            && !err.contains("building"),
        "{err}"
    );
}
