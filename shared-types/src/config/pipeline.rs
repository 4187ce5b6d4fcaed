//! The `[pipeline]` section: the real-time process pipeline of `uwbnav launch` (deadline
//! tolerance, the simulator's step) and the settings of each process (`[pipeline.<process>]`:
//! scheduling, CPU, wake strategy, restarts).

use std::fmt;

use serde::{Deserialize, Serialize};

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::fixtures::*;
    use crate::config::*;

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
}
