//! law.json: what a calibration writes and every law reader (predict, export, design, check,
//! serve-opensees, report) reads. The schema is versioned (`LAW_VERSION`); `from_json` refuses
//! another version and a law or validity envelope outside its physical ranges.

use crate::law::{Conditions, DamperLaw};
use crate::metrics::Metrics;
use serde::{Deserialize, Serialize};

pub const LAW_VERSION: u32 = 1;

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Parameter {
    pub name: String,
    pub value: f64,
    pub unit: String,
    /// Standard error from the Jacobian (None: held fixed or not identifiable).
    pub std_error: Option<f64>,
    pub identified: bool,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Range {
    pub min: f64,
    pub max: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Validity {
    pub pressure_mpa: Range,
    pub u0_mm: Range,
    pub radius_mm: Range,
    pub freq_hz: Option<Range>,
    pub cycles: Range,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Provenance {
    pub name: String,
    pub kind: String,
    pub source: String,
    pub pressure_mpa: f64,
    pub u0_mm: f64,
    pub radius_mm: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CaseReport {
    pub name: String,
    /// "train", "held_out" (left out of the fit), "extrapolate_p" (fitted on p <= 3 MPa),
    /// "extrapolate_u0" (fitted on the smallest stroke), "peak" (a published peak force),
    /// "reference" (scored, never fitted: `calibrate --reference`) or "seed" (a replicate of a
    /// fitted case, scored, never fitted: `calibrate --seeds`).
    pub set: String,
    pub pressure_mpa: f64,
    pub u0_mm: f64,
    pub metrics: Metrics,
    /// The NRMSE this case is held to where replicates of it were given (`calibrate --seeds`):
    /// `metrics::noise_floor` of the force NRMSE between the case and its replicates.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_floor: Option<f64>,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Correlations {
    pub names: Vec<String>,
    pub matrix: Vec<Vec<f64>>,
}

/// Everything law.json holds.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct LawFile {
    pub law_version: u32,
    pub psd_version: String,
    pub equations: String,
    pub law: DamperLaw,
    pub parameters: Vec<Parameter>,
    pub correlations: Option<Correlations>,
    pub validity: Validity,
    pub provenance: Vec<Provenance>,
    pub cases: Vec<CaseReport>,
    pub warnings: Vec<String>,
    /// The law family fitted (`calibrate --law`).
    #[serde(default)]
    pub family: String,
    /// The variants table (`calibrate --variants`): every family's held-out errors.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub variants: Vec<crate::validation::VariantRow>,
}

pub const EQUATIONS: &str = "F = Q Phi_u(|u|/R) M z + c v [N], Q = Pi_SD p_ref R^2 (p / p_ref)^alpha; \
Phi_u Bernstein in |u|/(R x_max), Phi_u(0) = 1, nondecreasing (phi_toward where u z < 0, if given); \
u_y dz/du = 1 - nu |z|^n (gamma + beta sgn(du z)), gamma = 1 - beta, u_y = (u_y/R) R; \
nu = 1 + dnu eps, eps = (1/R) integral Phi_u z du; memory M = 1 + g exp(-s / (l_v R)), \
s = integral |du| (travel), or with virgin_far_side_over_r M = 1 + g e y (territory: \
fit/src/law.rs), g = a_v (p / p_ref)^-kappa; u, F positive together; SI units";

impl LawFile {
    pub fn from_json(text: &str, origin: &str) -> Result<LawFile, String> {
        let f: LawFile = serde_json::from_str(text).map_err(|e| format!("{origin}: {e}"))?;
        if f.law_version != LAW_VERSION {
            return Err(format!(
                "{origin}: law_version = {}: this psd reads version {LAW_VERSION}",
                f.law_version
            ));
        }
        f.law.validate().map_err(|e| format!("{origin}: {e}"))?;
        let v = &f.validity;
        for (name, r, lo, hi) in [
            ("pressure_mpa", &v.pressure_mpa, 1e-3, 1e3),
            ("u0_mm", &v.u0_mm, 1e-3, 1e4),
            ("radius_mm", &v.radius_mm, 1e-2, 1e4),
            ("cycles", &v.cycles, 1.0, 1e4),
        ] {
            if !(r.min.is_finite()
                && r.max.is_finite()
                && lo <= r.min
                && r.min <= r.max
                && r.max <= hi)
            {
                return Err(format!(
                    "{origin}: validity.{name} = [{}, {}]: give min <= max within [{lo}, {hi}]",
                    r.min, r.max
                ));
            }
        }
        Ok(f)
    }

    /// Warnings for conditions outside the data the law was fitted on.
    pub fn envelope_warnings(
        &self,
        c: &Conditions,
        u0: f64,
        freq: Option<f64>,
        cycles: u32,
    ) -> Vec<String> {
        let v = &self.validity;
        let mut w = Vec::new();
        let mut check = |name: &str, x: f64, r: &Range| {
            if x < r.min * (1.0 - 1e-9) || x > r.max * (1.0 + 1e-9) {
                w.push(format!(
                    "{name} = {x} is outside the calibrated range [{}, {}]: the law extrapolates",
                    r.min, r.max
                ));
            }
        };
        check("pressure_mpa", c.pressure / 1e6, &v.pressure_mpa);
        check("u0_mm", u0 * 1e3, &v.u0_mm);
        check("radius_mm", c.radius * 1e3, &v.radius_mm);
        check("cycles", cycles as f64, &v.cycles);
        if let (Some(f), Some(r)) = (freq, &v.freq_hz) {
            check("freq_hz", f, r);
        }
        w
    }
}
