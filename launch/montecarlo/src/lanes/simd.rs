//! `F<L>`: `L` lanes of `f64`, and `M<L>`, their mask.
//!
//! Why not a SIMD crate: every operation here is the scalar operation written once per lane
//! (`for i in 0..L`), so each lane computes exactly what the scalar loop computes, by
//! construction: the same IEEE operation (`+ - * /`, `sqrt`, Rust's `max`/`min` with their
//! NaN rules, `copysign`) on the same operands, never a fused multiply-add (Rust does not
//! contract). The lane loops have a constant trip count and are fully unrolled; inlined into a
//! function compiled for AVX2 ([`super::Width`]) LLVM turns each into one 256-bit instruction,
//! elsewhere into SSE2's (or NEON's) 128-bit ones. What a lane cannot do in vector form (a
//! library call for a rare argument) is patched lane by lane with the scalar function
//! ([`F::patch`]).
//!
//! Everything is `#[inline(always)]`: the code must be inlined into the dispatching function
//! to be compiled with its target features.

use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// `L` lanes of `f64`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct F<const L: usize>(pub [f64; L]);

/// A mask over `L` lanes. (Booleans: LLVM keeps them in vector registers as well as it does
/// all-ones words, and selects on them are faster here.)
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct M<const L: usize>([bool; L]);

macro_rules! binop {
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

binop!(Add, add, +);
binop!(Sub, sub, -);
binop!(Mul, mul, *);
binop!(Div, div, /);

impl<const L: usize> Neg for F<L> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|x| -x)
    }
}

macro_rules! compare {
    ($($name:ident $op:tt),*) => {$(
        #[doc = concat!("Lane by lane `a ", stringify!($op), " b`.")]
        #[inline(always)]
        pub fn $name(self, b: impl Into<F<L>>) -> M<L> {
            let b = b.into();
            let mut o = [false; L];
            for i in 0..L {
                o[i] = self.0[i] $op b.0[i];
            }
            M(o)
        }
    )*};
}

impl<const L: usize> From<f64> for F<L> {
    #[inline(always)]
    fn from(x: f64) -> Self {
        Self::splat(x)
    }
}

impl<const L: usize> F<L> {
    /// Every lane `x`.
    #[inline(always)]
    pub const fn splat(x: f64) -> Self {
        Self([x; L])
    }

    /// `f` on every lane.
    #[inline(always)]
    pub fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut o = self.0;
        for v in &mut o {
            *v = f(*v);
        }
        Self(o)
    }

    /// `f` on every pair of lanes.
    #[inline(always)]
    pub fn zip(self, b: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut o = self.0;
        for i in 0..L {
            o[i] = f(self.0[i], b.0[i]);
        }
        Self(o)
    }

    /// Square root (correctly rounded, as the scalar one).
    #[inline(always)]
    pub fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }

    /// Absolute value.
    #[inline(always)]
    pub fn abs(self) -> Self {
        self.map(f64::abs)
    }

    /// Rust's `f64::max`, lane by lane (a NaN operand gives the other).
    #[inline(always)]
    pub fn max(self, b: impl Into<F<L>>) -> Self {
        self.zip(b.into(), f64::max)
    }

    /// Rust's `f64::min`, lane by lane.
    #[inline(always)]
    pub fn min(self, b: impl Into<F<L>>) -> Self {
        self.zip(b.into(), f64::min)
    }

    /// The magnitude of `self` with the sign of `sign`.
    #[inline(always)]
    pub fn copysign(self, sign: Self) -> Self {
        self.zip(sign, f64::copysign)
    }

    compare!(lt <, le <=, gt >, ge >=, eq ==);

    /// Lanes that are finite.
    #[inline(always)]
    pub fn is_finite(self) -> M<L> {
        let mut o = [false; L];
        for i in 0..L {
            o[i] = self.0[i].is_finite();
        }
        M(o)
    }

    /// The bits of every lane.
    #[inline(always)]
    pub fn to_bits(self) -> [u64; L] {
        let mut o = [0u64; L];
        for i in 0..L {
            o[i] = self.0[i].to_bits();
        }
        o
    }

    /// The lanes of `need` replaced by `f` of the lanes of `arg`: the scalar function for the
    /// rare arguments a lane form leaves to it.
    #[inline(always)]
    pub fn patch(self, need: M<L>, arg: Self, f: impl Fn(f64) -> f64) -> Self {
        let mut o = self;
        if need.any() {
            for i in 0..L {
                if need.at(i) {
                    o.0[i] = f(arg.0[i]);
                }
            }
        }
        o
    }
}

impl<const L: usize> M<L> {
    /// Every lane `b`.
    #[inline(always)]
    pub const fn splat(b: bool) -> Self {
        Self([b; L])
    }

    /// Lane `i` is `f(i)`.
    #[inline(always)]
    pub fn from_fn(f: impl Fn(usize) -> bool) -> Self {
        Self(std::array::from_fn(f))
    }

    /// Lane `i` is set.
    #[inline(always)]
    pub fn at(self, i: usize) -> bool {
        self.0[i]
    }

    /// Some lane set.
    #[inline(always)]
    pub fn any(self) -> bool {
        self.0.iter().any(|&b| b)
    }

    /// Every lane set.
    #[inline(always)]
    pub fn all(self) -> bool {
        self.0.iter().all(|&b| b)
    }

    /// `a` where set, `b` elsewhere.
    #[inline(always)]
    pub fn select(self, a: impl Into<F<L>>, b: impl Into<F<L>>) -> F<L> {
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

impl<const L: usize> BitAnd for M<L> {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, b: Self) -> Self {
        let mut o = self.0;
        for i in 0..L {
            o[i] = self.0[i] & b.0[i];
        }
        Self(o)
    }
}

impl<const L: usize> BitOr for M<L> {
    type Output = Self;
    #[inline(always)]
    fn bitor(self, b: Self) -> Self {
        let mut o = self.0;
        for i in 0..L {
            o[i] = self.0[i] | b.0[i];
        }
        Self(o)
    }
}

impl<const L: usize> Not for M<L> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        let mut o = self.0;
        for v in &mut o {
            *v = !*v;
        }
        Self(o)
    }
}
