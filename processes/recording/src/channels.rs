//! The channels of a uwbnav recording: every IPC sample, exactly, plus ROS mirrors.
//!
//! Why two kinds of channel. The *exact* channels (topic = the IPC topic, schema
//! `uwbnav_msgs/msg/<Type>`) hold each sample field by field, in declaration order, encoded
//! as CDR through the sample's own serde derive: decoding gives back the sample that was on
//! the wire bit for bit, which is what replay, `uwbnav diff` and `uwbnav latency` need (a
//! NaN keeps its payload, a monotonic stamp keeps its nanoseconds). The *mirrors*
//! (`ros/...`, standard `geometry_msgs`) exist only so that Foxglove and the ROS 2 tools show
//! the estimate, the command and the truth with their usual panels (a pose with its
//! covariance ellipse, a twist); they lose information (the 3×3 Γ inside a 6×6, stamps as
//! ROS times) and are never read back. `sys/latency` is derived by the recorder
//! ([`crate::latency`]) so that a recording carries its latency figures for any tool.
//!
//! Each `ros2msg` text is written here by hand, next to the Rust type it describes, one
//! comment line (what and in which unit) and one field per field; the tests check that the
//! field names follow serde's order and that the CDR sizes the text implies are those serde
//! writes, and `tests/check_recordings.sh` decodes a recording with the Python
//! `mcap-ros2-support` reader.

use uwbnav_types::samples::{
    Control, GroundTruth, Header, Health, PlannerCommand, PoseEstimate, Progress, TOPIC_CONTROL,
    TOPIC_GROUND_TRUTH, TOPIC_HEALTH, TOPIC_PLANNER_COMMAND, TOPIC_POSE_ESTIMATE, TOPIC_PROGRESS,
    TOPIC_UWB_RANGE, TOPIC_WHEEL_ODOMETRY, UwbRange, WheelOdometry,
};

use crate::MESSAGE_ENCODING;
pub use crate::latency::LatencyRecord;
use crate::reader::{RecordedChannel, Recording};
use crate::ros2::{self, CdrError};
use crate::writer::{RecordingWriter, WriteError};

/// Mirror of `estimate/pose` for Foxglove: `geometry_msgs/msg/PoseWithCovarianceStamped`.
pub const TOPIC_ROS_ESTIMATE: &str = "ros/estimate/pose";
/// Mirror of `planner/command`: `geometry_msgs/msg/TwistStamped`.
pub const TOPIC_ROS_COMMAND: &str = "ros/planner/command";
/// Mirror of `sim/truth`: `geometry_msgs/msg/PoseStamped`.
pub const TOPIC_ROS_TRUTH: &str = "ros/sim/truth";
/// The recorder's latency records ([`LatencyRecord`], `uwbnav_msgs/msg/Latency`).
pub const TOPIC_LATENCY: &str = "sys/latency";
/// Frame of the estimate and the truth mirrors.
pub const FRAME_MAP: &str = "map";
/// Frame of the command mirror.
pub const FRAME_BASE_LINK: &str = "base_link";

/// Schema name of the `sys/latency` channel.
pub const LATENCY_SCHEMA: &str = "uwbnav_msgs/msg/Latency";

/// The exact channels: IPC topic and schema name, in the order of
/// [`uwbnav_types::samples::ALL_TOPICS`].
pub const EXACT_CHANNELS: [(&str, &str); 8] = [
    (TOPIC_UWB_RANGE, "uwbnav_msgs/msg/UwbRange"),
    (TOPIC_WHEEL_ODOMETRY, "uwbnav_msgs/msg/WheelOdometry"),
    (TOPIC_POSE_ESTIMATE, "uwbnav_msgs/msg/PoseEstimate"),
    (TOPIC_PLANNER_COMMAND, "uwbnav_msgs/msg/PlannerCommand"),
    (TOPIC_GROUND_TRUTH, "uwbnav_msgs/msg/GroundTruth"),
    (TOPIC_HEALTH, "uwbnav_msgs/msg/Health"),
    (TOPIC_PROGRESS, "uwbnav_msgs/msg/Progress"),
    (TOPIC_CONTROL, "uwbnav_msgs/msg/Control"),
];

/// The schema name an exact topic must carry (`None`: not an exact topic).
pub fn exact_schema_name(topic: &str) -> Option<&'static str> {
    EXACT_CHANNELS
        .iter()
        .find(|(t, _)| *t == topic)
        .map(|(_, s)| *s)
}

/// Any IPC sample, as recorded on its exact channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AnySample {
    /// `uwb/range`.
    Range(UwbRange),
    /// `odom/wheel`.
    Odometry(WheelOdometry),
    /// `estimate/pose`.
    Estimate(PoseEstimate),
    /// `planner/command`.
    Command(PlannerCommand),
    /// `sim/truth`.
    Truth(GroundTruth),
    /// `sys/health`.
    Health(Health),
    /// `sys/progress`.
    Progress(Progress),
    /// `sys/control`.
    Control(Control),
}

impl AnySample {
    /// The IPC topic (and exact channel) of the sample.
    pub fn topic(&self) -> &'static str {
        match self {
            AnySample::Range(_) => TOPIC_UWB_RANGE,
            AnySample::Odometry(_) => TOPIC_WHEEL_ODOMETRY,
            AnySample::Estimate(_) => TOPIC_POSE_ESTIMATE,
            AnySample::Command(_) => TOPIC_PLANNER_COMMAND,
            AnySample::Truth(_) => TOPIC_GROUND_TRUTH,
            AnySample::Health(_) => TOPIC_HEALTH,
            AnySample::Progress(_) => TOPIC_PROGRESS,
            AnySample::Control(_) => TOPIC_CONTROL,
        }
    }

    /// The sample's header.
    pub fn header(&self) -> &Header {
        match self {
            AnySample::Range(s) => &s.header,
            AnySample::Odometry(s) => &s.header,
            AnySample::Estimate(s) => &s.header,
            AnySample::Command(s) => &s.header,
            AnySample::Truth(s) => &s.header,
            AnySample::Health(s) => &s.header,
            AnySample::Progress(s) => &s.header,
            AnySample::Control(s) => &s.header,
        }
    }

    /// The sample's header, to change.
    pub fn header_mut(&mut self) -> &mut Header {
        match self {
            AnySample::Range(s) => &mut s.header,
            AnySample::Odometry(s) => &mut s.header,
            AnySample::Estimate(s) => &mut s.header,
            AnySample::Command(s) => &mut s.header,
            AnySample::Truth(s) => &mut s.header,
            AnySample::Health(s) => &mut s.header,
            AnySample::Progress(s) => &mut s.header,
            AnySample::Control(s) => &mut s.header,
        }
    }

    /// The sample encoded as CDR for its exact channel.
    pub fn encode(&self) -> Result<Vec<u8>, CdrError> {
        match self {
            AnySample::Range(s) => ros2::encode(s),
            AnySample::Odometry(s) => ros2::encode(s),
            AnySample::Estimate(s) => ros2::encode(s),
            AnySample::Command(s) => ros2::encode(s),
            AnySample::Truth(s) => ros2::encode(s),
            AnySample::Health(s) => ros2::encode(s),
            AnySample::Progress(s) => ros2::encode(s),
            AnySample::Control(s) => ros2::encode(s),
        }
    }
}

/// Why a recorded message could not be decoded.
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    /// An exact topic whose schema is not the one uwbnav writes for it.
    #[error(
        "topic {topic} has schema `{found}`, expected `{expected}` (not a uwbnav recording, \
         or one from an incompatible version)"
    )]
    Schema {
        /// The topic.
        topic: String,
        /// The schema name in the file.
        found: String,
        /// The schema name uwbnav writes.
        expected: &'static str,
    },
    /// An exact topic whose messages are not CDR.
    #[error("topic {topic} has message encoding `{found}`, expected `cdr`")]
    Encoding {
        /// The topic.
        topic: String,
        /// The encoding in the file.
        found: String,
    },
    /// The payload is not a valid CDR message of the schema.
    #[error("topic {topic}: {source}")]
    Cdr {
        /// The topic.
        topic: String,
        /// Why.
        source: CdrError,
    },
}

/// Schema text of a message: one `# comment` line and one `type name` line per field.
fn msg(fields: &[(&str, &str, &str)]) -> String {
    let mut s = String::new();
    for (ty, name, doc) in fields {
        s.push_str("# ");
        s.push_str(doc);
        s.push('\n');
        s.push_str(ty);
        s.push(' ');
        s.push_str(name);
        s.push('\n');
    }
    s
}

/// Type of the nested header in the schema texts.
const HEADER_TYPE: &str = "uwbnav_msgs/Header";
/// Type of the nested stream counters.
const STREAM_HEALTH_TYPE: &str = "uwbnav_msgs/StreamHealth";

fn header_msg() -> String {
    msg(&[
        ("uint64", "seq", "per publisher, from 0, without gaps"),
        (
            "int64",
            "stamp_ns",
            "pipeline time at which the content was valid, ns (simulated time in simulation)",
        ),
        (
            "uint64",
            "origin_mono_ns",
            "CLOCK_MONOTONIC at the acquisition of the measurement behind this sample, ns",
        ),
        (
            "uint64",
            "publish_mono_ns",
            "CLOCK_MONOTONIC just before publication, ns",
        ),
        (
            "uint64",
            "cause_seq",
            "seq of the input sample that caused this one (0 when none)",
        ),
    ])
}

fn stream_health_msg() -> String {
    msg(&[
        ("uint8[24]", "name", "the input topic, UTF-8, NUL padded"),
        ("uint64", "received", "samples received"),
        (
            "uint64",
            "missed_deadlines",
            "deadlines missed (after the first sample)",
        ),
        (
            "uint64",
            "rejected",
            "samples rejected (invalid content, out of order, unknown anchor)",
        ),
        ("uint64", "lost", "samples lost (gaps in seq)"),
    ])
}

const HDR: (&str, &str, &str) = (HEADER_TYPE, "header", "common header");

/// Main definition text of an exact topic's schema (without its dependencies).
fn main_text(topic: &str) -> Option<String> {
    let text = match topic {
        TOPIC_UWB_RANGE => msg(&[
            (
                HEADER_TYPE,
                "header",
                "common header; stamp_ns is when the range was taken",
            ),
            ("uint32", "anchor_id", "the anchor's device id"),
            (
                "uint32",
                "quality",
                "quality bits (1: simulated non-line-of-sight outlier)",
            ),
            ("float64[3]", "anchor", "the anchor's position x, y, z, m"),
            ("float64", "range", "measured distance, m"),
            ("float64", "variance", "variance of the range, m^2"),
            (
                "int64",
                "epoch_ns",
                "pipeline time of the epoch (end of the sweep) this range belongs to, ns",
            ),
            ("uint64", "epoch", "index of the epoch (sweep) from 0"),
            (
                "uint32",
                "slot",
                "slot of this anchor within the sweep, 0 .. sweep_len - 1 (the last completes it)",
            ),
            ("uint32", "sweep_len", "number of anchors in a sweep"),
        ]),
        TOPIC_WHEEL_ODOMETRY => msg(&[
            (
                HEADER_TYPE,
                "header",
                "common header; stamp_ns is the end of the interval",
            ),
            ("float64", "v", "mean forward speed over the interval, m/s"),
            (
                "float64",
                "omega",
                "mean turn rate over the interval, rad/s",
            ),
            (
                "float64",
                "dt",
                "length of the interval, s (0 for the very first sample)",
            ),
        ]),
        TOPIC_POSE_ESTIMATE => msg(&[
            (
                HEADER_TYPE,
                "header",
                "common header; stamp_ns is the epoch, origin_mono_ns the acquisition of the \
                 newest range used, cause_seq the seq of that range",
            ),
            ("float64", "x", "x, m"),
            ("float64", "y", "y, m"),
            ("float64", "theta", "heading, rad, in (-pi, pi]"),
            (
                "float64[9]",
                "cov",
                "covariance Gamma of (x, y, theta), row major, m^2, m rad, rad^2",
            ),
            (
                "uint64",
                "oldest_origin_mono_ns",
                "CLOCK_MONOTONIC at the acquisition of the oldest range used, ns (0 without ranges)",
            ),
            (
                "uint32",
                "flags",
                "estimator bits 0-7; 256 uwb deadline, 512 degraded, 1024 odometry stale",
            ),
            ("uint32", "ranges_used", "ranges used by the update"),
            (
                "uint32",
                "ranges_rejected",
                "ranges rejected by the update's validation",
            ),
            (
                "uint32",
                "epoch",
                "index of the sweep (epoch) the ranges belonged to",
            ),
            (
                "uint32",
                "trigger",
                "what ran the update: 0 complete sweep, 1 next sweep, 2 uwb deadline, 3 odometry deadline",
            ),
            ("uint32", "reserved", "padding, zero"),
            (
                "uint64",
                "last_range_seq",
                "highest uwb/range seq received when the update ran (2^64-1 before the first)",
            ),
            (
                "uint64",
                "last_odometry_seq",
                "highest odom/wheel seq received when the update ran (2^64-1 before the first)",
            ),
        ]),
        TOPIC_PLANNER_COMMAND => msg(&[
            (
                HEADER_TYPE,
                "header",
                "common header; stamp_ns and origin_mono_ns are the estimate's, cause_seq its seq",
            ),
            ("float64", "v", "forward speed, m/s"),
            ("float64", "omega", "turn rate, rad/s"),
            (
                "float64",
                "alpha",
                "alpha used (weight of the goal potential)",
            ),
            ("float64", "gamma", "step length gamma, m"),
            ("float64", "v_goal", "V_goal at the estimate"),
            (
                "float64",
                "v_tilde",
                "uncertainty potential at the estimate",
            ),
            (
                "float64[2]",
                "grad",
                "gradient of V_tot at the estimate (x, y)",
            ),
            ("uint32", "step", "planner step index"),
            (
                "uint8",
                "status",
                "0 moving, 1 probing, 2 holding, 3 reached, 4 step limit",
            ),
            (
                "uint8",
                "hold_reason",
                "why the pipeline held: 0 none, 1 estimate deadline, 2 degraded estimates",
            ),
            (
                "uint8",
                "trigger",
                "what made the planner publish: 0 an estimate, 1 the estimate deadline",
            ),
            ("uint8", "reserved", "padding, zero"),
        ]),
        TOPIC_GROUND_TRUTH => msg(&[
            (
                HEADER_TYPE,
                "header",
                "common header; stamp_ns is simulated time, cause_seq the command in force",
            ),
            ("float64", "x", "x, m"),
            ("float64", "y", "y, m"),
            ("float64", "theta", "heading, rad (unwrapped)"),
            (
                "float64",
                "v",
                "forward speed applied during the step that ended at stamp_ns, m/s",
            ),
            (
                "float64",
                "omega",
                "turn rate applied during that step, rad/s",
            ),
            (
                "float64",
                "dt",
                "length of that step, s (0 for the first sample)",
            ),
        ]),
        TOPIC_HEALTH => msg(&[
            (
                HEADER_TYPE,
                "header",
                "common header; stamp_ns is the latest pipeline time the process knows",
            ),
            (
                "uint8[24]",
                "process",
                "the process's role, UTF-8, NUL padded",
            ),
            ("uint32", "pid", "the process id"),
            ("uint32", "n_streams", "valid entries of streams"),
            (
                "uwbnav_msgs/StreamHealth[4]",
                "streams",
                "counters of the input streams",
            ),
            (
                "uint64",
                "cycle_overruns",
                "cycles that ran past their deadline",
            ),
            ("uint64", "cycles", "cycles run"),
            (
                "uint32",
                "state",
                "0 starting up, 1 ready, 2 running, 3 exiting",
            ),
            ("uint32", "reserved", "padding, zero"),
        ]),
        TOPIC_PROGRESS => msg(&[
            HDR,
            (
                "uint8[24]",
                "process",
                "the process's role, UTF-8, NUL padded",
            ),
            ("uint8[24]", "input", "the input topic, UTF-8, NUL padded"),
            ("uint64", "watermark", "highest input seq fully processed"),
            (
                "uint64",
                "outputs",
                "samples published on the output topic so far (the next output's seq)",
            ),
        ]),
        TOPIC_CONTROL => msg(&[
            HDR,
            ("uint32", "command", "1 start, 2 deadline (lockstep replay)"),
            ("uint32", "reserved", "padding, zero"),
            (
                "uint8[24]",
                "input",
                "for a deadline: the input topic whose deadline is declared missed, NUL padded",
            ),
        ]),
        _ => return None,
    };
    Some(text)
}

fn latency_msg() -> String {
    msg(&[
        ("uint64", "command_seq", "seq of the planner command"),
        (
            "uint64",
            "estimate_seq",
            "seq of the estimate it was planned from",
        ),
        (
            "uint64",
            "range_seq",
            "seq of the newest range of that estimate",
        ),
        (
            "uint64",
            "e2e_ns",
            "acquisition of that range -> publication of the command, ns",
        ),
        (
            "uint64",
            "acquisition_to_range_ns",
            "acquisition of the range -> its publication on uwb/range, ns (0: unknown)",
        ),
        (
            "uint64",
            "range_to_estimate_ns",
            "publication of the range -> publication of the estimate, ns (0: unknown)",
        ),
        (
            "uint64",
            "estimate_to_command_ns",
            "publication of the estimate -> publication of the command, ns",
        ),
    ])
}

/// The full `ros2msg` schema text (definition and dependencies) of an exact topic.
pub fn exact_schema_text(topic: &str) -> Option<String> {
    let main = main_text(topic)?;
    let header = header_msg();
    let streams = stream_health_msg();
    let mut deps = vec![(HEADER_TYPE, header.as_str())];
    if topic == TOPIC_HEALTH {
        deps.push((STREAM_HEALTH_TYPE, streams.as_str()));
    }
    Some(ros2::schema_text(&main, &deps))
}

/// Schema name and text of `sys/latency`.
pub fn latency_schema() -> (&'static str, String) {
    (LATENCY_SCHEMA, ros2::schema_text(&latency_msg(), &[]))
}

/// Add every channel of a uwbnav recording: the exact channels, the ROS mirrors and
/// `sys/latency`.
pub fn add_channels(w: &mut RecordingWriter) -> Result<(), WriteError> {
    for (topic, schema) in EXACT_CHANNELS {
        if let Some(text) = exact_schema_text(topic) {
            w.add_topic(topic, schema, &text)?;
        }
    }
    let (name, text) = ros2::pose_with_covariance_stamped_schema();
    w.add_topic(TOPIC_ROS_ESTIMATE, name, &text)?;
    let (name, text) = ros2::twist_stamped_schema();
    w.add_topic(TOPIC_ROS_COMMAND, name, &text)?;
    let (name, text) = ros2::pose_stamped_schema();
    w.add_topic(TOPIC_ROS_TRUTH, name, &text)?;
    let (name, text) = latency_schema();
    w.add_topic(TOPIC_LATENCY, name, &text)?;
    Ok(())
}

fn encode_for<T: serde::Serialize>(topic: &str, m: &T) -> Result<Vec<u8>, WriteError> {
    ros2::encode(m).map_err(|source| WriteError::Encode {
        topic: topic.to_string(),
        source,
    })
}

fn ros_header(stamp_ns: i64, frame: &str) -> ros2::Header {
    ros2::Header {
        stamp: ros2::Time::from_ns(stamp_ns),
        frame_id: frame.to_string(),
    }
}

/// The `ros/estimate/pose` mirror of an estimate: Γ of (x, y, θ) placed at (x, y, yaw) of
/// the 6×6 covariance of (x, y, z, roll, pitch, yaw); z, roll and pitch have variance 0.
pub fn estimate_mirror(e: &PoseEstimate) -> ros2::PoseWithCovarianceStamped {
    const AT: [usize; 3] = [0, 1, 5];
    let mut covariance = [0.0; 36];
    for (r, &r6) in AT.iter().enumerate() {
        for (c, &c6) in AT.iter().enumerate() {
            covariance[r6 * 6 + c6] = e.cov[r * 3 + c];
        }
    }
    ros2::PoseWithCovarianceStamped {
        header: ros_header(e.header.stamp_ns, FRAME_MAP),
        pose: ros2::PoseWithCovariance {
            pose: ros2::Pose {
                position: ros2::Point {
                    x: e.x,
                    y: e.y,
                    z: 0.0,
                },
                orientation: ros2::Quaternion::from_yaw(e.theta),
            },
            covariance,
        },
    }
}

/// The `ros/planner/command` mirror of a command: linear x = v, angular z = ω.
pub fn command_mirror(c: &PlannerCommand) -> ros2::TwistStamped {
    ros2::TwistStamped {
        header: ros_header(c.header.stamp_ns, FRAME_BASE_LINK),
        twist: ros2::Twist {
            linear: ros2::Vector3 {
                x: c.v,
                y: 0.0,
                z: 0.0,
            },
            angular: ros2::Vector3 {
                x: 0.0,
                y: 0.0,
                z: c.omega,
            },
        },
    }
}

/// The `ros/sim/truth` mirror of the ground truth.
pub fn truth_mirror(t: &GroundTruth) -> ros2::PoseStamped {
    ros2::PoseStamped {
        header: ros_header(t.header.stamp_ns, FRAME_MAP),
        pose: ros2::Pose {
            position: ros2::Point {
                x: t.x,
                y: t.y,
                z: 0.0,
            },
            orientation: ros2::Quaternion::from_yaw(t.theta),
        },
    }
}

/// Write a sample on its exact channel and, for the estimate, the command and the truth, on
/// its ROS mirror. Log time and publish time are the sample's `publish_mono_ns`.
pub fn write_sample(w: &mut RecordingWriter, s: &AnySample) -> Result<(), WriteError> {
    write_sample_at(w, s, s.header().publish_mono_ns)
}

/// [`write_sample`] with the log time `log_time_ns` (the recorder's: the wall clock at
/// receipt); the publish time stays the sample's `publish_mono_ns`.
pub fn write_sample_at(
    w: &mut RecordingWriter,
    s: &AnySample,
    log_time_ns: u64,
) -> Result<(), WriteError> {
    let (t, log) = (s.header().publish_mono_ns, log_time_ns);
    let topic = s.topic();
    let data = s.encode().map_err(|source| WriteError::Encode {
        topic: topic.to_string(),
        source,
    })?;
    w.write(topic, log, t, &data)?;
    let mirror = match s {
        AnySample::Estimate(e) => Some((
            TOPIC_ROS_ESTIMATE,
            encode_for(TOPIC_ROS_ESTIMATE, &estimate_mirror(e))?,
        )),
        AnySample::Command(c) => Some((
            TOPIC_ROS_COMMAND,
            encode_for(TOPIC_ROS_COMMAND, &command_mirror(c))?,
        )),
        AnySample::Truth(g) => Some((
            TOPIC_ROS_TRUTH,
            encode_for(TOPIC_ROS_TRUTH, &truth_mirror(g))?,
        )),
        _ => None,
    };
    if let Some((topic, data)) = mirror {
        w.write(topic, log, t, &data)?;
    }
    Ok(())
}

/// Write a latency record on `sys/latency` (log time and publish time `log_time_ns`).
pub fn write_latency(
    w: &mut RecordingWriter,
    l: &LatencyRecord,
    log_time_ns: u64,
) -> Result<(), WriteError> {
    let data = encode_for(TOPIC_LATENCY, l)?;
    w.write(TOPIC_LATENCY, log_time_ns, log_time_ns, &data)
}

fn check_channel(channel: &RecordedChannel, expected: &'static str) -> Result<(), DecodeError> {
    if channel.schema_name != expected {
        return Err(DecodeError::Schema {
            topic: channel.topic.clone(),
            found: channel.schema_name.clone(),
            expected,
        });
    }
    if channel.message_encoding != MESSAGE_ENCODING {
        return Err(DecodeError::Encoding {
            topic: channel.topic.clone(),
            found: channel.message_encoding.clone(),
        });
    }
    Ok(())
}

fn cdr<T: serde::de::DeserializeOwned>(topic: &str, data: &[u8]) -> Result<T, DecodeError> {
    ros2::decode(data).map_err(|source| DecodeError::Cdr {
        topic: topic.to_string(),
        source,
    })
}

/// Decode a message of an exact channel back into its sample.
///
/// `Ok(None)` for every other channel (the mirrors, `sys/latency`, topics uwbnav does not
/// use); an error for an exact topic with another schema or encoding, or a payload that is
/// not valid CDR of it.
pub fn decode(channel: &RecordedChannel, data: &[u8]) -> Result<Option<AnySample>, DecodeError> {
    let topic = channel.topic.as_str();
    let Some(expected) = exact_schema_name(topic) else {
        return Ok(None);
    };
    check_channel(channel, expected)?;
    let s = match topic {
        TOPIC_UWB_RANGE => AnySample::Range(cdr(topic, data)?),
        TOPIC_WHEEL_ODOMETRY => AnySample::Odometry(cdr(topic, data)?),
        TOPIC_POSE_ESTIMATE => AnySample::Estimate(cdr(topic, data)?),
        TOPIC_PLANNER_COMMAND => AnySample::Command(cdr(topic, data)?),
        TOPIC_GROUND_TRUTH => AnySample::Truth(cdr(topic, data)?),
        TOPIC_HEALTH => AnySample::Health(cdr(topic, data)?),
        TOPIC_PROGRESS => AnySample::Progress(cdr(topic, data)?),
        TOPIC_CONTROL => AnySample::Control(cdr(topic, data)?),
        _ => return Ok(None),
    };
    Ok(Some(s))
}

/// Decode a `sys/latency` message (`Ok(None)` for every other channel).
pub fn decode_latency(
    channel: &RecordedChannel,
    data: &[u8],
) -> Result<Option<LatencyRecord>, DecodeError> {
    if channel.topic != TOPIC_LATENCY {
        return Ok(None);
    }
    check_channel(channel, LATENCY_SCHEMA)?;
    cdr(TOPIC_LATENCY, data).map(Some)
}

/// Every sample of the exact channels of a recording, ordered by `publish_mono_ns` (stable:
/// equal stamps keep their file order).
pub fn samples(rec: &Recording) -> Result<Vec<AnySample>, DecodeError> {
    let mut out = Vec::new();
    for m in &rec.messages {
        let Some(channel) = rec.channels.get(m.channel) else {
            continue;
        };
        if let Some(s) = decode(channel, &m.data)? {
            out.push(s);
        }
    }
    out.sort_by_key(|s| s.header().publish_mono_ns);
    Ok(out)
}

/// Every `sys/latency` record of a recording, in file order.
pub fn latency_records(rec: &Recording) -> Result<Vec<LatencyRecord>, DecodeError> {
    let mut out = Vec::new();
    for m in &rec.messages {
        let Some(channel) = rec.channels.get(m.channel) else {
            continue;
        };
        if let Some(l) = decode_latency(channel, &m.data)? {
            out.push(l);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use uwbnav_types::samples::{MAX_STREAMS, NAME_LEN, StreamHealth};

    /// Builds samples from a stream of arbitrary words: every f64 from raw bits (NaNs with
    /// payloads, infinities, subnormals, -0), every integer from the low bits.
    struct Words<'a>(std::slice::Iter<'a, u64>);

    impl Words<'_> {
        fn u64(&mut self) -> u64 {
            self.0.next().copied().unwrap_or(0x5555_5555_5555_5555)
        }
        fn i64(&mut self) -> i64 {
            self.u64() as i64
        }
        fn f64(&mut self) -> f64 {
            f64::from_bits(self.u64())
        }
        fn u32(&mut self) -> u32 {
            self.u64() as u32
        }
        fn u8(&mut self) -> u8 {
            self.u64() as u8
        }
        fn name(&mut self) -> [u8; NAME_LEN] {
            std::array::from_fn(|_| self.u8())
        }
        fn f64s<const N: usize>(&mut self) -> [f64; N] {
            std::array::from_fn(|_| self.f64())
        }
        fn header(&mut self) -> Header {
            Header {
                seq: self.u64(),
                stamp_ns: self.i64(),
                origin_mono_ns: self.u64(),
                publish_mono_ns: self.u64(),
                cause_seq: self.u64(),
            }
        }
        fn stream(&mut self) -> StreamHealth {
            StreamHealth {
                name: self.name(),
                received: self.u64(),
                missed_deadlines: self.u64(),
                rejected: self.u64(),
                lost: self.u64(),
            }
        }
        /// The sample of kind `k` (0..8, the order of [`EXACT_CHANNELS`]).
        fn sample(&mut self, k: usize) -> AnySample {
            match k {
                0 => AnySample::Range(UwbRange {
                    header: self.header(),
                    anchor_id: self.u32(),
                    quality: self.u32(),
                    anchor: self.f64s(),
                    range: self.f64(),
                    variance: self.f64(),
                    epoch_ns: self.i64(),
                    epoch: self.u64(),
                    slot: self.u32(),
                    sweep_len: self.u32(),
                }),
                1 => AnySample::Odometry(WheelOdometry {
                    header: self.header(),
                    v: self.f64(),
                    omega: self.f64(),
                    dt: self.f64(),
                }),
                2 => AnySample::Estimate(PoseEstimate {
                    header: self.header(),
                    x: self.f64(),
                    y: self.f64(),
                    theta: self.f64(),
                    cov: self.f64s(),
                    oldest_origin_mono_ns: self.u64(),
                    flags: self.u32(),
                    ranges_used: self.u32(),
                    ranges_rejected: self.u32(),
                    epoch: self.u32(),
                    trigger: self.u32(),
                    reserved: self.u32(),
                    last_range_seq: self.u64(),
                    last_odometry_seq: self.u64(),
                }),
                3 => AnySample::Command(PlannerCommand {
                    header: self.header(),
                    v: self.f64(),
                    omega: self.f64(),
                    alpha: self.f64(),
                    gamma: self.f64(),
                    v_goal: self.f64(),
                    v_tilde: self.f64(),
                    grad: self.f64s(),
                    step: self.u32(),
                    status: self.u8(),
                    hold_reason: self.u8(),
                    trigger: self.u8(),
                    reserved: self.u8(),
                }),
                4 => AnySample::Truth(GroundTruth {
                    header: self.header(),
                    x: self.f64(),
                    y: self.f64(),
                    theta: self.f64(),
                    v: self.f64(),
                    omega: self.f64(),
                    dt: self.f64(),
                }),
                5 => AnySample::Health(Health {
                    header: self.header(),
                    process: self.name(),
                    pid: self.u32(),
                    n_streams: self.u32(),
                    streams: std::array::from_fn::<_, MAX_STREAMS, _>(|_| self.stream()),
                    cycle_overruns: self.u64(),
                    cycles: self.u64(),
                    state: self.u32(),
                    reserved: self.u32(),
                }),
                6 => AnySample::Progress(Progress {
                    header: self.header(),
                    process: self.name(),
                    input: self.name(),
                    watermark: self.u64(),
                    outputs: self.u64(),
                }),
                _ => AnySample::Control(Control {
                    header: self.header(),
                    command: self.u32(),
                    reserved: self.u32(),
                    input: self.name(),
                }),
            }
        }
    }

    fn bits_header(h: &Header, out: &mut Vec<u64>) {
        let Header {
            seq,
            stamp_ns,
            origin_mono_ns,
            publish_mono_ns,
            cause_seq,
        } = *h;
        out.extend([
            seq,
            stamp_ns as u64,
            origin_mono_ns,
            publish_mono_ns,
            cause_seq,
        ]);
    }

    fn bytes(n: &[u8], out: &mut Vec<u64>) {
        out.extend(n.iter().map(|&b| b as u64));
    }

    fn floats(v: &[f64], out: &mut Vec<u64>) {
        out.extend(v.iter().map(|f| f.to_bits()));
    }

    /// Every field of a sample as raw bits, by exhaustive destructuring: a field added to a
    /// sample and forgotten here does not compile.
    fn bits(s: &AnySample) -> Vec<u64> {
        let mut o = vec![s.topic().len() as u64];
        match *s {
            AnySample::Range(UwbRange {
                header,
                anchor_id,
                quality,
                anchor,
                range,
                variance,
                epoch_ns,
                epoch,
                slot,
                sweep_len,
            }) => {
                bits_header(&header, &mut o);
                o.extend([anchor_id as u64, quality as u64]);
                floats(&anchor, &mut o);
                floats(&[range, variance], &mut o);
                o.extend([epoch_ns as u64, epoch, slot as u64, sweep_len as u64]);
            }
            AnySample::Odometry(WheelOdometry {
                header,
                v,
                omega,
                dt,
            }) => {
                bits_header(&header, &mut o);
                floats(&[v, omega, dt], &mut o);
            }
            AnySample::Estimate(PoseEstimate {
                header,
                x,
                y,
                theta,
                cov,
                oldest_origin_mono_ns,
                flags,
                ranges_used,
                ranges_rejected,
                epoch,
                trigger,
                reserved,
                last_range_seq,
                last_odometry_seq,
            }) => {
                bits_header(&header, &mut o);
                floats(&[x, y, theta], &mut o);
                floats(&cov, &mut o);
                o.push(oldest_origin_mono_ns);
                o.extend(
                    [
                        flags,
                        ranges_used,
                        ranges_rejected,
                        epoch,
                        trigger,
                        reserved,
                    ]
                    .map(u64::from),
                );
                o.extend([last_range_seq, last_odometry_seq]);
            }
            AnySample::Command(PlannerCommand {
                header,
                v,
                omega,
                alpha,
                gamma,
                v_goal,
                v_tilde,
                grad,
                step,
                status,
                hold_reason,
                trigger,
                reserved,
            }) => {
                bits_header(&header, &mut o);
                floats(&[v, omega, alpha, gamma, v_goal, v_tilde], &mut o);
                floats(&grad, &mut o);
                o.push(step as u64);
                bytes(&[status, hold_reason, trigger, reserved], &mut o);
            }
            AnySample::Truth(GroundTruth {
                header,
                x,
                y,
                theta,
                v,
                omega,
                dt,
            }) => {
                bits_header(&header, &mut o);
                floats(&[x, y, theta, v, omega, dt], &mut o);
            }
            AnySample::Health(Health {
                header,
                process,
                pid,
                n_streams,
                streams,
                cycle_overruns,
                cycles,
                state,
                reserved,
            }) => {
                bits_header(&header, &mut o);
                bytes(&process, &mut o);
                o.extend([pid as u64, n_streams as u64]);
                for StreamHealth {
                    name,
                    received,
                    missed_deadlines,
                    rejected,
                    lost,
                } in streams
                {
                    bytes(&name, &mut o);
                    o.extend([received, missed_deadlines, rejected, lost]);
                }
                o.extend([cycle_overruns, cycles, state as u64, reserved as u64]);
            }
            AnySample::Progress(Progress {
                header,
                process,
                input,
                watermark,
                outputs,
            }) => {
                bits_header(&header, &mut o);
                bytes(&process, &mut o);
                bytes(&input, &mut o);
                o.extend([watermark, outputs]);
            }
            AnySample::Control(Control {
                header,
                command,
                reserved,
                input,
            }) => {
                bits_header(&header, &mut o);
                o.extend([command as u64, reserved as u64]);
                bytes(&input, &mut o);
            }
        }
        o
    }

    fn channel(topic: &str, schema: &str) -> RecordedChannel {
        RecordedChannel {
            topic: topic.to_string(),
            message_encoding: "cdr".to_string(),
            schema_name: schema.to_string(),
            schema_encoding: "ros2msg".to_string(),
            schema: Vec::new(),
        }
    }

    fn exact_channel(topic: &str) -> RecordedChannel {
        channel(topic, exact_schema_name(topic).unwrap())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        /// IPC sample -> CDR -> IPC sample is the identity, bit for bit, for every sample type.
        #[test]
        fn every_sample_round_trips_bit_exactly(
            kind in 0usize..8,
            words in proptest::collection::vec(any::<u64>(), 200),
        ) {
            let s = Words(words.iter()).sample(kind);
            let data = s.encode().unwrap();
            prop_assert_eq!(&data[..4], &[0u8, 1, 0, 0]);
            let back = decode(&exact_channel(s.topic()), &data).unwrap().unwrap();
            prop_assert_eq!(back.topic(), s.topic());
            prop_assert_eq!(bits(&back), bits(&s));
        }

        /// Any bytes on any exact channel: an error or a sample, never a panic.
        #[test]
        fn garbage_never_panics(
            kind in 0usize..8,
            data in proptest::collection::vec(any::<u8>(), 0..400),
        ) {
            let _ = decode(&exact_channel(EXACT_CHANNELS[kind].0), &data);
        }
    }

    #[test]
    fn nan_payloads_and_signed_zeros_survive() {
        let words: Vec<u64> = (0..200)
            .map(|i| match i % 4 {
                0 => 0x7ff8_0000_dead_beef, // quiet NaN with a payload
                1 => 0xfff0_0000_0000_0001, // signalling NaN, sign set
                2 => (-0.0f64).to_bits(),
                _ => 1, // smallest subnormal
            })
            .collect();
        for k in 0..8 {
            let s = Words(words.iter()).sample(k);
            let back = decode(&exact_channel(s.topic()), &s.encode().unwrap())
                .unwrap()
                .unwrap();
            assert_eq!(bits(&back), bits(&s), "{}", s.topic());
        }
    }

    #[test]
    fn a_wrong_schema_name_is_a_clear_error() {
        let s = Words([1u64; 200].iter()).sample(2);
        let data = s.encode().unwrap();
        let e = decode(
            &channel("estimate/pose", "geometry_msgs/msg/PoseStamped"),
            &data,
        )
        .unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains("estimate/pose")
                && text.contains("geometry_msgs/msg/PoseStamped")
                && text.contains("uwbnav_msgs/msg/PoseEstimate"),
            "{text}"
        );
        let mut json = exact_channel("estimate/pose");
        json.message_encoding = "json".into();
        assert!(matches!(
            decode(&json, &data),
            Err(DecodeError::Encoding { .. })
        ));
    }

    #[test]
    fn bad_cdr_is_an_error_naming_the_topic() {
        let s = Words([3u64; 200].iter()).sample(5);
        let data = s.encode().unwrap();
        for bad in [&data[..data.len() / 2], &[0u8, 1, 0, 0, 7][..], &[][..]] {
            let e = decode(&exact_channel("sys/health"), bad).unwrap_err();
            assert!(matches!(e, DecodeError::Cdr { .. }));
            assert!(e.to_string().contains("sys/health"), "{e}");
        }
    }

    #[test]
    fn mirrors_latency_and_foreign_topics_decode_to_none() {
        for (topic, schema) in [
            (
                TOPIC_ROS_ESTIMATE,
                "geometry_msgs/msg/PoseWithCovarianceStamped",
            ),
            (TOPIC_ROS_COMMAND, "geometry_msgs/msg/TwistStamped"),
            (TOPIC_ROS_TRUTH, "geometry_msgs/msg/PoseStamped"),
            (TOPIC_LATENCY, LATENCY_SCHEMA),
            ("/tf", "tf2_msgs/msg/TFMessage"),
        ] {
            assert!(decode(&channel(topic, schema), b"junk").unwrap().is_none());
        }
    }

    /// Field names of a type in serde's order, from the `fields` its Deserialize passes to
    /// `deserialize_struct`.
    fn serde_fields<'de, T: serde::Deserialize<'de>>() -> Vec<&'static str> {
        struct Grab(std::rc::Rc<std::cell::RefCell<Vec<&'static str>>>);
        #[derive(Debug)]
        struct Stop;
        impl std::fmt::Display for Stop {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("stop")
            }
        }
        impl std::error::Error for Stop {}
        impl serde::de::Error for Stop {
            fn custom<M: std::fmt::Display>(_: M) -> Self {
                Stop
            }
        }
        impl<'de> serde::Deserializer<'de> for Grab {
            type Error = Stop;
            fn deserialize_any<V: serde::de::Visitor<'de>>(self, _: V) -> Result<V::Value, Stop> {
                Err(Stop)
            }
            fn deserialize_struct<V: serde::de::Visitor<'de>>(
                self,
                _: &'static str,
                fields: &'static [&'static str],
                _: V,
            ) -> Result<V::Value, Stop> {
                self.0.borrow_mut().extend_from_slice(fields);
                Err(Stop)
            }
            serde::forward_to_deserialize_any! {
                bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes
                byte_buf option unit unit_struct newtype_struct seq tuple tuple_struct map
                enum identifier ignored_any
            }
        }
        let out = std::rc::Rc::new(std::cell::RefCell::new(Vec::new()));
        let _ = T::deserialize(Grab(out.clone()));
        out.take()
    }

    /// The definitions of a `ros2msg` schema text: name -> [(type, field)].
    fn definitions(text: &str) -> Vec<(String, Vec<(String, String)>)> {
        let mut defs = vec![(String::new(), Vec::new())];
        for line in text.lines() {
            let line = line.trim();
            if line.starts_with("====") {
                defs.push((String::new(), Vec::new()));
            } else if let Some(name) = line.strip_prefix("MSG: ") {
                defs.last_mut().unwrap().0 = name.to_string();
            } else if !line.is_empty() && !line.starts_with('#') {
                let mut it = line.split_whitespace();
                let (ty, name) = (it.next().unwrap(), it.next().unwrap());
                assert!(it.next().is_none(), "one field per line: {line}");
                defs.last_mut().unwrap().1.push((ty.into(), name.into()));
            }
        }
        defs
    }

    /// The CDR size of a definition starting at `offset` (alignment: each primitive on a
    /// multiple of its size from the start of the payload, as CDR and the Python reader do).
    fn cdr_size(defs: &[(String, Vec<(String, String)>)], def: usize, mut offset: usize) -> usize {
        for (ty, _) in &defs[def].1 {
            let (base, count) = match ty.split_once('[') {
                Some((b, n)) => (b, n.trim_end_matches(']').parse::<usize>().unwrap()),
                None => (ty.as_str(), 1),
            };
            for _ in 0..count {
                let prim = match base {
                    "uint8" | "int8" => Some(1),
                    "uint32" | "int32" => Some(4),
                    "uint64" | "int64" | "float64" => Some(8),
                    _ => None,
                };
                offset = match prim {
                    Some(n) => offset.div_ceil(n) * n + n,
                    None => {
                        let d = defs.iter().position(|(name, _)| name == base).unwrap();
                        cdr_size(defs, d, offset)
                    }
                };
            }
        }
        offset
    }

    #[test]
    fn each_schema_lists_the_serde_fields_in_order_with_the_cdr_layout_serde_writes() {
        let fields: [Vec<&str>; 8] = [
            serde_fields::<UwbRange>(),
            serde_fields::<WheelOdometry>(),
            serde_fields::<PoseEstimate>(),
            serde_fields::<PlannerCommand>(),
            serde_fields::<GroundTruth>(),
            serde_fields::<Health>(),
            serde_fields::<Progress>(),
            serde_fields::<Control>(),
        ];
        for (k, (topic, schema)) in EXACT_CHANNELS.iter().enumerate() {
            assert_eq!(exact_schema_name(topic), Some(*schema));
            let text = exact_schema_text(topic).unwrap();
            let defs = definitions(&text);
            let names: Vec<&str> = defs[0].1.iter().map(|(_, n)| n.as_str()).collect();
            assert_eq!(names, fields[k], "{topic}");
            // every field has its comment line
            let comments = text
                .split("====")
                .next()
                .unwrap()
                .lines()
                .filter(|l| l.starts_with("# "))
                .count();
            assert_eq!(comments, names.len(), "{topic}");
            let header = defs
                .iter()
                .find(|(n, _)| n == "uwbnav_msgs/Header")
                .unwrap();
            let hn: Vec<&str> = header.1.iter().map(|(_, n)| n.as_str()).collect();
            assert_eq!(hn, serde_fields::<Header>());
            if *topic == TOPIC_HEALTH {
                let sh = defs
                    .iter()
                    .find(|(n, _)| n == "uwbnav_msgs/StreamHealth")
                    .unwrap();
                let sn: Vec<&str> = sh.1.iter().map(|(_, n)| n.as_str()).collect();
                assert_eq!(sn, serde_fields::<StreamHealth>());
            }
            let s = Words([7u64; 200].iter()).sample(k);
            assert_eq!(s.topic(), *topic);
            let payload = s.encode().unwrap().len() - 4;
            assert_eq!(cdr_size(&defs, 0, 0), payload, "{topic}");
            assert!(text.is_ascii(), "{topic}: keep schema texts ASCII");
        }
        let (_, text) = latency_schema();
        let defs = definitions(&text);
        let names: Vec<&str> = defs[0].1.iter().map(|(_, n)| n.as_str()).collect();
        assert_eq!(names, serde_fields::<LatencyRecord>());
        let payload = ros2::encode(&LatencyRecord::default()).unwrap().len() - 4;
        assert_eq!(cdr_size(&defs, 0, 0), payload);
    }

    fn tmp(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("uwbnav-channels-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_written_recording_reads_back_ordered_by_publish_time_with_its_mirrors() {
        let d = tmp("order");
        let p = d.join("a.mcap");
        let mut w = RecordingWriter::create(&p, "test").unwrap();
        add_channels(&mut w).unwrap();
        // written out of publish order, two with equal publish times: 0..8 kinds, stamps
        // 50, 10, 30, 10, 40, 20, 60, 0
        let stamps = [50u64, 10, 30, 10, 40, 20, 60, 0];
        let mut written = Vec::new();
        for (k, &t) in stamps.iter().enumerate() {
            let mut s = Words([k as u64 + 1; 200].iter()).sample(k);
            match &mut s {
                AnySample::Range(x) => x.header.publish_mono_ns = t,
                AnySample::Odometry(x) => x.header.publish_mono_ns = t,
                AnySample::Estimate(x) => x.header.publish_mono_ns = t,
                AnySample::Command(x) => x.header.publish_mono_ns = t,
                AnySample::Truth(x) => x.header.publish_mono_ns = t,
                AnySample::Health(x) => x.header.publish_mono_ns = t,
                AnySample::Progress(x) => x.header.publish_mono_ns = t,
                AnySample::Control(x) => x.header.publish_mono_ns = t,
            }
            write_sample(&mut w, &s).unwrap();
            written.push(s);
        }
        let l = LatencyRecord {
            command_seq: 3,
            e2e_ns: 123_456,
            ..Default::default()
        };
        write_latency(&mut w, &l, 70).unwrap();
        w.finish().unwrap();
        let rec = crate::read_file(&p).unwrap();
        assert_eq!(rec.channels.len(), 12);
        assert_eq!(rec.messages.len(), 8 + 3 + 1);
        let got = samples(&rec).unwrap();
        let topics: Vec<&str> = got.iter().map(|s| s.topic()).collect();
        assert_eq!(
            topics,
            [
                "sys/control",
                "odom/wheel",
                "planner/command",
                "sys/health",
                "estimate/pose",
                "sim/truth",
                "uwb/range",
                "sys/progress"
            ],
            "by publish time, odom/wheel before planner/command at 10 (file order)"
        );
        for s in &written {
            let g = got.iter().find(|g| g.topic() == s.topic()).unwrap();
            assert_eq!(bits(g), bits(s));
        }
        assert_eq!(latency_records(&rec).unwrap(), vec![l]);
        // the mirrors carry the sample's content
        let e = match written[2] {
            AnySample::Estimate(e) => e,
            _ => unreachable!(),
        };
        let m = rec.messages_on(TOPIC_ROS_ESTIMATE).next().unwrap();
        let pose: ros2::PoseWithCovarianceStamped = ros2::decode(&m.data).unwrap();
        assert_eq!(pose, estimate_mirror(&e));
        assert_eq!(m.log_time, 30);
        assert_eq!(pose.header.frame_id, "map");
    }

    #[test]
    fn the_estimate_mirror_places_gamma_at_x_y_yaw() {
        let mut e = match Words([0u64; 200].iter()).sample(2) {
            AnySample::Estimate(e) => e,
            _ => unreachable!(),
        };
        e.x = 1.5;
        e.y = -2.0;
        e.theta = 0.5;
        e.header.stamp_ns = 2_000_000_001;
        e.cov = [1.0, 2.0, 3.0, 2.0, 4.0, 5.0, 3.0, 5.0, 6.0];
        let m = estimate_mirror(&e);
        let c = m.pose.covariance;
        assert_eq!((c[0], c[1], c[5]), (1.0, 2.0, 3.0));
        assert_eq!((c[6], c[7], c[11]), (2.0, 4.0, 5.0));
        assert_eq!((c[30], c[31], c[35]), (3.0, 5.0, 6.0));
        assert_eq!(c.iter().filter(|v| **v != 0.0).count(), 9);
        assert_eq!((m.header.stamp.sec, m.header.stamp.nanosec), (2, 1));
        assert!((m.pose.pose.orientation.yaw() - 0.5).abs() < 1e-15);
        let mut c = match Words([0u64; 200].iter()).sample(3) {
            AnySample::Command(c) => c,
            _ => unreachable!(),
        };
        c.v = 0.7;
        c.omega = -0.2;
        let t = command_mirror(&c);
        assert_eq!((t.twist.linear.x, t.twist.angular.z), (0.7, -0.2));
        assert_eq!(t.header.frame_id, "base_link");
    }
}
