//! The run contract: the files a `psd-fit simulate` run writes and every reader reads
//! (run.json, trace.csv), typed in one place. The engine (`dem`) writes them; the fitting layer
//! (`fit`) and the command line read them, and `fit` does so without depending on the engine.
//!
//! Units are those of the files and are in the field names (mm, MPa, kN, J, s, Hz); programs
//! convert to SI at this edge. Field and column names are a contract with scripts: add, never
//! rename (an older run lacks the newer fields: they are `Option`s or have defaults).

use serde::{Deserialize, Serialize};
use std::path::Path;

/// The three contact classes the dissipation is split into, as zones.csv names its columns
/// (`{class}_{slip|dashpot|strain}_j`). run.json's `dissipation_by_class_j` spells the third
/// `grain_housing_and_plates` ([`ClassSplit`]); both spellings are in committed files.
pub const CLASS_NAMES: [&str; 3] = ["grain_grain", "grain_piston", "grain_housing_plates"];

/// Slip plus dashpot work by contact class (J), run.json's `dissipation_by_class_j`.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ClassSplit {
    pub grain_grain: f64,
    pub grain_piston: f64,
    pub grain_housing_and_plates: f64,
}

/// One row of trace.csv: the piston, the plates, the housing and the energy ledger at one
/// sample time.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TraceRow {
    pub t_s: f64,
    pub u_mm: f64,
    pub v_m_s: f64,
    pub force_kn: f64,
    /// The piston force averaged over the steps nearest this sample (a window of one sample
    /// interval centred on it; the first and last windows are cut at the run's ends): the
    /// instantaneous `force_kn` aliases the grain-scale chatter. Runs before 2026-12-16 lack
    /// it ([`Trace::averaged`] says which).
    #[serde(default)]
    pub force_avg_kn: f64,
    pub z_plate_bottom_mm: f64,
    pub z_plate_top_mm: f64,
    pub p_bottom_mpa: f64,
    pub p_top_mpa: f64,
    /// The housing's radial stress; None where the engine does not measure it (a LIGGGHTS
    /// run's `zcylinder` wall reports no force).
    pub housing_radial_mpa: Option<f64>,
    pub w_piston_j: f64,
    pub w_plate_bottom_j: f64,
    pub w_plate_top_j: f64,
    pub w_housing_j: f64,
    pub w_in_j: f64,
    pub e_kinetic_j: f64,
    /// psd's energy ledger (stored strain energy, slip and dashpot work, the closure residual
    /// and its ratio to the input work); None in a run of another engine, which keeps no
    /// ledger (`psd-fit import-liggghts`).
    pub e_strain_j: Option<f64>,
    pub e_slip_j: Option<f64>,
    pub e_dashpot_j: Option<f64>,
    pub residual_j: Option<f64>,
    pub closure: Option<f64>,
}

/// trace.csv read back.
pub struct Trace {
    pub rows: Vec<TraceRow>,
    /// Whether the file has `force_avg_kn` (else it reads as 0 and `force_kn` is the force).
    pub averaged: bool,
}

impl Trace {
    pub fn read(path: &Path) -> Result<Trace, String> {
        let p = path.display().to_string();
        let mut rd = csv::Reader::from_path(path).map_err(|e| format!("{p}: {e}"))?;
        let averaged = rd
            .headers()
            .map_err(|e| format!("{p}: {e}"))?
            .iter()
            .any(|h| h == "force_avg_kn");
        let rows = rd
            .deserialize()
            .enumerate()
            .map(|(k, r)| r.map_err(|e| format!("{p}: row {}: {e}", k + 1)))
            .collect::<Result<Vec<TraceRow>, String>>()?;
        Ok(Trace { rows, averaged })
    }

    /// The force of each sample (kN): the interval average where the run has it.
    pub fn force_kn(&self) -> impl Iterator<Item = f64> + '_ {
        self.rows.iter().map(|r| {
            if self.averaged {
                r.force_avg_kn
            } else {
                r.force_kn
            }
        })
    }
}

/// The extreme piston forces of one loading cycle (kN), run.json's `peak_force_kn`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CyclePeak {
    /// From 1.
    pub cycle: u32,
    pub max_kn: f64,
    pub min_kn: f64,
}

impl CyclePeak {
    /// A cycle not reached yet. Its bounds are the finite extremes, not infinities: JSON has
    /// no infinity, and a checkpoint written before the last cycle must read back.
    pub fn unreached(cycle: u32) -> Self {
        CyclePeak {
            cycle,
            max_kn: f64::MIN,
            min_kn: f64::MAX,
        }
    }
}

/// The loading cycle (from 0) a sample at time t_s (from the start of loading) falls in, for a
/// sinusoid of `freq_hz` with `cycles` cycles: cycle k holds k/f <= t < (k + 1)/f, and the
/// run's last sample (t = cycles / f) closes the last cycle.
pub fn cycle_of(t_s: f64, freq_hz: f64, cycles: u32) -> usize {
    ((t_s * freq_hz) as usize).min(cycles.max(1) as usize - 1)
}

/// One body of the piston, as the scene gives it.
#[derive(Clone, Debug, Deserialize)]
pub struct Body {
    pub kind: String,
    /// A sphere's radius (mm).
    pub radius_mm: Option<f64>,
}

#[derive(Clone, Debug, Deserialize)]
pub struct Piston {
    pub bodies: Vec<Body>,
}

#[derive(Clone, Debug, Deserialize)]
pub struct Grains {
    #[serde(default = "sphere")]
    pub shape: String,
    pub radius_min_mm: f64,
    pub radius_max_mm: f64,
}

fn sphere() -> String {
    "sphere".into()
}

/// What readers take from the scene run.json embeds.
#[derive(Clone, Debug, Deserialize)]
pub struct SceneView {
    pub piston: Piston,
    pub grains: Grains,
}

/// run.json read back: the fields readers use (the engine writes more).
#[derive(Clone, Debug, Deserialize)]
pub struct RunSummary {
    pub version: String,
    /// The command that started the run, then each resume.
    pub command: String,
    pub configuration: String,
    /// The seed of the sample's random fill.
    pub seed: u64,
    pub pressure_mpa: f64,
    pub u0_mm: f64,
    pub freq_hz: f64,
    pub cycles: f64,
    pub grains: usize,
    /// Preparation and loading steps.
    pub steps: u64,
    pub wall_s: f64,
    /// The energy ledger's closure; None (null) for a run of another engine.
    pub energy_closure: Option<f64>,
    /// The engine that made the run: None for psd (runs before the field), "liggghts" for
    /// an imported one.
    #[serde(default)]
    pub engine: Option<String>,
    pub peak_force_kn: Vec<CyclePeak>,
    /// The piston's sphere radius (mm) when the piston is one sphere; runs before 2026-12-16
    /// lack the field ([`RunSummary::sphere_radius_mm`] reads the scene then).
    #[serde(default)]
    pub sphere_radius_mm: Option<f64>,
    pub preparation: PreparationView,
    pub scene: SceneView,
}

/// The sample's state after preparation, run.json's `preparation` (the fields before
/// 2026-12-16 and the isotropic state's, which older runs lack).
#[derive(Clone, Debug, Deserialize)]
pub struct PreparationView {
    pub porosity_final: f64,
    pub pressure_bottom_mpa: f64,
    pub pressure_top_mpa: f64,
    pub housing_radial_mpa: f64,
    pub servo_converged: bool,
    #[serde(default)]
    pub consolidation: Option<String>,
    /// Mean grain-grain contacts per grain.
    #[serde(default)]
    pub coordination: Option<f64>,
    #[serde(default)]
    pub state_reached: Option<bool>,
}

impl RunSummary {
    pub fn read(dir: &Path) -> Result<RunSummary, String> {
        let d = dir.display();
        let bytes = std::fs::read(dir.join("run.json"))
            .map_err(|e| format!("{d}/run.json: {e} (is this a finished simulate run?)"))?;
        serde_json::from_slice(&bytes).map_err(|e| format!("{d}/run.json: {e}"))
    }

    /// The sphere radius R (mm) of a one-sphere piston; None for any other piston.
    pub fn sphere_radius_mm(&self) -> Option<f64> {
        self.sphere_radius_mm
            .or_else(|| one_sphere(&self.scene.piston.bodies))
    }
}

/// R (mm) when the bodies are one sphere.
pub fn one_sphere(bodies: &[Body]) -> Option<f64> {
    match bodies {
        [b] if b.kind == "sphere" => b.radius_mm,
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Samples at the cycle boundaries of a 3-cycle, 20 Hz run: each boundary opens the next
    /// cycle, and the last sample closes the third.
    #[test]
    fn cycle_boundaries() {
        let f = 20.0;
        assert_eq!(cycle_of(0.0, f, 3), 0);
        assert_eq!(cycle_of(0.049, f, 3), 0);
        assert_eq!(cycle_of(0.05, f, 3), 1);
        assert_eq!(cycle_of(0.149, f, 3), 2);
        assert_eq!(cycle_of(0.15, f, 3), 2);
        assert_eq!(cycle_of(0.5, f, 0), 0);
    }

    /// An old run.json (no `sphere_radius_mm`) gives R from its scene; a two-sphere piston
    /// has none.
    #[test]
    fn sphere_radius_from_old_and_new_files() {
        let json = |extra: &str, bodies: &str| {
            format!(
                r#"{{"version": "0.1.0", "command": "c", "configuration": "base", "seed": 1,
                "pressure_mpa": 1.0, "u0_mm": 60.0, "freq_hz": 20.0, "cycles": 3,
                "grains": 10, "steps": 100, "wall_s": 1.0, "energy_closure": 1e-4, "peak_force_kn": [],
                "preparation": {{"porosity_final": 0.4, "pressure_bottom_mpa": 1.0,
                "pressure_top_mpa": 1.0, "housing_radial_mpa": 0.4, "servo_converged": true}},
                {extra} "scene": {{"piston": {{"bodies": {bodies}}},
                "grains": {{"radius_min_mm": 3.0, "radius_max_mm": 6.0}}}}}}"#
            )
        };
        let one = r#"[{"kind": "sphere", "radius_mm": 30.0, "offset_mm": 0.0}]"#;
        let two =
            r#"[{"kind": "sphere", "radius_mm": 30.0}, {"kind": "sphere", "radius_mm": 30.0}]"#;
        let old: RunSummary = serde_json::from_str(&json("", one)).unwrap();
        assert_eq!(old.sphere_radius_mm(), Some(30.0));
        assert_eq!(old.scene.grains.shape, "sphere");
        let new: RunSummary =
            serde_json::from_str(&json(r#""sphere_radius_mm": 25.0,"#, one)).unwrap();
        assert_eq!(new.sphere_radius_mm(), Some(25.0));
        let pair: RunSummary = serde_json::from_str(&json("", two)).unwrap();
        assert_eq!(pair.sphere_radius_mm(), None);
    }
}
