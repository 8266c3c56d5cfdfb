//! `psd-fit import-liggghts DIR --out RUN_DIR`: a LIGGGHTS run of an exported deck turned into
//! a psd run directory (trace.csv, run.json with `"engine": "liggghts"`) that `calibrate`,
//! `check` and `report` read.
//!
//! From LIGGGHTS' files: the piston force, its average over each sample interval, the plate
//! positions and pressures and the kinetic energy at every sample (trace.txt, force_avg.txt),
//! and the loop time (log.liggghts). Computed here, as psd books them: the work of the piston
//! W = sum (F_k + F_k+1)/2 (u_k+1 - u_k) and of each plate (its normal force on the grains
//! times its displacement into the sample), by the trapezoidal rule over the samples (psd
//! integrates every step). Left empty: the housing's radial stress and psd's energy ledger,
//! which LIGGGHTS does not keep; run.json's `energy_closure` is null.

use super::deck::ExportInfo;
use contract::{CyclePeak, TraceRow};
use dem::output::write_atomic;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct ImportArgs {
    /// The deck directory LIGGGHTS ran in (export.json, trace.txt, force_avg.txt, log.liggghts).
    dir: PathBuf,
    /// The run directory to write.
    #[arg(long)]
    out: PathBuf,
}

/// Rows of numbers of a LIGGGHTS text output, skipping its title and `#` comment lines; every
/// row must have `width` finite numbers.
fn numeric_rows(path: &Path, width: usize) -> Result<Vec<Vec<f64>>, String> {
    let p = path.display();
    let text = std::fs::read_to_string(path).map_err(|e| {
        format!("{p}: {e} (run the deck with LIGGGHTS first: mpirun -np 2 liggghts -in in.psd -log log.liggghts)")
    })?;
    let mut rows = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') || line.starts_with(|c: char| c.is_alphabetic())
        {
            continue;
        }
        let row: Vec<f64> = line
            .split_whitespace()
            .map(|x| x.parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("{p} line {}: {e}: `{line}`", k + 1))?;
        if row.len() != width || row.iter().any(|x| !x.is_finite()) {
            return Err(format!(
                "{p} line {}: expected {width} finite numbers, found `{line}` (a LIGGGHTS run \
                 that blew up, or a file of another deck)",
                k + 1
            ));
        }
        rows.push(row);
    }
    Ok(rows)
}

/// "Loop time of T on P procs for N steps with M atoms" from LIGGGHTS' log.
pub(super) fn loop_time(log: &str) -> Option<(f64, u32, u64)> {
    log.lines().rev().find_map(|l| {
        let w: Vec<&str> = l.split_whitespace().collect();
        if w.len() >= 9 && w[0] == "Loop" && w[1] == "time" {
            Some((w[3].parse().ok()?, w[5].parse().ok()?, w[8].parse().ok()?))
        } else {
            None
        }
    })
}

pub fn import(a: ImportArgs) -> Result<(), String> {
    let d = &a.dir;
    let info_path = d.join("export.json");
    let info: ExportInfo = serde_json::from_slice(&std::fs::read(&info_path).map_err(|e| {
        format!(
            "{}: {e} (is DIR a deck written by psd-fit export-liggghts?)",
            info_path.display()
        )
    })?)
    .map_err(|e| format!("{}: {e}", info_path.display()))?;
    let rows = numeric_rows(&d.join("trace.txt"), 8)?;
    let avg = numeric_rows(&d.join("force_avg.txt"), 2)?;
    let log_path = d.join("log.liggghts");
    let log =
        std::fs::read_to_string(&log_path).map_err(|e| format!("{}: {e}", log_path.display()))?;
    let (wall_s, ranks, steps) = loop_time(&log).ok_or_else(|| {
        format!(
            "{}: no \"Loop time\" line: LIGGGHTS did not finish the run (see its screen output)",
            log_path.display()
        )
    })?;
    if steps != info.loading_steps {
        return Err(format!(
            "{}: LIGGGHTS ran {steps} steps, the deck asks for {}: an unfinished or edited run",
            log_path.display(),
            info.loading_steps
        ));
    }
    if rows.len() < 2 {
        return Err(format!(
            "{}: fewer than two samples",
            d.join("trace.txt").display()
        ));
    }
    // ave/time writes at step K the mean over steps K - n + 1 ..= K; the sample at step k
    // takes the mean of the windows ending at k and at k + n (2n steps centred on k + 1/2;
    // psd centres one window of n steps on the sample), or the one that exists at the ends
    let dt = info.dt_s;
    let n = info.sample_every as i64;
    let windows: std::collections::HashMap<i64, f64> =
        avg.iter().map(|r| (r[0].round() as i64, r[1])).collect();
    let avg_at = |t: f64| -> Option<f64> {
        let k = (t / dt).round() as i64;
        match (windows.get(&k), windows.get(&(k + n))) {
            (Some(a), Some(b)) => Some(0.5 * (a + b)),
            (a, b) => a.or(b).copied(),
        }
    };
    let omega = 2.0 * PI * info.freq_hz;
    let u0 = info.u0_mm * 1e-3;
    let area = info.plate_area_m2;
    let mut trace: Vec<TraceRow> = Vec::with_capacity(rows.len());
    let (mut wp, mut wb, mut wt) = (0.0, 0.0, 0.0);
    for r in &rows {
        let (t, u, f, zb, zt, pb, pt, ke) = (r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7]);
        if let Some(prev) = trace.last() {
            // kN mm = J; MPa m^2 mm = kJ
            wp += 0.5 * (prev.force_kn + f) * (u - prev.u_mm);
            wb += 0.5 * (prev.p_bottom_mpa + pb) * area * (zb - prev.z_plate_bottom_mm) * 1e3;
            wt -= 0.5 * (prev.p_top_mpa + pt) * area * (zt - prev.z_plate_top_mm) * 1e3;
        }
        trace.push(TraceRow {
            t_s: t,
            u_mm: u,
            v_m_s: omega * u0 * (omega * t).cos(),
            force_kn: f,
            force_avg_kn: avg_at(t).unwrap_or(f),
            z_plate_bottom_mm: zb,
            z_plate_top_mm: zt,
            p_bottom_mpa: pb,
            p_top_mpa: pt,
            housing_radial_mpa: None,
            w_piston_j: wp,
            w_plate_bottom_j: wb,
            w_plate_top_j: wt,
            w_housing_j: 0.0,
            w_in_j: wp + wb + wt,
            e_kinetic_j: ke,
            e_strain_j: None,
            e_slip_j: None,
            e_dashpot_j: None,
            residual_j: None,
            closure: None,
        });
    }
    let mut peaks: Vec<CyclePeak> = (0..info.cycles)
        .map(|c| CyclePeak::unreached(c + 1))
        .collect();
    for r in &trace {
        let c = contract::cycle_of(r.t_s, info.freq_hz, info.cycles);
        peaks[c].max_kn = peaks[c].max_kn.max(r.force_kn);
        peaks[c].min_kn = peaks[c].min_kn.min(r.force_kn);
    }
    let scene = dem::scene::Scene::from_toml(&info.scene_toml).map_err(|e| e.to_string())?;
    let grain_steps = info.grains as f64 * steps as f64;
    let json = serde_json::json!({
        "version": env!("CARGO_PKG_VERSION"),
        "engine": "liggghts",
        "command": format!("{} ; liggghts -in in.psd ; {}", info.command,
            std::env::args().collect::<Vec<_>>().join(" ")),
        "configuration": info.configuration,
        "pressure_mpa": info.pressure_mpa,
        "u0_mm": info.u0_mm,
        "freq_hz": info.freq_hz,
        "cycles": info.cycles,
        "seed": info.seed,
        "grains": info.grains,
        "steps": info.prep_steps + steps,
        "prep_steps": info.prep_steps,
        "loading_steps": steps,
        "dt_s": dt,
        "mpi_ranks": ranks,
        "wall_s": wall_s,
        "loading_wall_s": wall_s,
        "loading_grain_steps_per_s": grain_steps / wall_s.max(1e-9),
        "grain_steps_per_s": grain_steps / wall_s.max(1e-9),
        "energy_closure": null,
        "input_work_j": trace.last().map(|t| t.w_in_j).unwrap_or(0.0),
        "peak_force_kn": peaks,
        "peaks_from": "trace samples (psd takes them from every step)",
        "sphere_radius_mm": info.sphere_radius_mm,
        "preparation": info.preparation,
        "scene": scene,
    });
    std::fs::create_dir_all(&a.out).map_err(|e| format!("creating {}: {e}", a.out.display()))?;
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in &trace {
        w.serialize(r).map_err(|e| e.to_string())?;
    }
    let csv_bytes = w.into_inner().map_err(|e| e.to_string())?;
    write_atomic(&a.out.join("trace.csv"), &csv_bytes)?;
    write_atomic(&a.out.join("scene.toml"), info.scene_toml.as_bytes())?;
    let bytes = serde_json::to_vec_pretty(&json).map_err(|e| e.to_string())?;
    write_atomic(&a.out.join("run.json"), &bytes)?;
    eprintln!(
        "{} samples, {} cycles, {:.0} s on {ranks} ranks ({:.3e} grain-steps/s) -> {}",
        trace.len(),
        info.cycles,
        wall_s,
        grain_steps / wall_s.max(1e-9),
        a.out.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::loop_time;

    #[test]
    fn reads_the_loop_time_line() {
        let log = "Setting up run ...\nLoop time of 532.125 on 2 procs for 200000 steps with 9925 atoms\n";
        assert_eq!(loop_time(log), Some((532.125, 2, 200000)));
        assert_eq!(loop_time("no such line"), None);
    }
}
