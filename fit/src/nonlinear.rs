//! Nonlinear stage: the Bouc-Wen shape (u_y/R, n, beta) and the degradation dnu on the full
//! loops, with Pi_SD and Phi_u held at the convex stage's values.
//!
//! A seeded particle swarm searches the bounded box (argmin's ParticleSwarm takes bounds
//! natively); Levenberg-Marquardt (fit/src/levenberg.rs) then polishes on the residuals, in
//! unbounded coordinates theta = lo + (hi - lo) sigmoid(w), the smooth reparameterization that
//! keeps every trial inside the bounds.
//! Parameters the data cannot identify are held fixed (`free`). The search also scales Pi_SD
//! by a factor in [1/2, 2] (`SCALE`): Pi_SD and the degradation both set the force level, and
//! searching them together keeps the shape from compensating a scale the convex stage got from
//! a provisional z.

use crate::data::Case;
use crate::law::DamperLaw;
use argmin::core::{CostFunction, Error, Executor, State};
use argmin::solver::particleswarm::ParticleSwarm;
use rand_xoshiro::rand_core::SeedableRng;

/// The shape parameters, in the order of [`get`] / [`set`]: the Bouc-Wen shape, the
/// degradation, the pressure exponent, the virgin-loading gain and fade length, the memory's
/// pressure exponent kappa, and the territory memory's far-side length.
pub const N_PARAMS: usize = 9;
pub const NAMES: [&str; N_PARAMS] = [
    "log10_uy_over_r",
    "n",
    "beta",
    "dnu",
    "alpha",
    "virgin_gain",
    "log10_virgin_travel_over_r",
    "virgin_pressure_exponent",
    "log10_virgin_far_side_over_r",
];
pub const UNITS: [&str; N_PARAMS] = [
    "log10(-)", "-", "-", "-", "-", "-", "log10(-)", "-", "log10(-)",
];
/// beta spans the range the law accepts ([0.5, 60], `BoucWen::validate`): the isotropic DEM
/// runs unload steeply (their fits ran into the former bounds 3 and 5; with territory memory
/// beta fits 26 inside this one). kappa in [-1, 3]: from a
/// memory that grows with p to one that is gone by 10 p_ref. The far-side length
/// l_f in [0.1, 100] R: from a far side that has lost its peak by the time the piston gets
/// there to one as fresh as the first.
pub const LOWER: [f64; N_PARAMS] = [-3.5, 1.0, 0.5, 0.0, 0.3, 0.0, -1.0, -1.0, -1.0];
pub const UPPER: [f64; N_PARAMS] = [-0.5, 8.0, 60.0, 3.0, 1.5, 3.0, 1.5, 3.0, 2.0];
/// Indices into [`NAMES`].
pub const DNU: usize = 3;
pub const ALPHA: usize = 4;
pub const VIRGIN_GAIN: usize = 5;
pub const VIRGIN_TRAVEL: usize = 6;
pub const MEMORY_PRESSURE: usize = 7;
pub const VIRGIN_FAR_SIDE: usize = 8;
/// The virgin gain the explored starts give a memory that starts switched off.
pub const START_VIRGIN_GAIN: f64 = 0.3;
/// The far-side length a territory fit starts from (l_f / R), inside its range.
pub const START_FAR_SIDE_OVER_R: f64 = 3.0;

pub fn get(l: &DamperLaw) -> [f64; N_PARAMS] {
    [
        l.uy_over_r.log10(),
        l.n,
        l.beta,
        l.dnu,
        l.alpha,
        l.virgin_gain,
        l.virgin_travel_over_r.log10(),
        l.virgin_pressure_exponent,
        l.virgin_far_side_over_r
            .unwrap_or(START_FAR_SIDE_OVER_R)
            .log10(),
    ]
}

/// Bounds of log10 of the Pi_SD scale factor searched with the shape.
pub const SCALE: (f64, f64) = (-0.301, 0.301);

pub fn set(l: &mut DamperLaw, p: &[f64; N_PARAMS]) {
    l.uy_over_r = 10f64.powf(p[0]);
    l.n = p[1];
    l.beta = p[2];
    l.dnu = p[3];
    l.alpha = p[4];
    l.virgin_gain = p[5];
    l.virgin_travel_over_r = 10f64.powf(p[6]);
    l.virgin_pressure_exponent = p[7];
    // the kind of memory is the family's: a travel memory stays one
    if l.virgin_far_side_over_r.is_some() {
        l.virgin_far_side_over_r = Some(10f64.powf(p[8]));
    }
}

/// Force errors of one case, each over half the case's peak-to-peak measured force.
pub fn case_residuals(law: &DamperLaw, c: &Case) -> Vec<f64> {
    let f = law.simulate(&c.conditions, &c.u, Some(&c.v));
    let (lo, hi) =
        c.f.iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
    let s = (0.5 * (hi - lo)).max(1e-300);
    f.iter().zip(&c.f).map(|(m, d)| (m - d) / s).collect()
}

/// Weighted squared force error: each case weighs 1 (its mean squared scaled residual).
pub fn case_cost(law: &DamperLaw, cases: &[Case]) -> f64 {
    cases
        .iter()
        .map(|c| {
            let r = case_residuals(law, c);
            r.iter().map(|x| x * x).sum::<f64>() / r.len().max(1) as f64
        })
        .sum()
}

struct Problem<'a> {
    base: DamperLaw,
    cases: &'a [Case],
    free: Vec<usize>,
    /// The polish works on sigmoid coordinates, the swarm on the bounded values.
    transformed: bool,
}

fn sigmoid(w: f64) -> f64 {
    1.0 / (1.0 + (-w).exp())
}

fn logit(s: f64) -> f64 {
    let s = s.clamp(1e-9, 1.0 - 1e-9);
    (s / (1.0 - s)).ln()
}

impl Problem<'_> {
    /// Bounds of search coordinate k: the free shape parameters, then the Pi_SD scale.
    fn bounds(&self, k: usize) -> (f64, f64) {
        match self.free.get(k) {
            Some(&i) => (LOWER[i], UPPER[i]),
            None => SCALE,
        }
    }

    fn value(&self, x: &[f64], k: usize) -> f64 {
        let (lo, hi) = self.bounds(k);
        if self.transformed {
            lo + (hi - lo) * sigmoid(x[k])
        } else {
            x[k].clamp(lo, hi)
        }
    }

    fn law(&self, x: &[f64]) -> DamperLaw {
        let mut p = get(&self.base);
        for (k, &i) in self.free.iter().enumerate() {
            p[i] = self.value(x, k);
        }
        let mut l = self.base.clone();
        set(&mut l, &p);
        l.pi_sd = self.base.pi_sd * 10f64.powf(self.value(x, self.free.len()));
        l
    }
}

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, x: &Vec<f64>) -> Result<f64, Error> {
        let c = case_cost(&self.law(x), self.cases);
        Ok(if c.is_finite() { c } else { f64::MAX })
    }
}

/// Jacobians each start of a multi-start polish gets before only the best goes on. Polished
/// to the end, the five round-0 starts on the nine isotropic runs took 17-30 Jacobians each
/// (two thirds of calibrate's time); screened at 8, the full fit came out the same (Pi_SD
/// within 0.1 %, held-out rows within 0.1 point), the fit on p <= 3 MPa a basin with lower
/// extrapolation errors, and calibrate took 7.9 s instead of 13.9 s on one idle core
/// (2026-12-17).
const SCREEN_JACOBIANS: usize = 8;

pub struct SearchOptions {
    pub seed: u64,
    pub particles: usize,
    pub swarm_iterations: u64,
    /// Most Jacobians of each Levenberg-Marquardt polish.
    pub polish_jacobians: usize,
}

/// Fit the free shape parameters of `law` to `cases`; returns the law with them set. `global`
/// adds the swarm's best to the starts of the polish, `explore` adds starts with other
/// exponents n (the fit can otherwise settle in a wrong basin of n).
pub fn fit_shape(
    law: &DamperLaw,
    cases: &[Case],
    free: &[usize],
    opt: &SearchOptions,
    global: bool,
    explore: bool,
) -> Result<DamperLaw, String> {
    if cases.is_empty() {
        return Ok(law.clone());
    }
    let err = |e: Error| format!("calibrate: shape search failed: {e}");
    let problem = |transformed: bool| Problem {
        base: law.clone(),
        cases,
        free: free.to_vec(),
        transformed,
    };
    let bounded = problem(false);
    let dims = free.len() + 1;
    // starts: the present law (scale factor 1), and in a global search the swarm's best and
    // the present law with other exponents (the swarm can settle in a wrong basin of n)
    let mut here: Vec<f64> = free.iter().map(|&i| get(law)[i]).collect();
    here.push(0.0);
    let mut starts = vec![here.clone()];
    if global {
        let lo: Vec<f64> = (0..dims).map(|k| bounded.bounds(k).0).collect();
        let hi: Vec<f64> = (0..dims).map(|k| bounded.bounds(k).1).collect();
        let pso = ParticleSwarm::new((lo, hi), opt.particles)
            .with_rng_generator(rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(opt.seed));
        let res = Executor::new(problem(false), pso)
            .configure(|s| s.max_iters(opt.swarm_iterations))
            .run()
            .map_err(err)?;
        let best = res
            .state
            .get_best_param()
            .map(|p| p.position.clone())
            .ok_or("calibrate: the swarm found no finite cost")?;
        starts.push(best);
    }
    if explore {
        if let Some(k) = free.iter().position(|&i| i == 1) {
            // and with a memory switched on: at a gain of 0 the fade lengths have no gradient,
            // so a polish from the present law never leaves a memory-free basin
            let gain = free.iter().position(|&i| i == VIRGIN_GAIN);
            for n in [1.5, 3.0, 5.0] {
                let mut s = here.clone();
                s[k] = n;
                if let Some(g) = gain {
                    s[g] = s[g].max(START_VIRGIN_GAIN);
                }
                starts.push(s);
            }
        }
    }
    // every start polished for a few Jacobians, the lowest cost then polished to convergence
    // (Levenberg-Marquardt converges where the simplex crept); one start: straight to it
    let p = problem(true);
    let screen = if starts.len() > 1 {
        SCREEN_JACOBIANS.min(opt.polish_jacobians)
    } else {
        0
    };
    let mut best: Option<(f64, Vec<f64>)> = None;
    for start in &starts {
        let w0: Vec<f64> = (0..dims)
            .map(|k| {
                let (lo, hi) = p.bounds(k);
                logit((start[k] - lo) / (hi - lo))
            })
            .collect();
        let (w, c) = if screen > 0 {
            polish(&p, &w0, screen)
        } else {
            (w0, f64::INFINITY)
        };
        if best.as_ref().map(|b| c < b.0).unwrap_or(true) {
            best = Some((c, w));
        }
    }
    let (_, w) = best.ok_or("calibrate: the polish found no finite cost")?;
    let (w, _) = polish(&p, &w, opt.polish_jacobians - screen);
    Ok(p.law(&w))
}

/// Levenberg-Marquardt (fit/src/levenberg.rs) from the sigmoid coordinates `w0`, on the
/// residuals whose squares sum to [`case_cost`]; returns the coordinates and the cost.
fn polish(problem: &Problem, w0: &[f64], jacobians: usize) -> (Vec<f64>, f64) {
    let residuals = |w: &[f64]| -> Vec<f64> {
        let law = problem.law(w);
        problem
            .cases
            .iter()
            .flat_map(|c| {
                let r = case_residuals(&law, c);
                let scale = 1.0 / (r.len().max(1) as f64).sqrt();
                r.into_iter().map(move |x| x * scale)
            })
            .collect()
    };
    crate::levenberg::minimize(residuals, w0, jacobians)
}
