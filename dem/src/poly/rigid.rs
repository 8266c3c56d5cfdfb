//! Rigid-body rotation of a grain with a full inertia tensor, in the leapfrog.
//!
//! State: orientation q(t) (body to world) and world angular momentum L(t - dt/2). A step is
//! the kick L(t + dt/2) = L(t - dt/2) + T(t) dt, then the torque-free motion over dt split into
//! exact rotations about the principal axes, R3(dt/2) R2(dt/2) R1(dt) R2(dt/2) R3(dt/2) (the
//! symmetric splitting of Dullweber, Leimkuhler and McLachlan 1997, "NO_SQUISH" of Miller et
//! al. 2002). Each sub-rotation is the exact flow of one term of the kinetic energy, so the
//! scheme is symplectic and time-reversible like the translational leapfrog: torque-free it
//! keeps the world angular momentum exactly and the kinetic energy to O(dt^2) with no drift,
//! and it reproduces the instability of spin about the intermediate axis. PFC's scheme (rotate
//! the inertia tensor into the world frame, average the angular velocity over the step) and
//! the fourth-order orientation update of the reference are first-order in that sense: their
//! energy drifts slowly. The splitting needs no iteration and no renormalization beyond the
//! quaternion's.

pub use crate::math::Quat;
use crate::math::V3;

/// Angular velocity in the world frame for orientation q, world momentum l, principal moments i.
#[inline]
pub fn omega(q: &Quat, l: &V3, i: &V3) -> V3 {
    let b = q.inverse_transform_vector(l);
    q.transform_vector(&b.component_div(i))
}

/// Rotational kinetic energy 1/2 L . omega.
#[inline]
pub fn energy(q: &Quat, l: &V3, i: &V3) -> f64 {
    let b = q.inverse_transform_vector(l);
    0.5 * b.dot(&b.component_div(i))
}

/// Exact torque-free rotation about body axis `k` for time `tau`: the body turns by
/// theta = l_k tau / I_k about axis k, and the body-frame momentum `b` turns by -theta.
#[inline]
fn sub_rotation(q: &mut Quat, b: &mut V3, i: &V3, k: usize, tau: f64) {
    let theta = b[k] * tau / i[k];
    let (s, c) = theta.sin_cos();
    let (u, v) = ((k + 1) % 3, (k + 2) % 3);
    let (bu, bv) = (b[u], b[v]);
    b[u] = c * bu + s * bv;
    b[v] = -s * bu + c * bv;
    turn_about_axis(q, k, theta);
}

/// q <- q (cos(theta/2), sin(theta/2) e_k): the product with a turn about body axis k,
/// with the terms of the general product (16 products) that multiply the turn's two zero
/// components left out. Each left-out term is a signed zero added to a sum, which changes no
/// bit of a non-zero sum, so this is the product of
/// `q * UnitQuaternion::from_axis_angle(e_k, theta)` bit for bit (nalgebra's order of the
/// remaining terms kept; the committed polyhedron runs reproduce, tests/resume.rs).
#[inline]
fn turn_about_axis(q: &mut Quat, k: usize, theta: f64) {
    let (s, c) = (theta / 2.0).sin_cos();
    let (u, v) = ((k + 1) % 3, (k + 2) % 3);
    let p = q.quaternion().coords;
    let mut r = p;
    r[3] = p[3] * c - p[k] * s;
    r[k] = p[3] * s + p[k] * c;
    r[u] = p[u] * c + p[v] * s;
    r[v] = p[v] * c - p[u] * s;
    *q = Quat::new_unchecked(nalgebra::Quaternion::from(r));
}

/// Torque-free motion of (q, l) over `dt` from the body-frame momentum `b` = q^-1 l; the
/// world momentum l is unchanged.
#[inline]
fn drift(q: &mut Quat, mut b: V3, i: &V3, dt: f64) {
    let h = 0.5 * dt;
    sub_rotation(q, &mut b, i, 2, h);
    sub_rotation(q, &mut b, i, 1, h);
    sub_rotation(q, &mut b, i, 0, dt);
    sub_rotation(q, &mut b, i, 1, h);
    sub_rotation(q, &mut b, i, 2, h);
    q.renormalize_fast();
}

/// One leapfrog step of an oriented grain under torque `t` (world): the kick of the momentum
/// at q(t), then the torque-free motion over dt. Updates q and l, returns the new world angular
/// velocity and the rotational kinetic energy in the leapfrog product form
/// 1/2 L(t - dt/2) . omega(q(t), L(t + dt/2)), the rotational twin of 1/2 m v- . v+. The
/// body-frame momentum q(t)^-1 L(t + dt/2) serves both the energy and the drift.
#[inline]
pub fn leapfrog(q: &mut Quat, l: &mut V3, i: &V3, t: &V3, dt: f64) -> (V3, f64) {
    let l_new = *l + t * dt;
    let b = q.inverse_transform_vector(&l_new);
    let energy = 0.5 * l.dot(&q.transform_vector(&b.component_div(i)));
    drift(q, b, i, dt);
    *l = l_new;
    (omega(q, &l_new, i), energy)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The turn about a body axis with the zero terms left out is nalgebra's general product
    /// bit for bit, for turns of either sign from tiny (a step's) to large.
    #[test]
    fn turn_about_an_axis_is_the_general_product_bit_for_bit() {
        let mut rng = crate::math::Rng::new(11);
        for n in 0..3000 {
            let axis = V3::new(
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            );
            let q0 = Quat::from_scaled_axis(axis * 3.0);
            let k = n % 3;
            let theta = rng.range(-1.0, 1.0) * 10f64.powi(-(n as i32 % 12));
            let mut q = q0;
            turn_about_axis(&mut q, k, theta);
            let e = nalgebra::Unit::new_unchecked(V3::ith(k, 1.0));
            let general = q0 * nalgebra::UnitQuaternion::from_axis_angle(&e, theta);
            for c in 0..4 {
                assert_eq!(
                    q.coords[c].to_bits(),
                    general.coords[c].to_bits(),
                    "axis {k}, theta {theta:e}, component {c}"
                );
            }
        }
    }

    /// Principal moments of a 1 : 0.8 : 0.6 box-like body (distinct, I1 < I2 < I3).
    const I: [f64; 3] = [1.0, 2.0, 3.0];

    fn spin(axis: usize, perturb: f64, steps: usize, dt: f64) -> (Vec<V3>, f64, f64, V3) {
        let i = V3::from(I);
        let mut q = Quat::identity();
        // spin rate 1 rad/s about `axis`, a small tilt into the other two
        let mut w = V3::repeat(perturb);
        w[axis] = 1.0;
        let l = q.transform_vector(&w.component_mul(&i));
        let e0 = energy(&q, &l, &i);
        let mut body = Vec::with_capacity(steps / 100);
        let mut worst = 0.0f64;
        for s in 0..steps {
            let b = q.inverse_transform_vector(&l);
            drift(&mut q, b, &i, dt);
            worst = worst.max((energy(&q, &l, &i) - e0).abs() / e0);
            if s % 100 == 0 {
                body.push(q.inverse_transform_vector(&l) / l.norm());
            }
        }
        (body, worst, e0, l)
    }

    /// Spin about the largest and the smallest axes stays close to the axis; energy and
    /// momentum drift less than 1e-6 over 1e5 steps.
    #[test]
    fn spin_about_extreme_axes_is_stable() {
        for axis in [0, 2] {
            let (body, worst, _, _) = spin(axis, 1e-3, 100_000, 1e-3);
            let min_align = body.iter().map(|b| b[axis].abs()).fold(1.0, f64::min);
            assert!(
                min_align > 0.999,
                "axis {axis}: alignment fell to {min_align}"
            );
            assert!(worst < 1e-6, "axis {axis}: energy error {worst:e}");
        }
    }

    /// Spin about the intermediate axis flips over (the tennis-racket effect): the body-frame
    /// momentum along that axis changes sign, repeatedly, while the energy stays put.
    #[test]
    fn spin_about_intermediate_axis_flips() {
        let (body, worst, _, _) = spin(1, 1e-3, 100_000, 1e-3);
        let flips = body.windows(2).filter(|p| p[0][1] * p[1][1] < 0.0).count();
        let min = body.iter().map(|b| b[1]).fold(1.0, f64::min);
        assert!(min < -0.99, "never flipped: lowest alignment {min}");
        assert!(flips >= 2, "flips: {flips}");
        assert!(worst < 1e-6, "energy error {worst:e}");
    }

    /// The world angular momentum is a constant of the torque-free motion and the body
    /// follows Euler's equations: compare with a fine RK4 integration of them.
    #[test]
    fn torque_free_motion_follows_euler_equations() {
        let i = V3::from(I);
        let w0 = V3::new(0.3, 1.0, 0.2);
        let dt = 1e-3;
        let steps = 5_000;
        let mut q = Quat::identity();
        let l = w0.component_mul(&i);
        for _ in 0..steps {
            let b = q.inverse_transform_vector(&l);
            drift(&mut q, b, &i, dt);
        }
        let w_split = q.inverse_transform_vector(&l).component_div(&i);
        // Euler: I1 w1' = (I2 - I3) w2 w3, cyclic
        let f = |w: &V3| {
            V3::new(
                (I[1] - I[2]) * w[1] * w[2] / I[0],
                (I[2] - I[0]) * w[2] * w[0] / I[1],
                (I[0] - I[1]) * w[0] * w[1] / I[2],
            )
        };
        let mut w = w0;
        let h = dt / 10.0;
        for _ in 0..steps * 10 {
            let k1 = f(&w);
            let k2 = f(&(w + k1 * (h / 2.0)));
            let k3 = f(&(w + k2 * (h / 2.0)));
            let k4 = f(&(w + k3 * h));
            w += (k1 + 2.0 * k2 + 2.0 * k3 + k4) * (h / 6.0);
        }
        assert!(
            (w_split - w).norm() < 1e-5 * w.norm(),
            "splitting {w_split:?} vs RK4 {w:?}"
        );
    }

    /// A constant torque about a principal axis spins the body up at T / I (the kick is exact).
    #[test]
    fn constant_torque_spins_up_at_t_over_i() {
        let i = V3::from(I);
        let mut q = Quat::identity();
        let mut l = V3::zeros();
        let t = V3::new(0.0, 0.0, 0.5);
        let dt = 1e-3;
        for _ in 0..1000 {
            l += t * dt;
            let b = q.inverse_transform_vector(&l);
            drift(&mut q, b, &i, dt);
        }
        let w = omega(&q, &l, &i);
        assert!((w.z - 0.5 / I[2]).abs() < 1e-12, "w {w:?}");
        // angle = 1/2 alpha t^2 (leapfrog: exact up to the half-step offset)
        let angle = q.angle();
        let alpha = 0.5 / I[2];
        let expected = alpha * dt * dt * (1000.0 * 1001.0 / 2.0);
        assert!((angle - expected).abs() < 1e-9, "{angle} vs {expected}");
    }
}
