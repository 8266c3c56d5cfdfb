//! The fitting commands end to end on synthetic loops: calibrate, predict, export, check
//! (malformed inputs: tests/bad_input.rs).

mod common;
use common::{bin, tmp};

use std::path::Path;
use std::process::Output;

fn run(args: &[&str]) -> Output {
    bin().args(args).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

fn truth() -> fit::law::DamperLaw {
    fit::law::DamperLaw {
        pi_sd: 20.0,
        phi: fit::phi::Phi {
            x_max: 2.0,
            coefficients: vec![1.0, 1.1, 1.4, 2.0],
        },
        uy_over_r: 0.02,
        n: 2.0,
        beta: 0.55,
        dnu: 0.02,
        viscous_c_ns_per_m: 0.0,
        ..Default::default()
    }
}

/// Write synthetic loops as digitized-loop CSVs.
fn write_loops(dir: &Path) -> Vec<String> {
    let cases = fit::synth::loops(
        &truth(),
        0.03,
        &[1e6, 2e6],
        &[0.04, 0.06],
        1.0,
        2,
        100,
        0.02,
        3,
    );
    cases
        .iter()
        .map(|c| {
            let path = dir.join(format!("{}.csv", c.name));
            let mut s = format!(
                "# pressure_mpa = {}\n# radius_mm = 30\n# source = synthetic test loop\nu_mm,force_kn,cycle,t_s\n",
                c.conditions.pressure / 1e6
            );
            for k in 0..c.u.len() {
                s += &format!("{},{},{},{}\n", c.u[k] * 1e3, c.f[k] / 1e3, c.cycle[k], c.t[k]);
            }
            std::fs::write(&path, s).unwrap();
            path.display().to_string()
        })
        .collect()
}

#[test]
fn calibrate_predict_export_check() {
    let dir = tmp("flow");
    let loops = write_loops(&dir);
    let law = dir.join("law.json").display().to_string();
    let mut args = vec!["calibrate"];
    args.extend(loops.iter().map(|s| s.as_str()));
    args.extend(["--no-peaks", "--degree", "3", "--out", &law]);
    // a loop of the generating law, scored without being fitted
    args.extend(["--reference", &loops[0]]);
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("held_out"),
        "fit table with held-out rows: {out}"
    );
    assert!(out.contains("design table"), "{out}");
    let j: serde_json::Value = serde_json::from_slice(&std::fs::read(&law).unwrap()).unwrap();
    for k in [
        "law_version",
        "law",
        "parameters",
        "validity",
        "provenance",
        "cases",
        "warnings",
    ] {
        assert!(!j[k].is_null(), "law.json lacks {k}");
    }
    let pi = j["law"]["pi_sd"].as_f64().unwrap();
    assert!((pi - 20.0).abs() / 20.0 < 0.05, "pi_sd {pi}");
    let reference: Vec<&serde_json::Value> = j["cases"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["set"] == "reference")
        .collect();
    assert_eq!(reference.len(), 1, "one reference row");
    let e = reference[0]["metrics"]["nrmse"].as_f64().unwrap();
    assert!(e < 0.05, "the generating law's own loop: NRMSE {e}");
    let p0 = &j["parameters"][0];
    assert_eq!(p0["name"], "pi_sd");
    assert!(p0["std_error"].as_f64().unwrap() > 0.0);
    assert_eq!(j["validity"]["pressure_mpa"]["max"], 2.0);

    // predict inside and outside the envelope
    let pred = dir.join("pred.csv").display().to_string();
    let predict = |p: &str| {
        run(&[
            "predict",
            &law,
            "--p-mpa",
            p,
            "--u0-mm",
            "50",
            "--freq-hz",
            "1",
            "--cycles",
            "2",
            "--out",
            &pred,
        ])
    };
    let o = predict("1.5");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("warning"));
    let text = std::fs::read_to_string(&pred).unwrap();
    assert!(text.starts_with("t_s,u_mm,v_m_s,force_kn,z"));
    assert_eq!(text.lines().count(), 2 * 400 + 2);
    let o = predict("8");
    assert!(o.status.success());
    assert!(
        stderr(&o).contains("pressure_mpa = 8 is outside"),
        "{}",
        stderr(&o)
    );

    // exports
    for (fmt, needle) in [
        ("opensees-tcl", "uniaxialMaterial BoucWen 1 "),
        ("opensees-py", "ops.uniaxialMaterial('BoucWen', 1,"),
        ("csi-wen", "amplitude_mm,k_n_per_m,yield_n"),
        ("csv", "amplitude_mm,cycles,f_max_pos_kn"),
        ("json", "\"design\""),
    ] {
        let o = run(&["export", &law, "--format", fmt, "--amplitudes-mm", "40,60"]);
        assert!(o.status.success(), "{fmt}: {}", stderr(&o));
        let s = String::from_utf8_lossy(&o.stdout);
        assert!(s.contains(needle), "{fmt}: {s}");
    }

    // check: a loose bound passes, a tight one fails with exit 1
    let mut a = vec!["check", law.as_str()];
    a.extend(loops.iter().map(|s| s.as_str()));
    let mut ok = a.clone();
    ok.extend(["--max-nrmse", "0.2", "--max-energy-err", "0.5"]);
    assert_eq!(run(&ok).status.code(), Some(0));
    let mut bad = a.clone();
    bad.extend(["--max-nrmse", "0.0001", "--max-energy-err", "0.5"]);
    let o = run(&bad);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stdout).contains("FAIL"));
    let _ = std::fs::remove_dir_all(dir);
}

/// `calibrate --seeds` scores replicates without fitting them and gives the cases they
/// replicate their noise floor: the same number `check --seeds` holds the run to, on the
/// fitted case's every report (train) and on the replicate's (seed); a case without
/// replicates gets none, and a replicate of no fitted case is refused.
#[test]
fn calibrate_gives_replicated_cases_their_noise_floor() {
    let dir = tmp("seeds");
    let law = dir.join("law.json");
    let law_s = law.to_str().unwrap();
    let (fitted, other, seed) = (
        "data/dem/k1.5/p1-u60",
        "data/dem/k1.5/p5-u40",
        "data/dem/k1.5-seeds/p1-u60-s2",
    );
    // calibrate on `fitted` runs with the one replicate, quickly (no leave-one-out, no peaks)
    let calibrate = |fitted: &[&str]| {
        let tail = ["--seeds", seed, "--no-loo", "--no-peaks", "--out", law_s];
        run(&[&["calibrate"], fitted, &tail[..]].concat())
    };
    let o = calibrate(&[fitted, other]);
    assert!(o.status.success(), "{}", stderr(&o));
    let file: serde_json::Value = serde_json::from_slice(&std::fs::read(&law).unwrap()).unwrap();
    let floor_of = |name: &str, set: &str| {
        file["cases"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["name"] == name && c["set"] == set)
            .unwrap_or_else(|| panic!("no {set} case {name}"))["noise_floor"]
            .as_f64()
    };
    let floor = floor_of("p1-u60", "train").expect("the replicated case has a floor");
    assert_eq!(floor_of("p1-u60-s2", "seed"), Some(floor));
    assert_eq!(floor_of("p5-u40", "train"), None);
    // check --seeds prints the same floor (to 4 digits)
    let o = run(&[
        "check",
        law_s,
        fitted,
        "--seeds",
        seed,
        "--max-energy-err",
        "1",
    ]);
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    let printed = common::number_between(&out, ") = ", ";");
    assert!((printed - floor).abs() < 5e-5, "{printed} {floor}");
    assert!((fit::metrics::FLOOR_MIN..0.2).contains(&floor), "{floor}");
    // a replicate of a case that is not fitted
    let o = calibrate(&[other]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("--seeds p1-u60-s2: a replicate of none of the fitted cases"),
        "{}",
        stderr(&o)
    );
    let _ = std::fs::remove_dir_all(dir);
}
