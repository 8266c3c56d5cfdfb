//! Exports for structural design: the design table per amplitude, OpenSees BoucWen cards
//! (Tcl and Python), the CSI SAP2000/ETABS "Plastic (Wen)" link, JSON and CSV.
//!
//! Mapping of the law onto OpenSees `uniaxialMaterial BoucWen` (F = alpha ko u + (1 - alpha) ko
//! z_os, dz_os = du [A - |z_os|^n (gamma + beta sgn(du z_os)) nu] / eta, nu = 1 + deltaNu e,
//! e = integral (1 - alpha) ko z_os du), with z_os = u_y z, SI units (N, m):
//!     alpha = 0, ko = Q_A / u_y, A0 = 1, gamma_os = gamma / u_y^n, beta_os = beta / u_y^n,
//!     deltaNu = dnu / (Q_A R), deltaA = deltaEta = 0,
//! with Q_A = Q Phi_A: OpenSees' e = Q_A integral z du, and the equivalent law's
//! eps = (1/R) integral z du, so nu = 1 + dnu eps needs deltaNu = dnu / (Q_A R) (dnu / (Q R), as
//! before 2026-12-16, made nu grow Phi_A times too fast). The card is exact when Phi_u is
//! constant and the law has no memory or direction terms. Otherwise no OpenSees material makes
//! Q Phi_u(u) M(s) z, so each design amplitude A gets the constant Phi_A that minimizes the
//! squared force error over the law's own loop at A (Phi_A = sum (F/Q) z / sum z^2), and the
//! card's errors against the full law (NRMSE, first-cycle peak, energy) are stated; they are
//! what a replay of the card measures (tests/opensees.rs; the whole law: `psd-fit serve-opensees`).
//!
//! That single card has one strength, so it misses the first excursion's peak (the memory:
//! -38 to -41 % at 1 MPa on the default law) and the loop's lean (Phi_u larger moving away
//! from the centre than towards it). Beside it, each amplitude gets the two-part card
//! ([`TwoPart`]): `Parallel` of a steady BoucWen with a post-yield stiffness (alpha > 0) and a
//! virgin BoucWen whose strength fades with its own dissipated energy, fitted to the law's
//! loop; on the default law its first-cycle peak is within 1 % and its NRMSE 0.012-0.026.
//!
//! The CSI Wen link is Bouc-Wen with beta = gamma = 0.5 and no degradation: exact only for
//! such a law; otherwise the same equivalent and its stated error.

use crate::boucwen::BoucWen;
use crate::calibrate::LawFile;
use crate::data::Case;
use crate::law::{Conditions, DamperLaw};
use crate::metrics::{energy_per_cycle, nrmse};
use crate::phi::Phi;
use serde::Serialize;

/// Samples per cycle of the design simulations (the displacement step is u0 / 64).
pub const PER_CYCLE: usize = 400;

#[derive(Clone, Debug, Serialize)]
pub struct DesignRow {
    /// The design point (the card is for this pressure and sphere radius).
    pub pressure_mpa: f64,
    pub radius_mm: f64,
    pub amplitude_mm: f64,
    pub cycles: u32,
    /// First-cycle positive and negative peak force (kN).
    pub f_max_pos_kn: f64,
    pub f_max_neg_kn: f64,
    /// Characteristic strength: mean |F| at u = 0 (kN).
    pub q_d_kn: f64,
    /// Effective stiffness (|F+| + |F-|) / (|D+| + |D-|), mean over cycles (kN/mm).
    pub k_eff_kn_per_mm: f64,
    /// Energy dissipated per cycle, mean over cycles (kJ).
    pub e_d_kj: f64,
    /// Equivalent viscous damping E_D / (4 pi E_s0), E_s0 = k_eff D^2 / 2.
    pub zeta_eq: f64,
    /// Cycle-to-cycle variation (max - min) / mean of k_eff and of E_D.
    pub k_eff_variation: f64,
    pub e_d_variation: f64,
    /// Constant stroke factor of the equivalent cards at this amplitude.
    pub phi_equivalent: f64,
    /// Error of the OpenSees card against the full law at this amplitude.
    pub opensees_nrmse: f64,
    pub opensees_energy_error: f64,
    /// Relative error of the card's largest |F| in the first cycle against the law's.
    pub opensees_peak_error: f64,
    /// The two-part OpenSees card ([`TwoPart`]): the steady part's stroke factor and
    /// post-yield stiffness, the virgin part's strength over Q and its degradation.
    pub two_part_phi_steady: f64,
    pub two_part_stiffness_kn_per_mm: f64,
    pub two_part_virgin_gain: f64,
    pub two_part_virgin_dnu: f64,
    /// Error of the two-part card against the full law at this amplitude.
    pub two_part_nrmse: f64,
    pub two_part_energy_error: f64,
    pub two_part_peak_error: f64,
    /// The CSI Wen link's stroke factor and post-yield stiffness ([`csi_fit`]).
    pub csi_phi_equivalent: f64,
    pub csi_stiffness_kn_per_mm: f64,
    /// Error of the CSI Wen link against the full law at this amplitude.
    pub csi_nrmse: f64,
    pub csi_energy_error: f64,
    pub csi_peak_error: f64,
}

/// The equivalent constant-Phi law of a card: Phi_A, and for CSI also beta = gamma, no degradation.
fn equivalent(law: &DamperLaw, phi_a: f64, csi: bool) -> DamperLaw {
    let mut l = law.clone();
    l.phi = Phi {
        x_max: 1.0,
        coefficients: vec![1.0],
    };
    l.phi_toward = None;
    l.virgin_gain = 0.0;
    l.pi_sd = law.pi_sd * phi_a;
    if csi {
        l.beta = 0.5;
        l.dnu = 0.0;
    }
    l
}

/// Phi_A minimizing sum (F - Q Phi_A z)^2 over the law's loop (F the law's force, with its
/// Phi_u branch and memory).
fn phi_equivalent(law: &DamperLaw, c: &Conditions, case: &Case) -> f64 {
    let mut p = law.predictor(c);
    let q = law.strength(c);
    let (mut num, mut den) = (0.0, 0.0);
    for &u in &case.u {
        let f = p.step(u, 0.0);
        num += f / q * p.z;
        den += p.z * p.z;
    }
    if den > 0.0 {
        num / den
    } else {
        1.0
    }
}

/// Bouc-Wen exponent of the two-part card's virgin part: with n = 1 its saturated strength is
/// g_V Q / nu, nu = 1 + dnu_V eps_V, a fade like 1 / (1 + travel / l) over the first stroke,
/// where a larger n (z_max = nu^(-1/n)) would leave a tail through every later cycle.
const VIRGIN_N: f64 = 1.0;

/// Largest growth of the virgin part's nu over one sub-step of its simulation.
const VIRGIN_NU_STEP: f64 = 0.02;

/// The virgin part's forces under `u` from rest: F = g_V Q z, z by the Bouc-Wen ODE with
/// nu = 1 + dnu_V eps, eps = (1/R) integral z du, as OpenSees integrates its BoucWen: z
/// tracks the fading saturation (`BoucWen::step_tracking`; the law's plateau shortcut put
/// the card's force 5 % under OpenSees' 10 mm into the first stroke), and each increment is
/// cut into sub-steps over which nu grows by at most `VIRGIN_NU_STEP` (nu is taken at a
/// sub-step's start, first order in the step: at the design's 400 samples a cycle the
/// first-cycle peak came out 1.8 % off its value at 40,000).
fn virgin_forces(v: &DamperLaw, c: &Conditions, u: &[f64]) -> Vec<f64> {
    let bw = v.boucwen(c);
    let q = v.strength(c);
    let (mut z, mut eps) = (0.0f64, 0.0f64);
    let mut last = u.first().copied().unwrap_or(0.0);
    u.iter()
        .map(|&x| {
            let du = x - last;
            last = x;
            let m = (v.dnu * du.abs() / c.radius / VIRGIN_NU_STEP)
                .ceil()
                .clamp(1.0, 1000.0);
            let h = du / m;
            for _ in 0..m as usize {
                let z0 = z;
                z = bw.step_tracking(z, h, 1.0 + v.dnu * eps);
                eps += 0.5 * (z0 + z) * h / c.radius;
            }
            q * z
        })
        .collect()
}

/// The two-part OpenSees card: `Parallel` of two BoucWen materials. The steady part is the
/// law at a constant stroke factor Phi_S with the law's u_y, n, beta and dnu (the single card's
/// form) plus a post-yield stiffness k_S (BoucWen's alpha ko u): the law's loop leans, its
/// force rising with u on both branches where Phi_u is larger moving away from the centre
/// than towards it (the direction term); the virgin part has the strength g_V Q, the law's
/// u_y and beta, n = 1 and its own degradation dnu_V, so its force fades with its own
/// dissipated energy, eps_V = (1/R)
/// integral z_V du, which in the first stroke is the travel over R: the first excursion's
/// excess over the settled loop (the law's memory M), which one BoucWen strength cannot make.
/// (Phi_S, k_S, g_V, dnu_V) minimize the squared force error against the full law's loop at
/// the design amplitude, the first-cycle peak weighted as much as a cycle of samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoPart {
    pub phi_steady: f64,
    /// Post-yield stiffness of the steady part (N/m).
    pub stiffness: f64,
    pub virgin_gain: f64,
    pub virgin_dnu: f64,
}

impl TwoPart {
    /// The steady part as a law (maps onto BoucWen through [`opensees_args`] at Phi_S).
    pub fn steady(&self, law: &DamperLaw) -> DamperLaw {
        equivalent(law, self.phi_steady, false)
    }

    /// The virgin part as a law (maps onto BoucWen through [`opensees_args`] at g_V); none
    /// when the law has no memory.
    pub fn virgin(&self, law: &DamperLaw) -> Option<DamperLaw> {
        (self.virgin_gain > 0.0).then(|| DamperLaw {
            n: VIRGIN_N,
            dnu: self.virgin_dnu,
            ..equivalent(law, self.virgin_gain, false)
        })
    }

    /// The card's force under a displacement history from rest.
    pub fn simulate(&self, law: &DamperLaw, c: &Conditions, u: &[f64]) -> Vec<f64> {
        let mut f = self.steady(law).simulate(c, u, None);
        for (a, x) in f.iter_mut().zip(u) {
            *a += self.stiffness * x;
        }
        if let Some(v) = self.virgin(law) {
            for (a, b) in f.iter_mut().zip(virgin_forces(&v, c, u)) {
                *a += b;
            }
        }
        f
    }

    /// Fit to the law's forces `f` on `case` from the single card's Phi_A; a law without
    /// memory gets the single card (g_V = 0).
    fn fit(law: &DamperLaw, c: &Conditions, case: &Case, f: &[f64], phi_a: f64) -> TwoPart {
        let single = TwoPart {
            phi_steady: phi_a,
            stiffness: 0.0,
            virgin_gain: 0.0,
            virgin_dnu: 0.0,
        };
        if law.virgin_gain == 0.0 && law.phi_toward.is_none() {
            return single;
        }
        let (lo, hi) = f
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        let scale = (0.5 * (hi - lo)).max(1e-300);
        let peak = first_cycle_peak(case, f);
        let peak_weight = (PER_CYCLE as f64).sqrt();
        // the stiffness in units of Q / R
        let k_unit = law.strength(c) / c.radius;
        let card = |w: &[f64]| TwoPart {
            phi_steady: w[0],
            stiffness: w[1] * k_unit,
            virgin_gain: w[2].exp(),
            virgin_dnu: w[3].exp(),
        };
        let residuals = |w: &[f64]| -> Vec<f64> {
            let g = card(w).simulate(law, c, &case.u);
            let mut r: Vec<f64> = g.iter().zip(f).map(|(a, b)| (a - b) / scale).collect();
            r.push(peak_weight * (first_cycle_peak(case, &g) - peak) / scale);
            r
        };
        // start: the single card plus a virgin part carrying the first peak's excess, halved
        // after a travel of R
        let excess = rel(
            peak,
            first_cycle_peak(case, &single.simulate(law, c, &case.u)),
        );
        let w0 = [phi_a, 0.0, excess.clamp(0.01, 5.0).ln(), 0.0];
        let (w, cost) = crate::levenberg::minimize(residuals, &w0, 40);
        let fitted = card(&w);
        let ok = cost.is_finite()
            && [fitted.phi_steady, fitted.virgin_gain, fitted.virgin_dnu]
                .iter()
                .all(|x| x.is_finite() && *x > 0.0);
        if ok {
            fitted
        } else {
            single
        }
    }
}

/// The CSI Wen link at one amplitude: F = Q Phi_C z + k_C u, z the link's own (beta = gamma
/// = 1/2, no degradation: it does not depend on the strength). Phi_C makes the link dissipate
/// the law's mean energy a cycle at the amplitude (the k_C u part dissipates nothing), what a
/// damper link is for in a nonlinear analysis; k_C, the link's Ratio, is the least-squares
/// lean of the rest, f - Q Phi_C z against u (the law's loop leans: Phi_u is larger moving
/// away from the centre than towards it). The law's constant Phi_A gave the link 26-40 % more
/// energy a cycle than the law at 40-60 mm (default law, 1 MPa: it has no degradation), a
/// least-squares fit of both 7-16 % less. A negative k_C is 0; a loop without energy keeps
/// Phi_A.
fn csi_fit(law: &DamperLaw, c: &Conditions, case: &Case, f: &[f64], phi_a: f64) -> (f64, f64) {
    let qz = equivalent(law, 1.0, true).simulate(c, &case.u, None);
    let (e_link, e_law) = (
        energy_per_cycle(case, &qz).iter().sum::<f64>(),
        energy_per_cycle(case, f).iter().sum::<f64>(),
    );
    if !(e_link > 0.0 && e_law > 0.0) {
        return (phi_a, 0.0);
    }
    let phi = e_law / e_link;
    let (mut su, mut suu) = (0.0, 0.0);
    for ((z, u), y) in qz.iter().zip(&case.u).zip(f) {
        su += u * (y - phi * z);
        suu += u * u;
    }
    let k = if suu > 0.0 { (su / suu).max(0.0) } else { 0.0 };
    (phi, k)
}

fn rel(a: f64, b: f64) -> f64 {
    if b.abs() > 0.0 {
        (a - b) / b.abs()
    } else {
        0.0
    }
}

pub fn design_row(law: &DamperLaw, c: &Conditions, amplitude: f64, cycles: u32) -> DesignRow {
    let case = Case::sinusoid("design", *c, amplitude, 1.0, cycles, PER_CYCLE);
    let f = law.simulate(c, &case.u, None);
    let e = energy_per_cycle(&case, &f);
    let n = cycles as usize;
    let (mut hi, mut lo) = (vec![f64::MIN; n], vec![f64::MAX; n]);
    let mut qd = Vec::new();
    for k in 0..f.len() {
        let cyc = case.cycle[k] as usize - 1;
        hi[cyc] = hi[cyc].max(f[k]);
        lo[cyc] = lo[cyc].min(f[k]);
        if k > 0 && (case.u[k - 1] < 0.0) != (case.u[k] < 0.0) {
            // interpolate |F| at the zero crossing
            let s = case.u[k - 1] / (case.u[k - 1] - case.u[k]);
            qd.push((f[k - 1] + s * (f[k] - f[k - 1])).abs());
        }
    }
    let keff: Vec<f64> = (0..n)
        .map(|i| (hi[i] - lo[i]) / (2.0 * amplitude))
        .collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let variation = |v: &[f64]| {
        let m = mean(v);
        let (a, b) = v
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        if m.abs() > 0.0 {
            (b - a) / m.abs()
        } else {
            0.0
        }
    };
    let k_mean = mean(&keff);
    let e_mean = mean(&e);
    let phi_a = phi_equivalent(law, c, &case);
    // a card's errors against the law on the design history: NRMSE, mean energy, first peak
    let errors = |g: &[f64]| {
        (
            nrmse(g, &f),
            rel(mean(&energy_per_cycle(&case, g)), e_mean),
            rel(first_cycle_peak(&case, g), first_cycle_peak(&case, &f)),
        )
    };
    let (os_n, os_e, os_p) = errors(&equivalent(law, phi_a, false).simulate(c, &case.u, None));
    let (csi_phi, csi_k) = csi_fit(law, c, &case, &f, phi_a);
    let mut csi = equivalent(law, csi_phi, true).simulate(c, &case.u, None);
    for (a, x) in csi.iter_mut().zip(&case.u) {
        *a += csi_k * x;
    }
    let (csi_n, csi_e, csi_p) = errors(&csi);
    let two = TwoPart::fit(law, c, &case, &f, phi_a);
    let (two_n, two_e, two_p) = errors(&two.simulate(law, c, &case.u));
    DesignRow {
        pressure_mpa: c.pressure / 1e6,
        radius_mm: c.radius * 1e3,
        amplitude_mm: amplitude * 1e3,
        cycles,
        f_max_pos_kn: hi[0] / 1e3,
        f_max_neg_kn: lo[0] / 1e3,
        q_d_kn: if qd.is_empty() { 0.0 } else { mean(&qd) / 1e3 },
        k_eff_kn_per_mm: k_mean / 1e6,
        e_d_kj: e_mean / 1e3,
        zeta_eq: e_mean / (2.0 * std::f64::consts::PI * k_mean * amplitude * amplitude),
        k_eff_variation: variation(&keff),
        e_d_variation: variation(&e),
        phi_equivalent: phi_a,
        opensees_nrmse: os_n,
        opensees_energy_error: os_e,
        opensees_peak_error: os_p,
        two_part_phi_steady: two.phi_steady,
        two_part_stiffness_kn_per_mm: two.stiffness / 1e6,
        two_part_virgin_gain: two.virgin_gain,
        two_part_virgin_dnu: two.virgin_dnu,
        two_part_nrmse: two_n,
        two_part_energy_error: two_e,
        two_part_peak_error: two_p,
        csi_phi_equivalent: csi_phi,
        csi_stiffness_kn_per_mm: csi_k / 1e6,
        csi_nrmse: csi_n,
        csi_energy_error: csi_e,
        csi_peak_error: csi_p,
    }
}

/// Largest |F| of the first cycle.
fn first_cycle_peak(case: &Case, f: &[f64]) -> f64 {
    f.iter()
        .zip(&case.cycle)
        .filter(|(_, &c)| c == 1)
        .map(|(x, _)| x.abs())
        .fold(0.0, f64::max)
}

/// OpenSees BoucWen arguments (alpha, ko, n, gamma, beta, A0, deltaA, deltaNu, deltaEta).
pub fn opensees_args(law: &DamperLaw, c: &Conditions, phi_a: f64) -> [f64; 9] {
    let bw: BoucWen = law.boucwen(c);
    let q = law.strength(c);
    let qa = q * phi_a;
    let un = bw.uy.powf(bw.n);
    [
        0.0,
        qa / bw.uy,
        bw.n,
        bw.gamma() / un,
        bw.beta / un,
        1.0,
        0.0,
        law.dnu / (qa * c.radius),
        0.0,
    ]
}

/// OpenSees BoucWen arguments of the two-part card's steady part and, if it has one, its
/// virgin part (the two go into `uniaxialMaterial Parallel`). The steady part's post-yield
/// stiffness k_S enters as alpha ko u with ko = k_S + Q_S / u_y and alpha = k_S / ko, so
/// (1 - alpha) ko = Q_S / u_y as in [`opensees_args`]: OpenSees' energy e and deltaNu are
/// unchanged.
pub fn two_part_args(
    law: &DamperLaw,
    c: &Conditions,
    two: &TwoPart,
) -> ([f64; 9], Option<[f64; 9]>) {
    let mut steady = opensees_args(law, c, two.phi_steady);
    let ko = steady[1] + two.stiffness;
    steady[0] = two.stiffness / ko;
    steady[1] = ko;
    let virgin = two.virgin(law).map(|v| opensees_args(&v, c, 1.0));
    (steady, virgin)
}

impl DesignRow {
    /// The row's two-part card.
    pub fn two_part(&self) -> TwoPart {
        TwoPart {
            phi_steady: self.two_part_phi_steady,
            stiffness: self.two_part_stiffness_kn_per_mm * 1e6,
            virgin_gain: self.two_part_virgin_gain,
            virgin_dnu: self.two_part_virgin_dnu,
        }
    }
}

fn fmt_args(a: &[f64]) -> Vec<String> {
    a.iter().map(|v| format!("{v:.10e}")).collect()
}

/// What every card says about itself: the law, the design point, element and DOF, signs and
/// units, how to move it to another pressure, and the law's warnings.
fn header(file: &LawFile, c: &Conditions, comment: &str, what: &str) -> String {
    let law = &file.law;
    let mut s = format!(
        "{comment} psd damper law (law_version {}, family {}), {what}\n\
         {comment} design point: p = {} MPa, sphere R = {} mm; units N, m (force N, displacement m, energy J).\n\
         {comment} element: a zeroLength element (or twoNodeLink) between the damper's two end nodes, material\n\
         {comment}   in the DOF along the rod axis (dir 1 for a rod along the element's local x); force positive\n\
         {comment}   in tension of the element = the force the sand resists a positive piston stroke with.\n\
         {comment} other pressures p2: Q grows as (p2/p)^alpha, alpha = {:.4}: for the single card multiply ko by\n\
         {comment}   (p2/p)^alpha and divide deltaNu by it (exact where Phi_A does not depend on p: a law without\n\
         {comment}   memory); the two-part card's virgin part and stiffness are this p's: export it at p2.\n\
         {comment} OpenSees BoucWen convention: gamma is the constant term, beta multiplies sgn(du z).\n",
        file.law_version,
        if file.family.is_empty() { "makris" } else { &file.family },
        c.pressure / 1e6,
        c.radius * 1e3,
        law.alpha,
    );
    for w in &file.warnings {
        s += &format!("{comment} law warning: {w}\n");
    }
    s
}

/// What the OpenSees cards are and are not.
const OPENSEES_EXACTNESS: &str = "two cards per design amplitude. The two-part card (the one to \
use): Parallel of a steady BoucWen (constant Phi_S and a post-yield stiffness k_S: the law's loop \
leans) and a virgin BoucWen whose strength fades with its own dissipated energy (the first \
excursion's excess); the single card: one BoucWen at the equivalent constant Phi_A (exact for a \
constant Phi_u without memory or direction terms). Each states its errors against the full law \
(NRMSE, first-cycle peak, energy) on the design amplitude's cycles, valid up to that amplitude (k_S \
is linear beyond it). The whole law (Phi_u(|u|), memory, degradation) for any history, exact to \
round-off: run `psd-fit serve-opensees LAW --p-mpa P` and use element genericClient (README, \
\"The whole law in OpenSees\").";

/// One card's error line.
fn card_errors(r: &DesignRow) -> String {
    format!(
        "design amplitude {} mm, single card: Phi_A = {:.5}; against the full law on {} cycles at \
         {} mm: NRMSE {:.4}, first-cycle peak {:+.1} %, energy {:+.1} %",
        r.amplitude_mm,
        r.phi_equivalent,
        r.cycles,
        r.amplitude_mm,
        r.opensees_nrmse,
        100.0 * r.opensees_peak_error,
        100.0 * r.opensees_energy_error
    )
}

/// The two-part card's error line.
fn two_part_errors(r: &DesignRow) -> String {
    format!(
        "design amplitude {} mm, two-part card: Phi_S = {:.5}, k_S = {:.5} kN/mm, virgin g_V = \
         {:.5}, dnu_V = {:.5}; against the full law on {} cycles at {} mm: NRMSE {:.4}, first-cycle \
         peak {:+.1} %, energy {:+.1} %",
        r.amplitude_mm,
        r.two_part_phi_steady,
        r.two_part_stiffness_kn_per_mm,
        r.two_part_virgin_gain,
        r.two_part_virgin_dnu,
        r.cycles,
        r.amplitude_mm,
        r.two_part_nrmse,
        100.0 * r.two_part_peak_error,
        100.0 * r.two_part_energy_error
    )
}

/// One `uniaxialMaterial` of a card.
struct Material {
    kind: &'static str,
    tag: u32,
    args: Vec<String>,
}

impl Material {
    fn tcl(&self) -> String {
        format!(
            "uniaxialMaterial {} {} {}\n",
            self.kind,
            self.tag,
            self.args.join(" ")
        )
    }

    fn py(&self) -> String {
        format!(
            "    ops.uniaxialMaterial('{}', {}, {})\n",
            self.kind,
            self.tag,
            self.args.join(", ")
        )
    }
}

/// Amplitude k's cards, tags from `tag_base` for `n` amplitudes: the single card at
/// tag_base + k (as before the two-part card), the two-part card's materials at
/// tag_base + n + 3 k (steady), that + 1 (virgin) and + 2 (their Parallel, the tag to use; the
/// steady part's own tag when the law has no memory). Returns the single card, the two-part
/// materials and the two-part card's tag.
fn cards(
    law: &DamperLaw,
    c: &Conditions,
    r: &DesignRow,
    k: usize,
    n: usize,
    tag_base: u32,
) -> (Material, Vec<Material>, u32) {
    let single = Material {
        kind: "BoucWen",
        tag: tag_base + k as u32,
        args: fmt_args(&opensees_args(law, c, r.phi_equivalent)),
    };
    let t = tag_base + (n + 3 * k) as u32;
    let (steady, virgin) = two_part_args(law, c, &r.two_part());
    let mut two = vec![Material {
        kind: "BoucWen",
        tag: t,
        args: fmt_args(&steady),
    }];
    let mut tag = t;
    if let Some(v) = virgin {
        two.push(Material {
            kind: "BoucWen",
            tag: t + 1,
            args: fmt_args(&v),
        });
        two.push(Material {
            kind: "Parallel",
            tag: t + 2,
            args: vec![t.to_string(), (t + 1).to_string()],
        });
        tag = t + 2;
    }
    (single, two, tag)
}

pub fn opensees_tcl(file: &LawFile, c: &Conditions, rows: &[DesignRow], tag_base: u32) -> String {
    let mut s = header(file, c, "#", OPENSEES_EXACTNESS);
    for (k, r) in rows.iter().enumerate() {
        let (single, two, tag) = cards(&file.law, c, r, k, rows.len(), tag_base);
        s += &format!("# {}\n{}", card_errors(r), single.tcl());
        s += &format!("# {} (use tag {tag})\n", two_part_errors(r));
        for m in &two {
            s += &m.tcl();
        }
    }
    s
}

pub fn opensees_py(file: &LawFile, c: &Conditions, rows: &[DesignRow], tag_base: u32) -> String {
    let mut s = header(file, c, "#", OPENSEES_EXACTNESS);
    s += "import openseespy.opensees as ops\n\n";
    let all: Vec<_> = rows
        .iter()
        .enumerate()
        .map(|(k, r)| (r, cards(&file.law, c, r, k, rows.len(), tag_base)))
        .collect();
    s += "def define_materials():\n";
    s += "    \"\"\"The single card: one BoucWen material per design amplitude; returns \
          {amplitude_mm: tag}.\"\"\"\n";
    s += "    tags = {}\n";
    for (r, (single, _, _)) in &all {
        s += &format!("    # {}\n{}", card_errors(r), single.py());
        s += &format!("    tags[{}] = {}\n", r.amplitude_mm, single.tag);
    }
    s += "    return tags\n\n";
    s += "def define_two_part_materials():\n";
    s += "    \"\"\"The two-part card: per design amplitude a Parallel of a steady and a virgin \
          BoucWen; returns {amplitude_mm: tag of the Parallel}.\"\"\"\n";
    s += "    tags = {}\n";
    for (r, (_, two, tag)) in &all {
        s += &format!("    # {}\n", two_part_errors(r));
        for m in two {
            s += &m.py();
        }
        s += &format!("    tags[{}] = {tag}\n", r.amplitude_mm);
    }
    s += "    return tags\n";
    s
}

/// CSI's effective (linear) stiffness and damping coefficient of a design row at frequency
/// `freq` (Hz): k_eff, and c_eff = E_D / (pi omega D^2) (the viscous damper dissipating E_D per
/// cycle at amplitude D).
pub fn csi_linear(r: &DesignRow, freq: f64) -> (f64, f64) {
    let d = r.amplitude_mm * 1e-3;
    let omega = 2.0 * std::f64::consts::PI * freq;
    (
        r.k_eff_kn_per_mm * 1e6,
        r.e_d_kj * 1e3 / (std::f64::consts::PI * omega * d * d),
    )
}

pub fn csi_wen(file: &LawFile, c: &Conditions, rows: &[DesignRow], freq: f64) -> String {
    let mut s = header(
        file,
        c,
        ";",
        "CSI SAP2000/ETABS Plastic (Wen) link: Bouc-Wen with beta = gamma = 0.5, no degradation, \
         no stroke stiffening; one row per design amplitude with the link's strength set to \
         dissipate the law's mean energy a cycle there and its Ratio to the loop's lean, and its \
         errors against the full law (its first-cycle peak is the steady loop's: size \
         connections on the design table's F+max and F-max).",
    );
    s += &format!(
        "; CSI Plastic (Wen) link, U1 direction: k (N/m), Yield (N), Ratio, exp; Ke (N/m) and Ce \
         (N s/m) are CSI's linear effective stiffness and damping at {freq} Hz for linear analyses.\n"
    );
    let law = &file.law;
    let bw = law.boucwen(c);
    let exact = law.phi.coefficients.iter().all(|v| (v - 1.0).abs() < 1e-12)
        && law.phi_toward.is_none()
        && law.virgin_gain == 0.0
        && (law.beta - 0.5).abs() < 1e-12
        && law.dnu == 0.0;
    if !exact {
        s += &format!(
            "; The law has beta = {:.4}, dnu = {:.4} and a stroke-dependent Phi_u: the Wen link \
             (beta = gamma = 0.5, no degradation, no stiffening, Ratio for the loop's lean) is an \
             equivalent, errors below.\n",
            law.beta, law.dnu
        );
    }
    s += "amplitude_mm,k_n_per_m,yield_n,ratio,exp,ke_n_per_m,ce_ns_per_m,nrmse_vs_law,peak_error_vs_law,energy_error_vs_law\n";
    for r in rows {
        // F = ratio k d + (1 - ratio) yield z with k = yield / u_y: (1 - ratio) yield = Q Phi_C
        // and ratio k = k_C, so yield = Q Phi_C + k_C u_y, ratio = k_C u_y / yield
        let k_c = r.csi_stiffness_kn_per_mm * 1e6;
        let y = law.strength(c) * r.csi_phi_equivalent + k_c * bw.uy;
        let (ke, ce) = csi_linear(r, freq);
        s += &format!(
            "{},{:.6e},{:.6e},{:.6e},{:.6},{:.6e},{:.6e},{:.5},{:+.5},{:+.5}\n",
            r.amplitude_mm,
            y / bw.uy,
            y,
            k_c * bw.uy / y,
            bw.n,
            ke,
            ce,
            r.csi_nrmse,
            r.csi_peak_error,
            r.csi_energy_error
        );
    }
    s
}

pub fn design_csv(rows: &[DesignRow]) -> Result<String, String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r).map_err(|e| e.to_string())?;
    }
    String::from_utf8(w.into_inner().map_err(|e| e.to_string())?).map_err(|e| e.to_string())
}

/// A plain-text design table for the terminal.
pub fn design_table(rows: &[DesignRow]) -> String {
    let mut s = format!(
        "{:>8} {:>9} {:>9} {:>8} {:>10} {:>8} {:>7} {:>9} {:>8} {:>9} {:>10}\n",
        "A mm",
        "F+ kN",
        "F- kN",
        "Qd kN",
        "keff kN/mm",
        "ED kJ",
        "zeta",
        "dkeff %",
        "dED %",
        "card err",
        "2-part err"
    );
    for r in rows {
        s += &format!(
            "{:>8.1} {:>9.2} {:>9.2} {:>8.2} {:>10.3} {:>8.3} {:>7.3} {:>9.1} {:>8.1} {:>9.4} {:>10.4}\n",
            r.amplitude_mm,
            r.f_max_pos_kn,
            r.f_max_neg_kn,
            r.q_d_kn,
            r.k_eff_kn_per_mm,
            r.e_d_kj,
            r.zeta_eq,
            100.0 * r.k_eff_variation,
            100.0 * r.e_d_variation,
            r.opensees_nrmse,
            r.two_part_nrmse
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    const C: Conditions = Conditions {
        pressure: 1e6,
        radius: 0.03,
    };

    /// The card tests' stroke-dependent law with the default law's stiff shape (u_y 0.1 R,
    /// beta 20, dnu 0.13), its milder stiffening (Phi_u 1.5 at the stroke end) and a memory
    /// that fades within the first stroke (0.6 R).
    fn law_with_memory() -> DamperLaw {
        DamperLaw {
            phi: Phi {
                x_max: 2.0,
                coefficients: vec![1.0, 1.1, 1.3, 1.5],
            },
            uy_over_r: 0.1,
            n: 2.0,
            beta: 20.0,
            dnu: 0.13,
            virgin_gain: 0.5,
            virgin_travel_over_r: 0.6,
            ..crate::synth::stroke_dependent_law()
        }
    }

    /// Without memory or direction terms there is nothing for the two-part card to add: it is
    /// the single card (no virgin part, no stiffness) with the single card's errors.
    #[test]
    fn two_part_card_of_a_plain_law_is_the_single_card() {
        let law = DamperLaw {
            pi_sd: 20.0,
            phi: Phi {
                x_max: 2.0,
                coefficients: vec![1.0, 1.2, 1.6],
            },
            uy_over_r: 0.05,
            n: 2.0,
            beta: 0.8,
            dnu: 0.2,
            ..Default::default()
        };
        let r = design_row(&law, &C, 0.04, 3);
        assert_eq!(r.two_part_virgin_gain, 0.0);
        assert_eq!(r.two_part_stiffness_kn_per_mm, 0.0);
        assert_eq!(r.two_part_phi_steady, r.phi_equivalent);
        assert_eq!(r.two_part_nrmse, r.opensees_nrmse);
        assert_eq!(r.two_part_peak_error, r.opensees_peak_error);
        let (steady, virgin) = two_part_args(&law, &C, &r.two_part());
        assert_eq!(steady, opensees_args(&law, &C, r.phi_equivalent));
        assert!(virgin.is_none());
    }

    /// With memory and direction terms the single card misses the first excursion's peak (one
    /// strength); the two-part card makes it within 2 %, with a lower NRMSE and energy within
    /// 3 %, at every design amplitude.
    #[test]
    fn two_part_card_carries_the_first_peak_of_a_law_with_memory() {
        let law = law_with_memory();
        for a in [0.02, 0.04, 0.06] {
            let r = design_row(&law, &C, a, 3);
            println!(
                "A {a}: single NRMSE {:.4} peak {:+.3}; two-part NRMSE {:.4} peak {:+.4} energy \
                 {:+.4} (Phi_S {:.3}, k_S {:.3} kN/mm, g_V {:.3}, dnu_V {:.3})",
                r.opensees_nrmse,
                r.opensees_peak_error,
                r.two_part_nrmse,
                r.two_part_peak_error,
                r.two_part_energy_error,
                r.two_part_phi_steady,
                r.two_part_stiffness_kn_per_mm,
                r.two_part_virgin_gain,
                r.two_part_virgin_dnu
            );
            assert!(
                r.opensees_peak_error < -0.1,
                "A {a}: the single card's peak"
            );
            assert!(r.two_part_peak_error.abs() <= 0.02, "A {a}");
            assert!(r.two_part_energy_error.abs() <= 0.03, "A {a}");
            assert!(r.two_part_nrmse < 0.6 * r.opensees_nrmse, "A {a}");
            assert!(r.two_part_virgin_gain > 0.0 && r.two_part_stiffness_kn_per_mm > 0.0);
            // the materials: the steady part's (1 - alpha) ko is Q_S / u_y, as for one card
            let (steady, virgin) = two_part_args(&law, &C, &r.two_part());
            let qs = law.strength(&C) * r.two_part_phi_steady;
            let uy = law.uy_over_r * C.radius;
            assert!(((1.0 - steady[0]) * steady[1] - qs / uy).abs() < 1e-6 * qs / uy);
            assert!((steady[0] * steady[1] - r.two_part_stiffness_kn_per_mm * 1e6).abs() < 1e-3);
            let v = virgin.expect("a virgin part");
            assert_eq!(v[2], VIRGIN_N);
        }
    }

    /// The CSI link dissipates the law's mean energy a cycle (what the single strength is set
    /// by), for a law it cannot follow; for a law it represents (beta = 1/2, constant Phi_u, no
    /// degradation or memory) it is that law: Phi_C = 1, no Ratio, NRMSE at round-off.
    #[test]
    fn csi_link_dissipates_the_laws_energy_and_is_exact_where_it_can_be() {
        for a in [0.02, 0.04, 0.06] {
            let r = design_row(&law_with_memory(), &C, a, 3);
            assert!(
                r.csi_energy_error.abs() < 1e-9,
                "A {a}: {}",
                r.csi_energy_error
            );
            assert!(r.csi_stiffness_kn_per_mm >= 0.0 && r.csi_nrmse.is_finite());
        }
        let wen = DamperLaw {
            pi_sd: 20.0,
            uy_over_r: 0.05,
            n: 1.5,
            beta: 0.5,
            ..Default::default()
        };
        let r = design_row(&wen, &C, 0.04, 3);
        assert!(
            (r.csi_phi_equivalent - 1.0).abs() < 1e-9,
            "{}",
            r.csi_phi_equivalent
        );
        assert!(r.csi_stiffness_kn_per_mm.abs() < 1e-9);
        assert!(r.csi_nrmse < 1e-9 && r.csi_peak_error.abs() < 1e-9);
    }

    /// The cards' text: the single card keeps its tags (tag_base + k), the two-part materials
    /// follow, and the Parallel names its two parts.
    #[test]
    fn cards_text_names_both_cards_and_their_tags() {
        let law = law_with_memory();
        let rows: Vec<DesignRow> = [0.04, 0.06]
            .iter()
            .map(|&a| design_row(&law, &C, a, 3))
            .collect();
        let file = crate::synth::law_file(law);
        let py = opensees_py(&file, &C, &rows, 10);
        assert!(py.contains("ops.uniaxialMaterial('BoucWen', 10,"));
        assert!(py.contains("ops.uniaxialMaterial('BoucWen', 11,"));
        assert!(py.contains("ops.uniaxialMaterial('Parallel', 14, 12, 13)"));
        assert!(py.contains("ops.uniaxialMaterial('Parallel', 17, 15, 16)"));
        let tcl = opensees_tcl(&file, &C, &rows, 10);
        assert!(tcl.contains("uniaxialMaterial Parallel 17 15 16"));
    }
}
