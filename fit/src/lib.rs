//! psd's fitting layer: the damper law F = Q Phi_u(|u|/R) z (+ c v), Q = Pi_SD p R^2, its
//! identification from DEM runs and digitized loops, and its structural exports.
//!
//! Data flow: loops ([`data::Case`]) -> convex stage ([`convex`]: Pi_SD and Phi_u by a
//! constrained QP) -> nonlinear stage ([`nonlinear`]: Bouc-Wen shape and degradation) ->
//! [`law::DamperLaw`] (law.json) -> predict, export, check.
//!
//! ```
//! use fit::law::{Conditions, DamperLaw};
//! use fit::phi::Phi;
//! let law = DamperLaw {
//!     pi_sd: 20.0,
//!     phi: Phi::constant(),
//!     uy_over_r: 0.02,
//!     n: 2.0,
//!     beta: 0.5,
//!     dnu: 0.0,
//!     viscous_c_ns_per_m: 0.0,
//!     ..Default::default()
//! };
//! let c = Conditions { pressure: 1e6, radius: 0.03 };
//! let u: Vec<f64> = (0..=400)
//!     .map(|k| 0.04 * (k as f64 * std::f64::consts::PI / 100.0).sin())
//!     .collect();
//! let f = law.simulate(&c, &u, None);
//! // the saturated force is the strength Q = Pi_SD p R^2 = 18 kN
//! let peak = f.iter().cloned().fold(0.0, f64::max);
//! assert!((peak - 18e3).abs() < 1.0);
//! ```

pub mod boucwen;
pub mod calibrate;
pub mod convex;
pub mod data;
pub mod element;
pub mod export;
pub mod law;
pub mod lawfile;
pub mod levenberg;
pub mod metrics;
pub mod nonlinear;
pub mod phi;
pub mod synth;
pub mod uncertainty;
pub mod validation;
