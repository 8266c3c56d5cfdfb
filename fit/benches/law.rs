//! Law evaluation speed: force steps per second for a fitted-like law (with degradation) driven
//! through 10-cycle sinusoids, the predictor restarted for each, at two analysis resolutions,
//! and for the committed default law (data/law/default.json: memory, two Phi_u branches and
//! its stiff unloading, beta about 26). Run: `cargo bench -p fit --bench law`.

use fit::calibrate::LawFile;
use fit::law::{Conditions, DamperLaw};
use fit::phi::Phi;
use std::time::Instant;

/// A law like a fit of the legacy data: Phi_u of degree 6, exponent n, degradation.
fn synthetic(n: f64) -> DamperLaw {
    DamperLaw {
        pi_sd: 40.0,
        phi: Phi {
            x_max: 2.0,
            coefficients: vec![1.0, 1.0, 1.1, 1.3, 1.6, 2.0, 2.5],
        },
        uy_over_r: 0.02,
        n,
        beta: 0.6,
        dnu: 0.2,
        viscous_c_ns_per_m: 0.0,
        ..Default::default()
    }
}

fn main() {
    let c = Conditions {
        pressure: 1e6,
        radius: 0.03,
    };
    let default_law = {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../data/law/default.json");
        let text = std::fs::read_to_string(path).expect("data/law/default.json");
        LawFile::from_json(&text, path)
            .expect("the default law")
            .law
    };
    for (label, law, per_cycle) in [
        ("n=2, 400 steps/cycle", synthetic(2.0), 400usize),
        ("n=2, 2000 steps/cycle", synthetic(2.0), 2000),
        ("n=5.3, 400 steps/cycle", synthetic(5.3), 400),
        ("default law, 400 steps/cycle", default_law, 400),
    ] {
        let cycles = 10;
        let repeats = 400;
        let us: Vec<f64> = (0..cycles * per_cycle)
            .map(|k| 0.04 * (2.0 * std::f64::consts::PI * k as f64 / per_cycle as f64).sin())
            .collect();
        let t = Instant::now();
        let mut sum = 0.0;
        for _ in 0..repeats {
            let mut p = law.predictor(&c);
            for &u in &us {
                sum += p.step(u, 0.0);
            }
        }
        let s = t.elapsed().as_secs_f64();
        let steps = us.len() * repeats;
        println!(
            "{label}: {:.3e} law steps/s ({steps} steps, checksum {sum:.3e})",
            steps as f64 / s
        );
    }
}
