//! `fake-robot`: the robot of a hardware-in-the-loop run, behind pseudo-terminals.
//!
//! `uwbnav launch` starts it first (after the recorder) when the launch file has `[hil]`. It
//! creates a pseudo-terminal for the motor board (`[robot.base] device`) and one for the UWB
//! tag (`[uwb] device`), links them at those paths (usually in the run's private directory,
//! `{run_dir}`), says it is ready, and then, in real time:
//!
//! - plays the ROSArduinoBridge board ([`sensor_protocols::firmware::Firmware`]): every byte
//!   the motor-driver writes is fed to the emulated firmware, its replies are written back, and
//!   each PID frame's wheel ticks move the robot ([`fake_robot::Physics`]);
//!   With `[hil] reset_on_open` the board resets whenever the host opens its port (the open
//!   of the pseudo-terminal's slave, seen through inotify), as an Arduino does on DTR: it
//!   answers nothing for `reset_s`, then starts anew with its counters at 0
//!   ([`Firmware::power_on_reset`]); the report counts the resets and any wheel command the
//!   board obeyed before it had answered anything since (`moved_before_answer`);
//! - plays the DWM1001 tag ([`fake_robot::TagShell`]): once the uwb-reader has started the
//!   `lec` stream, one line per `uwb.update_period` with the true distance to every anchor
//!   plus Gaussian noise of `noise.range_std` (its own random stream of the launch seed);
//! - publishes the truth (`sim/truth`, one sample per PID frame, CLOCK_MONOTONIC stamps), so
//!   that the launch summary scores the run like a simulated one;
//! - scores the run's safety ([`fake_robot::Score`]) from the wheels it turns, the planner's
//!   commands and the emergency stops it observes, times each tag line to the motor command
//!   that follows it ([`fake_robot::WireLatency`], on its one clock: the last byte written,
//!   the last byte read), and writes the score as JSON to `--report` when it stops (the
//!   launcher puts it in the summary as `hil`).
//!
//! Its only inputs from the pipeline are bytes on the two ports; the topics it reads are for
//! the score alone.
//!
//! **Restart** (`--resume`, from the launcher's supervision): the robot's hardware powered up
//! again. The robot is where the last truth had it, the truth goes on at once, the
//! pseudo-terminals are created anew at the same paths (the readers reopen them; the launcher
//! removed the dead process's links, which a SIGKILL leaves, as soon as it saw it die, and
//! removes them again at the end of the run), and the
//! board starts as after a reset (counters at `counter_start`, wheels stopped, the tag's
//! shell not streaming until the reader starts it again).

use std::fs::File;
use std::io::{Read, Write};
use std::os::fd::{AsFd, OwnedFd};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use clap::Parser;
use fake_robot::{HilReport, Physics, Score, SerialWire, TagShell, WireLatency};
use nix::fcntl::{FcntlArg, OFlag, fcntl};
use nix::poll::{PollFd, PollFlags, ppoll};
use nix::sys::inotify::{AddWatchFlags, InitFlags, Inotify};
use nix::sys::time::TimeSpec;
use rand::RngExt;
use rand_distr::StandardNormal;
use sensor_protocols::dwm1001::{LecAnchor, LecPosition, format_lec};
use sensor_protocols::encoder::WheelGeometry;
use sensor_protocols::firmware::{Firmware, Frame};
use sensor_protocols::rosarduino;
use unicycle::Pose;
use uwbnav_node::{HealthReporter, NodeArgs, mono_ns};
use uwbnav_types::samples::*;

const ROLE: &str = "fake-robot";
/// The tag's random stream (the simulated sensors use 1 and 2).
const RNG_STREAM: u64 = 11;
/// The slipping wheels' random stream.
const SLIP_RNG_STREAM: u64 = 12;
/// Mixed into the launch seed for the board's torn reads.
const TEAR_SEED: u64 = 0x7ea2_0000_0000_0013;

/// The robot of a hardware-in-the-loop run: a ROSArduinoBridge board and a DWM1001 tag on
/// pseudo-terminals, and the physics between them.
#[derive(Debug, Parser)]
#[command(name = "fake-robot", version, about)]
struct Cli {
    #[command(flatten)]
    node: NodeArgs,
    /// Write the run's HIL score here (JSON) when stopping.
    #[arg(long, value_name = "PATH")]
    report: Option<PathBuf>,
    /// A restart: the robot is where the last truth had it, `T_NS,X,Y,THETA` (the launcher
    /// passes it), and the run has started (the board powers up again; its counters start
    /// anew).
    #[arg(long, value_name = "T_NS,X,Y,THETA")]
    resume: Option<uwbnav_node::ResumeTruth>,
    /// With --resume: the distance the robot had travelled, m (the score goes on from it).
    #[arg(long, value_name = "M", default_value_t = 0.0, requires = "resume")]
    resume_travelled: f64,
}

/// A pseudo-terminal in raw mode whose slave is reachable at a path (a symlink).
struct Pty {
    master: File,
    /// Kept open, so that the master never sees a hang-up while the reader reopens.
    _slave: OwnedFd,
    link: PathBuf,
}

impl Pty {
    fn new(link: &Path) -> Result<Self> {
        if let Some(dir) = link.parent() {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
        }
        let (master, slave) = uwbnav_node::serial::pty_at(link)?;
        fcntl(&master, FcntlArg::F_SETFL(OFlag::O_NONBLOCK)).context("O_NONBLOCK")?;
        Ok(Self {
            master: File::from(master),
            _slave: slave,
            link: link.to_path_buf(),
        })
    }

    /// What the host wrote (nothing when there is nothing).
    fn read(&mut self, buf: &mut [u8]) -> usize {
        // non-blocking: nothing to read (or an error) is nothing
        self.master.read(buf).unwrap_or_default()
    }

    fn write(&mut self, bytes: &[u8]) {
        // a full pty buffer (nobody reads) drops the bytes, as a UART would
        let _ = self.master.write_all(bytes);
    }
}

impl Drop for Pty {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.link);
    }
}

fn run(cli: Cli) -> Result<()> {
    let (lf, ipc) = uwbnav_node::start(ROLE, &cli.node)?;
    let hil = lf
        .hil
        .ok_or_else(|| anyhow!("the launch file has no [hil]: no fake robot to play"))?;
    if cli.node.time_scale != 1.0 {
        bail!(
            "the fake robot runs in real time, not at --time-scale {}",
            cli.node.time_scale
        );
    }
    let base_cfg = lf
        .robot
        .base
        .clone()
        .ok_or_else(|| anyhow!("[hil] needs [robot.base]"))?;
    let tag_path = lf
        .uwb
        .device
        .clone()
        .ok_or_else(|| anyhow!("[hil] needs uwb.device"))?;
    let geometry = WheelGeometry::of_launch_file(&lf, rosarduino::COUNTER_BITS)?;

    let mut board_pty = Pty::new(Path::new(&base_cfg.device))?;
    let mut tag_pty = Pty::new(Path::new(&tag_path))?;
    // the host opening the board's port resets it (DTR), seen as the open of the slave
    let opens = if hil.reset_on_open {
        let watch =
            Inotify::init(InitFlags::IN_NONBLOCK | InitFlags::IN_CLOEXEC).context("inotify")?;
        watch
            .add_watch(Path::new(&base_cfg.device), AddWatchFlags::IN_OPEN)
            .with_context(|| format!("cannot watch {} for opens", base_cfg.device))?;
        Some(watch)
    } else {
        None
    };
    let reset_ms = (hil.reset_s * 1e3).round() as u32;
    let mut board_resets = 0u64;
    let mut moved_before_answer = 0u64;
    // the board has answered since its last reset (it has not reset yet)
    let mut answered = true;
    tracing::info!(
        "{ROLE}: motor board (ROSArduinoBridge) at {}, DWM1001 tag at {}",
        base_cfg.device,
        tag_path
    );
    let mut truth_out = ipc.publisher::<GroundTruth>(TOPIC_GROUND_TRUTH)?;
    let mut commands = ipc.poller::<PlannerCommand>(TOPIC_PLANNER_COMMAND)?;
    let mut control = ipc.poller::<Control>(TOPIC_CONTROL)?;
    let mut health = HealthReporter::new(&ipc, ROLE)?;
    // that the score has seen each stop and release (`uwbnav estop` waits for it)
    let mut acks = uwbnav_node::Watermarks::new(&ipc, ROLE)?;
    health.publish(health_state::READY, 0, &[])?;

    let t0 = mono_ns();
    let ms = |now: u64| ((now - t0) / 1_000_000) as u32;
    // within i32 (validated): the firmware's `long` counters
    let start = hil.counter_start as i32;
    // the wheels behind the PID: ideal, or first order up to the full-PWM speed
    let max_ticks = (lf.robot.max_wheel_speed / geometry.metres_per_tick() * rosarduino::PID_FRAME)
        .round()
        .clamp(1.0, f64::from(i32::MAX)) as i32;
    let mut fw = Firmware::new(0, (start, start))
        .with_motor_dynamics(hil.motor_time_constant, max_ticks)
        .with_torn_reads(hil.torn_reads, lf.seed ^ TEAR_SEED);
    let pose = cli.resume.map_or_else(
        || Pose::new(lf.start.x, lf.start.y, lf.start.theta),
        |r| Pose::new(r.x, r.y, r.theta),
    );
    let mut physics = Physics::new(pose, geometry.metres_per_tick(), geometry.wheel_base);
    if let Some(r) = cli.resume {
        if !(cli.resume_travelled.is_finite() && cli.resume_travelled >= 0.0) {
            bail!(
                "bad --resume-travelled {}: expected metres >= 0",
                cli.resume_travelled
            );
        }
        physics.travelled = cli.resume_travelled;
        tracing::warn!(
            "{ROLE}: restarted: the robot resumes at ({:.3}, {:.3}) at {:.3} s, {:.2} m travelled",
            r.x,
            r.y,
            r.t_ns as f64 * 1e-9,
            cli.resume_travelled
        );
    }
    let mut shell = TagShell::default();
    let mut score = Score::new(t0);
    let mut wire = WireLatency::new((lf.rates.ts * 1e9) as u64, base_cfg.baud);
    // the four directions of the two serial links: paced at their baud rates with
    // `baud_pacing`, and toward the host behind the adapters' latency timer
    let usb_ns = (hil.usb_latency_ms * 1e6) as u64;
    let paced = hil.baud_pacing;
    let mut board_rx = SerialWire::new(base_cfg.baud, paced, 0);
    let mut board_tx = SerialWire::new(base_cfg.baud, paced, usb_ns);
    let mut tag_rx = SerialWire::new(lf.uwb.baud, paced, 0);
    let mut tag_tx = SerialWire::new(lf.uwb.baud, paced, usb_ns);
    let mut arrived = Vec::with_capacity(512);
    let mut leaving = Vec::with_capacity(512);
    let mut rng = robot_sim::rng::run_rng(lf.seed, RNG_STREAM);
    let mut slip_rng = robot_sim::rng::run_rng(lf.seed, SLIP_RNG_STREAM);
    let slip = hil.slip;
    let range_std = lf.noise.range_std;
    let period_ns = (lf.uwb_update_period() * 1e9) as u64;
    let mut next_lec = t0 + period_ns;
    let mut lec_lines = 0u64;
    // a restarted robot is in a started run: the truth goes on at once
    let mut started = cli.resume.is_some();
    let mut next_health = t0 + 1_000_000_000;
    let mut buf = [0u8; 512];
    let mut replies = Vec::with_capacity(256);
    let frame_dt = rosarduino::PID_FRAME;
    let mut stamp = 0i64;
    let mut frames: Vec<Frame> = Vec::with_capacity(64);
    // the PID frames run: the robot moves, the truth is published
    let mut apply = |frames: &mut Vec<Frame>, physics: &mut Physics, started: bool| -> Result<()> {
        for f in frames.drain(..) {
            if slip > 0.0 {
                let noise = (
                    slip_rng.sample(StandardNormal),
                    slip_rng.sample(StandardNormal),
                );
                physics.frame_slipping(f.left_ticks, f.right_ticks, frame_dt, slip, noise);
            } else {
                physics.frame(f.left_ticks, f.right_ticks, frame_dt);
            }
            if started {
                let at = t0 + u64::from(f.at_ms) * 1_000_000;
                let p = physics.pose;
                let (v, omega, dt) = (physics.twist.v, physics.twist.omega, physics.dt);
                truth_out.publish(at as i64, at, 0, |header| GroundTruth {
                    header,
                    x: p.x,
                    y: p.y,
                    theta: p.theta,
                    v,
                    omega,
                    dt,
                })?;
            }
        }
        Ok(())
    };
    let result = (|| -> Result<()> {
        while uwbnav_node::sleep(&ipc, std::time::Duration::ZERO) {
            let now = mono_ns();
            // wait for the host's bytes, the next frame, the next lec line or the next byte
            // through a wire (at most 5 ms)
            let next_frame = t0 + u64::from(fw.next_frame_ms()) * 1_000_000;
            let until = [&board_rx, &board_tx, &tag_rx, &tag_tx]
                .iter()
                .filter_map(|w| w.next_due())
                .fold(next_frame.min(next_lec).min(now + 5_000_000), u64::min);
            let wait =
                TimeSpec::from_duration(std::time::Duration::from_nanos(until.saturating_sub(now)));
            let board_fd = board_pty.master.as_fd();
            let mut fds = [
                PollFd::new(board_fd, PollFlags::POLLIN),
                PollFd::new(tag_pty.master.as_fd(), PollFlags::POLLIN),
                // the port's opens (without them, the board's fd once more: never polled)
                PollFd::new(
                    opens.as_ref().map_or(board_fd, |w| w.as_fd()),
                    PollFlags::POLLIN,
                ),
            ];
            let n = if opens.is_some() { 3 } else { 2 };
            let _ = ppoll(&mut fds[..n], Some(wait), None);
            if let Some(w) = &opens
                // non-blocking: no event is an error (EAGAIN)
                && w.read_events().is_ok_and(|e| !e.is_empty())
            {
                // the port was opened: the board resets, and what was on the wire to it is
                // lost with the bootloader
                fw.power_on_reset(ms(mono_ns()), reset_ms, |f| frames.push(f));
                apply(&mut frames, &mut physics, started)?;
                // the board's UART stops mid-reply: what it had not yet sent is lost
                board_tx = SerialWire::new(base_cfg.baud, paced, usb_ns);
                board_resets += 1;
                answered = false;
                tracing::info!(
                    "{ROLE}: the motor board's port was opened: the board resets and answers \
                     nothing for {:.1} s",
                    hil.reset_s
                );
            }
            // what the pipeline did, for the score: before the board's bytes, so that the
            // command (or the stop) behind an `m` is known when the `m` is
            commands.poll(|c| score.command(c.header.publish_mono_ns))?;
            let mut seen_stop = None;
            control.poll(|c| match c.command {
                control_command::START => started = true,
                control_command::ESTOP => {
                    score.estop(c.header.publish_mono_ns, physics.travelled);
                    seen_stop = Some(c.header.seq);
                }
                control_command::ESTOP_RELEASE => {
                    score.release();
                    seen_stop = Some(c.header.seq);
                }
                _ => {}
            })?;
            if let Some(seq) = seen_stop {
                acks.publish(TOPIC_CONTROL, seq, 0, stamp)?;
            }
            let now = mono_ns();
            // the board: the host's bytes onto the wire, those that arrived to the firmware,
            // its replies onto the wire back, those that arrived to the host; frames due run
            // first
            loop {
                let n = board_pty.read(&mut buf);
                if n == 0 {
                    break;
                }
                board_rx.send(now, &buf[..n]);
            }
            arrived.clear();
            if let Some(at) = board_rx.deliver(now, &mut arrived) {
                replies.clear();
                let motor_before = fw.stats().motor_commands;
                let was_moving = fw.moving();
                fw.receive(&arrived, ms(now), &mut replies, |f| frames.push(f));
                let motor = fw.stats().motor_commands > motor_before;
                if !answered && !was_moving && fw.moving() {
                    moved_before_answer += 1;
                    tracing::warn!(
                        "{ROLE}: the board was told to move before it had answered anything \
                         since its reset"
                    );
                }
                answered |= !replies.is_empty();
                wire.board_bytes(at, arrived.len(), replies.len(), motor);
                board_tx.send(now, &replies);
                apply(&mut frames, &mut physics, started)?;
                score.wheels(now, fw.driven(), fw.turning(), physics.travelled);
            }
            leaving.clear();
            if board_tx.deliver(now, &mut leaving).is_some() {
                board_pty.write(&leaving);
            }
            fw.advance(ms(now), |f| frames.push(f));
            apply(&mut frames, &mut physics, started)?;
            score.wheels(now, fw.driven(), fw.turning(), physics.travelled);
            // the tag: its shell, then a lec line when one is due
            loop {
                let n = tag_pty.read(&mut buf);
                if n == 0 {
                    break;
                }
                tag_rx.send(now, &buf[..n]);
            }
            arrived.clear();
            if tag_rx.deliver(now, &mut arrived).is_some() {
                replies.clear();
                shell.receive(&arrived, &mut replies);
                tag_tx.send(now, &replies);
            }
            if now >= next_lec {
                next_lec = if now - next_lec > period_ns {
                    now + period_ns
                } else {
                    next_lec + period_ns
                };
                if shell.streaming {
                    let p = physics.pose;
                    let anchors: Vec<LecAnchor> = lf
                        .anchors
                        .iter()
                        .map(|a| {
                            let d = ((p.x - a.x).powi(2)
                                + (p.y - a.y).powi(2)
                                + (lf.robot.tag_height - a.z).powi(2))
                            .sqrt();
                            let n: f64 = rng.sample(StandardNormal);
                            LecAnchor {
                                id: a.id,
                                position: [a.x, a.y, a.z],
                                distance: (d + range_std * n).max(0.0),
                            }
                        })
                        .collect();
                    let pos = LecPosition {
                        position: [p.x, p.y, lf.robot.tag_height],
                        quality: 80,
                    };
                    // the line's last byte leaves the tag's UART (the host has it once its
                    // adapter hands it over)
                    let end = tag_tx.send(now, format_lec(&anchors, Some(pos)).as_bytes());
                    wire.line(end);
                    lec_lines += 1;
                }
            }
            leaving.clear();
            if tag_tx.deliver(now, &mut leaving).is_some() {
                tag_pty.write(&leaving);
            }
            if now >= next_health {
                next_health = now + 1_000_000_000;
                health.cycles = fw.stats().frames;
                stamp = now as i64;
                health.publish(health_state::RUNNING, stamp, &[])?;
            }
        }
        Ok(())
    })();
    let stats = fw.stats();
    let report = HilReport {
        motor_commands: stats.motor_commands,
        max_moving_without_command_ms: score.max_coast_ms(),
        estop_to_zero_ms: score.estop_to_zero_ms(),
        estop_to_standstill_ms: score.estop_to_standstill_ms(),
        moved_during_estop_m: score.moved_during_estop_m(),
        estops: score.estops,
        frames: stats.frames,
        encoder_reads: stats.encoder_reads,
        invalid_commands: stats.invalid,
        resyncs: stats.bare_crs,
        torn_reads: stats.torn_reads,
        auto_stops: stats.auto_stops,
        board_resets,
        moved_before_answer,
        lec_lines,
        travelled_m: physics.travelled,
        line_to_motor_ms: wire.line_to_motor(),
        serial_floor_ms: wire.serial_floor_ms(),
    };
    tracing::info!("{ROLE}: {report:?}");
    if let Some(path) = &cli.report {
        let json = serde_json::to_string_pretty(&report)?;
        uwbnav_node::domain::write_private(path, format!("{json}\n").as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    health.cycles = stats.frames;
    health.finish(stamp, &[]);
    result
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    uwbnav_node::exit_code(ROLE, run(cli))
}
