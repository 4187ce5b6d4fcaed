//! [`Lanes`]: `L` lanes of `f64`, and their [`Mask`], in two forms:
//! - [`F<L>`], an array: each operation is the scalar operation written once per lane. It is
//!   the portable form (two lanes: SSE2 on x86-64, NEON on aarch64, as LLVM vectorises it).
//! - [`Avx4`] (x86-64): four lanes in one AVX register, each operation one AVX instruction.
//!   LLVM does not vectorise the array form of a loop this size cleanly (it mixes halves and
//!   single lanes, and spills), so the four-lane loop is written on the instructions.
//! - [`Avx8`] (x86-64): eight lanes in one AVX-512 register, the same operations on AVX-512F
//!   instructions, with bit masks (`__mmask8`) for the masks.
//!
//! Both compute on every lane exactly what the scalar operation computes: the same IEEE
//! operation (`+ - * /` and `sqrt` are correctly rounded on every form), the sign bit for
//! `-`, `abs` and `copysign`, Rust's `max`/`min` with the NaN rule and the operand order of
//! their x86 lowering, and never a fused multiply-add (Rust does not contract `a * b + c`).
//! What a lane cannot do in vector form (a library call for a rare argument) is patched lane
//! by lane with the scalar function ([`Lanes::patch`]).
//!
//! Everything is `#[inline(always)]`: the code must be inlined into the dispatching function
//! to be compiled with its target features.
#![allow(unsafe_code)]

use std::fmt::Debug;
use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// `L` lanes of `f64` (see the module documentation).
pub trait Lanes:
    Copy
    + Debug
    + From<f64>
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
{
    /// The number of lanes.
    const L: usize;
    /// The mask type.
    type M: Mask<V = Self>;
    /// Every lane `x`.
    fn splat(x: f64) -> Self;
    /// Lane `i` is `f(i)`.
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self;
    /// Lane `i`.
    fn get(self, i: usize) -> f64;
    /// Set lane `i`.
    fn set(&mut self, i: usize, v: f64);
    /// Square root.
    fn sqrt(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// Rust's `f64::max` (a NaN operand gives the other).
    fn max(self, b: impl Into<Self>) -> Self;
    /// Rust's `f64::min`.
    fn min(self, b: impl Into<Self>) -> Self;
    /// The magnitude of `self` with the sign of `sign`.
    fn copysign(self, sign: Self) -> Self;
    /// `self < b`.
    fn lt(self, b: impl Into<Self>) -> Self::M;
    /// `self <= b`.
    fn le(self, b: impl Into<Self>) -> Self::M;
    /// `self > b`.
    fn gt(self, b: impl Into<Self>) -> Self::M;
    /// `self >= b`.
    fn ge(self, b: impl Into<Self>) -> Self::M;
    /// `self == b`.
    fn eq(self, b: impl Into<Self>) -> Self::M;
    /// Finite lanes.
    fn is_finite(self) -> Self::M;
    /// Bits 0 and 1 of each lane's representation as masks: the quadrant of a rounded
    /// integer held in the low bits of `x + 1.5·2⁵²`.
    fn low_bits(self) -> (Self::M, Self::M);

    /// The lanes of `need` replaced by `f` of the lanes of `arg`: the scalar function for the
    /// rare arguments a lane form leaves to it.
    #[inline(always)]
    fn patch(self, need: Self::M, arg: Self, f: impl Fn(f64) -> f64) -> Self {
        let mut o = self;
        if need.any() {
            for i in 0..Self::L {
                if need.at(i) {
                    o.set(i, f(arg.get(i)));
                }
            }
        }
        o
    }
}

/// A mask over the lanes of [`Mask::V`].
pub trait Mask:
    Copy + Debug + BitAnd<Output = Self> + BitOr<Output = Self> + Not<Output = Self>
{
    /// The lanes it selects.
    type V: Lanes<M = Self>;
    /// Every lane `b`.
    fn splat(b: bool) -> Self;
    /// Lane `i` is `f(i)`.
    fn from_fn(f: impl FnMut(usize) -> bool) -> Self;
    /// Lane `i` is set.
    fn at(self, i: usize) -> bool;
    /// Some lane is set.
    fn any(self) -> bool;
    /// `a` where set, `b` elsewhere.
    fn select(self, a: impl Into<Self::V>, b: impl Into<Self::V>) -> Self::V;
}

/// The scalar-on-the-left operations (`2.0 * x`, `1.0 / x`) on lanes `V`.
pub trait ScalarOps<V>:
    Add<V, Output = V> + Sub<V, Output = V> + Mul<V, Output = V> + Div<V, Output = V>
{
}

impl<V, T> ScalarOps<V> for T where
    T: Add<V, Output = V> + Sub<V, Output = V> + Mul<V, Output = V> + Div<V, Output = V>
{
}

/// `L` lanes as an array (the portable form).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct F<const L: usize>(pub [f64; L]);

/// The mask of [`F<L>`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MF<const L: usize>([bool; L]);

macro_rules! array_binop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const L: usize> $tr for F<L> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, b: Self) -> Self {
                let mut o = self.0;
                for i in 0..L {
                    o[i] = self.0[i] $op b.0[i];
                }
                Self(o)
            }
        }
        impl<const L: usize> $tr<f64> for F<L> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, b: f64) -> Self {
                self $op F::splat(b)
            }
        }
        impl<const L: usize> $tr<F<L>> for f64 {
            type Output = F<L>;
            #[inline(always)]
            fn $f(self, b: F<L>) -> F<L> {
                F::splat(self) $op b
            }
        }
    };
}

array_binop!(Add, add, +);
array_binop!(Sub, sub, -);
array_binop!(Mul, mul, *);
array_binop!(Div, div, /);

impl<const L: usize> Neg for F<L> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|x| -x)
    }
}

impl<const L: usize> From<f64> for F<L> {
    #[inline(always)]
    fn from(x: f64) -> Self {
        Self([x; L])
    }
}

impl<const L: usize> F<L> {
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut o = self.0;
        for v in &mut o {
            *v = f(*v);
        }
        Self(o)
    }

    #[inline(always)]
    fn zip(self, b: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut o = self.0;
        for i in 0..L {
            o[i] = f(self.0[i], b.0[i]);
        }
        Self(o)
    }

    #[inline(always)]
    fn test(self, b: Self, f: impl Fn(f64, f64) -> bool) -> MF<L> {
        let mut o = [false; L];
        for i in 0..L {
            o[i] = f(self.0[i], b.0[i]);
        }
        MF(o)
    }
}

impl<const L: usize> Lanes for F<L> {
    const L: usize = L;
    type M = MF<L>;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Self([x; L])
    }
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
        Self(std::array::from_fn(f))
    }
    #[inline(always)]
    fn get(self, i: usize) -> f64 {
        self.0[i]
    }
    #[inline(always)]
    fn set(&mut self, i: usize, v: f64) {
        self.0[i] = v;
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.map(f64::abs)
    }
    #[inline(always)]
    fn max(self, b: impl Into<Self>) -> Self {
        self.zip(b.into(), f64::max)
    }
    #[inline(always)]
    fn min(self, b: impl Into<Self>) -> Self {
        self.zip(b.into(), f64::min)
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        self.zip(sign, f64::copysign)
    }
    #[inline(always)]
    fn lt(self, b: impl Into<Self>) -> MF<L> {
        self.test(b.into(), |a, b| a < b)
    }
    #[inline(always)]
    fn le(self, b: impl Into<Self>) -> MF<L> {
        self.test(b.into(), |a, b| a <= b)
    }
    #[inline(always)]
    fn gt(self, b: impl Into<Self>) -> MF<L> {
        self.test(b.into(), |a, b| a > b)
    }
    #[inline(always)]
    fn ge(self, b: impl Into<Self>) -> MF<L> {
        self.test(b.into(), |a, b| a >= b)
    }
    #[inline(always)]
    fn eq(self, b: impl Into<Self>) -> MF<L> {
        self.test(b.into(), |a, b| a == b)
    }
    #[inline(always)]
    fn is_finite(self) -> MF<L> {
        self.test(self, |a, _| a.is_finite())
    }
    #[inline(always)]
    fn low_bits(self) -> (MF<L>, MF<L>) {
        (
            MF(std::array::from_fn(|i| self.0[i].to_bits() & 1 != 0)),
            MF(std::array::from_fn(|i| self.0[i].to_bits() & 2 != 0)),
        )
    }
}

impl<const L: usize> Mask for MF<L> {
    type V = F<L>;
    #[inline(always)]
    fn splat(b: bool) -> Self {
        Self([b; L])
    }
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> bool) -> Self {
        Self(std::array::from_fn(f))
    }
    #[inline(always)]
    fn at(self, i: usize) -> bool {
        self.0[i]
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.0.iter().any(|&b| b)
    }
    #[inline(always)]
    fn select(self, a: impl Into<F<L>>, b: impl Into<F<L>>) -> F<L> {
        let (a, b) = (a.into(), b.into());
        let mut o = b.0;
        for i in 0..L {
            if self.0[i] {
                o[i] = a.0[i];
            }
        }
        F(o)
    }
}

macro_rules! array_logic {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const L: usize> $tr for MF<L> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, b: Self) -> Self {
                let mut o = self.0;
                for i in 0..L {
                    o[i] = self.0[i] $op b.0[i];
                }
                Self(o)
            }
        }
    };
}

array_logic!(BitAnd, bitand, &);
array_logic!(BitOr, bitor, |);

impl<const L: usize> Not for MF<L> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        Self(self.0.map(|b| !b))
    }
}

#[cfg(target_arch = "x86_64")]
pub use avx::Avx4;
#[cfg(target_arch = "x86_64")]
pub use avx512::Avx8;

/// Four lanes in an AVX register.
///
/// Safety: the intrinsics need a CPU with AVX2. Values of these types are made only by the
/// lane loop compiled for AVX2 (`lanes::run4_avx2`), which runs only after
/// `is_x86_feature_detected!("avx2")`, and by tests that check the same first.
#[cfg(target_arch = "x86_64")]
mod avx {
    use std::arch::x86_64::*;
    use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

    use super::{Lanes, Mask};

    /// Four `f64` lanes (see the module documentation for when they may be used).
    #[derive(Clone, Copy, Debug)]
    pub struct Avx4(__m256d);

    /// The mask of [`Avx4`]: all ones or all zeros per lane.
    #[derive(Clone, Copy, Debug)]
    pub struct AvxMask(__m256d);

    macro_rules! binop {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for Avx4 {
                type Output = Self;
                #[inline(always)]
                fn $f(self, b: Self) -> Self {
                    // SAFETY: AVX2 is present (see the type's documentation)
                    Self(unsafe { $intr(self.0, b.0) })
                }
            }
            impl $tr<f64> for Avx4 {
                type Output = Self;
                #[inline(always)]
                fn $f(self, b: f64) -> Self {
                    self.$f(Avx4::splat(b))
                }
            }
            impl $tr<Avx4> for f64 {
                type Output = Avx4;
                #[inline(always)]
                fn $f(self, b: Avx4) -> Avx4 {
                    Avx4::splat(self).$f(b)
                }
            }
        };
    }

    binop!(Add, add, _mm256_add_pd);
    binop!(Sub, sub, _mm256_sub_pd);
    binop!(Mul, mul, _mm256_mul_pd);
    binop!(Div, div, _mm256_div_pd);

    #[inline(always)]
    fn sign() -> __m256d {
        // SAFETY: AVX2 is present
        unsafe { _mm256_set1_pd(-0.0) }
    }

    impl Neg for Avx4 {
        type Output = Self;
        #[inline(always)]
        fn neg(self) -> Self {
            // SAFETY: AVX2 is present
            Self(unsafe { _mm256_xor_pd(self.0, sign()) })
        }
    }

    impl From<f64> for Avx4 {
        #[inline(always)]
        fn from(x: f64) -> Self {
            Self::splat(x)
        }
    }

    impl Avx4 {
        #[inline(always)]
        fn cmp<const P: i32>(self, b: Self) -> AvxMask {
            // SAFETY: AVX2 is present
            AvxMask(unsafe { _mm256_cmp_pd::<P>(self.0, b.0) })
        }

        #[inline(always)]
        fn to_array(self) -> [f64; 4] {
            let mut a = [0.0; 4];
            // SAFETY: AVX2 is present; `a` has room for four f64
            unsafe { _mm256_storeu_pd(a.as_mut_ptr(), self.0) };
            a
        }

        #[inline(always)]
        fn from_array(a: [f64; 4]) -> Self {
            // SAFETY: AVX2 is present; `a` holds four f64
            Self(unsafe { _mm256_loadu_pd(a.as_ptr()) })
        }
    }

    impl Lanes for Avx4 {
        const L: usize = 4;
        type M = AvxMask;
        #[inline(always)]
        fn splat(x: f64) -> Self {
            // SAFETY: AVX2 is present
            Self(unsafe { _mm256_set1_pd(x) })
        }
        #[inline(always)]
        fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
            Self::from_array(std::array::from_fn(f))
        }
        #[inline(always)]
        fn get(self, i: usize) -> f64 {
            self.to_array()[i]
        }
        #[inline(always)]
        fn set(&mut self, i: usize, v: f64) {
            let mut a = self.to_array();
            a[i] = v;
            *self = Self::from_array(a);
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            // SAFETY: AVX2 is present
            Self(unsafe { _mm256_sqrt_pd(self.0) })
        }
        #[inline(always)]
        fn abs(self) -> Self {
            // SAFETY: AVX2 is present
            Self(unsafe { _mm256_andnot_pd(sign(), self.0) })
        }
        #[inline(always)]
        fn max(self, b: impl Into<Self>) -> Self {
            // x86-64's lowering of Rust's `a.max(b)`: `maxpd(b, a)` (which gives `a` when they
            // are equal or either is NaN), then `b` where `a` is NaN
            let b = b.into();
            // SAFETY: AVX2 is present
            unsafe {
                let m = _mm256_max_pd(b.0, self.0);
                let a_nan = _mm256_cmp_pd::<_CMP_UNORD_Q>(self.0, self.0);
                Self(_mm256_blendv_pd(m, b.0, a_nan))
            }
        }
        #[inline(always)]
        fn min(self, b: impl Into<Self>) -> Self {
            let b = b.into();
            // SAFETY: AVX2 is present
            unsafe {
                let m = _mm256_min_pd(b.0, self.0);
                let a_nan = _mm256_cmp_pd::<_CMP_UNORD_Q>(self.0, self.0);
                Self(_mm256_blendv_pd(m, b.0, a_nan))
            }
        }
        #[inline(always)]
        fn copysign(self, s: Self) -> Self {
            // SAFETY: AVX2 is present
            Self(unsafe {
                _mm256_or_pd(_mm256_andnot_pd(sign(), self.0), _mm256_and_pd(sign(), s.0))
            })
        }
        #[inline(always)]
        fn lt(self, b: impl Into<Self>) -> AvxMask {
            self.cmp::<_CMP_LT_OQ>(b.into())
        }
        #[inline(always)]
        fn le(self, b: impl Into<Self>) -> AvxMask {
            self.cmp::<_CMP_LE_OQ>(b.into())
        }
        #[inline(always)]
        fn gt(self, b: impl Into<Self>) -> AvxMask {
            self.cmp::<_CMP_GT_OQ>(b.into())
        }
        #[inline(always)]
        fn ge(self, b: impl Into<Self>) -> AvxMask {
            self.cmp::<_CMP_GE_OQ>(b.into())
        }
        #[inline(always)]
        fn eq(self, b: impl Into<Self>) -> AvxMask {
            self.cmp::<_CMP_EQ_OQ>(b.into())
        }
        #[inline(always)]
        fn is_finite(self) -> AvxMask {
            // `f64::is_finite`: |x| < ∞ (false for NaN)
            self.abs().lt(f64::INFINITY)
        }
        #[inline(always)]
        fn low_bits(self) -> (AvxMask, AvxMask) {
            // SAFETY: AVX2 is present
            unsafe {
                let bits = _mm256_castpd_si256(self.0);
                let one = _mm256_set1_epi64x(1);
                let two = _mm256_set1_epi64x(2);
                let b0 = _mm256_cmpeq_epi64(_mm256_and_si256(bits, one), one);
                let b1 = _mm256_cmpeq_epi64(_mm256_and_si256(bits, two), two);
                (
                    AvxMask(_mm256_castsi256_pd(b0)),
                    AvxMask(_mm256_castsi256_pd(b1)),
                )
            }
        }
    }

    impl Mask for AvxMask {
        type V = Avx4;
        #[inline(always)]
        fn splat(b: bool) -> Self {
            Self::from_fn(|_| b)
        }
        #[inline(always)]
        fn from_fn(mut f: impl FnMut(usize) -> bool) -> Self {
            let lane = |b: bool| f64::from_bits(if b { u64::MAX } else { 0 });
            let a: [f64; 4] = std::array::from_fn(|i| lane(f(i)));
            AvxMask(Avx4::from_array(a).0)
        }
        #[inline(always)]
        fn at(self, i: usize) -> bool {
            // SAFETY: AVX2 is present
            (unsafe { _mm256_movemask_pd(self.0) } >> i) & 1 != 0
        }
        #[inline(always)]
        fn any(self) -> bool {
            // SAFETY: AVX2 is present
            unsafe { _mm256_movemask_pd(self.0) != 0 }
        }
        #[inline(always)]
        fn select(self, a: impl Into<Avx4>, b: impl Into<Avx4>) -> Avx4 {
            // SAFETY: AVX2 is present
            Avx4(unsafe { _mm256_blendv_pd(b.into().0, a.into().0, self.0) })
        }
    }

    impl BitAnd for AvxMask {
        type Output = Self;
        #[inline(always)]
        fn bitand(self, b: Self) -> Self {
            // SAFETY: AVX2 is present
            Self(unsafe { _mm256_and_pd(self.0, b.0) })
        }
    }

    impl BitOr for AvxMask {
        type Output = Self;
        #[inline(always)]
        fn bitor(self, b: Self) -> Self {
            // SAFETY: AVX2 is present
            Self(unsafe { _mm256_or_pd(self.0, b.0) })
        }
    }

    impl Not for AvxMask {
        type Output = Self;
        #[inline(always)]
        fn not(self) -> Self {
            // SAFETY: AVX2 is present
            Self(unsafe { _mm256_xor_pd(self.0, _mm256_castsi256_pd(_mm256_set1_epi64x(-1))) })
        }
    }
}

/// Eight lanes in an AVX-512 register.
///
/// Safety: the intrinsics need a CPU with AVX-512F. Values of these types are made only by
/// the lane loop compiled for it (`lanes::run8_avx512`), which runs only after
/// `is_x86_feature_detected!("avx512f")`, and by tests that check the same first.
#[cfg(target_arch = "x86_64")]
mod avx512 {
    use std::arch::x86_64::*;
    use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

    use super::{Lanes, Mask};

    /// Eight `f64` lanes (see the module documentation for when they may be used).
    #[derive(Clone, Copy, Debug)]
    pub struct Avx8(__m512d);

    /// The mask of [`Avx8`]: bit `i` for lane `i`.
    #[derive(Clone, Copy, Debug)]
    pub struct Avx8Mask(__mmask8);

    macro_rules! binop {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for Avx8 {
                type Output = Self;
                #[inline(always)]
                fn $f(self, b: Self) -> Self {
                    // SAFETY: AVX-512F is present (see the type's documentation)
                    Self(unsafe { $intr(self.0, b.0) })
                }
            }
            impl $tr<f64> for Avx8 {
                type Output = Self;
                #[inline(always)]
                fn $f(self, b: f64) -> Self {
                    self.$f(Avx8::splat(b))
                }
            }
            impl $tr<Avx8> for f64 {
                type Output = Avx8;
                #[inline(always)]
                fn $f(self, b: Avx8) -> Avx8 {
                    Avx8::splat(self).$f(b)
                }
            }
        };
    }

    binop!(Add, add, _mm512_add_pd);
    binop!(Sub, sub, _mm512_sub_pd);
    binop!(Mul, mul, _mm512_mul_pd);
    binop!(Div, div, _mm512_div_pd);

    /// The sign bit of every lane, as integers (AVX-512F has the bitwise operations on
    /// integers only).
    #[inline(always)]
    fn sign() -> __m512i {
        // SAFETY: AVX-512F is present
        unsafe { _mm512_set1_epi64(i64::MIN) }
    }

    #[inline(always)]
    fn bits(x: __m512d) -> __m512i {
        // SAFETY: AVX-512F is present
        unsafe { _mm512_castpd_si512(x) }
    }

    #[inline(always)]
    fn float(x: __m512i) -> __m512d {
        // SAFETY: AVX-512F is present
        unsafe { _mm512_castsi512_pd(x) }
    }

    impl Neg for Avx8 {
        type Output = Self;
        #[inline(always)]
        fn neg(self) -> Self {
            // SAFETY: AVX-512F is present
            Self(float(unsafe { _mm512_xor_si512(bits(self.0), sign()) }))
        }
    }

    impl From<f64> for Avx8 {
        #[inline(always)]
        fn from(x: f64) -> Self {
            Self::splat(x)
        }
    }

    impl Avx8 {
        #[inline(always)]
        fn cmp<const P: i32>(self, b: Self) -> Avx8Mask {
            // SAFETY: AVX-512F is present
            Avx8Mask(unsafe { _mm512_cmp_pd_mask::<P>(self.0, b.0) })
        }

        #[inline(always)]
        fn to_array(self) -> [f64; 8] {
            let mut a = [0.0; 8];
            // SAFETY: AVX-512F is present; `a` has room for eight f64
            unsafe { _mm512_storeu_pd(a.as_mut_ptr(), self.0) };
            a
        }

        #[inline(always)]
        fn from_array(a: [f64; 8]) -> Self {
            // SAFETY: AVX-512F is present; `a` holds eight f64
            Self(unsafe { _mm512_loadu_pd(a.as_ptr()) })
        }
    }

    impl Lanes for Avx8 {
        const L: usize = 8;
        type M = Avx8Mask;
        #[inline(always)]
        fn splat(x: f64) -> Self {
            // SAFETY: AVX-512F is present
            Self(unsafe { _mm512_set1_pd(x) })
        }
        #[inline(always)]
        fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
            Self::from_array(std::array::from_fn(f))
        }
        #[inline(always)]
        fn get(self, i: usize) -> f64 {
            self.to_array()[i]
        }
        #[inline(always)]
        fn set(&mut self, i: usize, v: f64) {
            let mut a = self.to_array();
            a[i] = v;
            *self = Self::from_array(a);
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            // SAFETY: AVX-512F is present
            Self(unsafe { _mm512_sqrt_pd(self.0) })
        }
        #[inline(always)]
        fn abs(self) -> Self {
            // SAFETY: AVX-512F is present
            Self(float(unsafe { _mm512_andnot_si512(sign(), bits(self.0)) }))
        }
        #[inline(always)]
        fn max(self, b: impl Into<Self>) -> Self {
            // as Avx4::max: `maxpd(b, a)`, then `b` where `a` is NaN
            let b = b.into();
            // SAFETY: AVX-512F is present
            unsafe {
                let m = _mm512_max_pd(b.0, self.0);
                let a_nan = _mm512_cmp_pd_mask::<_CMP_UNORD_Q>(self.0, self.0);
                Self(_mm512_mask_blend_pd(a_nan, m, b.0))
            }
        }
        #[inline(always)]
        fn min(self, b: impl Into<Self>) -> Self {
            let b = b.into();
            // SAFETY: AVX-512F is present
            unsafe {
                let m = _mm512_min_pd(b.0, self.0);
                let a_nan = _mm512_cmp_pd_mask::<_CMP_UNORD_Q>(self.0, self.0);
                Self(_mm512_mask_blend_pd(a_nan, m, b.0))
            }
        }
        #[inline(always)]
        fn copysign(self, s: Self) -> Self {
            // SAFETY: AVX-512F is present
            Self(float(unsafe {
                _mm512_or_si512(
                    _mm512_andnot_si512(sign(), bits(self.0)),
                    _mm512_and_si512(sign(), bits(s.0)),
                )
            }))
        }
        #[inline(always)]
        fn lt(self, b: impl Into<Self>) -> Avx8Mask {
            self.cmp::<_CMP_LT_OQ>(b.into())
        }
        #[inline(always)]
        fn le(self, b: impl Into<Self>) -> Avx8Mask {
            self.cmp::<_CMP_LE_OQ>(b.into())
        }
        #[inline(always)]
        fn gt(self, b: impl Into<Self>) -> Avx8Mask {
            self.cmp::<_CMP_GT_OQ>(b.into())
        }
        #[inline(always)]
        fn ge(self, b: impl Into<Self>) -> Avx8Mask {
            self.cmp::<_CMP_GE_OQ>(b.into())
        }
        #[inline(always)]
        fn eq(self, b: impl Into<Self>) -> Avx8Mask {
            self.cmp::<_CMP_EQ_OQ>(b.into())
        }
        #[inline(always)]
        fn is_finite(self) -> Avx8Mask {
            // `f64::is_finite`: |x| < ∞ (false for NaN)
            self.abs().lt(f64::INFINITY)
        }
        #[inline(always)]
        fn low_bits(self) -> (Avx8Mask, Avx8Mask) {
            // SAFETY: AVX-512F is present
            unsafe {
                let b = bits(self.0);
                (
                    Avx8Mask(_mm512_test_epi64_mask(b, _mm512_set1_epi64(1))),
                    Avx8Mask(_mm512_test_epi64_mask(b, _mm512_set1_epi64(2))),
                )
            }
        }
    }

    impl Mask for Avx8Mask {
        type V = Avx8;
        #[inline(always)]
        fn splat(b: bool) -> Self {
            Self(if b { 0xff } else { 0 })
        }
        #[inline(always)]
        fn from_fn(mut f: impl FnMut(usize) -> bool) -> Self {
            Self((0..8).fold(0, |k, i| k | (u8::from(f(i)) << i)))
        }
        #[inline(always)]
        fn at(self, i: usize) -> bool {
            (self.0 >> i) & 1 != 0
        }
        #[inline(always)]
        fn any(self) -> bool {
            self.0 != 0
        }
        #[inline(always)]
        fn select(self, a: impl Into<Avx8>, b: impl Into<Avx8>) -> Avx8 {
            // SAFETY: AVX-512F is present
            Avx8(unsafe { _mm512_mask_blend_pd(self.0, b.into().0, a.into().0) })
        }
    }

    impl BitAnd for Avx8Mask {
        type Output = Self;
        #[inline(always)]
        fn bitand(self, b: Self) -> Self {
            Self(self.0 & b.0)
        }
    }

    impl BitOr for Avx8Mask {
        type Output = Self;
        #[inline(always)]
        fn bitor(self, b: Self) -> Self {
            Self(self.0 | b.0)
        }
    }

    impl Not for Avx8Mask {
        type Output = Self;
        #[inline(always)]
        fn not(self) -> Self {
            Self(!self.0)
        }
    }
}
