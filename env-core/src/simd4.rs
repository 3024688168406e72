//! Four `f64` lanes in one 256-bit AVX register, with the few operations
//! the four-lane substep ([`crate::lanes`]) needs.
//!
//! Every arithmetic operation is the IEEE one of each lane (no fused
//! multiply-add), so a lane computes what the scalar code computes, bit for
//! bit. The operations need AVX: they are reached only through
//! `lanes::step_four_avx2`, which runs after the CPU was found to have AVX2.
//! Hand-written rather than left to the compiler's vectorizer, which split
//! the lane arrays into halves and scalar moves.

use std::arch::x86_64::*;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// Four lanes.
#[derive(Clone, Copy)]
#[repr(transparent)]
pub(crate) struct F4(__m256d);

/// Four lane flags (all bits set where true), from comparisons.
#[derive(Clone, Copy)]
#[repr(transparent)]
pub(crate) struct M4(__m256d);

// SAFETY (every `unsafe` block below): the intrinsics need AVX, which the
// only caller (`lanes::step_four_avx2`) checked; loads and stores go
// through arrays of exactly four values.

impl F4 {
    #[inline(always)]
    pub fn splat(x: f64) -> F4 {
        unsafe { F4(_mm256_set1_pd(x)) }
    }

    #[inline(always)]
    pub fn from_array(a: [f64; 4]) -> F4 {
        unsafe { F4(_mm256_loadu_pd(a.as_ptr())) }
    }

    #[inline(always)]
    pub fn to_array(self) -> [f64; 4] {
        let mut a = [0.0; 4];
        unsafe { _mm256_storeu_pd(a.as_mut_ptr(), self.0) };
        a
    }

    /// `|x|`: the sign bit cleared, as `f64::abs`.
    #[inline(always)]
    pub fn abs(self) -> F4 {
        unsafe { F4(_mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0)) }
    }

    /// `1.0` with each lane's sign: `f64::signum`, except that a NaN lane
    /// gives +-1 (the caller never uses a NaN lane's result).
    #[inline(always)]
    pub fn signum(self) -> F4 {
        unsafe { F4(_mm256_or_pd(_mm256_and_pd(self.0, _mm256_set1_pd(-0.0)), _mm256_set1_pd(1.0))) }
    }

    /// `self < o` (false where either is NaN, as `<`).
    #[inline(always)]
    pub fn lt(self, o: F4) -> M4 {
        unsafe { M4(_mm256_cmp_pd::<_CMP_LT_OQ>(self.0, o.0)) }
    }

    /// `self <= o` (false where either is NaN, as `<=`).
    #[inline(always)]
    pub fn le(self, o: F4) -> M4 {
        unsafe { M4(_mm256_cmp_pd::<_CMP_LE_OQ>(self.0, o.0)) }
    }

    /// `self == o` (`-0.0 == 0.0`, NaN never equal, as `==`).
    #[inline(always)]
    pub fn eq(self, o: F4) -> M4 {
        unsafe { M4(_mm256_cmp_pd::<_CMP_EQ_OQ>(self.0, o.0)) }
    }
}

impl M4 {
    /// Every flag false.
    #[inline(always)]
    pub fn none() -> M4 {
        unsafe { M4(_mm256_setzero_pd()) }
    }

    #[inline(always)]
    pub fn from_bools(b: [bool; 4]) -> M4 {
        let f = |x: bool| if x { f64::from_bits(u64::MAX) } else { 0.0 };
        unsafe { M4(_mm256_setr_pd(f(b[0]), f(b[1]), f(b[2]), f(b[3]))) }
    }

    /// Lane `l`'s flag is bit `l`. (Test lanes on these bits rather than
    /// in a closure: a closure is compiled without AVX and would call the
    /// intrinsic instead of inlining it.)
    #[inline(always)]
    pub fn bits(self) -> u32 {
        unsafe { _mm256_movemask_pd(self.0) as u32 }
    }

    #[inline(always)]
    pub fn any(self) -> bool {
        self.bits() != 0
    }

    #[inline(always)]
    pub fn and(self, o: M4) -> M4 {
        unsafe { M4(_mm256_and_pd(self.0, o.0)) }
    }

    #[inline(always)]
    pub fn or(self, o: M4) -> M4 {
        unsafe { M4(_mm256_or_pd(self.0, o.0)) }
    }

    #[inline(always)]
    pub fn not(self) -> M4 {
        unsafe { M4(_mm256_xor_pd(self.0, _mm256_castsi256_pd(_mm256_set1_epi64x(-1)))) }
    }

    /// `if flag { a } else { b }` in each lane.
    #[inline(always)]
    pub fn select(self, a: F4, b: F4) -> F4 {
        unsafe { F4(_mm256_blendv_pd(b.0, a.0, self.0)) }
    }
}

macro_rules! binary {
    ($tr:ident, $f:ident, $intr:ident) => {
        impl $tr for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: F4) -> F4 {
                unsafe { F4($intr(self.0, o.0)) }
            }
        }
        impl $tr<f64> for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: f64) -> F4 {
                self.$f(F4::splat(o))
            }
        }
        impl $tr<F4> for f64 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: F4) -> F4 {
                F4::splat(self).$f(o)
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
    /// The sign bit flipped, as scalar negation (also of 0 and NaN).
    #[inline(always)]
    fn neg(self) -> F4 {
        unsafe { F4(_mm256_xor_pd(self.0, _mm256_set1_pd(-0.0))) }
    }
}
