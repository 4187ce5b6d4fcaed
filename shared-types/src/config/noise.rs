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
}

impl Default for NoiseConfig {
    fn default() -> Self {
        Self {
            range_std: 0.05,
            v_std: 0.01,
            omega_std: 0.01,
            nlos_probability: 0.0,
            nlos_max: 1.0,
        }
    }
}
