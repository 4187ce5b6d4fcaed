//! One step of the navigation algorithm of Section III:
//! 1. take the estimate `(x̂, ŷ, θ̂)` and its Γ;
//! 2. compute `∇V_tot = α ∇V_goal + ∇Ṽ` at `(x̂, ŷ)` (eq. 14) with α from its schedule;
//! 3. choose the step `δ = γ u`, `u = -∇V_tot / |∇V_tot|` (descent), γ from eqs. (19)-(22);
//! 4. invert the unicycle to `(v, ω)` with explicit saturation ([`unicycle::invert`]).
//!
//! Around that core, what a real robot needs:
//! - **Goal tolerance**: within `goal_tolerance` of the goal the planner commands zero and
//!   reports [`PlanStatus::Reached`] (unless [`PlannerParams::stop_at_goal`] is off: then it
//!   keeps descending, a fixed-length run); after `max_steps` it stops with
//!   [`PlanStatus::StepLimit`].
//! - **Holding**: no estimate yet, or an estimate whose position standard deviation
//!   `sqrt(Tr Ξ)` exceeds `hold_std`: zero velocity, [`PlanStatus::Holding`].
//! - **Probing**: while the heading is unknown (the robot has not moved, so the heading is
//!   unobservable: processes/README.md's corrections) it drives straight ahead by the longest
//!   step, which makes the heading observable from the next fix: [`PlanStatus::Probing`].
//!
//! The step index `k` that drives schedule (27) counts the planner's steps since the start (or
//! [`Planner::reset`]).

use nalgebra::Matrix3;
use nalgebra::{Matrix2, Vector2};
use obf_estimator::estimate::{UNKNOWN_HEADING_VAR, pose_covariance};
use obf_estimator::ranges::PlanarRange;
use obf_estimator::wls::FixGeometry;
use obf_estimator::{Estimate, EstimateFlags};
use unicycle::{Limits, Twist};
use uwbnav_types::{
    AlphaInfoCovariance, AlphaSchedule, HeadingMode, LaunchFile, MAX_ANCHORS, Potential,
    TmRangeVariance,
};

use crate::gamma::{INV_PHI, golden_section, heading_variance_term};
use crate::{alpha, potential};

/// Why the planner commanded what it did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum PlanStatus {
    /// Descending the potential.
    Moving = 0,
    /// Driving straight to make the heading observable.
    Probing = 1,
    /// Zero velocity: no usable estimate.
    Holding = 2,
    /// Zero velocity: the goal is reached.
    Reached = 3,
    /// Zero velocity: the step limit is exhausted.
    StepLimit = 4,
}

/// One planner output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// The commanded twist.
    pub twist: Twist,
    /// Why.
    pub status: PlanStatus,
    /// α used.
    pub alpha: f64,
    /// Step length γ, m.
    pub gamma: f64,
    /// `V_goal` at the estimate.
    pub v_goal: f64,
    /// `Ṽ` at the estimate.
    pub v_tilde: f64,
    /// `∇V_tot` at the estimate.
    pub grad: Vector2<f64>,
    /// Planner step index.
    pub step: u32,
    /// A velocity limit shaped the command.
    pub saturated: bool,
}

impl PlanStatus {
    /// The status of its `u8` value (as carried by the `PlannerCommand` sample).
    pub fn from_u8(v: u8) -> Option<Self> {
        Some(match v {
            0 => Self::Moving,
            1 => Self::Probing,
            2 => Self::Holding,
            3 => Self::Reached,
            4 => Self::StepLimit,
            _ => return None,
        })
    }
}

impl Command {
    /// A zero-velocity command with this status at planner step `step`.
    pub fn stop(status: PlanStatus, step: u32) -> Self {
        Self {
            twist: Twist::ZERO,
            status,
            alpha: 0.0,
            gamma: 0.0,
            v_goal: 0.0,
            v_tilde: 0.0,
            grad: Vector2::zeros(),
            step,
            saturated: false,
        }
    }
}

/// Everything the planner needs, stack-sized.
#[derive(Debug, Clone, Copy)]
pub struct PlannerParams {
    /// Uncertainty potential.
    pub potential: Potential,
    /// TM with σρ² dropped (eqs. 17-18) or kept (eq. 16).
    pub tm_range_variance: TmRangeVariance,
    /// α schedule.
    pub alpha: AlphaSchedule,
    /// The Γ that eq. (28) reads: Γ_k, or the predicted Γ_{k+1}.
    pub alpha_info_covariance: AlphaInfoCovariance,
    /// Stop at the goal (within the goal tolerance); off: run `max_steps` steps.
    pub stop_at_goal: bool,
    /// Goal, m.
    pub goal: Vector2<f64>,
    /// Goal tolerance, m (set with [`PlannerParams::set_goal_tolerance`]).
    goal_tolerance: f64,
    /// Smallest γ, m.
    pub gamma_min: f64,
    /// Velocity limits.
    pub limits: Limits,
    /// Period Ts, s.
    pub ts: f64,
    /// Step limit.
    pub max_steps: u32,
    /// Hold when `sqrt(Tr Ξ)` exceeds this, m (set with [`PlannerParams::set_hold_std`]).
    hold_std: f64,
    /// Absolute tolerance of the γ search, m.
    pub gamma_tol: f64,
    /// The estimator's heading mode and σω, rad/s (for the predicted Γ_{k+1} of eq. 28).
    heading: HeadingMode,
    omega_std: f64,
    /// Anchors in the plane with their range variances (for Ξ in the γ choice).
    anchors: [PlanarRange; MAX_ANCHORS],
    /// Anchor positions (for the potentials).
    positions: [Vector2<f64>; MAX_ANCHORS],
    /// Number of anchors.
    m: usize,
    /// `anchors` prepared for the Ξ queries of the γ search.
    geometry: FixGeometry,
    /// [`sqrt_at_most`] of `goal_tolerance` and `hold_std`: the step decides "at the goal"
    /// and "hold" on the squares, without waiting for two square roots, with the outcomes
    /// of comparing the roots.
    goal_sq_bound: f64,
    hold_var_bound: f64,
}

/// The largest `x` whose computed square root is at most `h` (infinite for an infinite `h`,
/// -∞ for a negative one, NaN for NaN): `x.sqrt() <= h` exactly when `x <= sqrt_at_most(h)`,
/// for every `x ≥ 0`, because the square root is correctly rounded and so monotonic.
fn sqrt_at_most(h: f64) -> f64 {
    if !h.is_finite() {
        return h;
    }
    if h < 0.0 {
        return f64::NEG_INFINITY;
    }
    let mut x = h * h;
    while x > 0.0 && x.sqrt() > h {
        x = x.next_down();
    }
    while x.next_up().sqrt() <= h {
        x = x.next_up();
    }
    x
}

/// Default [`PlannerParams::hold_std`]: beyond 2 m of position uncertainty no step is safe.
pub const DEFAULT_HOLD_STD: f64 = 2.0;

impl PlannerParams {
    /// The parameters of a launch file.
    pub fn from_config(lf: &LaunchFile) -> Self {
        let mut anchors = [PlanarRange::new(Vector2::zeros(), 0.0, 1.0); MAX_ANCHORS];
        let mut positions = [Vector2::zeros(); MAX_ANCHORS];
        let var = lf.noise.range_std * lf.noise.range_std;
        let m = lf.anchors.len().min(MAX_ANCHORS);
        for (i, a) in lf.anchors.iter().take(m).enumerate() {
            positions[i] = Vector2::new(a.x, a.y);
            anchors[i] = PlanarRange::new(positions[i], 0.0, var);
        }
        let p = &lf.planner;
        Self {
            potential: p.potential,
            tm_range_variance: p.tm_range_variance,
            alpha: p.alpha,
            alpha_info_covariance: p.alpha_info_covariance,
            stop_at_goal: p.stop_at_goal,
            goal: Vector2::new(lf.goal.x, lf.goal.y),
            goal_tolerance: lf.goal.tolerance,
            gamma_min: p.gamma_min,
            limits: Limits {
                v_max: p.v_max,
                omega_max: p.omega_max,
            },
            ts: lf.rates.ts,
            max_steps: p.max_steps,
            hold_std: DEFAULT_HOLD_STD,
            gamma_tol: 1e-4,
            // the heading the ObF reports: without odometry its chord alone
            heading: if lf.uses_odometry() {
                lf.estimator.heading
            } else {
                HeadingMode::Chord
            },
            omega_std: lf.noise.omega_std,
            anchors,
            positions,
            m,
            geometry: FixGeometry::new(&anchors[..m]),
            goal_sq_bound: sqrt_at_most(lf.goal.tolerance),
            hold_var_bound: sqrt_at_most(DEFAULT_HOLD_STD),
        }
    }

    /// Goal tolerance, m.
    pub fn goal_tolerance(&self) -> f64 {
        self.goal_tolerance
    }

    /// Set the goal tolerance, m (≥ 0).
    pub fn set_goal_tolerance(&mut self, tolerance: f64) {
        self.goal_tolerance = tolerance;
        self.goal_sq_bound = sqrt_at_most(tolerance);
    }

    /// The `sqrt(Tr Ξ)` above which the planner holds, m.
    pub fn hold_std(&self) -> f64 {
        self.hold_std
    }

    /// Set the `sqrt(Tr Ξ)` above which the planner holds, m (> 0).
    pub fn set_hold_std(&mut self, std: f64) {
        self.hold_std = std;
        self.hold_var_bound = sqrt_at_most(std);
    }

    /// The largest `|p - goal|²` that is "at the goal": `sqrt(x) <= goal_tolerance` exactly
    /// when `x <= goal_sq_bound()`.
    pub fn goal_sq_bound(&self) -> f64 {
        self.goal_sq_bound
    }

    /// The largest `Tr Ξ` the planner moves with: `sqrt(x) <= hold_std` exactly when
    /// `x <= hold_var_bound()`.
    pub fn hold_var_bound(&self) -> f64 {
        self.hold_var_bound
    }

    /// The anchors prepared for the Ξ queries of the γ search.
    pub fn geometry(&self) -> &FixGeometry {
        &self.geometry
    }

    /// Anchor positions in the plane.
    pub fn anchor_positions(&self) -> &[Vector2<f64>] {
        &self.positions[..self.m]
    }

    /// Largest step length `v_max Ts`, m.
    pub fn gamma_max(&self) -> f64 {
        self.limits.v_max * self.ts
    }

    /// Value and gradient of the uncertainty potential Ṽ at `p`. TM is `Tr(N)/σρ²` or, with
    /// σρ² kept, `Tr(N)` with the scenario's range variance.
    pub fn v_tilde(&self, p: Vector2<f64>) -> (f64, Vector2<f64>) {
        let a = self.anchor_positions();
        match self.potential {
            Potential::Tm => match self.tm_range_variance {
                TmRangeVariance::Dropped => potential::tm(p, a),
                TmRangeVariance::Kept => potential::tm_eq16(p, a, self.anchors[0].variance),
            },
            Potential::Gm => potential::gm(p, a),
            Potential::Trace => potential::trace(p, a),
            Potential::None => (0.0, Vector2::zeros()),
        }
    }

    /// The position covariance the γ choice uses at `p`: Ξ of eq. (9) for TM, trace and
    /// none; the GDOP covariance `σρ² (HᵀH)⁻¹` for GM (Section III-B).
    #[inline]
    fn xi_at(&self, p: Vector2<f64>) -> Option<Matrix2<f64>> {
        match self.potential {
            Potential::Gm => {
                let var = self.anchors[0].variance;
                potential::gdop_information(p, self.anchor_positions())
                    .try_inverse()
                    .map(|m| m * var)
            }
            _ => self.geometry.covariance_at(p).ok(),
        }
    }

    /// The Γ_{k+1} the ObF would report after the step `γ u` from the estimate `est`, for
    /// eq. (28) read with Γ_{k+1} (`alpha_info_covariance = "predicted"`): the fix
    /// covariance `Ξ_{k+1} = Ξ(p + γu)` of eq. (9) (exact ranges there, eqs. 20-21), the chord
    /// heading of that step with the variance (19) `5 σω² Ts² / 4 + ũ (Ξ_k + Ξ_{k+1}) ũᵀ / γ²`
    /// and the cross term of (13) `-Ξ_{k+1} ũ / γ` (`B = γ ũ`, `A = γ`, `ũ = [u_y, -u_x]`),
    /// fused with the heading propagated by odometry as the ObF fuses it when
    /// `estimator.heading = "fused"`. `None` where Ξ does not exist at `p + γu`.
    pub fn predicted_gamma(
        &self,
        est: &Estimate,
        u: Vector2<f64>,
        gamma: f64,
    ) -> Option<Matrix3<f64>> {
        let xi_k = est.xi();
        let xi = self
            .geometry
            .covariance_at(est.position() + gamma * u)
            .ok()?;
        let ts = self.ts;
        let chord_var = 1.25 * self.omega_std * self.omega_std * ts * ts
            + heading_variance_term(u, &xi_k, &xi, gamma);
        let chord_cross = -(xi * Vector2::new(u.y, -u.x)) / gamma;
        let (var, cross) = match self.heading {
            HeadingMode::Chord => (chord_var, chord_cross),
            HeadingMode::Fused => {
                let q = (self.omega_std * ts).powi(2);
                let pv = (est.var_theta() + q).min(UNKNOWN_HEADING_VAR);
                let k = pv / (pv + chord_var);
                ((1.0 - k) * pv, k * chord_cross)
            }
        };
        Some(pose_covariance(&xi, cross, var))
    }

    /// σθ²'s γ-dependent part at `γ` along `u` from `p`, as [`Planner::choose_gamma`]'s
    /// search evaluates it: infinite where Ξ does not exist there.
    #[inline]
    fn heading_term_at(
        &self,
        p: Vector2<f64>,
        xi_k: &Matrix2<f64>,
        u: Vector2<f64>,
        g: f64,
    ) -> f64 {
        match self.xi_at(p + g * u) {
            Some(xi_next) => heading_variance_term(u, xi_k, &xi_next, g),
            None => f64::INFINITY,
        }
    }

    /// σθ²'s γ-dependent part at `γ` along `u` from `p` (as [`Planner::choose_gamma`]'s
    /// search evaluates it), and whether it decreases there. `σθ² = N / γ²` with
    /// `N = ũ (Ξ_k + Ξ(γ)) ũᵀ` decreases where `dN/dγ < 2 γ σθ²`; `dN/dγ = ũ Ξ̇ ũᵀ` comes
    /// from [`FixGeometry::covariance_and_slope_at`] with `t = ũ = [u_y, -u_x]`. GM's Ξ
    /// (from the GDOP matrix) has no closed-form slope here: it compares with σθ² at
    /// `γ - gamma_tol`.
    #[inline]
    fn decreasing_at(
        &self,
        p: Vector2<f64>,
        xi_k: &Matrix2<f64>,
        u: Vector2<f64>,
        gamma: f64,
    ) -> (f64, bool) {
        match self.potential {
            Potential::Gm => {
                let f = self.heading_term_at(p, xi_k, u, gamma);
                (
                    f,
                    f < self.heading_term_at(p, xi_k, u, gamma - self.gamma_tol),
                )
            }
            _ => match self.geometry.covariance_and_slope_at(
                p + gamma * u,
                u,
                Vector2::new(u.y, -u.x),
            ) {
                Ok((xi, dn)) => {
                    let f = heading_variance_term(u, xi_k, &xi, gamma);
                    (f, dn < 2.0 * gamma * f)
                }
                Err(_) => (f64::INFINITY, false),
            },
        }
    }
}

/// A lower bound of the computed `ũ (Ξ_k + Ξ_{k+1}) ũᵀ` of [`heading_variance_term`] that
/// holds for every `Ξ_{k+1}` a [`FixGeometry`] returns, or `None` when it says nothing
/// (not positive).
///
/// Why it holds: such a Ξ passed the degeneracy test `det M > 10⁻¹² (tr M)²` of its
/// information matrix M, so it is positive definite with `λmin ≥ 10⁻¹² λmax` (to within the
/// relative error of the inverse, ~10⁻⁴ at that condition); `ũ Ξ ũᵀ ≥ λmin |ũ|²` exceeds the
/// rounding error its terms bring into the computed value (a few ε `λmax`, ε = 2⁻⁵³) a
/// hundredfold. What remains is the computed `ũ Ξ_k ũᵀ`, whose rounding error is below
/// `8 ε (|ũ₀| + |ũ₁|)² max|Ξ_k|`; the floor subtracts 10⁻⁹ times that scale.
#[inline]
fn heading_floor(u: Vector2<f64>, xi_k: &Matrix2<f64>) -> Option<f64> {
    let qk = heading_variance_term(u, xi_k, &Matrix2::zeros(), 1.0);
    let scale = (u.x.abs() + u.y.abs()).powi(2) * xi_k.abs().max();
    let floor = qk - 1e-9 * scale;
    (floor > 0.0).then_some(floor)
}

/// The planner: parameters and the step counter.
#[derive(Debug, Clone)]
pub struct Planner {
    params: PlannerParams,
    k: u32,
}

impl Planner {
    /// A planner at step 0.
    pub fn new(params: PlannerParams) -> Self {
        Self { params, k: 0 }
    }

    /// A planner that has taken `k` steps (the batched closed loop of the Monte Carlo engine
    /// hands a trajectory's rare steps to the scalar planner this way).
    pub fn at_step(params: PlannerParams, k: u32) -> Self {
        Self { params, k }
    }

    /// The parameters.
    pub fn params(&self) -> &PlannerParams {
        &self.params
    }

    /// Back to step 0.
    pub fn reset(&mut self) {
        self.k = 0;
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u32 {
        self.k
    }

    /// Choose γ in `[γ_min, v_max Ts]` minimising σθ²(γ) along `u` from `p` (eqs. 19-22).
    pub fn choose_gamma(&self, p: Vector2<f64>, xi_k: &Matrix2<f64>, u: Vector2<f64>) -> f64 {
        self.choose_gamma_with(p, xi_k, u, true)
    }

    /// [`Self::choose_gamma`]; without `use_floor` every interior point of the shortcut is
    /// evaluated (what a test compares the floor's decisions against).
    #[inline]
    fn choose_gamma_with(
        &self,
        p: Vector2<f64>,
        xi_k: &Matrix2<f64>,
        u: Vector2<f64>,
        use_floor: bool,
    ) -> f64 {
        let prm = &self.params;
        let (lo, hi) = (prm.gamma_min, prm.gamma_max());
        let f = |g: f64| prm.heading_term_at(p, xi_k, u, g);
        // Shortcut for the usual case (processes/README.md's corrections: σθ² usually decreases
        // with γ): if σθ² still decreases at the upper bound and the upper bound beats the
        // golden-section's two first interior points, the upper bound is the answer. For a σθ² with
        // one minimum on the interval (the usual shape) this is what the full search returns, at
        // one evaluation instead of about 20; it can differ only when σθ² has several local minima,
        // or its minimum lies so close to the bound that the search's tolerance cannot tell them
        // apart.
        //
        // Whether σθ² decreases at the bound comes from its derivative in closed form
        // ([`PlannerParams::decreasing_at`]), computed with Ξ there.
        //
        // The two interior points are often decided without computing Ξ there:
        // `σθ²(γ) ≥ floor / γ²` wherever Ξ_{k+1}(γ) exists ([`heading_floor`]), so
        // `f_hi < floor / γ²` proves `f_hi < f(γ)`, and the comparison's outcome, hence γ,
        // is the one of evaluating f there (a test checks both agree).
        if hi > lo + prm.gamma_tol {
            let (f_hi, decreasing) = prm.decreasing_at(p, xi_k, u, hi);
            if f_hi.is_finite() && decreasing {
                let c = hi - INV_PHI * (hi - lo);
                let d = lo + INV_PHI * (hi - lo);
                let floor = match prm.potential {
                    _ if !use_floor => None,
                    // GM's Ξ is an unchecked inverse: no floor
                    Potential::Gm => None,
                    _ => heading_floor(u, xi_k),
                };
                let beats = |x: f64| floor.is_some_and(|q| f_hi < q / (x * x)) || f_hi < f(x);
                if beats(d) && beats(c) {
                    return hi;
                }
            }
        }
        let (g, v) = golden_section(f, lo, hi, prm.gamma_tol);
        if v.is_finite() { g } else { hi }
    }

    /// One planner step for the estimate `est`.
    pub fn step(&mut self, est: &Estimate) -> Command {
        let k = self.k;
        let prm = &self.params;
        if !est.is_valid() {
            return Command::stop(PlanStatus::Holding, k);
        }
        let p = est.position();
        // `|p - goal| <= goal_tolerance`, decided on the square (nalgebra's norm is the
        // square root of norm_squared)
        if prm.stop_at_goal && (p - prm.goal).norm_squared() <= prm.goal_sq_bound {
            return Command::stop(PlanStatus::Reached, k);
        }
        if k >= prm.max_steps {
            return Command::stop(PlanStatus::StepLimit, k);
        }
        let xi = est.xi();
        // `sqrt(Tr Ξ)` not finite or above `hold_std`, decided on the variance
        let var_xy = xi.trace().max(0.0);
        if var_xy == f64::INFINITY || var_xy > prm.hold_var_bound {
            return Command::stop(PlanStatus::Holding, k);
        }
        self.k += 1;
        let (v_goal, g_goal) = potential::goal(p, prm.goal);
        let (v_tilde, g_tilde) = self.params.v_tilde(p);
        let mut a = alpha::alpha(&prm.alpha, k, &est.cov);
        // eq. (28) with Γ_{k+1}: the covariance predicted for the step that Γ_k's α takes
        if let (AlphaSchedule::Information { zeta }, AlphaInfoCovariance::Predicted) =
            (prm.alpha, prm.alpha_info_covariance)
            && !est.flags.contains(EstimateFlags::HEADING_UNKNOWN)
        {
            let grad_k = a * g_goal + g_tilde;
            let n = grad_k.norm();
            if n.is_finite() && n > 0.0 {
                let u = -grad_k / n;
                let gamma = self.choose_gamma(p, &xi, u);
                if let Some(next) = prm.predicted_gamma(est, u, gamma) {
                    a = zeta * alpha::information_trace(&next);
                }
            }
        }
        let grad = a * g_goal + g_tilde;
        let base = Command {
            twist: Twist::ZERO,
            status: PlanStatus::Moving,
            alpha: a,
            gamma: 0.0,
            v_goal,
            v_tilde,
            grad,
            step: k,
            saturated: false,
        };
        if est.flags.contains(EstimateFlags::HEADING_UNKNOWN) {
            let gamma = prm.gamma_max();
            return Command {
                twist: Twist::new(gamma / prm.ts, 0.0),
                status: PlanStatus::Probing,
                gamma,
                ..base
            };
        }
        let n = grad.norm();
        if !(n.is_finite() && n > 0.0) {
            // exactly at the equilibrium of V_tot: nothing to descend
            return base;
        }
        let u = -grad / n;
        let gamma = self.choose_gamma(p, &xi, u);
        // the world direction of the step, -∇V_tot: from the gradient, not from u, so that
        // it does not wait for the division
        let heading = unicycle::atan2(-grad.y, -grad.x);
        let (twist, sat) =
            unicycle::invert_polar(est.pose.theta, gamma, heading, prm.ts, prm.limits);
        Command {
            twist,
            gamma,
            saturated: sat.any(),
            ..base
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;
    use unicycle::Pose;

    fn launch(potential: &str, alpha: &str) -> LaunchFile {
        LaunchFile::from_toml_str(
            &format!(
                r#"
            anchors = [ {{ id = 1, x = 0.0, y = 0.0 }}, {{ id = 2, x = 10.0, y = 0.0 }},
                        {{ id = 3, x = 10.0, y = 10.0 }}, {{ id = 4, x = 0.0, y = 10.0 }} ]
            start = {{ x = 1.0, y = 1.0 }}
            goal = {{ x = 10.0, y = 10.0, tolerance = 0.2 }}
            [planner]
            potential = "{potential}"
            alpha = {alpha}
            "#
            ),
            "t.toml",
        )
        .unwrap()
    }

    fn est(x: f64, y: f64, theta: f64, var: f64) -> Estimate {
        let mut cov = Matrix3::from_diagonal_element(var);
        cov[(2, 2)] = 0.01;
        Estimate {
            pose: Pose::new(x, y, theta),
            cov,
            flags: EstimateFlags::POSITION_FIX,
            ranges_used: 4,
            ranges_rejected: 0,
        }
    }

    /// With constant α and exact positions, TM descent settles at the closed-form
    /// equilibrium `p* = ((m-1)a₁ + Σᵢ≥₂ aᵢ + α g) / (2(m-1) + α)` (processes/README.md's
    /// corrections).
    #[test]
    fn tm_equilibrium_with_constant_alpha_matches_the_closed_form() {
        let lf = launch("tm", "{ schedule = \"constant\", value = 3.0 }");
        let mut prm = PlannerParams::from_config(&lf);
        prm.set_goal_tolerance(1e-9);
        prm.max_steps = 100_000;
        prm.gamma_min = 1e-4;
        prm.limits.omega_max = 1e3;
        let mut planner = Planner::new(prm);
        let mut pose = Pose::new(1.0, 1.0, 0.0);
        let mut mean = Vector2::zeros();
        for k in 0..3000 {
            let c = planner.step(&est(pose.x, pose.y, pose.theta, 1e-4));
            pose = unicycle::step(pose, c.twist, prm.ts);
            if k >= 2000 {
                mean += Vector2::new(pose.x, pose.y) / 1000.0;
            }
        }
        let a: Vec<Vector2<f64>> = prm.anchor_positions().to_vec();
        let m = a.len() as f64;
        let alpha = 3.0;
        let g = prm.goal;
        let sum: Vector2<f64> = a[1..].iter().sum();
        let pstar = ((m - 1.0) * a[0] + sum + alpha * g) / (2.0 * (m - 1.0) + alpha);
        // the robot circles p* within one step, its mean position is p*
        let dist = (Vector2::new(pose.x, pose.y) - pstar).norm();
        assert!(dist < prm.gamma_max(), "ended {dist} m from p* = {pstar:?}");
        let mean_dist = (mean - pstar).norm();
        assert!(
            mean_dist < 0.01,
            "mean position {mean:?} is {mean_dist} m from p* = {pstar:?}"
        );
        // the gradient at p* vanishes
        let (_, gt) = potential::tm(pstar, &a);
        assert!((alpha * 2.0 * (pstar - g) + gt).norm() < 1e-9);
    }

    /// The structural fact behind Fig. 4: with a constant α the TM descent
    /// direction always points at p* (`∇V_tot = (2α + 4(m-1))(p - p*)`), so the closed-loop
    /// TM path with exact estimates is a straight line from the start to p*, for α from 1/30
    /// to 30, on two layouts, in both readings of σρ².
    #[test]
    fn the_tm_path_is_a_straight_line_to_p_star_for_constant_alpha() {
        let layouts = [
            // the paper's Fig. 4 scenario (launch/paper-fig4.toml's anchors, start, goal)
            (
                r#"anchors = [ { id = 1, x = 10.0, y = 6.0 }, { id = 2, x = 16.0, y = 12.0 },
                               { id = 3, x = 8.0, y = 15.0 } ]
                   start = { x = 2.0, y = 8.0 }
                   goal = { x = 12.0, y = 10.0 }"#,
                Vector2::new(2.0, 8.0),
            ),
            (
                r#"anchors = [ { id = 1, x = 0.0, y = 0.0 }, { id = 2, x = 10.0, y = 0.0 },
                               { id = 3, x = 10.0, y = 10.0 }, { id = 4, x = 0.0, y = 10.0 } ]
                   start = { x = 1.0, y = 1.0 }
                   goal = { x = 10.0, y = 10.0 }"#,
                Vector2::new(1.0, 1.0),
            ),
        ];
        let mut checked = 0;
        for (scene, start) in layouts {
            for alpha in [1.0 / 30.0, 0.3, 3.0, 30.0] {
                for reading in ["dropped", "kept"] {
                    let lf = LaunchFile::from_toml_str(
                        &format!(
                            "{scene}\n[noise]\nrange_std = 0.05\n[planner]\npotential = \"tm\"\n\
                             alpha = {{ schedule = \"constant\", value = {alpha} }}\n\
                             tm_range_variance = \"{reading}\"\nstop_at_goal = false\n\
                             max_steps = 3000\n"
                        ),
                        "t.toml",
                    )
                    .unwrap();
                    let prm = PlannerParams::from_config(&lf);
                    let a = prm.anchor_positions().to_vec();
                    let w = if reading == "kept" {
                        0.05f64 * 0.05
                    } else {
                        1.0
                    };
                    let mf = a.len() as f64;
                    let sum: Vector2<f64> = a[1..].iter().sum();
                    let pstar = (w * ((mf - 1.0) * a[0] + sum) + alpha * prm.goal)
                        / (w * 2.0 * (mf - 1.0) + alpha);
                    let dir = (pstar - start).normalize();
                    let mut pose = Pose::new(start.x, start.y, dir.y.atan2(dir.x));
                    let mut planner = Planner::new(prm);
                    let mut worst = 0.0f64;
                    let mut arrived = false;
                    for _ in 0..3000 {
                        let q = Vector2::new(pose.x, pose.y);
                        if (q - pstar).norm() < 2.0 * prm.gamma_max() {
                            arrived = true;
                            break;
                        }
                        let off = (q - start).perp(&dir).abs();
                        worst = worst.max(off);
                        let c = planner.step(&est(pose.x, pose.y, pose.theta, 1e-4));
                        assert_eq!(c.status, PlanStatus::Moving);
                        pose = unicycle::step(pose, c.twist, prm.ts);
                    }
                    assert!(
                        arrived,
                        "α = {alpha} {reading}: never reached p* = {pstar:?}"
                    );
                    assert!(
                        worst < 0.01,
                        "α = {alpha} {reading}: the path strays {worst} m from the line to p*"
                    );
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 16);
    }

    #[test]
    fn kept_multiplies_the_tm_potential_and_its_gradient_by_the_range_variance() {
        let text = |reading: &str| {
            format!(
                r#"
            anchors = [ {{ id = 1, x = 0.0, y = 0.0 }}, {{ id = 2, x = 10.0, y = 0.0 }},
                        {{ id = 3, x = 10.0, y = 10.0 }}, {{ id = 4, x = 0.0, y = 10.0 }} ]
            start = {{ x = 1.0, y = 1.0 }}
            goal = {{ x = 10.0, y = 10.0 }}
            noise = {{ range_std = 0.3 }}
            [planner]
            alpha = {{ schedule = "constant", value = 2.0 }}
            tm_range_variance = "{reading}"
            "#
            )
        };
        let dropped = PlannerParams::from_config(
            &LaunchFile::from_toml_str(&text("dropped"), "t.toml").unwrap(),
        );
        let kept = PlannerParams::from_config(
            &LaunchFile::from_toml_str(&text("kept"), "t.toml").unwrap(),
        );
        let p = Vector2::new(2.0, 3.0);
        let (v0, g0) = dropped.v_tilde(p);
        let (v1, g1) = kept.v_tilde(p);
        assert!((v1 - 0.09 * v0).abs() < 1e-12 * v0 && (g1 - 0.09 * g0).norm() < 1e-12 * g0.norm());
        // the command descends α ∇V_goal + σρ² ∇Ṽ_TM: the goal weighs 1/σρ² more
        let e = est(2.0, 3.0, 0.7, 1e-3);
        let c0 = Planner::new(dropped).step(&e);
        let c1 = Planner::new(kept).step(&e);
        let gg = potential::goal(p, kept.goal).1;
        assert!((c1.grad - (2.0 * gg + g1)).norm() < 1e-12 * c1.grad.norm());
        assert!((c0.grad - (2.0 * gg + g0)).norm() < 1e-12 * c0.grad.norm());
        assert_eq!(c1.v_tilde, v1);
        let to_goal = (kept.goal - p).normalize();
        assert!((-c1.grad).normalize().dot(&to_goal) > (-c0.grad).normalize().dot(&to_goal));
    }

    #[test]
    fn without_stop_at_goal_it_runs_to_the_step_limit() {
        let mut lf = launch("tm", "{ schedule = \"constant\", value = 30.0 }");
        lf.planner.stop_at_goal = false;
        lf.planner.max_steps = 3;
        let mut planner = Planner::new(PlannerParams::from_config(&lf));
        // on the goal itself, and near it: it keeps descending
        for (x, y) in [(10.0, 10.0), (9.9, 9.9), (9.95, 10.0)] {
            let c = planner.step(&est(x, y, 0.0, 1e-4));
            assert_eq!(c.status, PlanStatus::Moving, "at ({x}, {y})");
        }
        assert_eq!(
            planner.step(&est(10.0, 10.0, 0.0, 1e-4)).status,
            PlanStatus::StepLimit
        );
    }

    fn exact_sweep(lf: &LaunchFile, p: Vector2<f64>) -> obf_estimator::RangeSet {
        let mut rs = obf_estimator::RangeSet::new();
        for a in &lf.anchors {
            let q = nalgebra::Vector3::new(a.x, a.y, a.z);
            let z = (nalgebra::Vector3::new(p.x, p.y, 0.0) - q).norm();
            rs.push(obf_estimator::Range::new(q, z, lf.noise.range_std.powi(2)));
        }
        rs
    }

    /// The predicted Γ_{k+1} is the ObF's own Γ after that step (exact ranges), in both
    /// heading modes.
    #[test]
    fn predicted_gamma_is_what_the_obf_reports_after_the_step() {
        use obf_estimator::{Estimator, EstimatorParams, Obf, Odometry};
        for heading in ["chord", "fused"] {
            let mut lf = launch("tm", "{ schedule = \"information\", zeta = 0.05 }");
            lf.noise.range_std = 0.3;
            lf.noise.omega_std = 0.06;
            lf.estimator.heading = if heading == "chord" {
                HeadingMode::Chord
            } else {
                HeadingMode::Fused
            };
            let prm = PlannerParams::from_config(&lf);
            let mut obf = Obf::new(EstimatorParams::from_config(&lf));
            let odo = Odometry::new(Twist::new(1.0, 0.2), prm.ts);
            let mut e = Estimate::none();
            for p in [
                Vector2::new(3.0, 3.0),
                Vector2::new(3.1, 3.05),
                Vector2::new(3.2, 3.08),
            ] {
                e = obf.update(&exact_sweep(&lf, p), odo);
            }
            for (angle, gamma) in [(0.3f64, 0.1), (2.0, 0.05), (-1.2, 0.2)] {
                let u = Vector2::new(angle.cos(), angle.sin());
                let want = obf
                    .clone()
                    .update(&exact_sweep(&lf, e.position() + gamma * u), odo)
                    .cov;
                let got = prm.predicted_gamma(&e, u, gamma).unwrap();
                let err = (got - want).abs().max() / want.abs().max();
                assert!(err < 1e-9, "{heading}, {angle}: {got} vs {want}");
            }
        }
    }

    #[test]
    fn predicted_alpha_reads_the_gamma_of_the_next_step() {
        let mut lf = launch("tm", "{ schedule = \"information\", zeta = 0.05 }");
        lf.noise.range_std = 0.3;
        let current = PlannerParams::from_config(&lf);
        lf.planner.alpha_info_covariance = AlphaInfoCovariance::Predicted;
        let predicted = PlannerParams::from_config(&lf);
        let mut e = est(2.0, 3.0, 0.8, 0.02);
        e.cov[(2, 2)] = 0.05;
        let c0 = Planner::new(current).step(&e);
        let c1 = Planner::new(predicted).step(&e);
        assert!((c0.alpha - 0.05 * alpha::information_trace(&e.cov)).abs() < 1e-12);
        // the step Γ_k's α takes, and Γ_{k+1} predicted for it
        let u = -c0.grad / c0.grad.norm();
        let next = predicted.predicted_gamma(&e, u, c0.gamma).unwrap();
        let want = 0.05 * alpha::information_trace(&next);
        assert!(
            (c1.alpha - want).abs() <= 1e-12 * want,
            "{} vs {want}",
            c1.alpha
        );
        assert!((c1.alpha - c0.alpha).abs() > 1e-3 * c0.alpha);
        // and the step follows that α
        let gg = potential::goal(e.position(), predicted.goal).1;
        let gt = predicted.v_tilde(e.position()).1;
        assert!((c1.grad - (c1.alpha * gg + gt)).norm() < 1e-12 * c1.grad.norm());
    }

    #[test]
    fn stops_at_the_goal_and_at_the_step_limit() {
        let lf = launch("tm", "{ schedule = \"constant\", value = 30.0 }");
        let mut planner = Planner::new(PlannerParams::from_config(&lf));
        let c = planner.step(&est(9.9, 9.9, 0.0, 1e-4));
        assert_eq!(c.status, PlanStatus::Reached);
        assert_eq!(c.twist, Twist::ZERO);
        let mut prm = PlannerParams::from_config(&lf);
        prm.max_steps = 2;
        let mut planner = Planner::new(prm);
        assert_eq!(
            planner.step(&est(1.0, 1.0, 0.0, 1e-4)).status,
            PlanStatus::Moving
        );
        assert_eq!(
            planner.step(&est(1.0, 1.0, 0.0, 1e-4)).status,
            PlanStatus::Moving
        );
        assert_eq!(
            planner.step(&est(1.0, 1.0, 0.0, 1e-4)).status,
            PlanStatus::StepLimit
        );
    }

    #[test]
    fn holds_without_estimate_or_with_huge_uncertainty_and_probes_unknown_heading() {
        let lf = launch("gm", "{ schedule = \"information\", zeta = 0.05 }");
        let mut planner = Planner::new(PlannerParams::from_config(&lf));
        assert_eq!(planner.step(&Estimate::none()).status, PlanStatus::Holding);
        assert_eq!(
            planner.step(&est(1.0, 1.0, 0.0, 25.0)).status,
            PlanStatus::Holding
        );
        let mut e = est(1.0, 1.0, 0.0, 1e-4);
        e.flags.insert(EstimateFlags::HEADING_UNKNOWN);
        let c = planner.step(&e);
        assert_eq!(c.status, PlanStatus::Probing);
        assert_eq!(c.twist.omega, 0.0);
        assert!(c.twist.v > 0.0);
    }

    #[test]
    fn the_command_descends_v_tot_within_limits() {
        for pot in ["tm", "gm", "trace", "none"] {
            let lf = launch(pot, "{ schedule = \"exponential\", phi = 0.1, tau = 0.15 }");
            let prm = PlannerParams::from_config(&lf);
            // head roughly down the gradient so that no limit turns the step uphill
            let probe = Planner::new(prm).step(&est(2.0, 3.0, 0.0, 1e-3));
            let heading = (-probe.grad.y).atan2(-probe.grad.x) + 0.1;
            let mut planner = Planner::new(prm);
            let e = est(2.0, 3.0, heading, 1e-3);
            let c = planner.step(&e);
            assert_eq!(c.status, PlanStatus::Moving, "{pot}");
            assert!(c.twist.v <= prm.limits.v_max && c.twist.omega.abs() <= prm.limits.omega_max);
            assert!(c.gamma >= prm.gamma_min && c.gamma <= prm.gamma_max() + 1e-12);
            let next = unicycle::step(e.pose, c.twist, prm.ts);
            let moved = Vector2::new(next.x - e.pose.x, next.y - e.pose.y);
            assert!(moved.dot(&c.grad) < 0.0, "{pot}: the step must go downhill");
        }
    }

    #[test]
    fn the_square_bounds_decide_as_the_square_roots_do() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let mut hs: Vec<f64> = vec![0.0, 1e-300, 1e-9, 0.2, 2.0, 1.0, 3.0, 1e150, f64::MAX];
        hs.extend(
            (0..2000).map(|_| rng.random_range(0.0..4.0) * 10f64.powi(rng.random_range(-12..6))),
        );
        for h in hs {
            let b = sqrt_at_most(h);
            assert!(b.sqrt() <= h && b.next_up().sqrt() > h, "{h}: {b}");
            // around the bound, and anywhere
            let mut x = b;
            for _ in 0..8 {
                x = x.next_down();
            }
            for _ in 0..16 {
                // the planner compares `max(Tr Ξ, 0)`: no negative x
                if x >= 0.0 {
                    assert_eq!(x.sqrt() <= h, x <= b, "{h}: {x}");
                }
                x = x.next_up();
            }
            for _ in 0..50 {
                let x = rng.random_range(0.0..2.0) * h * h;
                assert_eq!(x.sqrt() <= h, x <= b, "{h}: {x}");
            }
        }
        assert_eq!(sqrt_at_most(f64::INFINITY), f64::INFINITY);
        // no x ≥ 0 has a root at most a negative h
        for x in [0.0f64, 1e-300, 4.0] {
            assert_eq!(x.sqrt() <= -0.5, x <= sqrt_at_most(-0.5), "{x}");
        }
        // the planner's own decisions: holding, and at the goal
        let lf = launch("tm", "{ schedule = \"constant\", value = 30.0 }");
        let mut prm = PlannerParams::from_config(&lf);
        prm.set_hold_std(0.3);
        prm.set_goal_tolerance(0.25);
        assert_eq!((prm.hold_std(), prm.goal_tolerance()), (0.3, 0.25));
        let mut planner = Planner::new(prm);
        // Tr Ξ = var (halving and adding back are exact)
        let at = |x: f64, y: f64, var: f64| est(x, y, 0.3, var / 2.0);
        let hold = sqrt_at_most(0.3);
        assert_eq!(
            planner.step(&at(2.0, 2.0, hold.next_up())).status,
            PlanStatus::Holding
        );
        assert_eq!(
            planner.step(&at(2.0, 2.0, f64::INFINITY)).status,
            PlanStatus::Holding
        );
        assert_eq!(planner.step(&at(2.0, 2.0, 0.01)).status, PlanStatus::Moving);
        assert_eq!(
            planner.step(&at(10.0, 9.8, 0.01)).status,
            PlanStatus::Reached
        );
        assert_eq!(
            planner.step(&at(10.0, 9.7, 0.01)).status,
            PlanStatus::Moving
        );
    }

    #[test]
    fn the_heading_floor_is_below_every_computed_heading_term_and_changes_no_gamma() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut decided = 0;
        for case in 0..4000 {
            let lf = launch(
                if case % 2 == 0 { "tm" } else { "trace" },
                "{ schedule = \"constant\", value = 30.0 }",
            );
            let mut prm = PlannerParams::from_config(&lf);
            // random layouts, nearly collinear ones included, and range variances
            let m = rng.random_range(3..=6);
            let var = 10f64.powi(rng.random_range(-4..1));
            let anchors: Vec<PlanarRange> = (0..m)
                .map(|_| {
                    let x = rng.random_range(-2.0..12.0);
                    let y = if case % 5 == 0 {
                        0.3 * x + rng.random_range(-1e-6..1e-6)
                    } else {
                        rng.random_range(-2.0..12.0)
                    };
                    PlanarRange::new(Vector2::new(x, y), 0.0, var)
                })
                .collect();
            prm.geometry = FixGeometry::new(&anchors);
            prm.gamma_min = rng.random_range(0.001..0.05);
            prm.limits.v_max = rng.random_range(0.5..3.0);
            let planner = Planner::new(prm);
            let p = Vector2::new(rng.random_range(-2.0..12.0), rng.random_range(-2.0..12.0));
            let a: f64 = rng.random_range(-4.0..4.0);
            let u = Vector2::new(a.cos(), a.sin());
            let s = 10f64.powi(rng.random_range(-6..1));
            let (x0, x1, x2): (f64, f64, f64) = (
                rng.random_range(0.1..1.0),
                rng.random_range(-0.9..0.9),
                rng.random_range(0.1..1.0),
            );
            let off = x1 * (x0 * x2).sqrt();
            let xi_k = Matrix2::new(x0, off, off, x2) * s;
            if let Some(floor) = heading_floor(u, &xi_k) {
                for _ in 0..20 {
                    let g = rng.random_range(prm.gamma_min..prm.gamma_max());
                    if let Some(xi) = prm.xi_at(p + g * u) {
                        let f = heading_variance_term(u, &xi_k, &xi, g);
                        assert!(floor / (g * g) <= f, "case {case}: {floor} / {g}² > {f}");
                        decided += 1;
                    }
                }
            }
            // as it was before the interior points could be decided by the floor
            let want = planner.choose_gamma_with(p, &xi_k, u, false);
            assert_eq!(
                planner.choose_gamma(p, &xi_k, u).to_bits(),
                want.to_bits(),
                "case {case}"
            );
        }
        assert!(decided > 10_000, "{decided}");
    }

    #[test]
    fn gamma_usually_takes_the_upper_bound() {
        let lf = launch("tm", "{ schedule = \"constant\", value = 30.0 }");
        let prm = PlannerParams::from_config(&lf);
        let planner = Planner::new(prm);
        let xi = Matrix2::from_diagonal_element(0.0025);
        let g = planner.choose_gamma(Vector2::new(4.0, 4.0), &xi, Vector2::new(0.6, 0.8));
        assert!((g - prm.gamma_max()).abs() < 1e-12);
    }
}
