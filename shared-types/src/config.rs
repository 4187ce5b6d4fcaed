//! The launch file: one TOML document that describes a scenario (anchors, start, goal, noise,
//! rates), how the robot plans (potential, α schedule, limits) and estimates (ObF or EKF).
//!
//! Every command and every process reads the same file through [`LaunchFile::from_path`] or
//! [`LaunchFile::from_toml_str`]. Both parse strictly (unknown keys are errors, so a typo never
//! silently falls back to a default) and then [`LaunchFile::validate`] checks the values. Every
//! error names the file, the key (a dotted path such as `anchors[2].x` or `noise.range_std`)
//! and what was expected.
//!
//! Defaults: a key a section leaves out takes the value of the section's `Default` (the
//! section struct is `#[serde(default)]`), so the parser and `Default` cannot disagree.
//!
//! Sources: `[uwb]` and `[encoder]` say where the measurements come from: simulated from
//! robot-sim's ground truth (`sim`, the default, so every scenario file stays valid) or real
//! devices on serial ports (`dwm1001`, `serial`), with the port settings and, for the encoders,
//! the wheel geometry in `[robot]`. Both are simulated or both are real: the simulated sensors
//! need the simulated robot.
//!
//! Units: metres, seconds, radians, everywhere. The anchor coordinates of the paper's figures
//! are not in the paper; each shipped file states the ones it chose.
//!
//! Bounds: every numeric key has physical bounds ([`BOUNDS`], one table): what an indoor robot
//! could ever plausibly use, generous but finite, so that an absurd value, NaN or an infinity
//! is refused before anything runs, naming the key and the bound: "x.toml: key
//! `planner.v_max`: 1e308 is out of bounds: expected 0 < v_max ≤ 10 m/s". Identifiers
//! (`seed`, `anchors[i].id`) have none. `anchors[i]` stands for every anchor,
//! `fence.polygon[i]` for every vertex of the fence polygon,
//! `pipeline.<process>` for every process section (`robot_sim`, `uwb_reader`,
//! `encoder_reader`, `obf_estimator`, `apf_planner`, `recorder`). Then the values are checked
//! against one another: anchors distinct and not collinear ([`AnchorSpread`]), a sweep of
//! ranges within `rates.ts`, `gamma_min ≤ v_max · ts`, `sim_step` dividing the periods, the
//! devices of real sources, a fence polygon simple and holding the start and the goal. The
//! conditions of a Monte Carlo campaign are launch files too: its overrides have the same
//! bounds.
//!
//! The fence (`[fence]`, [`FenceConfig`], on for every file unless `enabled = false`): the
//! operating area is the convex hull of the anchors, the start and the goal grown by `margin`
//! ([`DEFAULT_FENCE_MARGIN`], 3 m), or an explicit `polygon`; the planner holds the robot while
//! its estimate is outside it, or while the estimator's χ² test of the range residuals over
//! `window` epochs fails at `significance` ([`LaunchFile::fence`] builds the area,
//! [`crate::geometry`] measures it). The start and the goal are in the default hull because
//! the file says the robot is at one and must reach the other: the default mission
//! (`hall-40m.toml`) and the paper's Fig. 4 start 7 m outside their anchors' hull.
//!
//! | key | bound | |
//! | --- | --- | --- |
//! | `anchors[i].x` | -10000 ≤ x ≤ 10000 m | any building ([`MAX_COORDINATE`]) |
//! | `anchors[i].y` | -10000 ≤ y ≤ 10000 m |  |
//! | `anchors[i].z` | -10000 ≤ z ≤ 10000 m |  |
//! | `anchors[i].bias` | -10 ≤ bias ≤ 10 m | a simulated range bias |
//! | `start.x` | -10000 ≤ x ≤ 10000 m |  |
//! | `start.y` | -10000 ≤ y ≤ 10000 m |  |
//! | `start.theta` | -100 ≤ theta ≤ 100 rad | any heading, written within a few turns |
//! | `goal.x` | -10000 ≤ x ≤ 10000 m |  |
//! | `goal.y` | -10000 ≤ y ≤ 10000 m |  |
//! | `goal.tolerance` | 0 < tolerance ≤ 100 m |  |
//! | `noise.range_std` | 0 < range_std ≤ 10 m | the estimator weights a range by 1/σρ² |
//! | `noise.v_std` | 0 ≤ v_std ≤ 10 m/s |  |
//! | `noise.omega_std` | 0 ≤ omega_std ≤ 10 rad/s |  |
//! | `noise.nlos_probability` | 0 ≤ nlos_probability ≤ 1 | a probability |
//! | `noise.nlos_max` | 0 ≤ nlos_max ≤ 100 m |  |
//! | `rates.ts` | 0.001 ≤ ts ≤ 10 s | 1 kHz to one step in 10 s |
//! | `rates.uwb_slot` | 0.0001 ≤ uwb_slot ≤ 10 s |  |
//! | `planner.alpha.value` | 0 < value ≤ 1e6 |  |
//! | `planner.alpha.phi` | 0 < phi ≤ 1e6 |  |
//! | `planner.alpha.tau` | 0 ≤ tau ≤ 1 | α grows by the factor 1 + τ every step |
//! | `planner.alpha.zeta` | 0 < zeta ≤ 1e6 |  |
//! | `planner.gamma_min` | 0 < gamma_min ≤ 10 m | also at most `v_max · ts` |
//! | `planner.v_max` | 0 < v_max ≤ 10 m/s | speeds: faster than any indoor robot |
//! | `planner.omega_max` | 0 < omega_max ≤ 50 rad/s | turn rates: 8 turns a second |
//! | `planner.max_steps` | 1 ≤ max_steps ≤ 1e8 | 116 days at 10 Hz |
//! | `estimator.max_range` | 0 < max_range ≤ 10000 m |  |
//! | `estimator.max_odometry_speed` | 0 < max_odometry_speed ≤ 10 m/s |  |
//! | `estimator.max_odometry_rate` | 0 < max_odometry_rate ≤ 50 rad/s |  |
//! | `estimator.gate_sigma` | 0 < gate_sigma ≤ 100 σ |  |
//! | `estimator.accel_std` | 0 < accel_std ≤ 100 m/s²/√Hz | the constant-velocity EKF's random acceleration |
//! | `robot.tag_height` | -10000 ≤ tag_height ≤ 10000 m |  |
//! | `robot.wheel_radius` | 0 < wheel_radius ≤ 10 m |  |
//! | `robot.wheel_base` | 0 < wheel_base ≤ 10 m |  |
//! | `robot.ticks_per_rev` | 1 ≤ ticks_per_rev ≤ 1e9 |  |
//! | `robot.max_wheel_speed` | 0 < max_wheel_speed ≤ 10 m/s |  |
//! | `uwb.baud` | 1 ≤ baud ≤ 1e8 Bd |  |
//! | `uwb.update_period` | 0.001 ≤ update_period ≤ 10 s |  |
//! | `uwb.reopen_interval` | 0.001 ≤ reopen_interval ≤ 3600 s |  |
//! | `encoder.baud` | 1 ≤ baud ≤ 1e8 Bd |  |
//! | `encoder.counter_bits` | 1 ≤ counter_bits ≤ 64 |  |
//! | `encoder.reopen_interval` | 0.001 ≤ reopen_interval ≤ 3600 s |  |
//! | `robot.base.baud` | 1 ≤ baud ≤ 1e8 Bd |  |
//! | `robot.base.reopen_interval` | 0.001 ≤ reopen_interval ≤ 3600 s |  |
//! | `robot.base.reply_timeout` | 0.001 ≤ reply_timeout ≤ 10 s |  |
//! | `robot.base.boot_timeout` | 0 ≤ boot_timeout ≤ 60 s | an Arduino's bootloader: 1-2 s |
//! | `motor.command_timeout` | 0.001 ≤ command_timeout ≤ 60 s | default 2 Ts |
//! | `motor.max_wheel_speed` | 0 < max_wheel_speed ≤ 10 m/s |  |
//! | `motor.max_wheel_accel` | 0 < max_wheel_accel ≤ 1000 m/s² |  |
//! | `hil.counter_start` | -2.147483648e9 ≤ counter_start ≤ 2.147483647e9 | the firmware's 32-bit counters |
//! | `hil.usb_latency_ms` | 0 ≤ usb_latency_ms ≤ 255 ms | an FTDI chip's latency timer goes to 255 ms |
//! | `hil.motor_time_constant` | 0 ≤ motor_time_constant ≤ 10 s | 0: the ideal PID |
//! | `hil.slip` | 0 ≤ slip ≤ 0.5 | the share of the counted motion the ground loses |
//! | `hil.torn_reads` | 0 ≤ torn_reads ≤ 1 | a probability per `e` reply |
//! | `hil.reset_s` | 0 ≤ reset_s ≤ 10 s | an Arduino's bootloader: 1-2 s |
//! | `ros2.depth` | 1 ≤ depth ≤ 10000 | rclcpp's default: 10 |
//! | `ros2.tf_depth` | 1 ≤ tf_depth ≤ 10000 | tf2's default: 100 |
//! | `ros2.max_stamp_skew` | 0 ≤ max_stamp_skew ≤ 3600 s | 0: any stamp (a simulator on its own clock) |
//! | `pipeline.deadline_tolerance` | 1 ≤ deadline_tolerance ≤ 1000 | below 1 all deadlines miss |
//! | `pipeline.max_degraded_estimates` | 0 ≤ max_degraded_estimates ≤ 10000 |  |
//! | `pipeline.sim_step` | 1e-5 ≤ sim_step ≤ 1 s | also divides `ts` and `uwb_slot` |
//! | `pipeline.<process>.priority` | 1 ≤ priority ≤ 99 | a SCHED_FIFO priority |
//! | `pipeline.<process>.cpu` | 0 ≤ cpu ≤ 1023 | a CPU of the kernel's CPU set |
//! | `pipeline.<process>.max_restarts` | 0 ≤ max_restarts ≤ 100 |  |
//! | `pipeline.<process>.restart_backoff_ms` | 0 ≤ restart_backoff_ms ≤ 60000 ms |  |
//! | `fence.margin` | 0 ≤ margin ≤ 1000 m | beyond the hull of the anchors, the start and the goal |
//! | `fence.polygon[i].x` | -10000 ≤ x ≤ 10000 m |  |
//! | `fence.polygon[i].y` | -10000 ≤ y ≤ 10000 m |  |
//! | `fence.window` | 1 ≤ window ≤ 100 | epochs of the χ² test |
//! | `fence.significance` | 1e-12 ≤ significance ≤ 0.1 | the χ² test's false-alarm probability per epoch |

use std::fmt;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::MAX_ANCHORS;
use crate::geometry::{self, Fence, Point};

/// A launch-file problem: which file, which key, what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read at all.
    #[error("{file}: cannot read the launch file: {reason}")]
    Read {
        /// The file.
        file: String,
        /// The operating system's reason.
        reason: String,
    },
    /// The file is not valid TOML, or a key has the wrong type or is unknown.
    #[error("{file}: {}{message}", key_prefix(.key))]
    Parse {
        /// The file.
        file: String,
        /// Dotted path of the offending key, when known.
        key: Option<String>,
        /// What the parser expected, with the line where it stopped.
        message: String,
    },
    /// A value is out of its range, or values contradict one another.
    #[error("{file}: key `{key}`: {message}")]
    Invalid {
        /// The file.
        file: String,
        /// Dotted path of the offending key.
        key: String,
        /// What is expected.
        message: String,
    },
}

fn key_prefix(key: &Option<String>) -> String {
    match key {
        Some(k) if !k.is_empty() && k != "." => format!("key `{k}`: "),
        _ => String::new(),
    }
}

impl ConfigError {
    /// The dotted key the error is about, if any.
    pub fn key(&self) -> Option<&str> {
        match self {
            ConfigError::Read { .. } => None,
            ConfigError::Parse { key, .. } => key.as_deref(),
            ConfigError::Invalid { key, .. } => Some(key),
        }
    }
}

/// One UWB anchor, fixed in the world frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnchorConfig {
    /// Identifier, as the UWB device reports it (unique within the file).
    pub id: u32,
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// Height, m. Ranges are projected onto the plane of the tag (`robot.tag_height`).
    #[serde(default)]
    pub z: f64,
    /// Simulation only: constant bias added to this anchor's simulated ranges, m.
    #[serde(default)]
    pub bias: f64,
}

impl AnchorConfig {
    /// The anchor's position `[x, y, z]`, m.
    pub fn position(&self) -> [f64; 3] {
        [self.x, self.y, self.z]
    }
}

/// Initial pose of the robot (the truth, in simulation; the estimator is not told it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartConfig {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// Heading, rad.
    #[serde(default)]
    pub theta: f64,
}

/// The goal position and when it counts as reached.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalConfig {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// The planner stops when its estimate is within this distance of the goal, m.
    #[serde(default = "default_goal_tolerance")]
    pub tolerance: f64,
}

fn default_goal_tolerance() -> f64 {
    0.3
}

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

/// The uncertainty potential Ṽ of eq. (14).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Potential {
    /// Trace minimisation, eqs. (15)-(18): the proxy Tr(N) (a paraboloid).
    #[default]
    Tm,
    /// GDOP minimisation, eqs. (23)-(26), with the corrected gradient (processes/README.md).
    Gm,
    /// The exact trace Tr(Ξ(p)) of eq. (9), differentiated in closed form.
    Trace,
    /// No uncertainty term: straight to the goal (the paper's "shortest-time" paths).
    None,
}

impl Potential {
    /// Parse the names used on command lines and in files.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "tm" => Some(Self::Tm),
            "gm" => Some(Self::Gm),
            "trace" => Some(Self::Trace),
            "none" => Some(Self::None),
            _ => None,
        }
    }
    /// The name used on command lines and in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Tm => "tm",
            Self::Gm => "gm",
            Self::Trace => "trace",
            Self::None => "none",
        }
    }
}

impl fmt::Display for Potential {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// How α of eq. (14) evolves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "schedule", rename_all = "kebab-case", deny_unknown_fields)]
pub enum AlphaSchedule {
    /// A constant α (Section IV-A uses 30).
    Constant {
        /// α.
        value: f64,
    },
    /// Eq. (27): α = φ (1 + τ)^k, k the step index (processes/README.md's corrections).
    Exponential {
        /// φ, the initial value.
        phi: f64,
        /// τ, the growth rate per step.
        tau: f64,
    },
    /// Eq. (28): α = ζ Tr(Γ⁻¹), which grows as the uncertainty falls. Tr mixes m⁻² and rad⁻²,
    /// as in the paper.
    Information {
        /// ζ.
        zeta: f64,
    },
}

impl Default for AlphaSchedule {
    fn default() -> Self {
        AlphaSchedule::Constant { value: 30.0 }
    }
}

/// The APF planner of Section III.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerConfig {
    /// The uncertainty potential.
    pub potential: Potential,
    /// The α schedule.
    pub alpha: AlphaSchedule,
    /// Smallest step length γ, m; γ is chosen in `[gamma_min, v_max · ts]` (eqs. 19-22).
    pub gamma_min: f64,
    /// Largest forward speed, m/s.
    pub v_max: f64,
    /// Largest turn rate, rad/s.
    pub omega_max: f64,
    /// The run stops, unreached, after this many planner steps.
    pub max_steps: u32,
    /// Whether σρ² stays in the TM potential (eq. 16) or is dropped (eqs. 17-18, the
    /// default). Only with `potential = "tm"`.
    pub tm_range_variance: TmRangeVariance,
    /// Stop with zero velocity once the estimate is within `goal.tolerance` of the goal (the
    /// default). `false`: run `max_steps` steps whatever the distance (a fixed-length run, as
    /// the final headings of the paper's Fig. 4 need).
    pub stop_at_goal: bool,
    /// Which Γ eq. (28) reads: the estimate's Γ_k (the default) or the Γ_{k+1} the step is
    /// predicted to reach, as the paper's text writes it. Only with the `information` α
    /// schedule.
    pub alpha_info_covariance: AlphaInfoCovariance,
}

/// Whether the TM potential keeps the range variance σρ² of eq. (16).
///
/// Eq. (16) writes `Tr(N) = σρ² ((m-1) z₁² + Σᵢ≥₂ zᵢ²)`; eqs. (17)-(18) drop σρ². α
/// multiplies `V_goal` only, so the reading decides what the paper's α, φ, τ, ζ mean: under
/// `kept` the same α weighs the goal 1/σρ² times more against Ṽ_TM (which is then in m²).
/// The paper's values are those of its text under either reading; it does not say which it
/// ran.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum TmRangeVariance {
    /// `Ṽ_TM = Tr(N)/σρ²`, eqs. (17)-(18) (the project's reading until issue 18).
    #[default]
    Dropped,
    /// `Ṽ_TM = Tr(N)`, in m⁴ (σρ², m², times squared distances), with the scenario's
    /// `noise.range_std`², as eq. (16) prints it.
    Kept,
}

impl TmRangeVariance {
    /// The name used in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Dropped => "dropped",
            Self::Kept => "kept",
        }
    }
}

/// The Γ that eq. (28), `α = ζ Tr(Γ⁻¹)`, reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum AlphaInfoCovariance {
    /// Γ_k, the covariance of the estimate the step starts from.
    #[default]
    Current,
    /// Γ_{k+1}: the covariance the ObF would give after the step that Γ_k's α chooses
    /// (Ξ at the predicted position, the heading of the launch file's `estimator.heading`
    /// over that step, eqs. 13 and 19).
    Predicted,
}

impl AlphaInfoCovariance {
    /// The name used in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Current => "current",
            Self::Predicted => "predicted",
        }
    }
}

/// A string naming one of `names` (`T::from_name`), with the same message listing them for
/// every wrong value (an unknown name, a number, a table), as [`WakeStrategy`]'s.
fn deserialize_named<'de, D: serde::Deserializer<'de>, T>(
    d: D,
    expected: &'static str,
    from_name: fn(&str) -> Option<T>,
) -> Result<T, D::Error> {
    struct V<T> {
        expected: &'static str,
        from_name: fn(&str) -> Option<T>,
    }
    impl<T> serde::de::Visitor<'_> for V<T> {
        type Value = T;
        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str(self.expected)
        }
        fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<T, E> {
            (self.from_name)(v)
                .ok_or_else(|| E::invalid_value(serde::de::Unexpected::Str(v), &self))
        }
    }
    d.deserialize_str(V {
        expected,
        from_name,
    })
}

impl<'de> Deserialize<'de> for TmRangeVariance {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        deserialize_named(d, "one of `dropped`, `kept`", |s| match s {
            "dropped" => Some(Self::Dropped),
            "kept" => Some(Self::Kept),
            _ => None,
        })
    }
}

impl<'de> Deserialize<'de> for AlphaInfoCovariance {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        deserialize_named(d, "one of `current`, `predicted`", |s| match s {
            "current" => Some(Self::Current),
            "predicted" => Some(Self::Predicted),
            _ => None,
        })
    }
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            potential: Potential::default(),
            alpha: AlphaSchedule::default(),
            gamma_min: 0.01,
            v_max: 1.0,
            omega_max: 3.0,
            max_steps: 1000,
            tm_range_variance: TmRangeVariance::default(),
            stop_at_goal: true,
            alpha_info_covariance: AlphaInfoCovariance::default(),
        }
    }
}

/// Which estimator runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum EstimatorKind {
    /// The observability-based filter, eqs. (5)-(13).
    #[default]
    Obf,
    /// The extended Kalman filter baseline (range-only updates, unicycle motion model).
    Ekf,
}

impl EstimatorKind {
    /// Parse the names used on command lines and in files.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "obf" => Some(Self::Obf),
            "ekf" => Some(Self::Ekf),
            _ => None,
        }
    }
    /// The name used on command lines and in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Obf => "obf",
            Self::Ekf => "ekf",
        }
    }
}

/// How the ObF obtains its heading.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum HeadingMode {
    /// The paper's heading: the chord of two consecutive position fixes, eq. (11), propagated
    /// with odometry, variance (12)/(19). Memoryless.
    Chord,
    /// The chord heading fused (inverse-variance, on the circle) with the previous heading
    /// propagated by odometry. Keeps the heading usable when the chord alone is noisy.
    #[default]
    Fused,
}

/// The estimator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EstimatorConfig {
    /// ObF or EKF.
    pub kind: EstimatorKind,
    /// ObF heading mode.
    pub heading: HeadingMode,
    /// Ranges above this are rejected as absurd, m.
    pub max_range: f64,
    /// Odometry faster than this is rejected as a spike (an encoder glitch), m/s.
    pub max_odometry_speed: f64,
    /// Odometry turning faster than this is rejected as a spike, rad/s.
    pub max_odometry_rate: f64,
    /// Align every range of a TDMA sweep to the sweep's epoch with the odometry between the
    /// two instants (on by default; off reproduces the paper's stacking of the ranges as if
    /// simultaneous, its Table II baseline). No effect on simultaneous ranging.
    pub align_tdma: bool,
    /// Innovation gate for outliers (NLOS), in standard deviations; absent: no gating.
    /// The ObF drops the range with the largest normalised residual of its own fix while that
    /// exceeds the gate and at least four ranges remain (no prior needed); the EKF skips a
    /// range whose normalised innovation exceeds it.
    pub gate_sigma: Option<f64>,
    /// Whether the estimators use wheel odometry. `none`: no process publishes `odom/wheel`
    /// (no encoder-reader runs), an epoch does not wait for odometry, and the EKF runs a
    /// constant-velocity model instead of the unicycle driven by odometry. `uwbnav import`
    /// writes `none` for data without odometry.
    pub odometry: OdometryUse,
    /// The constant-velocity EKF's white-noise acceleration (used with `odometry = "none"`):
    /// its power spectral density is `accel_std²` (m²/s³), so over one second the velocity
    /// random-walks by `accel_std` m/s. The default, 1, suits a walking person and a small
    /// robot (manoeuvres of about 1 m/s² at 1 m/s).
    pub accel_std: f64,
}

/// Whether the estimators use wheel odometry (`estimator.odometry`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum OdometryUse {
    /// Wheel odometry on `odom/wheel` (simulated, an encoder board, the motor board).
    #[default]
    Wheel,
    /// Ranges only: no odometry exists.
    None,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            kind: EstimatorKind::default(),
            heading: HeadingMode::default(),
            max_range: 200.0,
            max_odometry_speed: 5.0,
            max_odometry_rate: 10.0,
            align_tdma: true,
            gate_sigma: None,
            odometry: OdometryUse::default(),
            accel_std: 1.0,
        }
    }
}

/// The robot's physical description.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotConfig {
    /// Height of the UWB tag above the floor, m (the anchors' `z` share this reference).
    pub tag_height: f64,
    /// Wheel radius, m (needed by `encoder.source = "serial"`).
    pub wheel_radius: Option<f64>,
    /// Distance between the two drive wheels, m (needed by `encoder.source = "serial"`).
    pub wheel_base: Option<f64>,
    /// Encoder ticks per wheel revolution (needed by `encoder.source = "serial"`).
    pub ticks_per_rev: Option<f64>,
    /// Fastest plausible wheel speed, m/s: an encoder sample implying more is a spike and is
    /// rejected.
    pub max_wheel_speed: f64,
    /// The motor board (`[robot.base]`): with it, `uwbnav launch` runs the motor-driver
    /// process, which owns the board's serial port and turns the planner's commands into
    /// wheel speeds.
    pub base: Option<BaseConfig>,
}

/// The serial protocol of a motor board.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BaseProtocol {
    /// The ROSArduinoBridge firmware (`m <left> <right>` in ticks per PID frame, `e`, `r`;
    /// 57 600 Bd): the Arduino bases of the Pi Robot / HBRC lineage and of ROS 2's
    /// `diffdrive_arduino`.
    #[serde(rename = "rosarduinobridge")]
    RosArduinoBridge,
}

/// The motor board (`[robot.base]`), owned by the motor-driver process.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaseConfig {
    /// The board's protocol.
    pub protocol: BaseProtocol,
    /// Its serial device, e.g. `/dev/ttyUSB0` or a `/dev/serial/by-id/...` link; reopened by
    /// this path after an unplug. `{run_dir}` stands for the run's private directory.
    pub device: String,
    /// Baud rate (the firmware's `BAUDRATE`: 57 600).
    #[serde(default = "default_base_baud")]
    pub baud: u32,
    /// Seconds between attempts to reopen a lost device (or one that stopped answering).
    #[serde(default = "default_reopen_interval")]
    pub reopen_interval: f64,
    /// Longest wait for the board's reply to one command, s; a command unanswered so long is
    /// counted lost.
    #[serde(default = "default_reply_timeout")]
    pub reply_timeout: f64,
    /// How long a board that has just been opened may stay silent, s: an Arduino resets when
    /// its port is opened (DTR) and its bootloader answers nothing for 1-2 s. Until the board
    /// first answers, the motor-driver only probes it (`e`), never sends it a wheel command,
    /// and does not yet take its silence for a lost board.
    #[serde(default = "default_boot_timeout")]
    pub boot_timeout: f64,
}

fn default_base_baud() -> u32 {
    57_600
}
fn default_reply_timeout() -> f64 {
    0.05
}
fn default_boot_timeout() -> f64 {
    3.0
}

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

/// The type of the wheel commands on ROS 2 (`[ros2] cmd_vel_type`). A subscriber of the other
/// type silently never connects: nav2 on Jazzy takes `twist`, ros2_control's
/// diff_drive_controller on Jazzy takes `twist-stamped`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum CmdVelType {
    /// `geometry_msgs/Twist`.
    #[default]
    Twist,
    /// `geometry_msgs/TwistStamped` (stamped in ROS time, frame `base_frame`).
    TwistStamped,
}

/// The ROS 2 distribution of the robot (`[ros2] distro`), as far as the wire tells them apart:
/// the length of the GIDs in the graph's `ros_discovery_info`, 16 bytes since Iron, 24 in
/// Humble. A node of the other length is missing from `ros2 node list` (its entry does not
/// decode); the topics flow either way. ros2-client fixes the length when it is compiled, so
/// each distribution has its own binary: `ros2-bridge` (Jazzy, also Iron and Kilted) and
/// `ros2-bridge-humble`, built apart (`processes/ros2-bridge/README.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case", try_from = "String")]
pub enum RosDistro {
    /// Jazzy, and Iron, Kilted and Rolling (their names are taken for it): 16-byte GIDs.
    #[default]
    Jazzy,
    /// Humble (and Galactic, by name): 24-byte GIDs.
    Humble,
}

impl TryFrom<String> for RosDistro {
    type Error = String;

    fn try_from(name: String) -> Result<Self, String> {
        Self::from_name(&name).ok_or_else(|| {
            format!(
                "unknown ROS 2 distribution {name:?}: jazzy (iron, kilted and rolling are taken \
                 for it) or humble (galactic too)"
            )
        })
    }
}

impl RosDistro {
    /// The distribution a ROS 2 distribution's name (as `ROS_DISTRO` spells it) stands for
    /// on the wire; none for a name of neither length.
    pub fn from_name(name: &str) -> Option<Self> {
        match name.trim() {
            "jazzy" | "iron" | "kilted" | "rolling" => Some(Self::Jazzy),
            "humble" | "galactic" => Some(Self::Humble),
            _ => None,
        }
    }

    /// The length of a GID in `ros_discovery_info`, bytes.
    pub fn gid_length(self) -> usize {
        match self {
            Self::Jazzy => 16,
            Self::Humble => 24,
        }
    }

    /// The ros2-bridge binary that speaks this distribution's graph.
    pub fn bridge_binary(self) -> &'static str {
        match self {
            Self::Jazzy => "ros2-bridge",
            Self::Humble => "ros2-bridge-humble",
        }
    }

    /// Its name as ROS 2 spells it (`ROS_DISTRO`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Jazzy => "jazzy",
            Self::Humble => "humble",
        }
    }
}

/// A ROS 2 robot (`[ros2]`): the ros2-bridge process, the only one that speaks DDS, publishes
/// the estimate, `map -> odom` and the wheel commands on ROS 2 and brings the robot's
/// odometry (and, from a simulator, the ground truth) into the pipeline. Topic names are
/// ROS 2 names (absolute, or relative to `namespace`); the QoS is rclcpp's default
/// (reliable, volatile, keep last `depth`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Ros2Config {
    /// The robot's ROS 2 distribution: `jazzy` (`iron`, `kilted` and `rolling` are taken for
    /// it) or `humble` (`galactic` too).
    pub distro: RosDistro,
    /// The bridge's node name.
    pub node: String,
    /// Its namespace.
    pub namespace: String,
    /// The estimate (`geometry_msgs/PoseWithCovarianceStamped`, in `map_frame`).
    pub pose_topic: String,
    /// The transforms (`tf2_msgs/TFMessage`): `map_frame -> odom_frame`.
    pub tf_topic: String,
    /// The wheel commands.
    pub cmd_vel_topic: String,
    /// The robot's odometry (`nav_msgs/Odometry`, `odom_frame -> base_frame`).
    pub odom_topic: String,
    /// A simulator's ground truth (`nav_msgs/Odometry`, `map_frame -> base_frame`).
    pub ground_truth_topic: String,
    /// Take the simulator's ground truth as the pipeline's `sim/truth` (simulation only: the
    /// simulated tag ranges from it, the summary scores against it).
    pub ground_truth: bool,
    /// The map frame.
    pub map_frame: String,
    /// The odometry frame.
    pub odom_frame: String,
    /// The robot's base frame.
    pub base_frame: String,
    /// `twist` or `twist-stamped`.
    pub cmd_vel_type: CmdVelType,
    /// Publish `map -> odom` on `tf_topic` (off: robot_localization owns it).
    pub publish_tf: bool,
    /// The history depth of every topic but `/tf`.
    pub depth: u32,
    /// The history depth of `/tf`.
    pub tf_depth: u32,
    /// Refuse odometry and truth stamped farther than this from ROS time now, s (0: any stamp,
    /// for a simulator on its own clock).
    pub max_stamp_skew: f64,
}

/// The kinds of name `[ros2]` holds, and ROS 2's rules for each.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum RosName {
    /// An absolute topic: `/` then tokens joined by `/` (the bridge's namespace would
    /// otherwise be put before a relative one).
    Topic,
    /// `/`, or an absolute name as a topic.
    Namespace,
    /// One token.
    Node,
    /// A tf2 frame id: no whitespace, no leading `/` (tf2 refuses it).
    Frame,
}

impl RosName {
    /// Letters, digits and `_`, not starting with a digit: ROS 2's token.
    fn token(t: &str) -> Result<(), String> {
        match t.chars().next() {
            None => Err("an empty part (two '/' in a row, or one at the end)".into()),
            Some(c) if c.is_ascii_digit() => Err(format!("the part {t:?} starts with a digit")),
            _ if !t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') => Err(format!(
                "the part {t:?} has a character other than letters, digits and '_'"
            )),
            _ => Ok(()),
        }
    }

    fn check(self, name: &str) -> Result<(), String> {
        match self {
            Self::Node => Self::token(name),
            Self::Namespace if name == "/" => Ok(()),
            Self::Topic | Self::Namespace => match name.strip_prefix('/') {
                None => Err("not an absolute name: it must start with '/'".into()),
                Some(rest) => rest.split('/').try_for_each(Self::token),
            },
            Self::Frame if name.is_empty() => Err("empty".into()),
            Self::Frame if name.starts_with('/') => {
                Err("a frame id starts without '/' (tf2 refuses it)".into())
            }
            Self::Frame if name.chars().any(char::is_whitespace) => {
                Err("a frame id has no whitespace".into())
            }
            Self::Frame => Ok(()),
        }
    }
}

impl Default for Ros2Config {
    fn default() -> Self {
        Self {
            distro: RosDistro::Jazzy,
            node: "ros2_bridge".into(),
            namespace: "/uwbnav".into(),
            pose_topic: "/uwbnav/pose".into(),
            tf_topic: "/tf".into(),
            cmd_vel_topic: "/cmd_vel".into(),
            odom_topic: "/odom".into(),
            ground_truth_topic: "/ground_truth".into(),
            ground_truth: false,
            map_frame: "map".into(),
            odom_frame: "odom".into(),
            base_frame: "base_link".into(),
            cmd_vel_type: CmdVelType::Twist,
            publish_tf: true,
            depth: 10,
            tf_depth: 100,
            max_stamp_skew: 1.0,
        }
    }
}

/// Hardware in the loop (`[hil]`): `uwbnav launch` starts the fake-robot process first; it
/// owns the physics and creates pseudo-terminals at the devices of `[uwb]` and
/// `[robot.base]`, behind which it plays the DWM1001 tag and the ROSArduinoBridge board.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HilConfig {
    /// The fake board's encoder counters at power-on (a board that has run a while; near
    /// `i32::MAX` they wrap during the run, as the firmware's `long` counters do).
    pub counter_start: i64,
    /// The fake devices' bytes take their time on the wire, both ways, at their baud rates
    /// (8N1), as a UART's do (off: a pseudo-terminal carries them at once).
    pub baud_pacing: bool,
    /// The USB-serial adapters' latency timer, ms (0: none): what a device sends reaches the
    /// host this long after the first byte its adapter holds (an FTDI chip's default: 16 ms).
    pub usb_latency_ms: f64,
    /// The wheels' time constant behind the firmware's PID, s (0: the ideal PID, each wheel
    /// exactly at its target): first-order dynamics up to the full-PWM speed
    /// (`robot.max_wheel_speed`), coasting down when stopped.
    pub motor_time_constant: f64,
    /// The wheels slip (0: never): the ground moves `1 - slip` of what the encoders count,
    /// with noise of `slip` times each frame's motion.
    pub slip: f64,
    /// The probability that an `e` reply is torn (0: never): one byte of one counter is the
    /// previous read's, as when the encoder interrupt updates it while it is copied.
    pub torn_reads: f64,
    /// The board resets when its port is opened (off: it keeps running), as an Arduino does
    /// on DTR: for `reset_s` its bootloader answers nothing and drops what it receives, the
    /// wheels are unpowered, and then the firmware starts anew, its counters at 0.
    pub reset_on_open: bool,
    /// How long the reset board answers nothing, s (an Arduino bootloader's 1-2 s).
    pub reset_s: f64,
}

impl Default for HilConfig {
    fn default() -> Self {
        Self {
            counter_start: i64::from(i32::MAX) - 20_000,
            baud_pacing: false,
            usb_latency_ms: 0.0,
            motor_time_constant: 0.0,
            slip: 0.0,
            torn_reads: 0.0,
            reset_on_open: false,
            reset_s: 1.6,
        }
    }
}

impl Default for RobotConfig {
    fn default() -> Self {
        Self {
            tag_height: 0.0,
            wheel_radius: None,
            wheel_base: None,
            ticks_per_rev: None,
            max_wheel_speed: 2.0,
            base: None,
        }
    }
}

/// Where the UWB ranges come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum UwbSource {
    /// Simulated from robot-sim's ground truth with the launch file's noise.
    #[default]
    Sim,
    /// A Decawave/Qorvo DWM1001 tag on a serial port, in UART shell mode, `lec` stream.
    Dwm1001,
}

/// What to do with a range from an anchor the launch file does not list.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum UnknownAnchors {
    /// Count it (health, `rejected`) and drop it.
    #[default]
    Ignore,
    /// Use it, at the coordinates the device reports for that anchor.
    Device,
}

/// The UWB source of the pipeline's uwb-reader.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct UwbConfig {
    /// `sim` or `dwm1001`.
    pub source: UwbSource,
    /// The DWM1001's serial device (required with `dwm1001`), e.g. `/dev/ttyACM0` or a
    /// `/dev/serial/by-id/...` link. Reopened by this path after an unplug.
    pub device: Option<String>,
    /// Baud rate of the serial port (the DWM1001's UART: 115200).
    pub baud: u32,
    /// The tag's position update period, s: one `lec` line per period is expected; silence
    /// for this times `pipeline.deadline_tolerance` is a missed deadline. Default `rates.ts`.
    pub update_period: Option<f64>,
    /// Ranges of anchors the launch file does not list: `ignore` (counted) or `device`.
    pub unknown_anchors: UnknownAnchors,
    /// After every (re)open, wake the UART shell (`\r\r`) and start the stream (`lec\r`
    /// one second later). Off for a tag that already streams `lec` lines on its own.
    pub start_shell: bool,
    /// Seconds between attempts to reopen a lost device.
    pub reopen_interval: f64,
}

fn default_reopen_interval() -> f64 {
    0.5
}

impl Default for UwbConfig {
    fn default() -> Self {
        Self {
            source: UwbSource::default(),
            device: None,
            baud: 115_200,
            update_period: None,
            unknown_anchors: UnknownAnchors::default(),
            start_shell: true,
            reopen_interval: default_reopen_interval(),
        }
    }
}

/// Where the wheel odometry comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum EncoderSource {
    /// Simulated from robot-sim's ground truth with the launch file's noise.
    #[default]
    Sim,
    /// An encoder board on a serial port printing uwbnav's `ENC` lines.
    Serial,
    /// The motor board's own encoder counters (`[robot.base]`): the motor-driver, which owns
    /// that port, publishes the odometry; no encoder-reader runs.
    Base,
    /// A ROS 2 robot's own odometry (`[ros2]`, its `/odom`): the ros2-bridge publishes it; no
    /// encoder-reader runs.
    Ros2,
}

/// The odometry source of the pipeline's encoder-reader.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EncoderConfig {
    /// `sim`, `serial` or `base`.
    pub source: EncoderSource,
    /// The encoder board's serial device (required with `serial`), e.g. `/dev/ttyUSB0`.
    pub device: Option<String>,
    /// Baud rate.
    pub baud: u32,
    /// Width of the board's tick counters, bits (1-64): they wrap at `2^counter_bits`.
    pub counter_bits: u32,
    /// Seconds between attempts to reopen a lost device.
    pub reopen_interval: f64,
}

impl Default for EncoderConfig {
    fn default() -> Self {
        Self {
            source: EncoderSource::default(),
            device: None,
            baud: 115_200,
            counter_bits: 32,
            reopen_interval: default_reopen_interval(),
        }
    }
}

/// How a pipeline process waits for its next input (`[pipeline.<process>] wake`).
///
/// Why a choice: on a virtual machine a blocking wake-up costs tens of microseconds per hop
/// (the sleeping vCPU is slow to come back), which is most of the pipeline's latency; busy
/// polling removes it at the price of a core; predicting when the next sample is due (the
/// rates are in the launch file) removes most of it for a few percent of a core. The process
/// shell (`uwbnav-node`) implements all three once, with the same deadline monitoring.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum WakeStrategy {
    /// Block on the iceoryx2 WaitSet until a publisher's notification wakes the process.
    #[default]
    Event,
    /// Busy-poll the subscribers' queues in shared memory (yielding the CPU to any other
    /// runnable task between polls); no system call on the data path.
    Spin,
    /// Sleep until shortly before the next sample is due (from the stream's period divided
    /// by the time scale and the last sample's publication), then poll briefly; fall back to
    /// the event when the sample is late.
    Predictive,
}

impl WakeStrategy {
    /// Every strategy, in the order the benchmark runs them.
    pub const ALL: [WakeStrategy; 3] = [Self::Event, Self::Spin, Self::Predictive];

    /// Parse the names used on command lines and in files.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "event" => Some(Self::Event),
            "spin" => Some(Self::Spin),
            "predictive" => Some(Self::Predictive),
            _ => None,
        }
    }
    /// The name used on command lines and in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Event => "event",
            Self::Spin => "spin",
            Self::Predictive => "predictive",
        }
    }
}

/// Parsed by hand so that every wrong value (an unknown name, a number, a table) gets the same
/// message listing what is expected.
impl<'de> Deserialize<'de> for WakeStrategy {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = WakeStrategy;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("one of `event`, `spin`, `predictive`")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<WakeStrategy, E> {
                WakeStrategy::parse(v)
                    .ok_or_else(|| E::invalid_value(serde::de::Unexpected::Str(v), &self))
            }
        }
        d.deserialize_str(V)
    }
}

impl fmt::Display for WakeStrategy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Real-time settings of one pipeline process; every field is optional.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ProcessRtConfig {
    /// SCHED_FIFO priority 1..=99; none: the default time-sharing scheduler.
    pub priority: Option<u8>,
    /// Pin the process to this CPU; none: any CPU.
    pub cpu: Option<usize>,
    /// Lock all the process's memory (mlockall) so it never pages.
    pub mlockall: bool,
    /// How the process waits for its inputs (default `event`).
    pub wake: WakeStrategy,
    /// What `uwbnav launch` does when the process exits during a run.
    pub restart: RestartPolicy,
    /// Most restarts in one run; then the run ends as failed.
    pub max_restarts: u32,
    /// Wait before the first restart, ms; it doubles with every restart, up to 2 s.
    pub restart_backoff_ms: u32,
}

impl Default for ProcessRtConfig {
    fn default() -> Self {
        Self {
            priority: None,
            cpu: None,
            mlockall: false,
            wake: WakeStrategy::default(),
            restart: RestartPolicy::default(),
            max_restarts: 5,
            restart_backoff_ms: 100,
        }
    }
}

/// When a process of a launch is restarted (as robotics launchers offer).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RestartPolicy {
    /// Never: its exit ends the run.
    Never,
    /// When it fails: a non-zero exit code or a signal (SIGKILL, a crash). The default.
    #[default]
    OnFailure,
    /// Whenever it exits before the end of the run.
    Always,
}

/// The real-time process pipeline (`uwbnav launch`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PipelineConfig {
    /// An input stream misses its deadline when nothing arrives for its period times this.
    pub deadline_tolerance: f64,
    /// The planner keeps planning on up to this many consecutive degraded (dead-reckoned)
    /// estimates and holds (zero velocity) on the next ones.
    pub max_degraded_estimates: u32,
    /// Integration step of robot-sim, s (must divide `rates.uwb_slot` and `rates.ts`).
    pub sim_step: f64,
    /// robot-sim.
    pub robot_sim: ProcessRtConfig,
    /// uwb-reader.
    pub uwb_reader: ProcessRtConfig,
    /// encoder-reader.
    pub encoder_reader: ProcessRtConfig,
    /// obf-estimator.
    pub obf_estimator: ProcessRtConfig,
    /// apf-planner.
    pub apf_planner: ProcessRtConfig,
    /// recorder.
    pub recorder: ProcessRtConfig,
    /// motor-driver.
    pub motor_driver: ProcessRtConfig,
    /// fake-robot (hardware in the loop).
    pub fake_robot: ProcessRtConfig,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        Self {
            deadline_tolerance: 1.5,
            max_degraded_estimates: 1,
            sim_step: 0.005,
            robot_sim: ProcessRtConfig::default(),
            uwb_reader: ProcessRtConfig::default(),
            encoder_reader: ProcessRtConfig::default(),
            obf_estimator: ProcessRtConfig::default(),
            apf_planner: ProcessRtConfig::default(),
            recorder: ProcessRtConfig::default(),
            motor_driver: ProcessRtConfig::default(),
            fake_robot: ProcessRtConfig::default(),
        }
    }
}

impl PipelineConfig {
    /// The real-time settings of a role (`robot-sim`, `uwb-reader`, ...); none for others.
    pub fn rt(&self, role: &str) -> Option<ProcessRtConfig> {
        match role {
            "robot-sim" => Some(self.robot_sim),
            "uwb-reader" => Some(self.uwb_reader),
            "encoder-reader" => Some(self.encoder_reader),
            "obf-estimator" => Some(self.obf_estimator),
            "apf-planner" => Some(self.apf_planner),
            "recorder" => Some(self.recorder),
            "motor-driver" => Some(self.motor_driver),
            "fake-robot" => Some(self.fake_robot),
            _ => None,
        }
    }

    /// Every process section as written in the file (`robot_sim`, ...), in start order.
    pub fn sections(&self) -> [(&'static str, &ProcessRtConfig); 8] {
        [
            ("robot_sim", &self.robot_sim),
            ("uwb_reader", &self.uwb_reader),
            ("encoder_reader", &self.encoder_reader),
            ("obf_estimator", &self.obf_estimator),
            ("apf_planner", &self.apf_planner),
            ("recorder", &self.recorder),
            ("motor_driver", &self.motor_driver),
            ("fake_robot", &self.fake_robot),
        ]
    }
}

/// Whether `step` divides `period` into a whole number of steps (to 1 ns).
fn divides(step: f64, period: f64) -> bool {
    let (s, p) = ((step * 1e9).round() as i64, (period * 1e9).round() as i64);
    s > 0 && p % s == 0
}

/// A whole launch file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaunchFile {
    /// Short name of the scenario (defaults to the file's stem).
    #[serde(default)]
    pub name: String,
    /// What the scenario is and where its numbers come from.
    #[serde(default)]
    pub description: String,
    /// Seed of every random stream of a run (overridden by `--seed`).
    #[serde(default)]
    pub seed: u64,
    /// The anchors, 3 to [`MAX_ANCHORS`], not all on one line. The first is the reference
    /// anchor of eq. (5).
    pub anchors: Vec<AnchorConfig>,
    /// Start pose.
    pub start: StartConfig,
    /// Goal.
    pub goal: GoalConfig,
    /// Sensor noise.
    #[serde(default)]
    pub noise: NoiseConfig,
    /// Rates.
    #[serde(default)]
    pub rates: RatesConfig,
    /// Planner.
    #[serde(default)]
    pub planner: PlannerConfig,
    /// Estimator.
    #[serde(default)]
    pub estimator: EstimatorConfig,
    /// Robot.
    #[serde(default)]
    pub robot: RobotConfig,
    /// The UWB source (`uwb-reader`).
    #[serde(default)]
    pub uwb: UwbConfig,
    /// The odometry source (`encoder-reader`).
    #[serde(default)]
    pub encoder: EncoderConfig,
    /// The motor-driver's safety layer.
    #[serde(default)]
    pub motor: MotorConfig,
    /// Hardware in the loop: a fake robot behind the devices (absent: real devices).
    #[serde(default)]
    pub hil: Option<HilConfig>,
    /// A ROS 2 robot, through the ros2-bridge (absent: none).
    #[serde(default)]
    pub ros2: Option<Ros2Config>,
    /// The process pipeline of `uwbnav launch`.
    #[serde(default)]
    pub pipeline: PipelineConfig,
    /// The live view (`[live]`): off unless it names an address.
    #[serde(default)]
    pub live: LiveConfig,
    /// The operating area and the plausibility test (`[fence]`): on by default.
    #[serde(default)]
    pub fence: FenceConfig,
}

/// One vertex of the fence polygon (`[fence] polygon = [{ x = .., y = .. }, ...]`), m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FenceVertex {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
}

/// The operating area and the plausibility test of the ranges (`[fence]`): the planner holds
/// the robot (zero command, a named hold reason) while its estimate is outside the area or
/// the ranges cannot explain it. On by default for every launch file.
///
/// The area is, by default, the convex hull of the anchors, the start and the goal grown by
/// `margin` (a point is inside when it lies within `margin` of the hull); with `polygon`, that
/// polygon exactly (any simple polygon, either orientation; it must contain the start and
/// the goal). The plausibility test is a χ² test over the last `window` epochs of the
/// estimator's normalised range residuals at significance `significance`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FenceConfig {
    /// Hold the robot outside the area and on implausible estimates (the estimator flags
    /// implausible estimates either way).
    pub enabled: bool,
    /// How far beyond the hull of the anchors, the start and the goal the default area
    /// reaches, m (default [`DEFAULT_FENCE_MARGIN`]). Not with `polygon`.
    pub margin: Option<f64>,
    /// The area as a polygon, instead of the hull and its margin.
    pub polygon: Option<Vec<FenceVertex>>,
    /// Epochs (updates with ranges) whose residuals the χ² test sums.
    pub window: u32,
    /// The test's false-alarm probability per epoch: the estimate is implausible when the
    /// window's sum exceeds the χ² quantile of this upper tail.
    pub significance: f64,
}

/// The default `fence.margin`, m. The default mission, `launch/hall-40m.toml`, starts outside
/// its anchors' hull and its TM path dips up to 1.5 m below the hull of the anchors, the start
/// and the goal (its estimates up to 1.8 m), over 40 seeds of `uwbnav simulate`; 3 m keeps a
/// metre beyond that. A real arena is better fenced by the polygon of its walls.
pub const DEFAULT_FENCE_MARGIN: f64 = 3.0;

/// The most vertices a fence polygon may have.
pub const MAX_FENCE_VERTICES: usize = 256;

/// The most epochs of the plausibility test's window (`fence.window`).
pub const MAX_RESIDUAL_WINDOW: u32 = 100;

impl Default for FenceConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            margin: None,
            polygon: None,
            window: 10,
            significance: 1e-6,
        }
    }
}

impl FenceConfig {
    /// The margin around the hull, m (`margin`, default [`DEFAULT_FENCE_MARGIN`]).
    pub fn margin(&self) -> f64 {
        self.margin.unwrap_or(DEFAULT_FENCE_MARGIN)
    }
}

/// The live view (`[live]`): `uwbnav launch` starts the live-view process, which serves the
/// pipeline over the Foxglove WebSocket protocol at `address` (`--live` overrides it).
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LiveConfig {
    /// `ADDR:PORT`, or a port alone for `127.0.0.1:PORT` (absent: no live view).
    #[serde(default)]
    pub address: Option<String>,
}

/// The socket address of a live view: `ADDR:PORT` (an IPv4 or a bracketed IPv6 address, or
/// `localhost`), or a port alone (`8765`, `:8765`) for `127.0.0.1`, the loopback interface
/// only, so that nothing is exposed to the network unless asked for. Port 0 is refused: a
/// viewer could not know where to connect.
pub fn parse_live_address(s: &str) -> Result<std::net::SocketAddr, String> {
    use std::net::{IpAddr, Ipv4Addr, SocketAddr};
    let t = s.trim();
    let port_of = |p: &str| -> Result<u16, String> {
        match p.parse::<u16>() {
            Ok(0) => Err(format!(
                "bad live address `{s}`: port 0 is not a port a viewer can connect to"
            )),
            Ok(n) => Ok(n),
            Err(_) => Err(format!(
                "bad live address `{s}`: `{p}` is not a port (1-65535); expected ADDR:PORT \
                 (e.g. 127.0.0.1:8765, 0.0.0.0:8765, [::1]:8765) or a port alone"
            )),
        }
    };
    let loopback = IpAddr::V4(Ipv4Addr::LOCALHOST);
    if let Some(p) = t.strip_prefix(':') {
        return Ok(SocketAddr::new(loopback, port_of(p)?));
    }
    if !t.contains(':') {
        return Ok(SocketAddr::new(loopback, port_of(t)?));
    }
    if let Some(p) = t.strip_prefix("localhost:") {
        return Ok(SocketAddr::new(loopback, port_of(p)?));
    }
    let (host, port) = t.rsplit_once(':').unwrap_or((t, ""));
    let port = port_of(port)?;
    let host = host
        .strip_prefix('[')
        .and_then(|h| h.strip_suffix(']'))
        .unwrap_or(host);
    let ip = host.parse::<IpAddr>().map_err(|_| {
        format!(
            "bad live address `{s}`: `{host}` is not an IP address (IPv4, bracketed IPv6 or \
             localhost)"
        )
    })?;
    Ok(SocketAddr::new(ip, port))
}

/// Largest coordinate accepted anywhere (anchors, start, goal, heights, a campaign's
/// reference area), m: ±10 km holds any building with room to spare, and keeps every
/// squared distance and range far from overflow and every difference of coordinates exact to
/// well under a micrometre.
pub const MAX_COORDINATE: f64 = 10_000.0;

/// How a [`Bound`] reads the values of its key in a launch file.
#[derive(Debug, Clone, Copy)]
enum Values {
    /// One value; `None` for an optional key left out or a key of another α schedule.
    One(fn(&LaunchFile) -> Option<f64>),
    /// One value per anchor: `anchors[i]` in the key stands for `anchors[0]`, `anchors[1]`...
    Anchor(fn(&AnchorConfig) -> f64),
    /// One value per process section: `pipeline.<process>` stands for `pipeline.robot_sim`...
    Process(fn(&ProcessRtConfig) -> Option<f64>),
    /// One value per fence vertex: `fence.polygon[i]` stands for `fence.polygon[0]`...
    Vertex(fn(&FenceVertex) -> f64),
}

/// The physical bounds of one numeric launch-file key: what an indoor robot could ever
/// plausibly use, generous but finite. [`BOUNDS`] holds one for every numeric key.
#[derive(Debug, Clone, Copy)]
pub struct Bound {
    /// The key as written in TOML; `anchors[i]` stands for every anchor and
    /// `pipeline.<process>` for every process section.
    pub key: &'static str,
    /// Lower end.
    pub min: f64,
    /// The lower end itself is out (`min < v`) or in (`min ≤ v`).
    pub min_open: bool,
    /// Upper end, in (`v ≤ max`).
    pub max: f64,
    /// Unit printed after the bound ("" for none).
    pub unit: &'static str,
    /// Why the bound is what it is, when that is not plain ("" for none).
    pub why: &'static str,
    values: Values,
}

/// Builds [`BOUNDS`] from a table, one line a key:
/// `key: min < v <= max, unit, kind(values)[, why];`, with `min <= v` for a lower end that is
/// in; `kind` is `one` (a value of the file), `anchor` (one per anchor) or `process` (one per
/// process section).
macro_rules! bounds {
    ($($key:literal: $min:literal $op:tt v <= $max:literal, $unit:literal,
       $kind:ident($get:expr) $(, $why:literal)?;)*) => {
        &[$(Bound {
            key: $key,
            min: $min as f64,
            min_open: bounds!(@open $op),
            max: $max as f64,
            unit: $unit,
            why: bounds!(@why $($why)?),
            values: bounds!(@values $kind $get),
        }),*]
    };
    (@open <) => { true };
    (@open <=) => { false };
    (@why) => { "" };
    (@why $why:literal) => { $why };
    (@values one $get:expr) => { Values::One($get) };
    (@values anchor $get:expr) => { Values::Anchor($get) };
    (@values process $get:expr) => { Values::Process($get) };
    (@values vertex $get:expr) => { Values::Vertex($get) };
}

impl Bound {
    /// The value is within the bound (never for NaN).
    pub fn contains(&self, v: f64) -> bool {
        let low = if self.min_open {
            v > self.min
        } else {
            v >= self.min
        };
        low && v <= self.max
    }

    /// The bound as an inequality on the key's last component: `0 < v_max ≤ 10 m/s`.
    pub fn describe(&self) -> String {
        let name = self.key.rsplit('.').next().unwrap_or(self.key);
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        format!(
            "{} {} {name} ≤ {}{unit}",
            number(self.min),
            if self.min_open { "<" } else { "≤" },
            number(self.max)
        )
    }

    /// What is wrong with `v` (outside the bound), naming the bound.
    pub fn message(&self, v: f64) -> String {
        let why = if self.why.is_empty() {
            String::new()
        } else {
            format!(" ({})", self.why)
        };
        let what = if v.is_nan() {
            "not a number (nan)".to_string()
        } else {
            format!("{} is out of bounds", number(v))
        };
        format!("{what}: expected {}{why}", self.describe())
    }

    /// Every value of this key in `lf`, with its key as written (`anchors[2].x`).
    fn values_in(&self, lf: &LaunchFile) -> Vec<(String, f64)> {
        match self.values {
            Values::One(get) => get(lf)
                .map(|v| (self.key.to_string(), v))
                .into_iter()
                .collect(),
            Values::Anchor(get) => lf
                .anchors
                .iter()
                .enumerate()
                .map(|(i, a)| {
                    (
                        self.key.replace("anchors[i]", &format!("anchors[{i}]")),
                        get(a),
                    )
                })
                .collect(),
            Values::Process(get) => lf
                .pipeline
                .sections()
                .into_iter()
                .filter_map(|(name, rt)| get(rt).map(|v| (self.key.replace("<process>", name), v)))
                .collect(),
            Values::Vertex(get) => lf
                .fence
                .polygon
                .iter()
                .flatten()
                .enumerate()
                .map(|(i, p)| {
                    (
                        self.key
                            .replace("fence.polygon[i]", &format!("fence.polygon[{i}]")),
                        get(p),
                    )
                })
                .collect(),
        }
    }
}

/// A number as a user would write it: `5000`, `0.05`, `1e8`, `1e308`, `-inf`.
fn number(v: f64) -> String {
    if !v.is_finite() {
        format!("{v:?}")
    } else if v.abs() >= 1e6 || (v != 0.0 && v.abs() < 1e-4) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// The physical bounds of every numeric key of a launch file, in the order of the file
/// (the launch-file reference in the module documentation lists them). Only identifiers
/// (`seed`, `anchors[i].id`) have none.
pub const BOUNDS: &[Bound] = bounds![
    "anchors[i].x":      -10_000 <= v <= 10_000, "m", anchor(|a| a.x);
    "anchors[i].y":      -10_000 <= v <= 10_000, "m", anchor(|a| a.y);
    "anchors[i].z":      -10_000 <= v <= 10_000, "m", anchor(|a| a.z);
    "anchors[i].bias":   -10 <= v <= 10, "m", anchor(|a| a.bias);
    "start.x":           -10_000 <= v <= 10_000, "m", one(|l| Some(l.start.x));
    "start.y":           -10_000 <= v <= 10_000, "m", one(|l| Some(l.start.y));
    "start.theta":       -100 <= v <= 100, "rad", one(|l| Some(l.start.theta));
    "goal.x":            -10_000 <= v <= 10_000, "m", one(|l| Some(l.goal.x));
    "goal.y":            -10_000 <= v <= 10_000, "m", one(|l| Some(l.goal.y));
    "goal.tolerance":    0 < v <= 100, "m", one(|l| Some(l.goal.tolerance));
    "noise.range_std":   0 < v <= 10, "m", one(|l| Some(l.noise.range_std)),
        "the estimator weights a range by 1/σρ²";
    "noise.v_std":       0 <= v <= 10, "m/s", one(|l| Some(l.noise.v_std));
    "noise.omega_std":   0 <= v <= 10, "rad/s", one(|l| Some(l.noise.omega_std));
    "noise.nlos_probability": 0 <= v <= 1, "", one(|l| Some(l.noise.nlos_probability));
    "noise.nlos_max":    0 <= v <= 100, "m", one(|l| Some(l.noise.nlos_max));
    "rates.ts":          0.001 <= v <= 10, "s", one(|l| Some(l.rates.ts));
    "rates.uwb_slot":    0.0001 <= v <= 10, "s", one(|l| Some(l.rates.uwb_slot));
    "planner.alpha.value": 0 < v <= 1e6, "", one(|l| match l.planner.alpha {
        AlphaSchedule::Constant { value } => Some(value),
        _ => None,
    });
    "planner.alpha.phi": 0 < v <= 1e6, "", one(|l| match l.planner.alpha {
        AlphaSchedule::Exponential { phi, .. } => Some(phi),
        _ => None,
    });
    "planner.alpha.tau": 0 <= v <= 1, "", one(|l| match l.planner.alpha {
        AlphaSchedule::Exponential { tau, .. } => Some(tau),
        _ => None,
    }), "α grows by the factor 1 + τ every step";
    "planner.alpha.zeta": 0 < v <= 1e6, "", one(|l| match l.planner.alpha {
        AlphaSchedule::Information { zeta } => Some(zeta),
        _ => None,
    });
    "planner.gamma_min": 0 < v <= 10, "m", one(|l| Some(l.planner.gamma_min));
    "planner.v_max":     0 < v <= 10, "m/s", one(|l| Some(l.planner.v_max));
    "planner.omega_max": 0 < v <= 50, "rad/s", one(|l| Some(l.planner.omega_max));
    "planner.max_steps": 1 <= v <= 1e8, "", one(|l| Some(l.planner.max_steps.into()));
    "estimator.max_range": 0 < v <= 10_000, "m", one(|l| Some(l.estimator.max_range));
    "estimator.max_odometry_speed": 0 < v <= 10, "m/s",
        one(|l| Some(l.estimator.max_odometry_speed));
    "estimator.max_odometry_rate": 0 < v <= 50, "rad/s",
        one(|l| Some(l.estimator.max_odometry_rate));
    "estimator.gate_sigma": 0 < v <= 100, "σ", one(|l| l.estimator.gate_sigma);
    "estimator.accel_std": 0 < v <= 100, "m/s²/√Hz", one(|l| Some(l.estimator.accel_std)),
        "the constant-velocity EKF's random acceleration";
    "robot.tag_height":  -10_000 <= v <= 10_000, "m", one(|l| Some(l.robot.tag_height));
    "robot.wheel_radius": 0 < v <= 10, "m", one(|l| l.robot.wheel_radius);
    "robot.wheel_base":  0 < v <= 10, "m", one(|l| l.robot.wheel_base);
    "robot.ticks_per_rev": 1 <= v <= 1e9, "", one(|l| l.robot.ticks_per_rev);
    "robot.max_wheel_speed": 0 < v <= 10, "m/s", one(|l| Some(l.robot.max_wheel_speed));
    "uwb.baud":          1 <= v <= 1e8, "Bd", one(|l| Some(l.uwb.baud.into()));
    "uwb.update_period": 0.001 <= v <= 10, "s", one(|l| l.uwb.update_period);
    "uwb.reopen_interval": 0.001 <= v <= 3600, "s", one(|l| Some(l.uwb.reopen_interval));
    "encoder.baud":      1 <= v <= 1e8, "Bd", one(|l| Some(l.encoder.baud.into()));
    "encoder.counter_bits": 1 <= v <= 64, "", one(|l| Some(l.encoder.counter_bits.into()));
    "encoder.reopen_interval": 0.001 <= v <= 3600, "s",
        one(|l| Some(l.encoder.reopen_interval));
    "robot.base.baud":   1 <= v <= 1e8, "Bd", one(|l| l.robot.base.as_ref().map(|b| b.baud.into()));
    "robot.base.reopen_interval": 0.001 <= v <= 3600, "s",
        one(|l| l.robot.base.as_ref().map(|b| b.reopen_interval));
    "robot.base.reply_timeout": 0.001 <= v <= 10, "s",
        one(|l| l.robot.base.as_ref().map(|b| b.reply_timeout));
    "robot.base.boot_timeout": 0 <= v <= 60, "s",
        one(|l| l.robot.base.as_ref().map(|b| b.boot_timeout)), "an Arduino's bootloader: 1-2 s";
    "motor.command_timeout": 0.001 <= v <= 60, "s", one(|l| l.motor.command_timeout);
    "motor.max_wheel_speed": 0 < v <= 10, "m/s", one(|l| Some(l.motor.max_wheel_speed));
    "motor.max_wheel_accel": 0 < v <= 1000, "m/s²", one(|l| Some(l.motor.max_wheel_accel));
    "hil.counter_start": -2_147_483_648 <= v <= 2_147_483_647, "",
        one(|l| l.hil.map(|h| h.counter_start as f64)), "the firmware's 32-bit counters";
    "hil.usb_latency_ms": 0 <= v <= 255, "ms",
        one(|l| l.hil.map(|h| h.usb_latency_ms)), "an FTDI chip's latency timer goes to 255 ms";
    "hil.motor_time_constant": 0 <= v <= 10, "s", one(|l| l.hil.map(|h| h.motor_time_constant)),
        "0: the ideal PID";
    "hil.slip": 0 <= v <= 0.5, "", one(|l| l.hil.map(|h| h.slip)),
        "the share of the counted motion the ground loses";
    "hil.torn_reads": 0 <= v <= 1, "", one(|l| l.hil.map(|h| h.torn_reads)),
        "a probability per `e` reply";
    "hil.reset_s": 0 <= v <= 10, "s", one(|l| l.hil.map(|h| h.reset_s)),
        "an Arduino's bootloader: 1-2 s";
    "ros2.depth": 1 <= v <= 10_000, "", one(|l| l.ros2.as_ref().map(|r| r.depth.into())),
        "rclcpp's default: 10";
    "ros2.tf_depth": 1 <= v <= 10_000, "", one(|l| l.ros2.as_ref().map(|r| r.tf_depth.into())),
        "tf2's default: 100";
    "ros2.max_stamp_skew": 0 <= v <= 3600, "s", one(|l| l.ros2.as_ref().map(|r| r.max_stamp_skew)),
        "0: any stamp (a simulator on its own clock)";
    "pipeline.deadline_tolerance": 1 <= v <= 1000, "",
        one(|l| Some(l.pipeline.deadline_tolerance)),
        "a deadline shorter than the period always misses";
    "pipeline.max_degraded_estimates": 0 <= v <= 10_000, "",
        one(|l| Some(l.pipeline.max_degraded_estimates.into()));
    "pipeline.sim_step": 0.00001 <= v <= 1, "s", one(|l| Some(l.pipeline.sim_step));
    "pipeline.<process>.priority": 1 <= v <= 99, "", process(|r| r.priority.map(f64::from)),
        "a SCHED_FIFO priority";
    "pipeline.<process>.cpu": 0 <= v <= 1023, "", process(|r| r.cpu.map(|c| c as f64)),
        "a CPU of the kernel's CPU set";
    "pipeline.<process>.max_restarts": 0 <= v <= 100, "",
        process(|r| Some(r.max_restarts.into()));
    "pipeline.<process>.restart_backoff_ms": 0 <= v <= 60_000, "ms",
        process(|r| Some(r.restart_backoff_ms.into()));
    "fence.margin":      0 <= v <= 1000, "m", one(|l| l.fence.margin),
        "beyond the hull of the anchors, the start and the goal";
    "fence.polygon[i].x": -10_000 <= v <= 10_000, "m", vertex(|p| p.x);
    "fence.polygon[i].y": -10_000 <= v <= 10_000, "m", vertex(|p| p.y);
    "fence.window":      1 <= v <= 100, "", one(|l| Some(l.fence.window.into())),
        "epochs of the χ² test";
    "fence.significance": 1e-12 <= v <= 0.1, "", one(|l| Some(l.fence.significance)),
        "the χ² test's false-alarm probability per epoch";
];

/// The bound of a key as written in [`BOUNDS`] (`anchors[i].x`, `pipeline.<process>.cpu`).
pub fn bound(key: &str) -> Option<&'static Bound> {
    BOUNDS.iter().find(|b| b.key == key)
}

/// Smallest [`AnchorSpread::ratio`] accepted as "not collinear".
///
/// The anchors' scatter matrix must have eigenvalues λmin/λmax above this (their spread
/// across their best-fitting line at least 1/1000 of their spread along it): below it the WLS
/// information matrix ΣᵀN⁻¹Σ is (nearly) singular everywhere and the position cannot be
/// estimated.
pub const MIN_ANCHOR_SPREAD_RATIO: f64 = 1e-6;

/// The longest scenario `name`, in characters. The name goes into the default recording's
/// file name, the summary and every recording's metadata; a file name has at most 255 bytes.
pub const MAX_NAME_CHARS: usize = 100;

impl LaunchFile {
    /// Read, parse and validate a launch file.
    pub fn from_path(path: &Path) -> Result<Self, ConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Read {
            file: file.clone(),
            reason: e.to_string(),
        })?;
        let mut lf = Self::from_toml_str(&text, &file)?;
        if lf.name.is_empty() {
            lf.name = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
        }
        Ok(lf)
    }

    /// Parse and validate a launch file's text; `file` names it in errors.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, ConfigError> {
        let de = toml::Deserializer::parse(text).map_err(|e| ConfigError::Parse {
            file: file.to_string(),
            key: None,
            message: e.to_string().trim_end().to_string(),
        })?;
        let lf: LaunchFile = serde_path_to_error::deserialize(de).map_err(|e| {
            let key = e.path().to_string();
            ConfigError::Parse {
                file: file.to_string(),
                key: Some(key),
                message: e.into_inner().to_string().trim_end().to_string(),
            }
        })?;
        lf.validate(file)?;
        Ok(lf)
    }

    /// Check every value; the first problem found is returned: first every numeric key
    /// against its physical bound ([`BOUNDS`]), then what values say of one another (anchors
    /// distinct and not collinear, a sweep within `rates.ts`, ...).
    pub fn validate(&self, file: &str) -> Result<(), ConfigError> {
        let bad = |key: String, message: String| ConfigError::Invalid {
            file: file.to_string(),
            key,
            message,
        };
        let chars = self.name.chars().count();
        if chars > MAX_NAME_CHARS {
            return Err(bad(
                "name".into(),
                format!(
                    "a scenario name of {chars} characters is too long: at most \
                     {MAX_NAME_CHARS} (it names the run's recording file)"
                ),
            ));
        }
        if let Some(a) = &self.live.address
            && let Err(e) = parse_live_address(a)
        {
            return Err(bad("live.address".into(), e));
        }
        let m = self.anchors.len();
        if m < 3 {
            return Err(bad(
                "anchors".into(),
                format!("at least 3 anchors are needed for a position fix, found {m}"),
            ));
        }
        if m > MAX_ANCHORS {
            return Err(bad(
                "anchors".into(),
                format!("at most {MAX_ANCHORS} anchors are supported, found {m}"),
            ));
        }
        for b in BOUNDS {
            for (key, v) in b.values_in(self) {
                if !b.contains(v) {
                    return Err(bad(key, b.message(v)));
                }
            }
        }
        for (i, a) in self.anchors.iter().enumerate() {
            if let Some(j) = self.anchors[..i].iter().position(|b| b.id == a.id) {
                return Err(bad(
                    format!("anchors[{i}].id"),
                    format!("anchor id {} is used twice (also anchors[{j}])", a.id),
                ));
            }
            if let Some(j) = self.anchors[..i]
                .iter()
                .position(|b| (b.x - a.x).hypot(b.y - a.y) < 1e-6)
            {
                return Err(bad(
                    format!("anchors[{i}]"),
                    format!(
                        "anchor {} stands on anchor {} (anchors[{j}])",
                        a.id, self.anchors[j].id
                    ),
                ));
            }
        }
        if let Some(spread) = AnchorSpread::of(&self.anchors)
            && spread.ratio() < MIN_ANCHOR_SPREAD_RATIO
        {
            return Err(bad(
                "anchors".into(),
                format!(
                    "the anchors are {}collinear: they spread {} m across their line for {} m \
                     along it (variance ratio {:.1e}, below {MIN_ANCHOR_SPREAD_RATIO:.0e}): no \
                     position can be estimated; place at least one anchor off the line of the \
                     others",
                    if spread.across > 0.0 { "nearly " } else { "" },
                    short(spread.across),
                    short(spread.along),
                    spread.ratio()
                ),
            ));
        }
        if self.rates.ranging == RangingMode::Tdma {
            let sweep = self.rates.uwb_slot * m as f64;
            if sweep > self.rates.ts * (1.0 + 1e-9) {
                return Err(bad(
                    "rates.uwb_slot".into(),
                    format!(
                        "a TDMA sweep of {m} anchors takes {sweep} s, longer than rates.ts = {} s",
                        self.rates.ts
                    ),
                ));
            }
        }
        let p = &self.planner;
        if p.gamma_min > p.v_max * self.rates.ts {
            return Err(bad(
                "planner.gamma_min".into(),
                format!(
                    "must not exceed planner.v_max * rates.ts = {} m, got {}",
                    p.v_max * self.rates.ts,
                    p.gamma_min
                ),
            ));
        }
        if p.tm_range_variance == TmRangeVariance::Kept && p.potential != Potential::Tm {
            return Err(bad(
                "planner.tm_range_variance".into(),
                format!(
                    "\"kept\" keeps σρ² in the TM potential (eq. 16) and applies only with \
                     planner.potential = \"tm\", got \"{}\"; leave it out (or \"dropped\") \
                     for other potentials",
                    p.potential
                ),
            ));
        }
        if p.alpha_info_covariance == AlphaInfoCovariance::Predicted
            && !matches!(p.alpha, AlphaSchedule::Information { .. })
        {
            return Err(bad(
                "planner.alpha_info_covariance".into(),
                "\"predicted\" chooses the Γ of eq. (28) and applies only with \
                 planner.alpha = { schedule = \"information\", ... }; leave it out (or \
                 \"current\") for other schedules"
                    .into(),
            ));
        }
        self.validate_fence(file)?;
        let pl = &self.pipeline;
        if !divides(pl.sim_step, self.rates.uwb_slot) || !divides(pl.sim_step, self.rates.ts) {
            return Err(bad(
                "pipeline.sim_step".into(),
                format!(
                    "must divide rates.uwb_slot = {} s and rates.ts = {} s into whole steps, got {}",
                    self.rates.uwb_slot, self.rates.ts, pl.sim_step
                ),
            ));
        }
        if self.uwb.source == UwbSource::Sim
            && self.rates.uwb_slot * m as f64 > self.rates.ts * (1.0 + 1e-9)
        {
            return Err(bad(
                "rates.uwb_slot".into(),
                format!(
                    "the pipeline ranges one anchor per slot: a sweep of {m} anchors takes {} s, \
                     longer than rates.ts = {} s",
                    self.rates.uwb_slot * m as f64,
                    self.rates.ts
                ),
            ));
        }
        self.validate_sources(file)
    }

    /// The `[fence]` polygon: a simple polygon of at most [`MAX_FENCE_VERTICES`] vertices that
    /// holds the start and the goal, and not given together with a margin.
    fn validate_fence(&self, file: &str) -> Result<(), ConfigError> {
        let bad = |key: &str, message: String| ConfigError::Invalid {
            file: file.to_string(),
            key: key.to_string(),
            message,
        };
        let Some(poly) = &self.fence.polygon else {
            return Ok(());
        };
        if self.fence.margin.is_some() {
            return Err(bad(
                "fence.margin",
                "the margin grows the default area (the hull of the anchors, the start and \
                 the goal); a polygon is the area itself: give one of the two"
                    .into(),
            ));
        }
        if poly.len() > MAX_FENCE_VERTICES {
            return Err(bad(
                "fence.polygon",
                format!(
                    "{} vertices: at most {MAX_FENCE_VERTICES} are supported",
                    poly.len()
                ),
            ));
        }
        let pts: Vec<Point> = poly.iter().map(|v| [v.x, v.y]).collect();
        if let Err(e) = geometry::check_simple(&pts) {
            return Err(bad(
                "fence.polygon",
                format!("not a simple polygon: {e} (vertices count from 0)"),
            ));
        }
        for (what, p) in [
            ("start", [self.start.x, self.start.y]),
            ("goal", [self.goal.x, self.goal.y]),
        ] {
            if !geometry::contains(&pts, p) {
                return Err(bad(
                    "fence.polygon",
                    format!(
                        "the {what} ({}, {}) lies outside the polygon, {:.3} m from it: the \
                         robot would be held there",
                        p[0],
                        p[1],
                        geometry::distance_to_boundary(&pts, p)
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The operating area of a run ([`Fence`]): [`Fence::Off`] with `fence.enabled = false`,
    /// the polygon when the file gives one, else the convex hull of the anchors, the start and
    /// the goal grown by `fence.margin`.
    pub fn fence(&self) -> Fence {
        if !self.fence.enabled {
            return Fence::Off;
        }
        match &self.fence.polygon {
            Some(p) => Fence::Polygon(p.iter().map(|v| [v.x, v.y]).collect()),
            None => {
                let mut pts: Vec<Point> = self.anchors.iter().map(|a| [a.x, a.y]).collect();
                pts.push([self.start.x, self.start.y]);
                pts.push([self.goal.x, self.goal.y]);
                Fence::Hull {
                    hull: geometry::convex_hull(&pts),
                    margin: self.fence.margin(),
                }
            }
        }
    }

    /// The `[uwb]` and `[encoder]` sources: their devices and the wheel geometry they need.
    fn validate_sources(&self, file: &str) -> Result<(), ConfigError> {
        let bad = |key: &str, message: String| ConfigError::Invalid {
            file: file.to_string(),
            key: key.to_string(),
            message,
        };
        let device = |key: &str, d: &Option<String>, what: &str| match d.as_deref() {
            Some(p) if !p.trim().is_empty() => Ok(()),
            _ => Err(bad(
                key,
                format!("required with this source: the serial device of the {what}"),
            )),
        };
        let u = &self.uwb;
        if u.source == UwbSource::Dwm1001 {
            device(
                "uwb.device",
                &u.device,
                "DWM1001 tag, e.g. \"/dev/ttyACM0\"",
            )?;
        }
        let e = &self.encoder;
        let geometry = |why: &str| -> Result<(), ConfigError> {
            for (key, v) in [
                ("robot.wheel_radius", self.robot.wheel_radius),
                ("robot.wheel_base", self.robot.wheel_base),
                ("robot.ticks_per_rev", self.robot.ticks_per_rev),
            ] {
                if v.is_none() {
                    return Err(bad(key, format!("required {why}")));
                }
            }
            Ok(())
        };
        if e.source == EncoderSource::Serial {
            device(
                "encoder.device",
                &e.device,
                "encoder board, e.g. \"/dev/ttyUSB0\"",
            )?;
            geometry(
                "with encoder.source = \"serial\": odometry is computed from tick \
                 differences and the wheel geometry",
            )?;
        }
        if e.source == EncoderSource::Serial && self.estimator.odometry == OdometryUse::None {
            return Err(bad(
                "estimator.odometry",
                "\"none\" runs the estimators on ranges alone, but encoder.source = \"serial\" \
                 names an encoder board to read: drop one of the two"
                    .into(),
            ));
        }
        if e.source == EncoderSource::Base && self.robot.base.is_none() {
            return Err(bad(
                "encoder.source",
                "\"base\" reads the motor board's encoders: it needs the board, \
                 [robot.base]"
                    .into(),
            ));
        }
        let uwb_sim = u.source == UwbSource::Sim;
        let enc_sim = e.source == EncoderSource::Sim;
        if let Some(r) = &self.ros2 {
            // a name ROS 2 refuses would fail only when the bridge starts, far from the key
            let names = [
                ("ros2.pose_topic", &r.pose_topic, RosName::Topic),
                ("ros2.tf_topic", &r.tf_topic, RosName::Topic),
                ("ros2.cmd_vel_topic", &r.cmd_vel_topic, RosName::Topic),
                ("ros2.odom_topic", &r.odom_topic, RosName::Topic),
                (
                    "ros2.ground_truth_topic",
                    &r.ground_truth_topic,
                    RosName::Topic,
                ),
                ("ros2.namespace", &r.namespace, RosName::Namespace),
                ("ros2.node", &r.node, RosName::Node),
                ("ros2.map_frame", &r.map_frame, RosName::Frame),
                ("ros2.odom_frame", &r.odom_frame, RosName::Frame),
                ("ros2.base_frame", &r.base_frame, RosName::Frame),
            ];
            for (key, name, kind) in names {
                if let Err(why) = kind.check(name) {
                    return Err(bad(key, format!("{name:?}: {why}")));
                }
            }
            if e.source != EncoderSource::Ros2 {
                return Err(bad(
                    "encoder.source",
                    "a ROS 2 robot's odometry comes through the bridge: \"ros2\"".into(),
                ));
            }
            if self.robot.base.is_some() || self.hil.is_some() {
                let key = if self.hil.is_some() {
                    "hil"
                } else {
                    "robot.base"
                };
                return Err(bad(
                    key,
                    "a ROS 2 robot's wheels are driven through the bridge ([ros2]): no motor \
                     board, no fake robot"
                        .into(),
                ));
            }
            if self.robot.wheel_base.is_none() {
                return Err(bad(
                    "robot.wheel_base",
                    "a ROS 2 robot's commands pass the safety layer, which limits each wheel: \
                     give the distance between the wheels"
                        .into(),
                ));
            }
            if uwb_sim && !r.ground_truth {
                return Err(bad(
                    "ros2.ground_truth",
                    "the simulated tag ranges from the simulator's ground truth: set it true, \
                     or use a real tag ([uwb] source = \"dwm1001\")"
                        .into(),
                ));
            }
        } else if e.source == EncoderSource::Ros2 {
            return Err(bad(
                "encoder.source",
                "\"ros2\" takes the odometry of a ROS 2 robot: it needs [ros2]".into(),
            ));
        }
        if uwb_sim != enc_sim && self.ros2.is_none() {
            let key = if uwb_sim {
                "uwb.source"
            } else {
                "encoder.source"
            };
            return Err(bad(
                key,
                "the simulated sources need the simulated robot, which runs only when every \
                 source is \"sim\": use real devices for both ([uwb] source = \"dwm1001\", \
                 [encoder] source = \"serial\" or \"base\") or simulate both"
                    .into(),
            ));
        }
        if let Some(b) = &self.robot.base {
            if uwb_sim {
                return Err(bad(
                    "robot.base",
                    "a motor board turns real wheels: it runs with real sources only (in \
                     simulation robot-sim applies the commands)"
                        .into(),
                ));
            }
            if b.device.trim().is_empty() {
                return Err(bad(
                    "robot.base.device",
                    "required: the serial device of the motor board, e.g. \"/dev/ttyUSB0\"".into(),
                ));
            }
            geometry("with [robot.base]: wheel speeds are sent in encoder ticks per PID frame")?;
            if e.source == EncoderSource::Serial && e.device.as_deref() == Some(b.device.as_str()) {
                return Err(bad(
                    "encoder.device",
                    format!(
                        "{} is the motor board's port, and a port has one owner: with the \
                         encoders on the motor board use encoder.source = \"base\" (the \
                         motor-driver publishes the odometry)",
                        b.device
                    ),
                ));
            }
            if self.motor.max_wheel_speed > self.robot.max_wheel_speed {
                return Err(bad(
                    "motor.max_wheel_speed",
                    format!(
                        "{} m/s is faster than robot.max_wheel_speed = {} m/s, above which \
                         the odometry takes the encoders' speed for a spike",
                        self.motor.max_wheel_speed, self.robot.max_wheel_speed
                    ),
                ));
            }
        }
        if self.hil.is_some()
            && (u.source != UwbSource::Dwm1001
                || self.robot.base.is_none()
                || e.source != EncoderSource::Base)
        {
            return Err(bad(
                "hil",
                "the fake robot plays a DWM1001 tag and a ROSArduinoBridge board with its \
                 encoders: it needs [uwb] source = \"dwm1001\", [robot.base] and [encoder] \
                 source = \"base\""
                    .into(),
            ));
        }
        Ok(())
    }

    /// The estimators use wheel odometry (`estimator.odometry = "wheel"`).
    pub fn uses_odometry(&self) -> bool {
        self.estimator.odometry == OdometryUse::Wheel
    }

    /// Every source is simulated: `uwbnav launch` runs robot-sim and simulated time.
    pub fn is_simulated(&self) -> bool {
        self.uwb.source == UwbSource::Sim && self.encoder.source == EncoderSource::Sim
    }

    /// The serial devices a launch of this file opens: `(key, path)`.
    pub fn serial_devices(&self) -> Vec<(&'static str, &str)> {
        let mut v = Vec::new();
        if self.uwb.source == UwbSource::Dwm1001
            && let Some(d) = self.uwb.device.as_deref()
        {
            v.push(("uwb.device", d));
        }
        if self.encoder.source == EncoderSource::Serial
            && let Some(d) = self.encoder.device.as_deref()
        {
            v.push(("encoder.device", d));
        }
        if let Some(b) = &self.robot.base {
            v.push(("robot.base.device", b.device.as_str()));
        }
        v
    }

    /// The placeholder of device paths for the run's private directory.
    pub const RUN_DIR: &'static str = "{run_dir}";

    /// A device path names the run's private directory ([`Self::RUN_DIR`]).
    pub fn uses_run_dir(&self) -> bool {
        self.serial_devices()
            .iter()
            .any(|(_, p)| p.contains(Self::RUN_DIR))
    }

    /// Replace [`Self::RUN_DIR`] in every device path by `dir` (the run's private directory:
    /// where hardware-in-the-loop runs put their pseudo-terminals).
    pub fn resolve_run_dir(&mut self, dir: &str) {
        let fix = |p: &mut String| *p = p.replace(Self::RUN_DIR, dir);
        if let Some(d) = self.uwb.device.as_mut() {
            fix(d);
        }
        if let Some(d) = self.encoder.device.as_mut() {
            fix(d);
        }
        if let Some(b) = self.robot.base.as_mut() {
            fix(&mut b.device);
        }
    }

    /// The motor-driver's command watchdog, s (`motor.command_timeout`, default 2 Ts).
    pub fn command_timeout(&self) -> f64 {
        self.motor.command_timeout.unwrap_or(2.0 * self.rates.ts)
    }

    /// The process that owns each serial device of this file: `(key, path, role)`.
    pub fn device_owners(&self) -> Vec<(&'static str, &str, &'static str)> {
        self.serial_devices()
            .into_iter()
            .map(|(key, path)| {
                let role = match key {
                    "uwb.device" => "uwb-reader",
                    "encoder.device" => "encoder-reader",
                    _ => "motor-driver",
                };
                (key, path, role)
            })
            .collect()
    }

    /// The DWM1001's update period, s (`uwb.update_period`, default `rates.ts`).
    pub fn uwb_update_period(&self) -> f64 {
        self.uwb.update_period.unwrap_or(self.rates.ts)
    }

    /// The longest gap between two ranges of the uwb stream, s: the basis of its deadline.
    /// Simulated TDMA: the longest gap of the round robin (one slot, or the rest of Ts after
    /// the sweep); the DWM1001: its update period (every line brings a whole sweep).
    pub fn uwb_gap(&self) -> f64 {
        match self.uwb.source {
            UwbSource::Sim => {
                let m = self.anchors.len() as f64;
                self.rates
                    .uwb_slot
                    .max(self.rates.ts - (m - 1.0) * self.rates.uwb_slot)
            }
            UwbSource::Dwm1001 => self.uwb_update_period(),
        }
    }

    /// The anchor with this id and its index.
    pub fn anchor(&self, id: u32) -> Option<(usize, &AnchorConfig)> {
        self.anchors.iter().enumerate().find(|(_, a)| a.id == id)
    }
}

/// How the anchors spread in the plane: the root-mean-square distances of their positions
/// from their centroid along the line that fits them best and across it (the singular values
/// of the centred anchor matrix over √n). Computed on coordinates centred and divided by
/// their largest deviation, so that it is exact to rounding at any scale: anchors 1 mm apart
/// and anchors 10 km apart in the same shape have the same [`ratio`](Self::ratio).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnchorSpread {
    /// Along the best-fitting line, m.
    pub along: f64,
    /// Across it, m: 0 exactly when the anchors are collinear.
    pub across: f64,
}

impl AnchorSpread {
    /// The spread of `anchors`; `None` with fewer than two anchors or a coordinate that is
    /// not finite.
    pub fn of(anchors: &[AnchorConfig]) -> Option<Self> {
        if anchors.len() < 2
            || anchors
                .iter()
                .any(|a| !(a.x.is_finite() && a.y.is_finite()))
        {
            return None;
        }
        let n = anchors.len() as f64;
        let (mx, my) = anchors
            .iter()
            .fold((0.0, 0.0), |(sx, sy), a| (sx + a.x / n, sy + a.y / n));
        let scale = anchors
            .iter()
            .map(|a| (a.x - mx).abs().max((a.y - my).abs()))
            .fold(0.0, f64::max);
        if !(scale > 0.0 && scale.is_finite()) {
            return Some(Self {
                along: 0.0,
                across: 0.0,
            });
        }
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        for a in anchors {
            let (dx, dy) = ((a.x - mx) / scale, (a.y - my) / scale);
            sxx += dx * dx;
            sxy += dx * dy;
            syy += dy * dy;
        }
        // eigenvalues of the 2x2 scatter matrix; the smaller from the determinant, which
        // does not cancel as the difference of the larger and the discriminant would
        let l1 = 0.5 * (sxx + syy) + (0.5 * (sxx - syy)).hypot(sxy);
        let l2 = if l1 > 0.0 {
            ((sxx * syy - sxy * sxy) / l1).max(0.0)
        } else {
            0.0
        };
        Some(Self {
            along: scale * (l1 / n).sqrt(),
            across: scale * (l2 / n).sqrt(),
        })
    }

    /// `(across / along)²`, the ratio of the smaller to the larger eigenvalue of the scatter
    /// matrix: 0 when the anchors are collinear, 1 when they spread evenly.
    pub fn ratio(&self) -> f64 {
        if self.along > 0.0 {
            (self.across / self.along).powi(2)
        } else {
            0.0
        }
    }
}

/// [`AnchorSpread::ratio`] of the anchors; `None` with fewer than two anchors or a
/// coordinate that is not finite.
pub fn anchor_spread_ratio(anchors: &[AnchorConfig]) -> Option<f64> {
    AnchorSpread::of(anchors).map(|s| s.ratio())
}

/// A length for a message: `7.500`, `0`, `2.0e-6`.
fn short(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x < 1e-3 {
        format!("{x:.1e}")
    } else {
        format!("{x:.3}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
        name = "t"
        seed = 3
        anchors = [
          { id = 1, x = 0.0, y = 0.0 },
          { id = 2, x = 10.0, y = 0.0 },
          { id = 3, x = 0.0, y = 10.0 },
        ]
        start = { x = 1.0, y = 1.0, theta = 0.0 }
        goal = { x = 9.0, y = 9.0 }
        [planner]
        potential = "gm"
        alpha = { schedule = "exponential", phi = 0.1, tau = 0.15 }
    "#;

    fn err(text: &str) -> ConfigError {
        LaunchFile::from_toml_str(text, "x.toml").expect_err("should be rejected")
    }

    #[test]
    fn a_scenario_name_longer_than_a_file_name_may_be_is_refused_naming_the_key() {
        let named = |n: &str| GOOD.replace("name = \"t\"", &format!("name = \"{n}\""));
        let longest = "é".repeat(MAX_NAME_CHARS);
        assert!(LaunchFile::from_toml_str(&named(&longest), "x.toml").is_ok());
        let e = err(&named(&format!("{longest}x"))).to_string();
        assert!(e.contains("x.toml") && e.contains("name"), "{e}");
        assert!(
            e.contains(&format!("{} characters", MAX_NAME_CHARS + 1)),
            "{e}"
        );
    }

    #[test]
    fn live_addresses_default_to_the_loopback_and_bad_ones_are_refused() {
        let a = |s: &str| parse_live_address(s).map(|a| a.to_string());
        assert_eq!(a("8765").as_deref(), Ok("127.0.0.1:8765"));
        assert_eq!(a(":8765").as_deref(), Ok("127.0.0.1:8765"));
        assert_eq!(a("localhost:8765").as_deref(), Ok("127.0.0.1:8765"));
        assert_eq!(a("0.0.0.0:9000").as_deref(), Ok("0.0.0.0:9000"));
        assert_eq!(a("[::1]:9000").as_deref(), Ok("[::1]:9000"));
        for bad in [
            "",
            "0",
            "70000",
            "1.2.3:80",
            "robot:80",
            "127.0.0.1:",
            "127.0.0.1:x",
        ] {
            let e = a(bad).expect_err(bad);
            assert!(e.contains("bad live address"), "{e}");
        }
        assert!(
            LaunchFile::from_toml_str(GOOD, "x.toml")
                .unwrap()
                .live
                .address
                .is_none()
        );
        let e = err(&format!("{GOOD}\n[live]\naddress = \"nowhere:1\"\n"));
        assert!(e.to_string().contains("live.address"), "{e}");
        let ok = format!("{GOOD}\n[live]\naddress = \"9001\"\n");
        let lf = LaunchFile::from_toml_str(&ok, "x.toml").unwrap();
        assert_eq!(lf.live.address.as_deref(), Some("9001"));
    }

    #[test]
    fn good_file_parses_with_defaults() {
        let lf = LaunchFile::from_toml_str(GOOD, "x.toml").unwrap();
        assert_eq!(lf.anchors.len(), 3);
        assert_eq!(lf.planner.potential, Potential::Gm);
        assert_eq!(
            lf.planner.alpha,
            AlphaSchedule::Exponential {
                phi: 0.1,
                tau: 0.15
            }
        );
        assert_eq!(lf.rates.ts, 0.1);
        assert_eq!(lf.goal.tolerance, 0.3);
        assert_eq!(lf.estimator.kind, EstimatorKind::Obf);
    }

    #[test]
    fn syntax_error_names_the_file_and_line() {
        let e = err("this is = not [valid\n");
        let s = e.to_string();
        assert!(s.starts_with("x.toml: "), "{s}");
        assert!(s.contains("line 1"), "{s}");
    }

    #[test]
    fn wrong_type_names_the_key() {
        let e = err(&GOOD.replace("seed = 3", "seed = \"three\""));
        assert_eq!(e.key(), Some("seed"));
        assert!(e.to_string().contains("x.toml: key `seed`"), "{e}");
    }

    #[test]
    fn unknown_key_is_rejected_with_its_path() {
        let e = err(&format!("{GOOD}\n[noise]\nrange_sdt = 0.1\n"));
        let s = e.to_string();
        assert!(s.contains("range_sdt"), "{s}");
        assert!(
            s.contains("range_std"),
            "the message lists the expected keys: {s}"
        );
        assert!(e.key().unwrap().starts_with("noise"), "{s}");
    }

    #[test]
    fn unknown_potential_is_rejected() {
        let e = err(&GOOD.replace("\"gm\"", "\"gdop\""));
        assert_eq!(e.key(), Some("planner.potential"));
        assert!(e.to_string().contains("tm"), "lists the known ones: {e}");
    }

    #[test]
    fn the_paper_readings_default_to_the_projects_and_parse() {
        let lf = LaunchFile::from_toml_str(GOOD, "x.toml").unwrap();
        assert_eq!(lf.planner.tm_range_variance, TmRangeVariance::Dropped);
        assert!(lf.planner.stop_at_goal);
        assert_eq!(
            lf.planner.alpha_info_covariance,
            AlphaInfoCovariance::Current
        );
        let text = GOOD.replace("\"gm\"", "\"tm\"").replace(
            "alpha = { schedule = \"exponential\", phi = 0.1, tau = 0.15 }",
            "alpha = { schedule = \"information\", zeta = 0.05 }\n\
             tm_range_variance = \"kept\"\nstop_at_goal = false\n\
             alpha_info_covariance = \"predicted\"",
        );
        let lf = LaunchFile::from_toml_str(&text, "x.toml").unwrap();
        assert_eq!(lf.planner.tm_range_variance, TmRangeVariance::Kept);
        assert!(!lf.planner.stop_at_goal);
        assert_eq!(
            lf.planner.alpha_info_covariance,
            AlphaInfoCovariance::Predicted
        );
        assert_eq!(
            (
                TmRangeVariance::Kept.name(),
                AlphaInfoCovariance::Predicted.name()
            ),
            ("kept", "predicted")
        );
    }

    #[test]
    fn bad_paper_readings_name_the_key_and_what_is_expected() {
        let tm = GOOD.replace("\"gm\"", "\"tm\"");
        for (extra, key, want) in [
            (
                "tm_range_variance = \"keep\"",
                "planner.tm_range_variance",
                "kept",
            ),
            (
                "tm_range_variance = 1",
                "planner.tm_range_variance",
                "dropped",
            ),
            ("stop_at_goal = \"no\"", "planner.stop_at_goal", "bool"),
            (
                "alpha_info_covariance = \"next\"",
                "planner.alpha_info_covariance",
                "predicted",
            ),
        ] {
            let e = err(&format!("{tm}{extra}\n"));
            assert_eq!(e.key(), Some(key), "{extra}: {e}");
            assert!(e.to_string().contains(want), "{extra}: {e}");
        }
        // kept applies to TM only (GOOD's potential is gm)
        let e = err(&format!("{GOOD}tm_range_variance = \"kept\"\n"));
        assert_eq!(e.key(), Some("planner.tm_range_variance"), "{e}");
        assert!(e.to_string().contains("potential = \"tm\""), "{e}");
        assert!(e.to_string().contains("\"gm\""), "{e}");
        // predicted applies to eq. (28) only (GOOD's schedule is eq. 27)
        let e = err(&format!("{tm}alpha_info_covariance = \"predicted\"\n"));
        assert_eq!(e.key(), Some("planner.alpha_info_covariance"), "{e}");
        assert!(e.to_string().contains("information"), "{e}");
        // the defaults written out are accepted with any potential and schedule
        LaunchFile::from_toml_str(
            &format!(
                "{GOOD}tm_range_variance = \"dropped\"\nalpha_info_covariance = \"current\"\n\
                 stop_at_goal = true\n"
            ),
            "x.toml",
        )
        .unwrap();
    }

    #[test]
    fn too_few_anchors() {
        let e = err(&GOOD.replace("{ id = 3, x = 0.0, y = 10.0 },", ""));
        assert_eq!(e.key(), Some("anchors"));
        assert!(e.to_string().contains("at least 3"), "{e}");
    }

    #[test]
    fn collinear_anchors() {
        let e = err(&GOOD.replace(
            "{ id = 3, x = 0.0, y = 10.0 }",
            "{ id = 3, x = 20.0, y = 0.0 }",
        ));
        assert_eq!(e.key(), Some("anchors"));
        assert!(e.to_string().contains("collinear"), "{e}");
    }

    #[test]
    fn duplicate_anchor_id() {
        let e = err(&GOOD.replace("id = 3", "id = 1"));
        assert_eq!(e.key(), Some("anchors[2].id"));
    }

    #[test]
    fn negative_noise() {
        let e = err(&format!("{GOOD}\n[noise]\nv_std = -0.1\n"));
        assert_eq!(e.key(), Some("noise.v_std"));
        assert!(e.to_string().contains("expected 0 ≤ v_std ≤ 10 m/s"), "{e}");
    }

    #[test]
    fn nan_coordinate() {
        let e = err(&GOOD.replace("x = 10.0", "x = nan"));
        assert_eq!(e.key(), Some("anchors[1].x"));
    }

    #[test]
    fn missing_goal() {
        let e = err(&GOOD.replace("goal = { x = 9.0, y = 9.0 }", ""));
        assert!(e.to_string().contains("goal"), "{e}");
    }

    #[test]
    fn unknown_alpha_schedule() {
        let e = err(&GOOD.replace("exponential", "linear"));
        assert!(e.to_string().contains("planner.alpha"), "{e}");
        assert!(e.to_string().contains("information"), "{e}");
    }

    #[test]
    fn tdma_sweep_must_fit_in_ts() {
        let e = err(&format!(
            "{GOOD}\n[rates]\nranging = \"tdma\"\nuwb_slot = 0.05\n"
        ));
        assert_eq!(e.key(), Some("rates.uwb_slot"));
    }

    #[test]
    fn pipeline_section_has_defaults_and_is_checked() {
        let lf = LaunchFile::from_toml_str(GOOD, "x.toml").unwrap();
        assert_eq!(lf.pipeline, PipelineConfig::default());
        let lf = LaunchFile::from_toml_str(
            &format!("{GOOD}\n[pipeline]\ndeadline_tolerance = 2.0\n[pipeline.obf_estimator]\npriority = 40\ncpu = 1\nmlockall = true\n"),
            "x.toml",
        )
        .unwrap();
        assert_eq!(lf.pipeline.deadline_tolerance, 2.0);
        assert_eq!(lf.pipeline.rt("obf-estimator").unwrap().priority, Some(40));
        let e = err(&format!("{GOOD}\n[pipeline.apf_planner]\npriority = 0\n"));
        assert_eq!(e.key(), Some("pipeline.apf_planner.priority"));
        // restart policies
        let lf = LaunchFile::from_toml_str(
            &format!("{GOOD}\n[pipeline.recorder]\nrestart = \"always\"\nmax_restarts = 2\n"),
            "t.toml",
        )
        .unwrap();
        let r = lf.pipeline.rt("recorder").unwrap();
        assert_eq!((r.restart, r.max_restarts), (RestartPolicy::Always, 2));
        assert_eq!(
            lf.pipeline.rt("obf-estimator").unwrap().restart,
            RestartPolicy::OnFailure
        );
        let e = err(&format!(
            "{GOOD}\n[pipeline.uwb_reader]\nrestart = \"sometimes\"\n"
        ));
        assert_eq!(e.key(), Some("pipeline.uwb_reader.restart"), "{e}");
        assert!(e.to_string().contains("on-failure"), "{e}");
        let e = err(&format!(
            "{GOOD}\n[pipeline.uwb_reader]\nmax_restarts = 1000\n"
        ));
        assert_eq!(e.key(), Some("pipeline.uwb_reader.max_restarts"), "{e}");
        let e = err(&format!("{GOOD}\n[pipeline]\ndeadline_tolerance = 0.5\n"));
        assert_eq!(e.key(), Some("pipeline.deadline_tolerance"));
        let e = err(&format!("{GOOD}\n[pipeline]\nsim_step = 0.007\n"));
        assert_eq!(e.key(), Some("pipeline.sim_step"));
        assert_eq!(
            lf.pipeline.rt("obf-estimator").unwrap().wake,
            WakeStrategy::Event,
            "event by default"
        );
        let e = err(&format!("{GOOD}\n[pipeline.uwb_reader]\nprio = 3\n"));
        assert!(e.to_string().contains("prio"), "{e}");
        assert!(e.key().unwrap().starts_with("pipeline"), "{e}");
    }

    const ROBOT: &str = r#"
        [uwb]
        source = "dwm1001"
        device = "/dev/ttyACM0"
        [encoder]
        source = "serial"
        device = "/dev/ttyUSB0"
        counter_bits = 16
        [robot]
        wheel_radius = 0.05
        wheel_base = 0.3
        ticks_per_rev = 1024
    "#;

    #[test]
    fn sources_default_to_sim() {
        let lf = LaunchFile::from_toml_str(GOOD, "x.toml").unwrap();
        assert!(lf.is_simulated());
        assert_eq!(lf.uwb, UwbConfig::default());
        assert_eq!(lf.encoder, EncoderConfig::default());
        assert!(lf.serial_devices().is_empty());
        // the round robin of 3 anchors in 25 ms slots leaves a 50 ms gap in every 100 ms
        assert!((lf.uwb_gap() - 0.05).abs() < 1e-12);
    }

    /// ROBOT with the encoders on a motor board.
    fn with_base(extra: &str) -> String {
        format!(
            "{GOOD}{}\n[robot.base]\nprotocol = \"rosarduinobridge\"\ndevice = \"/dev/ttyUSB1\"\n{extra}",
            ROBOT.replace("source = \"serial\"", "source = \"base\"")
        )
    }

    #[test]
    fn a_ros2_distribution_is_taken_by_its_wire() {
        for (name, d) in [
            ("jazzy", RosDistro::Jazzy),
            ("iron", RosDistro::Jazzy),
            ("kilted", RosDistro::Jazzy),
            ("rolling", RosDistro::Jazzy),
            ("humble", RosDistro::Humble),
            ("galactic", RosDistro::Humble),
        ] {
            assert_eq!(RosDistro::from_name(name), Some(d), "{name}");
            assert_eq!(RosDistro::try_from(name.to_string()), Ok(d), "{name}");
        }
        assert_eq!(RosDistro::from_name("noetic"), None);
        // written back by its own name
        assert_eq!(
            RosDistro::from_name(RosDistro::Humble.name()),
            Some(RosDistro::Humble)
        );
    }

    #[test]
    fn a_ros2_robot_is_checked_naming_the_key() {
        let path = shipped("launch")
            .into_iter()
            .find(|p| p.ends_with("ros2-sim.toml"))
            .expect("launch/ros2-sim.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        let lf = LaunchFile::from_toml_str(&text, "ros2-sim.toml").unwrap();
        let r = lf.ros2.as_ref().unwrap();
        assert_eq!(
            (r.node.as_str(), r.namespace.as_str(), r.cmd_vel_type),
            ("ros2_bridge", "/uwbnav", CmdVelType::Twist)
        );
        assert_eq!((r.depth, r.tf_depth, r.publish_tf), (10, 100, true));
        let key = |from: &str, to: &str| {
            assert!(text.contains(from), "{from}");
            err(&text.replacen(from, to, 1)).key().map(str::to_string)
        };
        let no_truth = "ground_truth = false ";
        let cases = [
            // the odometry of a ROS 2 robot comes through the bridge
            ("source = \"ros2\"", "source = \"sim\"", "encoder.source"),
            // the safety layer needs the wheels
            ("wheel_base = 0.3 ", "", "robot.wheel_base"),
            // a simulated tag needs the simulator's truth
            ("ground_truth = true ", no_truth, "ros2.ground_truth"),
            (
                "[ros2]\n",
                "[ros2]\ncmd_vel_type = \"twist_stamped\"\n",
                "ros2.cmd_vel_type",
            ),
            ("[ros2]\n", "[ros2]\ndepth = 0\n", "ros2.depth"),
            // ROS 1 is not ROS 2
            ("[ros2]\n", "[ros2]\ndistro = \"noetic\"\n", "ros2.distro"),
            ("[ros2]\n", "[ros2]\ntf_depth = 100000\n", "ros2.tf_depth"),
            (
                "max_stamp_skew = 1.0",
                "max_stamp_skew = -1.0",
                "ros2.max_stamp_skew",
            ),
            ("[ros2]\n", "[ros2]\ntopic = \"/x\"\n", "ros2.topic"),
            (
                "[ros2]\n",
                "[ros2]\ncmd_vel_topic = \"cmd_vel\"\n",
                "ros2.cmd_vel_topic",
            ),
            (
                "[ros2]\n",
                "[ros2]\nodom_topic = \"/base//odom\"\n",
                "ros2.odom_topic",
            ),
            (
                "[ros2]\n",
                "[ros2]\npose_topic = \"/uwbnav/pose/\"\n",
                "ros2.pose_topic",
            ),
            (
                "[ros2]\n",
                "[ros2]\ntf_topic = \"/tf-static\"\n",
                "ros2.tf_topic",
            ),
            (
                "[ros2]\n",
                "[ros2]\nground_truth_topic = \"/2d/truth\"\n",
                "ros2.ground_truth_topic",
            ),
            (
                "[ros2]\n",
                "[ros2]\nnamespace = \"uwbnav\"\n",
                "ros2.namespace",
            ),
            ("[ros2]\n", "[ros2]\nnode = \"ros2 bridge\"\n", "ros2.node"),
            (
                "[ros2]\n",
                "[ros2]\nmap_frame = \"/map\"\n",
                "ros2.map_frame",
            ),
            ("[ros2]\n", "[ros2]\nbase_frame = \"\"\n", "ros2.base_frame"),
        ];
        for (from, to, want) in cases {
            assert_eq!(key(from, to).as_deref(), Some(want), "{from} -> {to}");
        }
        // names ROS 2 takes
        for (kind, name) in [
            (RosName::Topic, "/a/b_2/c"),
            (RosName::Namespace, "/"),
            (RosName::Namespace, "/robot1"),
            (RosName::Node, "_bridge2"),
            (RosName::Frame, "robot1/base_link"),
        ] {
            assert_eq!(kind.check(name), Ok(()), "{kind:?} {name}");
        }
        let e = key("[ros2]\n", "[ros2]\nnode = \"2bridge\"\n");
        assert_eq!(e.as_deref(), Some("ros2.node"));
        // "ros2" odometry without a ROS 2 robot
        let e = err(&format!(
            "{GOOD}[robot]\nwheel_base = 0.3\n[encoder]\nsource = \"ros2\"\n"
        ));
        assert_eq!(e.key(), Some("encoder.source"), "{e}");
        // a ROS 2 robot has no motor board of uwbnav's own
        let e = err(&text.replace(
            "[ros2]\n",
            "[robot.base]\nprotocol = \"rosarduinobridge\"\ndevice = \"/dev/x\"\n[ros2]\n",
        ));
        assert_eq!(e.key(), Some("robot.base"), "{e}");
    }

    #[test]
    fn a_motor_board_owns_its_port_and_drives_real_wheels_only() {
        let lf = LaunchFile::from_toml_str(&with_base(""), "x.toml").unwrap();
        let b = lf.robot.base.as_ref().unwrap();
        assert_eq!(
            (b.protocol, b.baud),
            (BaseProtocol::RosArduinoBridge, 57_600)
        );
        assert_eq!(lf.encoder.source, EncoderSource::Base);
        // 2 Ts by default
        assert!((lf.command_timeout() - 0.2).abs() < 1e-12);
        assert_eq!(
            lf.device_owners(),
            vec![
                ("uwb.device", "/dev/ttyACM0", "uwb-reader"),
                ("robot.base.device", "/dev/ttyUSB1", "motor-driver"),
            ]
        );
        // in simulation robot-sim applies the commands
        let e = err(&format!(
            "{GOOD}[robot]\nwheel_radius = 0.05\nwheel_base = 0.3\nticks_per_rev = 1024\n\
             [robot.base]\nprotocol = \"rosarduinobridge\"\ndevice = \"/dev/x\"\n"
        ));
        assert_eq!(e.key(), Some("robot.base"), "{e}");
        // one port, two owners
        let e = err(&format!(
            "{GOOD}{ROBOT}\n[robot.base]\nprotocol = \"rosarduinobridge\"\ndevice = \"/dev/ttyUSB0\"\n"
        ));
        assert_eq!(e.key(), Some("encoder.device"), "{e}");
        assert!(e.to_string().contains("one owner"), "{e}");
        // the encoders on a board that is not there
        let e = err(&format!(
            "{GOOD}{}",
            ROBOT.replace("source = \"serial\"", "source = \"base\"")
        ));
        assert_eq!(e.key(), Some("encoder.source"), "{e}");
        // a driver allowed faster than the odometry believes
        let e = err(&with_base("[motor]\nmax_wheel_speed = 3.0\n"));
        assert_eq!(e.key(), Some("motor.max_wheel_speed"), "{e}");
        assert!(e.to_string().contains("spike"), "{e}");
        let e = err(&with_base("protocol2 = 1\n"));
        assert!(e.to_string().contains("protocol2"), "{e}");
    }

    #[test]
    fn ranges_only_estimation_is_a_key_and_refuses_an_encoder_board() {
        let lf = LaunchFile::from_toml_str(
            &format!("{GOOD}[estimator]\nodometry = \"none\"\naccel_std = 0.5\n"),
            "x.toml",
        )
        .unwrap();
        assert!(!lf.uses_odometry());
        assert_eq!(lf.estimator.accel_std, 0.5);
        let lf = LaunchFile::from_toml_str(GOOD, "x.toml").unwrap();
        assert!(lf.uses_odometry());
        assert_eq!(lf.estimator.accel_std, 1.0);
        let e = err(&format!("{GOOD}{ROBOT}")
            .replace("[encoder]", "[estimator]\nodometry = \"none\"\n[encoder]"));
        assert_eq!(e.key(), Some("estimator.odometry"), "{e}");
        let e = err(&format!("{GOOD}[estimator]\naccel_std = 0.0\n"));
        assert_eq!(e.key(), Some("estimator.accel_std"), "{e}");
        let e = err(&format!("{GOOD}[estimator]\nodometry = \"wheels\"\n"));
        assert!(e.to_string().contains("wheels"), "{e}");
    }

    #[test]
    fn hardware_in_the_loop_needs_the_devices_the_fake_robot_plays() {
        let lf = LaunchFile::from_toml_str(&with_base("[hil]\n"), "x.toml").unwrap();
        assert_eq!(lf.hil.unwrap().counter_start, i64::from(i32::MAX) - 20_000);
        let e = err(&format!("{GOOD}{ROBOT}[hil]\n"));
        assert_eq!(e.key(), Some("hil"), "{e}");
        let e = err(&with_base("[hil]\ncounter_start = 2147483648\n"));
        assert_eq!(e.key(), Some("hil.counter_start"), "{e}");
        // the unkind devices: off by default
        let h = lf.hil.unwrap();
        assert_eq!((h.baud_pacing, h.usb_latency_ms), (false, 0.0));
        assert_eq!((h.motor_time_constant, h.slip), (0.0, 0.0));
        assert_eq!((h.reset_on_open, h.reset_s), (false, 1.6));
        let e = err(&with_base("[hil]\nreset_s = 11\n"));
        assert_eq!(e.key(), Some("hil.reset_s"), "{e}");
        let base = lf.robot.base.as_ref().unwrap();
        assert_eq!(base.boot_timeout, 3.0);
        let e = err(&with_base("boot_timeout = -1\n[hil]\n"));
        assert_eq!(e.key(), Some("robot.base.boot_timeout"), "{e}");
        let e = err(&with_base("[hil]\nslip = 0.6\n"));
        assert_eq!(e.key(), Some("hil.slip"), "{e}");
        let e = err(&with_base("[hil]\nusb_latency_ms = 300\n"));
        assert_eq!(e.key(), Some("hil.usb_latency_ms"), "{e}");
        // {run_dir} stands for the run's private directory
        let mut lf = LaunchFile::from_toml_str(
            &with_base("[hil]\n").replace("/dev/ttyUSB1", "{run_dir}/base"),
            "x.toml",
        )
        .unwrap();
        assert!(lf.uses_run_dir());
        lf.resolve_run_dir("/run/u/d");
        assert_eq!(lf.robot.base.unwrap().device, "/run/u/d/base");
    }

    #[test]
    fn real_sources_parse_with_their_devices_and_geometry() {
        let lf = LaunchFile::from_toml_str(&format!("{GOOD}{ROBOT}"), "x.toml").unwrap();
        assert!(!lf.is_simulated());
        assert_eq!(lf.uwb.source, UwbSource::Dwm1001);
        assert_eq!(lf.uwb.baud, 115_200);
        assert_eq!(lf.uwb.unknown_anchors, UnknownAnchors::Ignore);
        assert_eq!(lf.encoder.counter_bits, 16);
        assert_eq!(lf.robot.wheel_base, Some(0.3));
        assert_eq!(
            lf.serial_devices(),
            vec![
                ("uwb.device", "/dev/ttyACM0"),
                ("encoder.device", "/dev/ttyUSB0")
            ]
        );
        // a whole sweep per line: the gap is the update period (default Ts)
        assert_eq!(lf.uwb_gap(), 0.1);
        let lf = LaunchFile::from_toml_str(
            &format!(
                "{GOOD}{}",
                ROBOT.replace(
                    "source = \"dwm1001\"",
                    "source = \"dwm1001\"\nupdate_period = 0.2\nunknown_anchors = \"device\""
                )
            ),
            "x.toml",
        )
        .unwrap();
        assert_eq!(lf.uwb_gap(), 0.2);
        assert_eq!(lf.uwb.unknown_anchors, UnknownAnchors::Device);
    }

    #[test]
    fn real_sources_are_checked_naming_the_key() {
        let robot = format!("{GOOD}{ROBOT}");
        let e = err(&robot.replace("device = \"/dev/ttyACM0\"", ""));
        assert_eq!(e.key(), Some("uwb.device"), "{e}");
        assert!(
            e.to_string().contains("x.toml: key `uwb.device`: required"),
            "{e}"
        );
        let e = err(&robot.replace("device = \"/dev/ttyUSB0\"", "device = \" \""));
        assert_eq!(e.key(), Some("encoder.device"), "{e}");
        let e = err(&robot.replace("wheel_base = 0.3", ""));
        assert_eq!(e.key(), Some("robot.wheel_base"), "{e}");
        assert!(e.to_string().contains("encoder.source"), "{e}");
        let e = err(&robot.replace("ticks_per_rev = 1024", "ticks_per_rev = -5"));
        assert_eq!(e.key(), Some("robot.ticks_per_rev"), "{e}");
        let e = err(&robot.replace("counter_bits = 16", "counter_bits = 65"));
        assert_eq!(e.key(), Some("encoder.counter_bits"), "{e}");
        let e = err(&robot.replace("source = \"serial\"", "source = \"sim\""));
        assert_eq!(e.key(), Some("encoder.source"), "{e}");
        assert!(e.to_string().contains("simulated robot"), "{e}");
        let e = err(&robot.replace("source = \"dwm1001\"", "source = \"dw1000\""));
        assert_eq!(e.key(), Some("uwb.source"), "{e}");
        assert!(
            e.to_string().contains("dwm1001"),
            "lists the known sources: {e}"
        );
        let e = err(&format!("{robot}\n[uwb.extra]\n"));
        assert!(e.key().unwrap_or("").starts_with("uwb"), "{e}");
        let e = err(&format!("{GOOD}\n[uwb]\nreopen_interval = 0\n"));
        assert_eq!(e.key(), Some("uwb.reopen_interval"), "{e}");
        let e = err(&format!("{GOOD}\n[uwb]\nbaud = 0\n"));
        assert_eq!(e.key(), Some("uwb.baud"), "{e}");
        let e = err(&format!("{GOOD}\n[robot]\nmax_wheel_speed = 0\n"));
        assert_eq!(e.key(), Some("robot.max_wheel_speed"), "{e}");
    }

    #[test]
    fn wake_strategy_parses_per_process_and_rejects_bad_values() {
        let lf = LaunchFile::from_toml_str(
            &format!(
                "{GOOD}\n[pipeline.obf_estimator]\nwake = \"predictive\"\n\
                 [pipeline.apf_planner]\nwake = \"spin\"\n[pipeline.robot_sim]\nwake = \"event\"\n"
            ),
            "x.toml",
        )
        .unwrap();
        let wake = |role| lf.pipeline.rt(role).unwrap().wake;
        assert_eq!(wake("obf-estimator"), WakeStrategy::Predictive);
        assert_eq!(wake("apf-planner"), WakeStrategy::Spin);
        assert_eq!(wake("robot-sim"), WakeStrategy::Event);
        assert_eq!(wake("uwb-reader"), WakeStrategy::Event);
        for bad in ["\"poll\"", "\"Event\"", "1", "true", "[\"spin\"]"] {
            let e = err(&format!("{GOOD}\n[pipeline.uwb_reader]\nwake = {bad}\n"));
            let s = e.to_string();
            assert_eq!(e.key(), Some("pipeline.uwb_reader.wake"), "{bad}: {s}");
            assert!(s.starts_with("x.toml: "), "names the file: {s}");
            for name in ["event", "spin", "predictive"] {
                assert!(s.contains(name), "{bad}: lists what is expected: {s}");
            }
        }
        for w in WakeStrategy::ALL {
            assert_eq!(WakeStrategy::parse(w.name()), Some(w));
        }
        assert_eq!(WakeStrategy::parse("busy"), None);
    }

    #[test]
    fn missing_file_is_a_read_error() {
        let e = LaunchFile::from_path(Path::new("/nonexistent/x.toml")).unwrap_err();
        assert!(matches!(e, ConfigError::Read { .. }));
        assert!(e.to_string().contains("/nonexistent/x.toml"));
    }

    #[test]
    fn spread_ratio() {
        let a = |x, y| AnchorConfig {
            id: 0,
            x,
            y,
            z: 0.0,
            bias: 0.0,
        };
        let r = anchor_spread_ratio(&[a(0.0, 0.0), a(1.0, 0.0), a(0.0, 1.0), a(1.0, 1.0)]).unwrap();
        assert!((r - 1.0).abs() < 1e-12);
        let r = anchor_spread_ratio(&[a(0.0, 0.0), a(1.0, 1.0), a(2.0, 2.0)]).unwrap();
        assert!(r < 1e-12);
    }

    /// Every numeric leaf of a TOML value, with its dotted path (`anchors[2].x`).
    fn leaves(path: &str, v: &toml::Value, out: &mut Vec<(String, toml::Value)>) {
        match v {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    leaves(&p, v, out);
                }
            }
            toml::Value::Array(a) => {
                for (i, v) in a.iter().enumerate() {
                    leaves(&format!("{path}[{i}]"), v, out);
                }
            }
            toml::Value::Integer(_) | toml::Value::Float(_) => out.push((path.into(), v.clone())),
            _ => {}
        }
    }

    /// The key of [`BOUNDS`] a path falls under: `anchors[2].x` -> `anchors[i].x`,
    /// `pipeline.robot_sim.cpu` -> `pipeline.<process>.cpu`.
    fn template(path: &str) -> String {
        let mut t = path.to_string();
        for list in ["anchors", "fence.polygon"] {
            if let Some(rest) = t.strip_prefix(&format!("{list}["))
                && let Some(end) = rest.find(']')
            {
                t = format!("{list}[i]{}", &rest[end + 1..]);
            }
        }
        for (name, _) in PipelineConfig::default().sections() {
            t = t.replace(&format!("pipeline.{name}."), "pipeline.<process>.");
        }
        t
    }

    /// Keys with no physical meaning, hence no bound.
    const IDENTIFIERS: [&str; 2] = ["seed", "anchors[i].id"];

    /// A launch file that sets every optional numeric key, once per α schedule.
    fn full_files() -> Vec<toml::Value> {
        let mut pipeline = String::from("[pipeline]\nmax_degraded_estimates = 2\n");
        for (name, _) in PipelineConfig::default().sections() {
            pipeline.push_str(&format!("[pipeline.{name}]\npriority = 10\ncpu = 0\n"));
        }
        let robot = ROBOT.replace("baud = 115200", "");
        // the motor board with the encoders on it, its safety layer, hardware in the loop
        let robot = robot.replace("source = \"serial\"", "source = \"base\"")
            + "[robot.base]\nprotocol = \"rosarduinobridge\"\ndevice = \"b\"\nbaud = 57600\n\
               reopen_interval = 0.5\nreply_timeout = 0.05\n\
               [motor]\ncommand_timeout = 0.2\nmax_wheel_speed = 1.0\nmax_wheel_accel = 3.0\n\
               [hil]\ncounter_start = 5\n";
        let base = format!(
            "{GOOD}\n[estimator]\ngate_sigma = 4.0\n{}{pipeline}",
            robot.replace(
                "device = \"/dev/ttyACM0\"",
                "device = \"a\"\nupdate_period = 0.1"
            )
        );
        // the fence's margin and its polygon exclude each other: one file each
        [
            (
                "{ schedule = \"constant\", value = 30.0 }",
                "[fence]\nmargin = 2.0\nwindow = 10\nsignificance = 1e-6\n",
            ),
            (
                "{ schedule = \"exponential\", phi = 0.1, tau = 0.15 }",
                "[fence]\npolygon = [{ x = -1.0, y = -1.0 }, { x = 11.0, y = -1.0 }, \
                 { x = 11.0, y = 11.0 }, { x = -1.0, y = 11.0 }]\n",
            ),
            ("{ schedule = \"information\", zeta = 0.05 }", ""),
        ]
        .iter()
        .map(|(alpha, fence)| {
            let text = base.replace(
                "alpha = { schedule = \"exponential\", phi = 0.1, tau = 0.15 }",
                &format!("alpha = {alpha}"),
            ) + fence;
            let lf = LaunchFile::from_toml_str(&text, "full.toml").unwrap();
            toml::Value::try_from(&lf).unwrap()
        })
        // a ROS 2 robot excludes a motor board: the shipped file of one, its [ros2] in full
        .chain(std::iter::once({
            let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../launch/ros2-sim.toml");
            let text = std::fs::read_to_string(path).unwrap();
            let lf = LaunchFile::from_toml_str(&text, "ros2-sim.toml").unwrap();
            toml::Value::try_from(&lf).unwrap()
        }))
        .collect()
    }

    #[test]
    fn every_numeric_key_has_a_bound_and_every_bound_a_key() {
        let mut seen = std::collections::BTreeSet::new();
        for doc in full_files() {
            let mut out = Vec::new();
            leaves("", &doc, &mut out);
            for (path, _) in out {
                let t = template(&path);
                if IDENTIFIERS.contains(&t.as_str()) {
                    continue;
                }
                assert!(bound(&t).is_some(), "`{path}` has no bound in BOUNDS");
                seen.insert(t);
            }
        }
        for b in BOUNDS {
            assert!(
                seen.contains(b.key),
                "BOUNDS has `{}`, no launch-file key",
                b.key
            );
            assert!(
                b.min < b.max && b.min.is_finite() && b.max.is_finite(),
                "{b:?}"
            );
        }
        assert_eq!(BOUNDS.len(), seen.len());
        for k in ["anchors[i].x", "start.y", "goal.x", "robot.tag_height"] {
            let b = bound(k).unwrap();
            assert_eq!((b.min, b.max), (-MAX_COORDINATE, MAX_COORDINATE), "{k}");
        }
    }

    /// Set the value at a dotted path (`anchors[1].x`, `pipeline.recorder.cpu`).
    fn set(doc: &mut toml::Value, path: &str, v: toml::Value) {
        let mut at = doc;
        for part in path.split('.') {
            let (name, index) = match part.split_once('[') {
                Some((n, i)) => (n, Some(i.trim_end_matches(']').parse::<usize>().unwrap())),
                None => (part, None),
            };
            at = &mut at[name];
            if let Some(i) = index {
                at = &mut at[i];
            }
        }
        *at = v;
    }

    #[test]
    fn every_bound_refuses_what_lies_just_outside_it_naming_the_key_and_the_bound() {
        let docs = full_files();
        for b in BOUNDS {
            // the key in one of the files: its second anchor, its second process section
            let (doc, path, integer) = docs
                .iter()
                .find_map(|d| {
                    let mut out = Vec::new();
                    leaves("", d, &mut out);
                    out.into_iter()
                        .filter(|(p, _)| template(p) == b.key)
                        .nth(1)
                        .or_else(|| {
                            let mut out = Vec::new();
                            leaves("", d, &mut out);
                            out.into_iter().find(|(p, _)| template(p) == b.key)
                        })
                        .map(|(p, v)| (d, p, v.is_integer()))
                })
                .unwrap();
            let outside: Vec<toml::Value> = if integer {
                let below = if b.min_open { b.min } else { b.min - 1.0 };
                // an unsigned key cannot be negative: its type says so before its bound
                [below, b.max + 1.0]
                    .into_iter()
                    .filter(|v| *v >= 0.0)
                    .map(|v| toml::Value::Integer(v as i64))
                    .collect()
            } else {
                let below = if b.min_open { b.min } else { b.min.next_down() };
                let above = b.max.next_up();
                [below, above, f64::NAN, f64::INFINITY, f64::NEG_INFINITY]
                    .map(toml::Value::Float)
                    .to_vec()
            };
            assert!(!outside.is_empty(), "{}", b.key);
            for v in outside {
                let mut d = doc.clone();
                set(&mut d, &path, v.clone());
                let text = toml::to_string(&d).unwrap();
                let e = LaunchFile::from_toml_str(&text, "x.toml")
                    .expect_err(&format!("{path} = {v} accepted"));
                assert_eq!(e.key(), Some(path.as_str()), "{path} = {v}: {e}");
                let s = e.to_string();
                assert!(s.contains(&b.describe()), "{path} = {v}: {s}");
                assert!(
                    matches!(e, ConfigError::Invalid { .. }),
                    "{path} = {v}: {s}"
                );
            }
            // and the ends themselves (the lower one if it is in) are within it
            let ends = [(!b.min_open).then_some(b.min), Some(b.max)];
            for v in ends.into_iter().flatten() {
                let mut d = doc.clone();
                let v = if integer {
                    toml::Value::Integer(v as i64)
                } else {
                    toml::Value::Float(v)
                };
                set(&mut d, &path, v.clone());
                let text = toml::to_string(&d).unwrap();
                if let Err(e) = LaunchFile::from_toml_str(&text, "x.toml") {
                    // another check (a sweep longer than ts, ...) may refuse it, not the bound
                    assert!(
                        !e.to_string().contains("out of bounds"),
                        "{path} = {v}: {e}"
                    );
                }
            }
        }
    }

    #[test]
    fn an_absurd_speed_names_the_key_and_the_bound() {
        let e = err(&GOOD.replace("[planner]", "[planner]\nv_max = 1e308"));
        assert_eq!(
            e.to_string(),
            "x.toml: key `planner.v_max`: 1e308 is out of bounds: expected 0 < v_max ≤ 10 m/s"
        );
        let e = err(&GOOD.replace("x = 10.0", "x = nan"));
        assert_eq!(
            e.to_string(),
            "x.toml: key `anchors[1].x`: not a number (nan): expected -10000 ≤ x ≤ 10000 m"
        );
        let e = err(&format!("{GOOD}\n[noise]\nrange_std = 0\n"));
        assert!(e.to_string().contains("1/σρ²"), "{e}");
    }

    /// The launch files of the project: `launch/*.toml` but the crate's Cargo.toml.
    fn shipped(dir: &str) -> Vec<std::path::PathBuf> {
        let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(dir);
        let mut v: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml") && !p.ends_with("Cargo.toml"))
            .collect();
        v.sort();
        assert!(v.len() >= 5, "{v:?}");
        v
    }

    #[test]
    fn every_shipped_launch_file_loads_within_its_bounds() {
        for f in shipped("launch") {
            LaunchFile::from_path(&f).unwrap_or_else(|e| panic!("{e}"));
        }
    }

    #[test]
    fn every_value_a_shipped_campaign_sets_is_within_its_bounds() {
        for f in shipped("launch/campaigns") {
            let c: toml::Table = std::fs::read_to_string(&f).unwrap().parse().unwrap();
            let mut set = Vec::new();
            if let Some(s) = c.get("set") {
                leaves("", s, &mut set);
            }
            for axis in c.get("axes").and_then(|a| a.as_array()).unwrap() {
                for level in axis
                    .get("levels")
                    .and_then(|l| l.as_array())
                    .into_iter()
                    .flatten()
                {
                    if let Some(s) = level.get("set") {
                        leaves("", s, &mut set);
                    }
                }
                let key = axis.get("key").and_then(|k| k.as_str()).unwrap_or("");
                for v in axis
                    .get("values")
                    .and_then(|v| v.as_array())
                    .into_iter()
                    .flatten()
                {
                    leaves(key, v, &mut set);
                }
                if let Some(l) = axis.get("linspace").and_then(|l| l.as_array()) {
                    leaves(key, &l[0], &mut set);
                    leaves(key, &l[1], &mut set);
                }
            }
            assert!(!set.is_empty(), "{}", f.display());
            for (path, v) in set {
                let t = template(&path);
                if IDENTIFIERS.contains(&t.as_str()) {
                    continue;
                }
                let b = bound(&t).unwrap_or_else(|| panic!("{}: `{path}`: no bound", f.display()));
                let v = v.as_float().or(v.as_integer().map(|i| i as f64)).unwrap();
                assert!(
                    b.contains(v),
                    "{}: {path} = {v}: {}",
                    f.display(),
                    b.message(v)
                );
            }
        }
    }

    #[test]
    fn the_module_documentation_lists_every_bound() {
        let doc: String = include_str!("config.rs")
            .lines()
            .take_while(|l| l.starts_with("//!"))
            .collect::<Vec<_>>()
            .join("\n");
        for b in BOUNDS {
            let row = format!("//! | `{}` | {} |", b.key, b.describe());
            assert!(
                doc.contains(&row),
                "the module documentation lacks the row\n{row}"
            );
        }
    }

    /// GOOD with a `[fence]` section.
    fn fenced(fence: &str) -> String {
        format!("{GOOD}\n[fence]\n{fence}\n")
    }

    #[test]
    fn the_fence_defaults_to_the_hull_of_anchors_start_and_goal_plus_a_margin() {
        let lf = LaunchFile::from_toml_str(GOOD, "x.toml").unwrap();
        assert!(lf.fence.enabled);
        assert_eq!(
            (lf.fence.window, lf.fence.significance),
            (10, 1e-6),
            "the χ² test's defaults"
        );
        let f = lf.fence();
        assert_eq!(f.margin(), Some(DEFAULT_FENCE_MARGIN));
        // GOOD: anchors (0, 0), (10, 0), (0, 10); the goal (9, 9) is outside their triangle,
        // so it is a vertex of the hull
        assert_eq!(f.vertices().len(), 4, "{f:?}");
        assert!((f.clearance([9.0, 9.0]) - DEFAULT_FENCE_MARGIN).abs() < 1e-12);
        assert!(f.contains([9.0 + 2.0, 9.0 + 2.0]));
        assert!(!f.contains([-3.5, 5.0]));
        let lf = LaunchFile::from_toml_str(&fenced("margin = 0.5"), "x.toml").unwrap();
        assert!(!lf.fence().contains([-0.6, 5.0]));
        let lf = LaunchFile::from_toml_str(&fenced("enabled = false"), "x.toml").unwrap();
        assert_eq!(lf.fence(), Fence::Off);
    }

    #[test]
    fn a_fence_polygon_is_the_area_and_bad_ones_name_the_key() {
        let square = "polygon = [{ x = -1, y = -1 }, { x = 12, y = -1 }, { x = 12, y = 12 }, \
                      { x = -1, y = 12 }]";
        let lf = LaunchFile::from_toml_str(&fenced(square), "x.toml").unwrap();
        let f = lf.fence();
        assert_eq!(f.kind(), "polygon");
        assert!((f.clearance([5.0, 5.0]) - 6.0).abs() < 1e-12);
        assert!(!f.contains([12.5, 5.0]));
        // either orientation
        let cw = "polygon = [{ x = -1, y = -1 }, { x = -1, y = 12 }, { x = 12, y = 12 }, \
                  { x = 12, y = -1 }]";
        assert!(LaunchFile::from_toml_str(&fenced(cw), "x.toml").is_ok());
        for (fence, key, want) in [
            (
                "polygon = [{ x = 0, y = 0 }, { x = 1, y = 0 }]",
                "fence.polygon",
                "at least 3",
            ),
            (
                "polygon = [{ x = -1, y = -1 }, { x = 12, y = 12 }, { x = 12, y = -1 }, \
                 { x = -1, y = 12 }]",
                "fence.polygon",
                "not simple",
            ),
            (
                "polygon = [{ x = 0, y = 0 }, { x = 5, y = 5 }, { x = 12, y = 12 }]",
                "fence.polygon",
                "no area",
            ),
            (
                "polygon = [{ x = 3, y = 3 }, { x = 12, y = 3 }, { x = 12, y = 12 }, \
                 { x = 3, y = 12 }]",
                "fence.polygon",
                "the start (1, 1) lies outside the polygon, 2.828 m from it",
            ),
            (
                "polygon = [{ x = 0, y = 0 }, { x = 8, y = 0 }, { x = 8, y = 8 }, { x = 0, y = 8 }]",
                "fence.polygon",
                "the goal (9, 9) lies outside the polygon, 1.414 m from it",
            ),
            (
                &format!("margin = 1.0\n{square}"),
                "fence.margin",
                "give one of the two",
            ),
            (
                "polygon = [{ x = 0, y = 0 }, { x = 5, y = 0 }, { x = nan, y = 5 }]",
                "fence.polygon[2].x",
                "not a number",
            ),
            ("window = 0", "fence.window", "1 ≤ window ≤ 100"),
            ("significance = 0.5", "fence.significance", "≤ 0.1"),
            ("margin = -1", "fence.margin", "0 ≤ margin"),
            ("polygon = [{ x = 0, z = 0 }]", "fence.polygon[0]", "z"),
            ("radius = 3", "fence", "radius"),
        ] {
            let e = err(&fenced(fence));
            assert!(e.key().is_some_and(|k| k.starts_with(key)), "{fence}: {e}");
            assert!(e.to_string().contains(want), "{fence}: {e}");
        }
        let many: Vec<String> = (0..=MAX_FENCE_VERTICES)
            .map(|i| {
                let a = i as f64 / (MAX_FENCE_VERTICES + 1) as f64 * std::f64::consts::TAU;
                format!(
                    "{{ x = {}, y = {} }}",
                    5.0 + 20.0 * a.cos(),
                    5.0 + 20.0 * a.sin()
                )
            })
            .collect();
        let e = err(&fenced(&format!("polygon = [{}]", many.join(", "))));
        assert_eq!(e.key(), Some("fence.polygon"), "{e}");
        assert!(e.to_string().contains("at most 256"), "{e}");
        assert_eq!(
            bound("fence.window").unwrap().max,
            f64::from(MAX_RESIDUAL_WINDOW)
        );
    }

    #[test]
    fn every_shipped_launch_file_is_fenced_with_room_around_its_start_and_goal() {
        for f in shipped("launch") {
            let lf = LaunchFile::from_path(&f).unwrap();
            let fence = lf.fence();
            assert_eq!(fence.kind(), "hull+margin", "{}", f.display());
            for p in [[lf.start.x, lf.start.y], [lf.goal.x, lf.goal.y]] {
                assert!(
                    fence.clearance(p) >= DEFAULT_FENCE_MARGIN - 1e-9,
                    "{}: {p:?}",
                    f.display()
                );
            }
        }
    }

    #[test]
    fn anchors_far_out_are_out_of_bounds_not_collinear() {
        let far = GOOD
            .replace("x = 0.0, y = 0.0 }", "x = 1e300, y = 0.0 }")
            .replace("x = 10.0, y = 0.0", "x = 1e300, y = 1e300");
        let e = err(&far);
        assert_eq!(e.key(), Some("anchors[0].x"), "{e}");
        assert!(!e.to_string().contains("collinear"), "{e}");
        assert!(
            e.to_string().contains("expected -10000 ≤ x ≤ 10000 m"),
            "{e}"
        );
    }

    #[test]
    fn collinear_only_for_collinear_anchors_at_any_scale() {
        let a = |x, y| AnchorConfig {
            id: 0,
            x,
            y,
            z: 0.0,
            bias: 0.0,
        };
        // the same right triangle at every scale: the same spread ratio
        let triangle = |k: f64| AnchorSpread::of(&[a(0.0, 0.0), a(k, 0.0), a(0.0, 2.0 * k)]);
        let unit = triangle(1.0).unwrap().ratio();
        assert!(unit > 0.1, "{unit}");
        for scale in [1e-3, 1e4, 1e300, 1e307] {
            let s = triangle(scale).unwrap();
            assert!((s.ratio() - unit).abs() < 1e-12, "scale {scale}: {s:?}");
            assert!(
                s.across.is_finite() && s.across > 0.0,
                "scale {scale}: {s:?}"
            );
        }
        // collinear anchors far from the origin: exactly collinear
        let s =
            AnchorSpread::of(&[a(9000.0, 9000.0), a(9000.5, 9000.5), a(9001.0, 9001.0)]).unwrap();
        assert!(s.ratio() < 1e-20, "{s:?}");
        assert!(AnchorSpread::of(&[a(f64::NAN, 0.0), a(1.0, 0.0)]).is_none());
        // and so in a launch file: collinear is said of collinear anchors only
        let e = err(&GOOD
            .replace("x = 0.0, y = 0.0 }", "x = 9000.0, y = 9000.0 }")
            .replace("x = 10.0, y = 0.0 }", "x = 9000.5, y = 9000.5 }")
            .replace("x = 0.0, y = 10.0 }", "x = 9001.0, y = 9001.0 }"));
        assert_eq!(e.key(), Some("anchors"));
        assert!(e.to_string().contains("the anchors are collinear"), "{e}");
        // a tiny triangle is small, not collinear
        LaunchFile::from_toml_str(
            &GOOD
                .replace("x = 10.0, y = 0.0 }", "x = 0.001, y = 0.0 }")
                .replace("x = 0.0, y = 10.0 }", "x = 0.0, y = 0.001 }"),
            "x.toml",
        )
        .unwrap();
    }

    proptest::proptest! {
        /// Whatever the text, parsing returns a value or an error, never a panic.
        #[test]
        fn parser_never_panics(s in ".{0,400}") {
            let _ = LaunchFile::from_toml_str(&s, "fuzz.toml");
        }
        /// Mutations of a good file never panic either.
        #[test]
        fn mutated_good_file_never_panics(cut in 0usize..400, junk in "[ -~]{0,12}") {
            let mut s = GOOD.to_string();
            let at = cut.min(s.len());
            let at = (0..=at).rev().find(|i| s.is_char_boundary(*i)).unwrap_or(0);
            s.insert_str(at, &junk);
            let _ = LaunchFile::from_toml_str(&s, "fuzz.toml");
        }
    }
}
