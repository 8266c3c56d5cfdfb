//! Stability on stiff and extreme cases (the small sweep; `reports/stability.md` has the larger
//! one): each variant of the coarse ci damper in a housing of half the length, loaded for one
//! cycle of 10 mm at 50 Hz, ends without a non-finite value or an escaped grain (the blow-up
//! detector would stop it), with the ledger closed to 1 %, and with a time step that followed the
//! stiffness.

mod common;

const VARIANTS: &[(&str, &str)] = &[
    ("soft", "[contact.grain_grain]\nkn_n_per_m = 1e6\nks_n_per_m = 1e6\n[contact.grain_housing]\nkn_n_per_m = 1e7\nks_n_per_m = 1e7\n[contact.grain_plate]\nkn_n_per_m = 1e7\nks_n_per_m = 1e7\n[contact.grain_piston]\nkn_n_per_m = 1e7\nks_n_per_m = 1e7\n[pressure]\npressure_mpa = 0.1\n"),
    ("stiff", "[contact.grain_grain]\nkn_n_per_m = 1e9\nks_n_per_m = 1e9\n[contact.grain_housing]\nkn_n_per_m = 1e9\nks_n_per_m = 1e9\n[contact.grain_plate]\nkn_n_per_m = 1e9\nks_n_per_m = 1e9\n[contact.grain_piston]\nkn_n_per_m = 1e9\nks_n_per_m = 1e9\n"),
    ("wall-ratio-100", "[contact.grain_grain]\nkn_n_per_m = 1e6\nks_n_per_m = 1e6\n[pressure]\npressure_mpa = 0.1\n"),
    ("low-pressure", "[pressure]\npressure_mpa = 0.01\n"),
    ("high-pressure", "[contact.grain_grain]\nkn_n_per_m = 1e8\nks_n_per_m = 1e8\n[pressure]\npressure_mpa = 50.0\n"),
    ("frictionless", "[contact.grain_grain]\nfriction = 0.0\n[contact.grain_housing]\nfriction = 0.0\n[contact.grain_plate]\nfriction = 0.0\n[contact.grain_piston]\nfriction = 0.0\n"),
    ("friction-1", "[contact.grain_grain]\nfriction = 1.0\n[contact.grain_piston]\nfriction = 1.0\n"),
    ("undamped", "[contact.grain_grain]\ndamping_ratio = 0.0\n[contact.grain_housing]\ndamping_ratio = 0.0\n[contact.grain_plate]\ndamping_ratio = 0.0\n[contact.grain_piston]\ndamping_ratio = 0.0\n"),
    ("damping-0.9",
        "[contact.grain_grain]\ndamping_ratio = 0.9\n[contact.grain_housing]\ndamping_ratio = 0.9\n[contact.grain_plate]\ndamping_ratio = 0.9\n[contact.grain_piston]\ndamping_ratio = 0.9\n",
    ),
    ("big-grains", "[grains]\nradius_min_mm = 10.0\nradius_max_mm = 18.0\n"),
];

/// One variant, run in its own process on one thread: its closure, peak and time step.
fn run_variant(dir: &std::path::Path, name: &str, extra: &str) -> (String, f64) {
    // the ci damper (grains 8-16 mm) unless the variant sets grains, in a housing half the
    // base length (310 mm: half the grains, the 10 mm stroke far from the plates)
    let grains = if extra.contains("[grains]") {
        ""
    } else {
        "[grains]\nradius_min_mm = 8.0\nradius_max_mm = 16.0\n"
    };
    // the sweep is of the engine's stability: the preparation it was set up with (the K = 4
    // grains cannot reach the isotropic state's porosity 0.40; tests/preparation.rs covers that
    // preparation), the grains grown at 0.5 m/s as in `ci-poly` (2.5 times the default: a
    // harder start for the integrator, and a third fewer steps: 118k -> 80k for `stiff`)
    let scene = format!(
        "{grains}[housing]\nlength_mm = 310.0\n[loading]\ncycles = 1\nfrequency_hz = 50.0\n\
         amplitude_mm = 10.0\n[preparation]\nconsolidation = \"frictional\"\n\
         growth_speed_m_s = 0.5\n{extra}"
    );
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, scene).unwrap();
    let out = dir.join(name);
    let o = common::bin()
        .args([
            "simulate",
            "--quiet",
            "--threads",
            "1",
            path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{name}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("run.json")).unwrap()).unwrap();
    let closure = j["energy_closure"].as_f64().unwrap();
    assert!(
        closure.is_finite() && closure < 0.01,
        "{name}: closure {closure}"
    );
    assert_eq!(j["diagnostics"]["nonfinite"], 0, "{name}");
    let peak = j["peak_force_kn"][0]["max_kn"].as_f64().unwrap();
    assert!(peak.is_finite() && peak > 0.0, "{name}: peak {peak}");
    let (dt, crit) = (
        j["dt_s"].as_f64().unwrap(),
        j["dt_critical_s"].as_f64().unwrap(),
    );
    assert!(
        dt <= crit * 0.2 * (1.0 + 1e-12),
        "{name}: dt {dt} vs critical {crit}"
    );
    println!(
        "{name}: closure {closure:.2e}, peak {peak:.2} kN, dt {dt:.3e} s, {} steps in {:.1} s",
        j["steps"], j["wall_s"]
    );
    (name.to_string(), dt)
}

#[test]
fn extreme_variants_stay_stable() {
    let dir = std::env::temp_dir().join(format!("psd-stability-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // the variants are independent runs: two at a time, one thread each (the CI's two cores)
    let next = std::sync::atomic::AtomicUsize::new(0);
    let dts = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..2 {
            s.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                let Some((name, extra)) = VARIANTS.get(i) else {
                    break;
                };
                let r = run_variant(&dir, name, extra);
                dts.lock().unwrap().push(r);
            });
        }
    });
    let dts = dts.into_inner().unwrap();
    assert_eq!(dts.len(), VARIANTS.len());
    // the automatic step follows the stiffness: 1e9 N/m springs get a step sqrt(10) below 1e8
    let dt = |n: &str| dts.iter().find(|d| d.0 == n).unwrap().1;
    assert!((dt("low-pressure") / dt("stiff") - 10f64.sqrt()).abs() < 1e-6);
    let _ = std::fs::remove_dir_all(dir);
}

/// A scene whose springs cannot carry its pressure: the blow-up detector stops it with a
/// message that says what to change, keeps the state in a checkpoint, and writes no run.json.
/// The servo is cut short (30 ms) so the overlap grows during the loading, where the detector
/// watches every step.
#[test]
fn blow_up_is_stopped_with_a_message() {
    let dir = common::tmp("blowup");
    let scene = dir.join("soft.toml");
    std::fs::write(
        &scene,
        "[grains]\nradius_min_mm = 8.0\nradius_max_mm = 16.0\n[housing]\nlength_mm = 310.0\n\
         [contact.grain_grain]\n\
         kn_n_per_m = 1e5\nks_n_per_m = 1e5\n[pressure]\npressure_mpa = 5.0\n[loading]\ncycles = 1\n\
         [preparation]\nconsolidation = \"frictional\"\nmax_servo_time_s = 0.03\n",
    )
    .unwrap();
    let out = dir.join("out");
    let o = common::bin()
        .args([
            "simulate",
            "--quiet",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("blew up") && err.contains("raise the contact stiffness"),
        "{err}"
    );
    assert!(out.join("checkpoint.bin").exists());
    assert!(!out.join("run.json").exists());
    let _ = std::fs::remove_dir_all(dir);
}
