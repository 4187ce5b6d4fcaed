//! The ObF position fix, eqs. (5)-(10), and the plain least-squares baseline.
//!
//! Row i of (5), with the reference anchor `a₁`: `2 (aᵢ - a₁)ᵀ p = z₁² - zᵢ² - |a₁|² + |aᵢ|²`,
//! i.e. `h = 2 Σ p`. The WLS solution (8) `p̂ = ½ (ΣᵀN⁻¹Σ)⁻¹ ΣᵀN⁻¹ h` with the full weighting
//! matrix (10) `N = diag(σᵢ² zᵢ²)ᵢ≥₂ + σ₁² z₁² 11ᵀ` has covariance (9) `Ξ = (ΣᵀN⁻¹Σ)⁻¹`
//! (processes/README.md's corrections: consistent as written; N is *not* diagonal). The paper has
//! one σρ for all anchors; here each range carries its own variance, which reduces to (10) when
//! they agree.
//!
//! Computation, allocation-free and O(m): N is a diagonal plus a rank-one term, so
//! Sherman–Morrison gives `N⁻¹ = D⁻¹ - c D⁻¹11ᵀD⁻¹` with `c = s / (1 + s Σ 1/dᵢ)`,
//! `s = σ₁² z₁²`, and `ΣᵀN⁻¹Σ`, `ΣᵀN⁻¹h` are sums of 2×2 and 2×1 terms. Coordinates are taken
//! relative to the reference anchor, which removes the large `|aᵢ|²` terms and their
//! cancellation. The result does not depend on which anchor is the reference (a test checks
//! it): differencing against another anchor is an invertible transform of the same data.
//!
//! Degenerate geometry (the anchors of the ranges collinear: Σ of rank 1) makes `ΣᵀN⁻¹Σ`
//! singular: it is detected from its condition and reported as [`FixError::Degenerate`], as
//! is a sum or a solution that is not finite; never returned as NaN.
//!
//! `zᵢ²` in N is floored at `σᵢ²` so that a robot standing on an anchor does not make N
//! singular (the exact variance of `z²` is `4ρ²σ² + 2σ⁴`, never zero).

use nalgebra::{Matrix2, Vector2};

use crate::MAX_ANCHORS;
use crate::ranges::{PlanarRange, PlanarSet};

/// A position fix and its covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionFix {
    /// Estimated position, m.
    pub p: Vector2<f64>,
    /// Its covariance Ξ, eq. (9), m².
    pub xi: Matrix2<f64>,
}

/// Why no fix could be computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FixError {
    /// Fewer than three ranges.
    #[error("{0} ranges: a position fix needs at least 3")]
    TooFew(usize),
    /// ΣᵀN⁻¹Σ is singular to working precision (the anchors of the ranges are collinear: Σ
    /// has rank 1) or a sum or the solution is not finite (a value overflowed).
    #[error(
        "degenerate geometry: the information matrix of the ranges is singular (their anchors \
         are collinear) or not finite"
    )]
    Degenerate,
}

/// Smallest accepted ratio of the information matrix's determinant to its squared trace
/// (≈ λmin/λmax): below it the fix is reported as degenerate.
pub const MIN_INFORMATION_RATIO: f64 = 1e-12;

/// Solve `M p = ½ b` for the fix and its covariance, or report degeneracy.
#[inline]
fn solve(m: Matrix2<f64>, b: Vector2<f64>, origin: Vector2<f64>) -> Result<PositionFix, FixError> {
    let tr = m[(0, 0)] + m[(1, 1)];
    let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
    if !(tr.is_finite() && det.is_finite()) || tr <= 0.0 || det <= MIN_INFORMATION_RATIO * tr * tr {
        return Err(FixError::Degenerate);
    }
    let inv = Matrix2::new(m[(1, 1)], -m[(0, 1)], -m[(1, 0)], m[(0, 0)]) / det;
    let p = origin + 0.5 * (inv * b);
    if !p.iter().all(|c| c.is_finite()) {
        return Err(FixError::Degenerate);
    }
    Ok(PositionFix {
        p,
        xi: 0.5 * (inv + inv.transpose()),
    })
}

/// The WLS fix of eqs. (8)-(10) from ranges (the first is the reference anchor).
pub fn wls_fix(ranges: &[PlanarRange]) -> Result<PositionFix, FixError> {
    if ranges.len() < 3 {
        return Err(FixError::TooFew(ranges.len()));
    }
    let r1 = &ranges[0];
    let z1sq = r1.range * r1.range;
    let s = r1.variance * z1sq.max(r1.variance);
    let (m, b) = accumulate(
        ranges,
        |r| r.range * r.range,
        |r, zsq| r.variance * zsq.max(r.variance),
        s,
        z1sq,
    );
    solve(m, b, r1.anchor)
}

/// Sums of the Sherman–Morrison form: returns `(ΣᵀN⁻¹Σ, ΣᵀN⁻¹h)` in coordinates relative to
/// the first anchor. `zsq` gives `zᵢ²` (measured or predicted), `d` the diagonal term.
#[inline]
fn accumulate(
    ranges: &[PlanarRange],
    zsq: impl Fn(&PlanarRange) -> f64,
    d: impl Fn(&PlanarRange, f64) -> f64,
    s: f64,
    z1sq: f64,
) -> (Matrix2<f64>, Vector2<f64>) {
    let a1 = ranges[0].anchor;
    let mut sw = 0.0;
    let mut swr = Vector2::zeros();
    let mut swh = 0.0;
    let mut swrh = Vector2::zeros();
    let mut swrr = Matrix2::zeros();
    for r in &ranges[1..] {
        let rel = r.anchor - a1;
        let zi = zsq(r);
        let w = 1.0 / d(r, zi);
        let h = z1sq - zi + rel.norm_squared();
        sw += w;
        swr += w * rel;
        swh += w * h;
        swrh += (w * h) * rel;
        swrr += (w * rel) * rel.transpose();
    }
    let c = s / (1.0 + s * sw);
    let m = swrr - (c * swr) * swr.transpose();
    let b = swrh - (c * swh) * swr;
    (m, b)
}

/// Largest normalised residual `|zᵢ - |p - aᵢ|| / σᵢ` of a fix at `p`.
fn worst_residual(ranges: &[PlanarRange], p: Vector2<f64>) -> f64 {
    ranges
        .iter()
        .map(|r| ((r.range - (p - r.anchor).norm()) / r.variance.sqrt()).abs())
        .fold(0.0, f64::max)
}

/// The WLS fix with outlier detection and exclusion: when the largest normalised residual
/// `|zᵢ - |p̂ - aᵢ|| / σᵢ` of the fix exceeds `gate`, every leave-one-out subset (of at least
/// three ranges that still over-determine... i.e. from four ranges up) is fitted and the
/// subset whose own worst residual is smallest is kept; this repeats while it helps and at
/// least four ranges remain. Removing the worst residual of the full fit instead is
/// unreliable with few anchors, because one outlier pulls the fix towards itself and
/// spreads its error over the others. No prior is used, so the ObF stays globally
/// observable. Returns the fix, the ranges kept and how many were dropped.
pub fn gated_wls_fix(
    ranges: &PlanarSet,
    gate: f64,
) -> (Result<PositionFix, FixError>, PlanarSet, u32) {
    let mut kept = *ranges;
    let mut dropped = 0;
    loop {
        let fix = wls_fix(kept.as_slice());
        let score = match &fix {
            Ok(f) => worst_residual(kept.as_slice(), f.p),
            Err(_) => f64::INFINITY,
        };
        if score <= gate || kept.len() < 4 {
            return (fix, kept, dropped);
        }
        let mut best: Option<(usize, f64)> = None;
        for i in 0..kept.len() {
            let mut sub = kept;
            sub.remove(i);
            if let Ok(f) = wls_fix(sub.as_slice()) {
                let sc = worst_residual(sub.as_slice(), f.p);
                if best.is_none_or(|(_, b)| sc < b) {
                    best = Some((i, sc));
                }
            }
        }
        match best {
            Some((i, sc)) if sc < score => {
                kept.remove(i);
                dropped += 1;
            }
            _ => return (fix, kept, dropped),
        }
    }
}

/// Plain (unweighted) least-squares multilateration: `p̂ = ½ (ΣᵀΣ)⁻¹ Σᵀ h`. The baseline of
/// `uwbnav evaluate`; its `xi` is the WLS covariance formula's value with unit weights scaled
/// by the mean range variance, a rough indication only.
pub fn ls_fix(ranges: &[PlanarRange]) -> Result<PositionFix, FixError> {
    if ranges.len() < 3 {
        return Err(FixError::TooFew(ranges.len()));
    }
    let a1 = ranges[0].anchor;
    let z1sq = ranges[0].range * ranges[0].range;
    let mut m = Matrix2::zeros();
    let mut b = Vector2::zeros();
    for r in &ranges[1..] {
        let rel = r.anchor - a1;
        let h = z1sq - r.range * r.range + rel.norm_squared();
        m += rel * rel.transpose();
        b += h * rel;
    }
    let mean_var = ranges.iter().map(|r| r.variance).sum::<f64>() / ranges.len() as f64;
    let mut fix = solve(m, b, a1)?;
    fix.xi *= mean_var;
    Ok(fix)
}

/// Gauss-Newton iterations of [`gn_fix`] at most.
pub const GN_MAX_ITERATIONS: usize = 10;

/// [`gn_fix`] stops when a step is shorter than this, m.
pub const GN_STEP_TOLERANCE: f64 = 1e-6;

/// Unweighted nonlinear least squares, as a user would compute it: the position minimising
/// `Σ (zᵢ - |p - aᵢ|)²`, by Gauss-Newton from the closed form [`ls_fix`] (at most
/// [`GN_MAX_ITERATIONS`] steps, stopping on a step shorter than [`GN_STEP_TOLERANCE`]).
/// Unlike the closed form it does not lean on one reference anchor: a long first range moves
/// the closed form's every row, and only its own residual here. `xi` is `σ̄² (JᵀJ)⁻¹` at the
/// solution, `σ̄²` the mean range variance. A fix that leaves the finite numbers, or a
/// Jacobian that loses rank, is [`FixError::Degenerate`].
pub fn gn_fix(ranges: &[PlanarRange]) -> Result<PositionFix, FixError> {
    let start = ls_fix(ranges)?;
    let mean_var = ranges.iter().map(|r| r.variance).sum::<f64>() / ranges.len() as f64;
    let mut p = start.p;
    let mut jtj = Matrix2::zeros();
    for _ in 0..GN_MAX_ITERATIONS {
        let (m, jtr) = range_normal_equations(ranges, p, |_| 1.0);
        jtj = m;
        let step = solve(jtj, 2.0 * jtr, Vector2::zeros())?.p;
        p += step;
        if !p.iter().all(|c| c.is_finite()) {
            return Err(FixError::Degenerate);
        }
        if step.norm() < GN_STEP_TOLERANCE {
            break;
        }
    }
    let xi = solve(jtj, Vector2::zeros(), Vector2::zeros())?.xi * mean_var;
    Ok(PositionFix { p, xi })
}

/// The Gauss-Newton normal equations of the ranges at `p`: `(JᵀWJ, JᵀW r)` with `J` the unit
/// vectors from the anchors, `r` the range residuals and `W` the weight of each range (a
/// range on its anchor, whose direction is undefined, is left out). Shared by [`gn_fix`]
/// (unweighted) and the residual test's refinement
/// ([`crate::plausibility::fix_residual`], weighted by the inverse variances).
pub fn range_normal_equations(
    ranges: &[PlanarRange],
    p: Vector2<f64>,
    weight: impl Fn(&PlanarRange) -> f64,
) -> (Matrix2<f64>, Vector2<f64>) {
    let mut jtj = Matrix2::zeros();
    let mut jtr = Vector2::zeros();
    for r in ranges {
        let d = p - r.anchor;
        let dist = d.norm();
        if dist < 1e-9 {
            continue; // on the anchor: its direction is undefined
        }
        let (u, w) = (d / dist, weight(r));
        jtj += (w * u) * u.transpose();
        jtr += (w * (r.range - dist)) * u;
    }
    (jtj, jtr)
}

/// Ξ of eq. (9) that a fix taken at position `p` would have: the ranges are the noise-free
/// distances from `p` to each anchor (the `range` field of the input is ignored), the
/// variances those of the input. Used by the planner's step-length choice (eqs. 20-22) and
/// the exact-trace potential.
#[inline]
pub fn covariance_at(p: Vector2<f64>, ranges: &[PlanarRange]) -> Result<Matrix2<f64>, FixError> {
    information_at(p, ranges)
        .and_then(|m| solve(m, Vector2::zeros(), Vector2::zeros()).map(|f| f.xi))
}

/// The information matrix `ΣᵀN⁻¹Σ` at position `p` (noise-free ranges).
#[inline]
pub fn information_at(p: Vector2<f64>, ranges: &[PlanarRange]) -> Result<Matrix2<f64>, FixError> {
    if ranges.len() < 3 {
        return Err(FixError::TooFew(ranges.len()));
    }
    let r1 = &ranges[0];
    let z1sq = (p - r1.anchor).norm_squared();
    let s = r1.variance * z1sq.max(r1.variance);
    let (m, _) = accumulate(
        ranges,
        |r| (p - r.anchor).norm_squared(),
        |r, zsq| r.variance * zsq.max(r.variance),
        s,
        z1sq,
    );
    Ok(m)
}

/// `Σ w`, `Σ w r` and `Σ w r rᵀ` over anchors 2..m (`r` relative to the reference anchor),
/// element by element, as [`FixGeometry`] accumulates them.
#[derive(Debug, Clone, Copy, Default)]
struct Moments {
    sw: f64,
    swr_x: f64,
    swr_y: f64,
    m00: f64,
    m01: f64,
    m10: f64,
    m11: f64,
}

impl Moments {
    #[inline(always)]
    fn add(&mut self, w: f64, rel: Vector2<f64>) {
        self.sw += w;
        let (wx, wy) = (w * rel.x, w * rel.y);
        self.swr_x += wx;
        self.swr_y += wy;
        self.m00 += wx * rel.x;
        self.m10 += wy * rel.x;
        self.m01 += wx * rel.y;
        self.m11 += wy * rel.y;
    }
}

/// Fixed anchors with their range variances, prepared once for repeated Ξ queries at
/// hypothetical positions (the planner's γ search asks for Ξ at four or more positions per
/// step, the optimal reference's cost at every point of a path).
///
/// [`FixGeometry::covariance_at`] is [`covariance_at`] with the anchor geometry relative to
/// the reference anchor taken once instead of per call and the arithmetic written out on
/// scalars: the same operations in the same order, so the same bits (a test checks it on
/// random layouts, positions and variances, degenerate ones included).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixGeometry {
    m: usize,
    a1: Vector2<f64>,
    var1: f64,
    /// Anchors 2..m: position, position relative to the reference anchor, range variance.
    others: [(Vector2<f64>, Vector2<f64>, f64); MAX_ANCHORS - 1],
}

impl FixGeometry {
    /// The geometry of `ranges` (their `range` fields are ignored; at most [`MAX_ANCHORS`]).
    pub fn new(ranges: &[PlanarRange]) -> Self {
        let m = ranges.len().min(MAX_ANCHORS);
        let a1 = ranges.first().map_or(Vector2::zeros(), |r| r.anchor);
        let var1 = ranges.first().map_or(0.0, |r| r.variance);
        let mut others = [(Vector2::zeros(), Vector2::zeros(), 0.0); MAX_ANCHORS - 1];
        for (o, r) in others.iter_mut().zip(ranges.iter().take(m).skip(1)) {
            *o = (r.anchor, r.anchor - a1, r.variance);
        }
        Self {
            m,
            a1,
            var1,
            others,
        }
    }

    /// Number of anchors.
    pub fn len(&self) -> usize {
        self.m
    }

    /// The reference anchor and its range variance.
    pub fn reference(&self) -> (Vector2<f64>, f64) {
        (self.a1, self.var1)
    }

    /// Anchors 2..m: position, position relative to the reference anchor, range variance.
    pub fn others(&self) -> &[(Vector2<f64>, Vector2<f64>, f64)] {
        &self.others[..self.m.saturating_sub(1)]
    }

    /// No anchor.
    pub fn is_empty(&self) -> bool {
        self.m == 0
    }

    /// Ξ of eq. (9) of a fix taken at `p`: equal bit for bit to [`covariance_at`] on the
    /// ranges this geometry was made from.
    #[inline]
    pub fn covariance_at(&self, p: Vector2<f64>) -> Result<Matrix2<f64>, FixError> {
        self.eval::<false>(p, Vector2::zeros(), Vector2::zeros())
            .map(|(xi, _)| xi)
    }

    /// Ξ at `p` (the same bits as [`FixGeometry::covariance_at`]) and the derivative of the
    /// variance in the direction `t`, `d/dγ tᵀ Ξ(p + γ u) t` at `γ = 0`, in closed form: the
    /// planner needs to know whether σθ² still decreases at the longest step, and the
    /// derivative costs a fraction of a second evaluation of Ξ.
    ///
    /// With `M = A - c v vᵀ` (`A = Σ wᵢ rᵢ rᵢᵀ`, `v = Σ wᵢ rᵢ`, `c = s / (1 + s Σ wᵢ)`) and
    /// `wᵢ = 1 / (σᵢ² zᵢ)`, `zᵢ = |p - aᵢ|²`: `ż = 2 ⟨p - aᵢ, u⟩`, `ẇᵢ = -σᵢ² wᵢ² żᵢ`,
    /// `ṡ = σ₁² ż₁`, `ċ = (ṡ - s² Σ ẇᵢ) / (1 + s Σ wᵢ)²`, `Ṁ = Ȧ - ċ v vᵀ - c (v̇ vᵀ + v v̇ᵀ)`,
    /// and `tᵀ Ξ̇ t = -(Ξ t)ᵀ Ṁ (Ξ t)`. Where the variance floor `zᵢ ≤ σᵢ²` holds, that term
    /// is constant.
    #[inline]
    pub fn covariance_and_slope_at(
        &self,
        p: Vector2<f64>,
        u: Vector2<f64>,
        t: Vector2<f64>,
    ) -> Result<(Matrix2<f64>, f64), FixError> {
        self.eval::<true>(p, u, t)
    }

    /// Ξ at `p` and, with `SLOPE`, the slope of `tᵀ Ξ t` along `u` (zero without).
    #[inline]
    fn eval<const SLOPE: bool>(
        &self,
        p: Vector2<f64>,
        u: Vector2<f64>,
        t: Vector2<f64>,
    ) -> Result<(Matrix2<f64>, f64), FixError> {
        if self.m < 3 {
            return Err(FixError::TooFew(self.m));
        }
        let (px, py) = (p.x, p.y);
        let (dx, dy) = (px - self.a1.x, py - self.a1.y);
        let z1sq = dx * dx + dy * dy;
        let s = self.var1 * z1sq.max(self.var1);
        // Σ w, Σ w r and Σ w r rᵀ, and (with SLOPE) their derivatives along u
        let (mut sums, mut slopes) = (Moments::default(), Moments::default());
        for &(a, rel, var) in &self.others[..self.m - 1] {
            let (ex, ey) = (px - a.x, py - a.y);
            let zi = ex * ex + ey * ey;
            let w = 1.0 / (var * zi.max(var));
            sums.add(w, rel);
            if SLOPE && zi > var {
                let dw = -var * w * w * (2.0 * (ex * u.x + ey * u.y));
                slopes.add(dw, rel);
            }
        }
        let Moments {
            sw,
            swr_x,
            swr_y,
            m00,
            m01,
            m10,
            m11,
        } = sums;
        let Moments {
            sw: dsw,
            swr_x: dv_x,
            swr_y: dv_y,
            m00: da00,
            m01: da01,
            m11: da11,
            ..
        } = slopes;
        let c = s / (1.0 + s * sw);
        let (cx, cy) = (c * swr_x, c * swr_y);
        let m00 = m00 - cx * swr_x;
        let m10 = m10 - cy * swr_x;
        let m01 = m01 - cx * swr_y;
        let m11 = m11 - cy * swr_y;
        // solve(): the same checks, then Ξ = ½ (M⁻¹ + M⁻ᵀ)
        let tr = m00 + m11;
        let det = m00 * m11 - m01 * m10;
        if !(tr.is_finite() && det.is_finite())
            || tr <= 0.0
            || det <= MIN_INFORMATION_RATIO * tr * tr
        {
            return Err(FixError::Degenerate);
        }
        let (i00, i01, i10, i11) = (m11 / det, -m01 / det, -m10 / det, m00 / det);
        // solve() rejects a fix whose position (here 0 · M⁻¹) is not finite: exactly when
        // an entry of M⁻¹ is not
        if !(i00.is_finite() && i01.is_finite() && i10.is_finite() && i11.is_finite()) {
            return Err(FixError::Degenerate);
        }
        let off = 0.5 * (i01 + i10);
        let xi = Matrix2::new(0.5 * (i00 + i00), off, off, 0.5 * (i11 + i11));
        if !SLOPE {
            return Ok((xi, 0.0));
        }
        let ds = if z1sq > self.var1 {
            self.var1 * (2.0 * (dx * u.x + dy * u.y))
        } else {
            0.0
        };
        let k = c / s;
        let dc = (ds - s * s * dsw) * k * k;
        let dm00 = da00 - dc * swr_x * swr_x - 2.0 * c * dv_x * swr_x;
        let dm01 = da01 - dc * swr_x * swr_y - c * (dv_x * swr_y + swr_x * dv_y);
        let dm11 = da11 - dc * swr_y * swr_y - 2.0 * c * dv_y * swr_y;
        let w = xi * t;
        Ok((
            xi,
            -(w.x * (dm00 * w.x + dm01 * w.y) + w.y * (dm01 * w.x + dm11 * w.y)),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::chi2_mean_interval;
    use nalgebra::{DMatrix, DVector};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    fn ranges_at(p: Vector2<f64>, anchors: &[(f64, f64)], sigma: f64) -> Vec<PlanarRange> {
        anchors
            .iter()
            .map(|&(x, y)| {
                let a = Vector2::new(x, y);
                PlanarRange::new(a, (p - a).norm(), sigma * sigma)
            })
            .collect()
    }

    /// The textbook form with the full m-1 × m-1 matrix N, as written in the paper.
    fn dense_fix(ranges: &[PlanarRange]) -> (Vector2<f64>, Matrix2<f64>) {
        let m = ranges.len();
        let a1 = ranges[0].anchor;
        let z1 = ranges[0].range;
        let mut sig = DMatrix::zeros(m - 1, 2);
        let mut h = DVector::zeros(m - 1);
        let mut n = DMatrix::zeros(m - 1, m - 1);
        for i in 1..m {
            let a = ranges[i].anchor;
            sig[(i - 1, 0)] = a.x - a1.x;
            sig[(i - 1, 1)] = a.y - a1.y;
            h[i - 1] = z1 * z1 - ranges[i].range.powi(2) - a1.norm_squared() + a.norm_squared();
            for j in 1..m {
                n[(i - 1, j - 1)] = ranges[0].variance * z1 * z1;
            }
            n[(i - 1, i - 1)] += ranges[i].variance * ranges[i].range.powi(2);
        }
        let ninv = n.try_inverse().unwrap();
        let info = sig.transpose() * &ninv * &sig;
        let xi = info.clone().try_inverse().unwrap();
        let p = 0.5 * &xi * sig.transpose() * &ninv * h;
        (
            Vector2::new(p[0], p[1]),
            Matrix2::new(xi[(0, 0)], xi[(0, 1)], xi[(1, 0)], xi[(1, 1)]),
        )
    }

    const SQUARE: [(f64, f64); 4] = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)];

    #[test]
    fn exact_ranges_give_the_exact_position() {
        let p = Vector2::new(3.3, 7.1);
        let fix = wls_fix(&ranges_at(p, &SQUARE, 0.1)).unwrap();
        assert!((fix.p - p).norm() < 1e-12, "{:?}", fix.p);
        let fix = ls_fix(&ranges_at(p, &SQUARE, 0.1)).unwrap();
        assert!((fix.p - p).norm() < 1e-12);
    }

    /// Gauss-Newton reaches the minimum of the squared residuals: its gradient `Jᵀr`
    /// vanishes there, no nearby point has a smaller sum, and exact ranges give the exact
    /// position.
    #[test]
    fn gauss_newton_finds_the_least_squares_minimum() {
        let sum = |p: Vector2<f64>, rs: &[PlanarRange]| {
            rs.iter()
                .map(|r| (r.range - (p - r.anchor).norm()).powi(2))
                .sum::<f64>()
        };
        let p = Vector2::new(3.3, 7.1);
        let exact = gn_fix(&ranges_at(p, &SQUARE, 0.1)).unwrap();
        assert!((exact.p - p).norm() < 1e-12, "{:?}", exact.p);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let noise = Normal::new(0.0, 0.3).unwrap();
        for k in 0..200 {
            let truth = Vector2::new(0.05 * k as f64, 1.0 + 0.04 * k as f64);
            let mut rs = ranges_at(truth, &SQUARE, 0.3);
            for r in &mut rs {
                r.range = (r.range + noise.sample(&mut rng)).max(0.0);
            }
            let f = gn_fix(&rs).unwrap();
            let grad: Vector2<f64> = rs
                .iter()
                .map(|r| {
                    let d = f.p - r.anchor;
                    (r.range - d.norm()) * d / d.norm()
                })
                .sum();
            assert!(grad.norm() < 1e-5, "gradient {grad:?} at {:?}", f.p);
            let best = sum(f.p, &rs);
            for k in 0..8 {
                let a = k as f64 * std::f64::consts::FRAC_PI_4;
                let q = f.p + 1e-3 * Vector2::new(a.cos(), a.sin());
                assert!(sum(q, &rs) >= best, "{q:?} is better than {:?}", f.p);
            }
            assert!(sum(f.p, &rs) <= sum(ls_fix(&rs).unwrap().p, &rs) + 1e-12);
        }
    }

    /// The closed form takes the first range as its reference, so one long range there moves
    /// every row, and the fix depends on which anchor comes first; Gauss-Newton minimises a
    /// sum that has no order (a held-out run of the TU Chemnitz set whose first anchor read
    /// 0.66 m long: closed form 0.545 m, Gauss-Newton 0.267 m).
    #[test]
    fn gauss_newton_does_not_depend_on_the_reference_anchor() {
        let p = Vector2::new(2.0, 3.0);
        let mut rs = ranges_at(p, &SQUARE, 0.1);
        rs[0].range += 0.66;
        let mut rotated = rs.clone();
        rotated.rotate_left(1);
        let closed = (ls_fix(&rs).unwrap().p - ls_fix(&rotated).unwrap().p).norm();
        let gn = (gn_fix(&rs).unwrap().p - gn_fix(&rotated).unwrap().p).norm();
        assert!(closed > 0.01, "the closed form moved {closed} m");
        assert!(gn < 10.0 * GN_STEP_TOLERANCE, "Gauss-Newton moved {gn} m");
        // a collinear layout is degenerate for both
        let line = [(0.0, 0.0), (5.0, 0.0), (10.0, 0.0)];
        let rs = ranges_at(Vector2::new(3.0, 4.0), &line, 0.1);
        assert_eq!(gn_fix(&rs), Err(FixError::Degenerate));
    }

    #[test]
    fn sherman_morrison_equals_the_dense_form_of_eq_8_to_10() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let noise = Normal::new(0.0, 0.1).unwrap();
        for k in 0..50 {
            let anchors: Vec<(f64, f64)> = (0..3 + k % 10)
                .map(|i| {
                    let t = i as f64 * 2.1 + k as f64;
                    (20.0 * t.cos() + 3.0, 15.0 * t.sin() - 4.0)
                })
                .collect();
            let p = Vector2::new(1.0 + k as f64 * 0.1, -2.0);
            let mut rs = ranges_at(p, &anchors, 0.1);
            for r in rs.iter_mut() {
                r.range += noise.sample(&mut rng);
                r.variance *= 1.0 + 0.1 * (k % 3) as f64;
            }
            let fix = wls_fix(&rs).unwrap();
            let (pd, xid) = dense_fix(&rs);
            assert!(
                (fix.p - pd).norm() < 1e-8 * (1.0 + pd.norm()),
                "{k}: {:?} {:?}",
                fix.p,
                pd
            );
            assert!((fix.xi - xid).norm() < 1e-9 * xid.norm(), "{k}");
        }
    }

    #[test]
    fn the_reference_anchor_does_not_matter() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let noise = Normal::new(0.0, 0.2).unwrap();
        let p = Vector2::new(4.0, 6.0);
        let mut rs = ranges_at(
            p,
            &[
                (0.0, 0.0),
                (10.0, 1.0),
                (9.0, 11.0),
                (-1.0, 9.0),
                (5.0, -3.0),
            ],
            0.2,
        );
        for r in rs.iter_mut() {
            r.range += noise.sample(&mut rng);
        }
        let base = wls_fix(&rs).unwrap();
        for k in 1..rs.len() {
            let mut rot = rs.clone();
            rot.rotate_left(k);
            let f = wls_fix(&rot).unwrap();
            assert!((f.p - base.p).norm() < 1e-10, "reference {k}");
            assert!((f.xi - base.xi).norm() < 1e-12, "reference {k}");
        }
    }

    #[test]
    fn collinear_anchors_are_degenerate_not_nan() {
        let rs = ranges_at(
            Vector2::new(1.0, 5.0),
            &[(0.0, 0.0), (5.0, 0.0), (10.0, 0.0)],
            0.1,
        );
        assert_eq!(wls_fix(&rs), Err(FixError::Degenerate));
        assert_eq!(ls_fix(&rs), Err(FixError::Degenerate));
        let rs = ranges_at(
            Vector2::new(1.0, 5.0),
            &[(0.0, 0.0), (5.0, 1e-9), (10.0, 0.0)],
            0.1,
        );
        assert_eq!(wls_fix(&rs), Err(FixError::Degenerate));
    }

    #[test]
    fn gating_drops_an_nlos_outlier_and_keeps_clean_sweeps() {
        let p = Vector2::new(3.0, 4.0);
        let five = [
            (0.0, 0.0),
            (10.0, 0.0),
            (10.0, 10.0),
            (0.0, 10.0),
            (5.0, -2.0),
        ];
        let mut set = PlanarSet::new();
        for r in ranges_at(p, &five, 0.05) {
            set.push(r);
        }
        let (fix, kept, dropped) = gated_wls_fix(&set, 3.0);
        assert_eq!((dropped, kept.len()), (0, 5));
        assert!((fix.unwrap().p - p).norm() < 1e-9);
        let mut bad = set;
        bad.remove(2);
        bad.push(PlanarRange::new(
            Vector2::new(10.0, 10.0),
            (p - Vector2::new(10.0, 10.0)).norm() + 1.5,
            0.0025,
        ));
        let (fix, kept, dropped) = gated_wls_fix(&bad, 3.0);
        assert_eq!((dropped, kept.len()), (1, 4));
        assert!((fix.unwrap().p - p).norm() < 1e-9, "the outlier is gone");
        let (fix, _, _) = gated_wls_fix(&bad, 1e9);
        assert!(
            (fix.unwrap().p - p).norm() > 0.1,
            "without gating the outlier pulls the fix"
        );
    }

    #[test]
    fn too_few_ranges() {
        let rs = ranges_at(Vector2::new(1.0, 5.0), &[(0.0, 0.0), (5.0, 0.0)], 0.1);
        assert_eq!(wls_fix(&rs), Err(FixError::TooFew(2)));
    }

    #[test]
    fn robot_on_an_anchor_is_finite() {
        let rs = ranges_at(Vector2::new(10.0, 0.0), &SQUARE, 0.1);
        let fix = wls_fix(&rs).unwrap();
        assert!(fix.p.iter().all(|c| c.is_finite()) && fix.xi.iter().all(|c| c.is_finite()));
        assert!((fix.p - Vector2::new(10.0, 0.0)).norm() < 1e-9);
    }

    #[test]
    fn prepared_geometry_gives_covariance_at_bit_for_bit() {
        use rand::RngExt;
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let bits = |r: &Result<Matrix2<f64>, FixError>| r.map(|m| m.map(f64::to_bits));
        let mut degenerate = 0;
        for k in 0..20_000 {
            let m = rng.random_range(0..=MAX_ANCHORS);
            let collinear = k % 10 == 0;
            let rs: Vec<PlanarRange> = (0..m)
                .map(|i| {
                    let x = rng.random_range(-20.0..20.0);
                    let y = if collinear {
                        0.5 * x
                    } else {
                        rng.random_range(-20.0..20.0)
                    };
                    let var = if k % 7 == 0 {
                        0.09
                    } else {
                        rng.random_range(1e-4..2.0)
                    };
                    PlanarRange::new(Vector2::new(x, y), i as f64, var)
                })
                .collect();
            let g = FixGeometry::new(&rs);
            assert_eq!(g.len(), m);
            for _ in 0..10 {
                let p = match rng.random_range(0..4) {
                    // on an anchor, near one, on the anchors' line, anywhere
                    0 if m > 0 => rs[rng.random_range(0..m)].anchor,
                    1 if m > 0 => {
                        rs[0].anchor + Vector2::new(1e-9, -1e-9) * rng.random_range(-1.0..1.0)
                    }
                    2 => {
                        let x = rng.random_range(-30.0..30.0);
                        Vector2::new(x, 0.5 * x)
                    }
                    _ => Vector2::new(rng.random_range(-30.0..30.0), rng.random_range(-30.0..30.0)),
                };
                let want = covariance_at(p, &rs);
                let got = g.covariance_at(p);
                degenerate += usize::from(want == Err(FixError::Degenerate));
                assert_eq!(bits(&got), bits(&want), "k {k} p {p:?}");
            }
        }
        assert!(degenerate > 1000, "degenerate cases covered: {degenerate}");
    }

    #[test]
    fn the_slope_of_xi_is_its_finite_difference() {
        use rand::RngExt;
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let (mut checked, mut steep) = (0, 0);
        for _ in 0..2000 {
            let m = rng.random_range(3..=6);
            let rs: Vec<PlanarRange> = (0..m)
                .map(|i| {
                    let a =
                        Vector2::new(rng.random_range(-10.0..10.0), rng.random_range(-10.0..10.0));
                    PlanarRange::new(a, i as f64, rng.random_range(1e-3..0.5))
                })
                .collect();
            let g = FixGeometry::new(&rs);
            let p = Vector2::new(rng.random_range(-12.0..12.0), rng.random_range(-12.0..12.0));
            let a: f64 = rng.random_range(-4.0..4.0);
            let u = Vector2::new(a.cos(), a.sin());
            let b: f64 = rng.random_range(-4.0..4.0);
            let t = Vector2::new(b.cos(), b.sin()) * rng.random_range(0.1..3.0);
            // the five-point stencil with h = 1e-4: truncation error ~h⁴, rounding ~ε/h
            let h = 1e-4;
            let (Ok((xi, slope)), Ok(p2), Ok(p1), Ok(m1), Ok(m2)) = (
                g.covariance_and_slope_at(p, u, t),
                g.covariance_at(p + 2.0 * h * u),
                g.covariance_at(p + h * u),
                g.covariance_at(p - h * u),
                g.covariance_at(p - 2.0 * h * u),
            ) else {
                continue;
            };
            // the variance floor makes Ξ kink where an anchor is within σ of p
            if rs
                .iter()
                .any(|r| ((p - r.anchor).norm_squared() - r.variance).abs() < 1e-2)
            {
                continue;
            }
            assert_eq!(xi, g.covariance_at(p).unwrap(), "the same Ξ, bit for bit");
            let var = |xi: Matrix2<f64>| (t.transpose() * xi * t)[0];
            let fd = (var(m2) - 8.0 * var(m1) + 8.0 * var(p1) - var(p2)) / (12.0 * h);
            // the finite difference's own rounding error is about cond(Ξ) ε var / h
            let tolerance = 1e-5 * fd.abs() + 1e-8 * var(xi);
            // (a near-collinear view has an ill-conditioned Ξ, computed with cancellation,
            // where the finite difference itself is off)
            if xi.trace().powi(2) / xi.determinant() > 100.0 {
                continue;
            }
            assert!(
                (slope - fd).abs() < tolerance,
                "slope {slope} vs finite difference {fd}"
            );
            steep += usize::from(fd.abs() > 1e-3 * var(xi));
            checked += 1;
        }
        assert!(checked > 1000 && steep > checked / 2, "{checked}, {steep}");
    }

    #[test]
    fn covariance_at_matches_the_fix_with_exact_ranges() {
        let p = Vector2::new(2.0, 8.0);
        let rs = ranges_at(p, &SQUARE, 0.05);
        let xi = covariance_at(p, &rs).unwrap();
        assert!((xi - wls_fix(&rs).unwrap().xi).norm() < 1e-15);
    }

    /// Monte Carlo consistency of Ξ: for each layout of 3, 4 and 8 anchors, 2000 seeded trials
    /// spread over several positions; the mean NEES lies in the two-sided 95 % interval of
    /// χ²(2n)/n, and the mean squared error is within 10 % of the mean predicted trace.
    /// (With 40 000 trials per case the mean NEES is 1.975-2.015: consistent to ~1 %.)
    #[test]
    fn monte_carlo_consistency_of_xi() {
        let layouts = crate::testutil::LAYOUTS;
        let positions = [
            Vector2::new(2.0, 3.0),
            Vector2::new(5.0, 5.0),
            Vector2::new(8.5, 1.5),
        ];
        let n = 2000;
        let (lo, hi) = chi2_mean_interval(2, n);
        let mut rng = ChaCha8Rng::seed_from_u64(20261213);
        let sigma = 0.1;
        let noise = Normal::new(0.0, sigma).unwrap();
        for (li, layout) in layouts.iter().enumerate() {
            let (mut nees, mut pred_tr, mut mse) = (0.0, 0.0, 0.0);
            for t in 0..n {
                let p = positions[t % positions.len()];
                let mut rs = ranges_at(p, layout, sigma);
                for r in rs.iter_mut() {
                    r.range += noise.sample(&mut rng);
                }
                let fix = wls_fix(&rs).unwrap();
                let e = fix.p - p;
                nees += (e.transpose() * fix.xi.try_inverse().unwrap() * e)[0];
                pred_tr += fix.xi.trace();
                mse += e.norm_squared();
            }
            let mean_nees = nees / n as f64;
            let ratio = mse / pred_tr;
            assert!(
                mean_nees > lo && mean_nees < hi,
                "layout {li}: mean NEES {mean_nees:.3} outside [{lo:.3}, {hi:.3}]"
            );
            assert!(
                (ratio - 1.0).abs() < 0.10,
                "layout {li}: MSE / predicted trace = {ratio:.3}"
            );
        }
    }
}
