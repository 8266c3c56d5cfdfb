//! How well a predicted force history matches a measured one.
//!
//! - NRMSE: root-mean-square force error over the peak-to-peak range of the measured force;
//! - peak error per cycle: (F_model - F_data)/|F_data| of the largest positive and the largest
//!   negative force in each cycle;
//! - energy error per cycle: relative error of the loop area (energy dissipated per cycle,
//!   trapezoidal integral of F du over the cycle).

use crate::data::Case;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Metrics {
    pub nrmse: f64,
    /// Per cycle: relative error of the positive and of the negative peak.
    pub peak_error_pos: Vec<f64>,
    pub peak_error_neg: Vec<f64>,
    /// Per cycle: relative error of the energy dissipated.
    pub energy_error: Vec<f64>,
    /// Per cycle: measured peak forces (kN) and energies (J), for the tables.
    pub data_peak_pos_kn: Vec<f64>,
    pub data_peak_neg_kn: Vec<f64>,
    pub data_energy_j: Vec<f64>,
}

impl Metrics {
    pub fn max_abs_energy_error(&self) -> f64 {
        self.energy_error.iter().fold(0.0, |a, e| a.max(e.abs()))
    }
}

pub fn nrmse(model: &[f64], data: &[f64]) -> f64 {
    let n = data.len().max(1) as f64;
    let rms = (model
        .iter()
        .zip(data)
        .map(|(m, d)| (m - d).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    let (lo, hi) = data
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let range = hi - lo;
    if range > 0.0 {
        rms / range
    } else {
        f64::INFINITY
    }
}

/// Energy dissipated in each cycle (J): trapezoidal integral of F du over the cycle's samples.
pub fn energy_per_cycle(case: &Case, f: &[f64]) -> Vec<f64> {
    let cycles = case.cycles.max(1);
    let mut e = vec![0.0; cycles as usize];
    for k in 1..case.u.len() {
        let c = case.cycle[k].clamp(1, cycles) as usize - 1;
        e[c] += 0.5 * (f[k] + f[k - 1]) * (case.u[k] - case.u[k - 1]);
    }
    e
}

fn peaks_per_cycle(case: &Case, f: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let cycles = case.cycles.max(1);
    let n = cycles as usize;
    let (mut hi, mut lo) = (vec![f64::NEG_INFINITY; n], vec![f64::INFINITY; n]);
    for (k, &x) in f.iter().enumerate() {
        let c = case.cycle[k].clamp(1, cycles) as usize - 1;
        hi[c] = hi[c].max(x);
        lo[c] = lo[c].min(x);
    }
    (hi, lo)
}

fn rel(m: f64, d: f64) -> f64 {
    if d.abs() > 0.0 {
        (m - d) / d.abs()
    } else {
        0.0
    }
}

pub fn compare(case: &Case, model: &[f64]) -> Metrics {
    let (dh, dl) = peaks_per_cycle(case, &case.f);
    let (mh, ml) = peaks_per_cycle(case, model);
    let de = energy_per_cycle(case, &case.f);
    let me = energy_per_cycle(case, model);
    Metrics {
        nrmse: nrmse(model, &case.f),
        peak_error_pos: mh.iter().zip(&dh).map(|(m, d)| rel(*m, *d)).collect(),
        peak_error_neg: ml.iter().zip(&dl).map(|(m, d)| rel(*m, *d)).collect(),
        energy_error: me.iter().zip(&de).map(|(m, d)| rel(*m, *d)).collect(),
        data_peak_pos_kn: dh.iter().map(|v| v / 1e3).collect(),
        data_peak_neg_kn: dl.iter().map(|v| v / 1e3).collect(),
        data_energy_j: de,
    }
}
