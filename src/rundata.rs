//! A finished `simulate` run read back from its directory (run.json, trace.csv, zones.csv,
//! measure.csv) with the per-cycle quantities the reports compare.

use std::path::{Path, PathBuf};

/// A CSV file as named numeric columns.
pub struct Table {
    pub header: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl Table {
    pub fn read(path: &Path) -> Result<Table, String> {
        let mut r = csv::Reader::from_path(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let header: Vec<String> = r
            .headers()
            .map_err(|e| format!("{}: {e}", path.display()))?
            .iter()
            .map(String::from)
            .collect();
        let mut rows = Vec::new();
        for (k, rec) in r.records().enumerate() {
            let rec = rec.map_err(|e| format!("{}: row {}: {e}", path.display(), k + 2))?;
            rows.push(
                rec.iter()
                    .map(|v| {
                        if v.is_empty() {
                            f64::NAN
                        } else {
                            v.parse().unwrap_or(f64::NAN)
                        }
                    })
                    .collect(),
            );
        }
        Ok(Table { header, rows })
    }

    pub fn col(&self, name: &str) -> Result<Vec<f64>, String> {
        let k = self
            .header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| format!("column `{name}` missing"))?;
        Ok(self
            .rows
            .iter()
            .map(|r| r.get(k).copied().unwrap_or(f64::NAN))
            .collect())
    }
}

pub struct Run {
    pub dir: PathBuf,
    pub name: String,
    /// run.json as the run contract types it.
    pub summary: contract::RunSummary,
    /// run.json whole (the full scene for the ladder's comparison of scenes).
    pub json: serde_json::Value,
    pub trace: Table,
    /// zones.csv; None for a run of another engine (`import-liggghts`), which keeps none.
    pub zones: Option<Table>,
    pub measure: Option<Table>,
}

impl Run {
    pub fn read(dir: &Path) -> Result<Run, String> {
        let text = std::fs::read_to_string(dir.join("run.json"))
            .map_err(|e| format!("{}: {e} (not a finished simulate run)", dir.display()))?;
        let json: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| format!("{}/run.json: {e}", dir.display()))?;
        let summary: contract::RunSummary = serde_json::from_value(json.clone())
            .map_err(|e| format!("{}/run.json: {e}", dir.display()))?;
        let measure = dir.join("measure.csv");
        let zones = dir.join("zones.csv");
        let imported = summary.engine.as_deref().is_some_and(|e| e != "psd");
        Ok(Run {
            summary,
            name: run_name(dir),
            trace: Table::read(&dir.join("trace.csv"))?,
            zones: if imported && !zones.is_file() {
                None
            } else {
                Some(Table::read(&zones)?)
            },
            measure: if measure.is_file() {
                Some(Table::read(&measure)?)
            } else {
                None
            },
            dir: dir.to_path_buf(),
            json,
        })
    }

    pub fn configuration(&self) -> &str {
        &self.summary.configuration
    }

    pub fn shape(&self) -> &str {
        &self.summary.scene.grains.shape
    }

    /// Smallest grain radius (mm): the resolution (2 mm is the reference's K = 1).
    pub fn r_min_mm(&self) -> f64 {
        self.summary.scene.grains.radius_min_mm
    }

    /// Loading cycles (at least 1).
    pub fn cycles(&self) -> usize {
        (self.summary.cycles as usize).max(1)
    }

    /// (cycle, max kN, min kN) as run.json reports them.
    pub fn peaks(&self) -> Vec<(u32, f64, f64)> {
        self.summary
            .peak_force_kn
            .iter()
            .map(|c| (c.cycle, c.max_kn, c.min_kn))
            .collect()
    }

    /// F+ (kN) of each cycle.
    pub fn peaks_pos(&self) -> Vec<f64> {
        self.peaks().iter().map(|c| c.1).collect()
    }

    /// The piston force of each sample (kN): averaged over the sample interval where the
    /// trace has it (`force_avg_kn`, which does not alias the grain-scale chatter), else the
    /// instantaneous `force_kn` (runs before 2026-12-16).
    pub fn force_kn(&self) -> Result<Vec<f64>, String> {
        self.trace
            .col("force_avg_kn")
            .or_else(|_| self.trace.col("force_kn"))
    }

    /// Cycle index (from 0) of each trace sample (`contract::cycle_of`).
    pub fn cycle_of_samples(&self) -> Result<Vec<usize>, String> {
        let (f, n) = (self.summary.freq_hz, self.cycles() as u32);
        Ok(self
            .trace
            .col("t_s")?
            .iter()
            .map(|&t| contract::cycle_of(t, f, n))
            .collect())
    }

    /// Input work per cycle (J): the energy the damper took in over each cycle, the input
    /// work at the last sample of each cycle differenced (a cycle the trace does not reach
    /// took in nothing).
    pub fn energy_per_cycle(&self) -> Result<Vec<f64>, String> {
        let w = self.trace.col("w_in_j")?;
        let cyc = self.cycle_of_samples()?;
        let mut end = vec![f64::NAN; self.cycles()];
        for (k, w) in cyc.iter().zip(&w) {
            end[*k] = *w;
        }
        let mut start = 0.0;
        let mut out = Vec::with_capacity(end.len());
        for e in end {
            let e = if e.is_nan() { start } else { e };
            out.push(e - start);
            start = e;
        }
        Ok(out)
    }
}

/// (p in MPa, F+ in kN) of every base-configuration run at amplitude `u0_mm`, in cycle
/// `cycle` (from 0; past a run's last cycle: its last), in the order of `runs`.
pub fn peak_vs_p(runs: &[Run], u0_mm: f64, cycle: usize) -> Vec<(f64, f64)> {
    runs.iter()
        .filter(|r| r.configuration() == "base" && (r.summary.u0_mm - u0_mm).abs() < 1e-6)
        .filter_map(|r| {
            let p = r.peaks();
            let c = cycle.min(p.len().checked_sub(1)?);
            Some((r.summary.pressure_mpa, p[c].1))
        })
        .collect()
}

/// A readable name: the last two path components (set/run).
pub fn run_name(dir: &Path) -> String {
    let parts: Vec<String> = dir
        .components()
        .rev()
        .take(2)
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    parts.into_iter().rev().collect::<Vec<_>>().join("/")
}

/// The directories at or below `root` (at most `max_depth` levels down, links followed) that
/// hold a file named `marker`, sorted; below a directory that holds it the search stops.
pub fn dirs_with(root: &Path, marker: &str, max_depth: usize) -> Result<Vec<PathBuf>, String> {
    let mut found = Vec::new();
    let mut stack = vec![(root.to_path_buf(), 0)];
    while let Some((d, depth)) = stack.pop() {
        if d.join(marker).is_file() {
            found.push(d);
        } else if depth < max_depth {
            for e in std::fs::read_dir(&d)
                .map_err(|e| format!("{}: {e}", d.display()))?
                .flatten()
            {
                if e.path().is_dir() {
                    stack.push((e.path(), depth + 1));
                }
            }
        }
    }
    found.sort();
    Ok(found)
}

/// Run directories under each input (an input with run.json is one run; a folder of runs is
/// searched two levels deep), sorted.
pub fn expand(inputs: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    let mut out = Vec::new();
    for p in inputs {
        if p.join("run.json").is_file() {
            out.push(p.clone());
            continue;
        }
        if !p.is_dir() {
            return Err(format!(
                "{}: not a run directory (no run.json)",
                p.display()
            ));
        }
        let found = dirs_with(p, "run.json", 2)?;
        if found.is_empty() {
            return Err(format!(
                "{}: no finished runs (run.json) in it",
                p.display()
            ));
        }
        out.extend(found);
    }
    Ok(out)
}

/// A table cell for a run's energy-ledger closure: the number, or what a run of another engine
/// (which keeps no ledger) has instead.
pub fn closure_cell(closure: Option<f64>) -> String {
    match closure {
        Some(c) => format!("{c:.1e}"),
        None => "no ledger".into(),
    }
}
