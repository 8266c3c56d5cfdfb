//! The loading stage: the piston driven u(t) = u0 sin(2 pi f t) from loading step 0, the plates
//! holding the mean pressure, a trace row and the zone energies at every sample, the blow-up
//! guard every 100 steps, checkpoints and snapshots through the observer.

use super::{CyclePeak, PrepReport, TraceRow};
use super::{
    MeasureRow, Observer, Phase, Progress, Protocol, RunResult, Snapshot, ZoneRow, INTERRUPTED,
};
use crate::checkpoint::Writer;
use crate::contact::rolling::Rolling;
use crate::measure::{self, ProbeSample};
use crate::scene::{PlateMode, SceneError};
use crate::shape::Shape;
use crate::system::{Record, System};
use crate::walls::Group;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::time::Instant;

/// What the loading loop has produced so far (saved in checkpoints).
#[derive(Serialize, Deserialize)]
pub(super) struct LoadingState {
    /// Next loading step.
    pub(super) k: u64,
    pub(super) trace: Vec<TraceRow>,
    pub(super) zones: Vec<ZoneRow>,
    pub(super) measure: Vec<MeasureRow>,
    pub(super) peaks: Vec<CyclePeak>,
    pub(super) preparation: PrepReport,
    pub(super) prep_steps: u64,
    /// Wall time spent so far, all of it and in loading.
    pub(super) elapsed_s: f64,
    pub(super) loading_elapsed_s: f64,
    /// The force average of the trace row `avg_row` so far: sum of the piston force (N) over
    /// `avg_steps` steps.
    #[serde(default)]
    pub(super) avg_sum_n: f64,
    #[serde(default)]
    pub(super) avg_steps: u64,
    #[serde(default)]
    pub(super) avg_row: Option<usize>,
}

impl LoadingState {
    /// Close the force window of the row waiting for its average.
    fn close_force_window(&mut self) {
        if let Some(i) = self.avg_row.take() {
            self.trace[i].force_avg_kn = self.avg_sum_n / self.avg_steps.max(1) as f64 / 1e3;
        }
        self.avg_sum_n = 0.0;
        self.avg_steps = 0;
    }
}

impl<S: Shape, R: Rolling> Protocol<S, R> {
    /// The largest grain-grain overlap over what its contact allows
    /// ([`Shape::overlap_limit`]), from the last step's pair pass, which must have asked for
    /// it ([`Record::overlap`]).
    fn max_overlap_ratio(&self) -> f64 {
        self.sys
            .max_overlap_ratio()
            .expect("the step before an overlap check asks for it")
    }

    fn piston_force(&self) -> f64 {
        self.sys.group_force_z(Group::Piston)
    }

    /// Prepare the sample and set the loading stage up: no local damping, a fresh ledger, the
    /// piston at u(0) moving at its loading speed.
    pub(super) fn start_loading(
        &mut self,
        obs: &mut dyn Observer,
    ) -> Result<LoadingState, SceneError> {
        let preparation = self.prepare(obs)?;
        let prep_steps = self.sys.steps();
        // the grown grains of the preparation listed more pairs than the loading will
        self.sys.trim();
        self.sys.set_local_damping(0.0);
        self.sys.reset_ledger();
        let dt = self.sys.dt();
        let u0 = self.piston_position(0.0);
        self.sys
            .place_group(Group::Piston, u0, (u0 - self.piston_position(-dt)) / dt);
        let state = LoadingState {
            k: 0,
            trace: Vec::new(),
            zones: Vec::new(),
            measure: Vec::new(),
            peaks: (0..self.res.cycles)
                .map(|c| CyclePeak::unreached(c + 1))
                .collect(),
            preparation,
            prep_steps,
            elapsed_s: 0.0,
            loading_elapsed_s: 0.0,
            avg_sum_n: 0.0,
            avg_steps: 0,
            avg_row: None,
        };
        Ok(state)
    }

    /// Stop a run that has gone unphysical, with a message that says what to change: a
    /// non-finite position, a grain outside the housing or beyond a plate, or an overlap as
    /// large as `Shape::overlap_limit` (spheres: the smaller radius, one centre at the other's
    /// surface; polyhedra: the two roundings, where the cores meet): the spring law has lost
    /// its meaning. Overlaps of tens of percent do occur without blow-up in coarse samples
    /// under the piston's full thrust (a 1e7 N/m spring carrying tens of kN), so the
    /// limit sits at the radius, not below it.
    fn blow_up_check(&self, t: f64) -> Result<(), SceneError> {
        let g = self.sys.grains();
        let fix = "lower numerics.dt_safety, or raise the contact stiffness for this pressure";
        if self.sys.diagnostics().nonfinite > 0 {
            return Err(SceneError(format!(
                "the run blew up at t = {t:.6} s (non-finite grain positions): {fix}"
            )));
        }
        let (zb, zt) = (self.sys.wall(self.bottom).z, self.sys.wall(self.top).z);
        let rh = self.res.housing_radius;
        for i in 0..g.len() {
            let p = &g.x[i];
            let rho = (p.x * p.x + p.y * p.y).sqrt();
            if rho > rh + g.r[i] || p.z < zb - g.r[i] || p.z > zt + g.r[i] {
                return Err(SceneError(format!(
                    "the run blew up at t = {t:.6} s: grain {} left the housing at ({:.1}, {:.1}, \
                     {:.1}) mm: {fix}",
                    g.id[i],
                    p.x * 1e3,
                    p.y * 1e3,
                    p.z * 1e3
                )));
            }
        }
        let worst = self.max_overlap_ratio();
        if worst > 1.0 {
            return Err(SceneError(format!(
                "the run blew up at t = {t:.6} s: two grains overlap by {:.0} % of what their \
                 contact allows (the smaller radius of two spheres, the two roundings of two \
                 polyhedra): {fix}; for polyhedra, raise grains.polyhedron.rounding",
                100.0 * worst
            )));
        }
        Ok(())
    }

    fn piston_position(&self, t: f64) -> f64 {
        self.res.amplitude * (2.0 * PI * self.res.frequency * t).sin()
    }

    /// The loading loop from `state.k` on; checkpoints and interruption go through `obs`.
    pub(super) fn load(
        mut self,
        mut state: LoadingState,
        prep_s: f64,
        obs: &mut dyn Observer,
        stop: Option<u64>,
    ) -> Result<RunResult, SceneError> {
        let res = self.res.clone();
        let dt = self.sys.dt();
        let full = (res.cycles as f64 / res.frequency / dt).ceil() as u64;
        let n_steps = stop.map(|s| s.min(full)).unwrap_or(full);
        let loading_start = Instant::now();
        let (elapsed0, loading0) = (state.elapsed_s + prep_s, state.loading_elapsed_s);
        let sample_every = ((res.sample_interval / dt).round() as u64).max(1);
        let half_window = sample_every / 2;
        let snap_every = obs.snapshot_every();
        while state.k < n_steps {
            let k = state.k;
            if k.is_multiple_of(100) && k > 0 {
                let stop_now = obs.interrupted();
                if stop_now || obs.checkpoint_due() {
                    let spent = loading_start.elapsed().as_secs_f64();
                    state.elapsed_s = elapsed0 + spent;
                    state.loading_elapsed_s = loading0 + spent;
                    obs.checkpoint(&mut |out| self.write_checkpoint(&state, out));
                    if stop_now {
                        return Err(SceneError(format!(
                            "{INTERRUPTED} at loading step {k} of {n_steps}; the checkpoint \
                             holds the run: continue it with `psd-fit simulate --resume DIR`"
                        )));
                    }
                }
            }
            let t = k as f64 * dt;
            let sample = k.is_multiple_of(sample_every) || k + 1 == n_steps;
            let guard = k.is_multiple_of(100);
            let probing = sample && !res.probes.is_empty();
            let record = Record {
                energy: sample,
                contacts: probing,
                overlap: guard,
            };
            let mut probes: Option<Vec<ProbeSample>> = None;
            if probing {
                let mut take = |s: &System<S, R>| {
                    probes = Some(measure::sample(s, &res.probes, res.probe_radius));
                };
                self.sys.step(record, Some(&mut take));
            } else {
                self.sys.step(record, None);
            }
            if guard || self.sys.diagnostics().nonfinite > 0 {
                if let Err(e) = self.blow_up_check(t) {
                    // keep the state for a look (VTK, the checkpoint's arrays): never garbage
                    // in trace.csv, never silence
                    obs.checkpoint(&mut |out| self.write_checkpoint(&state, out));
                    return Err(SceneError(format!(
                        "{e}; the state at that moment is in the checkpoint"
                    )));
                }
            }
            let force_kn = self.piston_force() / 1e3;
            let peaks = &mut state.peaks;
            let cycle = contract::cycle_of(t, res.frequency, peaks.len() as u32);
            peaks[cycle].max_kn = peaks[cycle].max_kn.max(force_kn);
            peaks[cycle].min_kn = peaks[cycle].min_kn.min(force_kn);
            if let Some(p) = probes {
                state.measure.push(MeasureRow { t_s: t, samples: p });
            }
            if sample {
                // a sample off the grid (the last step) cuts the window before it
                state.close_force_window();
                state.avg_row = Some(state.trace.len());
                state.trace.push(self.trace_row(t, force_kn));
                state.zones.push(ZoneRow {
                    t_s: t,
                    energy: self.sys.ledger().zones,
                });
            }
            // the window of the sample at k_s holds the steps k_s - h ..= k_s + n - h - 1
            state.avg_sum_n += force_kn * 1e3;
            state.avg_steps += 1;
            if (k + half_window + 1).is_multiple_of(sample_every) {
                state.close_force_window();
            }
            if let Some(every) = snap_every {
                if k.is_multiple_of(every) {
                    obs.snapshot(&self.snapshot(t));
                }
            }
            if k.is_multiple_of(200) {
                obs.progress(&Progress {
                    phase: Phase::Loading,
                    step: k,
                    total: n_steps,
                    force_kn,
                });
            }
            let next = self.piston_position(t + dt);
            self.sys.set_group_position(Group::Piston, next);
            if res.plates == PlateMode::Servo {
                self.servo_mean();
            }
            state.k += 1;
        }
        state.close_force_window();
        let spent = loading_start.elapsed().as_secs_f64();
        let n = self.sys.grains().len() as f64;
        let contacts = self.sys.touching_pairs().count() as f64;
        let l = self.sys.ledger();
        Ok(RunResult {
            scene_toml: self.scene.to_toml(),
            preparation: state.preparation,
            trace: state.trace,
            zones: state.zones,
            measure: state.measure,
            peaks: state.peaks,
            prep_steps: state.prep_steps,
            loading_steps: n_steps,
            grain_steps: n * self.sys.steps() as f64,
            dissipated_j: l.dissipated(),
            energy_closure: l.closure(),
            diagnostics: self.sys.diagnostics().clone(),
            wall_s: elapsed0 + spent,
            loading_wall_s: loading0 + spent,
            loading_grain_steps: n * n_steps as f64,
            pairs_per_grain: self.sys.n_pairs() as f64 / n,
            contacts_per_grain: contacts / n,
            heap: self.sys.heap_use(),
            rss_kb: crate::output::proc_status_kb("VmRSS:"),
            dissipation_by_class_j: {
                let z = &self.sys.ledger().zones;
                std::array::from_fn(|c| z.slip[c].iter().chain(&z.dashpot[c]).sum())
            },
            rolling: R::ENABLED,
            resolved: self.res,
        })
    }

    /// The trace row of loading time `t` (s) with the piston force `force_kn` (kN, its window
    /// average filled in when the window closes): the piston u = u0 sin(omega t) and
    /// v = omega u0 cos(omega t), the plates, the pressures and the ledger.
    fn trace_row(&self, t: f64, force_kn: f64) -> TraceRow {
        let omega = 2.0 * PI * self.res.frequency;
        let (pb, pt, ph) = self.pressures();
        let l = self.sys.ledger();
        TraceRow {
            t_s: t,
            u_mm: self.piston_position(t) * 1e3,
            v_m_s: omega * self.res.amplitude * (omega * t).cos(),
            force_kn,
            force_avg_kn: force_kn,
            z_plate_bottom_mm: self.sys.wall(self.bottom).z * 1e3,
            z_plate_top_mm: self.sys.wall(self.top).z * 1e3,
            p_bottom_mpa: pb / 1e6,
            p_top_mpa: pt / 1e6,
            housing_radial_mpa: Some(ph / 1e6),
            w_piston_j: self.sys.group_work(Group::Piston),
            w_plate_bottom_j: self.sys.group_work(Group::PlateBottom),
            w_plate_top_j: self.sys.group_work(Group::PlateTop),
            w_housing_j: self.sys.group_work(Group::Fixed),
            w_in_j: l.input_work(),
            e_kinetic_j: l.kinetic,
            e_strain_j: Some(l.zones.total_strain()),
            e_slip_j: Some(l.zones.total_slip()),
            e_dashpot_j: Some(l.zones.total_dashpot()),
            residual_j: Some(l.residual()),
            closure: Some(l.closure()),
        }
    }

    /// The checkpoint (the scene, the loading state, the system) written to `out`.
    pub(super) fn write_checkpoint(
        &self,
        state: &LoadingState,
        out: &mut dyn std::io::Write,
    ) -> std::io::Result<()> {
        let mut w = Writer::new(out);
        w.str(&self.scene.to_toml());
        w.str(&serde_json::to_string(state).expect("the loading state serializes"));
        self.sys.save(&mut w);
        w.finish()
    }

    /// The checkpoint's bytes in memory.
    pub(super) fn checkpoint(&self, state: &LoadingState) -> Vec<u8> {
        let mut bytes = Vec::new();
        self.write_checkpoint(state, &mut bytes)
            .expect("a Vec takes every write");
        bytes
    }

    fn snapshot(&self, t: f64) -> Snapshot<'_> {
        let g = self.sys.grains();
        Snapshot {
            time: t,
            x: &g.x,
            v: &g.v,
            r: &g.r,
            force: self.sys.contact_force_magnitudes(),
            zone: g
                .x
                .iter()
                .map(|p| self.sys.zones().index(p) as u8 + 1)
                .collect(),
            walls: self.sys.walls(),
            housing_length: (self.sys.wall(self.bottom).z, self.sys.wall(self.top).z),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::CyclePeak;

    /// A checkpoint written before the last cycle holds that cycle's unreached peaks and must
    /// read them back (infinities became JSON nulls, and a 3-cycle run could not resume).
    #[test]
    fn unreached_cycle_peaks_survive_a_checkpoint() {
        let p = CyclePeak::unreached(3);
        let json = serde_json::to_string(&p).unwrap();
        let back: CyclePeak = serde_json::from_str(&json).unwrap();
        assert_eq!((back.max_kn, back.min_kn), (p.max_kn, p.min_kn));
        // the first sample of the cycle replaces both bounds
        assert_eq!((back.max_kn.max(-5.0), back.min_kn.min(-5.0)), (-5.0, -5.0));
    }
}
