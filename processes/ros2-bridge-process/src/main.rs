//! `ros2-bridge`: a ROS 2 robot in the pipeline, over DDS in pure Rust.
//!
//! Why a process of its own: it is the only process that links DDS (ros2-client on RustDDS),
//! so no real-time process runs DDS's threads; and it stands where the motor-driver stands on
//! a robot of uwbnav's own: between the planner and the wheels, behind the same safety layer
//! (`motor_driver::Safety`, one implementation): no command yet, the watchdog, a planner
//! hold, a degraded estimate and `uwbnav estop` all give an immediate zero on `/cmd_vel`, and
//! every exit but SIGKILL publishes a zero (a ROS 2 base holds a command only so long).
//!
//! What it publishes on ROS 2 (rclcpp's default QoS: reliable, volatile, keep last
//! `[ros2] depth`, `/tf` keep last `tf_depth`), and what it takes:
//! - each estimate as `geometry_msgs/PoseWithCovarianceStamped` on `pose_topic` in
//!   `map_frame`, stamped in ROS time (the UNIX epoch), the covariance of (x, y, yaw) at ROS's
//!   indices ([`ros2_bridge::pose_message`]);
//! - with it, `map_frame -> odom_frame` on `tf_topic` (REP-105), from the estimate and the
//!   robot's odometry at the estimate's time (`publish_tf = false`: robot_localization owns
//!   it);
//! - the safety layer's command on `cmd_vel_topic` as `Twist` or `TwistStamped`, on every
//!   fresh planner command, at once on a stop, and every 100 ms otherwise;
//! - `nav_msgs/Odometry` on `odom_topic` (best-effort reader: it matches reliable and
//!   best-effort writers) becomes the pipeline's `odom/wheel` at Ts, as the encoder-reader
//!   gives it: the mean twist over each period that ends at an epoch of the tag's sweeps
//!   (`uwb/range`'s `epoch_ns`), cut as soon as a message past the epoch has come
//!   ([`ros2_bridge::OdomInput`], which refuses what must never become odometry, and
//!   [`ros2_bridge::EpochCuts`]; every Ts on its own without sweeps): the estimator closes a
//!   sweep once the odometry has reached its epoch, so no sweep waits for more than the next
//!   `/odom` message;
//! - with `ground_truth = true` (a simulator), `nav_msgs/Odometry` on `ground_truth_topic`
//!   becomes `sim/truth` at the simulated tag's slot instants ([`ros2_bridge::TruthAtSlots`]:
//!   the newest truth moved along by its twist to the slot), which the simulated tag ranges
//!   and the summary scores.
//!
//! One thread does it all, woken by what it has to act on: the pipeline's commands,
//! estimates and controls (iceoryx2 events), the DDS readers' news (their mio readiness,
//! [`DdsReadiness`], in the same WaitSet), and a tick for what time alone brings (the
//! watchdog, the keep-alive, a simulator's truth slots). A wake-up reads only what woke it.
//!
//! ROS time (the UNIX epoch) and the pipeline's clock (CLOCK_MONOTONIC) are one offset apart,
//! taken at the start and taken anew, with a warning, when the wall clock steps by more than
//! [`CLOCK_STEP_NS`] (NTP's slewing stays inside it): a steady offset keeps the odometry's
//! intervals end to end.
//!
//! ROS 2's own discovery settings are honoured as ROS 2 users set them: `ROS_DOMAIN_ID`, and
//! `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` (Jazzy) or `ROS_LOCALHOST_ONLY=1` (Humble) for
//! discovery on the host only. The node (`[ros2] node` in `namespace`) is in the graph
//! (`ros_discovery_info`), so `ros2 node list` on the robot shows it.

use std::net::{IpAddr, Ipv4Addr};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::{Context as _, Result, anyhow, bail};
use motor_driver::{Safety, SafetyParams};
use ros2_bridge::{
    EpochCuts, OdomInput, OdomSample, TruthAtSlots, map_to_odom, pose_message, twist_of,
};
use ros2_client::dds::rustdds::{DomainParticipantBuilder, GUID, RTPSEntity, Topic};
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile,
    Subscription, WriteError,
};
use ros2_msgs::{
    Header, Odometry, PoseWithCovarianceStamped, RosMessage, TfMessage, Time, TransformStamped,
    Twist, TwistStamped,
};
use serde::Serialize;
use unicycle::{Pose, Twist as Twist2};
use uwbnav_node::iceoryx2::prelude::{
    FileDescriptor, FileDescriptorBased, SynchronousMultiplexing,
};
use uwbnav_node::{
    EstopLatched, FirstError, HealthReporter, NodeArgs, Watermarks, mono_ns, run_result_text,
};
use uwbnav_types::samples::*;
use uwbnav_types::{CmdVelType, Ros2Config, RosDistro};

const ROLE: &str = "ros2-bridge";
/// Resend a standing command this often (a ROS 2 base holds one for about half a second).
const KEEPALIVE_NS: u64 = 100_000_000;
/// The wake-up without an event, with a simulator's truth: its slots (25 ms apart) are
/// published on time.
const TICK_TRUTH: Duration = Duration::from_millis(5);
/// The wake-up without an event otherwise: the watchdog's and the keep-alive's resolution
/// (a motor board's PID frame is 33 ms).
const TICK: Duration = Duration::from_millis(20);
/// A change of the ROS-time offset beyond this is a step of the wall clock, ns.
const CLOCK_STEP_NS: i64 = 5_000_000;

/// ROS time now: ns since the UNIX epoch.
fn ros_now_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i64)
}

/// The ROS 2 discovery settings of the environment: the domain id, and discovery on this
/// host only.
fn ros_env() -> Result<(u16, bool)> {
    let domain = match std::env::var("ROS_DOMAIN_ID") {
        Ok(s) if !s.trim().is_empty() => s
            .trim()
            .parse::<u16>()
            .ok()
            .filter(|d| *d <= 232)
            .ok_or_else(|| anyhow!("ROS_DOMAIN_ID={s:?}: expected a domain id, 0 to 232"))?,
        _ => 0,
    };
    let localhost = match std::env::var("ROS_AUTOMATIC_DISCOVERY_RANGE").as_deref() {
        Ok("LOCALHOST") => true,
        Ok(_) => false,
        Err(_) => std::env::var("ROS_LOCALHOST_ONLY").as_deref() == Ok("1"),
    };
    Ok((domain, localhost))
}

/// This binary speaks `distro`'s graph (its GIDs' length), or the launch file asked for the
/// other binary; a `ROS_DISTRO` of the other length is warned about (the bridge would be
/// missing from that robot's `ros2 node list`).
fn check_distro(distro: RosDistro) -> Result<()> {
    let built = ros2_client::gid::GID_LENGTH;
    if distro.gid_length() != built {
        bail!(
            "[ros2] distro = \"{}\" needs {}-byte GIDs in the ROS 2 graph, and this binary \
             writes {built}: the launcher runs {} for it",
            distro.name(),
            distro.gid_length(),
            distro.bridge_binary()
        );
    }
    let env = std::env::var("ROS_DISTRO").unwrap_or_default();
    if RosDistro::from_name(&env).is_some_and(|n| n.gid_length() != built) {
        tracing::warn!(
            "ROS_DISTRO={env}, but [ros2] distro = \"{}\" ({built}-byte GIDs): that robot's \
             `ros2 node list` will not show the bridge (the topics flow); set [ros2] distro",
            distro.name()
        );
    }
    Ok(())
}

/// The DDS readers' readiness as a file descriptor the process's WaitSet waits on: a mio
/// poll with the readers registered (edge-triggered), whose epoll descriptor is readable
/// while one of them has news. So `/odom` and `/ground_truth` wake the bridge the moment they
/// arrive, and a wake-up without news reads no DDS reader.
struct DdsReadiness {
    poll: std::cell::RefCell<mio::Poll>,
    events: std::cell::RefCell<mio::Events>,
    fd: FileDescriptor,
}

impl DdsReadiness {
    fn new(readers: &mut [&mut dyn mio::event::Source]) -> Result<Self> {
        let poll = mio::Poll::new().context("cannot create a mio poll")?;
        for (i, r) in readers.iter_mut().enumerate() {
            poll.registry()
                .register(*r, mio::Token(i), mio::Interest::READABLE)
                .context("cannot register a DDS reader")?;
        }
        let fd = FileDescriptor::non_owning_new(std::os::fd::AsRawFd::as_raw_fd(&poll))
            .ok_or_else(|| anyhow!("the mio poll has no valid descriptor"))?;
        Ok(Self {
            poll: poll.into(),
            events: mio::Events::with_capacity(8).into(),
            fd,
        })
    }

    /// Take the readiness: the descriptor is quiet again until a reader has news (the readers
    /// are read after this, so news arriving meanwhile wakes again).
    fn clear(&self) {
        let _ = self
            .poll
            .borrow_mut()
            .poll(&mut self.events.borrow_mut(), Some(Duration::ZERO));
    }
}

impl std::fmt::Debug for DdsReadiness {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DdsReadiness")
            .field("fd", &self.fd)
            .finish()
    }
}

impl FileDescriptorBased for DdsReadiness {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.fd
    }
}

impl SynchronousMultiplexing for DdsReadiness {}

/// The wheel commands' publisher, of the launch file's type.
enum CmdVel {
    Twist(Publisher<Twist>),
    Stamped(Publisher<TwistStamped>, String),
}

impl CmdVel {
    /// Publish (v, ω); never blocks (a full send window drops the command: false).
    fn publish(&self, v: f64, omega: f64) -> Result<bool> {
        let twist = twist_of(v, omega);
        match self {
            Self::Twist(p) => sent(p.publish(twist)),
            Self::Stamped(p, frame) => sent(p.publish(TwistStamped {
                header: Header {
                    stamp: Time::from_ns(ros_now_ns()),
                    frame_id: frame.clone(),
                },
                twist,
            })),
        }
    }
}

/// A publication's outcome: sent (true), dropped by a full send window (false), or an error.
fn sent<M>(r: Result<(), WriteError<M>>) -> Result<bool> {
    match r {
        Ok(()) => Ok(true),
        Err(WriteError::WouldBlock { .. }) => Ok(false),
        Err(e) => bail!("{e}"),
    }
}

fn qos(depth: u32) -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Fail)
        .durability(Durability::Volatile)
        .history(History::KeepLast {
            depth: depth as usize,
        })
}

fn reader_qos(depth: u32) -> QosProfile {
    QosProfile::publisher_default()
        .reliability_best_effort()
        .durability(Durability::Volatile)
        .history(History::KeepLast {
            depth: depth as usize,
        })
}

fn ros_name(name: &str) -> Result<Name> {
    Name::parse(name).map_err(|e| anyhow!("ROS 2 name {name:?}: {e}"))
}

fn type_of<M: RosMessage>() -> MessageTypeName {
    MessageTypeName::new(M::PACKAGE, M::NAME)
}

/// The topic `name` of the message `M`.
fn topic<M: RosMessage>(node: &Node, name: &str, q: &QosProfile) -> Result<Topic> {
    node.create_topic(&ros_name(name)?, type_of::<M>(), q)
        .map_err(|e| anyhow!("topic {name}: {e:?}"))
}

/// A writer of rclcpp's default QoS, keep last `depth`.
fn publisher<M: RosMessage + Serialize>(
    node: &mut Node,
    name: &str,
    depth: u32,
) -> Result<Publisher<M>> {
    let t = topic::<M>(node, name, &qos(depth))?;
    node.create_publisher(&t, None)
        .map_err(|e| anyhow!("publisher {name}: {e:?}"))
}

/// A best-effort reader (it matches reliable and best-effort writers), keep last `depth`.
fn subscription<M: RosMessage + 'static>(
    node: &mut Node,
    name: &str,
    depth: u32,
) -> Result<Subscription<M>> {
    let t = topic::<M>(node, name, &reader_qos(depth))?;
    node.create_subscription(&t, None)
        .map_err(|e| anyhow!("subscription {name}: {e:?}"))
}

/// The ROS 2 side: the participant, the node and its endpoints.
struct Ros2 {
    // the endpoints first, then the node, the context last: fields drop in this order, and
    // an endpoint dropped after the participant's event loop has gone logs an error
    pose: Publisher<PoseWithCovarianceStamped>,
    tf: Option<Publisher<TfMessage>>,
    cmd: CmdVel,
    odom: Subscription<Odometry>,
    truth: Option<Subscription<Odometry>>,
    _node: Node,
    ctx: Context,
    /// The participant's own GUID (its writers, which share its prefix, are not another
    /// node's).
    own: GUID,
    /// The DDS topic of the wheel commands (`rt/cmd_vel`).
    cmd_dds_topic: String,
}

impl Ros2 {
    fn new(r: &Ros2Config) -> Result<Self> {
        let (domain, localhost) = ros_env()?;
        let mut dpb = DomainParticipantBuilder::new(domain);
        if localhost {
            dpb = dpb.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]);
        }
        let dp = dpb
            .build()
            .map_err(|e| anyhow!("cannot create the DDS participant: {e:?}"))?;
        tracing::info!(
            "{ROLE}: DDS domain {domain}, participant {}{}",
            dp.participant_id(),
            if localhost {
                ", discovery on this host only"
            } else {
                ""
            }
        );
        let ctx = Context::from_domain_participant(dp)
            .map_err(|e| anyhow!("cannot create the ROS 2 context: {e:?}"))?;
        let mut node = ctx
            .new_node(
                NodeName::new(&r.namespace, &r.node)
                    .map_err(|e| anyhow!("[ros2] node {:?} in {:?}: {e}", r.node, r.namespace))?,
                NodeOptions::new()
                    .enable_rosout(false)
                    .start_parameter_services(false),
            )
            .map_err(|e| anyhow!("cannot create the ROS 2 node: {e:?}"))?;
        let pose = publisher(&mut node, &r.pose_topic, r.depth)?;
        let tf = if r.publish_tf {
            Some(publisher(&mut node, &r.tf_topic, r.tf_depth)?)
        } else {
            None
        };
        let cmd = match r.cmd_vel_type {
            CmdVelType::Twist => CmdVel::Twist(publisher(&mut node, &r.cmd_vel_topic, r.depth)?),
            CmdVelType::TwistStamped => CmdVel::Stamped(
                publisher(&mut node, &r.cmd_vel_topic, r.depth)?,
                r.base_frame.clone(),
            ),
        };
        let odom = subscription(&mut node, &r.odom_topic, r.depth)?;
        let truth = if r.ground_truth {
            Some(subscription(&mut node, &r.ground_truth_topic, r.depth)?)
        } else {
            None
        };
        let own = ctx.domain_participant().guid();
        Ok(Self {
            pose,
            tf,
            cmd,
            odom,
            truth,
            _node: node,
            ctx,
            own,
            cmd_dds_topic: format!("rt{}", r.cmd_vel_topic),
        })
    }
}

impl Ros2 {
    /// The writers of other participants on the wheel commands' topic (a teleop, a second
    /// planner), from the discovery database.
    fn other_cmd_vel_writers(&self) -> usize {
        self.ctx
            .domain_participant()
            .discovered_writers()
            .into_iter()
            .filter(|w| {
                w.publication_topic_data.topic_name == self.cmd_dds_topic
                    && w.writer_proxy.remote_writer_guid.prefix != self.own.prefix
            })
            .count()
    }
}

/// `nav_msgs/Odometry` as the bridge reads it.
fn odom_sample(m: &Odometry) -> OdomSample {
    let p = &m.pose.pose;
    OdomSample {
        stamp_ns: m.header.stamp.as_ns(),
        frame_id: m.header.frame_id.clone(),
        child_frame_id: m.child_frame_id.clone(),
        pose: (p.position.x, p.position.y, p.orientation.yaw()),
        twist: (m.twist.twist.linear.x, m.twist.twist.angular.z),
    }
}

/// The bridge's six streams as its health reports them: the planner's commands (the
/// watchdog's trips as their missed deadlines, as the motor-driver counts them), the
/// estimates, then the ROS 2 side's odometry, truth, pose and wheel commands.
fn streams(
    mut commands: StreamHealth,
    watchdog_trips: u64,
    estimates: StreamHealth,
    [odom, truth, pose, cmd_vel]: [StreamHealth; 4],
) -> [StreamHealth; 6] {
    commands.missed_deadlines = watchdog_trips;
    [commands, estimates, odom, truth, pose, cmd_vel]
}

fn stream(name: &str) -> StreamHealth {
    StreamHealth {
        name: fixed_name(name),
        ..StreamHealth::default()
    }
}

fn run(node: NodeArgs, EstopLatched { estop_latched }: EstopLatched) -> Result<()> {
    let (lf, ipc) = uwbnav_node::start(ROLE, &node)?;
    if node.time_scale != 1.0 {
        bail!(
            "a ROS 2 robot runs in real time, not at --time-scale {}",
            node.time_scale
        );
    }
    let r = lf
        .ros2
        .clone()
        .ok_or_else(|| anyhow!("the launch file has no [ros2]: no ROS 2 robot to bridge"))?;
    check_distro(r.distro)?;
    let wheel_base = lf
        .robot
        .wheel_base
        .ok_or_else(|| anyhow!("[ros2] needs robot.wheel_base (the safety layer's wheels)"))?;
    let mut safety = Safety::new(SafetyParams::of_launch_file(&lf, wheel_base))?;
    if estop_latched {
        safety.estop(true, mono_ns());
        tracing::warn!("{ROLE}: starting with the emergency stop engaged");
    }
    let mut ros = Ros2::new(&r).context("ROS 2")?;
    let skew = (r.max_stamp_skew > 0.0).then_some(r.max_stamp_skew);
    let mut odom = OdomInput::new(
        &r.odom_frame,
        &r.base_frame,
        lf.robot.max_wheel_speed,
        wheel_base,
        skew,
    );
    let mut truth_in = OdomInput::new(
        &r.map_frame,
        &r.base_frame,
        lf.robot.max_wheel_speed,
        wheel_base,
        skew,
    );

    let (cmd_listener, mut commands) = ipc.subscriber::<PlannerCommand>(TOPIC_PLANNER_COMMAND)?;
    let (ctl_listener, mut control) = ipc.subscriber::<Control>(TOPIC_CONTROL)?;
    let (est_listener, mut estimates) = ipc.subscriber::<PoseEstimate>(TOPIC_POSE_ESTIMATE)?;
    let mut odom_out = ipc.publisher::<WheelOdometry>(TOPIC_WHEEL_ODOMETRY)?;
    // the tag's sweeps: where the odometry's periods end (read at every wake; they wake none)
    let mut sweeps = ipc.poller::<UwbRange>(TOPIC_UWB_RANGE)?;
    let mut cuts = EpochCuts::new(uwbnav_node::s_to_ns(lf.rates.ts));
    let mut truth_out = if r.ground_truth {
        Some(ipc.publisher::<GroundTruth>(TOPIC_GROUND_TRUTH)?)
    } else {
        None
    };
    let mut progress = Watermarks::new(&ipc, ROLE)?;
    let mut health = HealthReporter::new(&ipc, ROLE)?;
    let (mut odom_h, mut truth_h, mut pose_h, mut cmd_h) = (
        stream(ros2_stream::ODOM),
        stream(ros2_stream::GROUND_TRUTH),
        stream(ros2_stream::POSE),
        stream(ros2_stream::CMD_VEL),
    );
    health.publish(
        health_state::READY,
        0,
        &streams(
            commands.health,
            0,
            estimates.health,
            [odom_h, truth_h, pose_h, cmd_h],
        ),
    )?;
    let waitset = uwbnav_node::waitset()?;
    let _guards = [
        uwbnav_node::attach(&waitset, &ctl_listener)?,
        uwbnav_node::attach(&waitset, &cmd_listener)?,
        uwbnav_node::attach(&waitset, &est_listener)?,
    ];
    let mut readers: Vec<&mut dyn mio::event::Source> = vec![&mut ros.odom];
    if let Some(t) = ros.truth.as_mut() {
        readers.push(t);
    }
    let dds = DdsReadiness::new(&mut readers)?;
    let g_dds = waitset
        .attach_notification(&dds)
        .map_err(|e| anyhow!("cannot wait on the DDS readers: {e:?}"))?;
    let tick = if r.ground_truth { TICK_TRUTH } else { TICK };
    let _tick = uwbnav_node::attach_interval(&waitset, tick)?;
    // the mono time of ROS time: ROS stamps to the pipeline's clock and back
    let offset = || ros_now_ns() - mono_ns() as i64;
    let mut off = offset();
    let mut truth_at = TruthAtSlots::new(lf.rates.ts, lf.rates.uwb_slot, lf.anchors.len());
    let mut next_health_ns = mono_ns() + 1_000_000_000;
    let mut last_sent: Option<((f64, f64), u64)> = None;
    let mut stamp = 0i64;
    let mut teleop_reported = false;
    let mut silences = 0u64;
    // the estimates of one wake, taken out of the subscriber before they are published
    let mut poses: Vec<PoseEstimate> = Vec::with_capacity(uwbnav_node::BUFFER);
    let mut err = FirstError::default();
    let result = uwbnav_node::wait_loop(&waitset, |id| {
        let r = (|| -> Result<()> {
            // what woke it: only those inputs are read (a wake-up reads no quiet input)
            let [g_ctl, g_cmd, g_est] = &_guards;
            let mut acked = None;
            let mut changes = Vec::new();
            if id.has_event_from(g_ctl) {
                control.drain(&ctl_listener, |c| match c.command {
                    control_command::ESTOP | control_command::ESTOP_RELEASE => {
                        changes.push(c.command == control_command::ESTOP);
                        acked = Some(c.header.seq);
                    }
                    _ => {}
                })?;
            }
            let mut fresh = false;
            let mut refused = 0;
            if id.has_event_from(g_cmd) {
                commands.drain(&cmd_listener, |c| {
                    fresh = true;
                    let hold = c.hold_reason != hold_reason::NONE;
                    if safety
                        .command(c.v, c.omega, hold, c.header.publish_mono_ns)
                        .is_err()
                    {
                        refused += 1;
                    }
                })?;
            }
            for _ in 0..refused {
                commands.reject();
            }
            for engage in changes {
                safety.estop(engage, mono_ns());
            }
            let now_off = offset();
            if (now_off - off).abs() > CLOCK_STEP_NS {
                tracing::warn!(
                    "{ROLE}: the wall clock stepped by {:.1} ms: ROS stamps follow it",
                    (now_off - off) as f64 * 1e-6
                );
                off = now_off;
            }
            poses.clear();
            if id.has_event_from(g_est) {
                estimates.drain(&est_listener, |e| {
                    safety.estimate(e.flags & pose_flags::DEGRADED != 0);
                    poses.push(e);
                })?;
            }
            for e in &poses {
                let ros_stamp = e.header.stamp_ns + off;
                let m = pose_message(
                    (e.x, e.y, e.theta),
                    &e.cov,
                    Time::from_ns(ros_stamp),
                    &r.map_frame,
                );
                if ros.pose.publish(m).is_ok() {
                    pose_h.received += 1;
                } else {
                    pose_h.lost += 1;
                }
                if let (Some(tf), Some(o)) = (&ros.tf, odom.pose_at(ros_stamp)) {
                    let t = TransformStamped {
                        header: Header {
                            stamp: Time::from_ns(ros_stamp),
                            frame_id: r.map_frame.clone(),
                        },
                        child_frame_id: r.odom_frame.clone(),
                        transform: map_to_odom((e.x, e.y, e.theta), o),
                    };
                    let _ = tf.publish(TfMessage {
                        transforms: vec![t],
                    });
                }
            }
            // the wheels: what the safety layer drives, published at once when fresh or a
            // stop, and kept alive
            let now = mono_ns();
            let (speeds, _why) = safety.drive(now);
            let (v, omega) = (
                0.5 * (speeds.left + speeds.right),
                (speeds.right - speeds.left) / wheel_base,
            );
            let stopping =
                (v, omega) == (0.0, 0.0) && last_sent.is_some_and(|(c, _)| c != (0.0, 0.0));
            let due = last_sent.is_none_or(|(_, t)| now.saturating_sub(t) >= KEEPALIVE_NS);
            if fresh || stopping || due {
                if ros.cmd.publish(v, omega)? {
                    cmd_h.received += 1;
                } else {
                    cmd_h.lost += 1;
                }
                last_sent = Some(((v, omega), now));
            }
            if let Some(seq) = acked {
                progress.publish(TOPIC_CONTROL, seq, 0, stamp)?;
            }
            // the ROS 2 side's odometry and truth, when a reader has news (and once a second
            // all the same: a missed edge delays a message by a second, never loses it)
            let ros_now = ros_now_ns();
            let dds_news = id.has_event_from(&g_dds) || now >= next_health_ns;
            if dds_news {
                dds.clear();
            }
            // the next message of a reader, when there is news (a reader's error ends it)
            let next = |sub: &Subscription<Odometry>| {
                if dds_news {
                    sub.take().ok().flatten()
                } else {
                    None
                }
            };
            while let Some((m, _)) = next(&ros.odom) {
                match odom.take(&odom_sample(&m), ros_now) {
                    Ok(()) => odom_h.received += 1,
                    Err(e) => {
                        odom_h.rejected += 1;
                        tracing::debug!("{ROLE}: {}: refused: {e}", r.odom_topic);
                    }
                }
            }
            // the odometry cut at the tag's epochs: one odom/wheel a period, as the
            // encoder-reader gives it, each at its sweep's epoch once /odom is past it
            sweeps.poll(|r| cuts.epoch(r.epoch_ns))?;
            if let Some((t, _)) = odom.latest_pose() {
                while let Some(e) = cuts.due(t - off) {
                    if let Some((v, omega, dt)) = odom.period_to(e + off) {
                        stamp = e.max(0);
                        odom_out.publish(stamp, mono_ns(), 0, |header| WheelOdometry {
                            header,
                            v,
                            omega,
                            dt,
                        })?;
                    }
                }
            }
            if odom.silences() > silences {
                silences = odom.silences();
                tracing::warn!(
                    "{ROLE}: {} was silent for more than {} ms: the silence is not taken as \
                     motion (the estimator counts it as unobserved)",
                    r.odom_topic,
                    ros2_bridge::odom::MAX_INTERVAL_NS / 1_000_000
                );
            }
            if let (Some(sub), Some(out)) = (&ros.truth, truth_out.as_mut()) {
                while let Some((m, _)) = next(sub) {
                    let s = odom_sample(&m);
                    match truth_in.take(&s, ros_now) {
                        Ok(()) => {
                            truth_h.received += 1;
                            let (x, y, theta) = s.pose;
                            truth_at.take(
                                s.stamp_ns - off,
                                Pose::new(x, y, theta),
                                Twist2::new(s.twist.0, s.twist.1),
                            );
                        }
                        Err(e) => {
                            truth_h.rejected += 1;
                            tracing::debug!("{ROLE}: {}: refused: {e}", r.ground_truth_topic);
                        }
                    }
                }
                if let Some(t) = truth_at.due(mono_ns() as i64) {
                    let at = t.at_ns.max(0);
                    out.publish(at, at as u64, 0, |header| GroundTruth {
                        header,
                        x: t.pose.x,
                        y: t.pose.y,
                        theta: t.pose.theta,
                        v: t.twist.v,
                        omega: t.twist.omega,
                        dt: t.dt,
                    })?;
                }
            }
            if now >= next_health_ns {
                next_health_ns = now + 1_000_000_000;
                // another node commanding the same base: both reach the wheels, and only
                // the bridge's pass the safety layer; said once
                let others = ros.other_cmd_vel_writers();
                if others > 0 && !teleop_reported {
                    teleop_reported = true;
                    tracing::warn!(
                        "{ROLE}: {others} other writer(s) on {} (a teleop, another planner?): \
                         their commands reach the base too, past uwbnav's safety layer",
                        r.cmd_vel_topic
                    );
                }
                health.cycles = cmd_h.received;
                health.publish(
                    health_state::RUNNING,
                    stamp,
                    &streams(
                        commands.health,
                        safety.watchdog_trips,
                        estimates.health,
                        [odom_h, truth_h, pose_h, cmd_h],
                    ),
                )?;
            }
            Ok(())
        })();
        err.check(r)
    })?;
    tracing::info!("{ROLE}: {}", run_result_text(&result));
    // every exit but SIGKILL: the robot stops (a reliable writer repairs what is lost; the
    // participant must live long enough for it)
    for _ in 0..5 {
        match ros.cmd.publish(0.0, 0.0) {
            Ok(true) => cmd_h.received += 1,
            Ok(false) => cmd_h.lost += 1,
            Err(e) => tracing::warn!("{ROLE}: the last zero on /cmd_vel: {e:#}"),
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    health.cycles = cmd_h.received;
    health.finish(
        stamp,
        &streams(
            commands.health,
            safety.watchdog_trips,
            estimates.health,
            [odom_h, truth_h, pose_h, cmd_h],
        ),
    );
    err.into_result()
}

/// The process (also `ros2-bridge-humble`'s, built from this file with the `humble` feature).
pub fn main() -> std::process::ExitCode {
    uwbnav_node::run_process(
        ROLE,
        "The ROS 2 bridge (a ROS 2 robot's odometry in, the estimate and the wheel commands out)",
        run,
    )
}
