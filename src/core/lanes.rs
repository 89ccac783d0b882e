//! Four f64 lanes for the batched contact kernel (docs/BENCHMARKS.md, "Issue 13, first step").
//!
//! [`F4`] is a plain `[f64; 4]` (and [`F8`] two of them side by side) whose operators act lane
//! by lane; LLVM compiles them to packed instructions (one AVX instruction per operation in
//! code compiled with AVX enabled, two SSE2 ones otherwise). Each lane performs exactly the IEEE
//! operations of the scalar code, in the same order — no fused multiply-add (Rust never
//! contracts), no reassociation — so a pair computed in a lane gets the scalar path's result
//! bit for bit, and the SIMD and scalar builds give the same trajectory.
//!
//! The contact formulas are written once, generic over [`Lane`] (f64, [`F4`] or [`F8`]), so the
//! scalar solver and the batched one cannot drift apart.
//!
//! A portable crate (`wide`) was not used: its 256-bit type is chosen at compile time, so a
//! binary built for the baseline x86-64 would run SSE2 pairs even on an AVX2 machine, while
//! lanewise arrays inside a function compiled with `#[target_feature(enable = "avx2")]`
//! (selected at run time, [`avx2`]) get the full width without a special build.
//!
//! Why the geometry is not written with `glam`'s `DVec2`/`DMat2` (the redesign issue's suggested
//! crate): its types hold f64 only, while the contact formulas here are one source for f64 and
//! [`F4`]; writing them with `DVec2` would need a second copy of the solver for the lanes — the
//! drift between two copies that this design exists to prevent — or a vector type generic over
//! [`Lane`], which `glam` does not offer. Outside the kernel the 2D algebra is a handful of
//! component pairs (periodic images, wall rows, the stress sum, whose summation order fixes
//! the bits of every output file), where a new vector type would add a dependency without
//! making a formula shorter. The kernel instead names its quantities as docs/MODEL.md does
//! (Q = uᵀMu, P = u⊥ᵀMu, h = √Q, f = h_i + h_j − u·r) and keeps each formula on one line.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// Number of lanes.
pub const LANES: usize = 4;

/// The bit mask of [`F4::lt_mask`] with every lane set.
pub const ALL_LANES: u8 = (1 << LANES) - 1;

/// Four f64 lanes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct F4(pub [f64; LANES]);

impl F4 {
    /// All lanes equal to `v`.
    #[inline(always)]
    pub fn splat(v: f64) -> F4 {
        F4([v; LANES])
    }

    /// The first [`LANES`] values of `s` (one bounds check, one vector load).
    #[inline(always)]
    pub fn load(s: &[f64]) -> F4 {
        let s = &s[..LANES];
        F4([s[0], s[1], s[2], s[3]])
    }

    /// Lanewise square root (correctly rounded, as `f64::sqrt`).
    #[inline(always)]
    pub fn sqrt(self) -> F4 {
        let a = self.0;
        F4([a[0].sqrt(), a[1].sqrt(), a[2].sqrt(), a[3].sqrt()])
    }

    /// Lanewise |x|.
    #[inline(always)]
    pub fn abs(self) -> F4 {
        let a = self.0;
        F4([a[0].abs(), a[1].abs(), a[2].abs(), a[3].abs()])
    }

    /// Whether every lane of every value is finite, in one test of one sum: x · 0 is ±0 for a
    /// finite x and NaN for ±∞ or NaN, and a NaN term makes the sum NaN (twelve scalar tests
    /// per group of particles cost more).
    #[inline(always)]
    pub fn all_finite<const N: usize>(values: [F4; N]) -> bool {
        let spread = values.iter().fold(F4::splat(0.0), |acc, &v| acc + v * 0.0);
        spread.0.iter().fold(0.0, |acc, &d| acc + d) == 0.0
    }

    /// Lanewise `self < other` as a bit mask, bit l for lane l ([`ALL_LANES`] if true in every
    /// lane): one packed compare and a mask extraction, where an array of four flags costs four
    /// extractions and their tests.
    #[inline(always)]
    pub fn lt_mask(self, other: F4) -> u8 {
        let (a, b) = (self.0, other.0);
        (a[0] < b[0]) as u8
            | ((a[1] < b[1]) as u8) << 1
            | ((a[2] < b[2]) as u8) << 2
            | ((a[3] < b[3]) as u8) << 3
    }
}

/// Two groups of four lanes side by side: the warm-contact kernel runs two groups in one
/// instruction stream, so that the out-of-order core overlaps their square roots and divisions
/// (each lane still does the scalar operations in the scalar order).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct F8(pub [f64; 2 * LANES]);

impl F8 {
    /// All lanes equal to `v`.
    #[inline(always)]
    pub fn splat(v: f64) -> F8 {
        F8([v; 2 * LANES])
    }

    /// `a`'s lanes, then `b`'s.
    #[inline(always)]
    pub fn join(a: F4, b: F4) -> F8 {
        F8(std::array::from_fn(|l| if l < LANES { a.0[l] } else { b.0[l - LANES] }))
    }

    /// The first four lanes and the last four.
    #[inline(always)]
    pub fn halves(self) -> (F4, F4) {
        (F4(std::array::from_fn(|l| self.0[l])), F4(std::array::from_fn(|l| self.0[l + LANES])))
    }
}

macro_rules! lanewise {
    ($lanes:ident, $trait:ident, $method:ident, $op:tt) => {
        impl $trait for $lanes {
            type Output = $lanes;
            #[inline(always)]
            fn $method(self, rhs: $lanes) -> $lanes {
                let (a, b) = (self.0, rhs.0);
                $lanes(std::array::from_fn(|l| a[l] $op b[l]))
            }
        }
        impl $trait<f64> for $lanes {
            type Output = $lanes;
            #[inline(always)]
            fn $method(self, rhs: f64) -> $lanes {
                self $op $lanes::splat(rhs)
            }
        }
        impl $trait<$lanes> for f64 {
            type Output = $lanes;
            #[inline(always)]
            fn $method(self, rhs: $lanes) -> $lanes {
                $lanes::splat(self) $op rhs
            }
        }
    };
}

macro_rules! lanes_arithmetic {
    ($lanes:ident) => {
        lanewise!($lanes, Add, add, +);
        lanewise!($lanes, Sub, sub, -);
        lanewise!($lanes, Mul, mul, *);
        lanewise!($lanes, Div, div, /);

        impl Neg for $lanes {
            type Output = $lanes;
            #[inline(always)]
            fn neg(self) -> $lanes {
                let a = self.0;
                $lanes(std::array::from_fn(|l| -a[l]))
            }
        }

        impl Lane for $lanes {
            #[inline(always)]
            fn sqrt(self) -> $lanes {
                $lanes(self.0.map(f64::sqrt))
            }
            #[inline(always)]
            fn abs(self) -> $lanes {
                $lanes(self.0.map(f64::abs))
            }
        }
    };
}

lanes_arithmetic!(F4);
lanes_arithmetic!(F8);

/// A number type the contact formulas are written for: `f64` (the scalar solver), [`F4`] (four
/// pairs at once) or [`F8`] (eight). Generic code using it also needs `f64: Mul<T> + Sub<T> +
/// Div<T>` (a literal on the left), which all three have.
pub trait Lane:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Mul<f64, Output = Self>
{
    /// Square root (correctly rounded).
    fn sqrt(self) -> Self;
    /// |x| (exact).
    fn abs(self) -> Self;
}

impl Lane for f64 {
    #[inline(always)]
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> f64 {
        f64::abs(self)
    }
}

/// Whether this processor runs AVX2 (checked once; false off x86-64). The environment variable
/// `ARREST_NO_AVX2` (any value) answers no, so that benchmarks and the test of the two builds can
/// run the baseline kernel on an AVX2 machine; results are the same either way.
#[inline]
pub fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        use std::sync::OnceLock;
        static AVX2: OnceLock<bool> = OnceLock::new();
        *AVX2.get_or_init(|| {
            std::env::var_os("ARREST_NO_AVX2").is_none()
                && std::arch::is_x86_feature_detected!("avx2")
        })
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_do_the_scalar_arithmetic() {
        let a = F4([1.5, -2.0, 3.25, 1e-300]);
        let b = F4([0.3, 7.0, -1.0, 1e300]);
        let r = (a * b + a) / b - a.abs().sqrt();
        for l in 0..LANES {
            let (x, y) = (a.0[l], b.0[l]);
            assert_eq!(r.0[l].to_bits(), ((x * y + x) / y - x.abs().sqrt()).to_bits());
        }
        assert_eq!(a.lt_mask(b), 0b1010);
        assert_eq!(a.lt_mask(a + 1.0), ALL_LANES);
        assert_eq!(b.lt_mask(a), 0b0101);
        assert_eq!(a.lt_mask(F4::splat(f64::NAN)), 0, "NaN compares false");
        assert_eq!((-a).0[1], 2.0);
        // Finite values (huge, tiny, signed zeros) pass; one ±∞ or NaN anywhere fails.
        let finite = [F4([1e308, -1e308, 5e-324, -0.0]), F4([0.0, 1.0, -2.0, 3.0])];
        assert!(F4::all_finite(finite));
        for bad in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN] {
            for v in 0..2 {
                for l in 0..LANES {
                    let mut values = finite;
                    values[v].0[l] = bad;
                    assert!(!F4::all_finite(values), "{bad} in value {v}, lane {l}");
                }
            }
        }
        // Eight lanes: each half does the four-lane arithmetic.
        let (c, d) = (F8::join(a, b), F8::join(b, a));
        let (lo, hi) = ((c * d + c) / d - Lane::sqrt(Lane::abs(c))).halves();
        let r2 = (b * a + b) / a - b.abs().sqrt();
        for l in 0..LANES {
            assert_eq!(lo.0[l].to_bits(), r.0[l].to_bits());
            assert_eq!(hi.0[l].to_bits(), r2.0[l].to_bits());
        }
    }
}
