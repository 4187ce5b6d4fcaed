//! The `[rates]` section: the sampling period of the pipeline and the UWB ranging slots, and
//! whether the anchors of a period are ranged at once or one per slot.

use serde::{Deserialize, Serialize};

/// How the ranges of one estimation period are taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RangingMode {
    /// All anchors ranged at the same instant, once per `ts` (the paper's simulations).
    #[default]
    Simultaneous,
    /// One anchor per `uwb_slot`, round robin (the paper's DWM1001 experiments, Section V):
    /// the ranges of one sweep are taken at different positions of a moving robot.
    Tdma,
}

/// Rates of the pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RatesConfig {
    /// Sampling period of odometry, estimator and planner, Ts, s (the paper: 0.1).
    pub ts: f64,
    /// Length of one UWB ranging slot, s (the paper's devices: 0.025).
    pub uwb_slot: f64,
    /// Simultaneous ranging or one anchor per slot.
    pub ranging: RangingMode,
}

impl Default for RatesConfig {
    fn default() -> Self {
        Self {
            ts: 0.1,
            uwb_slot: 0.025,
            ranging: RangingMode::default(),
        }
    }
}
