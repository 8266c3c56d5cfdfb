//! Sample preparation: grow the inserted grains to full size, consolidate them to the target
//! pressure p, and check the state the loading starts from.
//!
//! Three consolidations (`preparation.consolidation`):
//! - `isotropic` (the default, reference section 2 "Protocol"): radius expansion for the radial
//!   stress and the plate servo for the axial. All radii are scaled by one factor s, servoed
//!   so that the housing's radial stress reaches p, while each plate servos to p, at the
//!   consolidation friction, until all three hold p. Then the scale is made the grains' size
//!   (mass and inertia with it), the scene's friction is switched on and the plates hold p. The sample is checked: both plates and the housing within
//!   `preparation.stress_tolerance` of p, the porosity within `preparation.porosity_tolerance`
//!   of the scene's, the kinetic energy below `preparation.rest_ratio` of the strain energy.
//!   A sample that misses any of them stops the run with a message that says what to change.
//! - `frictional`: a sample that jammed in growth is relaxed without friction to p, one that
//!   did not is squeezed by the plates with the scene's friction (K0-like: the housing carries
//!   about 0.4 p).
//! - `frictionless`: as `frictional`, but the plates servo at the growth friction first.

use super::{prep_progress, Observer, Phase, Protocol};
use crate::contact::rolling::Rolling;
use crate::scene::{Consolidation, SceneError};
use crate::shape::Shape;
use crate::system::{Friction, Record};
use serde::{Deserialize, Serialize};

/// Steps a servo must hold its target within tolerance before it counts as converged.
const HOLD_WINDOW: u64 = 500;

/// Fraction of the servo gain the radius servo uses per step: a scale change loads every
/// contact at once (the plate servo loads only the wall layer), so it needs a smaller gain.
const RADIUS_GAIN: f64 = 0.25;

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PrepReport {
    pub grains: usize,
    pub porosity_filled: f64,
    pub porosity_final: f64,
    pub pressure_bottom_mpa: f64,
    pub pressure_top_mpa: f64,
    pub housing_radial_mpa: f64,
    /// Plate and housing pressure when the grains reached full size (before any servo).
    pub grown_plate_mpa: f64,
    pub grown_housing_mpa: f64,
    pub growth_steps: u64,
    /// Steps of the frictionless servo stage that releases the stress the growth locked in.
    pub relax_steps: u64,
    /// Servo steps at the growth friction (`preparation.consolidation = "frictionless"`).
    #[serde(default)]
    pub frictionless_servo_steps: u64,
    /// Radius-expansion steps (`preparation.consolidation = "isotropic"`).
    #[serde(default)]
    pub isotropic_steps: u64,
    pub servo_steps: u64,
    pub servo_converged: bool,
    /// Largest grain-grain overlap over its limit (`Shape::overlap_limit`: the smaller radius
    /// of two spheres) at the end of preparation.
    pub max_overlap_ratio: f64,
    pub plate_gap_mm: f64,
    /// Porosity by the contact bodies (polyhedra: the rounded cores, which lie inside the
    /// hulls that carry the mass and define `porosity_final`); none for spheres. The isotropic
    /// state's porosity check uses it: it is the volume the grains fill.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub porosity_contact_body: Option<f64>,
    /// How the sample was consolidated ("frictional", "frictionless", "isotropic").
    #[serde(default)]
    pub consolidation: String,
    /// Grain-grain friction of the radius expansion (isotropic only).
    #[serde(default)]
    pub consolidation_friction: Option<f64>,
    /// The radius scale the expansion ended at (1: the drawn radii), made the grains' size.
    #[serde(default = "one")]
    pub radius_scale: f64,
    /// Housing radial stress over the target pressure (1: isotropic; about 0.4: K0-like).
    #[serde(default)]
    pub radial_to_axial: f64,
    /// Mean grain-grain contacts per grain (2 N_contacts / N_grains).
    #[serde(default)]
    pub coordination: f64,
    /// Kinetic over strain energy at the end of preparation (the sample at rest: small).
    #[serde(default)]
    pub kinetic_to_strain: f64,
    /// Whether the sample is in the state its consolidation asks for (isotropic: the three
    /// checks above; the other consolidations: the plate servo converged).
    #[serde(default)]
    pub state_reached: bool,
}

fn one() -> f64 {
    1.0
}

impl<S: Shape, R: Rolling> Protocol<S, R> {
    /// Friction of every contact: `to` for all of them, or the scene's (None); with
    /// `walls_at_most`, a wall keeps the lesser of its own friction and `to`.
    pub(super) fn set_friction(&mut self, to: Option<f64>) {
        self.set_friction_capped(to, false)
    }

    fn set_friction_capped(&mut self, to: Option<f64>, walls_at_most: bool) {
        let saved = &self.scene_friction;
        let f = Friction {
            grains: to.unwrap_or(saved.grains),
            walls: saved
                .walls
                .iter()
                .map(|&mu| match to {
                    Some(t) if walls_at_most => t.min(mu),
                    Some(t) => t,
                    None => mu,
                })
                .collect(),
        };
        self.sys.set_friction(&f);
    }

    pub(super) fn prepare(&mut self, obs: &mut dyn Observer) -> Result<PrepReport, SceneError> {
        // the grains start at radius scale lambda (below the scene's insertion scale for
        // polyhedra, whose bounding spheres are larger than their volume)
        let lambda = self.sys.radius_scale();
        // porosity at full size in the nominal volume
        let porosity_filled = 1.0 - self.sys.solid_volume() / lambda.powi(3) / self.res.free_volume;
        let dt = self.sys.dt();
        self.sys.set_local_damping(self.prep.local_damping);
        self.set_friction(Some(self.growth_friction));
        let growth_steps =
            (((1.0 - lambda) * self.res.r_max / self.prep.growth_speed_m_s) / dt).ceil() as u64;
        let settle_steps = growth_steps / 4 + 1;
        let total = growth_steps + settle_steps;
        for k in 0..total {
            if k < growth_steps {
                let s = lambda + (1.0 - lambda) * (k + 1) as f64 / growth_steps as f64;
                self.sys.set_radius_scale(s);
            }
            self.sys.step(Record::NONE, None);
            if k % 500 == 0 {
                prep_progress(obs, Phase::Growth, k, total)?;
            }
        }
        let (gb, gt, gh) = self.pressures();
        let consolidation = self.prep.consolidation;
        let (mut relax_steps, mut frictionless_servo_steps, mut isotropic_steps) = (0, 0, 0);
        let mut consolidation_friction = None;
        match consolidation {
            // Growth may lock in more stress than the target (a coarse sample jams before it
            // reaches the target porosity): release it without friction, so that the stress
            // falls isotropically (a frictional sample would keep the radial stress), then
            // consolidate to the target with the scene's friction. A sample that did not jam
            // is squeezed by the plates, and with friction the housing then carries less than
            // they do: "frictionless" servos it at the growth friction first.
            Consolidation::Frictional => relax_steps = self.relax_locked_stress(obs)?,
            Consolidation::Frictionless => {
                relax_steps = self.relax_locked_stress(obs)?;
                frictionless_servo_steps = self.servo_until_converged(obs)?.0;
            }
            Consolidation::Isotropic => {
                let mu = self
                    .prep
                    .consolidation_friction
                    .unwrap_or(self.res.grain_grain.friction);
                consolidation_friction = Some(mu);
                isotropic_steps = self.expand_to_pressure(mu, obs)?;
            }
        }
        let radius_scale = self.sys.radius_scale();
        self.sys.commit_radius_scale();
        self.set_friction(None);
        let (servo_steps, converged) = self.servo_until_converged(obs)?;
        // one more step to refresh the ledger's stored energies
        self.sys.step(Record::ENERGY, None);
        let (pb, pt, ph) = self.pressures();
        let strain = self.sys.ledger().zones.total_strain();
        let kinetic_to_strain = if strain > 0.0 {
            self.sys.ledger().kinetic / strain
        } else {
            f64::MAX
        };
        let n = self.sys.grains().len().max(1) as f64;
        let mut report = PrepReport {
            grains: self.seed_grains,
            porosity_filled,
            porosity_final: self.porosity(),
            porosity_contact_body: S::ORIENTED
                .then(|| 1.0 - self.sys.contact_solid_volume() / self.free_volume()),
            pressure_bottom_mpa: pb / 1e6,
            pressure_top_mpa: pt / 1e6,
            housing_radial_mpa: ph / 1e6,
            grown_plate_mpa: 0.5 * (gb + gt) / 1e6,
            grown_housing_mpa: gh / 1e6,
            growth_steps,
            relax_steps,
            frictionless_servo_steps,
            isotropic_steps,
            servo_steps,
            servo_converged: converged,
            max_overlap_ratio: self.overlap_ratio_now(),
            plate_gap_mm: self.plate_gap() * 1e3,
            consolidation: consolidation.name().into(),
            consolidation_friction,
            radius_scale,
            radial_to_axial: ph / self.res.pressure,
            coordination: 2.0 * self.sys.touching_pairs().count() as f64 / n,
            kinetic_to_strain,
            state_reached: converged,
        };
        if consolidation == Consolidation::Isotropic {
            self.check_isotropic_state(&mut report)?;
        }
        Ok(report)
    }

    /// The largest grain-grain overlap over what its contact allows
    /// ([`Shape::overlap_limit`]) in the sample as it stands, after the last step's move: the
    /// contact geometry found again for each touching pair (once per preparation), the figure
    /// every committed run.json reports.
    fn overlap_ratio_now(&self) -> f64 {
        let (g, shape) = (self.sys.grains(), self.sys.shape());
        self.sys
            .touching_pairs()
            .filter_map(|(i, j, _)| Some(shape.pair(g, i, j)?.delta / shape.overlap_limit(g, i, j)))
            .fold(0.0, f64::max)
    }

    /// Frictionless servo while the mean plate pressure is above the target (at most the servo
    /// time limit). Returns the steps taken.
    fn relax_locked_stress(&mut self, obs: &mut dyn Observer) -> Result<u64, SceneError> {
        let max_steps = (self.prep.max_servo_time_s / self.sys.dt()).ceil() as u64;
        let mut k = 0;
        while k < max_steps {
            let (pb, pt, _) = self.pressures();
            if 0.5 * (pb + pt) <= self.res.pressure {
                break;
            }
            self.servo();
            self.sys.step(Record::NONE, None);
            k += 1;
            if k % 500 == 0 {
                prep_progress(obs, Phase::Servo, k, max_steps)?;
            }
        }
        Ok(k)
    }

    /// Servo the plates until both pressures stay within half the tolerance for 500 steps, or
    /// the servo time limit passes. Returns the steps taken and whether it converged.
    fn servo_until_converged(&mut self, obs: &mut dyn Observer) -> Result<(u64, bool), SceneError> {
        let max_servo = (self.prep.max_servo_time_s / self.sys.dt()).ceil() as u64;
        let tol = self.res.tolerance / 2.0;
        let target = self.res.pressure;
        let mut window_start = 0;
        for k in 1..=max_servo {
            self.sys.step(Record::NONE, None);
            let (pb, pt, _) = self.pressures();
            if (pb - target).abs().max((pt - target).abs()) > tol * target {
                window_start = k;
            } else if k - window_start >= HOLD_WINDOW {
                return Ok((k, true));
            }
            self.servo();
            if k % 500 == 0 {
                prep_progress(obs, Phase::Servo, k, max_servo)?;
            }
        }
        Ok((max_servo, false))
    }

    /// d sigma_m / d s of an affine expansion of every radius by the factor s: each contact's
    /// overlap grows by (r_i + r_j) ds, so the mean stress sum f.l / (3 V) grows by
    /// k_n sum (r_i + r_j)^2 / (3 V) (Pa per unit scale). Zero when nothing touches.
    fn expansion_stiffness(&self) -> f64 {
        let g = self.sys.grains();
        let sum: f64 = self
            .sys
            .touching_pairs()
            .map(|(i, j, _)| (g.r[i] + g.r[j]).powi(2))
            .sum();
        self.sys.grain_grain().kn * sum / (3.0 * self.free_volume())
    }

    /// Radius expansion for the radial stress, plate servo for the axial: at grain-grain
    /// friction `mu` (walls at the lesser of theirs and `mu`) the scale s moves by
    /// RADIUS_GAIN servo_gain (p - sigma_r) / (d sigma_m / d s) per step (at most the growth
    /// speed) while each plate servos to p on its own, until the housing and both plates hold
    /// p within half the tolerance for 500 steps (or the servo time limit). An expansion alone
    /// leaves the stress isotropic only on average (the K = 1 damper ended with the housing
    /// 8 % above the plates); servoing each component makes it isotropic by construction.
    /// Returns the steps taken.
    fn expand_to_pressure(&mut self, mu: f64, obs: &mut dyn Observer) -> Result<u64, SceneError> {
        self.set_friction_capped(Some(mu), true);
        let max_steps = (self.prep.max_servo_time_s / self.sys.dt()).ceil() as u64;
        let cap = self.prep.growth_speed_m_s * self.sys.dt() / self.res.r_max;
        let tol = self.res.tolerance / 2.0;
        let target = self.res.pressure;
        let gain = RADIUS_GAIN * self.prep.servo_gain;
        let mut stiffness = self.expansion_stiffness();
        let mut window_start = 0;
        for k in 1..=max_steps {
            self.sys.step(Record::NONE, None);
            let (pb, pt, ph) = self.pressures();
            let worst = [pb, pt, ph]
                .iter()
                .map(|x| (x - target).abs())
                .fold(0.0, f64::max);
            if worst > tol * target {
                window_start = k;
            } else if k - window_start >= HOLD_WINDOW {
                return Ok(k);
            }
            if k % 50 == 0 {
                stiffness = self.expansion_stiffness();
            }
            let ds = if stiffness > 0.0 {
                (gain * (target - ph) / stiffness).clamp(-cap, cap)
            } else {
                cap
            };
            let s = self.sys.radius_scale() + ds;
            self.sys.set_radius_scale(s);
            self.servo();
            if k % 500 == 0 {
                prep_progress(obs, Phase::Servo, k, max_steps)?;
            }
        }
        Ok(max_steps)
    }

    /// The isotropic state's checks; a miss stops the run with what to change.
    fn check_isotropic_state(&self, r: &mut PrepReport) -> Result<(), SceneError> {
        let p = self.res.pressure / 1e6;
        let tol = self.prep.stress_tolerance;
        let target = self.res.porosity;
        let mut misses = Vec::new();
        if !r.servo_converged {
            misses.push(format!(
                "the plates did not hold p = {p} MPa within {} % in \
                 preparation.max_servo_time_s = {} s: raise it",
                100.0 * self.res.tolerance,
                self.prep.max_servo_time_s
            ));
        }
        for (what, value) in [
            ("bottom plate", r.pressure_bottom_mpa),
            ("top plate", r.pressure_top_mpa),
            ("housing (radial)", r.housing_radial_mpa),
        ] {
            if (value / p - 1.0).abs() > tol {
                misses.push(format!(
                    "the {what} carries {value:.3} MPa, more than {:.0} % from p = {p} MPa: \
                     lower preparation.consolidation_friction (the friction of the expansion) or \
                     raise preparation.max_servo_time_s",
                    100.0 * tol
                ));
            }
        }
        let phi = r.porosity_contact_body.unwrap_or(r.porosity_final);
        if phi > target + self.prep.porosity_tolerance {
            misses.push(format!(
                "the porosity is {phi:.4} at p = {p} MPa against grains.porosity = {target} \
                 (within {}): the sample jammed looser than that; lower \
                 preparation.consolidation_friction, or set grains.porosity = {:.3} (coarse \
                 grains in this annulus pack no denser)",
                self.prep.porosity_tolerance,
                phi - 0.5 * self.prep.porosity_tolerance
            ));
        } else if phi < target - self.prep.porosity_tolerance {
            misses.push(format!(
                "the porosity is {phi:.4} at p = {p} MPa against grains.porosity = {target} \
                 (within {}): the sample packed denser; raise preparation.growth_friction \
                 (e.g. 0.1) so that it jams looser, or set grains.porosity = {:.3}",
                self.prep.porosity_tolerance,
                phi + 0.5 * self.prep.porosity_tolerance
            ));
        }
        if r.kinetic_to_strain > self.prep.rest_ratio {
            misses.push(format!(
                "the sample is not at rest (kinetic energy {:.2e} of the strain energy, limit \
                 preparation.rest_ratio = {}): raise preparation.max_servo_time_s",
                r.kinetic_to_strain, self.prep.rest_ratio
            ));
        }
        r.state_reached = misses.is_empty();
        if r.state_reached {
            return Ok(());
        }
        Err(SceneError(format!(
            "preparation (consolidation = \"isotropic\") did not reach the isotropic state: {}",
            misses.join("; ")
        )))
    }
}
