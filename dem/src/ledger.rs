//! The energy ledger (reference section 2): boundary work of each wall, kinetic, stored strain,
//! slip and dashpot work, split by contact class and by the nine zones.
//!
//! Every force that does work books it where it is computed: contacts book slip and dashpot work
//! and their stored energy in the contact kernels, walls book their work from the same forces
//! that act on the grains. The kinetic energy is the leapfrog-consistent
//! 1/2 m v(t - dt/2) . v(t + dt/2): its change over a step equals the trapezoidal work of the
//! forces exactly, so the closure residual measures the physics bookkeeping, not the O(dt^2)
//! offset between half-step and full-step velocities.

use crate::math::V3;
use crate::walls::N_CLASSES;
use serde::{Deserialize, Serialize};

pub const N_ZONES: usize = 9;

/// The nine zones: three rings (around the rod, middle, at the housing) in three axial bands
/// (central band, the band above, the band below). Zone numbers 1-9 follow the reference: 1-3 in
/// the central band from the axis outwards, 4-6 above it, 7-9 below it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Zones {
    /// Outer radii of rings 1 and 2 (m).
    pub ring_edges: [f64; 2],
    /// Lower and upper z of the central band (m).
    pub band_edges: [f64; 2],
}

impl Zones {
    /// Zero-based zone index of a point.
    #[inline]
    pub fn index(&self, p: &V3) -> usize {
        let rho2 = p.x * p.x + p.y * p.y;
        let ring = (rho2 > self.ring_edges[0] * self.ring_edges[0]) as usize
            + (rho2 > self.ring_edges[1] * self.ring_edges[1]) as usize;
        let band = if p.z > self.band_edges[1] {
            1
        } else if p.z < self.band_edges[0] {
            2
        } else {
            0
        };
        3 * band + ring
    }
}

/// Energy by contact class and zone (J).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ZoneEnergy {
    pub slip: [[f64; N_ZONES]; N_CLASSES],
    pub dashpot: [[f64; N_ZONES]; N_CLASSES],
    pub strain: [[f64; N_ZONES]; N_CLASSES],
}

impl ZoneEnergy {
    #[inline]
    pub fn book(
        &mut self,
        class: usize,
        zone: usize,
        e: &crate::contact::ContactEnergy,
        sample: bool,
    ) {
        self.slip[class][zone] += e.slip;
        self.dashpot[class][zone] += e.dashpot;
        if sample {
            self.strain[class][zone] += e.strain;
        }
    }

    /// Add every term of `o` (used to sum per-chunk partial ledgers in a fixed order).
    pub fn accumulate(&mut self, o: &ZoneEnergy) {
        for c in 0..N_CLASSES {
            for z in 0..N_ZONES {
                self.slip[c][z] += o.slip[c][z];
                self.dashpot[c][z] += o.dashpot[c][z];
                self.strain[c][z] += o.strain[c][z];
            }
        }
    }

    pub fn total_slip(&self) -> f64 {
        self.slip.iter().flatten().sum()
    }
    pub fn total_dashpot(&self) -> f64 {
        self.dashpot.iter().flatten().sum()
    }
    pub fn total_strain(&self) -> f64 {
        self.strain.iter().flatten().sum()
    }
    pub fn class_totals(&self, c: usize) -> (f64, f64, f64) {
        (
            self.slip[c].iter().sum(),
            self.dashpot[c].iter().sum(),
            self.strain[c].iter().sum(),
        )
    }
    pub fn zone_totals(&self, z: usize) -> (f64, f64, f64) {
        let s = (0..N_CLASSES).map(|c| self.slip[c][z]).sum();
        let d = (0..N_CLASSES).map(|c| self.dashpot[c][z]).sum();
        let e = (0..N_CLASSES).map(|c| self.strain[c][z]).sum();
        (s, d, e)
    }
}

/// Accumulated ledger since the last `reset`.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Ledger {
    /// Boundary work done by each wall on the grains (J).
    pub wall_work: Vec<f64>,
    /// Slip and dashpot work accumulated; strain as of the last sample.
    pub zones: ZoneEnergy,
    /// Kinetic energy (translation + rotation) at the last sample (J).
    pub kinetic: f64,
    /// Kinetic and strain energy when the ledger was reset: the closure counts changes from them.
    pub kinetic0: f64,
    pub strain0: f64,
    #[serde(skip)]
    pub(crate) prev_wall_force: Vec<V3>,
    #[serde(skip)]
    pub(crate) wall_dz: Vec<f64>,
}

impl Ledger {
    pub fn new(n_walls: usize) -> Self {
        Self {
            wall_work: vec![0.0; n_walls],
            prev_wall_force: vec![V3::zeros(); n_walls],
            wall_dz: vec![0.0; n_walls],
            ..Default::default()
        }
    }

    /// Start counting from the present state (e.g. at the start of loading).
    pub fn reset(&mut self) {
        self.wall_work.iter_mut().for_each(|w| *w = 0.0);
        let strain = self.zones.strain;
        self.zones = ZoneEnergy {
            strain,
            ..Default::default()
        };
        self.kinetic0 = self.kinetic;
        self.strain0 = self.zones.total_strain();
    }

    /// Book one step: slip and dashpot work add up; on a sample step the strain snapshot and the
    /// kinetic energy are replaced by the present values.
    pub fn book_step(&mut self, step: &ZoneEnergy, kinetic: f64, sample: bool) {
        for c in 0..N_CLASSES {
            for z in 0..N_ZONES {
                self.zones.slip[c][z] += step.slip[c][z];
                self.zones.dashpot[c][z] += step.dashpot[c][z];
            }
        }
        if sample {
            self.zones.strain = step.strain;
            self.kinetic = kinetic;
        }
    }

    pub fn input_work(&self) -> f64 {
        self.wall_work.iter().sum()
    }

    pub fn dissipated(&self) -> f64 {
        self.zones.total_slip() + self.zones.total_dashpot()
    }

    /// W_in - (dE_k + dE_strain + E_slip + E_dashpot), in J.
    pub fn residual(&self) -> f64 {
        self.input_work()
            - (self.kinetic - self.kinetic0)
            - (self.zones.total_strain() - self.strain0)
            - self.dissipated()
    }

    /// |residual| / W_in (0 when no work has been done yet).
    pub fn closure(&self) -> f64 {
        let w = self.input_work();
        if w.abs() > 0.0 {
            (self.residual() / w).abs()
        } else {
            0.0
        }
    }
}
