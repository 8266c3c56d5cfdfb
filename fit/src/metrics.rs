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

/// The force NRMSE between replicate runs (the same damper, other seeds): the largest over
/// every pair (a, b) of `nrmse(b, a)` on their common samples (the runs share the sample
/// times; a shorter one limits the pair). None with fewer than two runs. It is the DEM's own
/// scatter: how far one seed's force history is from another's.
pub fn seed_nrmse(forces: &[&[f64]]) -> Option<f64> {
    let mut worst: Option<f64> = None;
    for (i, a) in forces.iter().enumerate() {
        for b in &forces[i + 1..] {
            let n = a.len().min(b.len());
            let e = nrmse(&b[..n], &a[..n]);
            worst = Some(worst.map_or(e, |w| w.max(e)));
        }
    }
    worst
}

/// The least noise floor: the sample-to-sample chatter of a DEM force history is about 0.02
/// of its range, and cycle 2 against cycle 3 of one run differ by 0.03-0.06 (issue 14).
pub const FLOOR_MIN: f64 = 0.03;
/// How many times the seed-to-seed NRMSE a law may miss one seed by: the law is fitted to one
/// seed and judged on it, and one seed lies this far from another already.
pub const FLOOR_FACTOR: f64 = 1.5;

/// The noise floor of a law's force NRMSE on a case whose replicates scatter by `seed_nrmse`:
/// max(FLOOR_MIN, FLOOR_FACTOR x seed_nrmse). A law within it follows the DEM as closely as the
/// DEM follows itself.
pub fn noise_floor(seed_nrmse: f64) -> f64 {
    FLOOR_MIN.max(FLOOR_FACTOR * seed_nrmse)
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Three "seeds" of a sinusoid of range 2, offset by 0, 0.1 and -0.05: NRMSE of a pair is
    /// |offset difference| / 2, so the largest pair (0.1 against -0.05) gives 0.075 and the
    /// floor 1.5 x 0.075; nearly identical seeds leave the floor at its least, 0.03; one run
    /// has no scatter.
    #[test]
    fn seed_nrmse_is_the_worst_pair_and_the_floor_has_a_least_value() {
        let wave =
            |off: f64| -> Vec<f64> { (0..1000).map(|i| (i as f64 * 0.01).sin() + off).collect() };
        let (a, b, c) = (wave(0.0), wave(0.1), wave(-0.05));
        let s = seed_nrmse(&[&a, &b, &c]).unwrap();
        let range = {
            let (lo, hi) = b
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
                    (l.min(x), h.max(x))
                });
            hi - lo
        };
        assert!((s - 0.15 / range).abs() < 1e-9, "{s}");
        assert!((noise_floor(s) - 1.5 * s).abs() < 1e-12);
        let twin = wave(0.001);
        let s = seed_nrmse(&[&a, &twin[..500]]).unwrap();
        assert!(s < 0.001 && noise_floor(s) == FLOOR_MIN, "{s}");
        assert!(seed_nrmse(&[&a]).is_none());
    }
}
