//! psd's discrete element engine for the pressurized sand damper.
//!
//! Data flow: a [`scene::Scene`] (validated, SI units) is turned into a [`system::System`]
//! (grains, analytic walls, contact law, ledger), prepared to the target pressure, then driven
//! by the piston protocol; the run returns a trace, zone energies and probe samples.

pub mod checkpoint;
pub mod contact;
pub mod damper;
pub mod grains;
pub mod ledger;
pub mod math;
pub mod measure;
pub mod neighbor;
pub mod output;
pub mod resolve;
pub mod scene;
pub mod shape;
pub mod system;
pub mod vtk;
pub mod walls;
