//! Law evaluation speed: force steps per second for a fitted-like law (with degradation) driven
//! through 10-cycle sinusoids, the predictor restarted for each, at two analysis resolutions.
//! Run: `cargo bench -p fit --bench law`.

use fit::law::{Conditions, DamperLaw};
use fit::phi::Phi;
use std::time::Instant;

fn main() {
    let c = Conditions {
        pressure: 1e6,
        radius: 0.03,
    };
    for (label, n, per_cycle) in [
        ("n=2, 400 steps/cycle", 2.0, 400usize),
        ("n=2, 2000 steps/cycle", 2.0, 2000),
        ("n=5.3, 400 steps/cycle", 5.3, 400),
    ] {
        let law = DamperLaw {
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
        };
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
