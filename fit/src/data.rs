//! Calibration data: force-displacement loops (from DEM runs, digitized experiments or the
//! synthetic generator) and published peak forces.
//!
//! Digitized loop CSV (documented in data/README.md): comment lines `# key = value` give
//! `pressure_mpa` (required), `radius_mm` (default 30), `freq_hz`, `source`; the columns are
//! `u_mm` and `force_kn` (required), `cycle` and `t_s` (optional; t_s must increase).

use crate::law::Conditions;
use serde::{Deserialize, Serialize};
use std::path::Path;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CaseKind {
    Dem,
    Digitized,
    Synthetic,
}

/// One loading history with its measured force.
#[derive(Clone, Debug, Serialize)]
pub struct Case {
    pub name: String,
    pub kind: CaseKind,
    /// Where the data came from (path, command, version, paper).
    pub source: String,
    pub conditions: Conditions,
    /// Stroke amplitude (m).
    pub u0: f64,
    pub freq: Option<f64>,
    pub cycles: u32,
    pub t: Vec<f64>,
    pub u: Vec<f64>,
    pub v: Vec<f64>,
    /// Force (N).
    pub f: Vec<f64>,
    /// Cycle number of each sample, from 1.
    pub cycle: Vec<u32>,
}

/// Most cycles one loop may hold (a value beyond it is an error in the file, and the per-cycle
/// metrics allocate one entry a cycle).
pub const MAX_CYCLES: u32 = 10_000;

/// A published peak force at (p, u0, R).
#[derive(Clone, Debug, Serialize)]
pub struct Peak {
    pub conditions: Conditions,
    pub u0: f64,
    /// Peak force (N).
    pub force: f64,
    pub source: String,
}

/// The four published peaks (reference section 4), embedded so calibrate always has them.
pub const PUBLISHED_PEAKS: &str = include_str!("../../data/published/peaks.csv");

fn field(headers: &csv::StringRecord, name: &str) -> Option<usize> {
    headers.iter().position(|h| h.trim() == name)
}

fn number(s: &str, what: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{what} = \"{s}\": not a number"))?;
    if !v.is_finite() {
        return Err(format!("{what} = {s}: must be finite"));
    }
    Ok(v)
}

/// `text` without a leading UTF-8 byte-order mark (spreadsheets write one; it is not data).
pub fn without_bom(text: &str) -> &str {
    text.strip_prefix('\u{feff}').unwrap_or(text)
}

pub fn parse_peaks(text: &str, origin: &str) -> Result<Vec<Peak>, String> {
    let text = without_bom(text);
    let mut rd = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let h = rd.headers().map_err(|e| format!("{origin}: {e}"))?.clone();
    let col = |n: &str| field(&h, n).ok_or_else(|| format!("{origin}: missing column {n}"));
    let (cp, cu, cf, cr, cs) = (
        col("p_mpa")?,
        col("u0_mm")?,
        col("peak_force_kn")?,
        col("radius_mm")?,
        col("source")?,
    );
    let mut out = Vec::new();
    for (k, r) in rd.records().enumerate() {
        let r = r.map_err(|e| format!("{origin}: row {}: {e}", k + 1))?;
        let at = |c: usize, n: &str| number(&r[c], &format!("{origin}: row {} {n}", k + 1));
        let within = |c: usize, n: &str, lo: f64, hi: f64| {
            let v = at(c, n)?;
            if (lo..=hi).contains(&v) {
                Ok(v)
            } else {
                Err(format!(
                    "{origin}: row {} {n} = {v}: give a value in [{lo}, {hi}]",
                    k + 1
                ))
            }
        };
        out.push(Peak {
            conditions: Conditions {
                pressure: within(cp, "p_mpa", 1e-3, 1e3)? * 1e6,
                radius: within(cr, "radius_mm", 1e-2, 1e4)? * 1e-3,
            },
            u0: within(cu, "u0_mm", 1e-3, 1e4)? * 1e-3,
            force: within(cf, "peak_force_kn", 1e-9, 1e9)? * 1e3,
            source: r[cs].to_string(),
        });
    }
    Ok(out)
}

/// Cycle numbers from upward zero crossings of u (the first cycle starts at the first sample).
fn cycles_from_crossings(u: &[f64]) -> Vec<u32> {
    let mut c = 1;
    let mut out = Vec::with_capacity(u.len());
    let mut armed = false;
    for (k, &x) in u.iter().enumerate() {
        if k > 0 && armed && u[k - 1] < 0.0 && x >= 0.0 {
            c += 1;
            armed = false;
        }
        if x < 0.0 {
            armed = true;
        }
        out.push(c);
    }
    out
}

/// Central-difference velocity (m/s) of a sampled displacement.
/// Velocity (m/s) of a sampled displacement u(t): centred differences, one-sided at the ends,
/// 0 where two samples share a time.
pub fn velocity(t: &[f64], u: &[f64]) -> Vec<f64> {
    let n = u.len();
    (0..n)
        .map(|k| {
            let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
            if b > a && t[b] > t[a] {
                (u[b] - u[a]) / (t[b] - t[a])
            } else {
                0.0
            }
        })
        .collect()
}

/// A displacement history for `predict` (CSV with columns t_s and u_mm; `#` lines are
/// comments): (t in s, u in m), time strictly increasing, at least two rows.
pub fn read_history(path: &Path) -> Result<(Vec<f64>, Vec<f64>), String> {
    let p = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| format!("{p}: {e}"))?;
    let text = without_bom(&text);
    let mut rd = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let h = rd.headers().map_err(|e| format!("{p}: {e}"))?.clone();
    let col = |n: &str| field(&h, n).ok_or_else(|| format!("{p}: missing column {n}"));
    let (ct, cu) = (col("t_s")?, col("u_mm")?);
    let (mut t, mut u) = (Vec::new(), Vec::new());
    for (k, r) in rd.records().enumerate() {
        let r = r.map_err(|e| format!("{p}: row {}: {e}", k + 1))?;
        let tv = number(&r[ct], &format!("{p}: row {} t_s", k + 1))?;
        if t.last().map(|&l| tv <= l).unwrap_or(false) {
            return Err(format!("{p}: row {} t_s = {tv}: time must increase", k + 1));
        }
        t.push(tv);
        u.push(number(&r[cu], &format!("{p}: row {} u_mm", k + 1))? * 1e-3);
    }
    if t.len() < 2 {
        return Err(format!("{p}: the history needs at least 2 rows"));
    }
    Ok((t, u))
}

/// A digitized (or any tabulated) loop CSV.
pub fn read_loop_csv(path: &Path) -> Result<Case, String> {
    let p = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| format!("{p}: {e}"))?;
    let text = without_bom(&text);
    let mut meta = std::collections::BTreeMap::new();
    for (n, line) in text.lines().enumerate() {
        if let Some(rest) = line.trim().strip_prefix('#') {
            if let Some((k, v)) = rest.split_once('=') {
                let k = k.trim().to_string();
                if meta.contains_key(&k) {
                    // two values for one condition: which one the loop was measured at is unknown
                    return Err(format!(
                        "{p}: line {}: a second `# {k} = ...` header: give each condition once",
                        n + 1
                    ));
                }
                meta.insert(k, v.trim().to_string());
            }
        }
    }
    let pressure = meta
        .get("pressure_mpa")
        .ok_or_else(|| format!("{p}: missing `# pressure_mpa = ...` header line (MPa)"))
        .and_then(|v| number(v, &format!("{p}: pressure_mpa")))?;
    if pressure <= 0.0 {
        return Err(format!("{p}: pressure_mpa = {pressure}: must be > 0 (MPa)"));
    }
    let radius_mm = match meta.get("radius_mm") {
        Some(v) => number(v, &format!("{p}: radius_mm"))?,
        None => 30.0,
    };
    if radius_mm <= 0.0 {
        return Err(format!("{p}: radius_mm = {radius_mm}: must be > 0"));
    }
    let freq = match meta.get("freq_hz") {
        Some(v) => Some(number(v, &format!("{p}: freq_hz"))?).filter(|f| *f > 0.0),
        None => None,
    };
    let mut rd = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let h = rd.headers().map_err(|e| format!("{p}: {e}"))?.clone();
    for (bad, good) in [
        ("force_n", "force_kn"),
        ("u_m", "u_mm"),
        ("force_mn", "force_kn"),
    ] {
        if field(&h, bad).is_some() {
            return Err(format!(
                "{p}: column {bad}: give the force in kN as `{good}`"
            ));
        }
    }
    let cu = field(&h, "u_mm").ok_or_else(|| format!("{p}: missing column u_mm (mm)"))?;
    let cf = field(&h, "force_kn").ok_or_else(|| format!("{p}: missing column force_kn (kN)"))?;
    let (cc, ct) = (field(&h, "cycle"), field(&h, "t_s"));
    let (mut u, mut f, mut cyc, mut t) = (vec![], vec![], vec![], vec![]);
    for (k, r) in rd.records().enumerate() {
        let r = r.map_err(|e| format!("{p}: row {}: {e}", k + 1))?;
        let row = |c: usize, n: &str| number(&r[c], &format!("{p}: row {} {n}", k + 1));
        u.push(row(cu, "u_mm")? * 1e-3);
        f.push(row(cf, "force_kn")? * 1e3);
        if let Some(c) = cc {
            let v = row(c, "cycle")?;
            if v < 1.0 || v.fract() != 0.0 || v > MAX_CYCLES as f64 {
                return Err(format!(
                    "{p}: row {} cycle = {v}: cycles count from 1 to {MAX_CYCLES}",
                    k + 1
                ));
            }
            cyc.push(v as u32);
        }
        if let Some(c) = ct {
            let v = row(c, "t_s")?;
            if let Some(&last) = t.last() {
                if v <= last {
                    return Err(format!("{p}: row {} t_s = {v}: time must increase", k + 1));
                }
            }
            t.push(v);
        }
    }
    if u.len() < 10 {
        return Err(format!(
            "{p}: {} rows: a loop needs at least 10 samples",
            u.len()
        ));
    }
    if cyc.is_empty() {
        cyc = cycles_from_crossings(&u);
    }
    if t.is_empty() {
        t = (0..u.len()).map(|k| k as f64).collect();
    }
    let v = velocity(&t, &u);
    let u0 = u.iter().fold(0.0f64, |a, &x| a.max(x.abs()));
    Ok(Case {
        name: path
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_else(|| p.clone()),
        kind: CaseKind::Digitized,
        source: meta.get("source").cloned().unwrap_or_else(|| p.clone()),
        conditions: Conditions {
            pressure: pressure * 1e6,
            radius: radius_mm * 1e-3,
        },
        u0,
        freq,
        cycles: *cyc.iter().max().unwrap(),
        t,
        u,
        v,
        f,
        cycle: cyc,
    })
}

/// A `psd-fit simulate` output directory (run.json + trace.csv, read as the run contract
/// types them).
pub fn read_run_dir(dir: &Path) -> Result<Case, String> {
    let d = dir.display().to_string();
    let run = contract::RunSummary::read(dir)?;
    let radius_mm = run.sphere_radius_mm().ok_or_else(|| {
        format!(
            "{d}: the piston is not one sphere; the law F = Pi p R^2 Phi(u/R) is calibrated \
             for a single sphere of radius R"
        )
    })?;
    let freq = run.freq_hz;
    // the force averaged over each sample interval where the run has it (runs from
    // 2026-12-16 on): the instantaneous force aliases the grain-scale chatter
    let trace = contract::Trace::read(&dir.join("trace.csv"))?;
    let (mut t, mut u, mut v, mut f) = (vec![], vec![], vec![], vec![]);
    for (k, (r, force)) in trace.rows.iter().zip(trace.force_kn()).enumerate() {
        for (x, n) in [
            (r.t_s, "t_s"),
            (r.u_mm, "u_mm"),
            (r.v_m_s, "v_m_s"),
            (force, "force_kn"),
        ] {
            if !x.is_finite() {
                return Err(format!("{d}/trace.csv row {} {n}: must be finite", k + 1));
            }
        }
        t.push(r.t_s);
        u.push(r.u_mm * 1e-3);
        v.push(r.v_m_s);
        f.push(force * 1e3);
    }
    let cycles = run.cycles;
    if !(1.0..=MAX_CYCLES as f64).contains(&cycles) || cycles.fract() != 0.0 {
        return Err(format!(
            "{d}/run.json: cycles = {cycles}: give a whole number of cycles in 1..{MAX_CYCLES}"
        ));
    }
    let cycles = cycles as u32;
    let cycle = t
        .iter()
        .map(|&x| contract::cycle_of(x, freq, cycles) as u32 + 1)
        .collect();
    let name = dir
        .file_name()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| d.clone());
    Ok(Case {
        name,
        kind: CaseKind::Dem,
        source: format!(
            "{d} (psd {} `{}`, configuration {})",
            run.version, run.command, run.configuration
        ),
        conditions: Conditions {
            pressure: run.pressure_mpa * 1e6,
            radius: radius_mm * 1e-3,
        },
        u0: run.u0_mm * 1e-3,
        freq: Some(freq),
        cycles,
        t,
        u,
        v,
        f,
        cycle,
    })
}

impl Case {
    /// Whether `other` is a replicate of this case: the same damper and loading (pressure,
    /// radius, stroke, frequency and cycles, to 1e-9), so that only the DEM's seed may differ.
    pub fn is_replicate_of(&self, other: &Case) -> bool {
        let near = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs();
        near(other.conditions.pressure, self.conditions.pressure)
            && near(other.conditions.radius, self.conditions.radius)
            && near(other.u0, self.u0)
            && other.freq == self.freq
            && other.cycles == self.cycles
    }

    /// A case from a law's own prediction of a sinusoid (tests and the synthetic generator).
    pub fn sinusoid(
        name: &str,
        conditions: Conditions,
        u0: f64,
        freq: f64,
        cycles: u32,
        per_cycle: usize,
    ) -> Case {
        let n = cycles as usize * per_cycle;
        let w = 2.0 * std::f64::consts::PI * freq;
        let t: Vec<f64> = (0..=n)
            .map(|k| k as f64 / (freq * per_cycle as f64))
            .collect();
        let u = t.iter().map(|&x| u0 * (w * x).sin()).collect();
        let v = t.iter().map(|&x| u0 * w * (w * x).cos()).collect();
        let cycle = (0..=n)
            .map(|k| ((k / per_cycle) as u32 + 1).min(cycles))
            .collect();
        Case {
            name: name.into(),
            kind: CaseKind::Synthetic,
            source: "synthetic".into(),
            conditions,
            u0,
            freq: Some(freq),
            cycles,
            t,
            u,
            v,
            f: vec![0.0; n + 1],
            cycle,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn published_peaks_parse() {
        let p = parse_peaks(PUBLISHED_PEAKS, "peaks.csv").unwrap();
        assert_eq!(p.len(), 4);
        assert!((p[0].force - 30e3).abs() < 1.0);
    }

    /// A spreadsheet's byte-order mark before the first header line is not data: the file
    /// reads as without it (it once read as "missing `# pressure_mpa`").
    #[test]
    fn a_byte_order_mark_is_ignored() {
        let rows: String = (0..40)
            .map(|k| {
                let u = 40.0 * (k as f64 * 0.3).sin();
                format!("{u},{}\n", u * 0.5 + 3.0 * (k as f64 * 0.3).cos())
            })
            .collect();
        let plain = format!("# pressure_mpa = 2\nu_mm,force_kn\n{rows}");
        let dir = std::env::temp_dir().join(format!("psd-bom-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (a, b) = (dir.join("plain.csv"), dir.join("bom.csv"));
        std::fs::write(&a, &plain).unwrap();
        std::fs::write(&b, format!("\u{feff}{plain}")).unwrap();
        let (x, y) = (read_loop_csv(&a).unwrap(), read_loop_csv(&b).unwrap());
        assert_eq!(y.conditions.pressure, 2e6);
        assert_eq!((x.u, x.f), (y.u, y.f));
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn crossings_count_cycles() {
        let u: Vec<f64> = (0..=300)
            .map(|k| (k as f64 * 0.0314159 * 2.0).sin())
            .collect();
        let c = cycles_from_crossings(&u);
        assert_eq!(c[0], 1);
        assert_eq!(*c.last().unwrap(), 3);
    }
}
