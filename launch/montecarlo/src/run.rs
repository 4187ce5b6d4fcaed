//! The outcome of one run ([`RunResult`]).
//!
//! Why a file of its own: both closed loops produce it, the scalar one of [`crate::engine`]
//! and the SIMD lanes of [`crate::lanes`], and [`crate::stats`] reduces it; with it here they
//! all depend on it and not on each other (the engine calls the lanes and the statistics).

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
