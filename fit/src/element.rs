//! The law as a finite-element material: a trial state and a committed state, the way FE codes
//! drive a material (OpenSees' `genericClient` element through `psd-fit serve-opensees`).
//!
//! Each trial is one increment from the last committed state: whatever displacements Newton
//! tries inside an analysis step, the committed history is the law evaluated at the converged
//! displacements sample by sample, the same numbers `DamperLaw::simulate` (and `psd-fit
//! predict`) give on that history. Units: deformation d (m), force F (N), stiffness (N/m).
//! The viscous part c v is left to the FE code's damping matrix (OpenSees adds C v itself).

use crate::law::{Conditions, DamperLaw, MemoryState, Predictor};

pub struct LawElement<'a> {
    committed: Predictor<'a>,
    trial: Predictor<'a>,
    force: f64,
    tangent: f64,
    initial: f64,
    /// u_y (m): the scale of the difference quotient.
    uy: f64,
}

impl<'a> LawElement<'a> {
    /// At rest at d = 0 with z = 0, the sand as consolidated (no travel yet).
    pub fn new(law: &'a DamperLaw, c: &Conditions) -> Self {
        let p = law.predictor(c);
        // dF/du at rest: Q Phi_u(0) M(0) dz/du with Phi_u(0) = 1 and dz/du = 1 / u_y at z = 0
        let uy = law.uy_over_r * c.radius;
        let at_rest = law.memory(c).factor_in(&MemoryState::default());
        let initial = law.strength(c) * at_rest / uy;
        LawElement {
            committed: p.clone(),
            trial: p,
            force: 0.0,
            tangent: initial,
            initial,
            uy,
        }
    }

    /// Trial deformation d (m) from the committed state; returns the hysteretic force (N).
    /// The tangent is the one-sided difference quotient over h = 1e-6 u_y in the direction
    /// the piston moves (from the committed state, the direction of z when it has not moved):
    /// the branch Newton is on.
    pub fn set_trial(&mut self, d: f64) -> f64 {
        self.trial = self.committed.clone();
        self.force = self.trial.step(d, 0.0);
        let towards = d - self.committed.u;
        let sign = if towards != 0.0 {
            towards.signum()
        } else if self.committed.z != 0.0 {
            self.committed.z.signum()
        } else {
            1.0
        };
        let h = sign * 1e-6 * self.uy;
        let mut probe = self.committed.clone();
        let f = probe.step(d + h, 0.0);
        self.tangent = (f - self.force) / h;
        self.force
    }

    pub fn force(&self) -> f64 {
        self.force
    }

    /// dF/dd at the trial state (N/m).
    pub fn tangent(&self) -> f64 {
        self.tangent
    }

    /// dF/dd at rest, Q M(0) / u_y (N/m): M(0) = 1 + a_v for the travel memory, 1 for the
    /// territory memory (its excess starts at 0).
    pub fn initial_tangent(&self) -> f64 {
        self.initial
    }

    /// The trial state becomes the committed one (the FE code's step converged).
    pub fn commit(&mut self) {
        self.committed = self.trial.clone();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::phi::Phi;

    fn law() -> DamperLaw {
        DamperLaw {
            pi_sd: 20.0,
            phi: Phi {
                x_max: 2.0,
                coefficients: vec![1.0, 1.2, 1.6],
            },
            uy_over_r: 0.05,
            n: 1.5,
            beta: 1.5,
            dnu: 0.2,
            virgin_gain: 0.3,
            virgin_travel_over_r: 2.0,
            ..Default::default()
        }
    }

    const C: Conditions = Conditions {
        pressure: 1e6,
        radius: 0.03,
    };

    /// Newton's iterates inside a step leave no trace: trying several displacements before
    /// each commit gives the forces of the law stepped through the converged ones alone.
    #[test]
    fn committed_history_is_the_law_on_the_converged_displacements() {
        let law = law();
        let u: Vec<f64> = (0..=800)
            .map(|k| 0.05 * (2.0 * std::f64::consts::PI * k as f64 / 200.0).sin())
            .collect();
        let ours = law.simulate(&C, &u, None);
        let mut e = LawElement::new(&law, &C);
        for (k, &uk) in u.iter().enumerate().skip(1) {
            // an overshoot and an undershoot first, as Newton might try
            e.set_trial(uk + 0.01);
            e.set_trial(uk - 0.003);
            let f = e.set_trial(uk);
            e.commit();
            assert_eq!(f, ours[k], "sample {k}");
        }
    }

    /// The tangent is dF/dd: on a loading branch it matches a centred difference of the law,
    /// and at rest it is Q (1 + a_v) / u_y.
    #[test]
    fn tangent_is_the_derivative_of_the_force() {
        let law = law();
        let mut e = LawElement::new(&law, &C);
        let q = law.strength(&C);
        let k0 = q * 1.3 / (0.05 * 0.03);
        assert!((e.initial_tangent() - k0).abs() < 1e-9 * k0);
        for k in 1..=50 {
            e.set_trial(k as f64 * 2e-4);
            e.commit();
        }
        let d = 0.0102;
        e.set_trial(d);
        let kt = e.tangent();
        let h = 1e-7;
        let mut a = LawElement::new(&law, &C);
        let mut b = LawElement::new(&law, &C);
        for k in 1..=50 {
            a.set_trial(k as f64 * 2e-4);
            a.commit();
            b.set_trial(k as f64 * 2e-4);
            b.commit();
        }
        let centred = (a.set_trial(d + h) - b.set_trial(d - h)) / (2.0 * h);
        assert!(
            (kt - centred).abs() <= 1e-3 * centred.abs().max(1e-3 * k0),
            "tangent {kt} vs centred difference {centred}"
        );
        assert!(
            kt > 0.0 && kt < k0,
            "{kt} on the loading branch, below k0 {k0}"
        );
    }
}
