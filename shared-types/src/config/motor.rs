//! The `[motor]` section: the motor-driver's safety layer (command watchdog, wheel speed and
//! acceleration limits), independent of the planner.

use serde::{Deserialize, Serialize};

/// The motor-driver's safety layer (`[motor]`), independent of the planner.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotorConfig {
    /// No fresh planner command for this long: wheels to zero, s (default 2 Ts).
    pub command_timeout: Option<f64>,
    /// The fastest a wheel is driven, m/s: faster commands are scaled down, both wheels by
    /// the same factor (the path's curvature is kept).
    pub max_wheel_speed: f64,
    /// The fastest a wheel's commanded speed changes, m/s² (stops are immediate).
    pub max_wheel_accel: f64,
}

impl Default for MotorConfig {
    fn default() -> Self {
        Self {
            command_timeout: None,
            max_wheel_speed: 1.0,
            max_wheel_accel: 3.0,
        }
    }
}
