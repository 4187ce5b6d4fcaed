//! What a launch file's values say of one another, checked once every key is within its
//! bound ([`LaunchFile::validate`]): anchors distinct and not collinear, a sweep within
//! `rates.ts`, the fence polygon, the devices and geometry of real sources, a ROS 2 robot,
//! hardware in the loop; and [`ConfigError`], the error every launch-file problem is, naming
//! the file and the key.

use crate::MAX_ANCHORS;
use crate::geometry::{self, Point};

use super::LaunchFile;
use super::arena::AnchorSpread;
use super::bounds::{BOUNDS, MAX_NAME_CHARS, MIN_ANCHOR_SPREAD_RATIO};
use super::estimator::OdometryUse;
use super::fence::MAX_FENCE_VERTICES;
use super::live::parse_live_address;
use super::planner::{AlphaInfoCovariance, AlphaSchedule, Potential, TmRangeVariance};
use super::rates::RangingMode;
use super::ros2::RosName;
use super::sources::{EncoderSource, UwbSource};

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

impl LaunchFile {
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
}

/// Whether `step` divides `period` into a whole number of steps (to 1 ns).
fn divides(step: f64, period: f64) -> bool {
    let (s, p) = (crate::s_to_ns(step), crate::s_to_ns(period));
    s > 0 && p % s == 0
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
    use crate::config::fixtures::*;
    use crate::config::*;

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
    fn tdma_sweep_must_fit_in_ts() {
        let e = err(&format!(
            "{GOOD}\n[rates]\nranging = \"tdma\"\nuwb_slot = 0.05\n"
        ));
        assert_eq!(e.key(), Some("rates.uwb_slot"));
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
}
