//! The bad-input catalog: malformed scenes, law files, loop CSVs and command lines. Each one
//! exits with code 2 and one message that names the field, never panics, and leaves no output
//! file behind.

mod common;
use common::{bin, good_law, predict_args, tmp};

use std::path::Path;

/// Run psd-fit; assert exit 2, the message names `field`, no panic, and `out` was not written.
fn refused(args: &[&str], field: &str, out: &Path, case: &str) {
    let o = bin().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{case}: exit {:?}: {err}",
        o.status.code()
    );
    assert!(
        err.contains(field),
        "{case}: the message does not name `{field}`: {err}"
    );
    assert!(!err.contains("panicked"), "{case}: {err}");
    assert!(
        !out.exists()
            || std::fs::read_dir(out)
                .map(|mut d| d.next().is_none())
                .unwrap_or(false),
        "{case}: output left behind at {}",
        out.display()
    );
}

/// Write each case's text to `NAME.ext` in `dir`, run the command `args(input, output)` builds,
/// and check the refusal (the output path must stay unwritten).
fn refuse_each(
    dir: &Path,
    ext: &str,
    cases: &[(&str, String, &str)],
    args: impl Fn(&str, &str) -> Vec<String>,
) {
    for (name, text, field) in cases {
        let input = dir.join(format!("{name}.{ext}"));
        std::fs::write(&input, text).unwrap();
        let out = dir.join(format!("{name}-out"));
        let a = args(input.to_str().unwrap(), out.to_str().unwrap());
        let a: Vec<&str> = a.iter().map(|s| s.as_str()).collect();
        refused(&a, field, &out, name);
    }
}

const SCENES: &[(&str, &str, &str)] = &[
    (
        "unknown-field",
        "[grains]\nradius_mim_mm = 2.0\n",
        "radius_mim_mm",
    ),
    ("unknown-top-level", "colour = 3\n", "colour"),
    (
        "negative-radius",
        "[grains]\nradius_min_mm = -2.0\n",
        "grains.radius_min_mm",
    ),
    (
        "swapped-radii",
        "[grains]\nradius_min_mm = 5.0\nradius_max_mm = 4.0\n",
        "grains.radius_min_mm",
    ),
    (
        "sphere-too-big",
        "[piston]\nbodies = [{ kind = \"sphere\", radius_mm = 100.0 }]\n",
        "piston.bodies[0]",
    ),
    (
        "dt-above-critical",
        "[numerics]\ndt_s = 1e-4\n",
        "numerics.dt_s",
    ),
    ("wrong-type", "[loading]\ncycles = \"three\"\n", "cycles"),
    (
        "nan-pressure",
        "[pressure]\npressure_mpa = nan\n",
        "pressure.pressure_mpa",
    ),
    (
        "inf-amplitude",
        "[loading]\namplitude_mm = inf\n",
        "loading.amplitude_mm",
    ),
    (
        "zero-density",
        "[grains]\ndensity_kg_m3 = 0.0\n",
        "grains.density_kg_m3",
    ),
    (
        "porosity-range",
        "[grains]\nporosity = 1.5\n",
        "grains.porosity",
    ),
    (
        "negative-friction",
        "[contact.grain_grain]\nfriction = -0.1\n",
        "contact.grain_grain.friction",
    ),
    (
        "damping-range",
        "[contact.grain_housing]\ndamping_ratio = 1.5\n",
        "contact.grain_housing.damping_ratio",
    ),
    ("zero-cycles", "[loading]\ncycles = 0\n", "loading.cycles"),
    (
        "negative-frequency",
        "[loading]\nfrequency_hz = -20.0\n",
        "loading.frequency_hz",
    ),
    (
        "bad-plate-mode",
        "[pressure]\nplates = \"floating\"\n",
        "plates",
    ),
    (
        "bad-body-kind",
        "[piston]\nbodies = [{ kind = \"cone\", radius_mm = 30.0 }]\n",
        "cone",
    ),
    ("truncated", "[grains\nradius_min", "scene"),
    ("unknown-shape", "[grains]\nshape = \"cube\"\n", "shape"),
    (
        "poly-rolling",
        "[grains]\nshape = \"polyhedron\"\n[contact.grain_grain]\nrolling_friction = 0.1\n",
        "contact.grain_grain.rolling_friction",
    ),
    (
        "poly-vertices",
        "[grains]\nshape = \"polyhedron\"\n[grains.polyhedron]\nvertices_min = 30\nvertices_max = 20\n",
        "grains.polyhedron.vertices_min",
    ),
    (
        "poly-aspect",
        "[grains]\nshape = \"polyhedron\"\n[grains.polyhedron]\naspect = [1.0, 0.0, 0.5]\n",
        "grains.polyhedron.aspect[1]",
    ),
    (
        "poly-templates",
        "[grains]\nshape = \"polyhedron\"\n[grains.polyhedron]\ntemplates = 0\n",
        "grains.polyhedron.templates",
    ),
    (
        "poly-roughness",
        "[grains]\nshape = \"polyhedron\"\n[grains.polyhedron]\nroughness = 0.9\n",
        "grains.polyhedron.roughness",
    ),
    (
        "poly-rounding",
        "[grains]\nshape = \"polyhedron\"\n[grains.polyhedron]\nrounding = 0.5\n",
        "grains.polyhedron.rounding",
    ),
    (
        "poly-too-flat",
        "[grains]\nshape = \"polyhedron\"\n[grains.polyhedron]\naspect = [1.0, 0.8, 0.2]\nrounding = 0.3\n",
        "grains.polyhedron.rounding",
    ),
    (
        "memory",
        "[grains]\nradius_min_mm = 0.05\nradius_max_mm = 0.1\n",
        "grains",
    ),
    // numbers past any physical range (each once gave NaN, inf or a run of 1e19 steps)
    (
        "density-1e308",
        "[grains]\ndensity_kg_m3 = 1e308\n",
        "grains.density_kg_m3 = 1e308: must be in [100, 30000]",
    ),
    (
        "pressure-1e308",
        "[pressure]\npressure_mpa = 1e308\n",
        "pressure.pressure_mpa = 1e308",
    ),
    (
        "frequency-1e-300",
        "[loading]\nfrequency_hz = 1e-300\n",
        "loading.frequency_hz = 1e-300",
    ),
    (
        "frequency-1e308",
        "[loading]\nfrequency_hz = 1e308\n",
        "loading.frequency_hz = 1e308",
    ),
    ("dt-1e-300", "[numerics]\ndt_s = 1e-300\n", "numerics.dt_s = 1e-300"),
    (
        "sum-chunk-0",
        "[numerics]\nsum_chunk_grains = 0\n",
        "numerics.sum_chunk_grains = 0",
    ),
    (
        "sum-chunk-negative",
        "[numerics]\nsum_chunk_grains = -128\n",
        "sum_chunk_grains",
    ),
    (
        "housing-1e308",
        "[housing]\nlength_mm = 1e308\n",
        "housing.length_mm = 1e308",
    ),
    (
        "stiffness-1e300",
        "[contact.grain_grain]\nkn_n_per_m = 1e300\n",
        "contact.grain_grain.kn_n_per_m",
    ),
    // inside every range, but the loading alone would take 1e16 grain-steps
    (
        "grain-step-budget",
        "[loading]\nfrequency_hz = 1e-4\n",
        "--max-grain-steps",
    ),
    (
        "probe-outside-sand",
        "[measure]\ncentres_mm = [[500.0, 0.0, 0.0]]\n",
        "measure.centres_mm[0]",
    ),
];

#[test]
fn bad_scenes() {
    let dir = tmp("scenes");
    let cases: Vec<(&str, String, &str)> = SCENES
        .iter()
        .map(|(n, t, f)| (*n, t.to_string(), *f))
        .collect();
    refuse_each(&dir, "toml", &cases, |input, out| {
        ["simulate", "--quiet", input, "--out", out]
            .map(String::from)
            .to_vec()
    });
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn bad_law_files() {
    let dir = tmp("laws");
    let edit = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v = good_law();
        f(&mut v);
        serde_json::to_string(&v).unwrap()
    };
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "negative-pi",
            edit(&|v| v["law"]["pi_sd"] = (-1.0).into()),
            "pi_sd",
        ),
        (
            "missing-n",
            edit(&|v| {
                v["law"].as_object_mut().unwrap().remove("n");
            }),
            "`n`",
        ),
        (
            "string-beta",
            edit(&|v| v["law"]["beta"] = "NaN".into()),
            "beta",
        ),
        (
            "beta-range",
            edit(&|v| v["law"]["beta"] = 0.2.into()),
            "beta",
        ),
        (
            "decreasing-phi",
            edit(&|v| v["law"]["phi"]["coefficients"] = serde_json::json!([1.0, 0.5])),
            "phi.coefficients",
        ),
        (
            "wrong-version",
            edit(&|v| v["law_version"] = 7.into()),
            "law_version",
        ),
        (
            "truncated",
            good_law().to_string()[..40].to_string(),
            "truncated.json",
        ),
        ("empty", String::new(), "empty.json"),
        (
            "pi-1e308",
            edit(&|v| v["law"]["pi_sd"] = 1e308.into()),
            "law.pi_sd = 1e308",
        ),
        (
            "dnu-1e300",
            edit(&|v| v["law"]["dnu"] = 1e300.into()),
            "law.dnu",
        ),
    ];
    refuse_each(&dir, "json", &cases, predict_args);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn bad_loop_csvs() {
    let dir = tmp("csvs");
    let head = "# pressure_mpa = 1\n";
    let rows: String = (0..20)
        .map(|k| format!("{},{},{}\n", k as f64, 1.0 + k as f64, 0.01 * k as f64))
        .collect();
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "missing-force",
            format!("{head}u_mm,t_s\n1,0\n"),
            "force_kn",
        ),
        (
            "nan-force",
            format!("{head}u_mm,force_kn,t_s\n{rows}1,NaN,9\n"),
            "force_kn",
        ),
        (
            "time-backwards",
            format!("{head}u_mm,force_kn,t_s\n{rows}1,2,0.05\n"),
            "t_s",
        ),
        (
            "force-in-newtons",
            format!("{head}u_mm,force_n\n1,2\n"),
            "force_n",
        ),
        (
            "no-pressure",
            format!("u_mm,force_kn,t_s\n{rows}"),
            "pressure_mpa",
        ),
        (
            "negative-pressure",
            format!("# pressure_mpa = -1\nu_mm,force_kn,t_s\n{rows}"),
            "pressure_mpa",
        ),
        (
            "two-pressures",
            format!("# pressure_mpa = 1\n# pressure_mpa = 5\nu_mm,force_kn,t_s\n{rows}"),
            "line 2: a second `# pressure_mpa = ...` header",
        ),
        (
            "too-short",
            format!("{head}u_mm,force_kn\n1,2\n2,3\n"),
            "at least 10",
        ),
        (
            "constant-force",
            format!(
                "{head}u_mm,force_kn\n{}",
                (0..20)
                    .map(|k| format!("{},5\n", (k as f64 * 0.6).sin()))
                    .collect::<String>()
            ),
            "constant force",
        ),
        ("empty", String::new(), "pressure_mpa"),
    ];
    refuse_each(&dir, "csv", &cases, |input, out| {
        ["calibrate", input, "--no-peaks", "--no-loo", "--out", out]
            .map(String::from)
            .to_vec()
    });
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn bad_command_lines() {
    let dir = tmp("cli");
    let law = dir.join("law.json");
    std::fs::write(&law, good_law().to_string()).unwrap();
    let l = law.to_str().unwrap();
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    let cases: Vec<(&str, Vec<&str>, &str)> = vec![
        (
            "zero-threads",
            vec!["simulate", "--preset", "ci", "--threads", "0", "--out", o],
            "--threads",
        ),
        (
            "zero-cycles",
            vec!["simulate", "--preset", "ci", "--cycles", "0", "--out", o],
            "--cycles",
        ),
        (
            "unknown-preset",
            vec!["simulate", "--preset", "fine", "--out", o],
            "fine",
        ),
        (
            "threads-not-a-number",
            vec!["simulate", "--preset", "ci", "--threads", "two", "--out", o],
            "--threads",
        ),
        (
            "checkpoint-interval",
            vec![
                "simulate",
                "--preset",
                "ci",
                "--checkpoint-every-min=-1",
                "--out",
                o,
            ],
            "--checkpoint-every-min",
        ),
        (
            "serve-no-connections",
            vec!["serve-opensees", l, "--p-mpa", "1", "--connections", "0"],
            "--connections",
        ),
        (
            "serve-bad-host",
            vec!["serve-opensees", l, "--p-mpa", "1", "--host", "not a host"],
            "--host",
        ),
        (
            "serve-pressure",
            vec!["serve-opensees", l, "--p-mpa", "1e308"],
            "--p-mpa",
        ),
        (
            "resume-nothing",
            vec!["simulate", "--resume", o],
            "checkpoint.bin",
        ),
        (
            "bench-from-nothing",
            vec!["bench", "--from", o, "--steps", "10"],
            "--from",
        ),
        (
            "negative-pressure",
            vec![
                "predict",
                l,
                "--p-mpa=-1",
                "--u0-mm",
                "40",
                "--freq-hz",
                "1",
                "--cycles",
                "1",
                "--out",
                o,
            ],
            "--p-mpa",
        ),
        (
            "radius-1e300",
            vec![
                "predict",
                l,
                "--p-mpa",
                "1",
                "--radius-mm",
                "1e300",
                "--u0-mm",
                "40",
                "--freq-hz",
                "1",
                "--cycles",
                "1",
                "--out",
                o,
            ],
            "--radius-mm 1e300: give a value in [0.1, 10000] mm",
        ),
        (
            "freq-1e308",
            vec![
                "predict",
                l,
                "--p-mpa",
                "1",
                "--u0-mm",
                "40",
                "--freq-hz",
                "1e308",
                "--cycles",
                "1",
                "--out",
                o,
            ],
            "--freq-hz 1e308",
        ),
        (
            "export-pressure-1e308",
            vec![
                "export",
                l,
                "--format",
                "opensees-py",
                "--p-mpa",
                "1e308",
                "--out",
                o,
            ],
            "--p-mpa 1e308",
        ),
        (
            "bad-format",
            vec!["export", l, "--format", "sap", "--out", o],
            "--format",
        ),
        (
            "negative-amplitude",
            vec![
                "export",
                l,
                "--format",
                "csv",
                "--amplitudes-mm=-5",
                "--out",
                o,
            ],
            "--amplitudes-mm",
        ),
        (
            "zero-bound",
            vec!["check", l, o, "--max-nrmse", "0", "--max-energy-err", "0.1"],
            "--max-nrmse",
        ),
        (
            "seeds-of-another-case",
            vec![
                "check",
                l,
                "data/dem/k1.5/p5-u60",
                "--seeds",
                "data/dem/k1.5-seeds/p1-u60-s2",
                "--max-energy-err",
                "0.1",
            ],
            "not a replicate of p5-u60",
        ),
        (
            "seeds-of-two-runs",
            vec![
                "check",
                l,
                "data/dem/k1.5/p1-u60",
                "data/dem/k1.5/p5-u60",
                "--seeds",
                "data/dem/k1.5-seeds/p1-u60-s2",
                "--max-energy-err",
                "0.1",
            ],
            "--seeds: give one run",
        ),
        (
            "missing-input",
            vec!["calibrate", "/nonexistent/run", "--out", o],
            "/nonexistent/run",
        ),
        (
            "huge-degree",
            vec!["calibrate", "--degree", "99", "--out", o],
            "--degree",
        ),
        (
            "nan-smoothing",
            vec!["calibrate", "--smoothing", "nan", "--out", o],
            "--smoothing",
        ),
        (
            "negative-smoothing",
            vec!["calibrate", "--smoothing=-1", "--out", o],
            "--smoothing",
        ),
    ];
    for (name, args, field) in cases {
        refused(&args, field, &out, name);
    }
    let _ = std::fs::remove_dir_all(dir);
}

/// A megabyte value in a law file, a scene or a CSV header is named, not echoed whole: the
/// message stays short.
#[test]
fn huge_values_are_not_echoed() {
    let dir = tmp("huge");
    let big = "x".repeat(1_000_000);
    let mut law = good_law();
    law["law"]["beta"] = big.clone().into();
    let l = dir.join("law.json");
    std::fs::write(&l, law.to_string()).unwrap();
    let s = dir.join("scene.toml");
    std::fs::write(&s, format!("[grains]\nshape = \"{big}\"\n")).unwrap();
    let c = dir.join("loop.csv");
    std::fs::write(&c, format!("# pressure_mpa = {big}\nu_mm,force_kn\n1,2\n")).unwrap();
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    let strings = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    for args in [
        predict_args(l.to_str().unwrap(), o),
        strings(&["simulate", s.to_str().unwrap(), "--out", o]),
        strings(&["calibrate", c.to_str().unwrap(), "--out", o]),
    ] {
        let r = bin().args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{}", &err[..err.len().min(300)]);
        assert!(
            err.len() < 2000,
            "{}: {} bytes of message",
            args[0],
            err.len()
        );
        assert!(err.contains("characters ...]"), "{}: {err}", args[0]);
        assert!(!out.exists());
    }
    let _ = std::fs::remove_dir_all(dir);
}
