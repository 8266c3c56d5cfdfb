//! Small numeric helpers shared by the engine: the vector and orientation types and a seeded
//! random generator.
//!
//! The generator is SplitMix64: tiny, fast and fully specified, so a seed reproduces a sample on
//! any platform and any crate version (an external RNG crate could change its stream).

pub type V3 = nalgebra::Vector3<f64>;
/// A grain's orientation, body to world (the identity for spheres, which carry none). It lives
/// here, not with the polyhedra, so that the grain arrays need nothing from `poly`.
pub type Quat = nalgebra::UnitQuaternion<f64>;

/// Deterministic 64-bit generator (SplitMix64, Steele, Lea and Flood 2014).
#[derive(Clone, Debug)]
pub struct Rng {
    state: u64,
}

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self {
            state: seed ^ 0x9E37_79B9_7F4A_7C15,
        }
    }

    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
}

/// The set bits of `w`, lowest first: a loop over what a mask selects that branches only on
/// its end, where a branch on each item mispredicts as often as the items differ.
#[inline]
pub fn bits(mut w: u64) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (w != 0).then(|| {
            let b = w.trailing_zeros() as usize;
            w &= w - 1;
            b
        })
    })
}

/// Volume of the lens shared by two spheres of radii `a` and `b` whose centres are `d` apart.
pub fn sphere_overlap_volume(a: f64, b: f64, d: f64) -> f64 {
    if d >= a + b {
        return 0.0;
    }
    let (small, big) = if a < b { (a, b) } else { (b, a) };
    if d <= big - small {
        return 4.0 / 3.0 * std::f64::consts::PI * small.powi(3);
    }
    std::f64::consts::PI * (a + b - d).powi(2) * (d * d + 2.0 * d * (a + b) - 3.0 * (a - b).powi(2))
        / (12.0 * d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rng_is_reproducible_and_uniform() {
        let mut a = Rng::new(7);
        let mut b = Rng::new(7);
        let mut sum = 0.0;
        for _ in 0..100_000 {
            let x = a.uniform();
            assert_eq!(x, b.uniform());
            assert!((0.0..1.0).contains(&x));
            sum += x;
        }
        assert!((sum / 100_000.0 - 0.5).abs() < 0.005);
    }

    #[test]
    fn lens_volume_limits() {
        let v = sphere_overlap_volume(1.0, 1.0, 0.0);
        assert!((v - 4.0 / 3.0 * std::f64::consts::PI).abs() < 1e-12);
        assert_eq!(sphere_overlap_volume(1.0, 1.0, 2.0), 0.0);
        // two unit spheres at distance 1: lens volume 5 pi / 12
        let v = sphere_overlap_volume(1.0, 1.0, 1.0);
        assert!((v - 5.0 * std::f64::consts::PI / 12.0).abs() < 1e-12);
    }
}
