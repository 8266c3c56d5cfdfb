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
//! what a replay of the card measures (tests/opensees.rs; the whole law: `psd-fit serve-opensees`). The CSI Wen link is Bouc-Wen with beta = gamma = 0.5 and no
//! degradation: exact only for such a law; otherwise the same equivalent and its stated error.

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
    let card_error = |csi: bool| {
        let l = equivalent(law, phi_a, csi);
        let g = l.simulate(c, &case.u, None);
        let eg = energy_per_cycle(&case, &g);
        (
            nrmse(&g, &f),
            rel(mean(&eg), e_mean),
            rel(first_cycle_peak(&case, &g), first_cycle_peak(&case, &f)),
        )
    };
    let (os_n, os_e, os_p) = card_error(false);
    let (csi_n, csi_e, csi_p) = card_error(true);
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
         {comment} other pressures p2: Q grows as (p2/p)^alpha, alpha = {:.4}: multiply ko by (p2/p)^alpha and\n\
         {comment}   divide deltaNu by it (exact for these cards: Phi_A does not depend on p).\n\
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
const OPENSEES_EXACTNESS: &str = "one BoucWen card per design amplitude: exact for a constant \
Phi_u without memory or direction terms; otherwise the equivalent constant Phi_A at that \
amplitude, with its errors against the full law (NRMSE, first-cycle peak, energy) stated per card. \
The whole law (Phi_u(|u|), memory, degradation) for any history, exact to round-off: run \
`psd-fit serve-opensees LAW --p-mpa P` and use element genericClient (README, \"The whole law in \
OpenSees\").";

/// One card's error line.
fn card_errors(r: &DesignRow) -> String {
    format!(
        "design amplitude {} mm: Phi_A = {:.5}; against the full law on {} cycles at {} mm: NRMSE \
         {:.4}, first-cycle peak {:+.1} %, energy {:+.1} %",
        r.amplitude_mm,
        r.phi_equivalent,
        r.cycles,
        r.amplitude_mm,
        r.opensees_nrmse,
        100.0 * r.opensees_peak_error,
        100.0 * r.opensees_energy_error
    )
}

pub fn opensees_tcl(file: &LawFile, c: &Conditions, rows: &[DesignRow], tag_base: u32) -> String {
    let mut s = header(file, c, "#", OPENSEES_EXACTNESS);
    for (k, r) in rows.iter().enumerate() {
        let a = fmt_args(&opensees_args(&file.law, c, r.phi_equivalent));
        s += &format!(
            "# {}\nuniaxialMaterial BoucWen {} {}\n",
            card_errors(r),
            tag_base + k as u32,
            a.join(" ")
        );
    }
    s
}

pub fn opensees_py(file: &LawFile, c: &Conditions, rows: &[DesignRow], tag_base: u32) -> String {
    let mut s = header(file, c, "#", OPENSEES_EXACTNESS);
    s += "import openseespy.opensees as ops\n\n";
    s += "def define_materials():\n";
    s +=
        "    \"\"\"One BoucWen material per design amplitude; returns {amplitude_mm: tag}.\"\"\"\n";
    s += "    tags = {}\n";
    for (k, r) in rows.iter().enumerate() {
        let a = fmt_args(&opensees_args(&file.law, c, r.phi_equivalent));
        let tag = tag_base + k as u32;
        s += &format!(
            "    # {}\n\
             \x20   ops.uniaxialMaterial('BoucWen', {tag}, {})\n    tags[{}] = {tag}\n",
            card_errors(r),
            a.join(", "),
            r.amplitude_mm,
        );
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
         no stroke stiffening; one row per design amplitude with the equivalent constant Phi_A and \
         its errors against the full law.",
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
             (beta = gamma = 0.5, no degradation, no stiffening) is an equivalent, errors below.\n",
            law.beta, law.dnu
        );
    }
    s += "amplitude_mm,k_n_per_m,yield_n,ratio,exp,ke_n_per_m,ce_ns_per_m,nrmse_vs_law,peak_error_vs_law,energy_error_vs_law\n";
    for r in rows {
        let q = law.strength(c) * r.phi_equivalent;
        let (ke, ce) = csi_linear(r, freq);
        s += &format!(
            "{},{:.6e},{:.6e},0,{:.6},{:.6e},{:.6e},{:.5},{:+.5},{:+.5}\n",
            r.amplitude_mm,
            q / bw.uy,
            q,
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
        "{:>8} {:>9} {:>9} {:>8} {:>10} {:>8} {:>7} {:>9} {:>8} {:>9}\n",
        "A mm",
        "F+ kN",
        "F- kN",
        "Qd kN",
        "keff kN/mm",
        "ED kJ",
        "zeta",
        "dkeff %",
        "dED %",
        "card err"
    );
    for r in rows {
        s += &format!(
            "{:>8.1} {:>9.2} {:>9.2} {:>8.2} {:>10.3} {:>8.3} {:>7.3} {:>9.1} {:>8.1} {:>9.4}\n",
            r.amplitude_mm,
            r.f_max_pos_kn,
            r.f_max_neg_kn,
            r.q_d_kn,
            r.k_eff_kn_per_mm,
            r.e_d_kj,
            r.zeta_eq,
            100.0 * r.k_eff_variation,
            100.0 * r.e_d_variation,
            r.opensees_nrmse
        );
    }
    s
}
