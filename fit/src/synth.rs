//! Synthetic loops: a known law driven through sinusoids, with seeded Gaussian noise, for tests
//! of the identification and for users who want to see what the fit can recover.

use crate::data::{Case, CaseKind};
use crate::law::{Conditions, DamperLaw};

/// SplitMix64 with Box-Muller: deterministic normal deviates from a seed.
struct Normal {
    state: u64,
}

impl Normal {
    fn uniform(&mut self) -> f64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn sample(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// One synthetic case per (pressure, amplitude): `cycles` sinusoidal cycles at `freq`, with
/// noise of standard deviation `noise` times the case's peak force.
#[allow(clippy::too_many_arguments)]
pub fn loops(
    law: &DamperLaw,
    radius: f64,
    pressures: &[f64],
    amplitudes: &[f64],
    freq: f64,
    cycles: u32,
    per_cycle: usize,
    noise: f64,
    seed: u64,
) -> Vec<Case> {
    let mut rng = Normal { state: seed };
    let mut out = Vec::new();
    for &p in pressures {
        for &u0 in amplitudes {
            let cond = Conditions {
                pressure: p,
                radius,
            };
            let name = format!("synthetic-p{}-u{}", p / 1e6, u0 * 1e3);
            let mut c = Case::sinusoid(&name, cond, u0, freq, cycles, per_cycle);
            let f = law.simulate(&cond, &c.u, Some(&c.v));
            let peak = f.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            c.f = f.iter().map(|x| x + noise * peak * rng.sample()).collect();
            c.kind = CaseKind::Synthetic;
            c.source = format!("synthetic, seed {seed}, noise {noise}");
            out.push(c);
        }
    }
    out
}

/// A law no single BoucWen card follows: Phi_u rising away from the centre and falling towards
/// it, degradation, and a travel memory (the card tests' law, in fit and in the openseespy
/// replays).
pub fn stroke_dependent_law() -> DamperLaw {
    DamperLaw {
        pi_sd: 20.0,
        phi: crate::phi::Phi {
            x_max: 2.0,
            coefficients: vec![1.0, 1.1, 1.3, 1.8],
        },
        phi_toward: Some(crate::phi::Phi {
            x_max: 2.0,
            coefficients: vec![1.0, 0.9, 0.8, 0.7],
        }),
        uy_over_r: 0.05,
        n: 1.5,
        beta: 2.0,
        dnu: 0.3,
        virgin_gain: 0.4,
        virgin_travel_over_r: 2.0,
        ..Default::default()
    }
}

/// A law file around a law, as the exports take one (tests and examples): valid at 1 MPa,
/// 40-60 mm, R = 30 mm, 3 cycles; no parameters, cases or variants.
pub fn law_file(law: DamperLaw) -> crate::calibrate::LawFile {
    use crate::calibrate::{LawFile, Range, Validity, EQUATIONS, LAW_VERSION};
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
            u0_mm: r(40.0, 60.0),
            radius_mm: r(30.0, 30.0),
            freq_hz: None,
            cycles: r(3.0, 3.0),
        },
        provenance: vec![],
        cases: vec![],
        warnings: vec![],
        family: "makris".into(),
        variants: vec![],
    }
}
