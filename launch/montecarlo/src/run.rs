//! One run and its outcome ([`RunResult`]): the scalar loop ([`simulate_with`]).
//!
//! Why a file of its own: both closed loops produce a run's result, the scalar one here and
//! the SIMD lanes of [`crate::lanes`] (which also fall back to the scalar loop for a run that
//! leaves their path), and [`crate::stats`] reduces it; with it here they all depend on it
//! and not on each other (the engine calls the lanes, the scalar loop and the statistics).

use apf_planner::PlanStatus;
use obf_estimator::EstimateFlags;
use robot_sim::rng::run_rng;
use robot_sim::{ClosedLoop, Noise};
use unicycle::wrap_angle;
use uwbnav_types::LaunchFile;

use crate::graph::CostModel;

/// The outcome of one run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunResult {
    /// The planner stopped at the goal.
    pub reached: bool,
    /// Planner steps.
    pub steps: u32,
    /// True distance from the goal at the end, m.
    pub final_error: f64,
    /// RMS position error over the run, m.
    pub rmse_xy: f64,
    /// RMS heading error over the steps with a known heading, rad.
    pub rmse_theta: f64,
    /// Largest `sqrt(Tr Ξ)` along the path, m.
    pub max_std_xy: f64,
    /// Largest `sqrt(Γxx)` along the path, m.
    pub max_std_x: f64,
    /// Largest `sqrt(Γyy)` along the path, m.
    pub max_std_y: f64,
    /// Largest `sqrt(Γθθ)` over the steps with a known heading, rad.
    pub max_std_theta: f64,
    /// `sqrt(Tr Ξ)` of the last estimate, m.
    pub final_std_xy: f64,
    /// `sqrt(Γθθ)` of the last estimate, rad (NaN while the heading is unknown).
    pub final_std_theta: f64,
    /// Length of the true path, m.
    pub path_length: f64,
    /// The reference's cost of the true path, `∫ Tr Ξ ds` closed to the goal
    /// ([`CostModel::path_cost`](crate::graph::CostModel::path_cost)); NaN without a reference.
    pub path_cost: f64,
}

/// Run `r` of a launch file with the campaign seed; `cost` evaluates the path's cost for the
/// optimal reference; `path` (if given) receives the true positions.
pub fn simulate(
    lf: &LaunchFile,
    seed: u64,
    r: u64,
    cost: Option<&CostModel>,
    path: Option<&mut Vec<nalgebra::Vector2<f64>>>,
) -> RunResult {
    simulate_with(&ClosedLoop::new(lf), &mut run_rng(seed, r), cost, path)
}

/// [`simulate`] on a prepared closed loop with the random numbers of `noise` (the stream
/// `run_rng(seed, r)`, or a [`NoiseTape`] of it: the same result bit for bit).
pub fn simulate_with<N: Noise>(
    cl: &ClosedLoop,
    noise: &mut N,
    cost: Option<&CostModel>,
    mut path: Option<&mut Vec<nalgebra::Vector2<f64>>>,
) -> RunResult {
    let mut out = RunResult::default();
    let mut cost_sum = 0.0;
    let mut prev: Option<nalgebra::Vector2<f64>> = None;
    let mut path_len = 0.0;
    // what SummaryAccumulator adds up, in the same order (its path length, which a run
    // result does not use, is left out)
    let (mut n_xy, mut se_xy, mut n_theta, mut se_theta) = (0u32, 0.0, 0u32, 0.0);
    // Tr Ξ, Γxx, Γyy, Γθθ
    let mut max_var = [0.0f64; 4];
    let last = cl.run(noise, |rec| {
        let p = nalgebra::Vector2::new(rec.truth.x, rec.truth.y);
        if let Some(q) = prev {
            path_len += (p - q).norm();
            if let Some(c) = cost {
                cost_sum += c.segment(q, p);
            }
        }
        prev = Some(p);
        if let Some(v) = path.as_deref_mut() {
            v.push(p);
        }
        let e = &rec.estimate;
        if e.is_valid() {
            n_xy += 1;
            se_xy += (e.pose.x - rec.truth.x).powi(2) + (e.pose.y - rec.truth.y).powi(2);
            // largest variances; their square roots are taken once at the end (the square
            // root is monotonic and correctly rounded: the root of the largest is the
            // largest root, bit for bit)
            max_var[0] = max_var[0].max(e.xi().trace().max(0.0));
            let heading_known = !e.flags.contains(EstimateFlags::HEADING_UNKNOWN);
            if heading_known {
                n_theta += 1;
                se_theta += wrap_angle(e.pose.theta - rec.truth.theta).powi(2);
            }
            max_var[1] = max_var[1].max(e.cov[(0, 0)].max(0.0));
            max_var[2] = max_var[2].max(e.cov[(1, 1)].max(0.0));
            if heading_known {
                max_var[3] = max_var[3].max(e.cov[(2, 2)].max(0.0));
            }
        }
    });
    let [max_std, max_x, max_y, max_theta] = max_var.map(f64::sqrt);
    (out.max_std_x, out.max_std_y, out.max_std_theta) = (max_x, max_y, max_theta);
    let goal = cl.planner_params().goal;
    let end = nalgebra::Vector2::new(last.truth.x, last.truth.y);
    out.reached = last.command.status == PlanStatus::Reached;
    out.steps = last.k;
    out.final_error = (end - goal).norm();
    out.rmse_xy = if n_xy == 0 {
        f64::NAN
    } else {
        (se_xy / n_xy as f64).sqrt()
    };
    out.rmse_theta = if n_theta == 0 {
        f64::NAN
    } else {
        (se_theta / n_theta as f64).sqrt()
    };
    out.max_std_xy = max_std;
    let e = &last.estimate;
    out.final_std_xy = if e.is_valid() {
        e.xi().trace().max(0.0).sqrt()
    } else {
        f64::NAN
    };
    out.final_std_theta = if e.is_valid() && !e.flags.contains(EstimateFlags::HEADING_UNKNOWN) {
        e.cov[(2, 2)].max(0.0).sqrt()
    } else {
        f64::NAN
    };
    out.path_length = path_len;
    out.path_cost = match cost {
        Some(c) => cost_sum + c.segment(end, goal),
        None => f64::NAN,
    };
    out
}
