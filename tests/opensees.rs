//! The real client: install openseespy from PyPI into a venv, replay the exported OpenSees card
//! under the same displacement history, and compare with psd's own prediction. Where the card is
//! exact (constant Phi_u) the NRMSE must be <= 1 %; where it is an equivalent (stroke-dependent
//! Phi_u, degradation, direction and memory terms) the errors the card states must be those the
//! replay measures. With PSD_REQUIRE_OPENSEES=1 (set by .ci/run) a missing openseespy fails the
//! test; elsewhere it says so loudly and is skipped, never silently green.

use fit::calibrate::LawFile;
use fit::law::{Conditions, DamperLaw};
use fit::phi::Phi;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The design point of every case: 1 MPa, R = 30 mm.
const C: Conditions = Conditions {
    pressure: 1e6,
    radius: 0.03,
};

/// No openseespy: fail where the replay is required (CI), else say so and skip.
fn unavailable(why: &str) -> Option<PathBuf> {
    if std::env::var("PSD_REQUIRE_OPENSEES").is_ok_and(|v| v == "1") {
        panic!("PSD_REQUIRE_OPENSEES=1 but {why}: the OpenSees replay cannot run");
    }
    eprintln!("\n*** SKIPPED: {why}; the OpenSees client test did NOT run ***\n");
    None
}

/// The venv with openseespy, made once per test process (the tests run in parallel and would
/// race to create it).
fn venv() -> Option<PathBuf> {
    static VENV: std::sync::OnceLock<Option<PathBuf>> = std::sync::OnceLock::new();
    VENV.get_or_init(make_venv).clone()
}

fn make_venv() -> Option<PathBuf> {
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
            return unavailable("python3 -m venv failed");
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
            return unavailable("pip could not install openseespy from PyPI (no registry?)");
        }
    }
    Some(py)
}

/// Preload the libraries the openseespy wheel ships (libblas on Debian), then import it.
const PRELUDE: &str = r#"
import ctypes, glob, os, sys, json, importlib.util
spec = importlib.util.find_spec('openseespylinux')
lib = os.path.join(spec.submodule_search_locations[0], 'lib')
for so in sorted(glob.glob(os.path.join(lib, '*.so*'))):
    try:
        ctypes.CDLL(so, mode=ctypes.RTLD_GLOBAL)
    except OSError:
        pass
import openseespy.opensees as ops
"#;

/// The replay: define the card, drive it by strain; prints the stress per strain. The card is
/// a list of BoucWen argument lists (one material, or several in Parallel: the two-part
/// card), or {"card": FILE, "amplitude_mm": A}: an exported Python card (`psd-fit export
/// --format opensees-py`) run as a user would, exec'd, its two-part material for A.
const REPLAY: &str = r#"
cfg = json.loads(sys.argv[1])
us = [float(x) for x in open(sys.argv[2]).read().split()]
ops.wipe()
if isinstance(cfg, dict):
    card = {}
    exec(open(cfg['card']).read(), card)
    tag = card['define_two_part_materials']()[cfg['amplitude_mm']]
else:
    for i, args in enumerate(cfg):
        ops.uniaxialMaterial('BoucWen', i + 1, *args)
    tag = 1
    if len(cfg) > 1:
        tag = 100
        ops.uniaxialMaterial('Parallel', tag, *range(1, len(cfg) + 1))
ops.testUniaxialMaterial(tag)
out = []
for u in us:
    ops.setStrain(u)
    out.append(ops.getStress())
print(' '.join(repr(f) for f in out))
"#;

/// A series, one number a line, in the test's temporary directory (the scripts read it).
fn write_series(name: &str, values: &[f64]) -> PathBuf {
    let path = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("{name}.txt"));
    let text: Vec<String> = values.iter().map(|v| v.to_string()).collect();
    std::fs::write(&path, text.join("\n")).unwrap();
    path
}

/// Run an openseespy script (the prelude, then `script`) with its JSON configuration and its
/// data file; returns its standard output, panicking with its standard error if it failed.
fn run_script(py: &Path, script: &str, cfg: &str, data: &Path) -> String {
    let o = Command::new(py)
        .arg("-c")
        .arg(format!("{PRELUDE}{script}"))
        .arg(cfg)
        .arg(data)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "openseespy failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Forces of the OpenSees card, the BoucWen materials `parts` in Parallel, under the
/// displacement history `us`.
fn replay(py: &Path, parts: &[[f64; 9]], us: &[f64], name: &str) -> Vec<f64> {
    let hist = write_series(&format!("opensees-{name}"), us);
    run_script(
        py,
        REPLAY,
        &serde_json::to_string(&parts.iter().map(|a| a.to_vec()).collect::<Vec<_>>()).unwrap(),
        &hist,
    )
    .split_whitespace()
    .map(|x| x.parse().unwrap())
    .collect()
}

/// A law the cards cannot follow exactly (stroke-dependent Phi_u both ways, degradation,
/// memory): each card's stated NRMSE and energy error against the full law are what its replay
/// in OpenSees measures (the cards' deltaNu once made nu grow Phi_A times too fast, so the
/// card was not the law its stated errors were computed for).
#[test]
fn stated_card_errors_are_what_a_replay_measures() {
    let Some(py) = venv() else { return };
    let c = C;
    let law = fit::synth::stroke_dependent_law();
    for amplitude in [0.02, 0.04, 0.06] {
        let row = fit::export::design_row(&law, &c, amplitude, 3);
        let args = fit::export::opensees_args(&law, &c, row.phi_equivalent);
        let case = fit::data::Case::sinusoid("a", c, amplitude, 1.0, 3, 4000);
        let theirs = replay(&py, &[args], &case.u, "stated");
        let ours = law.simulate(&c, &case.u, None);
        let e = fit::metrics::nrmse(&theirs, &ours);
        let et: f64 = fit::metrics::energy_per_cycle(&case, &theirs).iter().sum();
        let eo: f64 = fit::metrics::energy_per_cycle(&case, &ours).iter().sum();
        let energy = (et - eo) / eo;
        println!(
            "A = {amplitude}: replay NRMSE {e:.4} (stated {:.4}), energy {energy:+.4} (stated {:+.4})",
            row.opensees_nrmse, row.opensees_energy_error
        );
        assert!(
            (e - row.opensees_nrmse).abs() < 0.005,
            "A {amplitude}: NRMSE {e} vs stated {}",
            row.opensees_nrmse
        );
        assert!(
            (energy - row.opensees_energy_error).abs() < 0.01,
            "A {amplitude}: energy error {energy} vs stated {}",
            row.opensees_energy_error
        );
    }
}

#[test]
fn exported_card_replays_in_opensees() {
    let Some(py) = venv() else { return };
    let c = C;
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
        let file = fit::synth::law_file(law.clone());
        let row = fit::export::design_row(&law, &c, 0.04, 3);
        assert!((row.phi_equivalent - 1.0).abs() < 1e-12);
        let args = fit::export::opensees_args(&law, &c, row.phi_equivalent);
        // the same history for both: 3 cycles at 40 mm, 2000 steps a cycle (u_y / 17 a step)
        let n = 6000;
        let us: Vec<f64> = (0..=n)
            .map(|k| 0.04 * (2.0 * std::f64::consts::PI * k as f64 / 2000.0).sin())
            .collect();
        let theirs = replay(&py, &[args], &us, "exact");
        let ours = law.simulate(&c, &us, None);
        assert_eq!(theirs.len(), ours.len());
        let e = fit::metrics::nrmse(&theirs, &ours);
        println!("beta {beta} dnu {dnu}: OpenSees vs psd NRMSE {e:.5}");
        assert!(e <= 0.01, "beta {beta} dnu {dnu}: NRMSE {e}");
        // the card text carries the same numbers
        let card = fit::export::opensees_py(&file, &c, &[row], 1);
        assert!(card.contains("ops.uniaxialMaterial('BoucWen', 1,"));
    }
}

/// The two-part card as exported, run in openseespy from the card's own text: for the default
/// law at 1 and 3 MPa and each design amplitude (20, 40, 60 mm), the Parallel card on the
/// design history has the errors against the full law that the card states (NRMSE within
/// 0.005, first-cycle peak and energy within 1 %), and they are small: the peak within 2 %,
/// the energy within 3 % and NRMSE at most 0.04, where the single card misses the peak by
/// 17-41 % (it states that too).
#[test]
fn exported_two_part_card_follows_the_law_in_opensees() {
    let Some(py) = venv() else { return };
    let (path, law) = default_law();
    let file =
        LawFile::from_json(&std::fs::read_to_string(&path).unwrap(), "default.json").unwrap();
    for p in [1e6, 3e6] {
        let c = Conditions {
            pressure: p,
            radius: 0.03,
        };
        let rows: Vec<_> = [0.02, 0.04, 0.06]
            .iter()
            .map(|&a| fit::export::design_row(&law, &c, a, 3))
            .collect();
        let text = fit::export::opensees_py(&file, &c, &rows, 1);
        let card = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("two-part-{p}.py"));
        std::fs::write(&card, &text).unwrap();
        for r in &rows {
            let a = r.amplitude_mm * 1e-3;
            let case = fit::data::Case::sinusoid("a", c, a, 1.0, 3, 4000);
            let hist = write_series(&format!("two-part-{p}-{a}"), &case.u);
            let cfg = serde_json::json!({"card": card, "amplitude_mm": r.amplitude_mm});
            let theirs: Vec<f64> = run_script(&py, REPLAY, &cfg.to_string(), &hist)
                .split_whitespace()
                .map(|x| x.parse().unwrap())
                .collect();
            let ours = law.simulate(&c, &case.u, None);
            assert_eq!(theirs.len(), ours.len());
            let e = fit::metrics::nrmse(&theirs, &ours);
            let first = |f: &[f64]| {
                f.iter()
                    .zip(&case.cycle)
                    .filter(|(_, &k)| k == 1)
                    .fold(0.0f64, |m, (x, _)| m.max(x.abs()))
            };
            let pk = first(&theirs) / first(&ours) - 1.0;
            let et: f64 = fit::metrics::energy_per_cycle(&case, &theirs).iter().sum();
            let eo: f64 = fit::metrics::energy_per_cycle(&case, &ours).iter().sum();
            let en = et / eo - 1.0;
            println!(
                "p {} MPa, A {} mm: two-part replay NRMSE {e:.4} (stated {:.4}), peak {pk:+.4} \
                 (stated {:+.4}), energy {en:+.4} (stated {:+.4}); single card stated NRMSE \
                 {:.4}, peak {:+.4}",
                p / 1e6,
                r.amplitude_mm,
                r.two_part_nrmse,
                r.two_part_peak_error,
                r.two_part_energy_error,
                r.opensees_nrmse,
                r.opensees_peak_error
            );
            let tag = format!("p {p}, A {a}");
            assert!(
                (e - r.two_part_nrmse).abs() < 0.005,
                "{tag}: NRMSE {e} vs stated"
            );
            assert!(
                (pk - r.two_part_peak_error).abs() < 0.01,
                "{tag}: peak {pk} vs stated"
            );
            assert!(
                (en - r.two_part_energy_error).abs() < 0.01,
                "{tag}: energy {en} vs stated"
            );
            assert!(
                e <= 0.04 && pk.abs() <= 0.02 && en.abs() <= 0.03,
                "{tag}: {e} {pk} {en}"
            );
        }
    }
}

/// The SDOF script: a mass on a linear spring with the damper in parallel, under a ground
/// acceleration, Newmark average acceleration. The damper is either a BoucWen card (one
/// zeroLength element, a Parallel material) or the whole law through a genericClient element
/// served by `psd-fit serve-opensees` (cfg "port"). Prints the number of failed steps, then u
/// (m) and the damper's force (N) per step.
const SDOF: &str = r#"
cfg = json.loads(sys.argv[1])
ag = [float(x) for x in open(sys.argv[2]).read().split()]
dt, m, k = cfg['dt'], cfg['m'], cfg['k']
ops.wipe()
ops.model('basic', '-ndm', 1, '-ndf', 1)
ops.node(1, 0.0)
ops.node(2, 0.0)
ops.fix(1, 1)
ops.mass(2, m)
ops.uniaxialMaterial('Elastic', 100, k)
if 'card' in cfg:
    for i, args in enumerate(cfg['card']):
        ops.uniaxialMaterial('BoucWen', i + 1, *args)
    ops.uniaxialMaterial('Parallel', 200, 100, *range(1, len(cfg['card']) + 1))
    ops.element('zeroLength', 1, 1, 2, '-mat', 200, '-dir', 1)
    damper = lambda u: ops.eleForce(1)[1] - k * u
else:
    ops.element('zeroLength', 1, 1, 2, '-mat', 100, '-dir', 1)
    ops.element('genericClient', 2, '-node', 1, 2, '-dof', 1, '-dof', 1,
                '-server', cfg['port'], '127.0.0.1')
    damper = lambda u: ops.eleForce(2)[1]
ops.timeSeries('Path', 1, '-dt', dt, '-values', *ag)
ops.pattern('UniformExcitation', 1, 1, '-accel', 1)
ops.constraints('Plain')
ops.numberer('Plain')
ops.system('BandGeneral')
ops.test('NormDispIncr', 1e-10, 50)
ops.algorithm('Newton')
ops.integrator('Newmark', 0.5, 0.25)
ops.analysis('Transient')
failed, out = 0, []
for i in range(len(ag)):
    if ops.analyze(1, dt) != 0:
        failed += 1
        break
    u = ops.nodeDisp(2, 1)
    out.append((u, damper(u)))
ops.wipe()
print(failed)
print(' '.join(repr(u) for u, _ in out))
print(' '.join(repr(f) for _, f in out))
"#;

/// Ground accelerations (m/s^2) at step dt: a 1 Hz sine burst (five cycles at 0.3 g, then
/// three seconds free) and an earthquake-like record (random-phase sines of 0.5-5 Hz under the
/// envelope t exp(-t / 2 s), peak 0.4 g, 12 s).
fn ground_motions(dt: f64) -> Vec<(String, Vec<f64>)> {
    let g = 9.81;
    let sine = sine_burst(dt, 0.3 * g);
    let quake = random_phase_record(dt, 0.5, 12.0, 0.4 * g);
    vec![("sine-1hz".into(), sine), ("earthquake".into(), quake)]
}

/// Five cycles of a 1 Hz ground sine of amplitude `a` (m/s^2), then three seconds free.
fn sine_burst(dt: f64, a: f64) -> Vec<f64> {
    (0..(8.0 / dt).round() as usize)
        .map(|k| {
            let t = k as f64 * dt;
            if t < 5.0 {
                a * (2.0 * std::f64::consts::PI * t).sin()
            } else {
                0.0
            }
        })
        .collect()
}

/// An earthquake-like record of `duration` s at step dt: 40 random-phase sines of f_min to 10
/// f_min under the envelope t exp(-t / 2 s), scaled to `peak`. A fixed linear congruential
/// sequence draws the phases, so the record is the same every run.
fn random_phase_record(dt: f64, f_min: f64, duration: f64, peak: f64) -> Vec<f64> {
    let mut seed: u64 = 12345;
    let mut uniform = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let waves: Vec<(f64, f64)> = (0..40)
        .map(|i| {
            (
                f_min * (1.0 + 9.0 * i as f64 / 39.0),
                2.0 * std::f64::consts::PI * uniform(),
            )
        })
        .collect();
    let mut x: Vec<f64> = (0..(duration / dt).round() as usize)
        .map(|k| {
            let t = k as f64 * dt;
            let s: f64 = waves
                .iter()
                .map(|(f, ph)| (2.0 * std::f64::consts::PI * f * t + ph).sin())
                .sum();
            t * (-t / 2.0).exp() * s
        })
        .collect();
    let top = x.iter().fold(0.0f64, |m, a| m.max(a.abs()));
    x.iter_mut().for_each(|a| *a *= peak / top);
    x
}

/// The damper in the SDOF: a card (its BoucWen materials, in Parallel), or the port of a
/// `psd-fit serve-opensees`.
#[derive(Clone, Copy)]
enum Damper<'a> {
    Card(&'a [[f64; 9]]),
    Client(u16),
}

/// Run the SDOF in OpenSees: (failed steps, u per step, damper force per step).
fn sdof(py: &Path, damper: Damper, ag: &[f64], dt: f64, name: &str) -> (usize, Vec<f64>, Vec<f64>) {
    let hist = write_series(&format!("sdof-{name}"), ag);
    // 50 t on a spring of period 0.5 s: the damper's strength (18 kN) is 4 % of m g
    let m = 5e4;
    let k = m * (2.0 * std::f64::consts::PI / 0.5f64).powi(2);
    let mut cfg = serde_json::json!({"dt": dt, "m": m, "k": k});
    match damper {
        Damper::Card(parts) => {
            cfg["card"] = serde_json::json!(parts.iter().map(|a| a.to_vec()).collect::<Vec<_>>())
        }
        Damper::Client(port) => cfg["port"] = serde_json::json!(port),
    }
    let text = run_script(py, SDOF, &cfg.to_string(), &hist);
    let mut lines = text.lines();
    let failed = lines.next().unwrap().trim().parse().unwrap();
    let mut nums = || -> Vec<f64> {
        lines
            .next()
            .unwrap_or("")
            .split_whitespace()
            .map(|x| x.parse().unwrap())
            .collect()
    };
    let u = nums();
    let f = nums();
    (failed, u, f)
}

/// The card inside a transient analysis: an SDOF frame with the damper in parallel, a sine
/// burst and an earthquake-like record, at analysis steps of 0.005 and 0.01 s. Every step
/// converges; the damper force OpenSees computes is, on the displacement history OpenSees
/// produced, the law's own (`predict` on that history): for a law the card represents exactly
/// (constant Phi_u, degradation) within NRMSE 0.02, peak force 5 % and energy 5 %, the issue's
/// goals, with either card (the two-part card is then the single card). For the default law
/// (stroke-dependent Phi_u, memory) the 60 mm cards are equivalents, not the law: the single
/// card's errors are printed, the two-part card's held within 1.3 times those measured.
#[test]
fn sdof_transient_with_the_card_in_parallel() {
    let Some(py) = venv() else { return };
    let c = C;
    let exact = DamperLaw {
        pi_sd: 20.0,
        phi: Phi::constant(),
        uy_over_r: 0.03,
        n: 2.0,
        beta: 0.8,
        dnu: 0.2,
        viscous_c_ns_per_m: 0.0,
        ..Default::default()
    };
    let default = LawFile::from_json(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/data/law/default.json"
        ))
        .unwrap(),
        "default.json",
    )
    .unwrap()
    .law;
    let energy = |u: &[f64], f: &[f64]| -> f64 {
        u.windows(2)
            .zip(f.windows(2))
            .map(|(u, f)| 0.5 * (f[0] + f[1]) * (u[1] - u[0]))
            .sum()
    };
    let peak = |f: &[f64]| f.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for dt in [0.005, 0.01] {
        for (name, ag) in ground_motions(dt) {
            for (which, law) in [("exact", &exact), ("default", &default)] {
                let row = fit::export::design_row(law, &c, 0.06, 3);
                let single = [fit::export::opensees_args(law, &c, row.phi_equivalent)];
                let (steady, virgin) = fit::export::two_part_args(law, &c, &row.two_part());
                let two: Vec<[f64; 9]> = std::iter::once(steady).chain(virgin).collect();
                for (kind, card) in [("card", &single[..]), ("two-part card", &two[..])] {
                    let tag = format!("{which}-{name}-{dt}-{kind}");
                    let (failed, u, theirs) = sdof(&py, Damper::Card(card), &ag, dt, &tag);
                    assert_eq!(failed, 0, "{tag}: a failed analysis step");
                    assert_eq!(u.len(), ag.len(), "{tag}");
                    assert!(u.iter().chain(&theirs).all(|x| x.is_finite()), "{tag}");
                    // the law on the same history, from rest at u = 0 (the SDOF starts at rest)
                    let mut hist = vec![0.0];
                    hist.extend(&u);
                    let ours: Vec<f64> = law.simulate(&c, &hist, None)[1..].to_vec();
                    let e = fit::metrics::nrmse(&theirs, &ours);
                    let pk = peak(&theirs) / peak(&ours) - 1.0;
                    let (et, eo) = (energy(&u, &theirs), energy(&u, &ours));
                    let en = et / eo - 1.0;
                    println!(
                        "{tag}: peak drift {:.1} mm, damper peak {:.1} kN, {kind} vs law NRMSE \
                     {e:.4}, peak {pk:+.3}, energy {en:+.3}",
                        peak(&u) * 1e3,
                        peak(&theirs) / 1e3
                    );
                    assert!(peak(&u) > 0.005, "{tag}: the damper must move (peak drift)");
                    if which == "exact" {
                        assert!(e <= 0.02, "{tag}: NRMSE {e}");
                        assert!(pk.abs() <= 0.05, "{tag}: peak error {pk}");
                        assert!(en.abs() <= 0.05, "{tag}: energy error {en}");
                    } else if kind == "two-part card" {
                        // 1.3 times the largest measured (2026-12-17: NRMSE 0.0192, peak
                        // +5.6 %, energy +1.8 %), where the single card misses the peak by 29-41 %
                        assert!(e <= 0.025, "{tag}: NRMSE {e}");
                        assert!(pk.abs() <= 0.075, "{tag}: peak error {pk}");
                        assert!(en.abs() <= 0.025, "{tag}: energy error {en}");
                    }
                }
            }
        }
    }
}

/// A running `psd-fit serve-opensees` for `law` at 1 MPa and R = 30 mm, on a free port.
struct Server {
    child: std::process::Child,
    port: u16,
}

impl Server {
    fn start(law: &Path, connections: u32) -> Server {
        let mut child = Command::new(env!("CARGO_BIN_EXE_psd-fit"))
            .arg("serve-opensees")
            .arg(law)
            .args(["--p-mpa", "1", "--radius-mm", "30", "--port", "0"])
            .args(["--connections", &connections.to_string()])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let mut line = String::new();
        std::io::BufRead::read_line(
            &mut std::io::BufReader::new(child.stdout.take().unwrap()),
            &mut line,
        )
        .unwrap();
        let port = line
            .trim()
            .rsplit(':')
            .next()
            .and_then(|p| p.parse().ok())
            .unwrap_or_else(|| panic!("serve-opensees printed {line:?}"));
        Server { child, port }
    }

    /// The server ends by itself when its clients have: a hang or an error fails the test.
    fn finish(mut self) {
        for _ in 0..100 {
            if let Some(status) = self.child.try_wait().unwrap() {
                assert!(status.success(), "serve-opensees: {status}");
                return;
            }
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        let _ = self.child.kill();
        panic!("serve-opensees did not end after its client closed");
    }
}

/// Errors of OpenSees' damper forces against the law on the same displacement history
/// (from rest at u = 0): (NRMSE, relative peak |F| error, relative energy error).
fn against_the_law(law: &DamperLaw, u: &[f64], theirs: &[f64]) -> (f64, f64, f64) {
    let c = C;
    let mut hist = vec![0.0];
    hist.extend(u);
    let ours: Vec<f64> = law.simulate(&c, &hist, None)[1..].to_vec();
    let peak = |f: &[f64]| f.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let energy = |f: &[f64]| -> f64 {
        hist.windows(2)
            .zip(
                std::iter::once(0.0)
                    .chain(f.iter().copied())
                    .collect::<Vec<_>>()
                    .windows(2),
            )
            .map(|(u, f)| 0.5 * (f[0] + f[1]) * (u[1] - u[0]))
            .sum()
    };
    (
        fit::metrics::nrmse(theirs, &ours),
        peak(theirs) / peak(&ours) - 1.0,
        energy(theirs) / energy(&ours) - 1.0,
    )
}

fn default_law() -> (PathBuf, DamperLaw) {
    let path = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/law/default.json"
    ));
    let law = LawFile::from_json(&std::fs::read_to_string(&path).unwrap(), "default.json")
        .unwrap()
        .law;
    (path, law)
}

/// Static displacement control of one genericClient element (a weak spring in parallel keeps
/// the stiffness matrix regular where the damper slides); prints failed steps, then forces.
const DRIVE_CLIENT: &str = r#"
cfg = json.loads(sys.argv[1])
us = [float(x) for x in open(sys.argv[2]).read().split()]
ops.wipe()
ops.model('basic', '-ndm', 1, '-ndf', 1)
ops.node(1, 0.0)
ops.node(2, 0.0)
ops.fix(1, 1)
ops.uniaxialMaterial('Elastic', 100, 1e5)
ops.element('zeroLength', 1, 1, 2, '-mat', 100, '-dir', 1)
ops.element('genericClient', 2, '-node', 1, 2, '-dof', 1, '-dof', 1,
            '-server', cfg['port'], '127.0.0.1')
ops.timeSeries('Linear', 1)
ops.pattern('Plain', 1, 1)
ops.load(2, 1.0)
ops.constraints('Plain')
ops.numberer('Plain')
ops.system('BandGeneral')
ops.test('NormDispIncr', 1e-12, 50)
ops.algorithm('Newton')
ops.integrator('DisplacementControl', 2, 1, us[0])
ops.analysis('Static')
failed, out, prev = 0, [], 0.0
for u in us:
    ops.integrator('DisplacementControl', 2, 1, u - prev)
    if ops.analyze(1) != 0:
        failed += 1
        break
    prev = u
    out.append(ops.eleForce(2)[1])
ops.wipe()
print(failed)
print(' '.join(repr(f) for f in out))
"#;

/// The whole law in OpenSees (`psd-fit serve-opensees` behind a genericClient element), driven
/// by displacement: sines of 20, 40 and 60 mm (3 cycles, 400 steps a cycle) and an
/// earthquake-like history peaking at 60 mm. The forces are the law's on the same history to
/// round-off (the element is one increment from its last commit, whatever Newton tries); the
/// 60 mm cards' errors (single and two-part) on the same histories are printed beside them.
#[test]
fn whole_law_through_genericclient_under_displacement_control() {
    let Some(py) = venv() else { return };
    let (path, law) = default_law();
    let c = C;
    let mut cases: Vec<(String, Vec<f64>)> = [0.02, 0.04, 0.06]
        .iter()
        .map(|&a| {
            let u = fit::data::Case::sinusoid("s", c, a, 1.0, 3, 400).u;
            (format!("sine-{}mm", a * 1e3), u[1..].to_vec())
        })
        .collect();
    cases.push((
        "earthquake-60mm".into(),
        random_phase_record(0.005, 0.2, 12.0, 0.06),
    ));
    let row = fit::export::design_row(&law, &c, 0.06, 3);
    let card = fit::export::opensees_args(&law, &c, row.phi_equivalent);
    let (steady, virgin) = fit::export::two_part_args(&law, &c, &row.two_part());
    let two: Vec<[f64; 9]> = std::iter::once(steady).chain(virgin).collect();
    for (name, u) in &cases {
        let server = Server::start(&path, 1);
        let hist = write_series(&format!("drive-{name}"), u);
        let cfg = serde_json::json!({"port": server.port}).to_string();
        let text = run_script(&py, DRIVE_CLIENT, &cfg, &hist);
        server.finish();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("0"), "{name}: a failed analysis step");
        let theirs: Vec<f64> = lines
            .next()
            .unwrap_or("")
            .split_whitespace()
            .map(|x| x.parse().unwrap())
            .collect();
        assert_eq!(theirs.len(), u.len(), "{name}");
        let (e, pk, en) = against_the_law(&law, u, &theirs);
        let mut hist0 = vec![0.0];
        hist0.extend(u);
        let card_f = replay(&py, &[card], &hist0, &format!("card-{name}"));
        let (ce, cpk, cen) = against_the_law(&law, u, &card_f[1..]);
        let two_f = replay(&py, &two, &hist0, &format!("two-part-{name}"));
        let (te, tpk, ten) = against_the_law(&law, u, &two_f[1..]);
        println!(
            "{name}: whole law NRMSE {e:.1e}, peak {pk:+.1e}, energy {en:+.1e}; \
             60 mm card NRMSE {ce:.3}, peak {cpk:+.3}, energy {cen:+.3}; \
             60 mm two-part card NRMSE {te:.3}, peak {tpk:+.3}, energy {ten:+.3}"
        );
        assert!(e <= 1e-9 && pk.abs() <= 1e-9 && en.abs() <= 1e-9, "{name}");
    }
}

/// The whole law inside the SDOF transient: 1 Hz sine bursts of 0.24, 0.44 and 0.63 g (peak
/// drifts of about 20, 40 and 60 mm) and the earthquake-like record at 0.4 and 0.52 g (drift up
/// to about 60 mm), analysis steps 0.005 and 0.01 s, Newmark with Newton: every step converges,
/// and the damper force is the law's own on the displacement history OpenSees produced.
#[test]
fn whole_law_through_genericclient_in_an_sdof_transient() {
    let Some(py) = venv() else { return };
    let (path, law) = default_law();
    for dt in [0.005, 0.01] {
        // sine bursts that drive the frame to about 20, 40 and 60 mm, and the record
        let mut motions: Vec<(String, Vec<f64>)> = [0.24, 0.44, 0.63]
            .iter()
            .map(|&a| (format!("sine-{a}g"), sine_burst(dt, a * 9.81)))
            .collect();
        motions.push(ground_motions(dt).pop().unwrap());
        // the record scaled so that the frame's drift peaks near 60 mm
        motions.push((
            "earthquake-0.52g".into(),
            random_phase_record(dt, 0.5, 12.0, 0.52 * 9.81),
        ));
        for (name, ag) in motions {
            let server = Server::start(&path, 1);
            let tag = format!("client-{name}-{dt}");
            let (failed, u, theirs) = sdof(&py, Damper::Client(server.port), &ag, dt, &tag);
            server.finish();
            assert_eq!(failed, 0, "{tag}: a failed analysis step");
            assert_eq!(u.len(), ag.len(), "{tag}");
            let (e, pk, en) = against_the_law(&law, &u, &theirs);
            let drift = u.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            println!(
                "{tag}: peak drift {:.1} mm, damper peak {:.1} kN, NRMSE {e:.1e}, peak {pk:+.1e}, \
                 energy {en:+.1e}",
                drift * 1e3,
                theirs.iter().fold(0.0f64, |m, x| m.max(x.abs())) / 1e3
            );
            assert!(drift > 0.005, "{tag}: the damper must move");
            assert!(e <= 1e-9 && pk.abs() <= 1e-9 && en.abs() <= 1e-9, "{tag}");
        }
    }
}
