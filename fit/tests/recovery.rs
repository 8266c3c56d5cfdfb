//! Identification against a known law: synthetic loops with 5 % noise give back the
//! parameters within 5 %, and the QP's constraints hold.

use fit::calibrate::{calibrate, Family, LawFile, Options};
use fit::law::DamperLaw;
use fit::phi::Phi;

fn truth() -> DamperLaw {
    DamperLaw {
        pi_sd: 12.0,
        phi: Phi {
            x_max: 2.0,
            coefficients: vec![1.0, 1.05, 1.3, 1.6, 2.2],
        },
        uy_over_r: 0.03,
        n: 2.5,
        beta: 0.6,
        dnu: 0.02,
        viscous_c_ns_per_m: 0.0,
        ..Default::default()
    }
}

/// Loops of the law `t` at 1, 2 and 4 MPa and 40 and 60 mm, 3 cycles, 200 samples a cycle,
/// 5 % noise, fitted with `family` (degree 4, no validation).
fn fit_noisy(t: &DamperLaw, family: Family) -> LawFile {
    let cases = fit::synth::loops(
        t,
        0.03,
        &[1e6, 2e6, 4e6],
        &[0.04, 0.06],
        20.0,
        3,
        200,
        0.05,
        7,
    );
    let opt = Options {
        degree: 4,
        leave_one_out: false,
        extrapolation: false,
        family,
        ..Options::default()
    };
    calibrate(&cases, &[], &opt).unwrap()
}

/// The fit reaches the noise floor: every train case's NRMSE about the noise over the range.
fn at_noise_floor(f: &LawFile) {
    for c in f.cases.iter().filter(|c| c.set == "train") {
        assert!(
            c.metrics.nrmse < 0.04,
            "{}: nrmse {}",
            c.name,
            c.metrics.nrmse
        );
    }
}

#[test]
fn synthetic_loops_with_noise_recover_the_law() {
    let t = truth();
    // the truth is a Makris law: recover it with the Makris family
    let f = fit_noisy(&t, Family::MAKRIS);
    let l = &f.law;
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    assert!(
        rel(l.pi_sd, t.pi_sd) < 0.05,
        "pi_sd {} vs {}",
        l.pi_sd,
        t.pi_sd
    );
    assert!(
        rel(l.uy_over_r, t.uy_over_r) < 0.05,
        "uy/R {} vs {}",
        l.uy_over_r,
        t.uy_over_r
    );
    assert!(rel(l.n, t.n) < 0.05, "n {} vs {}", l.n, t.n);
    assert!(rel(l.beta, t.beta) < 0.05, "beta {} vs {}", l.beta, t.beta);
    assert!(rel(l.dnu, t.dnu) < 0.05, "dnu {} vs {}", l.dnu, t.dnu);
    for x in [0.25, 0.75, 1.25, 1.75, 2.0] {
        let (a, b) = (l.phi.eval(x), t.phi.eval(x));
        assert!(rel(a, b) < 0.05, "Phi({x}) {a} vs {b}");
    }
    // QP constraints: Pi_SD > 0, Phi_u(0) = 1, coefficients nondecreasing
    assert!(l.pi_sd > 0.0);
    assert_eq!(l.phi.coefficients[0], 1.0);
    assert!(l.phi.coefficients.windows(2).all(|w| w[1] >= w[0]));
    at_noise_floor(&f);
    assert!(f.parameters.iter().all(|p| p.value.is_finite()));
}

/// A law with the memory (gain a_v, length l_v over R, pressure exponent kappa; a territory
/// memory when `far_side` gives l_f over R), fitted from noisy loops with the family of that
/// memory: a_v, l_v, kappa and l_f come back within 10 %.
fn recovers_the_memory(gain: f64, length: f64, kappa: f64, far_side: Option<f64>) {
    let t = DamperLaw {
        virgin_gain: gain,
        virgin_travel_over_r: length,
        virgin_pressure_exponent: kappa,
        virgin_far_side_over_r: far_side,
        p_ref_pa: 2e6,
        ..truth()
    };
    let family = Family {
        memory: true,
        kappa: true,
        territory: far_side.is_some(),
        ..Family::MAKRIS
    };
    let f = fit_noisy(&t, family);
    let l = &f.law;
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    let mut checks = vec![
        ("a_v", l.virgin_gain, gain),
        ("l_v", l.virgin_travel_over_r, length),
        ("kappa", l.virgin_pressure_exponent, kappa),
    ];
    if let Some(want) = far_side {
        checks.push(("l_f", l.virgin_far_side_over_r.unwrap_or(f64::NAN), want));
    }
    for (name, got, want) in checks {
        assert!(rel(got, want) < 0.1, "{name} {got} vs {want}");
    }
    at_noise_floor(&f);
}

/// A law whose memory fades with pressure (a_v (p / p_ref)^(-kappa)) and with travel.
#[test]
fn synthetic_loops_recover_the_memory_and_its_pressure_exponent() {
    recovers_the_memory(0.5, 3.0, 0.8, None);
}

/// A law with a territory memory (a peak where the piston pushes into new ground, none on
/// swept ground, the far side less fresh by the travel spent elsewhere).
#[test]
fn synthetic_loops_recover_the_territory_memory() {
    recovers_the_memory(0.5, 0.5, 0.8, Some(4.0));
}

#[test]
fn convex_stage_enforces_monotone_phi_on_decreasing_data() {
    // data whose force falls with stroke: the monotone constraint must hold anyway
    let mut t = truth();
    t.dnu = 0.0;
    let mut cases = fit::synth::loops(&t, 0.03, &[1e6], &[0.06], 20.0, 1, 300, 0.0, 1);
    for c in &mut cases {
        for (f, u) in c.f.iter_mut().zip(&c.u) {
            *f *= 1.0 / (1.0 + 10.0 * u.abs());
        }
    }
    let z: Vec<Vec<f64>> = cases
        .iter()
        .map(|c| c.v.iter().map(|v| v.signum()).collect())
        .collect();
    let s = fit::convex::fit_strength(
        &cases,
        &z,
        &[],
        &fit::law::DamperLaw::default(),
        1.0,
        6,
        2.0,
        false,
        1e-6,
    )
    .unwrap();
    assert!(s.pi_sd > 0.0);
    assert!(
        s.constraint_violation < 1e-6,
        "violation {}",
        s.constraint_violation
    );
    assert!(s.phi.coefficients.windows(2).all(|w| w[1] >= w[0]));
}

fn finite(f: &fit::calibrate::LawFile) -> bool {
    let l = &f.law;
    [l.pi_sd, l.uy_over_r, l.n, l.beta, l.dnu]
        .iter()
        .all(|v| v.is_finite())
        && l.phi.coefficients.iter().all(|c| c.is_finite())
        && f.parameters.iter().all(|p| p.value.is_finite())
}

/// Poor data give a law with warnings, or a clear refusal; never NaN parameters.
#[test]
fn poor_data_warn_or_refuse() {
    let t = truth();
    let quick = Options {
        degree: 3,
        leave_one_out: false,
        swarm_iterations: 10,
        polish_jacobians: 10,
        extrapolation: false,
        ..Options::default()
    };
    // one amplitude, one pressure, one cycle
    let one = fit::synth::loops(&t, 0.03, &[1e6], &[0.04], 20.0, 1, 200, 0.02, 3);
    let f = calibrate(&one, &[], &quick).unwrap();
    assert!(finite(&f));
    let w = f.warnings.join("\n");
    for needle in ["one stroke amplitude", "one pressure", "one cycle"] {
        assert!(w.contains(needle), "missing warning `{needle}` in {w}");
    }
    // heavy noise
    let noisy = fit::synth::loops(&t, 0.03, &[1e6, 2e6], &[0.04], 20.0, 2, 100, 0.3, 4);
    assert!(finite(&calibrate(&noisy, &[], &quick).unwrap()));
    // a short record: twelve samples of a quarter cycle
    let mut short = one[0].clone();
    for v in [&mut short.t, &mut short.u, &mut short.v, &mut short.f] {
        v.truncate(12);
    }
    short.cycle.truncate(12);
    // it fits (the loading branch is data) but says the unloading branch is not in the data
    let f = calibrate(&[short], &[], &quick).unwrap();
    assert!(finite(&f));
    let w = f.warnings.join("\n");
    assert!(
        w.contains("never reverses"),
        "missing the reversal warning in {w}"
    );
    // a constant force is refused
    let mut flat = one[0].clone();
    flat.f.iter_mut().for_each(|f| *f = 1e4);
    let e = calibrate(&[flat], &[], &quick).unwrap_err();
    assert!(e.contains("constant force"), "{e}");
    // peaks only: Pi_SD and Phi_u from the peaks, the shape not identified
    let peaks = fit::data::parse_peaks(fit::data::PUBLISHED_PEAKS, "peaks").unwrap();
    let f = calibrate(&[], &peaks, &quick).unwrap();
    assert!(finite(&f));
    assert!(f.warnings.join(" ").contains("only peak forces"));
    assert!(f
        .parameters
        .iter()
        .filter(|p| p.name != "pi_sd")
        .all(|p| !p.identified));
}
