//! Scenes: the TOML description of a damper run, its defaults (the reference base case), its
//! validation, and the built-in presets.
//!
//! Units are in the field names (`_mm`, `_mpa`, `_n_per_m`, `_s`, `_hz`, `_kg_m3`). Unknown
//! fields are rejected. Every check names the field and the accepted range, so a scene written
//! by hand fails with a message that says what to change.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::fmt;

#[derive(Debug, Clone, PartialEq)]
pub struct SceneError(pub String);

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SceneError {}

fn err<T>(msg: String) -> Result<T, SceneError> {
    Err(SceneError(msg))
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Scene {
    /// Short configuration name for reports; inferred from the geometry when absent.
    pub configuration: Option<String>,
    /// Seed of the sample generator: the same seed gives the same sample and run.
    pub seed: u64,
    pub housing: Housing,
    pub rod: Rod,
    pub piston: Piston,
    pub grains: GrainSpec,
    pub contact: Contacts,
    pub pressure: Pressure,
    pub loading: Loading,
    /// A scene without the section takes [`Numerics::absent`], as without the field.
    #[serde(default = "Numerics::absent")]
    pub numerics: Numerics,
    pub preparation: Preparation,
    pub measure: Measure,
    pub zones: ZoneSpec,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Housing {
    pub diameter_mm: f64,
    pub length_mm: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Rod {
    pub diameter_mm: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Piston {
    pub bodies: Vec<Body>,
}

/// A body fixed on the rod. `friction` overrides `contact.grain_piston.friction` for it (the
/// reference's rough sphere has 0.9).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Body {
    Sphere {
        radius_mm: f64,
        #[serde(default)]
        offset_mm: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        friction: Option<f64>,
    },
    Cube {
        edge_mm: f64,
        #[serde(default)]
        offset_mm: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        friction: Option<f64>,
    },
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Shape {
    Sphere,
    /// Irregular convex polyhedra from a seeded template library (`grains.polyhedron`).
    Polyhedron,
}

/// The template library of polyhedral grains: convex hulls of points on a perturbed ellipsoid,
/// scaled to each grain's equivalent-volume radius (the radius range of `grains`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PolyhedronSpec {
    /// Templates in the library; each grain takes one at random, with a random orientation.
    pub templates: usize,
    /// Hull vertex count range.
    pub vertices_min: usize,
    pub vertices_max: usize,
    /// Semi-axis ratios of the ellipsoid (largest first; 1 : 0.8 : 0.6 is angular sand).
    pub aspect: [f64; 3],
    /// Relative radial scatter of the hull points (0: points on the ellipsoid itself).
    pub roughness: f64,
    /// Rounding radius over the equivalent radius: a grain touches as its hull's core swept
    /// by a sphere of this radius (`dem::poly::sphero`). Two grains' cores meet at an overlap
    /// of the two roundings, where the contact model ends; coarse grains under a piston's
    /// thrust overlap by tens of percent of a radius.
    pub rounding: f64,
}

impl Default for PolyhedronSpec {
    fn default() -> Self {
        PolyhedronSpec {
            templates: 32,
            vertices_min: 12,
            vertices_max: 20,
            aspect: [1.0, 0.8, 0.6],
            roughness: 0.1,
            rounding: 0.15,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct GrainSpec {
    pub shape: Shape,
    /// Radii are uniform in [radius_min_mm, radius_max_mm].
    pub radius_min_mm: f64,
    pub radius_max_mm: f64,
    pub density_kg_m3: f64,
    /// Porosity of the generated sample, before the servo consolidates it.
    pub porosity: f64,
    /// Template library (used when shape = "polyhedron").
    pub polyhedron: PolyhedronSpec,
}

/// One material pair. Absent fields take the defaults of its class (reference section 2).
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Material {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kn_n_per_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ks_n_per_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub friction: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damping_ratio: Option<f64>,
    /// Rolling-resistance coefficient mu_r (spheres only); 0 (default) turns it off.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rolling_friction: Option<f64>,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Contacts {
    pub grain_grain: Material,
    pub grain_housing: Material,
    pub grain_plate: Material,
    pub grain_piston: Material,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum PlateMode {
    /// The plates keep the mean axial pressure (p_bottom + p_top)/2 = p by servo during cycling,
    /// moving together as the device's post-tensioned rods make them (default).
    Servo,
    /// The plates stay where the preparation left them.
    Locked,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Pressure {
    pub pressure_mpa: f64,
    pub plates: PlateMode,
    /// Preparation ends when both plate pressures are within this fraction of the target.
    pub tolerance: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Loading {
    /// u(t) = amplitude sin(2 pi f t).
    pub amplitude_mm: f64,
    pub frequency_hz: f64,
    pub cycles: u32,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Numerics {
    /// dt = dt_safety x sqrt(m_min / k_max) unless dt_s is given.
    pub dt_safety: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dt_s: Option<f64>,
    /// Verlet skin as a fraction of the smallest grain radius.
    pub skin_fraction: f64,
    /// Trace sample interval; default 1/200 of a loading period.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sample_interval_s: Option<f64>,
    /// Grains in one chunk of a step's partial sums (the ledger's energies, the kinetic
    /// energy, the wall forces), and 8 times as many pairs: each chunk sums its grains or
    /// pairs in their order and the chunks are added in theirs, so the results are the same
    /// whatever the thread count, and change (in round-off) with this. Smaller chunks let
    /// two threads share a small sample evenly: coarse-4-poly on two threads 1.22x faster
    /// at 128 than at 256 (reports/performance.md, sixth sitting). 128 for a new scene (the
    /// presets, and the file `psd-fit scene` prints); a scene file or checkpoint without the
    /// field (or without the section) sums in chunks of 256, as every run before 2026-12-18
    /// did, so those still reproduce bit for bit.
    #[serde(default = "Numerics::sum_chunk_before_2026_12_18")]
    pub sum_chunk_grains: usize,
}

impl Numerics {
    /// The partial sums' chunk of every scene and checkpoint written before 2026-12-18.
    pub fn sum_chunk_before_2026_12_18() -> usize {
        256
    }

    /// The numerics of a scene file that has no `[numerics]` section: the defaults, and the
    /// partial sums' chunk such a file always had.
    pub fn absent() -> Numerics {
        Numerics {
            sum_chunk_grains: Numerics::sum_chunk_before_2026_12_18(),
            ..Numerics::default()
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Preparation {
    /// Grains are inserted at this fraction of their radius, then grown to full size.
    pub insertion_scale: f64,
    /// Speed at which grain surfaces grow (m/s): sets the growth time.
    pub growth_speed_m_s: f64,
    /// Friction while the grains grow (0: the sample reaches the target porosity without
    /// jamming); the scene's friction applies from the servo stage on.
    pub growth_friction: f64,
    /// PFC-style local damping during preparation only (0..1).
    pub local_damping: f64,
    /// Servo gain alpha: a plate moves alpha dF / (k_wall N_contacts) per step.
    pub servo_gain: f64,
    pub max_plate_speed_m_s: f64,
    /// Longest servo stage before the run gives up waiting for the pressure (s).
    pub max_servo_time_s: f64,
    /// How the grown sample is brought to the pressure (see `Consolidation`). The committed
    /// runs made before "isotropic" became the default (2026-12-16) pin "frictional" in their
    /// scenes, so they still reproduce.
    pub consolidation: Consolidation,
    /// Grain-grain friction of the isotropic radius expansion (none: the scene's grain-grain
    /// friction; walls take the lesser of theirs and this). Lower it for a denser sample.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub consolidation_friction: Option<f64>,
    /// Isotropic state: both plates and the housing's radial stress within this fraction of p.
    pub stress_tolerance: f64,
    /// Isotropic state: the porosity within this of `grains.porosity`.
    pub porosity_tolerance: f64,
    /// Isotropic state: kinetic energy at most this fraction of the strain energy (at rest).
    pub rest_ratio: f64,
}

/// How the grown sample is consolidated to the target pressure.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum Consolidation {
    /// Radius expansion with the plates held still, at the consolidation friction, to a mean
    /// stress p; then the scene's friction and the plates hold p. The state is checked (stress
    /// isotropic within `stress_tolerance`, porosity within `porosity_tolerance`, at rest) and a
    /// miss stops the run (reference section 2: the sample is consolidated isotropically).
    #[default]
    Isotropic,
    /// With the scene's friction: a sample that did not jam in growth is squeezed to the
    /// pressure by the plates, and friction keeps the housing below it (K0 < 1; measured:
    /// 0.44 MPa at 1 MPa for the K = 4 polyhedron damper). The default before 2026-12-16.
    Frictional,
    /// At the growth friction first (the stress becomes isotropic, as in a sample that jammed
    /// in growth and was relaxed), then with the scene's friction to the pressure again.
    Frictionless,
}

impl Consolidation {
    /// The name a scene file uses.
    pub fn name(self) -> &'static str {
        match self {
            Consolidation::Isotropic => "isotropic",
            Consolidation::Frictional => "frictional",
            Consolidation::Frictionless => "frictionless",
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Measure {
    pub radius_mm: f64,
    /// Centres (x, y, z) in mm; the default is the reference's eight points.
    pub centres_mm: Vec<[f64; 3]>,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ZoneSpec {
    /// Outer radii of rings 1 and 2; default: the annulus in equal thirds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ring_edges_mm: Option<[f64; 2]>,
    /// z of the central band's edges; default: the housing length in equal thirds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub band_edges_mm: Option<[f64; 2]>,
}

impl Default for Scene {
    fn default() -> Self {
        Scene {
            configuration: None,
            seed: 1,
            housing: Housing::default(),
            rod: Rod::default(),
            piston: Piston::default(),
            grains: GrainSpec::default(),
            contact: Contacts::default(),
            pressure: Pressure::default(),
            loading: Loading::default(),
            numerics: Numerics::default(),
            preparation: Preparation::default(),
            measure: Measure::default(),
            zones: ZoneSpec::default(),
        }
    }
}

impl Default for Housing {
    fn default() -> Self {
        Housing {
            diameter_mm: 189.0,
            length_mm: 620.0,
        }
    }
}

impl Default for Rod {
    fn default() -> Self {
        Rod { diameter_mm: 40.0 }
    }
}

impl Default for Piston {
    fn default() -> Self {
        Piston {
            bodies: vec![Body::Sphere {
                radius_mm: 30.0,
                offset_mm: 0.0,
                friction: None,
            }],
        }
    }
}

impl Default for GrainSpec {
    fn default() -> Self {
        GrainSpec {
            shape: Shape::Sphere,
            radius_min_mm: 2.0,
            radius_max_mm: 4.0,
            density_kg_m3: 2660.0,
            porosity: 0.40,
            polyhedron: PolyhedronSpec::default(),
        }
    }
}

impl Default for Pressure {
    fn default() -> Self {
        Pressure {
            pressure_mpa: 1.0,
            plates: PlateMode::Servo,
            tolerance: 0.01,
        }
    }
}

impl Default for Loading {
    fn default() -> Self {
        Loading {
            amplitude_mm: 40.0,
            frequency_hz: 20.0,
            cycles: 3,
        }
    }
}

impl Default for Numerics {
    fn default() -> Self {
        Numerics {
            dt_safety: 0.2,
            dt_s: None,
            skin_fraction: 0.3,
            sample_interval_s: None,
            sum_chunk_grains: crate::system::Chunks::default().grains,
        }
    }
}

impl Default for Preparation {
    fn default() -> Self {
        Preparation {
            insertion_scale: 0.7,
            growth_speed_m_s: 0.2,
            growth_friction: 0.0,
            local_damping: 0.7,
            servo_gain: 0.2,
            max_plate_speed_m_s: 1.0,
            max_servo_time_s: 0.2,
            consolidation: Consolidation::Isotropic,
            consolidation_friction: None,
            stress_tolerance: 0.05,
            porosity_tolerance: 0.01,
            rest_ratio: 1e-2,
        }
    }
}

impl Default for Measure {
    fn default() -> Self {
        // 150 mm either side of the rod centre, four azimuths each, at mid-annulus radius
        let rho = 57.25;
        let mut centres = Vec::new();
        for z in [150.0, -150.0] {
            for k in 0..4 {
                let a = k as f64 * PI / 2.0;
                centres.push([rho * a.cos(), rho * a.sin(), z]);
            }
        }
        Measure {
            radius_mm: 35.5,
            centres_mm: centres,
        }
    }
}

/// The built-in presets.
pub const PRESETS: [&str; 9] = [
    "base",
    "coarse-2",
    "coarse-3",
    "coarse-4",
    "ci",
    "coarse-2-poly",
    "coarse-3-poly",
    "coarse-4-poly",
    "ci-poly",
];

/// Porosity a sphere sample at grain-radius scale K can reach in the base housing under the
/// isotropic preparation: 0.40 (the reference's) down to K = 3 (0.406 at 1 MPa, measured), 0.41
/// at K = 4, whose grains (16-32 mm across a 74.5 mm annulus) jam in growth at 0.417.
pub fn coarse_porosity(k: f64) -> f64 {
    if k >= 4.0 {
        0.41
    } else {
        0.40
    }
}

impl Scene {
    /// `ci-poly`: the polyhedron engine end to end inside a CI budget. The `ci` damper with
    /// polyhedra (about 1,250 grains, `coarse-4-poly` with one cycle) takes about half an hour
    /// on one core, so this is a short damper instead: 100 mm housing, 130 polyhedra of 10-18
    /// mm (8 templates), one 3 mm cycle at 200 Hz, a fast preparation; about 20 s on one core.
    fn ci_poly() -> Scene {
        let mut s = Scene::default();
        s.housing.length_mm = 100.0;
        s.preparation.growth_speed_m_s = 0.5;
        s.preparation.max_servo_time_s = 0.02;
        s.grains.shape = Shape::Polyhedron;
        s.grains.radius_min_mm = 10.0;
        s.grains.radius_max_mm = 18.0;
        s.grains.polyhedron.templates = 8;
        // The isotropic state is out of reach here: the contact bodies of 130 coarse polyhedra
        // in a 100 mm housing jam at a porosity of 0.468 (filled at 0.40; 0.497 filled at
        // 0.46), since the rounded cores lie inside the hulls that set the fill. The preset
        // keeps the preparation it was made with.
        s.preparation.consolidation = Consolidation::Frictional;
        s.loading = Loading {
            amplitude_mm: 3.0,
            frequency_hz: 200.0,
            cycles: 1,
        };
        s.measure.centres_mm = vec![[57.25, 0.0, 30.0]];
        // its committed reference (data/dem/ci-poly-reference) sums in the chunks before
        // 2026-12-18
        s.numerics.sum_chunk_grains = Numerics::sum_chunk_before_2026_12_18();
        s
    }

    pub fn from_toml(text: &str) -> Result<Scene, SceneError> {
        // an editor's UTF-8 byte-order mark is not TOML
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let scene: Scene = toml::from_str(text).map_err(|e| SceneError(format!("scene: {e}")))?;
        Ok(scene)
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scene always serializes")
    }

    /// A built-in preset by name.
    pub fn preset(name: &str) -> Result<Scene, SceneError> {
        if name == "ci-poly" {
            return Ok(Scene::ci_poly());
        }
        if let Some(sphere) = name.strip_suffix("-poly") {
            if sphere != "base" {
                let mut s = Scene::preset(sphere)?;
                s.grains.shape = Shape::Polyhedron;
                // The isotropic state at the spheres' porosity is out of reach for these
                // polyhedra: coarse-4-poly's sample jams at 0.457 against 0.41 and the
                // preparation stops (measured 2026-12-17). So, as ci-poly, the frictional
                // preparation these presets had before the isotropic default (2026-12-16),
                // which their timings were measured with.
                s.preparation.consolidation = Consolidation::Frictional;
                return Ok(s);
            }
        }
        let mut s = Scene::default();
        match name {
            "base" => {}
            "coarse-2" | "coarse-3" | "coarse-4" => {
                let k: f64 = name[7..].parse().unwrap();
                s.grains.radius_min_mm *= k;
                s.grains.radius_max_mm *= k;
                s.grains.porosity = coarse_porosity(k);
            }
            "ci" => {
                s.grains.radius_min_mm *= 4.0;
                s.grains.radius_max_mm *= 4.0;
                s.grains.porosity = coarse_porosity(4.0);
                s.loading.cycles = 1;
                // its committed reference (data/dem/ci-reference) sums in the chunks before
                // 2026-12-18
                s.numerics.sum_chunk_grains = Numerics::sum_chunk_before_2026_12_18();
            }
            _ => {
                return err(format!(
                    "unknown preset `{name}`; the presets are: {}",
                    PRESETS.join(", ")
                ))
            }
        }
        Ok(s)
    }
}
