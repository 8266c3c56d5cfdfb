//! psd's fitting layer: the damper law F = Q Phi_u(|u|/R) z (+ c v), Q = Pi_SD p R^2, its
//! identification from DEM runs and digitized loops, and its structural exports.
//!
//! Data flow: loops ([`data::Case`]) -> convex stage ([`convex`]: Pi_SD and Phi_u by a
//! constrained QP) -> nonlinear stage ([`nonlinear`]: Bouc-Wen shape and degradation) ->
//! [`law::DamperLaw`] (law.json) -> predict, export, check.

pub mod boucwen;
pub mod calibrate;
pub mod convex;
pub mod data;
pub mod export;
pub mod law;
pub mod metrics;
pub mod nonlinear;
pub mod phi;
pub mod synth;
