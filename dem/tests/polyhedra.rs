//! Polyhedral grains against analytic results: contact geometry, restitution, conservation of
//! momentum and angular momentum, energy.

mod common;
use common::{params, ZONES};
use dem::contact::ContactParams;

use dem::contact::rolling::NoRolling;
use dem::grains::Grains;
use dem::math::{Rng, V3};
use dem::poly::rigid::{self, Quat};
use dem::poly::template::{library, Template, TemplateSpec};
use dem::poly::Polyhedra;
use dem::shape::Shape;
use dem::system::{Chunks, Record, System};
use dem::walls::{piston, plate, ContactClass, Group, Wall, WallShape};
use std::f64::consts::PI;

const RHO: f64 = 2660.0;

/// A library of `count` angular-sand templates (the scene defaults) from `seed`.
fn sand(count: usize, seed: u64) -> Vec<Template> {
    library(&TemplateSpec::sand(count, seed)).unwrap()
}

/// The separation at which `delta(separation)` falls to 1 um (bisection from deep to apart).
fn one_micron(delta: impl Fn(f64) -> f64) -> f64 {
    let (mut lo, mut hi) = (0.0, 0.02);
    for _ in 0..80 {
        let m = 0.5 * (lo + hi);
        if delta(m) > 1e-6 {
            lo = m
        } else {
            hi = m
        }
    }
    lo
}

/// A cube of unit equivalent radius (volume 4 pi / 3) as a template.
fn cube() -> Template {
    let h = (4.0 / 3.0 * PI).cbrt() / 2.0;
    let vertices: Vec<V3> = (0..8)
        .map(|k| {
            let s = |b: usize| if k >> b & 1 == 1 { h } else { -h };
            V3::new(s(0), s(1), s(2))
        })
        .collect();
    Template::from_convex(&vertices, 0.15).unwrap()
}

/// Grains of equivalent radius r at the given places, orientations and velocities.
fn grains(shape: &Polyhedra, r: f64, bodies: &[(V3, Quat, V3, V3)]) -> Grains {
    let mut g = Grains::default();
    for (k, (x, q, v, w)) in bodies.iter().enumerate() {
        let rb = r * shape.bound_ratio(k);
        g.push(*x, *v, rb, rb, RHO);
        shape.dress(&mut g, k, RHO);
        g.q[k] = *q;
        // the angular momentum that gives world angular velocity w
        let b = q.inverse_transform_vector(w).component_mul(&g.ib[k]);
        g.l[k] = q.transform_vector(&b);
        g.w[k] = *w;
    }
    g
}

fn system(
    shape: Polyhedra,
    g: Grains,
    walls: Vec<Wall>,
    p: ContactParams,
    safety: f64,
) -> System<Polyhedra, NoRolling> {
    let dt = safety * dem::system::critical_dt(g.min_mass(), p.kn);
    System::new(shape, g, walls, p, ZONES, dt, 0.5e-3, Chunks::default())
}

fn wall(shape: WallShape, z: f64) -> Wall {
    Wall {
        name: "w".into(),
        shape,
        group: Group::Fixed,
        class: ContactClass::GrainHousing,
        params: params(0.0, 0.0, 1e8),
        z,
        vz: 0.0,
    }
}

/// Aligned cubes face to face: the normal and the contact point are exact, and the contact
/// is a linear spring (every sub-contact of the two faces overlaps as much, so the effective
/// overlap and the force grow in proportion to the overlap); a rotated cube's lowest corner
/// on a plate and a cube face on a piston sphere touch at one feature, with the exact depth.
#[test]
fn contact_geometry_of_cubes() {
    let shape = Polyhedra::new(vec![cube()], 1);
    let r = 0.003;
    let h = r * (4.0 / 3.0 * PI).cbrt() / 2.0;
    let pair = |overlap: f64| {
        let g = grains(
            &shape,
            r,
            &[
                (
                    V3::new(0.01, 0.002, 0.0),
                    Quat::identity(),
                    V3::zeros(),
                    V3::zeros(),
                ),
                (
                    V3::new(0.01 + 2.0 * h - overlap, 0.002, 0.0),
                    Quat::identity(),
                    V3::zeros(),
                    V3::zeros(),
                ),
            ],
        );
        shape.pair(&g, 0, 1).expect("overlapping cubes touch")
    };
    let (c, c2) = (pair(1e-5), pair(2e-5));
    // the faces' sub-contacts: 4 + 4 corners against 3 faces each, and the crossing edges
    assert!(c.delta > 1e-5 && c.delta < 2e-5, "delta {}", c.delta);
    assert!(
        (c2.delta / c.delta - 2.0).abs() < 1e-9,
        "{} {}",
        c.delta,
        c2.delta
    );
    assert!((c2.gain - c.gain).abs() < 1e-9 * c.gain);
    assert!((c.n - V3::x()).norm() < 1e-12, "n {:?}", c.n);
    assert!(c.couple.norm() < 1e-15 * r, "couple {:?}", c.couple);
    // the contact point lies on the mid-plane of the overlap, on the line of centres
    assert!(
        (c.arm_a - V3::new(h - 0.5e-5, 0.0, 0.0)).norm() < 1e-12,
        "{:?}",
        c.arm_a
    );
    assert!((c.arm_b + V3::new(h - 0.5e-5, 0.0, 0.0)).norm() < 1e-12);
    let apart = grains(
        &shape,
        r,
        &[
            (V3::zeros(), Quat::identity(), V3::zeros(), V3::zeros()),
            (
                V3::new(2.0 * h + 1e-6, 0.0, 0.0),
                Quat::identity(),
                V3::zeros(),
                V3::zeros(),
            ),
        ],
    );
    assert!(shape.pair(&apart, 0, 1).is_none());

    // a cube on a corner (turned about x then y), just into the bottom plate at z = 0: its
    // lowest point is the rounding below its core's lowest corner
    let q = Quat::from_euler_angles(PI / 4.0, (1.0 / 2f64.sqrt()).atan(), 0.0);
    let t = cube();
    let round = t.rounding * r;
    let lowest = t
        .vertices
        .iter()
        .map(|v| q.transform_vector(&(v * (r * t.core))).z)
        .fold(f64::INFINITY, f64::min)
        - round;
    let z = -lowest - 2e-6;
    let g = grains(
        &shape,
        r,
        &[(V3::new(0.05, 0.0, z), q, V3::zeros(), V3::zeros())],
    );
    let floor = wall(WallShape::Plate(plate::Plate { up: true }), 0.0);
    let c = shape.wall(&g, 0, &floor).expect("the corner touches");
    assert!((c.delta - 2e-6).abs() < 1e-12, "delta {}", c.delta);
    assert!((c.n - V3::z()).norm() < 1e-12);
    // one vertex in: the contact point is that vertex, under the centre
    assert!(
        c.arm_b.x.abs() < 1e-9 && c.arm_b.y.abs() < 1e-9,
        "{:?}",
        c.arm_b
    );

    // a face on a piston sphere of radius 30 mm: depth along the line of centres
    let ball = wall(
        WallShape::Sphere(piston::SphereBody {
            radius: 0.03,
            offset: 0.0,
        }),
        0.0,
    );
    let g = grains(
        &shape,
        r,
        &[(
            V3::new(0.03 + h - 3e-6, 0.0, 0.0),
            Quat::identity(),
            V3::zeros(),
            V3::zeros(),
        )],
    );
    let c = shape.wall(&g, 0, &ball).expect("touches the sphere");
    assert!((c.delta - 3e-6).abs() < 1e-9, "delta {}", c.delta);
    assert!((c.n - V3::x()).norm() < 1e-6, "n {:?}", c.n);
}

/// Head-on impact of aligned cubes: restitution exp(-beta pi / sqrt(1 - beta^2)) as for any
/// linear spring-dashpot, and no spin. The faces' sub-contacts make the spring k gain^2
/// (`Geom::gain`) and the dashpot c_n gain, which keeps the damping ratio; the step is
/// 0.02 of the period scale sqrt(m / (k gain^2)) of that stiffness.
#[test]
fn cube_restitution_matches_damping_ratio() {
    for beta in [0.0, 0.05, 0.1, 0.3] {
        let shape = Polyhedra::new(vec![cube()], 1);
        let r = 0.003;
        let h = r * (4.0 / 3.0 * PI).cbrt() / 2.0;
        let v0 = 0.5;
        let g = grains(
            &shape,
            r,
            &[
                (
                    V3::new(-h - 2e-4, 0.001, 0.0),
                    Quat::identity(),
                    V3::new(v0, 0.0, 0.0),
                    V3::zeros(),
                ),
                (
                    V3::new(h + 2e-4, 0.001, 0.0),
                    Quat::identity(),
                    V3::new(-v0, 0.0, 0.0),
                    V3::zeros(),
                ),
            ],
        );
        let mut flat = g.clone();
        flat.x[1].x = flat.x[0].x + 2.0 * h - 1e-6;
        let gain = shape.pair(&flat, 0, 1).expect("face on face").gain;
        let mut s = system(shape, g, vec![], params(beta, 0.5, 1e7), 0.02 / gain);
        let mut touched = false;
        for _ in 0..200_000 {
            s.step(Record::NONE, None);
            let gap = s.grains().x[1].x - s.grains().x[0].x - 2.0 * h;
            touched |= gap < 0.0;
            if touched && gap > 1e-4 {
                break;
            }
        }
        assert!(touched);
        let e = (s.grains().v[1].x - s.grains().v[0].x) / (2.0 * v0);
        let expected = (-beta * PI / (1.0 - beta * beta).sqrt()).exp();
        eprintln!(
            "beta {beta}: e {e} vs {expected} spin {}",
            s.grains().w.iter().map(|w| w.norm()).fold(0.0, f64::max)
        );
        assert!(
            (e - expected).abs() < 0.01 * expected,
            "beta {beta}: e {e} vs {expected}"
        );
        let spin = s.grains().w.iter().map(|w| w.norm()).fold(0.0, f64::max);
        assert!(spin < 1e-6, "spin {spin}");
    }
}

/// Irregular grains colliding obliquely with friction and damping: linear momentum and the
/// total angular momentum (orbital x_n x p_{n+1/2} plus spin L_{n+1/2}) are conserved to
/// round-off, as the leapfrog and the torque-free splitting keep them exactly; without
/// dissipation the energy comes back after the collisions (to the model's accuracy).
#[test]
fn oblique_collisions_conserve_momentum_and_energy() {
    let lib = sand(8, 3);
    let mut rng = Rng::new(11);
    let mut bodies = Vec::new();
    for k in 0..8 {
        let x = V3::new(
            (k % 2) as f64 * 0.011,
            (k / 2 % 2) as f64 * 0.011,
            (k / 4) as f64 * 0.011,
        ) - V3::repeat(0.0055);
        let v = V3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        ) * 0.3
            - x * 100.0;
        let w = V3::new(
            rng.range(-50.0, 50.0),
            rng.range(-50.0, 50.0),
            rng.range(-50.0, 50.0),
        );
        let q = Quat::from_euler_angles(
            rng.range(0.0, 6.0),
            rng.range(0.0, 6.0),
            rng.range(0.0, 6.0),
        );
        bodies.push((x, q, v, w));
    }
    for (beta, mu) in [(0.0, 0.0), (0.3, 0.5), (0.0, 0.5), (0.3, 0.0)] {
        let shape = Polyhedra::new(lib.clone(), 5);
        let g = grains(&shape, 0.003, &bodies);
        let mut s = system(shape, g, vec![], params(beta, mu, 1e7), 0.05);
        let momenta = |s: &System<Polyhedra, NoRolling>| {
            let g = s.grains();
            let p: V3 = (0..g.len()).map(|i| g.v[i] * g.m[i]).sum();
            let j: V3 = (0..g.len())
                .map(|i| g.x[i].cross(&(g.v[i] * g.m[i])) + g.l[i])
                .sum();
            let e: f64 = (0..g.len())
                .map(|i| {
                    0.5 * g.m[i] * g.v[i].norm_squared() + rigid::energy(&g.q[i], &g.l[i], &g.ib[i])
                })
                .sum();
            (p, j, e)
        };
        let (p0, j0, e0) = momenta(&s);
        let mut contacts = 0;
        for _ in 0..40_000 {
            s.step(Record::NONE, None);
            contacts += s.touching_pairs().count();
        }
        assert!(
            contacts > 100,
            "the grains must collide ({contacts} contact-steps)"
        );
        let (p1, j1, e1) = momenta(&s);
        eprintln!("beta {beta} mu {mu}: e {e0} -> {e1}, contacts {contacts}");
        let scale_p = s.grains().m.iter().sum::<f64>();
        if std::env::var("DBG").is_ok() {
            continue;
        }
        assert!(
            (p1 - p0).norm() < 1e-12 * scale_p,
            "momentum {p0:?} -> {p1:?}"
        );
        assert!(
            (j1 - j0).norm() < 1e-9 * j0.norm().max(1e-9),
            "angular momentum {j0:?} -> {j1:?}"
        );
        if beta == 0.0 && mu == 0.0 {
            assert_eq!(s.touching_pairs().count(), 0, "still touching at the end");
            // Measured: -3.0e-4 at dt = 0.05 sqrt(m/k) (leapfrog over the impacts). With the
            // contact point at the centre of the whole overlap band instead of the deepest
            // feature it was +1.7 %, and with EPA's witness points x100.
            assert!((e1 - e0).abs() < 1e-3 * e0, "energy {e0} -> {e1}");
        } else {
            assert!(
                e1 < 0.9 * e0,
                "damping and friction must dissipate: {e0} -> {e1}"
            );
        }
    }
}

/// The contact is conservative: the spring force is the gradient of the contact energy
/// 1/2 k delta^2 with respect to B's position (gain n), and the torques its gradients with
/// respect to either body's rotation (the force's moment through the contact point plus the
/// couple), checked by central differences at random contacts of 1 um overlap. The one-sided
/// slopes must agree everywhere: the energy has no kink where the nearest features change.
#[test]
fn contact_force_is_the_gradient_of_the_overlap() {
    let lib = sand(8, 3);
    let shape = Polyhedra::new(lib, 5);
    let mut rng = Rng::new(2);
    let mut checked = 0;
    for _ in 0..40 {
        let q1 = Quat::from_euler_angles(
            rng.range(0.0, 6.0),
            rng.range(0.0, 6.0),
            rng.range(0.0, 6.0),
        );
        let q2 = Quat::from_euler_angles(
            rng.range(0.0, 6.0),
            rng.range(0.0, 6.0),
            rng.range(0.0, 6.0),
        );
        let dir = V3::new(1.0, rng.range(-0.5, 0.5), rng.range(-0.5, 0.5)).normalize();
        let make = |sep: f64, ra: Quat, rb: Quat, dx: V3| {
            grains(
                &shape,
                0.003,
                &[
                    (V3::zeros(), ra * q1, V3::zeros(), V3::zeros()),
                    (dir * sep + dx, rb * q2, V3::zeros(), V3::zeros()),
                ],
            )
        };
        let delta = |ra: Quat, rb: Quat, dx: V3, sep: f64| {
            shape
                .pair(&make(sep, ra, rb, dx), 0, 1)
                .map(|c| c.delta)
                .unwrap_or(0.0)
        };
        let one = Quat::identity();
        let lo = one_micron(|m| delta(one, one, V3::zeros(), m));
        let c = shape.pair(&make(lo, one, one, V3::zeros()), 0, 1).unwrap();
        let (e, a) = (1e-9, 1e-7);
        let mut smooth = true;
        let mut worst = 0.0f64;
        for k in 0..3 {
            let ax = V3::ith(k, 1.0);
            let dx = ax * e;
            let g = (delta(one, one, dx, lo) - delta(one, one, -dx, lo)) / (2.0 * e);
            worst = worst.max((g + c.gain * c.n[k]).abs());
            let (rp, rm) = (
                Quat::from_scaled_axis(ax * a),
                Quat::from_scaled_axis(ax * -a),
            );
            let twist = c.couple[k] / c.delta;
            for (body, expect) in [
                (0, c.gain * c.arm_a.cross(&c.n)[k] + twist),
                (1, -c.gain * c.arm_b.cross(&c.n)[k] - twist),
            ] {
                let (p, m) = if body == 0 {
                    (
                        delta(rp, one, V3::zeros(), lo),
                        delta(rm, one, V3::zeros(), lo),
                    )
                } else {
                    (
                        delta(one, rp, V3::zeros(), lo),
                        delta(one, rm, V3::zeros(), lo),
                    )
                };
                let (up, down) = ((p - c.delta) / a, (c.delta - m) / a);
                if (up - down).abs() > 1e-3 * 0.003 {
                    smooth = false;
                }
                worst = worst.max(((p - m) / (2.0 * a) - expect).abs() / 0.003);
            }
        }
        if smooth {
            checked += 1;
            assert!(worst < 1e-4, "gradient mismatch {worst:e} at {c:?}");
        }
    }
    // the sub-contacts' energy has no kink anywhere: every contact is smooth
    assert_eq!(checked, 40, "only {checked} of 40 contacts are smooth");
}

/// Every wall kind's contact is conservative too, and smooth: the same check for the rod,
/// housing, plate, piston sphere and cube.
#[test]
fn wall_contacts_are_gradients_of_the_overlap() {
    use dem::walls::cylinder;
    let lib = sand(8, 4);
    let shape = Polyhedra::new(lib, 9);
    let walls = [
        (
            wall(WallShape::Rod(cylinder::Rod { radius: 0.02 }), 0.0),
            V3::x(),
        ),
        (
            wall(
                WallShape::Housing(cylinder::Housing { radius: 0.0945 }),
                0.0,
            ),
            -V3::x(),
        ),
        (
            wall(WallShape::Plate(plate::Plate { up: true }), -0.05),
            V3::z(),
        ),
        (
            wall(
                WallShape::Sphere(piston::SphereBody {
                    radius: 0.03,
                    offset: 0.0,
                }),
                0.0,
            ),
            V3::new(0.3, 1.0, 0.2).normalize(),
        ),
        (
            wall(
                WallShape::Cube(piston::CubeBody {
                    half: 0.024,
                    offset: 0.0,
                }),
                0.0,
            ),
            V3::new(1.0, 0.2, -0.1).normalize(),
        ),
    ];
    let mut rng = Rng::new(5);
    for (w, out) in &walls {
        let mut checked = 0;
        for _ in 0..20 {
            let q = Quat::from_euler_angles(
                rng.range(0.0, 6.0),
                rng.range(0.0, 6.0),
                rng.range(0.0, 6.0),
            );
            // start well inside the wall along `out` from its surface and bisect outwards
            let surface = match &w.shape {
                WallShape::Rod(_) => V3::new(0.02, 0.0, 0.0),
                WallShape::Housing(_) => V3::new(0.0945, 0.0, 0.0),
                WallShape::Plate(_) => V3::new(0.05, 0.0, -0.05),
                WallShape::Sphere(_) => out * 0.03,
                _ => *out * 0.024 / out.x,
            };
            let at = |s: f64, rq: Quat, dx: V3| {
                grains(
                    &shape,
                    0.003,
                    &[(surface + out * s + dx, rq * q, V3::zeros(), V3::zeros())],
                )
            };
            let delta = |s: f64, rq: Quat, dx: V3| {
                shape
                    .wall(&at(s, rq, dx), 0, w)
                    .map(|c| c.delta)
                    .unwrap_or(0.0)
            };
            let lo = one_micron(|m| delta(m, Quat::identity(), V3::zeros()));
            let one = Quat::identity();
            let Some(c) = shape.wall(&at(lo, one, V3::zeros()), 0, w) else {
                continue;
            };
            let (e, a) = (1e-9, 1e-7);
            let mut smooth = true;
            let mut worst = 0.0f64;
            for k in 0..3 {
                let ax = V3::ith(k, 1.0);
                let g = (delta(lo, one, ax * e) - delta(lo, one, -ax * e)) / (2.0 * e);
                worst = worst.max((g + c.gain * c.n[k]).abs());
                let (p, m) = (
                    delta(lo, Quat::from_scaled_axis(ax * a), V3::zeros()),
                    delta(lo, Quat::from_scaled_axis(ax * -a), V3::zeros()),
                );
                if ((p - c.delta) / a - (c.delta - m) / a).abs() > 3e-6 {
                    smooth = false;
                }
                let expect = -c.gain * c.arm_b.cross(&c.n)[k] - c.couple[k] / c.delta;
                worst = worst.max(((p - m) / (2.0 * a) - expect).abs() / 0.003);
            }
            if smooth {
                checked += 1;
                assert!(
                    worst < 1e-6,
                    "{:?}: gradient mismatch {worst:e} at {c:?}",
                    w.shape
                );
            }
        }
        assert_eq!(checked, 20, "{:?}: only {checked} of 20 smooth", w.shape);
    }
}

/// Cubes of r = 3 mm (the top one) stacked face to face between two plates, squeezed 20 um at
/// each contact, undamped, the top one set rocking, for 10 ms: the ledger error is the
/// leapfrog's, below 1e-3 of the rocking energy at dt = 0.05 sqrt(m/k) and falling as dt^2
/// without friction (at least 8 times from 0.2 sqrt(m/k), unless already at round-off; the
/// incremental shear spring of friction is first order, and there the 1e-3 holds at both
/// steps); a kink in the contact energy would make it fall as dt, and a pumped rocking grow.
/// The top cube's spin stays below twice its first spin. `sizes`: the radius of each cube over
/// the top one's, bottom up.
fn assert_rocks_without_gaining_energy(sizes: &[f64], mu: f64) {
    let mut residuals = [0.0; 2];
    for (k, safety) in [0.2, 0.05].into_iter().enumerate() {
        let (residual, rocking, top, spin) = rock(sizes, mu, safety);
        eprintln!(
            "safety {safety}: residual {residual:.3e} J of {rocking:.3e} J, top spin {top:.1}"
        );
        assert!(top < 2.0 * spin, "safety {safety}: spin grew to {top}");
        residuals[k] = residual.abs() / rocking;
    }
    assert!(
        residuals[1] < 1e-3,
        "residual {:e} of the rocking energy",
        residuals[1]
    );
    if mu == 0.0 {
        assert!(
            residuals[0] < 1e-6 || residuals[0] > 8.0 * residuals[1],
            "the residual falls less than as dt^2: {residuals:?}"
        );
    } else {
        assert!(
            residuals[0] < 1e-3,
            "residual {residuals:?} of the rocking energy"
        );
    }
}

/// One run of [`assert_rocks_without_gaining_energy`]: the ledger residual, the rocking
/// energy, the top cube's largest spin and its first spin.
fn rock(sizes: &[f64], mu: f64, safety: f64) -> (f64, f64, f64, f64) {
    let shape = Polyhedra::new(vec![cube()], 1);
    let r = 0.003;
    let half = |k: usize| sizes[k] * r * (4.0 / 3.0 * PI).cbrt() / 2.0;
    let d0 = 2e-5;
    let spin = V3::new(30.0, 10.0, 0.0);
    let mut g = Grains::default();
    // z: the top of the cube below (the floor first); each cube sinks d0 into it
    let mut z = 0.0;
    for k in 0..sizes.len() {
        let centre = z - d0 + half(k);
        let top = k + 1 == sizes.len();
        let rb = sizes[k] * r * shape.bound_ratio(k);
        g.push(V3::new(0.0, 0.0, centre), V3::zeros(), rb, rb, RHO);
        shape.dress(&mut g, k, RHO);
        g.q[k] = Quat::identity();
        if top {
            g.l[k] = spin.component_mul(&g.ib[k]);
            g.w[k] = spin;
        }
        z = centre + half(k);
    }
    let n = sizes.len();
    let floor = wall(WallShape::Plate(plate::Plate { up: true }), 0.0);
    let roof = wall(WallShape::Plate(plate::Plate { up: false }), z - d0);
    let mut s = system(shape, g, vec![floor, roof], params(0.0, mu, 1e8), safety);
    s.step(Record::ENERGY, None);
    s.reset_ledger();
    let mut top = 0.0f64;
    while s.time() < 0.01 {
        s.step(Record::ENERGY, None);
        top = top.max(s.grains().w[n - 1].norm());
    }
    (s.ledger().residual(), s.ledger().kinetic0, top, spin.norm())
}

/// A cube squeezed between two plates and set rocking keeps its energy: the rocking potential
/// of a face on a plate is smooth (vertex norm, `poly::vertex_contact`). With the deepest
/// vertex alone it is V-shaped, and the leapfrog pumped a 3 rad/s rocking up to 1e6 times the
/// whole energy of the contacts within 10 ms at these steps.
#[test]
fn squeezed_cube_rocks_without_gaining_energy() {
    assert_rocks_without_gaining_energy(&[1.0], 0.0);
}

/// A cube on a cube twice its size, face to face between plates, the upper one set rocking,
/// without and with friction: the same test for a grain pair. With EPA's deepest-feature
/// contact the upper cube spun up from 32 to 34,000 rad/s and the ledger lost 1.1 J against
/// 5.9e-7 J of rocking energy; the sphero-polyhedron contact's energy is smooth (measured,
/// frictionless: residual 1.4e-9, 7.2e-11 and 4.4e-12 J at dt = 0.2, 0.05, 0.0125 sqrt(m/k),
/// spin 57 rad/s at all three: the cubes trade rocking energy, converged).
///
/// Two cubes of the same size, aligned, are a degenerate case the test leaves out: every
/// corner sits on an edge of the other face, and the sub-contacts of the corners against the
/// other cube's side faces weaken as the faces slide apart. The squeezed pair then has a
/// negative lateral stiffness (measured: -8.1e6 N/m at k = 1e8 N/m, 20 um squeeze and the
/// default rounding 0.15; -2.7e7 N/m at rounding 0.05) and
/// squirts out sideways, as two frictionless blocks squeezed face to face would.
#[test]
fn stacked_cubes_rock_without_gaining_energy() {
    for mu in [0.0, 0.5] {
        assert_rocks_without_gaining_energy(&[2.0, 1.0], mu);
    }
}

/// `preparation.consolidation`: a polyhedron sample does not jam in growth (its rounded cores
/// lie inside the hulls whose volume sets the porosity), so the plates squeeze it to the
/// pressure. With the scene's friction the housing then carries well under the plate pressure
/// (K0 < 1); consolidated at the growth friction (0) first, the stress is near isotropic, as in
/// a sphere sample that jammed in growth and was relaxed. Measured on `ci-poly` at 1 MPa:
/// housing 0.43 and 0.84 MPa; the bounds sit between them with room on either side.
#[test]
fn frictionless_consolidation_confines_a_polyhedron_sample_isotropically() {
    use dem::protocol::{run, RunLimits, Silent};
    use dem::scene::{Consolidation, Scene};
    let prepare = |c: Consolidation| {
        let mut s = Scene::preset("ci-poly").unwrap();
        s.preparation.consolidation = c;
        let limits = RunLimits {
            cycles: None,
            loading_steps: Some(1),
        };
        run(&s, limits, &mut Silent).unwrap().preparation
    };
    // the two preparations are independent: one on each core
    let (fr, fl) = std::thread::scope(|s| {
        let fr = s.spawn(|| prepare(Consolidation::Frictional));
        let fl = prepare(Consolidation::Frictionless);
        (fr.join().unwrap(), fl)
    });
    for p in [&fr, &fl] {
        assert!(p.grown_plate_mpa < 0.1, "jammed in growth: {p:?}");
        assert!(p.servo_converged, "{p:?}");
        assert!((p.pressure_bottom_mpa - 1.0).abs() < 0.01, "{p:?}");
    }
    assert_eq!(fr.frictionless_servo_steps, 0);
    assert!(fl.frictionless_servo_steps > 0);
    assert!(fr.housing_radial_mpa < 0.6, "frictional: {fr:?}");
    assert!(fl.housing_radial_mpa > 0.75, "frictionless: {fl:?}");
}
