//! The closed loop of [`robot_sim::ClosedLoop`] for `L` runs of one condition at once, one
//! run per lane, with the statistics of [`crate::engine::simulate_with`]: the same operations
//! in the same order on each lane, so each run's [`RunResult`] is the scalar loop's, bit for
//! bit.
//!
//! Every lane steps through the same epochs (a run draws `m + 2` normals per period whatever
//! it does, so all lanes read the same position of their tapes). A lane whose run has ended
//! is masked off; the batch ends when every lane has. Each step computes, in lanes, the path
//! a run takes almost always:
//! - ranges from the truth; the ObF's WLS fix (eqs. 8-10), chord heading (eqs. 11, 19),
//!   fused or not, and Γ (13); the first fix (heading unknown) and a chord too short are
//!   selects;
//! - the planner: holding, the goal, the step limit, probing, the TM (or no) potential with α
//!   from a table over the step index, the γ shortcut at the longest step (the upper bound
//!   decided from the slope and the floor or Ξ at the two interior points), the inversion;
//! - the statistics of the step, and the unicycle step of the truth.
//!
//! The rest runs on the scalar code for that lane only, from the lane's state:
//! - the estimator when a range is rejected or the fix is degenerate or not finite
//!   ([`obf_estimator::Obf::resume`]: dead reckoning and its flags are the scalar filter's);
//! - the planner when the γ shortcut does not decide (the golden-section search,
//!   [`apf_planner::Planner::at_step`]);
//! - an angle function on an argument its lane form leaves to the C library
//!   ([`super::math`]).
//!
//! The planner's guard (`[fence] enabled`, on by default) is tested, not run: a lane whose
//! run could hold is handed to the scalar loop whole ([`crate::run::simulate_with`] on its
//! tape), which holds it as the pipeline does. Could hold means, at some epoch: its
//! estimate is neither inside the fence's hull nor clearly within the margin of it (the
//! fence hold), or the χ² window of its residuals comes within 0.1 % of the test's
//! threshold (the implausible hold), or its estimator left the lanes' path. Each epoch's
//! residual is first bounded from above by the sum at the fix itself
//! ([`obf_estimator::plausibility::fix_residual`] is never above it); a lane whose window
//! reaches the threshold on these bounds takes the residuals `fix_residual` computes, for
//! the epochs in its window (the lanes keep their inputs) and every later one. The bound is
//! tight where the geometry is good and loose outside the anchors' hull, where the
//! linearised fix lies off the least-squares position. Runs whose estimates stay well inside
//! and consistent, nearly all of a campaign's, never reach the guard's code.
//!
//! [`LaneLoop::new`] says which conditions qualify (ObF, simultaneous ranging, no outliers
//! nor gating nor range outage, the TM potential or none, a constant or eq. (27) α, a fence
//! that is the hull grown by a margin or none, a plausibility window of at most
//! [`FIX_RING`] epochs); the others run the scalar loop.

use apf_planner::gamma::INV_PHI;
use apf_planner::{PlanStatus, Planner, PlannerParams};
use nalgebra::Vector2;
use obf_estimator::estimate::UNKNOWN_HEADING_VAR;
use obf_estimator::obf::MIN_CHORD_SQ;
use obf_estimator::plausibility::{MAX_WINDOW, fix_residual};
use obf_estimator::ranges::PlanarRange;
use obf_estimator::wls::MIN_INFORMATION_RATIO;
use obf_estimator::{Estimate, EstimateFlags, Estimator, Obf, Odometry, Range, RangeSet};
use robot_sim::{ClosedLoop, Noise};
use unicycle::{PHI_FORWARD_MAX, Twist};
use uwbnav_types::geometry::Fence;
use uwbnav_types::{
    AlphaSchedule, EstimatorKind, HeadingMode, MAX_ANCHORS, Potential, RangingMode, TmRangeVariance,
};

use super::math::{atan2, sin_cos, sinc, wrap_angle};
use super::simd::{Lanes, Mask, ScalarOps};
use crate::run::{RunResult, simulate_with};

/// One anchor as the sensors and the estimator see it.
#[derive(Debug, Clone, Copy, Default)]
struct Anchor {
    x: f64,
    y: f64,
    bias: f64,
    /// `(z - tag height)²` of the simulated sensor.
    dz_sq: f64,
    /// `z - tag height` of the estimator's projection onto the tag plane, and its square.
    est_dz: f64,
    est_dz_sq: f64,
    /// Position relative to the first anchor, and its squared norm (the WLS fix's `h`).
    rel_x: f64,
    rel_y: f64,
    rel_sq: f64,
}

/// Anchors 2..m of the planner's [`obf_estimator::wls::FixGeometry`].
#[derive(Debug, Clone, Copy, Default)]
struct GeoAnchor {
    x: f64,
    y: f64,
    rel_x: f64,
    rel_y: f64,
    var: f64,
}

/// The longest plausibility window (`fence.window`) the lanes test: they keep the inputs of
/// that many epoch residuals (longer windows run the scalar loop).
const FIX_RING: usize = 16;

/// One edge of the fence's hull: its start `a`, `b - a` and `1 / |b - a|²`.
type Edge = ((f64, f64), (f64, f64), f64);

/// What the lanes test of the planner's guard (see the module documentation).
#[derive(Debug, Clone)]
struct LaneGuard {
    /// The fence's hull (counter-clockwise): per edge its start `a`, `b - a` and
    /// `1 / |b - a|²`; empty without a fence.
    edges: Vec<Edge>,
    /// A point outside the hull is clearly inside the fence below this squared distance
    /// from it, m² (the margin, less a micrometre).
    safe_sq: f64,
    /// Epochs the χ² window sums.
    window: usize,
    /// `thresholds[n]`: 0.999 × the test's threshold for a window of `n` fixes of `m`
    /// ranges (`n (m - 2)` degrees of freedom).
    thresholds: Vec<f64>,
}

impl LaneGuard {
    /// The lanes' test of `cl`'s guard; `Some(None)` when it holds nothing, `None` when the
    /// lanes cannot test its fence (a polygon, a degenerate hull).
    fn new(cl: &ClosedLoop, m: usize) -> Option<Option<Self>> {
        let guard = cl.guard();
        if !guard.enabled() {
            return Some(None);
        }
        let (edges, safe_sq) = match guard.fence() {
            Fence::Off => (Vec::new(), f64::INFINITY),
            Fence::Hull { hull, margin } if hull.len() >= 3 && margin.is_finite() => {
                let n = hull.len();
                let edges = (0..n)
                    .map(|i| {
                        let (a, b) = (hull[i], hull[(i + 1) % n]);
                        let e = (b[0] - a[0], b[1] - a[1]);
                        ((a[0], a[1]), e, 1.0 / (e.0 * e.0 + e.1 * e.1))
                    })
                    .collect();
                let safe = (margin - 1e-6).max(0.0);
                (edges, safe * safe)
            }
            _ => return None,
        };
        let test = cl.plausibility();
        if test.window() > FIX_RING {
            return None;
        }
        let dof = m.saturating_sub(2) as u32;
        let thresholds = (0..=test.window())
            .map(|n| 0.999 * test.threshold(n as u32 * dof))
            .collect();
        Some(Some(Self {
            edges,
            safe_sq,
            window: test.window(),
            thresholds,
        }))
    }
}

/// A run's tape as its noise: a lane loop's run draws only normals, at most
/// [`LaneLoop::normals`] of them, all on its tape.
struct Tape<'a> {
    normals: &'a [f64],
    next: usize,
}

impl Noise for Tape<'_> {
    fn normal(&mut self) -> f64 {
        let n = self.normals[self.next];
        self.next += 1;
        n
    }
    fn uniform(&mut self) -> f64 {
        unreachable!("a lane loop's condition draws no uniform (LaneLoop::new)")
    }
}

/// A condition prepared for the batched loop.
#[derive(Debug, Clone)]
pub struct LaneLoop {
    /// The scalar loop, for the lanes' rare steps.
    cl: ClosedLoop,
    /// The guard's test; `None` when it holds nothing.
    guard: Option<LaneGuard>,
    m: usize,
    anchors: [Anchor; MAX_ANCHORS],
    range_std: f64,
    var: f64,
    inv_var: f64,
    v_std: f64,
    omega_std: f64,
    start: (f64, f64, f64),
    max_steps: u32,
    ts: f64,
    // the estimator
    max_range: f64,
    fused: bool,
    odometry: bool,
    est_omega_std: f64,
    heading_known_var: f64,
    // the planner
    stop_at_goal: bool,
    goal: (f64, f64),
    goal_sq_bound: f64,
    hold_var_bound: f64,
    planner_max_steps: u32,
    /// `None`: no uncertainty potential; `Some(None)`: TM; `Some(Some(σρ²))`: TM with σρ²
    /// kept.
    tm: Option<Option<f64>>,
    positions: [(f64, f64); MAX_ANCHORS],
    /// α at planner step k, for k up to the planner's step limit.
    alpha: Vec<f64>,
    gamma_hi: f64,
    gamma_c: f64,
    gamma_d: f64,
    probe_v: f64,
    v_max: f64,
    /// `ω_max Ts / 2`, the largest half-turn.
    phi_omega: f64,
    /// `1.25 σω²` of the chord heading's variance (19), and `2 (m - 1)` of TM's gradient.
    chord_var_coef: f64,
    two_w1: f64,
    geo_a1: (f64, f64),
    geo_var1: f64,
    geo: [GeoAnchor; MAX_ANCHORS],
}

impl LaneLoop {
    /// The batched form of `cl`, or `None` when the condition needs something the lane form
    /// does not have (the scalar loop then runs it).
    pub fn new(cl: &ClosedLoop) -> Option<Self> {
        let sensors = cl.sensors();
        let ep = cl.estimator_params();
        let pp: &PlannerParams = cl.planner_params();
        let m = sensors.anchors().len();
        let var = cl.range_variance();
        let heading = if ep.odometry {
            ep.heading
        } else {
            HeadingMode::Chord
        };
        let qualifies = cl.estimator_kind() == EstimatorKind::Obf
            && cl.ranging() == RangingMode::Simultaneous
            && cl.draws_only_normals()
            && cl.range_outage().is_none()
            && ep.gate_sigma.is_none()
            && super::ANCHOR_COUNTS.contains(&m)
            && var > 0.0
            && var.is_finite()
            && matches!(pp.potential, Potential::Tm | Potential::None)
            && matches!(
                pp.alpha,
                AlphaSchedule::Constant { .. } | AlphaSchedule::Exponential { .. }
            )
            && pp.gamma_max() > pp.gamma_min + pp.gamma_tol
            && pp.geometry().len() == m
            && ep.tag_height.is_finite()
            && sensors
                .anchors()
                .iter()
                .all(|a| a.position.iter().all(|c| c.is_finite()));
        if !qualifies {
            return None;
        }
        let guard = LaneGuard::new(cl, m)?;
        let a0 = sensors.anchors()[0].position;
        let mut anchors = [Anchor::default(); MAX_ANCHORS];
        for (o, a) in anchors.iter_mut().zip(sensors.anchors()) {
            let p = a.position;
            let dz = p.z - sensors.tag_height;
            let est_dz = p.z - ep.tag_height;
            let (rel_x, rel_y) = (p.x - a0.x, p.y - a0.y);
            *o = Anchor {
                x: p.x,
                y: p.y,
                bias: a.bias,
                dz_sq: dz * dz,
                est_dz,
                est_dz_sq: est_dz * est_dz,
                rel_x,
                rel_y,
                rel_sq: rel_x * rel_x + rel_y * rel_y,
            };
        }
        let mut positions = [(0.0, 0.0); MAX_ANCHORS];
        for (o, p) in positions.iter_mut().zip(pp.anchor_positions()) {
            *o = (p.x, p.y);
        }
        let (a1, var1) = pp.geometry().reference();
        let mut geo = [GeoAnchor::default(); MAX_ANCHORS];
        for (o, &(a, rel, v)) in geo.iter_mut().zip(pp.geometry().others()) {
            *o = GeoAnchor {
                x: a.x,
                y: a.y,
                rel_x: rel.x,
                rel_y: rel.y,
                var: v,
            };
        }
        let cov = nalgebra::Matrix3::zeros();
        let alpha = (0..=pp.max_steps)
            .map(|k| apf_planner::alpha::alpha(&pp.alpha, k, &cov))
            .collect();
        let (lo, hi) = (pp.gamma_min, pp.gamma_max());
        let start = cl.start();
        Some(Self {
            cl: cl.clone(),
            guard,
            m,
            anchors,
            range_std: sensors.range_std,
            var,
            inv_var: 1.0 / var,
            v_std: sensors.v_std,
            omega_std: sensors.omega_std,
            start: (start.x, start.y, start.theta),
            max_steps: cl.max_steps(),
            ts: cl.ts(),
            max_range: ep.max_range,
            fused: heading == HeadingMode::Fused,
            odometry: ep.odometry,
            est_omega_std: ep.omega_std,
            heading_known_var: ep.heading_known_std.powi(2),
            stop_at_goal: pp.stop_at_goal,
            goal: (pp.goal.x, pp.goal.y),
            goal_sq_bound: pp.goal_sq_bound(),
            hold_var_bound: pp.hold_var_bound(),
            planner_max_steps: pp.max_steps,
            tm: match pp.potential {
                Potential::Tm => Some(match pp.tm_range_variance {
                    TmRangeVariance::Dropped => None,
                    TmRangeVariance::Kept => Some(var1),
                }),
                _ => None,
            },
            positions,
            alpha,
            gamma_hi: hi,
            gamma_c: hi - INV_PHI * (hi - lo),
            gamma_d: lo + INV_PHI * (hi - lo),
            probe_v: pp.gamma_max() / pp.ts,
            v_max: pp.limits.v_max,
            phi_omega: 0.5 * pp.limits.omega_max * pp.ts,
            chord_var_coef: 1.25 * ep.omega_std * ep.omega_std,
            two_w1: 2.0 * (m - 1) as f64,
            geo_a1: (a1.x, a1.y),
            geo_var1: var1,
            geo,
        })
    }

    /// Number of anchors.
    pub fn anchor_count(&self) -> usize {
        self.m
    }

    /// The normals one run reads from its tape at most (its tape must hold them).
    pub fn normals(&self) -> usize {
        self.cl.max_normals()
    }
}

/// Ξ at `q` of the planner's fix geometry ([`obf_estimator::wls::FixGeometry`]'s `eval`), in
/// lanes; with `SLOPE` also `d/dγ tᵀ Ξ(q + γ u) t`. Lanes where it does not exist are unset
/// in the mask.
#[inline(always)]
fn geometry_at<V: Lanes, const N: usize, const SLOPE: bool>(
    ll: &LaneLoop,
    q: (V, V),
    u: (V, V),
    t: (V, V),
) -> ([V; 4], V, V::M)
where
    f64: ScalarOps<V>,
{
    let zero = V::splat(0.0);
    let (px, py) = q;
    let (ux, uy) = u;
    let var1 = ll.geo_var1;
    let (dx, dy) = (px - ll.geo_a1.0, py - ll.geo_a1.1);
    let z1sq = dx * dx + dy * dy;
    let s = var1 * z1sq.max(var1);
    // Σ w, Σ w r, Σ w r rᵀ (m00, m10, m01, m11), and their slopes
    let mut sums = [zero; 7];
    let mut slopes = [zero; 7];
    for g in &ll.geo[..N - 1] {
        let (ex, ey) = (px - g.x, py - g.y);
        let zi = ex * ex + ey * ey;
        let w = 1.0 / (g.var * zi.max(g.var));
        add_moments(&mut sums, <V::M as Mask>::splat(true), w, g.rel_x, g.rel_y);
        if SLOPE {
            let dw = -g.var * w * w * (2.0 * (ex * ux + ey * uy));
            add_moments(&mut slopes, zi.gt(g.var), dw, g.rel_x, g.rel_y);
        }
    }
    let [sw, swr_x, swr_y, m00, m10, m01, m11] = sums;
    let c = s / (1.0 + s * sw);
    let (cx, cy) = (c * swr_x, c * swr_y);
    let m00 = m00 - cx * swr_x;
    let m10 = m10 - cy * swr_x;
    let m01 = m01 - cx * swr_y;
    let m11 = m11 - cy * swr_y;
    let tr = m00 + m11;
    let det = m00 * m11 - m01 * m10;
    let mut ok =
        tr.is_finite() & det.is_finite() & tr.gt(0.0) & !det.le(MIN_INFORMATION_RATIO * tr * tr);
    let (i00, i01, i10, i11) = (m11 / det, -m01 / det, -m10 / det, m00 / det);
    ok = ok & i00.is_finite() & i01.is_finite() & i10.is_finite() & i11.is_finite();
    let off = 0.5 * (i01 + i10);
    let xi = [0.5 * (i00 + i00), off, off, 0.5 * (i11 + i11)];
    if !SLOPE {
        return (xi, zero, ok);
    }
    let [dsw, dv_x, dv_y, da00, _, da01, da11] = slopes;
    let ds = z1sq
        .gt(var1)
        .select(var1 * (2.0 * (dx * ux + dy * uy)), 0.0);
    let k = c / s;
    let dc = (ds - s * s * dsw) * k * k;
    let dm00 = da00 - dc * swr_x * swr_x - 2.0 * c * dv_x * swr_x;
    let dm01 = da01 - dc * swr_x * swr_y - c * (dv_x * swr_y + swr_x * dv_y);
    let dm11 = da11 - dc * swr_y * swr_y - 2.0 * c * dv_y * swr_y;
    let w0 = xi[0] * t.0 + xi[1] * t.1;
    let w1 = xi[2] * t.0 + xi[3] * t.1;
    let dn = -(w0 * (dm00 * w0 + dm01 * w1) + w1 * (dm01 * w0 + dm11 * w1));
    (xi, dn, ok)
}

/// `Moments::add` of the fix geometry, on the lanes of `on`.
#[inline(always)]
fn add_moments<V: Lanes>(s: &mut [V; 7], on: V::M, w: V, rx: f64, ry: f64) {
    let (wx, wy) = (w * rx, w * ry);
    let add = [w, wx, wy, wx * rx, wy * rx, wx * ry, wy * ry];
    for (acc, a) in s.iter_mut().zip(add) {
        *acc = on.select(*acc + a, *acc);
    }
}

/// A lane's run as it ends, for [`finish`].
struct Ending {
    reached: bool,
    steps: u32,
    valid: bool,
    heading_known: bool,
    truth: (f64, f64),
    goal: (f64, f64),
    n_xy: f64,
    se_xy: f64,
    n_theta: f64,
    se_theta: f64,
    max_var: [f64; 4],
    trace: f64,
    var_theta: f64,
    path: f64,
}

/// The end of [`crate::engine::simulate_with`]: a run's result from its last step and its
/// sums.
fn finish(e: &Ending) -> RunResult {
    let (fx, fy) = (e.truth.0 - e.goal.0, e.truth.1 - e.goal.1);
    // the counts are whole numbers held exactly in f64: `n as f64` of the scalar code
    let rms = |n: f64, se: f64| {
        if n == 0.0 { f64::NAN } else { (se / n).sqrt() }
    };
    let [max_std_xy, max_std_x, max_std_y, max_std_theta] = e.max_var.map(f64::sqrt);
    RunResult {
        reached: e.reached,
        steps: e.steps,
        final_error: (fx * fx + fy * fy).sqrt(),
        rmse_xy: rms(e.n_xy, e.se_xy),
        rmse_theta: rms(e.n_theta, e.se_theta),
        max_std_xy,
        max_std_x,
        max_std_y,
        max_std_theta,
        final_std_xy: if e.valid { e.trace.sqrt() } else { f64::NAN },
        final_std_theta: if e.valid && e.heading_known {
            e.var_theta.max(0.0).sqrt()
        } else {
            f64::NAN
        },
        path_length: e.path,
        path_cost: f64::NAN,
    }
}

/// `x²`, outside the generic code (where `f64 * f64` would not infer).
fn sq(x: f64) -> f64 {
    x * x
}

/// [`apf_planner::gamma::heading_variance_term`]: `ũ (Ξ_k + Ξ_{k+1}) ũᵀ / γ²`.
#[inline(always)]
fn heading_term<V: Lanes>(u: (V, V), xk: &[V; 4], xn: &[V; 4], g: V) -> V {
    let (t0, t1) = (u.1, -u.0);
    let th = [xk[0] + xn[0], xk[1] + xn[1], xk[2] + xn[2], xk[3] + xn[3]];
    let r0 = t0 * th[0] + t1 * th[2];
    let r1 = t0 * th[1] + t1 * th[3];
    (r0 * t0 + r1 * t1) / (g * g)
}

/// Lane `i` of `a`.
#[inline(always)]
fn lane<V: Lanes>(a: &[V], i: usize) -> impl Iterator<Item = f64> + '_ {
    a.iter().map(move |v| v.get(i))
}

/// The estimate of lane `i` as the scalar code sees it.
#[inline(always)]
fn estimate_of<V: Lanes>(
    pose: &[V; 3],
    cov: &[V; 9],
    valid: V::M,
    unknown: V::M,
    i: usize,
) -> Estimate {
    let mut e = Estimate::none();
    e.pose = unicycle::Pose::new(pose[0].get(i), pose[1].get(i), pose[2].get(i));
    for (r, v) in lane(cov, i).enumerate() {
        e.cov[(r / 3, r % 3)] = v;
    }
    // the scalar estimator and planner read no other flag of an estimate
    let no_estimate = if valid.at(i) { 0 } else { NO_ESTIMATE };
    let heading = if unknown.at(i) { HEADING_UNKNOWN } else { 0 };
    e.flags = EstimateFlags(no_estimate | heading);
    e
}

/// Store `e` in lane `i`.
#[inline(always)]
fn set_estimate<V: Lanes>(pose: &mut [V; 3], cov: &mut [V; 9], i: usize, e: &Estimate) {
    pose[0].set(i, e.pose.x);
    pose[1].set(i, e.pose.y);
    pose[2].set(i, e.pose.theta);
    for (r, c) in cov.iter_mut().enumerate() {
        c.set(i, e.cov[(r / 3, r % 3)]);
    }
}

#[inline(always)]
fn mask<V: Lanes>(f: impl Fn(usize) -> bool) -> V::M {
    <V::M as Mask>::from_fn(f)
}

/// The scalar code's flags on the lanes of `on` (the lanes it ran), `lanes` elsewhere.
#[inline(always)]
fn overlay<M: Mask, const L: usize>(on: M, scalar: [bool; L], lanes: M) -> M {
    M::from_fn(|i| if on.at(i) { scalar[i] } else { lanes.at(i) })
}

/// The runs of the lanes marked in `rerun`, on the scalar loop from their tapes.
#[cold]
fn rerun_scalar<const L: usize>(
    ll: &LaneLoop,
    tape: &[&[f64]; L],
    rerun: &[bool; L],
    out: &mut [RunResult],
) {
    for (i, o) in out.iter_mut().enumerate().take(L) {
        if rerun[i] {
            let mut noise = Tape {
                normals: tape[i],
                next: 0,
            };
            *o = simulate_with(&ll.cl, &mut noise, None, None);
        }
    }
}

const NO_ESTIMATE: u32 = EstimateFlags::NO_ESTIMATE.0;
const HEADING_UNKNOWN: u32 = EstimateFlags::HEADING_UNKNOWN.0;

/// `live` runs (at most `L`) of `ll`, whose anchors number `N`, run `i` reading its normals
/// from `tapes[i]`; their results go to `out[..live]`. (`N` is a constant so that the
/// per-anchor arrays and loops have a known size: they stay in registers, unrolled.)
#[inline(always)]
pub fn run<V: Lanes, const L: usize, const N: usize>(
    ll: &LaneLoop,
    tapes: &[&[f64]],
    out: &mut [RunResult],
) where
    f64: ScalarOps<V>,
{
    assert_eq!(V::L, L);
    assert_eq!(ll.m, N, "the lane loop of {} anchors run as {N}", ll.m);
    let live = tapes.len().min(L).min(out.len());
    let tape: [&[f64]; L] = std::array::from_fn(|i| tapes[i.min(live - 1)]);
    let zero = V::splat(0.0);
    let m = N;
    let ts = ll.ts;
    // the truth and the odometry of the last period
    let (mut tx, mut ty, mut tth) = (
        V::splat(ll.start.0),
        V::splat(ll.start.1),
        V::splat(ll.start.2),
    );
    let (mut odo_v, mut odo_w, mut odo_dt) = (zero, zero, zero);
    // the estimator's last estimate (pose, Γ row by row, flags) and the planner's step
    let none = Estimate::none();
    let mut pose = [
        V::splat(none.pose.x),
        V::splat(none.pose.y),
        V::splat(none.pose.theta),
    ];
    let mut cov: [V; 9] = std::array::from_fn(|r| V::splat(none.cov[(r / 3, r % 3)]));
    // its flags that matter: an estimate exists; its heading is unknown
    let mut valid = <V::M as Mask>::splat(none.is_valid());
    let mut unknown = <V::M as Mask>::splat(none.flags.contains(EstimateFlags::HEADING_UNKNOWN));
    // the planner's step index (a whole number, exact in f64)
    let mut pk = V::splat(0.0);
    let mut active: V::M = mask::<V>(|i| i < live);
    // simulate_with's statistics
    let (mut n_xy, mut n_theta) = (zero, zero);
    let (mut se_xy, mut se_theta, mut path) = (zero, zero, zero);
    let mut max_var = [zero; 4];
    let (mut qx, mut qy) = (zero, zero);
    let mut next = 0usize;
    let mut k = 0u32;
    // the guard's test: the χ² window of residual bounds, and the lanes handed to the
    // scalar loop
    let mut window = [zero; MAX_WINDOW];
    let mut window_sum = zero;
    let mut rerun = [false; L];
    // lanes whose epoch residuals are the scalar estimator's own (see the guard below)
    let mut exact = [false; L];
    // the inputs of the window's epoch residuals: the fixes and their planar ranges
    let mut fixes = [[zero; 2]; FIX_RING];
    let mut planar = [([zero; N], [zero; N]); FIX_RING];
    let normal = |next: &mut usize| {
        let n = V::from_fn(|i| tape[i][*next]);
        *next += 1;
        n
    };
    loop {
        // 1. the ranges of the epoch
        let mut z = [zero; N];
        for (zj, a) in z.iter_mut().zip(&ll.anchors[..N]) {
            let n = normal(&mut next);
            let (dx, dy) = (tx - a.x, ty - a.y);
            let range = (dx * dx + dy * dy + a.dz_sq).sqrt();
            *zj = (range + a.bias + ll.range_std * n).max(0.0);
        }

        // 2. the ObF: ranges validated and projected, the WLS fix, the chord heading, Γ
        let mut bad = <V::M as Mask>::splat(false);
        let mut pr = [zero; N];
        let mut pv = [V::splat(ll.var); N];
        for j in 0..m {
            let (r, a) = (z[j], &ll.anchors[j]);
            // `validate`'s finiteness test: with the anchor, the variance and the tag height
            // finite (LaneLoop::new), it holds exactly when the range is finite
            bad = bad | !r.is_finite() | r.lt(0.0) | r.gt(ll.max_range);
            if a.est_dz == 0.0 {
                pr[j] = r;
            } else {
                let h2 = r * r - a.est_dz_sq;
                bad = bad | h2.le(0.0);
                let h = h2.sqrt();
                let g = r / h;
                pr[j] = h;
                pv[j] = ll.var * g * g;
            }
        }
        let z1sq = pr[0] * pr[0];
        let s = pv[0] * z1sq.max(pv[0]);
        let mut sums = [zero; 10];
        for j in 1..m {
            let a = &ll.anchors[j];
            let zi = pr[j] * pr[j];
            let w = 1.0 / (pv[j] * zi.max(pv[j]));
            let h = z1sq - zi + a.rel_sq;
            let (wx, wy, wh) = (w * a.rel_x, w * a.rel_y, w * h);
            let add = [
                w,
                wx,
                wy,
                wh,
                wh * a.rel_x,
                wh * a.rel_y,
                wx * a.rel_x,
                wx * a.rel_y,
                wy * a.rel_x,
                wy * a.rel_y,
            ];
            for (acc, v) in sums.iter_mut().zip(add) {
                *acc = *acc + v;
            }
        }
        let [sw, swr_x, swr_y, swh, swrh_x, swrh_y, s00, s01, s10, s11] = sums;
        let c = s / (1.0 + s * sw);
        let m00 = s00 - c * swr_x * swr_x;
        let m01 = s01 - c * swr_x * swr_y;
        let m10 = s10 - c * swr_y * swr_x;
        let m11 = s11 - c * swr_y * swr_y;
        let b0 = swrh_x - c * swh * swr_x;
        let b1 = swrh_y - c * swh * swr_y;
        let tr = m00 + m11;
        let det = m00 * m11 - m01 * m10;
        bad = bad
            | !(tr.is_finite() & det.is_finite())
            | tr.le(0.0)
            | det.le(MIN_INFORMATION_RATIO * tr * tr);
        let (i00, i01, i10, i11) = (m11 / det, -m01 / det, -m10 / det, m00 / det);
        let px = ll.anchors[0].x + 0.5 * (i00 * b0 + i01 * b1);
        let py = ll.anchors[0].y + 0.5 * (i10 * b0 + i11 * b1);
        bad = bad | !(px.is_finite() & py.is_finite());
        let xi = [
            0.5 * (i00 + i00),
            0.5 * (i01 + i10),
            0.5 * (i10 + i01),
            0.5 * (i11 + i11),
        ];
        let had = valid;
        // the chord from the last position (eqs. 11, 19) and the cross term of (13)
        let (dx, dy) = (px - pose[0], py - pose[1]);
        let a2 = dx * dx + dy * dy;
        let chord = !a2.lt(MIN_CHORD_SQ);
        let phi_bar = 0.5 * odo_w * odo_dt;
        let tc = wrap_angle(atan2(dy, dx) + phi_bar);
        let (bx, by) = (dy, -dx);
        let th = [
            cov[0] + xi[0],
            cov[1] + xi[1],
            cov[3] + xi[2],
            cov[4] + xi[3],
        ];
        let r0 = bx * th[0] + by * th[2];
        let r1 = bx * th[1] + by * th[3];
        let geo = (r0 * bx + r1 * by) / (a2 * a2);
        let om = ll.est_omega_std;
        let rc = V::splat(ll.chord_var_coef) * odo_dt * odo_dt + geo;
        let cc = (
            -(xi[0] * bx + xi[1] * by) / a2,
            -(xi[2] * bx + xi[3] * by) / a2,
        );
        let q = om * odo_dt;
        let pred_theta = pose[2] + odo_w * odo_dt;
        let pred_var = cov[8] + q * q;
        let pv_cap = pred_var.min(UNKNOWN_HEADING_VAR);
        let (theta_c, var_c, cross_c) = if ll.fused {
            let kk = pv_cap / (pv_cap + rc);
            (
                wrap_angle(pred_theta + kk * wrap_angle(tc - pred_theta)),
                (1.0 - kk) * pv_cap,
                (kk * cc.0, kk * cc.1),
            )
        } else {
            (tc, rc, cc)
        };
        let with_chord = had & chord;
        let no_chord = had & !chord;
        let theta = with_chord.select(theta_c, no_chord.select(wrap_angle(pred_theta), 0.0));
        let var = with_chord.select(var_c, no_chord.select(pv_cap, UNKNOWN_HEADING_VAR));
        let cross = (
            with_chord.select(cross_c.0, 0.0),
            with_chord.select(cross_c.1, 0.0),
        );
        let mut new_pose = [px, py, theta];
        let mut new_cov = [
            xi[0], xi[1], cross.0, xi[2], xi[3], cross.1, cross.0, cross.1, var,
        ];
        let mut new_valid = <V::M as Mask>::splat(true);
        let mut new_unknown = var.gt(ll.heading_known_var);
        let scalar_estimator = bad & active;
        if scalar_estimator.any() {
            let (mut fallback_valid, mut fallback_unknown) = ([false; L], [false; L]);
            for i in 0..L {
                if !scalar_estimator.at(i) {
                    continue;
                }
                let mut ranges = RangeSet::new();
                for (zj, a) in z.iter().zip(ll.cl.sensors().anchors()) {
                    ranges.push(Range::new(a.position, zj.get(i), ll.var));
                }
                let last = estimate_of(&pose, &cov, valid, unknown, i);
                let odometry = Odometry::new(Twist::new(odo_v.get(i), odo_w.get(i)), odo_dt.get(i));
                let e = Obf::resume(*ll.cl.estimator_params(), last).update(&ranges, odometry);
                set_estimate(&mut new_pose, &mut new_cov, i, &e);
                fallback_valid[i] = e.is_valid();
                fallback_unknown[i] = e.flags.contains(EstimateFlags::HEADING_UNKNOWN);
            }
            new_valid = overlay(scalar_estimator, fallback_valid, new_valid);
            new_unknown = overlay(scalar_estimator, fallback_unknown, new_unknown);
        }
        (pose, cov, valid, unknown) = (new_pose, new_cov, new_valid, new_unknown);

        // the guard: a lane whose run could hold here goes to the scalar loop
        if let Some(g) = &ll.guard {
            // every lane on the lanes' path is a fix of all N ranges: its residual bound
            let mut bound = zero;
            for j in 0..N {
                let a = &ll.anchors[j];
                let (dx, dy) = (px - a.x, py - a.y);
                let e = pr[j] - (dx * dx + dy * dy).sqrt();
                bound = if a.est_dz == 0.0 {
                    bound + e * e * ll.inv_var
                } else {
                    bound + e * e / pv[j]
                };
            }
            // a running sum: its rounding is far inside the threshold's 0.1 %
            let slot = k as usize % g.window;
            let n = (k as usize + 1).min(g.window);
            window_sum = window_sum - window[slot] + bound;
            window[slot] = bound;
            (fixes[slot], planar[slot]) = ([px, py], (pr, pv));
            // The bound is loose where the geometry is poor (outside the anchors' hull the
            // linearised fix lies well off the least-squares position). A lane whose window
            // reaches the threshold on bounds takes, from then on, the epoch residuals the
            // scalar estimator computes ([`fix_residual`]), its window's too: only a lane
            // whose own residuals come near the threshold is handed over.
            let near = active & !window_sum.lt(g.thresholds[n]);
            let newly: [bool; L] = std::array::from_fn(|i| near.at(i) && !exact[i]);
            let any_new = newly.contains(&true);
            if any_new || exact.contains(&true) {
                let residual = |i: usize, s: usize| {
                    let (pr, pv) = &planar[s];
                    let ranges: [PlanarRange; N] = std::array::from_fn(|j| {
                        let a = &ll.anchors[j];
                        PlanarRange::new(Vector2::new(a.x, a.y), pr[j].get(i), pv[j].get(i))
                    });
                    let [px, py] = fixes[s];
                    fix_residual(&ranges, Vector2::new(px.get(i), py.get(i))).chi2
                };
                // a newly exact lane recomputes its whole window, the others this epoch's
                let slots = if any_new { 0..n } else { slot..slot + 1 };
                for s in slots {
                    let w = window[s];
                    window[s] = V::from_fn(|i| {
                        if newly[i] || (exact[i] && s == slot) {
                            residual(i, s)
                        } else {
                            w.get(i)
                        }
                    });
                }
                for (e, new) in exact.iter_mut().zip(newly) {
                    *e |= new;
                }
                window_sum = window[..n].iter().fold(zero, |a, &w| a + w);
            }
            let plausible = window_sum.lt(g.thresholds[n]);
            let mut inside = <V::M as Mask>::splat(true);
            for &(a, e, _) in &g.edges {
                let cross = e.0 * (pose[1] - a.1) - e.1 * (pose[0] - a.0);
                inside = inside & cross.ge(0.0);
            }
            let mut fenced = inside;
            if (!inside & active).any() {
                let mut d2 = V::splat(f64::INFINITY);
                for &(a, e, inv) in &g.edges {
                    let (wx, wy) = (pose[0] - a.0, pose[1] - a.1);
                    let t = ((wx * e.0 + wy * e.1) * inv).max(0.0).min(1.0);
                    let (qx, qy) = (wx - t * e.0, wy - t * e.1);
                    d2 = d2.min(qx * qx + qy * qy);
                }
                fenced = fenced | d2.lt(g.safe_sq);
            }
            let could_hold = active & (scalar_estimator | !plausible | !fenced);
            if could_hold.any() {
                for (i, r) in rerun.iter_mut().enumerate() {
                    *r |= could_hold.at(i);
                }
                active = active & !could_hold;
                if !active.any() {
                    rerun_scalar(ll, &tape, &rerun, out);
                    return;
                }
            }
        }

        // 3. the planner
        let heading_unknown = unknown;
        let (ex, ey) = (pose[0], pose[1]);
        let (gdx, gdy) = (ex - ll.goal.0, ey - ll.goal.1);
        let reached = valid
            & <V::M as Mask>::splat(ll.stop_at_goal)
            & (gdx * gdx + gdy * gdy).le(ll.goal_sq_bound);
        let limit = valid & !reached & pk.ge(ll.planner_max_steps as f64);
        let var_xy = (cov[0] + cov[4]).max(0.0);
        let hold = var_xy.eq(f64::INFINITY) | var_xy.gt(ll.hold_var_bound);
        let go = valid & !reached & !limit & !hold;
        let alpha = V::from_fn(|i| ll.alpha[(pk.get(i) as usize).min(ll.alpha.len() - 1)]);
        let (mut gtx, mut gty) = (zero, zero);
        if let Some(kept) = ll.tm {
            let p0 = ll.positions[0];
            gtx = (ex - p0.0) * ll.two_w1;
            gty = (ey - p0.1) * ll.two_w1;
            for p in &ll.positions[1..N] {
                gtx = gtx + 2.0 * (ex - p.0);
                gty = gty + 2.0 * (ey - p.1);
            }
            if let Some(v) = kept {
                (gtx, gty) = (v * gtx, v * gty);
            }
        }
        let gx = alpha * (2.0 * gdx) + gtx;
        let gy = alpha * (2.0 * gdy) + gty;
        let probing = go & heading_unknown;
        let moving = go & !heading_unknown;
        let n = (gx * gx + gy * gy).sqrt();
        let descends = moving & n.is_finite() & n.gt(0.0);
        let u = (-gx / n, -gy / n);
        // γ: the longest step, when σθ² still decreases there and beats the search's first
        // two interior points (Planner::choose_gamma's shortcut)
        let hi = V::splat(ll.gamma_hi);
        let xk = [cov[0], cov[1], cov[3], cov[4]];
        let at_hi = (ex + hi * u.0, ey + hi * u.1);
        let (xi_hi, dn, ok) = geometry_at::<V, N, true>(ll, at_hi, u, (u.1, -u.0));
        let f_hi = ok.select(heading_term(u, &xk, &xi_hi, hi), f64::INFINITY);
        let decreasing = ok & dn.lt(2.0 * hi * f_hi);
        let floor_term = heading_term(u, &xk, &[zero; 4], V::splat(1.0));
        let spread = u.0.abs() + u.1.abs();
        let big = xk[0]
            .abs()
            .max(xk[2].abs())
            .max(xk[1].abs())
            .max(xk[3].abs());
        let floor = floor_term - 1e-9 * (spread * spread * big);
        let has_floor = floor.gt(0.0);
        let mut beats = <V::M as Mask>::splat(true);
        for x in [ll.gamma_d, ll.gamma_c] {
            let by_floor = has_floor & f_hi.lt(floor / sq(x));
            let mut b = by_floor;
            let need = descends & !by_floor;
            if need.any() {
                let xv = V::splat(x);
                let at = (ex + xv * u.0, ey + xv * u.1);
                let (xi_x, _, ok_x) =
                    geometry_at::<V, N, false>(ll, at, (zero, zero), (zero, zero));
                let f_x = ok_x.select(heading_term(u, &xk, &xi_x, xv), f64::INFINITY);
                b = b | f_hi.lt(f_x);
            }
            beats = beats & b;
        }
        let shortcut = descends & f_hi.is_finite() & decreasing & beats;
        let heading = atan2(-gy, -gx);
        // unicycle::invert_polar for γ = the longest step
        let mut phi = wrap_angle(heading - pose[2]);
        phi = phi
            .abs()
            .gt(PHI_FORWARD_MAX)
            .select(V::splat(PHI_FORWARD_MAX).copysign(phi), phi);
        let phi_omega = ll.phi_omega;
        phi = phi
            .abs()
            .gt(phi_omega)
            .select(V::splat(phi_omega).copysign(phi), phi);
        let omega = 2.0 * phi / ts;
        let v = ll.gamma_hi / (ts * sinc(phi));
        let v = v.gt(ll.v_max).select(ll.v_max, v);
        let mut cmd_v = shortcut.select(v, probing.select(ll.probe_v, 0.0));
        let mut cmd_w = shortcut.select(omega, 0.0);
        // the statuses that end a run
        let (mut reached, mut limit) = (reached, limit);
        let old_pk = pk;
        pk = go.select(pk + 1.0, pk);
        let scalar_planner = descends & !shortcut & active;
        if scalar_planner.any() {
            let mut fallback_status = [PlanStatus::Moving; L];
            for i in 0..L {
                if !scalar_planner.at(i) {
                    continue;
                }
                let mut planner = Planner::at_step(*ll.cl.planner_params(), old_pk.get(i) as u32);
                let cmd = planner.step(&estimate_of(&pose, &cov, valid, unknown, i));
                cmd_v.set(i, cmd.twist.v);
                cmd_w.set(i, cmd.twist.omega);
                fallback_status[i] = cmd.status;
                pk.set(i, planner.steps() as f64);
            }
            let is = |s: PlanStatus| fallback_status.map(|f| f == s);
            reached = overlay(scalar_planner, is(PlanStatus::Reached), reached);
            limit = overlay(scalar_planner, is(PlanStatus::StepLimit), limit);
        }

        // 4. the statistics of the step (simulate_with's observer)
        let on = active;
        if k > 0 {
            let (ddx, ddy) = (tx - qx, ty - qy);
            path = on.select(path + (ddx * ddx + ddy * ddy).sqrt(), path);
        }
        (qx, qy) = (tx, ty);
        let counted = on & valid;
        let known = counted & !heading_unknown;
        let (edx, edy) = (ex - tx, ey - ty);
        se_xy = counted.select(se_xy + (edx * edx + edy * edy), se_xy);
        let werr = wrap_angle(pose[2] - tth);
        se_theta = known.select(se_theta + werr * werr, se_theta);
        n_xy = counted.select(n_xy + 1.0, n_xy);
        n_theta = known.select(n_theta + 1.0, n_theta);
        let trace = (cov[0] + cov[4]).max(0.0);
        max_var[0] = counted.select(max_var[0].max(trace), max_var[0]);
        max_var[1] = counted.select(max_var[1].max(cov[0].max(0.0)), max_var[1]);
        max_var[2] = counted.select(max_var[2].max(cov[4].max(0.0)), max_var[2]);
        max_var[3] = known.select(max_var[3].max(cov[8].max(0.0)), max_var[3]);

        // 5. the runs that end here
        let ended = on & (reached | limit | <V::M as Mask>::splat(k >= ll.max_steps));
        for i in 0..L {
            if !ended.at(i) {
                continue;
            }
            out[i] = finish(&Ending {
                reached: reached.at(i),
                steps: k,
                valid: valid.at(i),
                heading_known: !heading_unknown.at(i),
                truth: (tx.get(i), ty.get(i)),
                goal: ll.goal,
                n_xy: n_xy.get(i),
                se_xy: se_xy.get(i),
                n_theta: n_theta.get(i),
                se_theta: se_theta.get(i),
                max_var: [0, 1, 2, 3].map(|j| max_var[j].get(i)),
                trace: trace.get(i),
                var_theta: cov[8].get(i),
                path: path.get(i),
            });
        }
        active = active & !ended;
        if !active.any() {
            rerun_scalar(ll, &tape, &rerun, out);
            return;
        }

        // 6. the truth moves under the command (unicycle::step), the odometry measures it
        let phi = 0.5 * cmd_w * ts;
        let chord_len = cmd_v * ts * sinc(phi);
        let (sn, cs) = sin_cos(tth + phi);
        tx = tx + chord_len * cs;
        ty = ty + chord_len * sn;
        tth = tth + 2.0 * phi;
        let nv = normal(&mut next);
        let nw = normal(&mut next);
        if ll.odometry {
            odo_v = cmd_v + ll.v_std * nv;
            odo_w = cmd_w + ll.omega_std * nw;
        }
        odo_dt = V::splat(ts);
        k += 1;
    }
}
