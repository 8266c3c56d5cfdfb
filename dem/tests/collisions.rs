//! Engine physics against analytic results: two-body impacts and energy conservation.

mod common;
use common::{params, ZONES};

use dem::contact::rolling::NoRolling;
use dem::grains::Grains;
use dem::math::{Rng, V3};
use dem::shape::Spheres;
use dem::system::{Chunks, Record, System};
use dem::walls::{cylinder, plate, ContactClass, Group, Wall, WallShape};

/// Head-on impact of two equal spheres; returns (restitution, contact duration, m_eff).
fn head_on(beta: f64, safety: f64) -> (f64, f64, f64) {
    let r = 0.003;
    let v0 = 0.5;
    let mut g = Grains::default();
    g.push(
        V3::new(-0.0035, 0.0, 0.0),
        V3::new(v0, 0.0, 0.0),
        r,
        r,
        2660.0,
    );
    g.push(
        V3::new(0.0035, 0.0, 0.0),
        V3::new(-v0, 0.0, 0.0),
        r,
        r,
        2660.0,
    );
    let m_eff = g.m[0] / 2.0;
    let k = 1e7;
    let dt_c = dem::system::critical_dt(g.m[0], k);
    let mut s: System<Spheres, NoRolling> = System::new(
        Spheres,
        g,
        vec![],
        params(beta, 0.5, k),
        ZONES,
        safety * dt_c,
        0.5e-3,
        Chunks::default(),
    );
    let overlap = |s: &System<Spheres, NoRolling>| {
        let d = (s.grains().x[1] - s.grains().x[0]).norm();
        2.0 * r - d
    };
    let (mut t_in, mut t_out) = (None, None);
    let mut prev = overlap(&s);
    let mut prev_t = s.time();
    while t_out.is_none() {
        s.step(Record::NONE, None);
        let now = overlap(&s);
        // positions after the step belong to time + dt: interpolate the zero crossings
        let t = s.time();
        if prev <= 0.0 && now > 0.0 {
            t_in = Some(prev_t + (t - prev_t) * (-prev) / (now - prev));
        }
        if t_in.is_some() && prev > 0.0 && now <= 0.0 {
            t_out = Some(prev_t + (t - prev_t) * prev / (prev - now));
        }
        prev = now;
        prev_t = t;
        assert!(s.steps() < 10_000_000);
    }
    // separation velocity (no force acts once apart)
    for _ in 0..5 {
        s.step(Record::NONE, None);
    }
    let vrel = (s.grains().v[1] - s.grains().v[0]).x;
    // grains may have been reordered: take the magnitude
    (
        vrel.abs() / (2.0 * v0),
        t_out.unwrap() - t_in.unwrap(),
        m_eff,
    )
}

#[test]
fn restitution_matches_damping_ratio() {
    for beta in [0.05, 0.1, 0.3] {
        let (e, duration, m_eff) = head_on(beta, 0.05);
        let e_th = (-std::f64::consts::PI * beta / (1.0 - beta * beta).sqrt()).exp();
        assert!(
            (e - e_th).abs() / e_th < 0.01,
            "beta {beta}: e {e} vs {e_th}"
        );
        // damped half period pi / (omega_0 sqrt(1 - beta^2))
        let t_th = std::f64::consts::PI * (m_eff / 1e7).sqrt() / (1.0 - beta * beta).sqrt();
        assert!(
            (duration - t_th).abs() / t_th < 0.01,
            "beta {beta}: duration {duration} vs {t_th}"
        );
        if beta <= 0.1 {
            // and the undamped pi sqrt(m_eff / k) the reference quotes, within 1 %
            let t0 = std::f64::consts::PI * (m_eff / 1e7).sqrt();
            assert!((duration - t0).abs() / t0 < 0.01);
        }
    }
}

#[test]
fn elastic_impact_at_default_step_is_accurate() {
    // at the default safety factor 0.2 an undamped impact still returns e = 1 within 1 %
    let (e, _, _) = head_on(0.0, 0.2);
    assert!((e - 1.0).abs() < 0.01, "e {e}");
}

/// Spheres `g` among `walls` with grain contacts `p`, a 0.4 mm skin, the time step set by the
/// caller.
fn walled(
    g: Grains,
    walls: Vec<Wall>,
    p: dem::contact::ContactParams,
) -> System<Spheres, NoRolling> {
    System::new(Spheres, g, walls, p, ZONES, 0.0, 0.4e-3, Chunks::default())
}

fn wall(name: &str, shape: WallShape, group: Group, k: f64, z: f64) -> Wall {
    Wall {
        name: name.into(),
        shape,
        group,
        class: ContactClass::GrainHousing,
        params: params(0.0, 0.0, k),
        z,
        vz: 0.0,
    }
}

/// A gas of grains in a closed cylinder, no damping, no friction: kinetic + strain energy is
/// conserved to 1e-4 over 1e5 steps.
#[test]
fn energy_conserved_without_dissipation() {
    let mut rng = Rng::new(11);
    let mut g = Grains::default();
    let (rc, hz) = (0.03, 0.03);
    while g.len() < 300 {
        let r = rng.range(0.002, 0.004);
        let p = V3::new(
            rng.range(-rc, rc),
            rng.range(-rc, rc),
            rng.range(-hz + r, hz - r),
        );
        if (p.x * p.x + p.y * p.y).sqrt() > rc - r {
            continue;
        }
        if (0..g.len()).any(|k| (g.x[k] - p).norm() < g.r[k] + r) {
            continue;
        }
        let v = V3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        );
        g.push(p, v, r, r, 2660.0);
    }
    let walls = vec![
        wall(
            "housing",
            WallShape::Housing(cylinder::Housing { radius: rc }),
            Group::Fixed,
            1e8,
            0.0,
        ),
        wall(
            "bottom",
            WallShape::Plate(plate::Plate { up: true }),
            Group::PlateBottom,
            1e8,
            -hz,
        ),
        wall(
            "top",
            WallShape::Plate(plate::Plate { up: false }),
            Group::PlateTop,
            1e8,
            hz,
        ),
    ];
    let mut s = walled(g, walls, params(0.0, 0.0, 1e7));
    // Half the default safety factor: the leapfrog's energy error comes from contacts that open
    // or close inside a step (the force is assumed linear over the whole step); it is a random
    // walk of about (omega dt)^2 per impact and scales as dt^2.5 over a fixed step count. This
    // gas measured 2.9e-4 at the default factor 0.2 and 3.3e-5 at 0.1.
    s.set_dt(0.1 * s.critical_dt());
    s.step(Record::ENERGY, None);
    let e0 = s.ledger().kinetic + s.ledger().zones.total_strain();
    let mut worst: f64 = 0.0;
    for k in 1..100_000 {
        let sample = k % 500 == 0;
        s.step(if sample { Record::ENERGY } else { Record::NONE }, None);
        if sample {
            let e = s.ledger().kinetic + s.ledger().zones.total_strain();
            worst = worst.max((e - e0).abs() / e0);
        }
    }
    assert_eq!(s.diagnostics().lost_contacts, 0);
    assert!(
        s.diagnostics().rebuilds > 10,
        "the list must have been rebuilt"
    );
    println!("energy drift {worst:.3e}");
    assert!(worst < 1e-4, "energy drift {worst}");
}

/// A grain squeezed between two plates at a fixed overlap slides with an initial velocity:
/// each plate's shear force never exceeds mu F_n, and the slip work equals mu F_n times the
/// distance slid at both contacts (minus the elastic shear displacement before sliding), up
/// to the turning point where the grain stops.
#[test]
fn sliding_on_walls_obeys_coulomb() {
    let r = 0.003;
    let delta = 1e-7; // F_n = 10 N per plate
    let mu = 0.3;
    let k = 1e8;
    let mut g = Grains::default();
    g.push(V3::zeros(), V3::new(1.0, 0.0, 0.0), r, r, 2660.0);
    let mut walls = vec![
        wall(
            "bottom",
            WallShape::Plate(plate::Plate { up: true }),
            Group::PlateBottom,
            k,
            -(r - delta),
        ),
        wall(
            "top",
            WallShape::Plate(plate::Plate { up: false }),
            Group::PlateTop,
            k,
            r - delta,
        ),
    ];
    for w in &mut walls {
        w.params.friction = mu;
    }
    let mut s = walled(g, walls, params(0.0, 0.5, 1e7));
    s.set_dt(0.2 * s.critical_dt());
    let fnorm = k * delta;
    let x0 = s.grains().x[0].x;
    let mut stopped = false;
    for _ in 0..200_000 {
        s.step(Record::ENERGY, None);
        for name in ["bottom", "top"] {
            let f = s.wall_force(s.wall_id(name).unwrap());
            let shear = (f.x * f.x + f.y * f.y).sqrt();
            assert!(
                shear <= mu * f.z.abs() * (1.0 + 1e-9),
                "shear {shear} > mu Fn"
            );
            assert!((f.z.abs() - fnorm).abs() < 1e-6 * fnorm);
        }
        // stop at the turning point: the slider held the whole way, the springs at the limit
        if s.grains().v[0].x <= 0.0 {
            stopped = true;
            break;
        }
    }
    assert!(stopped, "the grain must stop");
    let travel = s.grains().x[0].x - x0;
    let elastic = mu * fnorm / k;
    assert!(
        travel > 100.0 * elastic,
        "the grain must slide well past the elastic limit"
    );
    let expected = 2.0 * mu * fnorm * (travel - elastic);
    let slip = s.ledger().zones.total_slip();
    assert!(
        (slip - expected).abs() / expected < 0.01,
        "slip work {slip} vs mu Fn d = {expected}"
    );
    // the slider took the kinetic energy: 1/2 m v0^2 = slip + what the springs still hold
    let ke0 = 0.5 * s.grains().m[0];
    let stored = s.ledger().zones.total_strain() - 2.0 * 0.5 * k * delta * delta;
    assert!((ke0 - slip - stored).abs() / ke0 < 1e-3);
    // no spin: the two friction torques cancel
    assert!(s.grains().w[0].norm() < 1e-6);
}
