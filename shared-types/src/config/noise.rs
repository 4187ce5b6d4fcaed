//! The `[noise]` section: the sensors' noise, which the simulated sensors draw and the
//! estimators weight by.

use serde::{Deserialize, Serialize};

/// Sensor noise, used by the simulated sensors and by the estimators' weights.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NoiseConfig {
    /// Standard deviation of a UWB range, σρ, m.
    pub range_std: f64,
    /// Standard deviation of the measured forward speed, σv, m/s.
    pub v_std: f64,
    /// Standard deviation of the measured turn rate, σω, rad/s.
    pub omega_std: f64,
    /// Simulation only: probability that a range is a non-line-of-sight outlier.
    pub nlos_probability: f64,
    /// Simulation only: an outlier adds a positive error drawn uniformly from `[0, nlos_max]`, m.
    pub nlos_max: f64,
    /// Simulation only: a stretch of simulated time in which no range is taken (a radio
    /// shadow, a tag that stalls), so that the estimator dead-reckons and the planner's
    /// degraded streak (`pipeline.max_degraded_estimates`) holds the robot: the same stretch
    /// in `uwbnav simulate`, the campaigns and the pipeline's simulated uwb-reader.
    pub range_outage: Option<RangeOutage>,
}

/// `[noise] range_outage = { start = .., duration = .. }`: no range is taken at a time `t`
/// (s of simulated time from the run's start) with `start <= t < start + duration`. The
/// simulated sensors' schedule (`robot_sim::schedule::RangeSchedule`) decides it, on the
/// ranges' stamps in nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RangeOutage {
    /// When the outage begins, s.
    pub start: f64,
    /// How long it lasts, s.
    pub duration: f64,
}

impl Default for NoiseConfig {
    fn default() -> Self {
        Self {
            range_std: 0.05,
            v_std: 0.01,
            omega_std: 0.01,
            nlos_probability: 0.0,
            nlos_max: 1.0,
            range_outage: None,
        }
    }
}
