//! `export-liggghts` and `import-liggghts` without LIGGGHTS (CI checks the deck's structure;
//! reports/liggghts/ holds the run of a deck in LIGGGHTS 3.8 against psd on the same sample):
//! the deck holds the prepared sample, the walls and the law psd ran; psd's own copy of the
//! sample (DIR/psd) loads to the same trace, byte for byte, as a straight run; an imported
//! LIGGGHTS output becomes a run directory that `report` and `check` read; hostile inputs are
//! refused with the field named.

mod common;
use common::{bin, tmp};

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn run_ok(args: &[&str]) -> String {
    let out = bin().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "psd-fit {args:?} failed: {err}");
    err
}

fn run_fails(args: &[&str]) -> String {
    let out = bin().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "psd-fit {args:?}: {err}");
    err
}

/// Triangles of an ASCII STL file and the volume they enclose (divergence theorem).
fn stl_triangles(path: &Path) -> (usize, f64) {
    let text = std::fs::read_to_string(path).unwrap();
    let v: Vec<[f64; 3]> = text
        .lines()
        .filter_map(|l| l.trim().strip_prefix("vertex "))
        .map(|l| {
            let x: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            [x[0], x[1], x[2]]
        })
        .collect();
    assert_eq!(v.len() % 3, 0);
    let vol = v
        .chunks(3)
        .map(|t| {
            let (a, b, c) = (t[0], t[1], t[2]);
            let cr = [
                b[1] * c[2] - b[2] * c[1],
                b[2] * c[0] - b[0] * c[2],
                b[0] * c[1] - b[1] * c[0],
            ];
            (a[0] * cr[0] + a[1] * cr[1] + a[2] * cr[2]) / 6.0
        })
        .sum();
    (v.len() / 3, vol)
}

/// The `ci` damper's deck for one cycle into `out`.
fn export_ci(out: &str, extra: &[&str]) {
    let mut args = vec![
        "export-liggghts",
        "--preset",
        "ci",
        "--out",
        out,
        "--cycles",
        "1",
        "--quiet",
    ];
    args.extend_from_slice(extra);
    run_ok(&args);
}

/// The `ci` deck for one cycle and psd's load of its sample (`DECK/psd`, `--resume` on one
/// thread), made once and shared by the tests that read them: a preparation and a loading
/// fewer. A panic here leaves it unmade, so the next test that asks tries again.
fn shared_deck() -> &'static Path {
    static DECK: OnceLock<PathBuf> = OnceLock::new();
    DECK.get_or_init(|| {
        let deck = tmp("lg-deck");
        let d = deck.to_str().unwrap();
        export_ci(d, &["--threads", "2"]);
        for run in ["psd", "psd-released"] {
            run_ok(&[
                "simulate",
                "--resume",
                &format!("{d}/{run}"),
                "--quiet",
                "--threads",
                "1",
            ]);
        }
        deck
    })
}

#[test]
fn the_deck_holds_the_prepared_sample_and_psd_loads_it_as_a_straight_run() {
    let deck = shared_deck();
    // the straight run: the committed `ci` reference run (one cycle, `psd-fit simulate
    // --preset ci`; tests/simulate_cli.rs checks that a fresh run reproduces it)
    let straight = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/dem/ci-reference"
    ));
    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(deck.join("export.json")).unwrap()).unwrap();
    let n = info["grains"].as_u64().unwrap() as usize;
    assert!(n > 500, "{n} grains");

    // grains.data: every grain inside the housing and between the plates, at rest
    let data = std::fs::read_to_string(deck.join("grains.data")).unwrap();
    assert!(data.contains(&format!("{n} atoms")));
    let atoms: Vec<Vec<f64>> = data
        .split("Atoms\n\n")
        .nth(1)
        .unwrap()
        .split("\n\nVelocities")
        .next()
        .unwrap()
        .lines()
        .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(atoms.len(), n);
    let (zb, zt) = (
        info["plate_bottom_mm"].as_f64().unwrap() * 1e-3,
        info["plate_top_mm"].as_f64().unwrap() * 1e-3,
    );
    for a in &atoms {
        let (r, x, y, z) = (a[2] / 2.0, a[4], a[5], a[6]);
        assert!((0.0079..=0.0161).contains(&r), "radius {r}");
        assert!((2000.0..3000.0).contains(&a[3]), "density {}", a[3]);
        assert!(
            (x * x + y * y).sqrt() + r < 0.0945 + 1e-3,
            "grain outside the housing"
        );
        assert!(
            z - r > zb - 1e-3 && z + r < zt + 1e-3,
            "grain beyond a plate"
        );
    }

    // the input script: the law, the walls, the servo, the sinusoid, the outputs
    let input = std::fs::read_to_string(deck.join("in.psd")).unwrap();
    for needle in [
        "read_data grains.data",
        "pair_style gran model hooke/stiffness tangential history absolute_damping on",
        "property/global kn peratomtypepair 12",
        "property/global coefficientFriction peratomtypepair 12",
        "zcylinder 9.45e-2 0.0 0.0 absolute_damping on",
        "meshes plate_bottom plate_top rod body0 absolute_damping on",
        "fix move_rod all move/mesh mesh rod wiggle amplitude 0.0 0.0 4e-2 period 5e-2",
        "fix move_body0 all move/mesh mesh body0 wiggle amplitude 0.0 0.0 4e-2 period 5e-2",
        "linear/variable v_zero v_zero v_v_in",
        "variable force_kn equal -(f_rod[3]+f_body0[3])/1000.0",
        "file trace.txt",
        "file force_avg.txt",
        "fix integrate all nve/sphere",
    ] {
        assert!(input.contains(needle), "in.psd lacks `{needle}`:\n{input}");
    }
    let steps = info["loading_steps"].as_u64().unwrap();
    assert!(input.contains(&format!("run {steps}")));

    // meshes: the sphere encloses the sphere's volume; the plates are flat annuli
    let (tris, vol) = stl_triangles(&deck.join("meshes/body0.stl"));
    assert_eq!(tris, 1280);
    let exact = 4.0 / 3.0 * std::f64::consts::PI * 0.03f64.powi(3);
    // facets whose planes lie at R on average enclose a little more than the sphere: 0.3 %
    // at this subdivision (1,280 facets)
    assert!(
        (vol / exact - 1.0).abs() < 5e-3,
        "sphere volume {vol} vs {exact}"
    );
    for m in ["rod", "plate_bottom", "plate_top"] {
        assert!(stl_triangles(&deck.join(format!("meshes/{m}.stl"))).0 > 50);
    }

    // psd's copy of the sample (loaded by `shared_deck`) loads exactly as a run that never
    // stopped after preparing
    let a = std::fs::read(deck.join("psd/trace.csv")).unwrap();
    let b = std::fs::read(straight.join("trace.csv")).unwrap();
    assert!(a == b, "the exported sample loaded to another trace");
    let (ja, jb): (serde_json::Value, serde_json::Value) = (
        serde_json::from_slice(&std::fs::read(deck.join("psd/run.json")).unwrap()).unwrap(),
        serde_json::from_slice(&std::fs::read(straight.join("run.json")).unwrap()).unwrap(),
    );
    assert_eq!(ja["preparation"], jb["preparation"]);
    assert_eq!(ja["peak_force_kn"], jb["peak_force_kn"]);

    // a run directory exports the same deck (its scene prepared again, checked against it)
    let again = tmp("lg-again");
    let st = straight.to_str().unwrap();
    run_ok(&[
        "export-liggghts",
        st,
        "--out",
        again.to_str().unwrap(),
        "--cycles",
        "1",
        "--quiet",
    ]);
    let data2 = std::fs::read(again.join("grains.data")).unwrap();
    assert!(
        data2 == data.as_bytes(),
        "the run directory exported another sample"
    );
}

/// `psd-released/` is the exported sample as LIGGGHTS starts it, every contact's shear spring
/// at zero: the energy the release took out is the strain energy the sample lacks at the
/// first sample, it is booked as slip so the ledger still closes, and the springs' history
/// changes the loop (so the like-for-like check of the deck needs this start).
#[test]
fn the_released_sample_lacks_the_shear_springs_and_its_ledger_closes() {
    let deck = shared_deck();
    // the export's command.txt, which the finished run carries in run.json's command
    let run: serde_json::Value =
        serde_json::from_slice(&std::fs::read(deck.join("psd-released/run.json")).unwrap())
            .unwrap();
    let command = run["command"].as_str().unwrap();
    let released = common::number_between(command, "released, ", " J booked as slip");
    let read = |run: &str| {
        let trace = contract::Trace::read(&deck.join(run).join("trace.csv")).unwrap();
        let json: serde_json::Value =
            serde_json::from_slice(&std::fs::read(deck.join(run).join("run.json")).unwrap())
                .unwrap();
        (trace, json)
    };
    let ((kept, kept_json), (freed, freed_json)) = (read("psd"), read("psd-released"));
    let energy = |t: &contract::Trace, f: fn(&contract::TraceRow) -> Option<f64>| {
        f(&t.rows[0]).expect("psd's trace has the ledger")
    };
    let (s0, s1) = (
        energy(&kept, |r| r.e_strain_j),
        energy(&freed, |r| r.e_strain_j),
    );
    assert!(
        released > 0.0 && released < 0.05 * s0,
        "released {released} J of {s0} J stored"
    );
    // the first row is one step in: the springs have begun to build up again (0.5 % on ci)
    assert!(
        ((s0 - s1) - released).abs() < 0.05 * released,
        "strain {s0} -> {s1} J, released {released} J"
    );
    assert!(
        energy(&freed, |r| r.e_slip_j) - energy(&kept, |r| r.e_slip_j) > 0.9 * released,
        "the release is not booked as slip"
    );
    for j in [&kept_json, &freed_json] {
        let c = j["energy_closure"].as_f64().unwrap();
        assert!(c.abs() < 1e-3, "closure {c}");
    }
    assert_ne!(
        kept_json["peak_force_kn"], freed_json["peak_force_kn"],
        "the shear springs' history made no difference to the loop"
    );
}

/// LIGGGHTS' outputs made from a psd trace: fix print rows (t, u, F, plates, pressures,
/// kinetic energy), ave/time windows, and the log's loop line.
fn fake_liggghts_output(deck: &Path, from: &Path, steps: u64) {
    let trace = contract::Trace::read(&from.join("trace.csv")).unwrap();
    let mut t = String::from(
        "t_s u_mm force_kn z_plate_bottom_mm z_plate_top_mm p_bottom_mpa p_top_mpa e_kinetic_j\n",
    );
    let mut avg = String::from("# Time-averaged data for fix force_avg\n# TimeStep v_force_kn\n");
    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(deck.join("export.json")).unwrap()).unwrap();
    let dt = info["dt_s"].as_f64().unwrap();
    for r in trace.rows.iter().skip(1) {
        t += &format!(
            "{} {} {} {} {} {} {} {}\n",
            r.t_s,
            r.u_mm,
            r.force_kn,
            r.z_plate_bottom_mm,
            r.z_plate_top_mm,
            r.p_bottom_mpa,
            r.p_top_mpa,
            r.e_kinetic_j
        );
        avg += &format!("{} {}\n", (r.t_s / dt).round(), r.force_avg_kn);
    }
    std::fs::write(deck.join("trace.txt"), t).unwrap();
    std::fs::write(deck.join("force_avg.txt"), avg).unwrap();
    std::fs::write(
        deck.join("log.liggghts"),
        format!("run {steps}\nLoop time of 12.5 on 2 procs for {steps} steps with 1231 atoms\n"),
    )
    .unwrap();
}

#[test]
fn an_imported_liggghts_run_is_a_run_directory_report_and_check_read() {
    let (deck, run, rep) = (shared_deck(), tmp("lg-imp-run"), tmp("lg-imp-report"));
    let d = deck.to_str().unwrap();
    let psd = deck.join("psd");
    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(deck.join("export.json")).unwrap()).unwrap();
    let steps = info["loading_steps"].as_u64().unwrap();

    // before LIGGGHTS ran: the error says what to run
    let r = run.to_str().unwrap();
    let err = run_fails(&["import-liggghts", d, "--out", r]);
    assert!(
        err.contains("trace.txt") && err.contains("liggghts -in in.psd"),
        "{err}"
    );

    fake_liggghts_output(deck, &psd, steps);
    run_ok(&["import-liggghts", d, "--out", r]);
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("run.json")).unwrap()).unwrap();
    assert_eq!(json["engine"], "liggghts");
    assert!(json["energy_closure"].is_null());
    assert_eq!(json["mpi_ranks"], 2);
    // the piston's work by the trapezoidal rule over the samples against psd's every-step sum
    let (a, b) = (
        contract::Trace::read(&run.join("trace.csv")).unwrap(),
        contract::Trace::read(&psd.join("trace.csv")).unwrap(),
    );
    let (wa, wb) = (
        a.rows.last().unwrap().w_piston_j,
        b.rows.last().unwrap().w_piston_j,
    );
    assert!(
        (wa / wb - 1.0).abs() < 0.02,
        "piston work {wa} J vs psd {wb} J"
    );
    assert!(a
        .rows
        .iter()
        .all(|r| r.e_slip_j.is_none() && r.housing_radial_mpa.is_none()));
    // the cycle peaks of the samples: within the every-step peaks of psd
    let (pa, pb) = (&json["peak_force_kn"][0], {
        let j: serde_json::Value =
            serde_json::from_slice(&std::fs::read(psd.join("run.json")).unwrap()).unwrap();
        j["peak_force_kn"][0].clone()
    });
    let (ma, mb) = (
        pa["max_kn"].as_f64().unwrap(),
        pb["max_kn"].as_f64().unwrap(),
    );
    assert!(ma <= mb && ma > 0.9 * mb, "{ma} vs {mb}");

    // report reads it (no ledger, said so); check reads it
    let err = run_ok(&[
        "report",
        r,
        "--out",
        rep.to_str().unwrap(),
        "--law",
        "data/law/default.json",
    ]);
    let md = std::fs::read_to_string(rep.join("report.md")).unwrap_or_default();
    assert!(
        md.contains("A run of liggghts: no energy ledger"),
        "{err}\n{md}"
    );
    let out = bin()
        .args([
            "check",
            "data/law/default.json",
            r,
            "--max-nrmse",
            "1",
            "--max-energy-err",
            "1",
        ])
        .output()
        .unwrap();
    assert!(
        matches!(out.status.code(), Some(0) | Some(1)),
        "check could not read the imported run: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        table.contains("NRMSE") && table.lines().count() == 2,
        "{table}"
    );

    // an unfinished LIGGGHTS run, and a row that blew up
    std::fs::write(
        deck.join("log.liggghts"),
        "Loop time of 1.0 on 2 procs for 100 steps with 1231 atoms\n",
    )
    .unwrap();
    let err = run_fails(&["import-liggghts", d, "--out", r]);
    assert!(
        err.contains("100 steps") && err.contains(&steps.to_string()),
        "{err}"
    );
    fake_liggghts_output(deck, &psd, steps);
    let mut t = std::fs::read_to_string(deck.join("trace.txt")).unwrap();
    t += "0.06 1.0 nan 0 0 1 1 0\n";
    std::fs::write(deck.join("trace.txt"), t).unwrap();
    let err = run_fails(&["import-liggghts", d, "--out", r]);
    assert!(err.contains("finite"), "{err}");
}

#[test]
fn what_liggghts_cannot_run_is_refused_before_the_preparation() {
    let out = tmp("lg-refuse");
    let o = out.to_str().unwrap();
    let err = run_fails(&["export-liggghts", "--preset", "ci-poly", "--out", o]);
    assert!(
        err.contains("grains.shape") && err.contains("sphere"),
        "{err}"
    );
    // rolling resistance
    let scene = out.join("rolling.toml");
    let text = String::from_utf8(
        bin()
            .args(["scene", "--preset", "ci"])
            .output()
            .unwrap()
            .stdout,
    )
    .unwrap()
    .replace(
        "[contact.grain_grain]\n",
        "[contact.grain_grain]\nrolling_friction = 0.1\n",
    );
    std::fs::write(&scene, text).unwrap();
    let err = run_fails(&[
        "export-liggghts",
        scene.to_str().unwrap(),
        "--out",
        o,
        "--cycles",
        "1",
    ]);
    assert!(err.contains("rolling_friction"), "{err}");
    assert!(
        !out.join("in.psd").exists(),
        "a refused export wrote a deck"
    );
    let err = run_fails(&[
        "export-liggghts",
        "--preset",
        "ci",
        "--out",
        o,
        "--cycles",
        "0",
    ]);
    assert!(err.contains("--cycles 0"), "{err}");
    let err = run_fails(&["import-liggghts", o, "--out", o]);
    assert!(err.contains("export.json"), "{err}");
}

/// `bench --vs-liggghts` where LIGGGHTS cannot be found: psd's own timing, then a line that
/// says what to install (never a failure, never a made-up ratio).
#[test]
fn bench_says_when_liggghts_is_not_installed() {
    let empty = tmp("lg-no-path");
    let out = bin()
        .args(["bench", "--preset", "ci", "--steps", "50", "--vs-liggghts"])
        .env("PATH", &empty)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2, "{text}");
    assert!(lines[0]["grain_steps_per_s"].as_f64().unwrap() > 0.0);
    let msg = lines[1]["liggghts"].as_str().unwrap();
    assert!(
        msg.contains("not installed") && msg.contains("apt-get install liggghts"),
        "{msg}"
    );
}
