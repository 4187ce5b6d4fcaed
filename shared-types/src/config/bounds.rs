//! The physical bounds of every numeric launch-file key ([`BOUNDS`], one table, listed in the
//! launch-file reference of the [`config`](super) module) and the other limits a launch file is
//! held to: the coordinate range, the anchors' spread, the length of a scenario name.

use super::LaunchFile;
use super::arena::AnchorConfig;
use super::fence::FenceVertex;
use super::pipeline::ProcessRtConfig;
use super::planner::AlphaSchedule;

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
    pub(super) fn values_in(&self, lf: &LaunchFile) -> Vec<(String, f64)> {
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
    "noise.range_outage.start": 0 <= v <= 1e6, "s",
        one(|l| l.noise.range_outage.map(|o| o.start)), "simulated time from the run's start";
    "noise.range_outage.duration": 0 < v <= 1e6, "s",
        one(|l| l.noise.range_outage.map(|o| o.duration));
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
///
/// [`AnchorSpread::ratio`]: super::AnchorSpread::ratio
pub const MIN_ANCHOR_SPREAD_RATIO: f64 = 1e-6;

/// The longest scenario `name`, in characters. The name goes into the default recording's
/// file name, the summary and every recording's metadata; a file name has at most 255 bytes.
pub const MAX_NAME_CHARS: usize = 100;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::fixtures::*;
    use crate::config::*;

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
            "{GOOD}\n[estimator]\ngate_sigma = 4.0\n{}{pipeline}\
             [noise]\nrange_outage = {{ start = 2.0, duration = 1.5 }}\n",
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
        let doc: String = include_str!("mod.rs")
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
}
