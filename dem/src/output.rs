//! Run outputs: trace.csv, zones.csv, measure.csv and run.json, each written atomically (to a
//! temporary name, then renamed), run.json last: a directory with a run.json holds a finished run.

use crate::ledger::N_ZONES;
use crate::protocol::RunResult;
use crate::scene::Scene;
use serde::Serialize;
use std::path::{Path, PathBuf};

pub type IoResult<T> = Result<T, String>;

/// Write `bytes` to `path` through a temporary file in the same directory and a rename, so a
/// reader never sees half a file. The temporary file has a name unique to this write (two
/// processes writing the same directory do not share it) and is removed on every error path.
/// A `path` that exists and is not a regular file (a symbolic link, a device such as
/// /dev/null, a directory) is refused: the rename would replace it.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> IoResult<()> {
    write_atomic_with(path, &mut |out| out.write_all(bytes))
}

/// What writes a file's content to the sink it is given (a checkpoint written through to its
/// file, [`write_atomic_with`]).
pub type WriteFn<'a> = dyn FnMut(&mut dyn std::io::Write) -> std::io::Result<()> + 'a;

/// [`write_atomic`] of what `write` writes to the file it is given, which it writes through
/// (nothing of it is held in memory).
pub fn write_atomic_with(path: &Path, write: &mut WriteFn<'_>) -> IoResult<()> {
    let fail = |e: std::io::Error| format!("writing {}: {e}", path.display());
    let name = path
        .file_name()
        .ok_or_else(|| format!("{}: not a file path", path.display()))?
        .to_string_lossy()
        .to_string();
    if let Ok(m) = std::fs::symlink_metadata(path) {
        if !m.file_type().is_file() {
            return Err(format!(
                "{}: exists and is not a regular file (a link, a device or a directory); psd \
                 replaces only regular files: give another path",
                path.display()
            ));
        }
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut tmp = tempfile::Builder::new()
        .prefix(&format!(".{name}."))
        .suffix(".tmp")
        .tempfile_in(&dir)
        .map_err(fail)?;
    // tempfile makes its files owner-only (0600): outputs are for everyone to read
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        tmp.as_file()
            .set_permissions(std::fs::Permissions::from_mode(0o644))
            .map_err(fail)?;
    }
    write(tmp.as_file_mut()).map_err(fail)?;
    tmp.as_file().sync_all().map_err(fail)?;
    tmp.persist(path).map_err(|e| fail(e.error))?;
    Ok(())
}

fn csv_bytes<F: FnOnce(&mut csv::Writer<Vec<u8>>) -> csv::Result<()>>(f: F) -> IoResult<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    f(&mut w).map_err(|e| e.to_string())?;
    w.into_inner().map_err(|e| e.to_string())
}

pub fn trace_csv(r: &RunResult) -> IoResult<Vec<u8>> {
    csv_bytes(|w| {
        for row in &r.trace {
            w.serialize(row)?;
        }
        Ok(())
    })
}

use contract::{ClassSplit, CLASS_NAMES};

pub fn zones_csv(r: &RunResult) -> IoResult<Vec<u8>> {
    csv_bytes(|w| {
        let mut head = vec!["t_s".to_string()];
        for z in 1..=N_ZONES {
            for term in ["slip", "dashpot", "strain"] {
                head.push(format!("zone{z}_{term}_j"));
            }
        }
        for c in CLASS_NAMES {
            for term in ["slip", "dashpot", "strain"] {
                head.push(format!("{c}_{term}_j"));
            }
        }
        w.write_record(&head)?;
        for row in &r.zones {
            let mut rec = vec![row.t_s.to_string()];
            for z in 0..N_ZONES {
                let (s, d, e) = row.energy.zone_totals(z);
                rec.extend([s, d, e].map(|v| v.to_string()));
            }
            for c in 0..CLASS_NAMES.len() {
                let (s, d, e) = row.energy.class_totals(c);
                rec.extend([s, d, e].map(|v| v.to_string()));
            }
            w.write_record(&rec)?;
        }
        Ok(())
    })
}

pub fn measure_csv(r: &RunResult) -> IoResult<Vec<u8>> {
    csv_bytes(|w| {
        w.write_record([
            "t_s", "sphere", "x_mm", "y_mm", "z_mm", "grains", "porosity", "sxx_pa", "syy_pa",
            "szz_pa", "sxy_pa", "syz_pa", "sxz_pa", "dxx_1_s", "dyy_1_s", "dzz_1_s", "dxy_1_s",
            "dyz_1_s", "dxz_1_s",
        ])?;
        for row in &r.measure {
            for (k, (s, c)) in row.samples.iter().zip(&r.resolved.probes).enumerate() {
                let mut rec = vec![
                    row.t_s.to_string(),
                    (k + 1).to_string(),
                    (c.x * 1e3).to_string(),
                    (c.y * 1e3).to_string(),
                    (c.z * 1e3).to_string(),
                    s.grains.to_string(),
                    s.porosity.to_string(),
                ];
                rec.extend(s.stress.iter().map(|v| v.to_string()));
                rec.extend(s.strain_rate.iter().map(|v| v.to_string()));
                w.write_record(&rec)?;
            }
        }
        Ok(())
    })
}

/// The run summary. Field names are a contract with scripts: add, never rename.
#[derive(Serialize)]
pub struct RunJson<'a> {
    pub version: &'static str,
    pub command: String,
    pub configuration: &'a str,
    pub pressure_mpa: f64,
    pub u0_mm: f64,
    pub freq_hz: f64,
    pub cycles: u32,
    pub seed: u64,
    pub grains: usize,
    pub steps: u64,
    pub prep_steps: u64,
    pub loading_steps: u64,
    pub dt_s: f64,
    pub dt_critical_s: f64,
    pub threads: usize,
    pub wall_s: f64,
    pub grain_steps_per_s: f64,
    /// Wall time and speed of the loading stage alone (the preparation's differ: local
    /// damping, growth).
    pub loading_wall_s: f64,
    pub loading_grain_steps_per_s: f64,
    pub energy_closure: f64,
    pub dissipated_j: f64,
    pub input_work_j: f64,
    pub peak_force_kn: &'a [crate::protocol::CyclePeak],
    /// R (mm) when the piston is one sphere (the law's R), else null.
    pub sphere_radius_mm: Option<f64>,
    pub rolling_resistance: bool,
    /// Slip plus dashpot work by contact class (J).
    pub dissipation_by_class_j: ClassSplit,
    pub preparation: &'a crate::protocol::PrepReport,
    pub diagnostics: &'a crate::system::Diagnostics,
    pub memory: Memory,
    pub scene: &'a Scene,
    pub resolved: &'a crate::resolve::Resolved,
}

impl<'a> RunJson<'a> {
    pub fn new(scene: &'a Scene, r: &'a RunResult, command: String, threads: usize) -> Self {
        let steps = r.prep_steps + r.loading_steps;
        RunJson {
            version: env!("CARGO_PKG_VERSION"),
            command,
            configuration: &r.resolved.configuration,
            pressure_mpa: r.resolved.pressure / 1e6,
            u0_mm: r.resolved.amplitude * 1e3,
            freq_hz: r.resolved.frequency,
            cycles: r.resolved.cycles,
            seed: scene.seed,
            grains: r.preparation.grains,
            steps,
            prep_steps: r.prep_steps,
            loading_steps: r.loading_steps,
            dt_s: r.resolved.dt,
            dt_critical_s: r.resolved.dt_critical,
            threads,
            wall_s: r.wall_s,
            grain_steps_per_s: r.grain_steps / r.wall_s.max(1e-9),
            loading_wall_s: r.loading_wall_s,
            loading_grain_steps_per_s: r.loading_grain_steps / r.loading_wall_s.max(1e-9),
            energy_closure: r.energy_closure,
            dissipated_j: r.dissipated_j,
            input_work_j: r.trace.last().map(|t| t.w_in_j).unwrap_or(0.0),
            peak_force_kn: &r.peaks,
            sphere_radius_mm: match scene.piston.bodies.as_slice() {
                [crate::scene::Body::Sphere { radius_mm, .. }] => Some(*radius_mm),
                _ => None,
            },
            rolling_resistance: r.rolling,
            dissipation_by_class_j: ClassSplit {
                grain_grain: r.dissipation_by_class_j[0],
                grain_piston: r.dissipation_by_class_j[1],
                grain_housing_and_plates: r.dissipation_by_class_j[2],
            },
            preparation: &r.preparation,
            diagnostics: &r.diagnostics,
            memory: Memory::new(r),
            scene,
            resolved: &r.resolved,
        }
    }
}

/// What a run held in memory: the system's buffers at the end, by what sizes them, and the
/// process's resident set when the loading ended (its buffers still held) and at its peak
/// (Linux' VmRSS and VmHWM, kB; null where /proc is not there).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Memory {
    pub heap_grain_bytes: usize,
    pub heap_pair_bytes: usize,
    /// (grain + pair bytes) / grains.
    pub heap_bytes_per_grain: f64,
    pub rss_kb: Option<u64>,
    pub peak_rss_kb: Option<u64>,
}

impl Memory {
    pub fn new(r: &RunResult) -> Memory {
        let h = r.heap;
        Memory {
            heap_grain_bytes: h.grain_bytes,
            heap_pair_bytes: h.pair_bytes,
            heap_bytes_per_grain: (h.grain_bytes + h.pair_bytes) as f64
                / r.preparation.grains.max(1) as f64,
            rss_kb: r.rss_kb,
            peak_rss_kb: proc_status_kb("VmHWM:"),
        }
    }
}

/// A size line of /proc/self/status (kB), e.g. `VmHWM:` (the peak resident set).
pub(crate) fn proc_status_kb(key: &str) -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix(key))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// Write all run files into `dir` (created if needed); run.json goes last.
pub fn write_run(
    dir: &Path,
    scene: &Scene,
    r: &RunResult,
    command: String,
    threads: usize,
) -> IoResult<()> {
    std::fs::create_dir_all(dir).map_err(|e| format!("creating {}: {e}", dir.display()))?;
    write_atomic(&dir.join("trace.csv"), &trace_csv(r)?)?;
    write_atomic(&dir.join("zones.csv"), &zones_csv(r)?)?;
    write_atomic(&dir.join("measure.csv"), &measure_csv(r)?)?;
    let json = serde_json::to_vec_pretty(&RunJson::new(scene, r, command, threads))
        .map_err(|e| e.to_string())?;
    write_atomic(&dir.join("run.json"), &json)
}
