//! From a scene to validated SI quantities: geometry, materials, time step, read-out layout.
//! Every check names the scene field and the accepted range.

use crate::configuration;
use crate::contact::ContactParams;
use crate::ledger::Zones;
use crate::math::V3;
use crate::poly::template::{Template, TemplateSpec};
use crate::poly::MAX_VERTICES;
use crate::scene::Shape as GrainShape;
use crate::scene::{Body, Material, PlateMode, Scene, SceneError};
use crate::system::{critical_dt, MAX_WALLS};
use crate::walls::piston::{CubeBody, SphereBody};
use crate::walls::WallShape;
use serde::Serialize;
use std::f64::consts::PI;

/// Largest sample the engine accepts (about 2 kB of state per grain).
pub const MAX_GRAINS: f64 = 2.0e7;
/// Most measurement spheres a scene may have (each is evaluated at every sample).
pub const MAX_PROBES: usize = 10_000;

/// A piston body in SI with its own contact parameters.
#[derive(Debug, Clone, Serialize)]
pub struct BodySi {
    pub shape: WallShape,
    pub params: ContactParams,
}

/// Trace samples per loading cycle when `numerics.sample_interval_s` is not given (200 before
/// 2026-12-16: the committed runs pin their interval).
pub const SAMPLES_PER_CYCLE: f64 = 400.0;

#[derive(Debug, Clone, Serialize)]
pub struct Resolved {
    /// The reference configuration the scene is, or "custom" (`configuration.rs`).
    pub configuration: String,
    /// Inner radius of the housing (m).
    pub housing_radius: f64,
    /// Housing length between the plates as built (m).
    pub length: f64,
    /// Piston rod radius (m).
    pub rod_radius: f64,
    /// The piston bodies (spheres, cubes), SI, each with its contact parameters.
    pub bodies: Vec<BodySi>,
    /// Smallest and largest grain radius (m; polyhedra: of the volume-equivalent sphere).
    pub r_min: f64,
    pub r_max: f64,
    /// Grain density (kg/m^3).
    pub density: f64,
    /// Target porosity of the sample (-).
    pub porosity: f64,
    /// Contact parameters by class: stiffness (N/m), friction (-), damping ratio (-), rolling.
    pub grain_grain: ContactParams,
    pub grain_housing: ContactParams,
    pub grain_plate: ContactParams,
    pub grain_rod: ContactParams,
    /// Target axial sand pressure p (Pa).
    pub pressure: f64,
    /// How the end plates move during loading (servo to the mean pressure, or locked).
    pub plates: PlateMode,
    /// Relative pressure tolerance of the servo (-).
    pub tolerance: f64,
    /// Piston amplitude u0 (m).
    pub amplitude: f64,
    /// Loading frequency f (Hz).
    pub frequency: f64,
    /// Loading cycles.
    pub cycles: u32,
    /// Time step and the critical step it is a safety factor of (s).
    pub dt: f64,
    pub dt_critical: f64,
    /// Verlet skin of the neighbour list (m).
    pub skin: f64,
    /// The chunks of a step's partial sums (`numerics.sum_chunk_grains`).
    pub chunks: crate::system::Chunks,
    /// Time between trace samples (s).
    pub sample_interval: f64,
    /// The dissipation zones' edges (m).
    pub zones: Zones,
    /// Radius (m) and centres (m) of the measurement spheres.
    pub probe_radius: f64,
    pub probes: Vec<V3>,
    /// Solid volume the grains must fill at the scene's porosity (m^3).
    pub free_volume: f64,
    /// Template library of polyhedral grains (None: spheres).
    #[serde(skip)]
    pub polyhedra: Option<TemplateSpec>,
    /// The template library `polyhedra` describes, built once here (the time step needs its
    /// inertias) and handed to the engine by the run (`protocol::dispatch` takes it).
    #[serde(skip)]
    pub templates: Option<Vec<Template>>,
}

/// `v` if it is in `[lo, hi]`: every number of a scene has a stated physical range (the field
/// name carries the unit), wide enough for any damper and narrow enough that derived sizes
/// (masses, time steps, forces) stay finite.
fn in_range(field: &str, v: f64, lo: f64, hi: f64) -> Result<f64, SceneError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(v)
    } else {
        Err(SceneError(format!(
            "{field} = {}: must be in [{}, {}]",
            short(v),
            short(lo),
            short(hi)
        )))
    }
}

/// The partial sums' chunks of `numerics.sum_chunk_grains` grains: 16 to 4,096 (each chunk
/// keeps its own partial ledger and wall sums, zeroed and added up at every step, so a much
/// smaller chunk costs more than it gains in balance).
pub fn sum_chunks(grains: usize) -> Result<crate::system::Chunks, SceneError> {
    const RANGE: std::ops::RangeInclusive<usize> = 16..=4096;
    if RANGE.contains(&grains) {
        return Ok(crate::system::Chunks::of_grains(grains));
    }
    Err(SceneError(format!(
        "numerics.sum_chunk_grains = {grains}: must be in [{}, {}] (grains in one chunk of a \
         step's partial sums; {} for a new scene, {} for the runs made before 2026-12-18)",
        RANGE.start(),
        RANGE.end(),
        crate::system::Chunks::default().grains,
        crate::scene::Numerics::sum_chunk_before_2026_12_18()
    )))
}

/// A number short enough for a message (1e300, not 301 digits); the command line's messages
/// use it too.
pub fn short(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Stiffness of a grain-grain contact a scene does not set (N/m).
pub const GRAIN_STIFFNESS_N_PER_M: f64 = 1e7;
/// Stiffness of a grain-wall contact a scene does not set (N/m): ten times the grains'.
pub const WALL_STIFFNESS_N_PER_M: f64 = 1e8;
/// Friction coefficient of grain-grain contacts a scene does not set.
pub const GRAIN_FRICTION: f64 = 0.5;
/// Friction coefficient of grain-wall contacts a scene does not set (steel on sand).
pub const WALL_FRICTION: f64 = 0.15;
/// Damping ratio of every contact class a scene does not set.
pub const DAMPING_RATIO: f64 = 0.1;

/// Defaults by class: grain-grain k = 1e7 N/m, mu = 0.5; walls k = 1e8 N/m, mu = 0.15;
/// damping ratio 0.1 everywhere; no rolling resistance (the constants above).
fn material(field: &str, m: &Material, wall: bool) -> Result<ContactParams, SceneError> {
    let (k, mu) = if wall {
        (WALL_STIFFNESS_N_PER_M, WALL_FRICTION)
    } else {
        (GRAIN_STIFFNESS_N_PER_M, GRAIN_FRICTION)
    };
    let kn = in_range(
        &format!("{field}.kn_n_per_m"),
        m.kn_n_per_m.unwrap_or(k),
        1.0,
        1e13,
    )?;
    let ks = in_range(
        &format!("{field}.ks_n_per_m"),
        m.ks_n_per_m.unwrap_or(k),
        1.0,
        1e13,
    )?;
    let friction = in_range(
        &format!("{field}.friction"),
        m.friction.unwrap_or(mu),
        0.0,
        10.0,
    )?;
    let damping_ratio = in_range(
        &format!("{field}.damping_ratio"),
        m.damping_ratio.unwrap_or(DAMPING_RATIO),
        0.0,
        0.99,
    )?;
    let rolling_friction = in_range(
        &format!("{field}.rolling_friction"),
        m.rolling_friction.unwrap_or(0.0),
        0.0,
        1.0,
    )?;
    Ok(ContactParams {
        kn,
        ks,
        friction,
        damping_ratio,
        rolling_friction,
    })
}

/// The template generator's parameters, checked; rolling resistance is refused (the shape
/// itself resists rolling).
fn polyhedra(s: &Scene, materials: [&ContactParams; 4]) -> Result<TemplateSpec, SceneError> {
    let names = [
        "grain_grain",
        "grain_housing",
        "grain_plate",
        "grain_piston",
    ];
    for (m, name) in materials.iter().zip(names) {
        if m.rolling_friction > 0.0 {
            return Err(SceneError(format!(
                "contact.{name}.rolling_friction = {}: rolling resistance is a stand-in for grain \
                 shape and applies to spheres only; remove it for grains.shape = \"polyhedron\"",
                m.rolling_friction
            )));
        }
    }
    let p = &s.grains.polyhedron;
    if !(1..=4096).contains(&p.templates) {
        return Err(SceneError(format!(
            "grains.polyhedron.templates = {}: must be in [1, 4096]",
            p.templates
        )));
    }
    if p.vertices_min < 6 || p.vertices_max > MAX_VERTICES || p.vertices_min > p.vertices_max {
        return Err(SceneError(format!(
            "grains.polyhedron.vertices_min = {}, vertices_max = {}: need 6 <= min <= max <= {MAX_VERTICES}",
            p.vertices_min, p.vertices_max
        )));
    }
    for (k, a) in p.aspect.iter().enumerate() {
        in_range(&format!("grains.polyhedron.aspect[{k}]"), *a, 0.2, 1.0)?;
    }
    let roughness = in_range("grains.polyhedron.roughness", p.roughness, 0.0, 0.3)?;
    let rounding = in_range("grains.polyhedron.rounding", p.rounding, 0.01, 0.3)?;
    Ok(TemplateSpec {
        count: p.templates,
        vertices: [p.vertices_min, p.vertices_max],
        aspect: p.aspect,
        roughness,
        rounding,
        seed: s.seed,
    })
}

/// How much shorter the critical step of a polyhedron is than a sphere's. A contact at lever
/// arm b on a grain of mass m and smallest principal moment I acts on the effective mass
/// m_eff = m / (1 + m b^2 / I); for a solid sphere (I = 0.4 m r^2, b = r) that is m / 3.5, which
/// `critical_dt` already allows for. Elongated hulls reach m / 13 (arm up to the bounding radius,
/// small I about the long axis), and at the sphere's step their rotation rattles: measured on a
/// 140 mm test damper, the ledger closed to 0.17 at dt = 0.2 sqrt(m/k) and 0.059 at 0.1, with
/// the dashpot work falling from 55 to 23 J. The factor is sqrt(3.5 m_eff / m) of the worst
/// template (1 for spheres).
fn rotation_factor(lib: Option<&[Template]>) -> f64 {
    let Some(lib) = lib else {
        return 1.0;
    };
    let m = 4.0 / 3.0 * PI; // unit density, unit equivalent radius
    let worst = lib
        .iter()
        .map(|t| {
            let rho = t.inertia.min() / (m * t.bound * t.bound);
            rho / (1.0 + rho)
        })
        .fold(f64::INFINITY, f64::min);
    (3.5 * worst).sqrt().min(1.0)
}

/// The space the piston bodies must fit in (SI): housing and rod radii, housing length, the
/// smallest grain radius (room for one grain beside a body) and the stroke amplitude.
struct Bore {
    housing_radius: f64,
    rod_radius: f64,
    length: f64,
    grain_radius: f64,
    amplitude: f64,
}

/// The piston section: each body's shape and contact parameters (the scene's grain-piston
/// contact, its own friction where it sets one), checked to fit beside the rod in the housing,
/// clear of the end plates over the stroke and of each other.
fn piston_bodies(s: &Scene, bore: &Bore, piston: ContactParams) -> Result<Vec<BodySi>, SceneError> {
    if s.piston.bodies.is_empty() {
        return Err(SceneError(
            "piston.bodies is empty: give at least one sphere or cube".into(),
        ));
    }
    if s.piston.bodies.len() + 4 > MAX_WALLS {
        return Err(SceneError(format!(
            "piston.bodies has {} bodies: at most {}",
            s.piston.bodies.len(),
            MAX_WALLS - 4
        )));
    }
    let (rh, rr, length, r_min, amplitude) = (
        bore.housing_radius,
        bore.rod_radius,
        bore.length,
        bore.grain_radius,
        bore.amplitude,
    );
    let mm = 1e-3;
    let mut bodies = Vec::new();
    let mut extents: Vec<(f64, f64)> = Vec::new();
    for (k, b) in s.piston.bodies.iter().enumerate() {
        let field = format!("piston.bodies[{k}]");
        let (shape, friction, half_len, reach) = match b {
            Body::Sphere {
                radius_mm,
                offset_mm,
                friction,
            } => {
                let r = in_range(&format!("{field}.radius_mm"), *radius_mm, 0.1, 1e4)? * mm;
                (
                    WallShape::Sphere(SphereBody {
                        radius: r,
                        offset: offset_mm * mm,
                    }),
                    friction,
                    r,
                    r,
                )
            }
            Body::Cube {
                edge_mm,
                offset_mm,
                friction,
            } => {
                let e = in_range(&format!("{field}.edge_mm"), *edge_mm, 0.1, 1e4)? * mm;
                (
                    WallShape::Cube(CubeBody {
                        half: e / 2.0,
                        offset: offset_mm * mm,
                    }),
                    friction,
                    e / 2.0,
                    e / 2.0 * 2f64.sqrt(),
                )
            }
        };
        let offset = match b {
            Body::Sphere { offset_mm, .. } | Body::Cube { offset_mm, .. } => *offset_mm,
        };
        if !offset.is_finite() {
            return Err(SceneError(format!(
                "{field}.offset_mm = {offset}: must be finite"
            )));
        }
        if reach + 2.0 * r_min > rh {
            return Err(SceneError(format!(
                "{field}: the body reaches {:.1} mm from the axis and does not fit in the \
                 housing (inner radius {:.1} mm, with room for one grain)",
                reach / mm,
                rh / mm
            )));
        }
        if half_len <= rr {
            return Err(SceneError(format!(
                "{field}: the body ({:.1} mm from the axis) is hidden inside the rod (radius \
                 {:.1} mm)",
                half_len / mm,
                rr / mm
            )));
        }
        let z = offset * mm;
        if (z.abs() + half_len + amplitude) >= length / 2.0 {
            return Err(SceneError(format!(
                "{field}: at offset {offset} mm with stroke amplitude {} mm the body hits an \
                 end plate (half length {} mm)",
                s.loading.amplitude_mm,
                length / 2.0 / mm
            )));
        }
        for (j, &(zj, hj)) in extents.iter().enumerate() {
            if (z - zj).abs() < half_len + hj {
                return Err(SceneError(format!(
                    "{field} overlaps piston.bodies[{j}]: move their offset_mm apart"
                )));
            }
        }
        extents.push((z, half_len));
        let mut params = piston;
        if let Some(f) = friction {
            params.friction = in_range(&format!("{field}.friction"), *f, 0.0, 10.0)?;
        }
        bodies.push(BodySi { shape, params });
    }
    Ok(bodies)
}

/// The preparation section: every number inside its physical range (the protocol reads them
/// from the scene as they are).
fn check_preparation(p: &crate::scene::Preparation) -> Result<(), SceneError> {
    in_range("preparation.insertion_scale", p.insertion_scale, 0.3, 1.0)?;
    in_range(
        "preparation.growth_speed_m_s",
        p.growth_speed_m_s,
        1e-6,
        100.0,
    )?;
    in_range("preparation.growth_friction", p.growth_friction, 0.0, 10.0)?;
    in_range("preparation.local_damping", p.local_damping, 0.0, 0.95)?;
    in_range("preparation.servo_gain", p.servo_gain, 1e-4, 1.0)?;
    in_range(
        "preparation.max_plate_speed_m_s",
        p.max_plate_speed_m_s,
        1e-6,
        1e3,
    )?;
    in_range(
        "preparation.max_servo_time_s",
        p.max_servo_time_s,
        1e-6,
        1e3,
    )?;
    if let Some(mu) = p.consolidation_friction {
        in_range("preparation.consolidation_friction", mu, 0.0, 10.0)?;
    }
    in_range(
        "preparation.stress_tolerance",
        p.stress_tolerance,
        1e-3,
        1.0,
    )?;
    in_range(
        "preparation.porosity_tolerance",
        p.porosity_tolerance,
        1e-4,
        0.5,
    )?;
    in_range("preparation.rest_ratio", p.rest_ratio, 1e-9, 1.0)?;
    Ok(())
}

/// The energy zones' ring edges (radius) and band edges (height), m: the scene's, checked to
/// lie inside the sand, or thirds of the annulus and of the housing length.
fn zone_edges(s: &Scene, bore: &Bore) -> Result<([f64; 2], [f64; 2]), SceneError> {
    let (rh, rr, length) = (bore.housing_radius, bore.rod_radius, bore.length);
    let mm = 1e-3;
    let third = (rh - rr) / 3.0;
    let ring_edges = match s.zones.ring_edges_mm {
        Some([a, b]) => {
            let (a, b) = (a * mm, b * mm);
            if !(a > rr && a < b && b < rh) {
                return Err(SceneError(format!(
                    "zones.ring_edges_mm = [{}, {}]: need rod radius < first < second < \
                     housing radius ({} .. {} mm)",
                    a / mm,
                    b / mm,
                    rr / mm,
                    rh / mm
                )));
            }
            [a, b]
        }
        None => [rr + third, rr + 2.0 * third],
    };
    let band_edges = match s.zones.band_edges_mm {
        Some([a, b]) => {
            let (a, b) = (a * mm, b * mm);
            if !(a < b && a > -length / 2.0 && b < length / 2.0) {
                return Err(SceneError(format!(
                    "zones.band_edges_mm = [{}, {}]: need -L/2 < lower < upper < L/2",
                    a / mm,
                    b / mm
                )));
            }
            [a, b]
        }
        None => [-length / 6.0, length / 6.0],
    };
    Ok((ring_edges, band_edges))
}

/// The measurement spheres: their radius (m) and centres (m), at most `MAX_PROBES`, each in
/// the sand between the rod and the housing and between the end plates.
fn probes(s: &Scene, bore: &Bore) -> Result<(f64, Vec<V3>), SceneError> {
    let (rh, rr, length) = (bore.housing_radius, bore.rod_radius, bore.length);
    let mm = 1e-3;
    let probe_radius = in_range("measure.radius_mm", s.measure.radius_mm, 0.1, 1e4)? * mm;
    let probes: Vec<V3> = s
        .measure
        .centres_mm
        .iter()
        .map(|c| V3::new(c[0], c[1], c[2]) * mm)
        .collect();
    if probes.len() > MAX_PROBES {
        return Err(SceneError(format!(
            "measure.centres_mm: {} measurement spheres; at most {MAX_PROBES} (each is \
             evaluated at every sample)",
            probes.len()
        )));
    }
    for (k, c) in probes.iter().enumerate() {
        if !c.iter().all(|v| v.is_finite()) || c.z.abs() > length / 2.0 {
            return Err(SceneError(format!(
                "measure.centres_mm[{k}]: the centre must lie between the end plates"
            )));
        }
        // a centre outside the sand measures the steel or the air (porosity 1, stress 0)
        let rho = c.x.hypot(c.y);
        if rho <= rr || rho >= rh {
            return Err(SceneError(format!(
                "measure.centres_mm[{k}] = [{}, {}, {}]: the centre is {:.1} mm from the \
                 axis, outside the sand between the rod ({:.1} mm) and the housing ({:.1} mm)",
                short(c.x / mm),
                short(c.y / mm),
                short(c.z / mm),
                rho / mm,
                rr / mm,
                rh / mm
            )));
        }
    }
    Ok((probe_radius, probes))
}

impl Resolved {
    pub fn new(s: &Scene) -> Result<Resolved, SceneError> {
        let mm = 1e-3;
        let rh = in_range("housing.diameter_mm", s.housing.diameter_mm, 10.0, 1e4)? * mm / 2.0;
        let length = in_range("housing.length_mm", s.housing.length_mm, 10.0, 1e5)? * mm;
        let rr = in_range("rod.diameter_mm", s.rod.diameter_mm, 0.1, 1e4)? * mm / 2.0;
        if rr >= rh {
            return Err(SceneError(format!(
                "rod.diameter_mm = {}: the rod must be thinner than the housing (diameter {} mm)",
                s.rod.diameter_mm, s.housing.diameter_mm
            )));
        }
        let g = &s.grains;
        let r_min = in_range("grains.radius_min_mm", g.radius_min_mm, 1e-2, 1e3)? * mm;
        let r_max = in_range("grains.radius_max_mm", g.radius_max_mm, 1e-2, 1e3)? * mm;
        if r_min > r_max {
            return Err(SceneError(format!(
                "grains.radius_min_mm = {} is larger than grains.radius_max_mm = {}: swap them",
                g.radius_min_mm, g.radius_max_mm
            )));
        }
        if 2.0 * r_max > (rh - rr) / 2.0 {
            return Err(SceneError(format!(
                "grains.radius_max_mm = {}: at most a quarter of the annulus width ({:.1} mm) so \
                 that at least two grains fit across it",
                g.radius_max_mm,
                (rh - rr) / 4.0 / mm
            )));
        }
        let density = in_range("grains.density_kg_m3", g.density_kg_m3, 100.0, 3e4)?;
        let porosity = in_range("grains.porosity", g.porosity, 0.30, 0.90)?;
        let gg = material("contact.grain_grain", &s.contact.grain_grain, false)?;
        let housing = material("contact.grain_housing", &s.contact.grain_housing, true)?;
        let plate = material("contact.grain_plate", &s.contact.grain_plate, true)?;
        let piston = material("contact.grain_piston", &s.contact.grain_piston, true)?;

        let amplitude = in_range("loading.amplitude_mm", s.loading.amplitude_mm, 1e-3, 1e4)? * mm;
        let frequency = in_range("loading.frequency_hz", s.loading.frequency_hz, 1e-4, 1e3)?;
        if s.loading.cycles == 0 {
            return Err(SceneError("loading.cycles = 0: must be >= 1".into()));
        }
        let bore = Bore {
            housing_radius: rh,
            rod_radius: rr,
            length,
            grain_radius: r_min,
            amplitude,
        };
        let bodies = piston_bodies(s, &bore, piston)?;

        let pressure = in_range("pressure.pressure_mpa", s.pressure.pressure_mpa, 1e-4, 1e3)? * 1e6;
        let tolerance = in_range("pressure.tolerance", s.pressure.tolerance, 1e-4, 0.5)?;

        let m_min = density * 4.0 / 3.0 * PI * r_min.powi(3);
        let k_max = [gg, housing, plate, piston]
            .iter()
            .chain(bodies.iter().map(|b| &b.params))
            .map(|p| p.kn.max(p.ks))
            .fold(0.0, f64::max);
        let polyhedra = match g.shape {
            GrainShape::Sphere => None,
            GrainShape::Polyhedron => Some(polyhedra(s, [&gg, &housing, &plate, &piston])?),
        };
        let templates = polyhedra
            .as_ref()
            .map(crate::poly::template::library)
            .transpose()
            .map_err(|e| SceneError(e.0))?;
        let dt_critical = critical_dt(m_min, k_max) * rotation_factor(templates.as_deref());
        let n = &s.numerics;
        let safety = in_range("numerics.dt_safety", n.dt_safety, 1e-4, 1.0)?;
        let dt = match n.dt_s {
            Some(dt) => {
                let dt = in_range("numerics.dt_s", dt, 1e-12, 1e-1)?;
                if dt > dt_critical {
                    return Err(SceneError(format!(
                        "numerics.dt_s = {dt:.3e} s is above the critical time step {dt_critical:.3e} s \
                         (sqrt(m_min / k_max) for the smallest grain and the stiffest spring): \
                         use at most {:.3e} s, or drop dt_s to get dt_safety x critical",
                        dt_critical * crate::scene::Numerics::default().dt_safety
                    )));
                }
                dt
            }
            None => safety * dt_critical,
        };
        let skin = in_range("numerics.skin_fraction", n.skin_fraction, 0.01, 2.0)? * r_min;
        let chunks = sum_chunks(n.sum_chunk_grains)?;
        let period = 1.0 / frequency;
        let sample_interval = match n.sample_interval_s {
            Some(v) => in_range("numerics.sample_interval_s", v, dt, period)?,
            None => period / SAMPLES_PER_CYCLE,
        };

        check_preparation(&s.preparation)?;
        let (ring_edges, band_edges) = zone_edges(s, &bore)?;
        let (probe_radius, probes) = probes(s, &bore)?;

        let body_volume: f64 = bodies
            .iter()
            .map(|b| match &b.shape {
                WallShape::Sphere(s) => s.volume_outside_rod(rr),
                WallShape::Cube(c) => c.volume_outside_rod(rr),
                _ => 0.0,
            })
            .sum();
        let free_volume = PI * (rh * rh - rr * rr) * length - body_volume;

        let configuration = configuration::name(s, piston.friction)?;

        let r = Resolved {
            configuration,
            housing_radius: rh,
            length,
            rod_radius: rr,
            bodies,
            r_min,
            r_max,
            density,
            porosity,
            grain_grain: gg,
            grain_housing: housing,
            grain_plate: plate,
            grain_rod: piston,
            pressure,
            plates: s.pressure.plates,
            tolerance,
            amplitude,
            frequency,
            cycles: s.loading.cycles,
            dt,
            dt_critical,
            skin,
            chunks,
            sample_interval,
            zones: Zones {
                ring_edges,
                band_edges,
            },
            probe_radius,
            probes,
            free_volume,
            polyhedra,
            templates,
        };
        let n = r.expected_grains();
        if n > MAX_GRAINS {
            return Err(SceneError(format!(
                "grains: the scene needs about {n:.3e} grains (about {:.0} GB): at most \
                 {MAX_GRAINS:.0e}; raise grains.radius_min_mm and grains.radius_max_mm",
                n * 2e3 / 1e9
            )));
        }
        Ok(r)
    }

    /// Grain-steps the loading stage will take: expected grains x cycles / (f dt). The
    /// preparation adds about a tenth for the committed runs (its steps are bounded by the
    /// servo's time limit). The cost of a run is about this over the engine's speed (1e6 to 5e6
    /// grain-steps/s per core for spheres).
    pub fn planned_grain_steps(&self, cycles: u32) -> f64 {
        self.expected_grains() * cycles as f64 / (self.frequency * self.dt)
    }

    /// Expected number of grains: solid volume over the mean grain volume, E[r^3] of a uniform
    /// radius distribution.
    pub fn expected_grains(&self) -> f64 {
        let (a, b) = (self.r_min, self.r_max);
        let mean_r3 = if b > a {
            (b.powi(4) - a.powi(4)) / (4.0 * (b - a))
        } else {
            a.powi(3)
        };
        (1.0 - self.porosity) * self.free_volume / (4.0 / 3.0 * PI * mean_r3)
    }
}
