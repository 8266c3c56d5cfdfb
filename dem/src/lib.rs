//! psd's discrete element engine for the pressurized sand damper.
//!
//! Data flow: a [`scene::Scene`] (validated, SI units) is turned into a [`system::System`]
//! (grains, analytic walls, contact law, ledger), prepared to the target pressure, then driven
//! by the piston protocol; the run returns a trace, zone energies and probe samples.
//!
//! ```
//! let scene = dem::scene::Scene::from_toml("[pressure]\npressure_mpa = 2.0\n").unwrap();
//! let r = dem::resolve::Resolved::new(&scene).unwrap();
//! assert_eq!(r.pressure, 2e6);
//! assert_eq!(r.configuration, "base");
//! // the base damper holds about 79,000 grains of 2-4 mm at porosity 0.40
//! assert!((r.expected_grains() - 79_000.0).abs() < 2_000.0);
//! ```

pub mod buffers;
pub mod checkpoint;
pub mod configuration;
pub mod contact;
pub mod grains;
pub mod ledger;
pub mod math;
pub mod measure;
pub mod neighbor;
pub mod output;
pub mod poly;
pub mod protocol;
pub mod resolve;
pub mod scene;
pub mod shape;
pub mod system;
pub mod vtk;
pub mod walls;
