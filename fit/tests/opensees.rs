//! The real client: install openseespy from PyPI into a venv, replay the exported OpenSees card
//! under the same displacement history, and compare with psd's own prediction. Where the card is
//! exact (constant Phi_u) the NRMSE must be <= 1 %. When pip cannot reach the registry the test
//! says so loudly and is skipped, never silently green.

use fit::calibrate::{LawFile, Range, Validity, EQUATIONS, LAW_VERSION};
use fit::law::{Conditions, DamperLaw};
use fit::phi::Phi;
use std::path::PathBuf;
use std::process::Command;

fn venv() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("opensees-venv");
    let py = dir.join("bin/python");
    if !py.exists() {
        let ok = Command::new("python3")
            .args(["-m", "venv"])
            .arg(&dir)
            .status()
            .map(|s| s.success())
            .unwrap_or(false);
        if !ok {
            eprintln!(
                "SKIPPED (loudly): python3 -m venv failed; the OpenSees client test did not run"
            );
            return None;
        }
    }
    let have = Command::new(&py)
        .args(["-c", "import importlib.util, sys; sys.exit(importlib.util.find_spec('openseespylinux') is None)"])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if !have {
        let ok = Command::new(&py)
            .args(["-m", "pip", "install", "--quiet", "openseespy"])
            .status()
            .map(|s| s.success())
            .unwrap_or(false);
        if !ok {
            eprintln!(
                "\n*** SKIPPED: pip could not install openseespy from PyPI (no registry?); \
                 the OpenSees client test did NOT run ***\n"
            );
            return None;
        }
    }
    Some(py)
}

/// The replay script: preload the wheel's libblas, define the card, drive it by strain.
const REPLAY: &str = r#"
import ctypes, glob, os, sys, json, importlib.util
spec = importlib.util.find_spec('openseespylinux')
lib = os.path.join(spec.submodule_search_locations[0], 'lib')
for so in sorted(glob.glob(os.path.join(lib, '*.so*'))):
    try:
        ctypes.CDLL(so, mode=ctypes.RTLD_GLOBAL)
    except OSError:
        pass
import openseespy.opensees as ops
args = json.loads(sys.argv[1])
us = [float(x) for x in open(sys.argv[2]).read().split()]
ops.wipe()
ops.uniaxialMaterial('BoucWen', 1, *args)
ops.testUniaxialMaterial(1)
out = []
for u in us:
    ops.setStrain(u)
    out.append(ops.getStress())
print(' '.join(repr(f) for f in out))
"#;

fn law_file(law: DamperLaw) -> LawFile {
    let r = |a: f64, b: f64| Range { min: a, max: b };
    LawFile {
        law_version: LAW_VERSION,
        psd_version: "test".into(),
        equations: EQUATIONS.into(),
        law,
        parameters: vec![],
        correlations: None,
        validity: Validity {
            pressure_mpa: r(1.0, 1.0),
            u0_mm: r(40.0, 40.0),
            radius_mm: r(30.0, 30.0),
            freq_hz: None,
            cycles: r(3.0, 3.0),
        },
        provenance: vec![],
        cases: vec![],
        warnings: vec![],
    }
}

#[test]
fn exported_card_replays_in_opensees() {
    let Some(py) = venv() else { return };
    let c = Conditions {
        pressure: 1e6,
        radius: 0.03,
    };
    for (beta, dnu) in [(0.5, 0.0), (0.8, 0.0), (0.6, 0.4)] {
        let law = DamperLaw {
            pi_sd: 15.0,
            phi: Phi::constant(),
            uy_over_r: 0.03,
            n: 2.0,
            beta,
            dnu,
            viscous_c_ns_per_m: 0.0,
            ..Default::default()
        };
        let file = law_file(law.clone());
        let row = fit::export::design_row(&law, &c, 0.04, 3);
        assert!((row.phi_equivalent - 1.0).abs() < 1e-12);
        let args = fit::export::opensees_args(&law, &c, row.phi_equivalent);
        // the same history for both: 3 cycles at 40 mm, 2000 steps a cycle (u_y / 17 a step)
        let n = 6000;
        let us: Vec<f64> = (0..=n)
            .map(|k| 0.04 * (2.0 * std::f64::consts::PI * k as f64 / 2000.0).sin())
            .collect();
        let hist = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("opensees-history.txt");
        std::fs::write(
            &hist,
            us.iter()
                .map(|u| u.to_string())
                .collect::<Vec<_>>()
                .join("\n"),
        )
        .unwrap();
        let o = Command::new(&py)
            .args(["-c", REPLAY])
            .arg(serde_json::to_string(&args.to_vec()).unwrap())
            .arg(&hist)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "openseespy failed: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let theirs: Vec<f64> = String::from_utf8_lossy(&o.stdout)
            .split_whitespace()
            .map(|x| x.parse().unwrap())
            .collect();
        let ours = law.simulate(&c, &us, None);
        assert_eq!(theirs.len(), ours.len());
        let e = fit::metrics::nrmse(&theirs, &ours);
        println!("beta {beta} dnu {dnu}: OpenSees vs psd NRMSE {e:.5}");
        assert!(e <= 0.01, "beta {beta} dnu {dnu}: NRMSE {e}");
        // the card text carries the same numbers
        let card = fit::export::opensees_py(&file, &c, &[row]);
        assert!(card.contains("ops.uniaxialMaterial('BoucWen', 1,"));
    }
}
