//! The LIGGGHTS 3.8 deck of a prepared psd sample: the input script, the grains as a data
//! file, the walls as STL meshes, and `export.json`, which `import-liggghts` reads back.
//!
//! What maps one to one: grains (positions, velocities, spins, radii, masses), the housing (a
//! `zcylinder` primitive), the linear spring-dashpot law with Coulomb friction
//! (`hooke/stiffness` with `tangential history` and `absolute_damping on`: k_n, k_s, mu and
//! the dashpot c_n = 2 beta sqrt(m_eff k_n), c_s = c_n sqrt(k_s / k_n) of psd), the time step,
//! the piston's sinusoid u = u0 sin(2 pi f t) (`move/mesh wiggle`), and the loading servo of
//! the plates (both plates move together, into the sample at
//! v = clamp(alpha (p A - N_mean) / (k_wall n_c dt), -v_max, v_max), as in
//! `dem::protocol::servo`).
//!
//! What differs, and why it is small: psd's dashpot uses each pair's own m_eff, LIGGGHTS one
//! per pair of atom types, so grains are binned by radius into `RADIUS_BINS` types and each type
//! pair gets the m_eff of its bins' mean masses (c_n off by at most the square root of the bin's
//! mass spread, about 10 % for 4-8 mm grains in 8 bins; damping moves the quasi-static loop
//! little); the servo divides by the plates' contact count at the end of preparation (LIGGGHTS
//! does not expose the count to a variable) instead of the current one; curved walls are faceted
//! (`stl`); LIGGGHTS caps the whole shear force at mu F_n, psd the spring part at mu k_n delta;
//! the shear springs of the prepared contacts start at zero (LIGGGHTS' data file has no contact
//! history), so the first steps re-mobilize them.

use super::stl::{self, Mesh};
use dem::contact::ContactParams;
use dem::protocol::PreparedSample;
use dem::walls::WallShape;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::fmt::Write as _;

/// Radius bins of the grain atom types (the dashpot's m_eff per type pair).
pub const RADIUS_BINS: usize = 8;
/// Facets around the rod (32: its flats' corners stand 0.1 mm proud of a 40 mm rod, which
/// the grains sliding along its axis do not feel) and along it (LIGGGHTS refuses a mesh of
/// triangles as long as the housing). LIGGGHTS' wall time grows with the mesh's triangle
/// count (measured on the `ci` damper: 1,920 rod triangles cost 2.4 times the 256).
const ROD_SEGMENTS: usize = 32;
const ROD_RINGS: usize = 4;
/// Facets around the plates' outer and inner edges (flat: only the edges are faceted, 0.2 mm
/// inside the housing at the chords' middles, far below a grain).
const PLATE_SEGMENTS: usize = 48;
/// Icosphere subdivisions of a spherical piston body (1,280 facets: 0.07 mm sagitta on a
/// 30 mm sphere, against grains of 4 mm and more).
const SPHERE_LEVEL: u32 = 3;

/// The deck's own account, read back by `import-liggghts` (names carry units).
#[derive(Serialize, Deserialize, Clone, Debug)]
pub struct ExportInfo {
    pub psd_version: String,
    pub command: String,
    /// The psd scene the sample was prepared from (TOML).
    pub scene_toml: String,
    pub configuration: String,
    pub seed: u64,
    pub grains: usize,
    pub pressure_mpa: f64,
    pub u0_mm: f64,
    pub freq_hz: f64,
    pub cycles: u32,
    pub dt_s: f64,
    pub loading_steps: u64,
    pub sample_every: u64,
    pub plate_area_m2: f64,
    pub plate_bottom_mm: f64,
    pub plate_top_mm: f64,
    pub servo_contacts: f64,
    pub sphere_radius_mm: Option<f64>,
    /// psd's preparation report of the exported sample (run.json's `preparation`).
    pub preparation: serde_json::Value,
    pub prep_steps: u64,
    /// Files the deck consists of.
    pub files: Vec<String>,
}

/// A written deck: file names (relative to the deck directory) and contents.
pub struct Deck {
    pub files: Vec<(String, Vec<u8>)>,
    pub info: ExportInfo,
}

/// Grain atom type (1-based) of radius `r` in `[lo, hi]`.
fn grain_type(r: f64, lo: f64, hi: f64, bins: usize) -> usize {
    if hi <= lo {
        return 1;
    }
    (((r - lo) / (hi - lo) * bins as f64).floor() as usize).min(bins - 1) + 1
}

/// Contact parameters of every pair of atom types: grains 1..=bins, then the walls.
struct TypeTable {
    bins: usize,
    /// Mean mass of each grain bin (kg).
    bin_mass: Vec<f64>,
    /// Params of each wall type, in order after the grain types.
    walls: Vec<ContactParams>,
    grain_grain: ContactParams,
}

impl TypeTable {
    fn n(&self) -> usize {
        self.bins + self.walls.len()
    }

    /// Params and effective mass of the pair (i, j), 1-based types.
    fn pair(&self, i: usize, j: usize) -> (ContactParams, f64) {
        let (gi, gj) = (i <= self.bins, j <= self.bins);
        match (gi, gj) {
            (true, true) => {
                let (a, b) = (self.bin_mass[i - 1], self.bin_mass[j - 1]);
                (self.grain_grain, a * b / (a + b))
            }
            (true, false) => (self.walls[j - self.bins - 1], self.bin_mass[i - 1]),
            (false, true) => (self.walls[i - self.bins - 1], self.bin_mass[j - 1]),
            // walls never touch each other: any positive values do
            (false, false) => (self.grain_grain, self.bin_mass[0]),
        }
    }

    /// `fix ... property/global NAME peratomtypepair N v11 v12 ...` for one quantity.
    fn property(&self, name: &str, f: impl Fn(&ContactParams, f64) -> f64) -> String {
        let n = self.n();
        let mut s = format!("fix m_{name} all property/global {name} peratomtypepair {n}");
        for i in 1..=n {
            s += " &\n   ";
            for j in 1..=n {
                let (p, m) = self.pair(i, j);
                let _ = write!(s, " {:e}", f(&p, m));
            }
        }
        s + "\n"
    }
}

/// Refuse what LIGGGHTS 3.8 cannot run as psd does, naming the field and the fix.
pub fn refuse_unsupported(res: &dem::resolve::Resolved) -> Result<(), String> {
    if res.polyhedra.is_some() {
        return Err(
            "grains.shape = \"polyhedron\": LIGGGHTS 3.8 (the public build) has no polyhedral \
             grains; export a sphere scene (grains.shape = \"sphere\")"
                .into(),
        );
    }
    let rolling = dem::protocol::uses_rolling(res);
    if rolling {
        return Err(
            "contact.*.rolling_friction > 0: psd's elastic-plastic rolling spring has no exact \
             LIGGGHTS counterpart; export the scene with rolling_friction = 0"
                .into(),
        );
    }
    Ok(())
}

/// Build the deck for `sample`. `command` is recorded in export.json; `steps` cuts the
/// loading short (benchmarks).
pub fn build(sample: &PreparedSample, command: &str, steps: Option<u64>) -> Result<Deck, String> {
    let res = &sample.resolved;
    let scene = &sample.scene;
    refuse_unsupported(res)?;
    let n = sample.x.len();
    let (lo, hi) = (
        sample.r.iter().cloned().fold(f64::INFINITY, f64::min),
        sample.r.iter().cloned().fold(0.0, f64::max),
    );
    let bins = if hi > lo { RADIUS_BINS } else { 1 };
    let types: Vec<usize> = sample
        .r
        .iter()
        .map(|&r| grain_type(r, lo, hi, bins))
        .collect();
    let mut sum = vec![0.0; bins];
    let mut count = vec![0usize; bins];
    for (t, m) in types.iter().zip(&sample.m) {
        sum[t - 1] += m;
        count[t - 1] += 1;
    }
    let overall = sample.m.iter().sum::<f64>() / n.max(1) as f64;
    let bin_mass: Vec<f64> = sum
        .iter()
        .zip(&count)
        .map(|(s, &c)| if c > 0 { s / c as f64 } else { overall })
        .collect();
    // wall types: housing, plates, rod, then one per piston body
    let mut walls = vec![res.grain_housing, res.grain_plate, res.grain_rod];
    walls.extend(res.bodies.iter().map(|b| b.params));
    let table = TypeTable {
        bins,
        bin_mass,
        walls,
        grain_grain: res.grain_grain,
    };
    let (t_housing, t_plate, t_rod) = (bins + 1, bins + 2, bins + 3);

    // geometry (m)
    let (rh, a) = (res.housing_radius, res.rod_radius);
    let (zb, zt) = (sample.plate_bottom_z, sample.plate_top_z);
    let u0 = res.amplitude;
    let margin = 2.0 * hi + 0.01;
    let rod_half = 0.5 * res.length + u0 + margin;
    let z_lim = rod_half + u0 + margin;
    let xy_lim = rh + margin;

    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    let mut meshes: Vec<(String, Mesh, usize, bool)> = vec![
        (
            "plate_bottom".into(),
            stl::annulus(a, rh, zb, 1.0, PLATE_SEGMENTS, 1),
            t_plate,
            false,
        ),
        (
            "plate_top".into(),
            stl::annulus(a, rh, zt, -1.0, PLATE_SEGMENTS, 1),
            t_plate,
            false,
        ),
        (
            "rod".into(),
            stl::tube(a, -rod_half, rod_half, ROD_SEGMENTS, ROD_RINGS),
            t_rod,
            true,
        ),
    ];
    for (k, b) in res.bodies.iter().enumerate() {
        let mesh = match b.shape {
            WallShape::Sphere(s) => stl::sphere(s.radius, s.offset, SPHERE_LEVEL),
            WallShape::Cube(c) => stl::cube(c.half, c.offset),
            _ => return Err(format!("piston body {k}: not a sphere or a cube")),
        };
        meshes.push((format!("body{k}"), mesh, bins + 4 + k, true));
    }
    for (name, mesh, _, _) in &meshes {
        files.push((format!("meshes/{name}.stl"), mesh.to_stl(name).into_bytes()));
    }

    // grains: atom_style granular is "id type diameter density x y z"
    let mut data = format!(
        "psd prepared sample: {n} grains ({})\n\n{n} atoms\n{} atom types\n\n\
         {:e} {:e} xlo xhi\n{:e} {:e} ylo yhi\n{:e} {:e} zlo zhi\n\nAtoms\n\n",
        res.configuration,
        table.n(),
        -xy_lim,
        xy_lim,
        -xy_lim,
        xy_lim,
        -z_lim,
        z_lim
    );
    for (i, ((&r, &m), x)) in sample.r.iter().zip(&sample.m).zip(&sample.x).enumerate() {
        let rho = m / (4.0 / 3.0 * PI * r.powi(3));
        let _ = writeln!(
            data,
            "{} {} {:e} {:e} {:e} {:e} {:e}",
            i + 1,
            types[i],
            2.0 * r,
            rho,
            x.x,
            x.y,
            x.z
        );
    }
    data += "\nVelocities\n\n";
    for (i, (v, w)) in sample.v.iter().zip(&sample.w).enumerate() {
        let _ = writeln!(
            data,
            "{} {:e} {:e} {:e} {:e} {:e} {:e}",
            i + 1,
            v.x,
            v.y,
            v.z,
            w.x,
            w.y,
            w.z
        );
    }
    files.push(("grains.data".into(), data.into_bytes()));

    // the servo's constants (dem::protocol::servo)
    let plate_area = PI * (rh * rh - a * a);
    let target = res.pressure * plate_area;
    let prep = &scene.preparation;
    let dt = res.dt;
    let full = (res.cycles as f64 / res.frequency / dt).ceil() as u64;
    let full = steps.map_or(full, |s| s.min(full));
    let every = ((res.sample_interval / dt).round() as u64).max(1);
    let nc = sample.plate_contacts.max(1.0);

    let mut s = String::new();
    let _ = writeln!(
        s,
        "# LIGGGHTS 3.8 deck written by psd {} ({command})\n\
         # {}: {n} grains prepared by psd ({} consolidation), p = {} MPa, u0 = {} mm, f = {} Hz, \
         {} cycles, dt = {:e} s\n\
         # run: mpirun -np 2 liggghts -in in.psd -log log.liggghts > screen.txt\n\
         # (the Debian build segfaults with STL meshes under -screen none: keep screen output \
         in a file)\n\
         # then: psd-fit import-liggghts . --out RUN_DIR",
        env!("CARGO_PKG_VERSION"),
        res.configuration,
        sample.preparation.consolidation,
        res.pressure / 1e6,
        u0 * 1e3,
        res.frequency,
        res.cycles,
        dt
    );
    s += "\natom_style granular\natom_modify map array\nboundary f f f\nnewton off\n\
          communicate single vel yes\nunits si\n\nread_data grains.data\n\n";
    let _ = writeln!(
        s,
        "neighbor {:e} bin\nneigh_modify delay 0\ntimestep {:e}\n",
        res.skin, dt
    );
    s += "# contact law: psd's linear spring-dashpot with Coulomb friction, per type pair\n";
    s += &table.property("kn", |p, _| p.kn);
    s += &table.property("kt", |p, _| p.ks);
    s += &table.property("gamman_abs", |p, m| p.normal_dashpot(m));
    s += &table.property("gammat_abs", |p, m| {
        p.normal_dashpot(m) * p.shear_dashpot_ratio()
    });
    s += &table.property("coefficientFriction", |p, _| p.friction);
    s += "\npair_style gran model hooke/stiffness tangential history absolute_damping on\n\
          pair_coeff * *\n\n";
    s += "# walls: the housing as a primitive, plates, rod and piston bodies as meshes\n";
    for (name, _, t, _) in &meshes {
        let _ = writeln!(
            s,
            "fix {name} all mesh/surface/stress file meshes/{name}.stl type {t}"
        );
    }
    let names: Vec<&str> = meshes.iter().map(|m| m.0.as_str()).collect();
    let _ = writeln!(
        s,
        "fix walls all wall/gran model hooke/stiffness tangential history \
         mesh n_meshes {} meshes {} absolute_damping on",
        names.len(),
        names.join(" ")
    );
    let _ = writeln!(
        s,
        "fix housing all wall/gran model hooke/stiffness tangential history primitive type \
         {t_housing} zcylinder {rh:e} 0.0 0.0 absolute_damping on\n"
    );
    s += "fix integrate all nve/sphere\n\n";
    let _ = writeln!(
        s,
        "# the piston: u = u0 sin(2 pi f t) from t = 0\n\
         variable t equal step*{dt:e}\n\
         variable u_mm equal {:e}*sin({:.17e}*v_t)",
        u0 * 1e3,
        2.0 * PI * res.frequency
    );
    for (name, _, _, moving) in &meshes {
        if *moving {
            let _ = writeln!(
                s,
                "fix move_{name} all move/mesh mesh {name} wiggle amplitude 0.0 0.0 {u0:e} \
                 period {:e}",
                1.0 / res.frequency
            );
        }
    }
    // force on the piston: the force the piston applies to the sand (psd's sign: F has the
    // sign of the velocity while it dissipates), the negative of what the grains exert on it
    let piston: Vec<String> = meshes
        .iter()
        .filter(|m| m.3)
        .map(|m| format!("f_{}[3]", m.0))
        .collect();
    let _ = writeln!(
        s,
        "\nvariable force_kn equal -({})/1000.0\n\
         variable n_bottom equal -f_plate_bottom[3]\n\
         variable n_top equal f_plate_top[3]\n\
         variable p_bottom_mpa equal v_n_bottom/{plate_area:e}/1.0e6\n\
         variable p_top_mpa equal v_n_top/{plate_area:e}/1.0e6",
        piston.join("+")
    );
    let servo = scene.pressure.plates == dem::scene::PlateMode::Servo;
    if servo {
        let k_wall = res.grain_plate.kn;
        let vmax = prep.max_plate_speed_m_s;
        let _ = writeln!(
            s,
            "\n# the loading servo (dem::protocol::servo): both plates into the sample at\n\
             # v = clamp(alpha (p A - N_mean) / (k_wall n_c dt), -v_max, v_max)\n\
             variable v_raw equal {:e}*({target:e}-0.5*(v_n_bottom+v_n_top))/{:e}\n\
             variable v_in equal 0.5*(abs(v_v_raw+{vmax:e})-abs(v_v_raw-{vmax:e}))\n\
             variable v_out equal -v_v_in\n\
             variable zero equal 0.0\n\
             fix move_plate_bottom all move/mesh mesh plate_bottom linear/variable v_zero v_zero \
             v_v_in\n\
             fix move_plate_top all move/mesh mesh plate_top linear/variable v_zero v_zero v_v_out\n\
             # plate positions: the running mean of the speed times the elapsed time\n\
             fix mean_v all ave/time 1 1 1 v_v_in ave running\n\
             variable z_bottom_mm equal ({zb:e}+f_mean_v*v_t)*1000.0\n\
             variable z_top_mm equal ({zt:e}-f_mean_v*v_t)*1000.0",
            prep.servo_gain,
            k_wall * nc * dt
        );
    } else {
        let _ = writeln!(
            s,
            "\n# pressure.plates = \"locked\": the plates stay where the preparation left them\n\
             variable z_bottom_mm equal {:e}\nvariable z_top_mm equal {:e}",
            zb * 1e3,
            zt * 1e3
        );
    }
    let _ = writeln!(
        s,
        "\ncompute ke_t all ke\ncompute ke_r all erotate/sphere\n\
         variable e_kinetic_j equal c_ke_t+c_ke_r\n\n\
         # one row every sample interval, as psd's trace.csv; the force also averaged over \
         each interval\n\
         fix trace all print {every} \"${{t}} ${{u_mm}} ${{force_kn}} ${{z_bottom_mm}} \
         ${{z_top_mm}} ${{p_bottom_mpa}} ${{p_top_mpa}} ${{e_kinetic_j}}\" file trace.txt \
         screen no title \"t_s u_mm force_kn z_plate_bottom_mm z_plate_top_mm p_bottom_mpa \
         p_top_mpa e_kinetic_j\"\n\
         fix force_avg all ave/time 1 {every} {every} v_force_kn file force_avg.txt\n\n\
         thermo_style custom step atoms ke v_force_kn v_p_bottom_mpa v_p_top_mpa\n\
         thermo {}\nthermo_modify lost error norm no\n\
         run {full}",
        (full / 50).max(1)
    );
    files.push(("in.psd".into(), s.into_bytes()));

    let info = ExportInfo {
        psd_version: env!("CARGO_PKG_VERSION").into(),
        command: command.into(),
        scene_toml: scene.to_toml(),
        configuration: res.configuration.clone(),
        seed: scene.seed,
        grains: n,
        pressure_mpa: res.pressure / 1e6,
        u0_mm: u0 * 1e3,
        freq_hz: res.frequency,
        cycles: res.cycles,
        dt_s: dt,
        loading_steps: full,
        sample_every: every,
        plate_area_m2: plate_area,
        plate_bottom_mm: zb * 1e3,
        plate_top_mm: zt * 1e3,
        servo_contacts: nc,
        sphere_radius_mm: match scene.piston.bodies.as_slice() {
            [dem::scene::Body::Sphere { radius_mm, .. }] => Some(*radius_mm),
            _ => None,
        },
        preparation: serde_json::to_value(&sample.preparation).map_err(|e| e.to_string())?,
        prep_steps: sample.prep_steps,
        files: files.iter().map(|f| f.0.clone()).collect(),
    };
    Ok(Deck { files, info })
}

#[cfg(test)]
mod tests {
    use super::grain_type;

    #[test]
    fn radius_bins_cover_the_range() {
        assert_eq!(grain_type(0.004, 0.004, 0.008, 8), 1);
        assert_eq!(grain_type(0.008, 0.004, 0.008, 8), 8);
        assert_eq!(grain_type(0.00599, 0.004, 0.008, 8), 4);
        assert_eq!(grain_type(0.005, 0.005, 0.005, 1), 1);
    }
}
