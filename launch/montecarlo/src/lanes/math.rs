//! The unicycle crate's angle functions in lane form: [`unicycle::sinc`], [`unicycle::atan2`],
//! [`unicycle::sin_cos`] and [`unicycle::wrap_angle`], operation for operation, so that every
//! lane gives the scalar function's bits (the tests below compare them on millions of
//! arguments). The scalar functions are plain IEEE arithmetic without fused multiply-add on
//! the arguments a closed loop meets; for the rest (a library call: large or special
//! arguments) the lane is patched with the scalar function itself.

use std::f64::consts::{FRAC_2_PI, FRAC_PI_2, FRAC_PI_4, PI};

use unicycle::{
    ATAN_POLY, COS_POLY, HALF_PI_PARTS, ROUND_SHIFTER, SIN_COS_REDUCED_BELOW, SIN_POLY,
    SINC_SERIES, SINC_SERIES_BELOW, TAN_PI_8,
};

use super::simd::{Lanes, Mask, ScalarOps};

/// [`unicycle::sinc`].
#[inline(always)]
pub fn sinc<V: Lanes>(x: V) -> V
where
    f64: ScalarOps<V>,
{
    let s = SINC_SERIES;
    let z = x * x;
    let z2 = z * z;
    let z4 = z2 * z2;
    let lo = (s[0] + s[1] * z) + z2 * (s[2] + s[3] * z);
    let hi = (s[4] + s[5] * z) + z2 * s[6];
    let series = 1.0 + z * (lo + z4 * hi);
    series.patch(!x.abs().lt(SINC_SERIES_BELOW), x, unicycle::sinc)
}

/// [`unicycle::wrap_angle`].
#[inline(always)]
pub fn wrap_angle<V: Lanes>(a: V) -> V
where
    f64: ScalarOps<V>,
{
    const TAU: f64 = 2.0 * PI;
    // `|a| < 2π`: the remainder is `a` itself; elsewhere (and NaN) the scalar function
    let far = !a.abs().lt(TAU);
    let neg = a.lt(0.0);
    let w = neg.select(a + TAU, a);
    let w = w.gt(PI).select(w - TAU, w);
    w.patch(far, a, unicycle::wrap_angle)
}

/// [`unicycle::atan2`].
#[inline(always)]
pub fn atan2<V: Lanes>(y: V, x: V) -> V
where
    f64: ScalarOps<V>,
{
    let p = ATAN_POLY;
    let (ax, ay) = (x.abs(), y.abs());
    let swap = ay.gt(ax);
    let mn = swap.select(ax, ay);
    let mx = swap.select(ay, ax);
    // the scalar function's library cases: `mx` zero, subnormal, infinite or NaN, or `mn`
    // NaN
    let ok = mx.ge(f64::MIN_POSITIVE) & mx.lt(f64::INFINITY) & mn.le(mx);
    let t1 = mn / mx;
    let t2 = (mn - mx) / (mn + mx);
    let reduced = t1.gt(TAN_PI_8);
    let t = reduced.select(t2, t1);
    let s = t * t;
    let s2 = s * s;
    let s4 = s2 * s2;
    let s8 = s4 * s4;
    let q0 = p[0] + p[1] * s;
    let q1 = p[2] + p[3] * s;
    let q2 = p[4] + p[5] * s;
    let q3 = p[6] + p[7] * s;
    let q4 = p[8] + p[9] * s;
    let r0 = q0 + q1 * s2;
    let r1 = q2 + q3 * s2;
    let r2 = q4 + p[10] * s2;
    let poly = (r0 + r1 * s4) + r2 * s8;
    let a = t + (t * s) * poly;
    let off: V = reduced.select(FRAC_PI_4, 0.0);
    let off = swap.select(FRAC_PI_2 - off, off);
    let sign = swap.select(-1.0, 1.0);
    let left = x.lt(0.0);
    let off = left.select(PI - off, off);
    let sign = left.select(-sign, sign);
    let r = (off + sign * a).copysign(y);
    if (!ok).any() {
        let mut o = r;
        for i in 0..V::L {
            if !ok.at(i) {
                o.set(i, unicycle::atan2(y.get(i), x.get(i)));
            }
        }
        return o;
    }
    r
}

/// [`unicycle::sin_cos`]: `(sin a, cos a)`.
#[inline(always)]
pub fn sin_cos<V: Lanes>(a: V) -> (V, V)
where
    f64: ScalarOps<V>,
{
    let [p1, p2, p3] = HALF_PI_PARTS;
    let (sp, cp) = (SIN_POLY, COS_POLY);
    let far = !a.abs().lt(SIN_COS_REDUCED_BELOW);
    let shifted = a * FRAC_2_PI + ROUND_SHIFTER;
    let k = shifted - ROUND_SHIFTER;
    let r = ((a - k * p1) - k * p2) - k * p3;
    let z = r * r;
    let z2 = z * z;
    let z4 = z2 * z2;
    let ps = ((sp[0] + sp[1] * z) + z2 * (sp[2] + sp[3] * z)) + z4 * (sp[4] + sp[5] * z);
    let pc = ((cp[0] + cp[1] * z) + z2 * (cp[2] + cp[3] * z)) + z4 * (cp[4] + cp[5] * z);
    let sin = r + (r * z) * ps;
    let cos = (1.0 - 0.5 * z) + z2 * pc;
    // k mod 4: the low bits of the shifted sum's mantissa (the scalar function's
    // `(k as i64) & 3`, for |k| < 2²⁰)
    let (odd, neg_s) = shifted.low_bits();
    // (q + 1) & 2 for q = k mod 4: q = 1 or 2
    let neg_c = (odd & !neg_s) | (!odd & neg_s);
    let s = odd.select(cos, sin);
    let c = odd.select(sin, cos);
    let mut s = neg_s.select(-s, s);
    let mut c = neg_c.select(-c, c);
    if far.any() {
        for i in 0..V::L {
            if far.at(i) {
                let (si, ci) = unicycle::sin_cos(a.get(i));
                s.set(i, si);
                c.set(i, ci);
            }
        }
    }
    (s, c)
}

#[cfg(test)]
mod tests {
    use super::super::simd::F;
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Arguments of every magnitude and sign, with the special values mixed in.
    fn args(seed: u64, n: usize) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let special = [
            0.0,
            -0.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MIN_POSITIVE,
            1e-310,
            PI,
            -PI,
            2.0 * PI,
            -2.0 * PI,
            0.5,
            -0.5,
            TAN_PI_8,
            SIN_COS_REDUCED_BELOW,
        ];
        (0..n)
            .map(|i| {
                if i % 17 == 0 {
                    special[(i / 17) % special.len()]
                } else {
                    let m: f64 = rng.random_range(-1.0..1.0);
                    m * 10f64.powi(rng.random_range(-8..8))
                }
            })
            .collect()
    }

    /// Every lane of `V`'s forms against the scalar functions on `xs` and `ys`.
    fn check<V: Lanes>(xs: &[f64], ys: &[f64])
    where
        f64: ScalarOps<V>,
    {
        for i in (0..xs.len() - V::L).step_by(V::L) {
            let x = V::from_fn(|l| xs[i + l]);
            let y = V::from_fn(|l| ys[i + l]);
            let (at, sc, si, wr) = (atan2(y, x), sin_cos(x), sinc(x), wrap_angle(x));
            for l in 0..V::L {
                let (xl, yl) = (xs[i + l], ys[i + l]);
                let want = unicycle::atan2(yl, xl);
                assert_eq!(at.get(l).to_bits(), want.to_bits(), "atan2({yl:e}, {xl:e})");
                let (s, c) = unicycle::sin_cos(xl);
                assert_eq!(sc.0.get(l).to_bits(), s.to_bits(), "sin({xl:e})");
                assert_eq!(sc.1.get(l).to_bits(), c.to_bits(), "cos({xl:e})");
                let want = unicycle::sinc(xl);
                assert_eq!(si.get(l).to_bits(), want.to_bits(), "sinc({xl:e})");
                let want = unicycle::wrap_angle(xl);
                assert_eq!(wr.get(l).to_bits(), want.to_bits(), "wrap({xl:e})");
            }
        }
    }

    #[test]
    fn every_lane_is_the_scalar_function_bit_for_bit() {
        let xs = args(1, 400_000);
        let ys = args(2, 400_000);
        check::<F<2>>(&xs, &ys);
        check::<F<4>>(&xs, &ys);
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            check::<super::super::simd::Avx4>(&xs, &ys);
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx512f") {
            check::<super::super::simd::Avx8>(&xs, &ys);
        }
    }
}
