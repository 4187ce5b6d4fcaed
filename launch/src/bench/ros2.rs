//! `uwbnav bench ros2`: what the ros2-bridge adds between the pipeline and a ROS 2 robot, in
//! latency, CPU and memory, against Cyclone DDS's own latency between two of its processes,
//! measured in one run.
//!
//! Two measurements, interleaved over `--rounds` (bridge, baseline, bridge, ...) so that a
//! change of the machine's load falls on both:
//!
//! 1. **the bridge**: this process publishes on iceoryx2, at the launch file's Ts, an estimate
//!    and, half a period later, a planner command, as the estimator and the planner do; the
//!    ros2-bridge (the real binary, with the launch file's `[ros2]`) turns them into
//!    `/uwbnav/pose` and `/cmd_vel`. A Cyclone DDS reader (`ros2_peer.py rx`, woken by a
//!    Cyclone WaitSet) stamps each on arrival. A third process plays the base and its
//!    simulator (`/odom` and `/ground_truth` at 50 Hz), so the bridge carries its whole load
//!    while its CPU time and peak resident memory are read from `/proc`.
//! 2. **the baseline**: a Cyclone DDS writer process (`ros2_peer.py tx`) sends the same two
//!    message types at the same rate to the same reader code in another process.
//!
//! The span is the same in both: from just before the publishing call (iceoryx2's for the
//! bridge, DDS's for the baseline) to the reader's take, both on CLOCK_MONOTONIC of this host.
//! Each pose carries its cycle number in `position.x`; each command a speed of its own among
//! five (10 µm/s apart), so that a keep-alive repeat of the previous command is never taken
//! for it.
//!
//! Every DDS participant runs in a private network namespace that holds only loopback
//! (`unshare --net`, multicast on `lo`): nothing is sent to any address but loopback. It needs
//! root (or unprivileged user namespaces) and Python with the `cyclonedds` wheel (11.0.1);
//! the peer script and the message definitions it imports are built into `uwbnav`.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use serde::Serialize;
use uwbnav_recording::latency::{Percentiles, histogram_ns, percentiles};
use uwbnav_types::samples::*;
use uwbnav_types::{CmdVelType, LaunchFile};

use crate::procs::{self, Spec};
use crate::session::Session;

/// The Cyclone DDS peer, written into the bench's scratch directory.
const PEER: &str = include_str!("ros2_peer.py");
/// The ROS 2 message classes and rmw_cyclonedds' QoS it imports (the CDR golden files' own).
const MESSAGES: &str = include_str!("../../../processes/ros2-msgs/golden/make_golden.py");
/// Cycles before the measured ones in each phase (discovery settles, the safety layer ramps
/// up to the commanded speed).
const WARM: u32 = 20;
/// The commands' speeds, m/s, in turn: consecutive commands differ, by so little that the
/// safety layer's acceleration ramp lets each through unchanged (3 m/s² needs 3.3 µs for
/// 10 µm/s), so each `/cmd_vel` names the command it carries.
const SPEEDS: [f64; 5] = [0.2, 0.20001, 0.20002, 0.20003, 0.20004];
/// How long a sample may take to count as the one sent, ns (a later one is lost).
const MATCH_WINDOW_NS: u64 = 50_000_000;
/// The namespace's network: loopback up, with multicast (DDS's default discovery).
const NET: &str =
    "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo";
/// The targets: the bridge's latency within this factor of Cyclone's own.
const TARGET_RATIO: f64 = 2.0;
/// The bridge's CPU, % of one core.
const TARGET_CPU_PCT: f64 = 3.0;
/// The bridge's peak resident memory, MB.
const TARGET_RSS_MB: f64 = 40.0;

/// Measure the ros2-bridge's added latency, CPU and memory against Cyclone DDS's own latency.
///
/// `estimate/pose` published on iceoryx2 → `/uwbnav/pose` taken by a Cyclone DDS reader, and
/// `planner/command` → `/cmd_vel`, at the launch file's Ts; against the same two message
/// types between two Cyclone DDS processes, measured in the same run. Also the bridge's CPU
/// (% of one core) and peak resident memory while it carries a base's `/odom` and a
/// simulator's `/ground_truth` at 50 Hz. Needs root (a private network namespace holding
/// only loopback for every DDS participant) and Python with `cyclonedds` 11.0.1. Progress on
/// standard error; the figures (or `--json`) on standard output.
#[derive(Debug, clap::Args)]
pub struct Ros2Args {
    /// The launch file whose `[ros2]` the bridge runs with (`cmd_vel_type = "twist"`).
    #[arg(value_name = "FILE", default_value = "launch/ros2-sim.toml")]
    file: PathBuf,
    /// Measured samples of each path (poses, commands) per measurement, over all rounds.
    #[arg(long, value_name = "N", default_value_t = 300)]
    cycles: u32,
    /// Rounds: each measurement in this many parts, interleaved (bridge, baseline, ...).
    #[arg(long, value_name = "R", default_value_t = 2)]
    rounds: u32,
    /// Python with the `cyclonedds` wheel [default: $UWBNAV_ROS2_VENV/bin/python, else
    /// ~/.cache/uwbnav-ros2-venv/bin/python, the venv tests/setup.sh makes].
    #[arg(long, value_name = "PATH")]
    python: Option<PathBuf>,
    /// Print JSON instead of the table.
    #[arg(long)]
    json: bool,
}

/// The figures.
#[derive(Debug, Clone, Serialize)]
pub struct Ros2Report {
    /// Measured samples per path and measurement.
    pub cycles: u32,
    /// Rounds.
    pub rounds: u32,
    /// Estimates (and commands) per second.
    pub rate_hz: f64,
    /// `estimate/pose` → `/uwbnav/pose` through the bridge, µs.
    pub pose_bridge_us: Percentiles,
    /// A pose between two Cyclone DDS processes, µs.
    pub pose_baseline_us: Percentiles,
    /// `planner/command` → `/cmd_vel` through the bridge, µs.
    pub cmd_vel_bridge_us: Percentiles,
    /// A Twist between two Cyclone DDS processes, µs.
    pub cmd_vel_baseline_us: Percentiles,
    /// Bridge p50 / baseline p50, poses.
    pub ratio_pose_p50: f64,
    /// Bridge p99 / baseline p99, poses.
    pub ratio_pose_p99: f64,
    /// Bridge p50 / baseline p50, commands.
    pub ratio_cmd_vel_p50: f64,
    /// Bridge p99 / baseline p99, commands.
    pub ratio_cmd_vel_p99: f64,
    /// The bridge's CPU time per second of the measured cycles, % of one core.
    pub bridge_cpu_pct: f64,
    /// The bridge's peak resident memory (VmHWM), MB.
    pub bridge_rss_peak_mb: f64,
    /// Every p50 ratio within 2.
    pub latency_within_2x: bool,
    /// CPU below 3 % of a core.
    pub cpu_below_3_pct: bool,
    /// Peak resident memory below 40 MB.
    pub rss_below_40_mb: bool,
    /// Samples sent but never taken (all four paths), of `4 * cycles`.
    pub lost: u64,
}

/// One line of the peer's log: what, when (CLOCK_MONOTONIC ns), its value.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Seen {
    pose: bool,
    t_ns: u64,
    value: f64,
}

fn read_log(path: &Path) -> Result<Vec<Seen>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    text.lines()
        .map(|l| {
            let mut w = l.split_whitespace();
            let bad = || anyhow!("{}: bad line {l:?}", path.display());
            let pose = match w.next() {
                Some("pose") => true,
                Some("cmd") => false,
                _ => return Err(bad()),
            };
            let t_ns = w.next().and_then(|s| s.parse().ok()).ok_or_else(bad)?;
            let value = w.next().and_then(|s| s.parse().ok()).ok_or_else(bad)?;
            Ok(Seen { pose, t_ns, value })
        })
        .collect()
}

/// The cycle a pose's `position.x` names (0.01 k).
fn cycle_of(x: f64) -> Option<u32> {
    let k = (x * 100.0).round();
    (k >= 0.0 && (x * 100.0 - k).abs() < 1e-6).then_some(k as u32)
}

/// Latencies of the measured cycles (from `WARM` on), ns: each sent `(cycle, t, value)`
/// matched to the first sample taken after it with the same value, within the window. The
/// second figure is how many were never taken.
fn match_latencies(sent: &[(u32, u64, f64)], taken: &[(u64, f64)]) -> (Vec<u64>, u64) {
    let mut out = Vec::new();
    let mut lost = 0;
    for &(_, t, v) in sent.iter().filter(|s| s.0 >= WARM) {
        match taken
            .iter()
            .find(|&&(tr, vr)| tr > t && tr - t <= MATCH_WINDOW_NS && (vr - v).abs() < 1e-9)
        {
            Some(&(tr, _)) => out.push(tr - t),
            None => lost += 1,
        }
    }
    (out, lost)
}

fn percentiles_ns(v: &[u64]) -> Result<Percentiles> {
    let mut h = histogram_ns().ok_or_else(|| anyhow!("no histogram"))?;
    for &ns in v {
        h.record(ns.max(1))?;
    }
    Ok(percentiles(&h))
}

/// A process's peak resident memory, kB (`VmHWM`).
fn peak_rss_kb(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn default_python() -> PathBuf {
    std::env::var_os("UWBNAV_ROS2_VENV")
        .map_or_else(
            || {
                PathBuf::from(std::env::var_os("HOME").unwrap_or_default())
                    .join(".cache/uwbnav-ros2-venv")
            },
            PathBuf::from,
        )
        .join("bin/python")
}

/// `bash -c SCRIPT` in a private network namespace (loopback only), dying with this process
/// (`setpriv --pdeathsig`, `unshare --kill-child`).
fn in_namespace(script: &str) -> Vec<String> {
    [
        "--pdeathsig",
        "TERM",
        "unshare",
        "--net",
        "--fork",
        "--kill-child=TERM",
        "bash",
        "-c",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain(std::iter::once(format!(
        "set -e; {NET}; [ \"$(ip -o link | wc -l)\" = 1 ] || {{ echo 'the namespace holds more than lo' >&2; exit 99; }}; {script}"
    )))
    .collect()
}

/// The DDS name of a ROS 2 topic.
fn dds_topic(ros: &str) -> String {
    format!("rt{ros}")
}

/// What one round of the bridge gave.
struct BridgeRound {
    pose_ns: Vec<u64>,
    cmd_ns: Vec<u64>,
    lost: u64,
    cpu_s: f64,
    wall_s: f64,
    rss_kb: u64,
}

/// One round of the bridge: `n` measured cycles.
fn bridge_round(
    file: &Path,
    lf: &LaunchFile,
    py: &Path,
    scratch: &Path,
    round: u32,
    n: u32,
) -> Result<BridgeRound> {
    let r = lf.ros2.as_ref().ok_or_else(|| anyhow!("no [ros2]"))?;
    let domain = format!("benchros{}r{round}", std::process::id());
    let session = Session::open(Some(&domain), "bench")?;
    let res = (|| -> Result<BridgeRound> {
        let ipc = session.ipc("bench")?;
        // every service the bridge opens exists first, as the launcher makes them
        let mut est_out = ipc.publisher::<PoseEstimate>(TOPIC_POSE_ESTIMATE)?;
        let mut cmd_out = ipc.publisher::<PlannerCommand>(TOPIC_PLANNER_COMMAND)?;
        let _control = ipc.publisher::<Control>(TOPIC_CONTROL)?;
        let _odo = ipc.poller::<WheelOdometry>(TOPIC_WHEEL_ODOMETRY)?;
        let _truth = ipc.poller::<GroundTruth>(TOPIC_GROUND_TRUTH)?;
        let (l_health, mut health) = ipc.subscriber::<Health>(TOPIC_HEALTH)?;
        let log = scratch.join(format!("bridge-rx-{round}.txt"));
        let peer = scratch.join("ros2_peer.py");
        let bridge = crate::launch::ros2_bridge_program(lf, session.bin_dir())?
            .unwrap_or_else(|| session.bin_dir().join("ros2-bridge"));
        let script = format!(
            "{py} {peer} robot --rate 50 --odom-topic {odom} --truth-topic {truth} & \
             {py} {peer} rx --pose-topic {pose} --cmd-topic {cmd} --out {log} & \
             unset {parent}; exec {bridge} --launch {file} --domain {domain}",
            py = py.display(),
            peer = peer.display(),
            odom = dds_topic(&r.odom_topic),
            truth = dds_topic(&r.ground_truth_topic),
            pose = dds_topic(&r.pose_topic),
            cmd = dds_topic(&r.cmd_vel_topic),
            log = log.display(),
            parent = uwbnav_node::PARENT_PID_ENV,
            bridge = bridge.display(),
            file = file.display(),
        );
        let spec = Spec {
            role: "ros2-bridge",
            args: in_namespace(&script),
            program: Some(PathBuf::from("setpriv")),
        };
        let mut pid = None;
        let mut ps = procs::start_connected(
            &ipc,
            &l_health,
            &mut health,
            session.bin_dir(),
            std::slice::from_ref(&spec),
            "bench",
            |h| {
                if name_str(&h.process) == "ros2-bridge" {
                    pid = Some(h.pid);
                }
            },
        )?;
        let out = (|| -> Result<(Sent, f64, f64, u64)> {
            let pid = pid.ok_or_else(|| anyhow!("the bridge's health named no pid"))?;
            // discovery: the ROS 2 reader matches the bridge's writers
            if !uwbnav_node::sleep(&ipc, Duration::from_secs(2)) {
                bail!("interrupted");
            }
            let period = Duration::from_secs_f64(lf.rates.ts);
            let t0 = Instant::now();
            let (mut poses, mut cmds) = (Vec::new(), Vec::new());
            let (mut cpu0, mut wall0) = (0.0, t0);
            for k in 0..WARM + n {
                if k == WARM {
                    cpu0 = procs::cpu_seconds(pid).unwrap_or(0.0);
                    wall0 = Instant::now();
                }
                sleep_until(&ipc, t0 + period * k)?;
                let x = 0.01 * f64::from(k);
                let t = uwbnav_node::mono_ns();
                est_out.publish(t as i64, t, 0, |header| PoseEstimate {
                    header,
                    x,
                    cov: [0.01, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.001],
                    oldest_origin_mono_ns: t,
                    ranges_used: 4,
                    epoch: k,
                    trigger: estimate_trigger::COMPLETE,
                    last_range_seq: NO_SEQ,
                    last_odometry_seq: NO_SEQ,
                    ..PoseEstimate::default()
                })?;
                poses.push((k, t, x));
                sleep_until(&ipc, t0 + period * k + period / 2)?;
                let v = SPEEDS[k as usize % SPEEDS.len()];
                let t = uwbnav_node::mono_ns();
                cmd_out.publish(t as i64, t, 0, |header| PlannerCommand {
                    header,
                    v,
                    step: k,
                    hold_reason: hold_reason::NONE,
                    trigger: command_trigger::ESTIMATE,
                    ..PlannerCommand::default()
                })?;
                cmds.push((k, t, v));
            }
            sleep_until(&ipc, t0 + period * (WARM + n))?;
            let cpu_s = procs::cpu_seconds(pid).unwrap_or(0.0) - cpu0;
            let wall_s = wall0.elapsed().as_secs_f64();
            let rss_kb = peak_rss_kb(pid).ok_or_else(|| anyhow!("no VmHWM of pid {pid}"))?;
            Ok(((poses, cmds), cpu_s, wall_s, rss_kb))
        })();
        // the bridge itself first (unshare, its parent, passes no signal on), then the rest
        if let Some(pid) = pid {
            let _ = nix::sys::signal::kill(
                nix::unistd::Pid::from_raw(pid as i32),
                nix::sys::signal::Signal::SIGTERM,
            );
        }
        procs::stop_all(&mut ps);
        let ((poses, cmds), cpu_s, wall_s, rss_kb) = out?;
        let seen = read_log(&log)?;
        let taken = |pose: bool| -> Vec<(u64, f64)> {
            seen.iter()
                .filter(|s| s.pose == pose)
                .map(|s| (s.t_ns, s.value))
                .collect()
        };
        let (pose_ns, l1) = match_latencies(&poses, &taken(true));
        let (cmd_ns, l2) = match_latencies(&cmds, &taken(false));
        Ok(BridgeRound {
            pose_ns,
            cmd_ns,
            lost: l1 + l2,
            cpu_s,
            wall_s,
            rss_kb,
        })
    })();
    session.close();
    res
}

/// What was sent, `(cycle, CLOCK_MONOTONIC ns, value)`: the poses and the commands.
type Sent = (Vec<(u32, u64, f64)>, Vec<(u32, u64, f64)>);

/// Sleep until `t`; an error on SIGINT or SIGTERM.
fn sleep_until(ipc: &uwbnav_node::Ipc, t: Instant) -> Result<()> {
    let now = Instant::now();
    if t > now && !uwbnav_node::sleep(ipc, t - now) {
        bail!("interrupted");
    }
    Ok(())
}

/// One round of the baseline: `n` measured cycles between two Cyclone DDS processes.
fn baseline_round(
    py: &Path,
    scratch: &Path,
    rate_hz: f64,
    round: u32,
    n: u32,
) -> Result<(Vec<u64>, Vec<u64>, u64)> {
    let (rx_log, tx_log) = (
        scratch.join(format!("baseline-rx-{round}.txt")),
        scratch.join(format!("baseline-tx-{round}.txt")),
    );
    let peer = scratch.join("ros2_peer.py");
    let topics = "--pose-topic rt/uwbnav_bench/pose --cmd-topic rt/uwbnav_bench/cmd_vel";
    let script = format!(
        "{py} {peer} rx {topics} --out {rx} & \
         exec {py} {peer} tx {topics} --cycles {cycles} --rate {rate_hz} --out {tx}",
        py = py.display(),
        peer = peer.display(),
        rx = rx_log.display(),
        tx = tx_log.display(),
        cycles = WARM + n,
    );
    let o = Command::new("setpriv")
        .args(in_namespace(&script))
        .stdin(Stdio::null())
        .output()
        .context("cannot run setpriv/unshare")?;
    if !o.status.success() {
        bail!(
            "the Cyclone DDS baseline failed ({}): {}",
            o.status,
            String::from_utf8_lossy(&o.stderr).trim()
        );
    }
    // the reader's last lines: it exits once the writer (its parent) has gone
    std::thread::sleep(Duration::from_millis(300));
    let (sent, seen) = (read_log(&tx_log)?, read_log(&rx_log)?);
    let of = |log: &[Seen], pose: bool| -> Vec<(u32, u64, f64)> {
        log.iter()
            .filter(|s| s.pose == pose)
            .filter_map(|s| cycle_of(s.value).map(|k| (k, s.t_ns, s.value)))
            .collect()
    };
    let taken = |pose: bool| -> Vec<(u64, f64)> {
        of(&seen, pose).iter().map(|&(_, t, v)| (t, v)).collect()
    };
    let (pose, l1) = match_latencies(&of(&sent, true), &taken(true));
    let (cmd, l2) = match_latencies(&of(&sent, false), &taken(false));
    Ok((pose, cmd, l1 + l2))
}

/// Run `uwbnav bench ros2`.
pub fn main(args: Ros2Args) -> Result<ExitCode> {
    if args.rounds == 0 || args.cycles < 5 * args.rounds {
        bail!(
            "bad --cycles {} / --rounds {}: at least 5 cycles per round",
            args.cycles,
            args.rounds
        );
    }
    let lf = LaunchFile::from_path(&args.file)?;
    let file = std::path::absolute(&args.file)?;
    let r = lf.ros2.as_ref().ok_or_else(|| {
        anyhow!(
            "{}: no [ros2]: the benchmark runs the ros2-bridge of a ROS 2 robot's launch file",
            args.file.display()
        )
    })?;
    if r.cmd_vel_type != CmdVelType::Twist {
        bail!(
            "{}: cmd_vel_type = \"twist-stamped\": the benchmark's reader takes Twist",
            args.file.display()
        );
    }
    let py = args.python.clone().unwrap_or_else(default_python);
    if !py.exists() {
        bail!(
            "{}: no Python with the cyclonedds wheel (`bash tests/setup.sh` makes that venv; or \
             `python3 -m venv DIR && DIR/bin/pip install cyclonedds==11.0.1`, then --python \
             DIR/bin/python)",
            py.display()
        );
    }
    let rate_hz = 1.0 / lf.rates.ts;
    // the bench's own domain holds the scratch directory with the peer script
    let session = Session::open(None, "bench")?;
    let res = (|| -> Result<Ros2Report> {
        let scratch = session.scratch();
        std::fs::write(scratch.join("ros2_peer.py"), PEER)?;
        std::fs::write(scratch.join("make_golden.py"), MESSAGES)?;
        let per = args.cycles.div_ceil(args.rounds);
        let (mut pb, mut cb, mut pc, mut cc) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let (mut lost, mut cpu_s, mut wall_s, mut rss_kb) = (0, 0.0, 0.0, 0u64);
        for round in 0..args.rounds {
            eprintln!(
                "uwbnav bench ros2: round {}/{}: the bridge ({per} cycles at {rate_hz} Hz)",
                round + 1,
                args.rounds
            );
            let b = bridge_round(&file, &lf, &py, scratch, round, per)?;
            pb.extend(b.pose_ns);
            cb.extend(b.cmd_ns);
            lost += b.lost;
            cpu_s += b.cpu_s;
            wall_s += b.wall_s;
            rss_kb = rss_kb.max(b.rss_kb);
            eprintln!(
                "uwbnav bench ros2: round {}/{}: Cyclone DDS between two processes",
                round + 1,
                args.rounds
            );
            let (p, c, l) = baseline_round(&py, scratch, rate_hz, round, per)?;
            pc.extend(p);
            cc.extend(c);
            lost += l;
        }
        let total = u64::from(per * args.rounds) * 4;
        if lost * 10 > total {
            bail!("{lost} of {total} samples were never taken: no figure worth quoting");
        }
        let (pose_bridge_us, pose_baseline_us, cmd_vel_bridge_us, cmd_vel_baseline_us) = (
            percentiles_ns(&pb)?,
            percentiles_ns(&pc)?,
            percentiles_ns(&cb)?,
            percentiles_ns(&cc)?,
        );
        let ratio = |a: f64, b: f64| if b > 0.0 { a / b } else { f64::NAN };
        let ratio_pose_p50 = ratio(pose_bridge_us.p50, pose_baseline_us.p50);
        let ratio_cmd_vel_p50 = ratio(cmd_vel_bridge_us.p50, cmd_vel_baseline_us.p50);
        let bridge_cpu_pct = 100.0 * cpu_s / wall_s.max(1e-9);
        let bridge_rss_peak_mb = rss_kb as f64 / 1024.0;
        Ok(Ros2Report {
            cycles: per * args.rounds,
            rounds: args.rounds,
            rate_hz,
            ratio_pose_p99: ratio(pose_bridge_us.p99, pose_baseline_us.p99),
            ratio_cmd_vel_p99: ratio(cmd_vel_bridge_us.p99, cmd_vel_baseline_us.p99),
            latency_within_2x: ratio_pose_p50 <= TARGET_RATIO && ratio_cmd_vel_p50 <= TARGET_RATIO,
            cpu_below_3_pct: bridge_cpu_pct < TARGET_CPU_PCT,
            rss_below_40_mb: bridge_rss_peak_mb < TARGET_RSS_MB,
            pose_bridge_us,
            pose_baseline_us,
            cmd_vel_bridge_us,
            cmd_vel_baseline_us,
            ratio_pose_p50,
            ratio_cmd_vel_p50,
            bridge_cpu_pct,
            bridge_rss_peak_mb,
            lost,
        })
    })();
    session.close();
    let report = res?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_report(&report);
    }
    Ok(ExitCode::SUCCESS)
}

fn print_report(r: &Ros2Report) {
    println!(
        "uwbnav bench ros2: {} samples per path, {} round(s), {} Hz; from the publishing call to \
         a Cyclone DDS reader's take, µs",
        r.cycles, r.rounds, r.rate_hz
    );
    println!(
        "{:<44} {:>9} {:>9} {:>9} {:>9} {:>6}",
        "path", "p50", "p90", "p99", "max", "count"
    );
    let row = |what: &str, p: &Percentiles| {
        println!(
            "{what:<44} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>6}",
            p.p50, p.p90, p.p99, p.max, p.count
        );
    };
    row("estimate/pose -> /uwbnav/pose (bridge)", &r.pose_bridge_us);
    row("pose, Cyclone DDS process -> process", &r.pose_baseline_us);
    row("planner/command -> /cmd_vel (bridge)", &r.cmd_vel_bridge_us);
    row(
        "Twist, Cyclone DDS process -> process",
        &r.cmd_vel_baseline_us,
    );
    let verdict = |ok: bool| if ok { "met" } else { "MISSED" };
    println!(
        "bridge / Cyclone: pose p50 {:.2}x p99 {:.2}x, cmd_vel p50 {:.2}x p99 {:.2}x \
         (target: p50 within {TARGET_RATIO}x: {})",
        r.ratio_pose_p50,
        r.ratio_pose_p99,
        r.ratio_cmd_vel_p50,
        r.ratio_cmd_vel_p99,
        verdict(r.latency_within_2x)
    );
    println!(
        "the bridge: CPU {:.2} % of a core (target < {TARGET_CPU_PCT} %: {}), peak resident \
         memory {:.1} MB (target < {TARGET_RSS_MB} MB: {}); {} sample(s) never taken",
        r.bridge_cpu_pct,
        verdict(r.cpu_below_3_pct),
        r.bridge_rss_peak_mb,
        verdict(r.rss_below_40_mb),
        r.lost
    );
    println!(
        "(a virtual machine's host pauses it at times: the medians are the figures; the tails are not)"
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_command_is_matched_to_its_own_value_not_a_keepalive_of_the_previous_one() {
        let ms = 1_000_000;
        // a command sent at 100 ms; a keep-alive of the one before arrives just after it, the
        // command itself 0.3 ms after it
        let [a, b, .., e] = SPEEDS;
        let sent = [(WARM, 100 * ms, a), (WARM + 1, 200 * ms, b)];
        let taken = [
            (100 * ms + 100_000, e),
            (100 * ms + 300_000, a),
            (200 * ms + 400_000, b),
        ];
        let (lat, lost) = match_latencies(&sent, &taken);
        assert_eq!((lat, lost), (vec![300_000, 400_000], 0));
        // a warm-up cycle is not counted; one never taken within the window is lost
        let sent = [(WARM - 1, 0, 0.20), (WARM, 100 * ms, 0.21)];
        let taken = [(5 * ms, 0.20), (100 * ms + MATCH_WINDOW_NS + 1, 0.21)];
        assert_eq!(match_latencies(&sent, &taken), (vec![], 1));
    }

    #[test]
    fn a_pose_names_its_cycle() {
        assert_eq!(cycle_of(0.01 * 37.0), Some(37));
        assert_eq!(cycle_of(0.0), Some(0));
        assert_eq!(cycle_of(0.005), None);
        assert_eq!(cycle_of(-0.01), None);
    }

    #[test]
    fn the_peer_log_is_read_and_bad_lines_are_named() {
        let dir = std::env::temp_dir().join(format!("uwbnav-bench-ros2-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("log.txt");
        std::fs::write(&p, "pose 12 0.37\ncmd 13 0.2\n").unwrap();
        let log = read_log(&p).unwrap();
        assert_eq!(
            log,
            vec![
                Seen {
                    pose: true,
                    t_ns: 12,
                    value: 0.37
                },
                Seen {
                    pose: false,
                    t_ns: 13,
                    value: 0.2
                }
            ]
        );
        std::fs::write(&p, "pose 12\n").unwrap();
        let e = read_log(&p).unwrap_err().to_string();
        assert!(e.contains("bad line \"pose 12\""), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
