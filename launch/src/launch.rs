//! `uwbnav launch`: the real-time pipeline, each part its own OS process, exchanging samples
//! only through iceoryx2 shared memory.
//!
//! The launcher starts the process set (robot-sim, uwb-reader, encoder-reader, obf-estimator,
//! apf-planner: the binaries next to the running `uwbnav`), each with its role as program
//! name and `--domain NAME` on its command line, and before them, alone, the recorder (unless
//! `--no-record`), so that it is subscribed to every topic before anything is published. It
//! waits until each has created its ports (its first health sample says so) and then sends
//! the start signal: robot-sim starts simulated time. It observes every topic as one more subscriber, shows a status line, and
//! ends the run on goal reached, on `--duration` (simulated seconds), on the planner's step
//! limit, when a process dies, or on Ctrl-C. It stops every process (SIGTERM, SIGKILL after
//! 3 s; the recorder last, once it can have read everything), removes what the domain left
//! in shared memory, and prints a summary (JSON with `--summary-json`) with the recorder's
//! account of what it recorded and lost, the holds per reason ([`holds_of`]: how many, when
//! the first) and the operating area with how close to its edge the estimates came
//! ([`FenceSummary`]).
//!
//! The launch owns its domain from before its first iceoryx2 port until its last process has
//! exited ([`uwbnav_node::domain::DomainLock`]): a second launch or a replay into it is
//! refused, naming the owner. Its scratch files live in the user's private runtime directory.
//! Supervision restarts a process with `--seq-start` for each topic it publishes, one past the
//! last seq the launcher observed of it, so that a restart is no new publisher in the data.
//! A recorder whose file fails (disk full) never ends the mission: the launcher prints the
//! writer's own error once, retires the recorder, and exits 3 at the goal
//! ([`EXIT_RECORDING_INCOMPLETE`]); so does a recorder that keeps dying.
//!
//! A launch file with real sensors (`[uwb] source = "dwm1001"`, `[encoder] source = "serial"`
//! or `"base"`) runs without robot-sim: the readers stamp with CLOCK_MONOTONIC and start
//! publishing at the start signal, `--duration` counts real seconds, there is no truth (no
//! RMSE) and no "stuck" end (a silent device shows as deadline misses). With `[robot.base]`
//! the motor-driver runs (and, with `source = "base"`, publishes the odometry instead of an
//! encoder-reader). Before anything starts, the launcher prints which process owns which
//! device, and every serial device the file names must exist: a missing one is named with its
//! key. With `[hil]` the fake-robot starts first (after the recorder) and creates those
//! devices; its truth scores the run and its safety score is the summary's `hil`. The
//! launcher follows the emergency stops on the control topic (`estop` in the summary) and
//! restarts a motor-driver or planner during one with `--estop-latched`.
//!
//! With `--live ADDR:PORT` (or the launch file's `[live] address`) the live-view process
//! starts last and serves the run over the Foxglove WebSocket protocol. It is a viewer, not
//! a part of the pipeline: it starts with the pipeline (an address it cannot listen on is
//! refused before time starts), is never restarted, and when it dies during the run the
//! launcher says so once (`live_error` in the summary) and the run goes on, its exit code
//! unaffected. It is stopped with the pipeline, so the port closes when the launch ends.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Result, anyhow, bail};
use apf_planner::PlanStatus;
use obf_estimator::EstimateFlags;
use serde::Serialize;
use uwbnav_node::iceoryx2::port::listener::Listener;
use uwbnav_node::iceoryx2::prelude::*;
use uwbnav_node::iceoryx2::waitset::WaitSetRunResult;
use uwbnav_node::{Input, Ipc, Output, check_time_scale, mono_ns};
use uwbnav_recording::channels::AnySample;
use uwbnav_recording::latency::{LatencyReport, LatencyTracker, Percentiles};
use uwbnav_types::config::RestartPolicy;
use uwbnav_types::samples::*;
use uwbnav_types::{EncoderSource, LaunchFile, RosDistro};

use crate::account::{
    EXIT_RECORDING_INCOMPLETE, RecorderStats, TopicRecord, final_account, parts_account,
    read_recorder_stats, recording_failure,
};
use crate::holds::{HoldCount, holds_of, print_holds};
use crate::procs::{self, Proc, ProcessReport, Spec, WHEEL_DRIVERS};
use crate::scenario;
use crate::session::{self, LIVE_VIEW, NodeArgs, Session};

/// The processes of a simulated run, in start order (without the encoder-reader when the
/// estimators use no odometry, `estimator.odometry = "none"`).
pub const ROLES: [&str; 5] = [
    "robot-sim",
    "uwb-reader",
    "encoder-reader",
    "obf-estimator",
    "apf-planner",
];

/// The ros2-bridge binary for the robot's ROS 2 distribution, when it is not `ros2-bridge`
/// itself: Humble's is built apart (ros2-client fixes the graph's GID length when it is
/// compiled), so a missing one is named with the command that builds it.
pub(crate) fn ros2_bridge_program(lf: &LaunchFile, dir: &Path) -> Result<Option<PathBuf>> {
    let distro = lf.ros2.as_ref().map(|r| r.distro).unwrap_or_default();
    if distro == RosDistro::Jazzy {
        return Ok(None);
    }
    let exe = dir.join(distro.bridge_binary());
    if !exe.exists() {
        bail!(
            "[ros2] distro = \"{}\" runs {}, which is not built: build it with `cargo build \
             --release -p ros2-bridge --no-default-features --features {}` (one build of the \
             workspace unifies ros2-client's features, and Jazzy's 16-byte GIDs would win)",
            distro.name(),
            exe.display(),
            distro.name()
        );
    }
    Ok(Some(exe))
}

/// The processes of a run on real sensors (no simulated robot), in start order: the fake
/// robot of a hardware-in-the-loop run first, the ROS 2 bridge of a ROS 2 robot, the
/// encoder-reader only for an encoder board of its own, the motor-driver only with a motor
/// board.
pub fn real_roles(lf: &LaunchFile) -> Vec<&'static str> {
    let mut v = Vec::new();
    if lf.hil.is_some() {
        v.push("fake-robot");
    }
    if lf.ros2.is_some() {
        // first: it brings the simulator's truth the simulated tag ranges from
        v.push("ros2-bridge");
    }
    v.push("uwb-reader");
    if lf.encoder.source == EncoderSource::Serial {
        v.push("encoder-reader");
    }
    if lf.robot.base.is_some() {
        v.push("motor-driver");
    }
    v.extend(["obf-estimator", "apf-planner"]);
    v
}

/// The process that publishes `topic` in a launch of `lf` (for the seqs of a restart).
fn publisher_of(lf: &LaunchFile, topic: &'static str) -> &'static str {
    match topic {
        TOPIC_GROUND_TRUTH if lf.hil.is_some() => "fake-robot",
        TOPIC_GROUND_TRUTH if lf.ros2.is_some() => "ros2-bridge",
        TOPIC_WHEEL_ODOMETRY if lf.encoder.source == EncoderSource::Ros2 => "ros2-bridge",
        TOPIC_GROUND_TRUTH => "robot-sim",
        TOPIC_WHEEL_ODOMETRY if lf.encoder.source == EncoderSource::Base => "motor-driver",
        TOPIC_WHEEL_ODOMETRY => "encoder-reader",
        TOPIC_UWB_RANGE => "uwb-reader",
        TOPIC_POSE_ESTIMATE => "obf-estimator",
        _ => "apf-planner",
    }
}

/// Without ground truth for this long (real time) the run is declared stuck.
const STUCK_TIMEOUT: Duration = Duration::from_secs(10);

/// Run the pipeline of a launch file as separate processes over iceoryx2.
///
/// Simulated time runs `--time-scale` times faster than real time. The run ends when the
/// planner reports the goal reached (exit code 0; 3 when the goal was reached but the
/// recording is incomplete: disk full, an I/O error, a recorder that kept failing), at its
/// step limit or at `--duration` (exit code 1), on Ctrl-C (exit code 130), or when a process
/// fails (exit code 2). The domain is owned by the run: a second launch or a replay into it is
/// refused (exit code 2) while any process of this one is alive.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Launch file (TOML). Default: launch/hall-40m.toml, or the built-in copy of it.
    pub file: Option<PathBuf>,
    /// Simulated time runs this many times faster than real time.
    #[arg(long, value_name = "K", default_value_t = 1.0)]
    pub time_scale: f64,
    /// Seed of the run's random streams (default: the launch file's `seed`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// End the run after this many simulated seconds (default: the planner's step limit
    /// times Ts, plus 5 s).
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// Domain of the run's iceoryx2 services (default: unique per launch, from the pid).
    #[arg(long, value_name = "NAME")]
    pub domain: Option<String>,
    /// Write the summary as JSON to this file.
    #[arg(long, value_name = "PATH")]
    pub summary_json: Option<PathBuf>,
    /// Record every topic to this MCAP file (default: runs/<scenario>-<UTC time>.mcap).
    #[arg(long, value_name = "PATH", conflicts_with = "no_record")]
    pub record: Option<PathBuf>,
    /// Do not record.
    #[arg(long)]
    pub no_record: bool,
    /// Serve the run live over the Foxglove WebSocket protocol on ADDR:PORT (a port alone:
    /// 127.0.0.1, this computer only; 0.0.0.0:PORT for every interface). In Foxglove: Open
    /// connection → Foxglove WebSocket → ws://HOST:PORT. Overrides the launch file's
    /// `[live] address`; off when neither names one. The live view is its own process: a
    /// slow or absent viewer, or a live view that dies, never holds up the pipeline.
    #[arg(long, value_name = "ADDR:PORT", value_parser = uwbnav_types::parse_live_address)]
    pub live: Option<std::net::SocketAddr>,
}

/// The address of the live view: `--live`, else the launch file's `[live] address` (already
/// validated with the file), else none.
pub fn live_address(
    flag: Option<std::net::SocketAddr>,
    lf: &LaunchFile,
) -> Result<Option<std::net::SocketAddr>> {
    match (flag, &lf.live.address) {
        (Some(a), _) => Ok(Some(a)),
        (None, Some(a)) => uwbnav_types::parse_live_address(a)
            .map(Some)
            .map_err(|e| anyhow!("launch file key `live.address`: {e}")),
        (None, None) => Ok(None),
    }
}

/// A run of estimates flagged by the uwb deadline: when the estimator reported it.
#[derive(Debug, Clone, Serialize)]
pub struct Detection {
    /// Pipeline time of the first flagged estimate, s.
    pub at_s: f64,
    /// Pipeline time from the previous normal estimate to it, s.
    pub after_s: f64,
    /// Flagged estimates in the run.
    pub estimates: u32,
    /// Of them, dead-reckoned (degraded).
    pub degraded: u32,
}

/// The emergency stops of a run.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct EstopSummary {
    /// Stops engaged (each `uwbnav estop` while not stopped).
    pub engaged: u64,
    /// Releases.
    pub released: u64,
    /// The planner's commands held with the reason "estop".
    pub holding_commands: u64,
    /// Still engaged at the end.
    pub latched_at_end: bool,
}

/// What went between the pipeline and a ROS 2 robot (the ros2-bridge's health, summed over
/// its incarnations).
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq)]
pub struct Ros2Summary {
    /// `/odom` messages taken as odometry.
    pub odom_received: u64,
    /// `/odom` messages refused (NaN, too fast, wrong frames, stamps going back or far from
    /// now, bursts).
    pub odom_rejected: u64,
    /// Ground-truth messages taken (a simulator).
    pub ground_truth_received: u64,
    /// Ground-truth messages refused.
    pub ground_truth_rejected: u64,
    /// Estimates published on the pose topic.
    pub pose_sent: u64,
    /// Estimates a full send window dropped.
    pub pose_dropped: u64,
    /// Wheel commands published on `/cmd_vel`.
    pub cmd_vel_sent: u64,
    /// Wheel commands a full send window dropped.
    pub cmd_vel_dropped: u64,
}

impl Ros2Summary {
    /// From the bridge's streams (`odom`, `ground_truth`, `pose`, `cmd_vel`) in its health
    /// samples, the last of each incarnation.
    fn of<'a>(healths: impl Iterator<Item = &'a Health>) -> Self {
        let mut r = Self::default();
        for h in healths {
            for st in &h.streams[..(h.n_streams as usize).min(MAX_STREAMS)] {
                match name_str(&st.name).as_str() {
                    ros2_stream::ODOM => {
                        r.odom_received += st.received;
                        r.odom_rejected += st.rejected;
                    }
                    ros2_stream::GROUND_TRUTH => {
                        r.ground_truth_received += st.received;
                        r.ground_truth_rejected += st.rejected;
                    }
                    ros2_stream::POSE => {
                        r.pose_sent += st.received;
                        r.pose_dropped += st.lost;
                    }
                    ros2_stream::CMD_VEL => {
                        r.cmd_vel_sent += st.received;
                        r.cmd_vel_dropped += st.lost;
                    }
                    _ => {}
                }
            }
        }
        r
    }
}

/// The operating area of a run and what the estimates did in it (`[fence]`).
#[derive(Debug, Clone, Serialize)]
pub struct FenceSummary {
    /// `hull+margin` (the hull of the anchors, the start and the goal, grown by the margin),
    /// `polygon` (the launch file's), or `off` (`enabled = false`: nothing holds).
    pub area: String,
    /// The margin around the hull, m (hull+margin only).
    pub margin_m: Option<f64>,
    /// The hull's or the polygon's vertices, m.
    pub vertices: Vec<[f64; 2]>,
    /// Estimates (with a position) outside the area.
    pub estimates_outside: u64,
    /// The smallest clearance of an estimate from the area's edge, m (negative: the farthest
    /// an estimate was outside); none without a fence or an estimate.
    pub min_clearance_m: Option<f64>,
    /// Estimates flagged implausible (the ranges could not explain them).
    pub implausible_estimates: u64,
    /// Epochs of the χ² test's window.
    pub window: u32,
    /// Its false-alarm probability per epoch.
    pub significance: f64,
}

/// The summary of a launch.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Domain.
    pub domain: String,
    /// Seed.
    pub seed: u64,
    /// Time scale.
    pub time_scale: f64,
    /// Why the run ended: goal, step-limit, duration, interrupted, process-exited, stuck.
    pub ended: String,
    /// What cut the run short, in words, when it ended `process-exited` (a process that
    /// exited and was not restarted: `restart = "never"`, or its restarts used up) or
    /// `stuck` (no ground truth); the launch then exits 2, after this summary.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cut_short: Option<String>,
    /// The planner reported the goal reached.
    pub goal_reached: bool,
    /// True distance from the goal when the planner reported it reached (or at the end), m.
    pub final_error_m: f64,
    /// RMS position error of the estimates against the truth at their stamps, m.
    pub rmse_xy_m: f64,
    /// RMS heading error over the estimates whose heading was known, rad.
    pub rmse_theta_rad: f64,
    /// Planner commands observed.
    pub cycles: u64,
    /// Estimates observed.
    pub estimates: u64,
    /// Estimates flagged degraded (dead-reckoned for lack of ranges).
    pub degraded_estimates: u64,
    /// Estimates published on a missed uwb deadline or an incomplete sweep.
    pub uwb_deadline_estimates: u64,
    /// Commands holding because of the pipeline (missed estimate deadline, degraded input,
    /// emergency stop, the fence, implausible estimates, shutdown).
    pub holding_commands: u64,
    /// Those commands per reason: how many, in how many holds, the first when.
    pub holds: BTreeMap<String, HoldCount>,
    /// The operating area and the plausibility test (`[fence]`).
    pub fence: FenceSummary,
    /// The emergency stops of the run (`uwbnav estop`).
    pub estop: EstopSummary,
    /// Hardware in the loop: the fake robot's safety score (none without `[hil]`).
    pub hil: Option<serde_json::Value>,
    /// A ROS 2 robot: what went through the ros2-bridge (none without `[ros2]`).
    pub ros2: Option<Ros2Summary>,
    /// When the estimator reported missing ranges.
    pub detections: Vec<Detection>,
    /// Where the truth stopped (its publisher died or hung) for longer than
    /// [`TRUTH_GAP_S`]: the run is not scored there.
    pub truth_gaps: Vec<TruthGap>,
    /// Estimates with no truth within one Ts of their stamp (in a truth gap): not scored.
    pub unscored_estimates: u64,
    /// Simulated time at the end, s (on real sensors: the real time of the run).
    pub sim_time_s: f64,
    /// The run was on real sensors (no simulated robot, no truth).
    pub real_sensors: bool,
    /// Real time from the start signal to the end, s.
    pub real_time_s: f64,
    /// Missed deadlines, per "process:stream", from the processes' health.
    pub deadline_misses: BTreeMap<String, u64>,
    /// Samples lost (seq gaps), per "process:stream".
    pub lost_samples: BTreeMap<String, u64>,
    /// Samples rejected, per "process:stream".
    pub rejected_samples: BTreeMap<String, u64>,
    /// End to end: acquisition of the newest range used → publication of the command, µs.
    pub latency_us: Percentiles,
    /// Per hop, µs.
    pub latency_hops_us: BTreeMap<String, Percentiles>,
    /// Pids that published health in this domain (must all be this run's processes).
    pub health_pids: Vec<u32>,
    /// The processes.
    pub processes: Vec<ProcessReport>,
    /// Shared-memory files of the domain the processes left behind (removed by the launcher).
    pub leftover_files: Vec<String>,
    /// The recording (none with `--no-record`).
    pub recording: Option<String>,
    /// The live view's address (`--live`, `[live] address`), when there was one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub live: Option<String>,
    /// Why the live view stopped before the end of the run, when it did.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub live_error: Option<String>,
    /// Its parts: the recording, then one more per restart of the recorder.
    pub recording_parts: Vec<String>,
    /// What the recorder recorded and lost, per topic.
    pub recorded: BTreeMap<String, TopicRecord>,
    /// Times the recorder's hand-over channel was full.
    pub recorder_channel_full: u64,
    /// Why the recording is incomplete (the writer's own error, or a recorder that kept
    /// failing), when it is: the mission went on without it.
    pub recording_error: Option<String>,
    /// The latency records behind `latency_us` (for `uwbnav bench`, which pools runs; not in
    /// the JSON).
    #[serde(skip)]
    pub latency_records: Vec<uwbnav_recording::LatencyRecord>,
}

impl Observed {
    /// Note the seq of a sample of `role` on `topic`.
    fn saw(&mut self, topic: &'static str, role: &str, seq: u64) {
        let last = self.last_seq.entry((topic, role.to_string())).or_default();
        *last = (*last).max(seq);
    }
}

/// What the launcher observes on the topics.
#[derive(Default)]
struct Observed {
    truth: Vec<(i64, f64, f64, f64)>,
    estimates: Vec<PoseEstimate>,
    ranges: HashMap<u64, UwbRange>,
    est_by_seq: HashMap<u64, PoseEstimate>,
    commands: u64,
    command_list: Vec<PlannerCommand>,
    holding: u64,
    reached_at: Option<i64>,
    step_limit: bool,
    /// The last health sample of each process incarnation, by (role, pid).
    health: BTreeMap<(String, u32), Health>,
    /// The last seq seen of each publisher, by (topic, role): a restarted process continues
    /// from there.
    last_seq: HashMap<(&'static str, String), u64>,
    health_pids: std::collections::BTreeSet<u32>,
    last_step: u32,
    estop: EstopSummary,
}

/// A stop of the truth stream longer than this is a [`TruthGap`], s.
pub const TRUTH_GAP_S: f64 = 0.25;

/// A stretch of the run without truth.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct TruthGap {
    /// The last truth before it, s.
    pub from_s: f64,
    /// The first truth after it, s (none: the truth never came back).
    pub to_s: Option<f64>,
}

/// The gaps longer than [`TRUTH_GAP_S`] in `stamps` (sorted, ns), the last one open when the
/// run went on until `end_ns` without truth.
fn truth_gaps(stamps: &[i64], end_ns: i64) -> Vec<TruthGap> {
    let gap_ns = (TRUTH_GAP_S * 1e9) as i64;
    let s = |ns: i64| ns as f64 * 1e-9;
    let mut out: Vec<TruthGap> = stamps
        .windows(2)
        .filter(|w| w[1] - w[0] > gap_ns)
        .map(|w| TruthGap {
            from_s: s(w[0]),
            to_s: Some(s(w[1])),
        })
        .collect();
    if let Some(&last) = stamps.last()
        && end_ns - last > gap_ns
    {
        out.push(TruthGap {
            from_s: s(last),
            to_s: None,
        });
    }
    out
}

/// Run the command.
pub fn main(args: Args) -> Result<ExitCode> {
    let (summary, source) = execute(&args)?;
    print_summary(&summary, &source);
    if let Some(p) = &args.summary_json {
        session::write_json(p, &summary)?;
    }
    if let Some(why) = &summary.cut_short {
        eprintln!("uwbnav launch: the run was cut short: {why}");
    }
    let recording_failed = summary.recording_error.is_some();
    let clean = session::exited_cleanly(&summary.processes, recording_failed);
    Ok(match summary.ended.as_str() {
        "goal" if clean && recording_failed => {
            eprintln!("uwbnav launch: the goal was reached; the recording is incomplete");
            ExitCode::from(EXIT_RECORDING_INCOMPLETE)
        }
        "goal" if clean => ExitCode::SUCCESS,
        "goal" => {
            eprintln!("uwbnav launch: the goal was reached but a process did not exit cleanly");
            ExitCode::from(2)
        }
        "interrupted" => ExitCode::from(130),
        "step-limit" | "duration" => ExitCode::from(1),
        _ => ExitCode::from(2),
    })
}

/// Run a launch and return its summary (not printed) and where its launch file came from;
/// `uwbnav bench latency` measures the pipeline through this too.
pub fn execute(args: &Args) -> Result<(Summary, String)> {
    check_time_scale(args.time_scale)?;
    let (lf, source) = scenario::load(args.file.as_deref())?;
    let seed = args.seed.unwrap_or(lf.seed);
    let duration = args
        .duration
        .unwrap_or(lf.planner.max_steps as f64 * lf.rates.ts + 5.0);
    if !(duration.is_finite() && duration > 0.0) {
        bail!("bad --duration {duration}: expected a number of seconds > 0");
    }
    // the domain is ours before any port of it exists, until our last process has exited
    let session = Session::open(args.domain.as_deref(), "launch")?;
    let mut lf = lf;
    uwbnav_node::resolve_devices(&mut lf, session.domain())?;
    if !lf.is_simulated() {
        check_real_sources(&lf, &source, args.time_scale)?;
    }
    let launch_file = scenario::file_for_children(args.file.as_deref(), session.scratch())?;
    let record = match (&args.record, args.no_record) {
        (_, true) => None,
        (Some(p), false) => Some(p.clone()),
        (None, false) => Some(default_recording_path(&lf.name)),
    };
    if let Some(p) = &record {
        session::prepare_recording_path(p)?;
    }

    let live = live_address(args.live, &lf)?;
    let result = run(&Launch {
        args,
        live,
        lf: &lf,
        source: &source,
        seed,
        duration,
        launch_file: &launch_file,
        record: record.as_deref(),
        session: &session,
    });
    let leftover = session.close();
    let mut summary = result?;
    summary.leftover_files = leftover;
    Ok((summary, source))
}

/// A launch as [`execute`] has read and checked it: what every step of [`run`] reads.
struct Launch<'a> {
    args: &'a Args,
    live: Option<std::net::SocketAddr>,
    lf: &'a LaunchFile,
    source: &'a str,
    seed: u64,
    duration: f64,
    launch_file: &'a Path,
    record: Option<&'a Path>,
    session: &'a Session,
}

/// Run a launch in its steps: [`observe`] the topics, [`plan`] the processes, [`start`]
/// them, [`Supervisor::supervise`] the run until it ends, and [`finish`] it.
fn run(launch: &Launch) -> Result<Summary> {
    let ipc = launch.session.ipc("launcher")?;
    let (mut watch, listeners) = observe(&ipc)?;
    let plan = plan(launch)?;
    let mut obs = Observed::default();

    let t0 = Instant::now();
    let mut procs = match start(launch, &plan, &ipc, &mut watch, &listeners, &mut obs, t0)? {
        Started::Running(procs) => procs,
        Started::Interrupted(procs) => {
            // SIGINT or SIGTERM before the start: nothing moved, the processes are stopped;
            // the run is summarised as interrupted, like one interrupted later
            eprintln!("uwbnav launch: interrupted while the processes were starting: stopped");
            return finish_before_start(launch, &plan, &obs, &procs, t0);
        }
    };
    let (sup, real_time_s) = Supervisor::new(launch, &plan, &ipc)
        .supervise(&mut watch, &listeners, &mut obs, &mut procs)?;
    finish(
        launch,
        &plan,
        &ipc,
        &mut watch,
        obs,
        procs,
        sup,
        real_time_s,
    )
}

/// The topics the launcher watches and the ports it steers the run through.
struct Watch {
    truth: Input<GroundTruth>,
    ranges: Input<UwbRange>,
    odo: Input<WheelOdometry>,
    ests: Input<PoseEstimate>,
    prog: Input<Progress>,
    cmds: Input<PlannerCommand>,
    health: Input<Health>,
    control: Output<Control>,
    /// The emergency stops (`uwbnav estop` publishes on the control topic too).
    controls: Input<Control>,
    /// That the launcher has seen each stop and release (`uwbnav estop` waits for it).
    acks: uwbnav_node::Watermarks,
}

/// The listeners that wake the launcher: the planner's commands and the health topic.
struct Listeners {
    cmd: Listener<ipc::Service>,
    health: Listener<ipc::Service>,
}

/// Observe: create every service of the domain before any process opens it, and subscribe
/// only the commands and the health wake the launcher: the pipeline's own hops notify no
/// listener of the launcher (each listener costs the publisher a datagram per sample).
fn observe(ipc: &Ipc) -> Result<(Watch, Listeners)> {
    let truth = ipc.poller::<GroundTruth>(TOPIC_GROUND_TRUTH)?;
    let ranges = ipc.poller::<UwbRange>(TOPIC_UWB_RANGE)?;
    let odo = ipc.poller::<WheelOdometry>(TOPIC_WHEEL_ODOMETRY)?;
    let ests = ipc.poller::<PoseEstimate>(TOPIC_POSE_ESTIMATE)?;
    let prog = ipc.poller::<Progress>(TOPIC_PROGRESS)?;
    let (l_cmd, cmds) = ipc.subscriber::<PlannerCommand>(TOPIC_PLANNER_COMMAND)?;
    let (l_health, health) = ipc.subscriber::<Health>(TOPIC_HEALTH)?;
    let control = ipc.publisher::<Control>(TOPIC_CONTROL)?;
    let controls = ipc.poller::<Control>(TOPIC_CONTROL)?;
    let acks = uwbnav_node::Watermarks::new(ipc, "launcher")?;
    Ok((
        Watch {
            truth,
            ranges,
            odo,
            ests,
            prog,
            cmds,
            health,
            control,
            controls,
            acks,
        },
        Listeners {
            cmd: l_cmd,
            health: l_health,
        },
    ))
}

impl Watch {
    /// Take the new truth samples; whether there was one.
    fn observe_truth(&mut self, lf: &LaunchFile, obs: &mut Observed) -> Result<bool> {
        let n_truth = obs.truth.len();
        self.truth.poll(|t| {
            obs.truth.push((t.header.stamp_ns, t.x, t.y, t.theta));
            obs.saw(
                TOPIC_GROUND_TRUTH,
                publisher_of(lf, TOPIC_GROUND_TRUTH),
                t.header.seq,
            );
        })?;
        Ok(obs.truth.len() > n_truth)
    }

    /// Take the new ranges and odometry.
    fn observe_sensors(&mut self, lf: &LaunchFile, obs: &mut Observed) -> Result<()> {
        self.ranges.poll(|r| {
            obs.ranges.insert(r.header.seq, r);
            obs.saw(TOPIC_UWB_RANGE, "uwb-reader", r.header.seq);
        })?;
        self.odo.poll(|o| {
            obs.saw(
                TOPIC_WHEEL_ODOMETRY,
                publisher_of(lf, TOPIC_WHEEL_ODOMETRY),
                o.header.seq,
            )
        })?;
        Ok(())
    }

    /// Follow the emergency stops on the control topic and acknowledge each; whether a stop
    /// was engaged now.
    fn observe_estops(&mut self, obs: &mut Observed, estopped: &mut bool) -> Result<bool> {
        let mut estop_now = false;
        let mut seen_stop = None;
        self.controls.poll(|c| {
            if matches!(
                c.command,
                control_command::ESTOP | control_command::ESTOP_RELEASE
            ) {
                seen_stop = Some(c.header.seq);
            }
            match c.command {
                control_command::ESTOP if !*estopped => {
                    *estopped = true;
                    estop_now = true;
                    obs.estop.engaged += 1;
                    eprintln!("\nuwbnav launch: EMERGENCY STOP engaged (uwbnav estop)");
                }
                control_command::ESTOP_RELEASE if *estopped => {
                    *estopped = false;
                    obs.estop.released += 1;
                    eprintln!("\nuwbnav launch: emergency stop released");
                }
                _ => {}
            }
        })?;
        if let Some(seq) = seen_stop {
            // counted: `uwbnav estop` may let go of its sample
            self.acks.publish(TOPIC_CONTROL, seq, 0, 0)?;
        }
        Ok(estop_now)
    }

    /// Take the new estimates and planner commands.
    fn observe_outputs(
        &mut self,
        l_cmd: &Listener<ipc::Service>,
        obs: &mut Observed,
    ) -> Result<()> {
        self.ests.poll(|e| {
            obs.est_by_seq.insert(e.header.seq, e);
            obs.estimates.push(e);
            obs.saw(TOPIC_POSE_ESTIMATE, "obf-estimator", e.header.seq);
        })?;
        self.cmds.drain(l_cmd, |c| {
            obs.saw(TOPIC_PLANNER_COMMAND, "apf-planner", c.header.seq);
            obs.commands += 1;
            obs.command_list.push(c);
            if c.hold_reason != hold_reason::NONE {
                obs.holding += 1;
            }
            if c.hold_reason == hold_reason::ESTOP {
                obs.estop.holding_commands += 1;
            }
            obs.last_step = c.step;
            match PlanStatus::from_u8(c.status) {
                Some(PlanStatus::Reached) if obs.reached_at.is_none() => {
                    obs.reached_at = Some(c.header.stamp_ns);
                }
                Some(PlanStatus::StepLimit) => obs.step_limit = true,
                _ => {}
            }
        })?;
        Ok(())
    }

    /// Take the new health samples: the processes that said they are ready, and whether the
    /// recorder said its file failed.
    fn observe_health(
        &mut self,
        l_health: &Listener<ipc::Service>,
        obs: &mut Observed,
    ) -> Result<(Vec<String>, bool)> {
        let mut ready: Vec<String> = Vec::new();
        let mut recorder_degraded = false;
        self.health.drain(l_health, |h| {
            obs.health_pids.insert(h.pid);
            let name = name_str(&h.process);
            if h.state == health_state::READY {
                ready.push(name.clone());
            }
            recorder_degraded |= h.state == health_state::DEGRADED && name == "recorder";
            obs.saw(TOPIC_HEALTH, &name, h.header.seq);
            obs.health.insert((name, h.pid), h);
        })?;
        Ok((ready, recorder_degraded))
    }

    /// Take the new progress watermarks (for the seqs of a restart).
    fn observe_progress(&mut self, obs: &mut Observed) -> Result<()> {
        self.prog
            .poll(|p| obs.saw(TOPIC_PROGRESS, &name_str(&p.process), p.header.seq))
    }
}

/// What a launch runs and where its processes report.
struct Plan {
    /// The processes, in start order.
    specs: Vec<Spec>,
    /// The recorder's account (its `--stats` file).
    stats_path: PathBuf,
    /// The fake robot's safety score (its `--report` file).
    hil_report: PathBuf,
    /// The fake robot's pseudo-terminal links ([`pty_links`]).
    links: Vec<PathBuf>,
    /// On real sensors: no simulated robot, no truth.
    real: bool,
}

/// Plan: choose the processes of the launch file (the recorder first, the live view last)
/// with their command lines, and tell the domain's lock their roles.
fn plan(launch: &Launch) -> Result<Plan> {
    let Launch {
        args,
        live,
        lf,
        source,
        seed,
        launch_file,
        record,
        session,
        ..
    } = *launch;
    let (domain, scratch, dir) = (session.domain(), session.scratch(), session.bin_dir());
    let links = pty_links(lf, domain);
    eprintln!(
        "uwbnav launch: {} ({source}), domain {domain}, seed {seed}, time scale {}",
        lf.name, args.time_scale
    );
    let nodes = NodeArgs::new(launch_file, domain, args.time_scale).with_seed(seed);
    let stats_path = scratch.join("recorder-stats.json");
    let mut specs = Vec::new();
    if let Some(path) = record {
        specs.push(nodes.recorder(path, &stats_path, &format!("uwbnav launch {source}")));
    }
    let real = !lf.is_simulated();
    let roles: Vec<&'static str> = if real {
        real_roles(lf)
    } else {
        ROLES
            .into_iter()
            .filter(|r| *r != "encoder-reader" || lf.uses_odometry())
            .collect()
    };
    let hil_report = scratch.join("hil-report.json");
    for role in roles {
        let extra = if role == "fake-robot" {
            vec!["--report".to_string(), hil_report.display().to_string()]
        } else {
            Vec::new()
        };
        let mut spec = nodes.spec(role, extra);
        if role == "ros2-bridge" {
            spec.program = ros2_bridge_program(lf, dir)?;
        }
        specs.push(spec);
    }
    if let Some(addr) = live {
        if let Some(w) = session::live_view_exposure(addr) {
            eprintln!("uwbnav launch: {w}");
        }
        specs.push(nodes.live_view(addr));
    }
    session.note_roles(&specs.iter().map(|s| s.role).collect::<Vec<_>>())?;
    Ok(Plan {
        specs,
        stats_path,
        hil_report,
        links,
        real,
    })
}

/// How the start of the processes ended.
enum Started {
    /// Every process connected and the start signal was sent.
    Running(Vec<Proc>),
    /// SIGINT or SIGTERM came first: the processes started so far, all stopped.
    Interrupted(Vec<Proc>),
}

/// Start the processes, each connected (its first health sample) before the next where it
/// must be, and then send the start signal: simulated time starts.
fn start(
    launch: &Launch,
    plan: &Plan,
    ipc: &Ipc,
    watch: &mut Watch,
    listeners: &Listeners,
    obs: &mut Observed,
    t0: Instant,
) -> Result<Started> {
    let dir = launch.session.bin_dir();
    let started = procs::start_connected(
        ipc,
        &listeners.health,
        &mut watch.health,
        dir,
        &plan.specs,
        "launch",
        |h| {
            obs.health_pids.insert(h.pid);
            // a process restarted before its next health sample continues from this one
            obs.saw(TOPIC_HEALTH, &name_str(&h.process), h.header.seq);
        },
    );
    let mut procs = match started.map_err(|e| e.downcast::<procs::StartInterrupted>()) {
        Ok(procs) => procs,
        Err(Ok(procs::StartInterrupted { procs })) => return Ok(Started::Interrupted(procs)),
        Err(Err(e)) => return Err(e),
    };
    procs::send_start(&mut watch.control)?;
    for p in procs.iter_mut() {
        p.mark_start();
    }
    eprintln!(
        "uwbnav launch: all {} processes connected after {:.0} ms: time started",
        plan.specs.len(),
        t0.elapsed().as_secs_f64() * 1e3
    );
    Ok(Started::Running(procs))
}

/// The summary of a launch interrupted while its processes were starting: nothing moved.
fn finish_before_start(
    launch: &Launch,
    plan: &Plan,
    obs: &Observed,
    procs: &[Proc],
    t0: Instant,
) -> Result<Summary> {
    let Launch {
        args,
        lf,
        seed,
        record,
        session,
        ..
    } = *launch;
    let mut recording_error = None;
    let stats =
        record.and_then(|p| final_account(&plan.stats_path, p, "launch", &mut recording_error));
    if let Some(p) = record
        && p.exists()
        && uwbnav_recording::holds_nothing(p)
    {
        let _ = std::fs::remove_file(p);
    }
    let real_time_s = t0.elapsed().as_secs_f64();
    let mut summary = summarise(
        lf,
        seed,
        session.domain(),
        args.time_scale,
        "interrupted".into(),
        real_time_s,
        obs,
        procs,
        stats,
    )?;
    summary.recording_error = recording_error;
    summary.hil = std::fs::read_to_string(&plan.hil_report)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    Ok(summary)
}

/// Supervise: the loop of a running launch, woken by the planner's commands, the health
/// topic and a 5 ms tick. It takes what the topics carry, follows the emergency stops,
/// restarts the processes that exit (as their restart policy says), and ends the run on the
/// goal, the step limit, the duration, a process that exited for good, a stuck run, or
/// SIGINT/SIGTERM.
struct Supervisor<'a> {
    launch: &'a Launch<'a>,
    plan: &'a Plan,
    ipc: &'a Ipc,
    /// The start signal.
    started: Instant,
    /// CLOCK_MONOTONIC at the start signal, ns.
    started_mono: u64,
    /// `--duration`, ns.
    duration_ns: i64,
    /// Standard error is a terminal: a status line.
    tty: bool,
    /// An emergency stop is engaged.
    estopped: bool,
    /// Restarted processes not yet ready: each is sent the start signal (and a latched
    /// emergency stop) once it is.
    restarted: BTreeSet<&'static str>,
    /// The recording's parts (a restarted recorder writes a new one).
    parts: Vec<PathBuf>,
    /// Why the run ended, once it has.
    ended: Option<String>,
    /// The launch's own error, when it has one.
    failure: Option<anyhow::Error>,
    /// Why the run ended early, when a process exited for good or the truth stopped: the run
    /// still ends with its summary (a launch's own error has none).
    cut_short: Option<String>,
    /// Why the recording is incomplete, when it is.
    recording_error: Option<String>,
    /// Why the live view stopped, when it did.
    live_error: Option<String>,
    /// When the last truth sample came.
    last_truth_at: Instant,
    /// When the status line was last written.
    last_status: Instant,
}

impl<'a> Supervisor<'a> {
    /// The supervisor of a launch whose processes have just been sent the start signal.
    fn new(launch: &'a Launch<'a>, plan: &'a Plan, ipc: &'a Ipc) -> Self {
        Self {
            launch,
            plan,
            ipc,
            started: Instant::now(),
            started_mono: mono_ns(),
            duration_ns: uwbnav_node::s_to_ns(launch.duration),
            tty: std::io::stderr().is_terminal(),
            estopped: false,
            restarted: BTreeSet::new(),
            parts: launch.record.map(Path::to_path_buf).into_iter().collect(),
            ended: None,
            failure: None,
            cut_short: None,
            recording_error: None,
            live_error: None,
            last_truth_at: Instant::now(),
            last_status: Instant::now(),
        }
    }

    /// Run the loop until the run ends; how it ended, and the real time from the start
    /// signal to the end, s.
    fn supervise(
        mut self,
        watch: &mut Watch,
        listeners: &Listeners,
        obs: &mut Observed,
        procs: &mut [Proc],
    ) -> Result<(Self, f64)> {
        let waitset = uwbnav_node::waitset()?;
        // woken by the planner's commands (the end of every cycle) and the health topic; the
        // other topics are drained at those wake-ups and on a 5 ms tick, so that observing
        // does not add wake-ups to the CPUs the pipeline runs on
        let _g = [
            uwbnav_node::attach(&waitset, &listeners.cmd)?,
            uwbnav_node::attach(&waitset, &listeners.health)?,
        ];
        let g_tick = uwbnav_node::attach_interval(&waitset, Duration::from_millis(5))?;
        let mut ticks = 0u64;
        self.last_truth_at = Instant::now();
        self.last_status = Instant::now();
        let run_result = uwbnav_node::wait_loop(&waitset, |id| {
            let tick = id.has_event_from(&g_tick);
            if tick {
                ticks += 1;
            }
            match self.wake(watch, listeners, obs, procs, tick) {
                Err(e) => {
                    self.failure = Some(e);
                    self.ended = Some("error".into());
                    CallbackProgression::Stop
                }
                Ok(()) if self.ended.is_some() => CallbackProgression::Stop,
                Ok(()) => CallbackProgression::Continue,
            }
        });
        if self.tty {
            eprintln!();
        }
        let real_time_s = self.started.elapsed().as_secs_f64();
        for p in procs.iter_mut() {
            p.mark_end();
        }
        match run_result {
            Ok(WaitSetRunResult::Interrupt | WaitSetRunResult::TerminationRequest) => {
                self.ended = Some("interrupted".into());
            }
            Ok(_) => {}
            Err(e) => {
                self.failure = Some(e);
            }
        }
        Ok((self, real_time_s))
    }

    /// One wake-up: take what the topics carry, act on it, supervise the processes on the
    /// tick, and end the run when it is over.
    fn wake(
        &mut self,
        watch: &mut Watch,
        listeners: &Listeners,
        obs: &mut Observed,
        procs: &mut [Proc],
        tick: bool,
    ) -> Result<()> {
        let lf = self.launch.lf;
        if watch.observe_truth(lf, obs)? {
            self.last_truth_at = Instant::now();
        }
        watch.observe_sensors(lf, obs)?;
        let estop_now = watch.observe_estops(obs, &mut self.estopped)?;
        watch.observe_outputs(&listeners.cmd, obs)?;
        if estop_now {
            // a wheels' driver waiting for its restart is what stops the wheels now (the
            // board, or the ROS 2 base, runs on until then): restart it at once, latched
            for p in procs.iter_mut().filter(|p| WHEEL_DRIVERS.contains(&p.role)) {
                if p.restart_at.is_some() {
                    p.restart_at = Some(Instant::now());
                }
            }
        }
        let (ready, recorder_degraded) = watch.observe_health(&listeners.health, obs)?;
        if recorder_degraded {
            // the file failed: the writer's own error, once; the mission goes on
            let why = || {
                recording_failure(
                    &self.plan.stats_path,
                    obs.truth.last().map_or(0.0, |t| t.0 as f64 * 1e-9),
                )
            };
            session::recording_stopped("launch", "mission", why, &mut self.recording_error);
        }
        for name in &ready {
            let Some(role) = self.restarted.take(name.as_str()) else {
                continue;
            };
            // a restarted process waits for the start signal, like the first (robot-sim
            // starts its time on it, a motor-driver its encoder polling); one restarted
            // during an emergency stop is told again, in case the stop came while it
            // was starting (the launcher passed --estop-latched if it came before)
            procs::send_start(&mut watch.control)?;
            if self.estopped && procs::latches_estop(role) {
                procs::send_control(&mut watch.control, control_command::ESTOP)?;
            }
        }
        watch.observe_progress(obs)?;
        if tick {
            // supervision: every 5 ms, so that a process is restarted within its backoff
            // plus a few ms
            self.supervise_processes(obs, procs)?;
        }
        // pipeline time: simulated, or CLOCK_MONOTONIC since the start on real sensors
        let t_ns = if self.plan.real {
            mono_ns().saturating_sub(self.started_mono) as i64
        } else {
            obs.truth.last().map_or(0, |t| t.0)
        };
        if self.ended.is_none() {
            if obs.reached_at.is_some() {
                self.ended = Some("goal".into());
            } else if obs.step_limit {
                self.ended = Some("step-limit".into());
            } else if t_ns >= self.duration_ns {
                self.ended = Some("duration".into());
            }
        }
        if self.tty && self.last_status.elapsed() > Duration::from_millis(200) {
            self.last_status = Instant::now();
            self.status_line(obs, t_ns);
        }
        Ok(())
    }

    /// The processes that exited, and the restarts due; a run without truth is stuck.
    fn supervise_processes(&mut self, obs: &Observed, procs: &mut [Proc]) -> Result<()> {
        let plan = self.plan;
        for (i, p) in procs.iter_mut().enumerate() {
            if self.ended.is_some() {
                break;
            }
            if p.restart_at.is_none() && !p.retired && p.poll_exit()? && !self.exited(obs, p) {
                break;
            }
            if p.restart_at.is_some_and(|at| Instant::now() >= at) {
                self.restart(obs, p, &plan.specs[i])?;
            }
        }
        // on real sensors there is no truth; a silent device is reported, not fatal
        if !plan.real && self.last_truth_at.elapsed() > STUCK_TIMEOUT && self.ended.is_none() {
            self.ended = Some("stuck".into());
            self.cut_short = Some(format!("no ground truth for {STUCK_TIMEOUT:?}: stuck"));
        }
        Ok(())
    }

    /// `p` has exited: restart it later (after its backoff), retire it, or end the run, as
    /// its restart policy and its role say. False when the exit is the run's interruption
    /// (then no other process is looked at).
    fn exited(&mut self, obs: &Observed, p: &mut Proc) -> bool {
        if p.role == "fake-robot" {
            // its links, before anyone reopens them (a restart makes new ones)
            remove_pty_links(&self.plan.links);
        }
        let rt = self.launch.lf.pipeline.rt(p.role).unwrap_or_default();
        let code = p.exit.unwrap_or(-1);
        let how = p.how_it_ended();
        let allowed = match rt.restart {
            RestartPolicy::Never => false,
            RestartPolicy::OnFailure => code != 0,
            RestartPolicy::Always => true,
        };
        if uwbnav_node::termination_requested() {
            // Ctrl-C on a terminal reaches the whole process group: a process
            // that left on it before this launcher acted on the signal is the
            // interruption, not a failure
            self.ended = Some("interrupted".into());
            return false;
        } else if p.role == LIVE_VIEW {
            // a viewer that dies never stops the robot, nor is it restarted
            // (a port another process took would fail again)
            p.retired = true;
            self.live_error
                .get_or_insert(session::live_view_ended("launch", &how));
        } else if p.role == "recorder" && code == i32::from(uwbnav_node::EXIT_RECORDING_FAILED) {
            // its file failed and it said why: another one would fail too
            p.retired = true;
            let why = || {
                recording_failure(
                    &self.plan.stats_path,
                    obs.truth.last().map_or(0.0, |t| t.0 as f64 * 1e-9),
                )
            };
            session::recording_stopped("launch", "mission", why, &mut self.recording_error);
        } else if allowed && p.restarts < rt.max_restarts {
            let backoff = (u64::from(rt.restart_backoff_ms) << p.restarts.min(5)).min(2000);
            p.restart_at = Some(Instant::now() + Duration::from_millis(backoff));
            eprintln!(
                "uwbnav launch: {} (pid {}) {how}: restart {} of at most {} in \
                 {backoff} ms",
                p.role,
                p.pid,
                p.restarts + 1,
                rt.max_restarts
            );
        } else if p.role == "recorder" {
            // a recorder that keeps dying never stops the robot
            p.retired = true;
            let why = || {
                format!(
                    "recording stopped at {:.1} s: the recorder {how}{}",
                    obs.truth.last().map_or(0.0, |t| t.0 as f64 * 1e-9),
                    if allowed {
                        format!(" (after {} restarts)", p.restarts)
                    } else {
                        String::new()
                    }
                )
            };
            session::recording_stopped("launch", "mission", why, &mut self.recording_error);
        } else {
            self.ended = Some("process-exited".into());
            self.cut_short = Some(format!(
                "{} {how} during the run{}",
                p.role,
                if allowed {
                    format!(" (after {} restarts)", p.restarts)
                } else {
                    String::new()
                }
            ));
        }
        true
    }

    /// Start `p` again from `spec`, continuing where its predecessor stopped: its
    /// publishers' seqs, the robot's truth, the last estimate, a latched emergency stop, the
    /// recording's next part.
    fn restart(&mut self, obs: &Observed, p: &mut Proc, spec: &Spec) -> Result<()> {
        match self.ipc.clean_dead_nodes() {
            Ok(n) if n > 0 => {
                eprintln!("uwbnav launch: cleaned {n} dead iceoryx2 node(s)")
            }
            Ok(_) => {}
            Err(e) => eprintln!("uwbnav launch: {e:#}"),
        }
        let mut spec = spec.clone();
        // its publishers continue their seqs: a restart is no new publisher
        for ((topic, role), seq) in &obs.last_seq {
            if role == p.role {
                spec.args.push("--seq-start".into());
                spec.args.push(format!("{topic}={}", seq + 1));
            }
        }
        match p.role {
            "robot-sim" | "fake-robot" => {
                if let Some(&(t, x, y, th)) = obs.truth.last() {
                    spec.args.push("--resume".into());
                    spec.args.push(format!("{t},{x},{y},{th}"));
                    if p.role == "fake-robot" {
                        spec.args.push("--resume-travelled".into());
                        spec.args.push(path_length(&obs.truth).to_string());
                    }
                }
            }
            "obf-estimator" => {
                // from the last estimate the pipeline saw, never from nothing
                spec.args.push("--resumed".into());
                if let Some(e) = obs.estimates.last() {
                    spec.args.push("--resume-estimate".into());
                    spec.args.push(serde_json::to_string(e)?);
                }
            }
            r if self.estopped && procs::latches_estop(r) => {
                // a stop is latched across a restart
                spec.args.push("--estop-latched".into());
            }
            "recorder" => {
                let part = recording_part(
                    self.launch.record.unwrap_or(Path::new("run.mcap")),
                    self.parts.len() + 1,
                );
                set_arg(&mut spec.args, "--output", &part.display().to_string());
                spec.args.push("--continuation".into());
                self.parts.push(part);
            }
            _ => {}
        }
        p.respawn(self.launch.session.bin_dir(), &spec, "launch")?;
        self.launch.session.note_restart(p.role)?;
        self.restarted.insert(p.role);
        Ok(())
    }

    /// The status line on a terminal: time, step, pose, distance to the goal, estimates,
    /// deadline misses.
    fn status_line(&self, obs: &Observed, t_ns: i64) {
        let lf = self.launch.lf;
        let misses: u64 = obs
            .health
            .values()
            .flat_map(|h| h.streams[..h.n_streams as usize].iter())
            .map(|s| s.missed_deadlines)
            .sum();
        let (x, y) = obs.truth.last().map_or((0.0, 0.0), |t| (t.1, t.2));
        eprint!(
            "\r  t {:6.2} s  step {:4}  pose ({x:6.2}, {y:6.2})  to goal {:5.2} m  \
             estimates {:4}  misses {:3}  ",
            t_ns as f64 * 1e-9,
            obs.last_step,
            (x - lf.goal.x).hypot(y - lf.goal.y),
            obs.estimates.len(),
            misses
        );
    }
}

/// Finish: stop the pipeline, still collecting its last health samples, and the recorder
/// last, once every sample it could receive was published; the observers of the run
/// (`uwbnav top`, `uwbnav topic`) detach first, so that what is left in shared memory is the
/// run's. Then the recorder's account and the summary.
#[allow(clippy::too_many_arguments)]
fn finish(
    launch: &Launch,
    plan: &Plan,
    ipc: &Ipc,
    watch: &mut Watch,
    mut obs: Observed,
    procs: Vec<Proc>,
    sup: Supervisor,
    real_time_s: f64,
) -> Result<Summary> {
    let Launch {
        args,
        live,
        lf,
        seed,
        record,
        session,
        ..
    } = *launch;
    let Supervisor {
        estopped,
        mut parts,
        ended,
        failure,
        cut_short,
        mut recording_error,
        live_error,
        ..
    } = sup;
    session.note_ending()?;
    let mut procs_left = procs;
    procs::stop_in_order(&mut procs_left, || {
        watch.health.poll(|h| {
            obs.health.insert((name_str(&h.process), h.pid), h);
        })
    })?;
    procs::wait_for_observers(ipc);
    remove_pty_links(&plan.links);
    // no empty part is left behind: a part without a complete chunk holds nothing; a part
    // whose path the recorder refused (what is there is not this recording's) is no part
    let restarted = parts.len() > 1;
    let refused = read_recorder_stats(&plan.stats_path, Path::new(""))
        .ok()
        .filter(|s| s.not_created)
        .map(|s| PathBuf::from(s.path));
    parts.retain(|p| Some(p) != refused.as_ref() && session::keep_part(p));
    let stats = record
        .and_then(|path| final_account(&plan.stats_path, path, "launch", &mut recording_error));
    if let Some(e) = failure {
        return Err(e);
    }
    obs.estop.latched_at_end = estopped;
    let mut summary = summarise(
        lf,
        seed,
        session.domain(),
        args.time_scale,
        ended.unwrap_or_else(|| "interrupted".into()),
        real_time_s,
        &obs,
        &procs_left,
        stats,
    )?;
    if restarted {
        // a restarted recorder: account for the parts together, the gap between them
        // counted as lost (the last recorder's account is of its part alone)
        summary.recorded = parts_account(&parts)?;
    }
    summary.recording = parts.first().map(|p| p.display().to_string());
    summary.recording_parts = parts.iter().map(|p| p.display().to_string()).collect();
    summary.recording_error = recording_error;
    summary.live = live.map(|a| a.to_string());
    summary.live_error = live_error;
    summary.cut_short = cut_short;
    if lf.hil.is_some() {
        summary.hil = std::fs::read_to_string(&plan.hil_report)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok());
        // a fake robot that died for good leaves no score; the summary says why it ended
        if summary.hil.is_none() && summary.cut_short.is_none() {
            bail!(
                "the fake robot left no score ({}): did it exit early?",
                plan.hil_report.display()
            );
        }
    }
    Ok(summary)
}

/// The fake robot's pseudo-terminal links: `[robot.base] device` and `[uwb] device` of a
/// `[hil]` launch file, `{run_dir}` resolved for `domain` (none without `[hil]`).
fn pty_links(lf: &LaunchFile, domain: &str) -> Vec<PathBuf> {
    let mut lf = lf.clone();
    if lf.hil.is_none() || uwbnav_node::resolve_devices(&mut lf, domain).is_err() {
        return Vec::new();
    }
    [lf.robot.base.map(|b| b.device), lf.uwb.device]
        .into_iter()
        .flatten()
        .map(PathBuf::from)
        .collect()
}

/// Remove the fake robot's pseudo-terminal links ([`pty_links`]): when the fake robot has
/// died (it removes them itself when it exits; a SIGKILL leaves them) and at the end of the
/// run, so that no reader reopens a dead link whose `/dev/pts` number another terminal may
/// have taken meanwhile, and nothing is left outside the run's directory. Only a symbolic
/// link to `/dev/pts/` is removed, never a device or a file.
fn remove_pty_links(links: &[PathBuf]) {
    for path in links {
        let is_link = std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink());
        if is_link && std::fs::read_link(path).is_ok_and(|t| t.starts_with("/dev/pts/")) {
            let _ = std::fs::remove_file(path);
        }
    }
}

/// The length of the path through the truth samples `(t, x, y, θ)`, m.
fn path_length(truth: &[(i64, f64, f64, f64)]) -> f64 {
    truth
        .windows(2)
        .map(|w| (w[1].1 - w[0].1).hypot(w[1].2 - w[0].2))
        .sum()
}

/// Part `n` (from 1) of a recording: the path itself, then `<stem>-part<n>.mcap` beside it
/// (a restarted recorder writes a new part).
pub fn recording_part(path: &Path, n: usize) -> PathBuf {
    if n <= 1 {
        return path.to_path_buf();
    }
    let stem = path
        .file_stem()
        .map_or_else(|| "run".to_string(), |s| s.to_string_lossy().into_owned());
    path.with_file_name(format!("{stem}-part{n}.mcap"))
}

/// Replace the value after `flag` in `args`.
fn set_arg(args: &mut [String], flag: &str, value: &str) {
    if let Some(i) = args.iter().position(|a| a == flag)
        && let Some(v) = args.get_mut(i + 1)
    {
        *v = value.to_string();
    }
}

/// A launch file with real sensors: real time only, and every serial device it names must
/// be there (a missing one is named with its key before anything starts).
fn check_real_sources(lf: &LaunchFile, source: &str, time_scale: f64) -> Result<()> {
    if time_scale != 1.0 {
        bail!(
            "{source}: real sensors run in real time: --time-scale {time_scale} is only for \
             simulated sources"
        );
    }
    for (key, path, role) in lf.device_owners() {
        eprintln!(
            "uwbnav launch: {key} = {path}: owned by {role}{}",
            if lf.hil.is_some() {
                " (a pseudo-terminal of the fake robot)"
            } else {
                ""
            }
        );
        // the fake robot of a HIL run creates its devices when it starts
        if lf.hil.is_none() && !Path::new(path).exists() {
            bail!(
                "{source}: key `{key}`: the serial device {path} does not exist (is the device \
                 plugged in and named by this path? `ls /dev/serial/by-id/` lists the serial \
                 devices by their stable names)"
            );
        }
    }
    Ok(())
}

/// `runs/<scenario>-<UTC date>-<UTC time>.mcap` (relative to the working directory).
fn default_recording_path(scenario: &str) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // civil date from days since 1970-01-01 (H. Hinnant's algorithm)
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    let name: String = scenario
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    PathBuf::from("runs").join(format!(
        "{name}-{y:04}{m:02}{d:02}-{:02}{:02}{:02}.mcap",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    ))
}

#[allow(clippy::too_many_arguments)]
fn summarise(
    lf: &LaunchFile,
    seed: u64,
    domain: &str,
    time_scale: f64,
    ended: String,
    real_time_s: f64,
    obs: &Observed,
    procs: &[Proc],
    stats: Option<RecorderStats>,
) -> Result<Summary> {
    let mut truth = obs.truth.clone();
    truth.sort_by_key(|t| t.0);
    let nearest = |stamp: i64| -> Option<(i64, f64, f64, f64)> {
        let i = truth.partition_point(|t| t.0 < stamp);
        [i.checked_sub(1), Some(i)]
            .into_iter()
            .flatten()
            .filter_map(|j| truth.get(j))
            .min_by_key(|t| (t.0 - stamp).abs())
            .copied()
    };
    // an estimate is scored against the truth at its stamp, not against a stale one
    let ts_ns = uwbnav_node::s_to_ns(lf.rates.ts);
    let truth_at = |stamp: i64| -> Option<(f64, f64, f64)> {
        nearest(stamp)
            .filter(|t| (t.0 - stamp).abs() <= ts_ns)
            .map(|t| (t.1, t.2, t.3))
    };
    let mut unscored = 0u64;
    let (mut se_xy, mut n_xy, mut se_th, mut n_th) = (0.0, 0u64, 0.0, 0u64);
    let mut detections: Vec<Detection> = Vec::new();
    let mut last_normal: Option<i64> = None;
    let mut in_run = false;
    let (mut degraded, mut uwb_deadline) = (0u64, 0u64);
    let area = lf.fence();
    let (mut outside, mut implausible, mut min_clearance) = (0u64, 0u64, None::<f64>);
    for e in &obs.estimates {
        let flags = EstimateFlags(e.flags & pose_flags::ESTIMATOR_MASK);
        if e.flags & pose_flags::IMPLAUSIBLE != 0 {
            implausible += 1;
        }
        if !flags.contains(EstimateFlags::NO_ESTIMATE) && area != uwbnav_types::geometry::Fence::Off
        {
            let c = area.clearance([e.x, e.y]);
            outside += u64::from(c < 0.0);
            min_clearance = Some(min_clearance.map_or(c, |m| m.min(c)));
        }
        if e.flags & pose_flags::DEGRADED != 0 {
            degraded += 1;
        }
        if e.flags & pose_flags::UWB_DEADLINE != 0 {
            uwb_deadline += 1;
            if !in_run {
                in_run = true;
                detections.push(Detection {
                    at_s: e.header.stamp_ns as f64 * 1e-9,
                    after_s: last_normal
                        .map_or(f64::NAN, |t| (e.header.stamp_ns - t) as f64 * 1e-9),
                    estimates: 0,
                    degraded: 0,
                });
            }
            if let Some(d) = detections.last_mut() {
                d.estimates += 1;
                if e.flags & pose_flags::DEGRADED != 0 {
                    d.degraded += 1;
                }
            }
        } else {
            in_run = false;
            last_normal = Some(e.header.stamp_ns);
        }
        if flags.contains(EstimateFlags::NO_ESTIMATE) {
            continue;
        }
        let Some((x, y, th)) = truth_at(e.header.stamp_ns) else {
            if lf.is_simulated() || lf.hil.is_some() {
                unscored += 1;
            }
            continue;
        };
        {
            se_xy += (e.x - x).powi(2) + (e.y - y).powi(2);
            n_xy += 1;
            if !flags.contains(EstimateFlags::HEADING_UNKNOWN) {
                se_th += unicycle::wrap_angle(e.theta - th).powi(2);
                n_th += 1;
            }
        }
    }
    let rms = |se: f64, n: u64| {
        if n == 0 {
            f64::NAN
        } else {
            (se / n as f64).sqrt()
        }
    };
    let end_stamp = obs
        .reached_at
        .unwrap_or_else(|| truth.last().map_or(0, |t| t.0));
    let final_error_m = nearest(end_stamp).map_or(f64::NAN, |(_, x, y, _)| {
        (x - lf.goal.x).hypot(y - lf.goal.y)
    });
    let stamps: Vec<i64> = truth.iter().map(|t| t.0).collect();
    let run_end = obs
        .estimates
        .iter()
        .map(|e| e.header.stamp_ns)
        .chain(obs.command_list.iter().map(|c| c.header.stamp_ns))
        .max()
        .unwrap_or(0);
    let truth_gaps = if truth.is_empty() {
        Vec::new()
    } else {
        truth_gaps(&stamps, run_end)
    };

    // latency: the one computation the recorder and `uwbnav latency` use too
    let mut timeline: Vec<AnySample> = obs
        .ranges
        .values()
        .map(|r| AnySample::Range(*r))
        .chain(obs.estimates.iter().map(|e| AnySample::Estimate(*e)))
        .chain(obs.command_list.iter().map(|c| AnySample::Command(*c)))
        .collect();
    timeline.sort_by_key(|s| (s.header().publish_mono_ns, s.topic()));
    let mut tracker = LatencyTracker::default();
    let records: Vec<_> = timeline.iter().filter_map(|s| tracker.observe(s)).collect();
    let latency = LatencyReport::from_records(&records);
    let mut deadline_misses = BTreeMap::new();
    let mut lost = BTreeMap::new();
    let mut rejected = BTreeMap::new();
    // summed over the incarnations of a restarted process
    for ((name, _), h) in &obs.health {
        for s in &h.streams[..(h.n_streams as usize).min(MAX_STREAMS)] {
            let key = format!("{name}:{}", name_str(&s.name));
            *deadline_misses.entry(key.clone()).or_insert(0) += s.missed_deadlines;
            *lost.entry(key.clone()).or_insert(0) += s.lost;
            *rejected.entry(key).or_insert(0) += s.rejected;
        }
    }
    let sim_time_s = if lf.is_simulated() {
        truth.last().map_or(0.0, |t| t.0 as f64 * 1e-9)
    } else {
        real_time_s
    };
    let processes = procs.iter().map(|p| p.report(sim_time_s)).collect();
    Ok(Summary {
        scenario: lf.name.clone(),
        domain: domain.to_string(),
        seed,
        time_scale,
        goal_reached: ended == "goal",
        ended,
        cut_short: None,
        final_error_m,
        rmse_xy_m: rms(se_xy, n_xy),
        rmse_theta_rad: rms(se_th, n_th),
        cycles: obs.commands,
        estimates: obs.estimates.len() as u64,
        degraded_estimates: degraded,
        uwb_deadline_estimates: uwb_deadline,
        holding_commands: obs.holding,
        holds: holds_of(&obs.command_list),
        fence: FenceSummary {
            area: area.kind().to_string(),
            margin_m: area.margin(),
            vertices: area.vertices().to_vec(),
            estimates_outside: outside,
            min_clearance_m: min_clearance,
            implausible_estimates: implausible,
            window: lf.fence.window,
            significance: lf.fence.significance,
        },
        estop: obs.estop,
        hil: None,
        ros2: lf.ros2.as_ref().map(|_| {
            Ros2Summary::of(
                obs.health
                    .iter()
                    .filter(|((name, _), _)| name == "ros2-bridge")
                    .map(|(_, h)| h),
            )
        }),
        detections,
        truth_gaps,
        unscored_estimates: unscored,
        sim_time_s,
        real_sensors: !lf.is_simulated(),
        real_time_s,
        deadline_misses,
        lost_samples: lost,
        rejected_samples: rejected,
        latency_us: latency.e2e_us,
        latency_hops_us: latency.hops_us,
        health_pids: obs.health_pids.iter().copied().collect(),
        processes,
        leftover_files: Vec::new(),
        recording: stats.as_ref().map(|s| s.path.clone()),
        recording_parts: Vec::new(),
        recorded: stats.as_ref().map(|s| s.topics.clone()).unwrap_or_default(),
        recorder_channel_full: stats.map_or(0, |s| s.channel_full),
        recording_error: None,
        live: None,
        live_error: None,
        latency_records: records,
    })
}

fn print_summary(s: &Summary, source: &str) {
    println!("scenario        {} ({source})", s.scenario);
    println!(
        "pipeline        {} processes, domain {}, seed {}, time scale {}",
        s.processes.len(),
        s.domain,
        s.seed,
        s.time_scale
    );
    println!(
        "ended           {}   goal reached {}   after {} commands ({:.1} s {}, {:.1} s real)",
        s.ended,
        if s.goal_reached { "yes" } else { "NO" },
        s.cycles,
        s.sim_time_s,
        if s.real_sensors {
            "of pipeline time"
        } else {
            "simulated"
        },
        s.real_time_s
    );
    println!("final error     {:.3} m from the goal", s.final_error_m);
    for g in &s.truth_gaps {
        match g.to_s {
            Some(to) => println!(
                "TRUTH STOPPED   at {:.2} s for {:.2} s (the estimates in between are not scored)",
                g.from_s,
                to - g.from_s
            ),
            None => println!(
                "TRUTH STOPPED   at {:.2} s and never came back (not scored after it)",
                g.from_s
            ),
        }
    }
    println!("RMSE position   {:.4} m", s.rmse_xy_m);
    println!("RMSE heading    {:.4} rad", s.rmse_theta_rad);
    let l = &s.latency_us;
    println!(
        "latency e2e     p50 {:.1} us  p90 {:.1}  p99 {:.1}  max {:.1}  (n = {})",
        l.p50, l.p90, l.p99, l.max, l.count
    );
    for (k, l) in &s.latency_hops_us {
        println!(
            "  {k:<38} p50 {:.1} us  p90 {:.1}  p99 {:.1}  max {:.1}",
            l.p50, l.p90, l.p99, l.max
        );
    }
    let misses: u64 = s.deadline_misses.values().sum();
    println!(
        "deadline misses {misses}   degraded estimates {}   holding commands {}",
        s.degraded_estimates, s.holding_commands
    );
    for (k, v) in s.deadline_misses.iter().filter(|(_, v)| **v > 0) {
        println!("  {k:<38} {v}");
    }
    print_holds(&s.holds);
    let f = &s.fence;
    let area = match (f.area.as_str(), f.margin_m) {
        ("hull+margin", Some(m)) => format!(
            "the hull of the anchors, start and goal ({} points) + {m} m",
            f.vertices.len()
        ),
        ("polygon", _) => format!("polygon of {} vertices", f.vertices.len()),
        _ => "off (fence.enabled = false: nothing holds)".to_string(),
    };
    match f.min_clearance_m {
        Some(c) if c < 0.0 => println!(
            "fence           {area}: {} estimates OUTSIDE, the farthest {:.2} m; {} implausible",
            f.estimates_outside, -c, f.implausible_estimates
        ),
        Some(c) => println!(
            "fence           {area}: every estimate inside, {c:.2} m from the edge at the \
             closest; {} implausible",
            f.implausible_estimates
        ),
        None => println!(
            "fence           {area}; {} implausible estimates",
            f.implausible_estimates
        ),
    }
    if s.estop.engaged > 0 {
        println!(
            "emergency stop  engaged {}   released {}   commands held {}{}",
            s.estop.engaged,
            s.estop.released,
            s.estop.holding_commands,
            if s.estop.latched_at_end {
                "   STILL ENGAGED at the end"
            } else {
                ""
            }
        );
    }
    if let Some(r) = &s.ros2 {
        println!(
            "ros2            /odom {} taken, {} refused   ground truth {} taken, {} refused   \
             pose {} sent, {} dropped   /cmd_vel {} sent, {} dropped",
            r.odom_received,
            r.odom_rejected,
            r.ground_truth_received,
            r.ground_truth_rejected,
            r.pose_sent,
            r.pose_dropped,
            r.cmd_vel_sent,
            r.cmd_vel_dropped
        );
    }
    let ms_2 = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2} ms"));
    if let Some(h) = &s.hil {
        let num = |k: &str| h.get(k).and_then(|v| v.as_f64());
        let ms = |k: &str| num(k).map_or("-".to_string(), |v| format!("{v:.0} ms"));
        println!(
            "hil             {} motor commands   longest coast without a command {}   \
             e-stop to zero {} (wheels at a standstill {})   moved during e-stop {}",
            num("motor_commands").unwrap_or(0.0),
            ms("max_moving_without_command_ms"),
            ms("estop_to_zero_ms"),
            ms("estop_to_standstill_ms"),
            num("moved_during_estop_m").map_or("-".to_string(), |v| format!("{v:.3} m"))
        );
        if let Some(w) = h.get("line_to_motor_ms").filter(|w| !w.is_null()) {
            let f = |k: &str| w.get(k).and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
            println!(
                "  tag line to motor command  p50 {:.2} ms   p99 {:.2} ms   n {}   \
                 (the serial links alone: {})",
                f("p50"),
                f("p99"),
                f("n"),
                ms_2(num("serial_floor_ms"))
            );
        }
        if let Some(n) = num("board_resets").filter(|&n| n > 0.0) {
            println!(
                "  board resets on the port's open {n}   wheel commands obeyed before it had \
                 answered since: {}",
                num("moved_before_answer").unwrap_or(0.0)
            );
        }
    }
    match &s.recording {
        Some(r) => {
            println!("recording       {r}");
            for (topic, t) in &s.recorded {
                println!("  {topic:<38} recorded {:<7} lost {}", t.recorded, t.lost);
            }
            if s.recorder_channel_full > 0 {
                println!(
                    "  the writer fell behind {} times (the receiver waited; nothing lost)",
                    s.recorder_channel_full
                );
            }
        }
        None if s.recording_error.is_some() => println!("recording       none"),
        None => println!("recording       none (--no-record)"),
    }
    if let Some(e) = &s.recording_error {
        println!("  INCOMPLETE: {e}");
    }
    if let Some(a) = &s.live {
        match &s.live_error {
            Some(e) => println!("live view       ws://{a} (stopped early: {e})"),
            None => println!("live view       ws://{a}"),
        }
    }
    for p in &s.processes {
        println!(
            "  {:<15} pid {:<8} cpu {:.3} s ({:.2} % of a core per simulated s)  {}{}{}",
            p.name,
            p.pid,
            p.cpu_s,
            100.0 * p.cpu_per_sim_s,
            match &p.signal {
                Some(sig) => format!("killed by {sig}"),
                None => format!("exit {}", p.exit_code),
            },
            if p.killed {
                " (SIGKILL after SIGTERM)"
            } else {
                ""
            },
            match p.restarts {
                0 => String::new(),
                n => format!("  restarts {n}"),
            }
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stopped_truth_is_a_gap_and_one_that_never_came_back_is_open() {
        let ms = |v: &[i64]| v.iter().map(|m| m * 1_000_000).collect::<Vec<i64>>();
        // every 33 ms, then 400 ms without truth (a fake robot restarted), then on
        let stamps = ms(&[0, 33, 66, 466, 499]);
        let gaps = truth_gaps(&stamps, 499_000_000);
        assert_eq!(
            gaps,
            vec![TruthGap {
                from_s: 0.066,
                to_s: Some(0.466)
            }]
        );
        // a pause shorter than the limit is no gap; the run going on 1 s after the last
        // truth is an open one
        let gaps = truth_gaps(&ms(&[0, 200, 400]), 1_400_000_000);
        assert_eq!(
            gaps,
            vec![TruthGap {
                from_s: 0.4,
                to_s: None
            }]
        );
        assert!(truth_gaps(&ms(&[0, 200, 400]), 600_000_000).is_empty());
    }
}
