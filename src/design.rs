//! `psd-fit design`: the damper that meets a structural target. Given a target first-cycle
//! peak force or characteristic strength Q_d at a design stroke, find the sand pressure p
//! inside the law's validity envelope that makes the law's prediction meet it (the force grows
//! monotonically with p: Q = Pi_SD p_ref R^2 (p / p_ref)^alpha), with the law's uncertainty on
//! each figure (Pi_SD's standard error: the force is proportional to Pi_SD) and the OpenSees
//! card for the choice. The sphere radius and the piston bodies are those of the law's data (a
//! law fitted on one sphere R = 30 mm says nothing of others): outside the envelope the
//! command says so and refuses to guess.

use crate::fitcli::read_law;
use fit::export::{self, DesignRow};
use fit::law::Conditions;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct DesignArgs {
    law: PathBuf,
    /// Target first-cycle peak force |F| (kN).
    #[arg(long, conflicts_with = "qd_kn", required_unless_present = "qd_kn")]
    peak_kn: Option<f64>,
    /// Target characteristic strength Q_d, the force at zero displacement (kN).
    #[arg(long)]
    qd_kn: Option<f64>,
    /// Design stroke amplitude (mm).
    #[arg(long)]
    stroke_mm: f64,
    /// Design frequency (Hz), for CSI's linear effective damping and the envelope check.
    #[arg(long, default_value_t = 1.0)]
    freq_hz: f64,
    /// Cycles of the design motion (default: the law data's most).
    #[arg(long)]
    cycles: Option<u32>,
    /// Write the OpenSees card (Python) for the choice here.
    #[arg(long)]
    card: Option<PathBuf>,
}

/// The figure a target names, of a design row (kN).
fn figure(row: &DesignRow, peak: bool) -> f64 {
    if peak {
        row.f_max_pos_kn.max(-row.f_max_neg_kn)
    } else {
        row.q_d_kn
    }
}

pub fn run_design(a: DesignArgs) -> Result<(), String> {
    let file = read_law(&a.law)?;
    let (target, peak, what) = match (a.peak_kn, a.qd_kn) {
        (Some(t), _) => (t, true, "peak force"),
        (None, Some(t)) => (t, false, "Q_d"),
        _ => return Err("give --peak-kn or --qd-kn".into()),
    };
    if !(target.is_finite() && target > 0.0) {
        return Err(format!("the target {what} {target} kN: must be > 0"));
    }
    if !(a.stroke_mm.is_finite() && a.stroke_mm > 0.0) {
        return Err(format!("--stroke-mm {}: must be > 0", a.stroke_mm));
    }
    let v = &file.validity;
    if a.stroke_mm < v.u0_mm.min || a.stroke_mm > v.u0_mm.max {
        return Err(format!(
            "--stroke-mm {}: outside the law's data ({} to {} mm); the law does not know the \
             damper there: design within the envelope or calibrate on runs that cover it",
            a.stroke_mm, v.u0_mm.min, v.u0_mm.max
        ));
    }
    let cycles = a.cycles.unwrap_or((v.cycles.max as u32).max(1));
    if cycles == 0 || cycles > 100 {
        return Err(format!("--cycles {cycles}: give 1 to 100"));
    }
    let radius = v.radius_mm.min * 1e-3;
    let stroke = a.stroke_mm * 1e-3;
    let at = |p_mpa: f64| {
        let c = Conditions {
            pressure: p_mpa * 1e6,
            radius,
        };
        (c, export::design_row(&file.law, &c, stroke, cycles))
    };
    let (lo, hi) = (v.pressure_mpa.min, v.pressure_mpa.max);
    let (f_lo, f_hi) = (figure(&at(lo).1, peak), figure(&at(hi).1, peak));
    if target < f_lo || target > f_hi {
        return Err(format!(
            "a {what} of {target} kN at {} mm needs a pressure outside the law's data: the law \
             gives {f_lo:.1} kN at {lo} MPa and {f_hi:.1} kN at {hi} MPa (sphere R = {} mm); \
             outside that it would extrapolate, and this command does not guess",
            a.stroke_mm,
            radius * 1e3
        ));
    }
    // the figure grows monotonically with p: bisection
    let (mut a_p, mut b_p) = (lo, hi);
    for _ in 0..60 {
        let m = 0.5 * (a_p + b_p);
        if figure(&at(m).1, peak) < target {
            a_p = m;
        } else {
            b_p = m;
        }
    }
    let p = 0.5 * (a_p + b_p);
    let (c, row) = at(p);
    let rel = file
        .parameters
        .iter()
        .find(|x| x.name == "pi_sd")
        .and_then(|x| x.std_error.map(|e| e / x.value))
        .unwrap_or(f64::NAN);
    let pm = |x: f64| {
        if rel.is_finite() {
            format!("{x:.2} +- {:.2}", (x * rel).abs())
        } else {
            format!("{x:.2} (no standard error in the law)")
        }
    };
    println!(
        "design for a {what} of {target} kN at a stroke of {} mm, {cycles} cycles:",
        a.stroke_mm
    );
    println!(
        "  pressure p = {p:.3} MPa, one sphere R = {} mm (the piston of the law's data; the law \
         covers no other body)",
        radius * 1e3
    );
    println!(
        "  first-cycle peak F+ / F- = {} / {} kN",
        pm(row.f_max_pos_kn),
        pm(row.f_max_neg_kn)
    );
    println!(
        "  Q_d = {} kN, k_eff = {} kN/mm",
        pm(row.q_d_kn),
        pm(row.k_eff_kn_per_mm)
    );
    println!(
        "  E_D = {} kJ per cycle, zeta_eq = {:.3}, cycle-to-cycle variation k_eff {:.1} %, E_D {:.1} %",
        pm(row.e_d_kj),
        row.zeta_eq,
        100.0 * row.k_eff_variation,
        100.0 * row.e_d_variation
    );
    let (ke, ce) = export::csi_linear(&row, a.freq_hz);
    println!(
        "  CSI linear at {} Hz: Ke = {:.4e} N/m, Ce = {:.4e} N s/m",
        a.freq_hz, ke, ce
    );
    println!(
        "  (+-: Pi_SD's standard error, {:.1} %; the law's own error against its DEM is in \
         law.json's cases)",
        100.0 * rel
    );
    for w in file.envelope_warnings(&c, stroke, Some(a.freq_hz), cycles) {
        eprintln!("warning: {w}");
    }
    if let Some(out) = &a.card {
        let text = export::opensees_py(&file, &c, &[row], 1);
        dem::output::write_atomic(out, text.as_bytes())?;
        println!("  OpenSees card -> {}", out.display());
    }
    Ok(())
}
