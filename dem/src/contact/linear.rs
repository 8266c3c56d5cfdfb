//! The linear contact law of the reference (PFC's linear model with its default dashpot mode):
//! normal spring k_n delta plus dashpot c_n v_n; incremental shear spring, rotated into the
//! current tangent plane each step, plus shear dashpot c_s v_t; a Coulomb slider caps the shear
//! spring force at mu k_n delta, and while it slides the shear dashpot is off, so the whole shear
//! force obeys |F_s| <= mu F_n. The normal dashpot may make the total normal force slightly
//! tensile at the end of an impact, which is what gives the analytic restitution
//! e = exp(-pi beta / sqrt(1 - beta^2)).
//!
//! Energy: the strain energy is evaluated exactly (1/2 f^2/k). The slip work uses the slip part
//! of the displacement increment with the mid-step force, (f_old + f_new)/2 . du_slip, and the
//! elastic part of the same increment changes the stored energy by exactly the spring's work, so
//! the shear ledger closes to round-off. The rotation of the history vector keeps its magnitude
//! for the same reason.

use super::{ContactEnergy, ContactParams};
use crate::math::V3;

/// Result of one evaluation of the law.
#[derive(Clone, Copy, Debug)]
pub struct LawOutput {
    /// Total contact force on body B.
    pub force: V3,
    /// Spring part of the normal force, k_n delta (>= 0): the Coulomb and rolling limits use it.
    pub normal_spring: f64,
    /// True when the Coulomb slider is active this step.
    pub sliding: bool,
    pub energy: ContactEnergy,
}

/// Rotate a stored shear vector into the tangent plane of `n`, keeping its magnitude.
///
/// The normal turns little in a step, so the rescale factor 1/sqrt(1 - e), e = (v.n)^2/|v|^2,
/// is taken from its series while e is tiny (error below 1e-15) and exactly otherwise.
#[inline]
pub fn rotate_into_plane(v: &mut V3, n: &V3) {
    let mag2 = v.norm_squared();
    if mag2 > 0.0 {
        let vn = v.dot(n);
        let t = *v - *n * vn;
        let e = vn * vn / mag2;
        let factor = if e < 1e-5 {
            1.0 + e * (0.5 + 0.375 * e)
        } else if e < 1.0 {
            (1.0 / (1.0 - e)).sqrt()
        } else {
            0.0
        };
        *v = t * factor;
    }
}

/// Evaluate the law for one step.
///
/// `n`: unit normal from A to B; `delta`: overlap (> 0); `gain`: normal spring force over
/// k_n delta (1 for a single-feature contact, see [`crate::shape::Geom::gain`]; the normal
/// dashpot is c_n gain); `vrel`: velocity of B relative to A at the
/// contact point; `shear`: the shear-spring force on B carried from the previous step (updated in
/// place); `cn`, `cs`: the normal and shear dashpot coefficients of this pair (see
/// [`ContactParams::normal_dashpot`] and [`ContactParams::shear_dashpot_ratio`]); `dt`: the step.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn evaluate(
    p: &ContactParams,
    n: &V3,
    delta: f64,
    gain: f64,
    vrel: &V3,
    shear: &mut V3,
    cn: f64,
    cs: f64,
    dt: f64,
) -> LawOutput {
    let vn = vrel.dot(n);
    let vt = *vrel - *n * vn;
    let fn_spring = p.kn * gain * delta;
    // the dashpot scales with the gain as the stiffness k gain^2 of a multi-feature contact
    // does, so that its damping ratio is the scene's
    let fn_dash = -cn * gain * vn;

    rotate_into_plane(shear, n);
    let old = *shear;
    let du = vt * dt;
    let trial = old - du * p.ks;
    let limit = p.friction * fn_spring;
    let t2 = trial.norm_squared();
    let mut energy = ContactEnergy::default();
    let sliding = t2 > limit * limit;
    let fs_dash;
    if sliding {
        let new = trial * (limit / t2.sqrt());
        // elastic part of du is (old - new)/ks, the rest slides
        let du_slip = du - (old - new) / p.ks;
        energy.slip = -0.5 * (old + new).dot(&du_slip);
        *shear = new;
        fs_dash = V3::zeros();
    } else {
        *shear = trial;
        fs_dash = vt * (-cs);
        energy.dashpot = cs * vt.norm_squared() * dt;
    }
    energy.dashpot += cn * gain * vn * vn * dt;
    energy.strain = 0.5 * (p.kn * delta * delta + shear.norm_squared() / p.ks);
    LawOutput {
        force: *n * (fn_spring + fn_dash) + *shear + fs_dash,
        normal_spring: fn_spring,
        sliding,
        energy,
    }
}

/// Energy still held by a shear spring when its contact opens: the slider releases it, so the
/// ledger books it as slip work (it is at most (mu k_n delta)^2 / 2 k_s from the last step).
#[inline]
pub fn release_on_separation(p: &ContactParams, shear: &V3) -> f64 {
    0.5 * shear.norm_squared() / p.ks
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(mu: f64, beta: f64) -> ContactParams {
        ContactParams {
            kn: 1e7,
            ks: 1e7,
            friction: mu,
            damping_ratio: beta,
            rolling_friction: 0.0,
        }
    }

    /// A contact held at fixed overlap and sheared at constant rate: the shear force grows
    /// linearly at k_s per metre, then stays at mu F_n; the slip work equals mu F_n times the
    /// distance slid beyond the elastic limit.
    #[test]
    fn coulomb_cap_and_slip_work() {
        let p = params(0.5, 0.0);
        let n = V3::z();
        let delta = 1e-5; // F_n = 100 N, cap 50 N, elastic limit 5 um
        let fnorm = p.kn * delta;
        let v = V3::new(0.01, 0.0, 0.0);
        let dt = 1e-6; // 10 nm a step
        let mut shear = V3::zeros();
        let mut slip = 0.0;
        let steps = 3000; // 30 um of travel
        let mut max_fs: f64 = 0.0;
        for k in 0..steps {
            let out = evaluate(&p, &n, delta, 1.0, &v, &mut shear, 0.0, 0.0, dt);
            let fs = (out.force - n * out.force.dot(&n)).norm();
            max_fs = max_fs.max(fs);
            assert!(fs <= p.friction * fnorm * (1.0 + 1e-12));
            if (k as f64 + 1.0) * 1e-8 < 4.9e-6 {
                assert!(!out.sliding, "slid before the elastic limit at step {k}");
                assert!((fs - p.ks * (k as f64 + 1.0) * 1e-8).abs() < 1e-9);
            }
            slip += out.energy.slip;
        }
        assert!((max_fs - 0.5 * fnorm).abs() < 1e-9);
        let travel = steps as f64 * 1e-8;
        let elastic = p.friction * fnorm / p.ks;
        let expected = p.friction * fnorm * (travel - elastic);
        assert!(
            (slip - expected).abs() / expected < 1e-3,
            "slip work {slip} vs {expected}"
        );
        // the force opposes the motion of B
        assert!(shear.x < 0.0);
    }

    /// Shear work splits exactly into the stored energy and the slip work.
    #[test]
    fn shear_ledger_closes_under_reversal() {
        let p = params(0.3, 0.0);
        let n = V3::z();
        let dt = 1e-6;
        let mut shear = V3::zeros();
        let mut work = 0.0;
        let mut slip = 0.0;
        let mut last = 0.0;
        for k in 0..4000 {
            let vx = 0.02 * (k as f64 * 0.004).sin();
            let vy = 0.01 * (k as f64 * 0.0031).cos();
            let v = V3::new(vx, vy, 0.0);
            let before = shear;
            let out = evaluate(&p, &n, 2e-5, 1.0, &v, &mut shear, 0.0, 0.0, dt);
            // work done on the contact by the imposed motion (trapezoid, minus sign: force on B)
            work += -0.5 * (before + shear).dot(&(v * dt));
            slip += out.energy.slip;
            last = out.energy.strain - 0.5 * p.kn * 4e-10;
        }
        assert!(slip > 0.0);
        assert!((work - slip - last).abs() < 1e-12 * work.abs().max(1.0));
    }

    #[test]
    fn history_rotation_keeps_magnitude() {
        let mut v = V3::new(1.0, 2.0, 0.5);
        let n = V3::new(0.0, 0.0, 1.0);
        let m = v.norm();
        rotate_into_plane(&mut v, &n);
        assert!((v.norm() - m).abs() < 1e-12);
        assert!(v.dot(&n).abs() < 1e-12);
    }
}
