//! Four f64 lanes in an AVX register ([`F4`]), for x86_64 CPUs that have AVX.

use super::{Real, P3};
use crate::math::V3;
use std::arch::x86_64::*;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// Lanes a batch evaluates together.
pub const LANES: usize = 4;

// `P3::load` and `P3::store_to` read and write four V3 as twelve f64 in a row.
const _: () = assert!(std::mem::size_of::<[V3; LANES]>() == 12 * std::mem::size_of::<f64>());

/// Four f64 lanes in one AVX register.
///
/// Only functions built for AVX (`sphero::kept_sum_avx` and `poly::fill_world_avx`, entered
/// after the CPU was seen to have it) make and use these: each operation is one AVX
/// instruction, written as `unsafe` because the compiler cannot see that check.
#[derive(Clone, Copy, Debug)]
pub struct F4(__m256d);

impl F4 {
    /// The lanes `v` (lane 0 first), from registers (a load of lanes written one at a time
    /// would wait for the stores).
    #[inline(always)]
    pub fn new(v: [f64; LANES]) -> F4 {
        // SAFETY: AVX is there (the type's rule).
        F4(unsafe { _mm256_setr_pd(v[0], v[1], v[2], v[3]) })
    }

    #[inline(always)]
    pub fn store(self) -> [f64; LANES] {
        let mut v = [0.0; LANES];
        // SAFETY: AVX is there (the type's rule); the store is unaligned and writes 4 f64.
        unsafe { _mm256_storeu_pd(v.as_mut_ptr(), self.0) };
        v
    }

    /// Per lane (bit i), whether `self < bound` (false for a NaN, as `<`).
    #[inline(always)]
    pub fn lt(self, bound: F4) -> u32 {
        self.compare::<_CMP_LT_OQ>(bound)
    }

    /// Per lane (bit i), whether `self >= bound` (false for a NaN, as `>=`).
    #[inline(always)]
    pub fn ge(self, bound: F4) -> u32 {
        self.compare::<_CMP_GE_OQ>(bound)
    }

    /// Per lane (bit i), whether `self == bound`.
    #[inline(always)]
    pub fn eq(self, bound: F4) -> u32 {
        self.compare::<_CMP_EQ_OQ>(bound)
    }

    /// Per lane (bit i), the AVX comparison `OP` of `self` with `bound`.
    #[inline(always)]
    fn compare<const OP: i32>(self, bound: F4) -> u32 {
        // SAFETY: AVX is there (the type's rule).
        unsafe { _mm256_movemask_pd(_mm256_cmp_pd::<OP>(self.0, bound.0)) as u32 }
    }
}

/// `F4(op(a, b))` for an AVX instruction `op`.
macro_rules! avx {
    ($op:ident, $($x:expr),*) => {
        // SAFETY: AVX is there (the type's rule).
        F4(unsafe { $op($($x.0),*) })
    };
}

/// `impl $trait for F4` by the AVX instruction `$op`.
macro_rules! binary {
    ($trait:ident, $method:ident, $op:ident) => {
        impl $trait for F4 {
            type Output = F4;
            #[inline(always)]
            fn $method(self, o: F4) -> F4 {
                avx!($op, self, o)
            }
        }
    };
}

binary!(Add, add, _mm256_add_pd);
binary!(Sub, sub, _mm256_sub_pd);
binary!(Mul, mul, _mm256_mul_pd);
binary!(Div, div, _mm256_div_pd);

impl Neg for F4 {
    type Output = F4;
    /// The sign bit flipped, as the scalar negation is compiled.
    #[inline(always)]
    fn neg(self) -> F4 {
        avx!(_mm256_xor_pd, self, F4::splat(-0.0))
    }
}

impl Real for F4 {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        // SAFETY: AVX is there (the type's rule).
        F4(unsafe { _mm256_set1_pd(v) })
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        avx!(_mm256_sqrt_pd, self)
    }
    #[inline(always)]
    fn if_lt(self, bound: Self, then: Self, otherwise: Self) -> Self {
        // SAFETY: AVX is there (the type's rule).
        F4(unsafe {
            let m = _mm256_cmp_pd::<_CMP_LT_OQ>(self.0, bound.0);
            _mm256_blendv_pd(otherwise.0, then.0, m)
        })
    }
    #[inline(always)]
    fn if_gt(self, bound: Self, then: Self, otherwise: Self) -> Self {
        bound.if_lt(self, then, otherwise)
    }
}

impl P3<F4> {
    /// The four vectors `v` as lanes.
    #[inline(always)]
    pub fn gather(v: [&V3; LANES]) -> P3<F4> {
        let at = |k: usize| F4::new([v[0][k], v[1][k], v[2][k], v[3][k]]);
        P3 {
            x: at(0),
            y: at(1),
            z: at(2),
        }
    }

    /// The four vectors.
    #[inline(always)]
    pub fn store(&self) -> [V3; LANES] {
        let (x, y, z) = (self.x.store(), self.y.store(), self.z.store());
        let at = |i: usize| V3::new(x[i], y[i], z[i]);
        [at(0), at(1), at(2), at(3)]
    }

    /// Four consecutive vectors as lanes: three loads and nine shuffles, where [`gather`]
    /// moves the twelve numbers one at a time.
    ///
    /// [`gather`]: P3::gather
    #[inline(always)]
    pub fn load(v: &[V3; LANES]) -> P3<F4> {
        let p = v.as_ptr().cast::<f64>();
        // SAFETY: AVX is there (the type's rule); a V3 is three f64 in a row (nalgebra's
        // array storage), so four are twelve, read unaligned.
        unsafe {
            // [x0 y0 z0 x1], [y1 z1 x2 y2], [z2 x3 y3 z3]
            let (a, b, c) = (
                _mm256_loadu_pd(p),
                _mm256_loadu_pd(p.add(4)),
                _mm256_loadu_pd(p.add(8)),
            );
            let ac = _mm256_permute2f128_pd::<0x30>(a, c); // x0 y0 y3 z3
            let ab = _mm256_permute2f128_pd::<0x21>(a, b); // z0 x1 y1 z1
            let bc = _mm256_permute2f128_pd::<0x21>(b, c); // x2 y2 z2 x3
            let lo = _mm256_permute2f128_pd::<0x20>(ac, bc); // x0 y0 x2 y2
            let hi = _mm256_permute2f128_pd::<0x31>(ab, ac); // y1 z1 y3 z3
            let mid = _mm256_permute2f128_pd::<0x30>(ab, bc); // z0 x1 z2 x3
            P3 {
                x: F4(_mm256_shuffle_pd::<0b1010>(lo, mid)), // x0 x1 x2 x3
                y: F4(_mm256_shuffle_pd::<0b0101>(lo, hi)),  // y0 y1 y2 y3
                z: F4(_mm256_shuffle_pd::<0b1010>(mid, hi)), // z0 z1 z2 z3
            }
        }
    }

    /// The four vectors written to four consecutive ones: seven shuffles and three stores.
    #[inline(always)]
    pub fn store_to(&self, out: &mut [V3; LANES]) {
        let p = out.as_mut_ptr().cast::<f64>();
        // SAFETY: AVX is there (the type's rule); four V3 are twelve f64 in a row, written
        // unaligned.
        unsafe {
            let (x, y, z) = (self.x.0, self.y.0, self.z.0);
            let xy_lo = _mm256_unpacklo_pd(x, y); // x0 y0 x2 y2
            let xy_hi = _mm256_unpackhi_pd(x, y); // x1 y1 x3 y3
            let zx = _mm256_unpacklo_pd(z, xy_hi); // z0 x1 z2 x3
            let yz = _mm256_unpackhi_pd(y, z); // y1 z1 y3 z3
            _mm256_storeu_pd(p, _mm256_permute2f128_pd::<0x20>(xy_lo, zx));
            _mm256_storeu_pd(p.add(4), _mm256_permute2f128_pd::<0x30>(yz, xy_lo));
            _mm256_storeu_pd(p.add(8), _mm256_permute2f128_pd::<0x31>(zx, yz));
        }
    }

    #[inline(always)]
    pub fn splat(v: &V3) -> P3<F4> {
        P3 {
            x: F4::splat(v.x),
            y: F4::splat(v.y),
            z: F4::splat(v.z),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Rng;

    fn v(rng: &mut Rng) -> V3 {
        V3::new(
            rng.range(-2.0, 2.0),
            rng.range(-2.0, 2.0),
            rng.range(-2.0, 2.0),
        )
    }

    fn lanes(v: &[V3]) -> P3<F4> {
        P3::gather([&v[0], &v[1], &v[2], &v[3]])
    }

    /// The lanes give nalgebra's bits: each lane's dot, cross, squared norm, unit vector and
    /// quotient against nalgebra's on the same vectors, and the clamp's selects against
    /// `f64::clamp` on the signed zeros and NaN it passes through.
    #[test]
    fn each_lane_is_the_scalar_arithmetic_bit_for_bit() {
        assert!(
            std::arch::is_x86_feature_detected!("avx"),
            "this CPU has no AVX: the lanes are not used on it, and this test cannot run"
        );
        let mut rng = Rng::new(17);
        for _ in 0..2_000 {
            let (a, b): (Vec<V3>, Vec<V3>) = (0..LANES).map(|_| (v(&mut rng), v(&mut rng))).unzip();
            let (la, lb) = (lanes(&a), lanes(&b));
            let (dot, norm) = (la.dot(&lb).store(), la.norm_squared().store());
            let (cross, unit, quotient) = (
                la.cross(&lb).store(),
                la.normalize().store(),
                (la / lb.x).store(),
            );
            for i in 0..LANES {
                assert_eq!(dot[i].to_bits(), a[i].dot(&b[i]).to_bits());
                assert_eq!(norm[i].to_bits(), a[i].norm_squared().to_bits());
                let scalar = P3::from(&a[i]).dot(&P3::from(&b[i]));
                assert_eq!(scalar.to_bits(), a[i].dot(&b[i]).to_bits());
                for (lane, want) in [
                    (cross[i], a[i].cross(&b[i])),
                    (unit[i], a[i].normalize()),
                    (quotient[i], a[i] / b[i].x),
                ] {
                    for k in 0..3 {
                        assert_eq!(lane[k].to_bits(), want[k].to_bits());
                    }
                }
            }
        }
        // four consecutive vectors in and out by the shuffles, as gathered and stored one
        // number at a time
        for _ in 0..100 {
            let four = [v(&mut rng), v(&mut rng), v(&mut rng), v(&mut rng)];
            let (loaded, gathered) = (P3::load(&four), lanes(&four));
            let mut out = [V3::zeros(); LANES];
            loaded.store_to(&mut out);
            assert_eq!(out, four);
            assert_eq!(loaded.store(), gathered.store());
        }
        let odd = [-0.0, f64::NAN, -0.5, 1.5];
        let clamped = F4::new(odd).clamp_unit().store();
        for i in 0..LANES {
            let want = odd[i].clamp(0.0, 1.0).to_bits();
            assert_eq!(clamped[i].to_bits(), want, "lane {i}");
            assert_eq!(odd[i].clamp_unit().to_bits(), want, "scalar {i}");
        }
        let negated = (-F4::new(odd)).store();
        for i in 0..LANES {
            assert_eq!(negated[i].to_bits(), (-odd[i]).to_bits());
        }
    }
}
