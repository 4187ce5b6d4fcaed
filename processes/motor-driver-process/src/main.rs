//! `motor-driver`: the planner's commands to real wheels, through a motor board on a serial
//! port, behind a safety layer of its own.
//!
//! Why a process of its own: it is the one place where software turns wheels, so it owns the
//! motor board's port and nothing else runs in it; it decides what the wheels do from its own
//! inputs (the safety layer of the `motor-driver` library: watchdog, holds, degraded estimates,
//! limits, the latched emergency stop), so a planner that hangs, dies or misbehaves cannot keep
//! the robot moving. It speaks the ROSArduinoBridge firmware's protocol
//! (`sensor_protocols::rosarduino`, which cites the firmware's source): `m <left> <right>` in
//! encoder ticks per PID frame, `e` for the counters.
//!
//! On each fresh planner command, and each PID frame (33 ms), it asks the safety layer what to
//! drive; it sends `m` on every fresh command (the command reaches the wheels at once, even as
//! the same ticks), when the ticks per frame change, and at least once a second otherwise (the firmware stops on its own 2 s
//! after the last `m`: the keep-alive keeps a standing command alive, the watchdog here is what
//! stops the robot). A stop (watchdog, hold, degraded estimate, emergency stop) is sent the
//! moment it is decided. With `[encoder] source = "base"` (the encoders are on this board, and
//! a port has one owner) it also reads the counters (`e`, twice: two replies that agree, so
//! that a torn read is never integrated; see `read_counters`) and publishes the mean twist
//! since the previous reading as `odom/wheel`, stamped with the reply's arrival
//! (CLOCK_MONOTONIC).
//! It reads them the moment a new tag sweep is published on `uwb/range` (the first range of a
//! new epoch wakes it), so that the estimator, which estimates an epoch once the odometry has
//! reached the sweep's time, has it one `e` exchange after the tag's line rather than up to a
//! period later; and 1.2 Ts after the previous reading without a sweep (the tag silent, or a simulated uwb source),
//! so that the odometry never stops. Measured on `launch/robot-hil.toml` (the figures are in
//! tests/README.md): reading every Ts out of step with the tag put most of a period
//! between a line and the estimate.
//!
//! **A board that resets** (an Arduino does when its port is opened, on DTR): the link
//! ([`board::Board`]) takes a board that has not answered since the open, or since a command
//! went unanswered, for silent, probes it with `e` every 100 ms, and the driver sends it no
//! wheel command until it has answered; each time the board may have reset, what was sent is
//! forgotten (the next command is sent anew) and the odometry restarts from its counters.
//!
//! **Emergency stop**: a [`control_command::ESTOP`] on the control topic (`uwbnav estop`) stops
//! the wheels at once (`m 0 0`, before anything else is read) and latches; the driver
//! acknowledges with a progress watermark on the control topic once the board has answered.
//! Only [`control_command::ESTOP_RELEASE`] unlatches it, and then only a command published
//! after the release moves the robot. A driver restarted during a stop starts latched
//! (`--estop-latched`, from the launcher).
//!
//! **Every exit stops the wheels**: SIGTERM, SIGINT, the launcher's death (SIGTERM through
//! PR_SET_PDEATHSIG), an error, a panic: the port's guard sends `m 0 0` as the process ends.
//! Only SIGKILL or a power cut skips it; then the firmware's own auto-stop ends the motion
//! 2 s after the last `m`.
//!
//! Health streams: `planner/command` (`received`, `rejected` non-finite commands,
//! `missed_deadlines` watchdog trips), `base` (see [`board::Board::stream`]), and
//! `estimate/pose` (`received`). `cycles` counts the `m` commands the board acknowledged.

use std::time::Duration;

use anyhow::{Context, Result, anyhow, bail};
use motor_driver::{Drive, Safety, SafetyParams};
use sensor_protocols::encoder::WheelGeometry;
use sensor_protocols::rosarduino::{self, Base, Command, Reply};
use uwbnav_node::serial::SerialDevice;
use uwbnav_node::{
    EstopLatched, FirstError, HealthReporter, NodeArgs, Watermarks, mono_ns, run_result_text,
};
use uwbnav_types::EncoderSource;
use uwbnav_types::samples::*;

mod board;

use board::{Board, Failed};

pub(crate) const ROLE: &str = "motor-driver";
/// `PlannerCommand::status` of a probing command (`apf_planner::PlanStatus::Probing`).
const PROBING: u8 = 1;
/// Resend a standing `m` this often (the firmware stops 2 s after the last one).
const KEEPALIVE_NS: u64 = 1_000_000_000;

/// The board and what was last sent to it; dropping it stops the wheels.
struct Wheels {
    board: Board,
    /// The last `m` the board acknowledged (none: unknown, resend).
    sent: Option<Command>,
    /// The board's epoch `sent` belongs to ([`Board::epoch`]).
    epoch: u64,
    sent_at_ns: u64,
    /// `m` commands the board acknowledged (`OK`): one written that the board did not answer
    /// (it is resetting, gone, or garbled the reply) is not sent, and is written again.
    commands_sent: u64,
}

impl Wheels {
    /// Send `cmd` if it differs from what the board has, or the keep-alive is due (or
    /// `force`). False when the board did not acknowledge it, or is silent (it has not
    /// answered since its port was opened or a command went unanswered: it may be resetting,
    /// and nothing is sent to it but a probe until it answers).
    fn send(&mut self, cmd: Command, now_ns: u64, force: bool) -> bool {
        if !self.board.answering() {
            self.sent = None;
            return false;
        }
        if self.board.epoch() != self.epoch {
            // the board may have reset: what it holds is unknown
            self.epoch = self.board.epoch();
            self.sent = None;
        }
        let due = now_ns.saturating_sub(self.sent_at_ns) >= KEEPALIVE_NS;
        if !force && !due && self.sent == Some(cmd) {
            return true;
        }
        match self.board.transact(&cmd) {
            Ok(Reply::Ok) => {
                // sent once the board has answered it, not when written
                self.commands_sent += 1;
                self.sent = Some(cmd);
                self.sent_at_ns = now_ns;
                true
            }
            Ok(other) => {
                tracing::warn!("{ROLE}: {:?} answered {other:?}", cmd.encode());
                self.sent = None;
                false
            }
            Err(e) => {
                if !matches!(e, Failed::NotOpen) {
                    tracing::debug!("{ROLE}: {:?}: {e:?}", cmd.encode());
                }
                self.sent = None;
                false
            }
        }
    }
}

impl Drop for Wheels {
    fn drop(&mut self) {
        // every exit path: wheels to zero (twice if the first is not acknowledged)
        for _ in 0..2 {
            if !self.board.is_open() || matches!(self.board.transact(&Command::STOP), Ok(Reply::Ok))
            {
                break;
            }
        }
        let (losses, reopens) = self.board.losses_and_reopens();
        tracing::info!(
            "{ROLE}: {}: {} motor commands, lost {losses} times, reopened {reopens} times; \
             wheels stopped",
            self.board.path(),
            self.commands_sent
        );
    }
}

/// The counters (left, right) and when their reply arrived, read until a reply agrees with
/// an earlier one of the same exchange, within what the wheels can turn between them at
/// `max_ticks_per_ns` (plus two ticks): a torn read, one byte of a counter from an earlier read (the board's
/// encoder interrupt updated the `long` while its four bytes were copied), is rejected and
/// counted in the `base` stream's `rejected`, never integrated. At most three reads; `None`
/// when no two agree or the board does not answer.
fn read_counters(board: &mut Board, max_ticks_per_ns: f64) -> Option<(i32, i32, u64)> {
    if !board.answering() {
        return None;
    }
    let mut earlier: [Option<(i32, i32, u64)>; 2] = [None; 2];
    for k in 0..3 {
        let (left, right) = match board.transact(&Command::ReadEncoders) {
            Ok(Reply::Encoders { left, right }) => (left, right),
            Ok(other) => {
                tracing::debug!("{ROLE}: `e` answered {other:?}");
                return None;
            }
            Err(e) => {
                tracing::debug!("{ROLE}: `e`: {e:?}");
                return None;
            }
        };
        let at = mono_ns();
        let agrees = |&(l, r, t): &(i32, i32, u64)| {
            let bound = (max_ticks_per_ns * at.saturating_sub(t) as f64).ceil() + 2.0;
            let apart = |a: i32, b: i32| f64::from(a.wrapping_sub(b)).abs();
            apart(left, l) <= bound && apart(right, r) <= bound
        };
        if earlier.iter().flatten().any(agrees) {
            return Some((left, right, at));
        }
        if k > 0 {
            // this reply or an earlier one is torn
            board.stream.rejected += 1;
            tracing::debug!("{ROLE}: encoder reads disagree ({left} {right}): read again");
        }
        if k < 2 {
            earlier[k] = Some((left, right, at));
        }
    }
    None
}

fn run(node: NodeArgs, EstopLatched { estop_latched }: EstopLatched) -> Result<()> {
    let (lf, ipc) = uwbnav_node::start(ROLE, &node)?;
    if node.time_scale != 1.0 {
        bail!(
            "[robot.base] is a real motor board: it runs in real time, not at --time-scale {}",
            node.time_scale
        );
    }
    let base_cfg =
        lf.robot.base.clone().ok_or_else(|| {
            anyhow!("the launch file has no [robot.base]: no motor board to drive")
        })?;
    let geometry = WheelGeometry::of_launch_file(&lf, rosarduino::COUNTER_BITS)?;
    let base = Base::new(geometry);
    let max_speed = lf.motor.max_wheel_speed;
    let mut safety = Safety::new(SafetyParams::of_launch_file(&lf, geometry.wheel_base))?;
    if estop_latched {
        safety.estop(true, mono_ns());
        tracing::warn!("{ROLE}: starting with the emergency stop engaged");
    }
    let odometry = lf.encoder.source == EncoderSource::Base;
    let reopen = Duration::from_secs_f64(base_cfg.reopen_interval);
    let dev = SerialDevice::open(&base_cfg.device, base_cfg.baud, reopen)
        .with_context(|| format!("{ROLE}: robot.base.device = {:?}", base_cfg.device))?;
    let boot = Duration::from_secs_f64(base_cfg.boot_timeout);
    let mut wheels = Wheels {
        board: Board::new(dev, Duration::from_secs_f64(base_cfg.reply_timeout), boot),
        sent: None,
        epoch: 0,
        sent_at_ns: 0,
        commands_sent: 0,
    };
    // stopped from the first byte on, whatever the board was doing
    wheels.send(Command::STOP, mono_ns(), true);

    let (cmd_listener, mut commands) = ipc.subscriber::<PlannerCommand>(TOPIC_PLANNER_COMMAND)?;
    let (ctl_listener, mut control) = ipc.subscriber::<Control>(TOPIC_CONTROL)?;
    let mut estimates = ipc.poller::<PoseEstimate>(TOPIC_POSE_ESTIMATE)?;
    // the tag's sweeps, to read the counters right after each (with the encoders here)
    let (uwb_listener, mut sweeps) = if odometry {
        let (l, s) = ipc.subscriber::<UwbRange>(TOPIC_UWB_RANGE)?;
        (Some(l), Some(s))
    } else {
        (None, None)
    };
    let mut odom_out = if odometry {
        Some(ipc.publisher::<WheelOdometry>(TOPIC_WHEEL_ODOMETRY)?)
    } else {
        None
    };
    let mut progress = Watermarks::new(&ipc, ROLE)?;
    let mut health = HealthReporter::new(&ipc, ROLE)?;
    let streams = |c: &Input, e: &Input, w: &Wheels, trips: u64| {
        let mut c = *c;
        c.missed_deadlines = trips;
        [c, w.board.stream, *e]
    };
    type Input = StreamHealth;
    // ready: the ports are there. A board that resets when its port is opened (an Arduino)
    // is silent while it boots, and stopped; the loop probes it (the link says when it
    // answers, or that it did not within boot_timeout)
    health.publish(
        health_state::READY,
        0,
        &streams(&commands.health, &estimates.health, &wheels, 0),
    )?;

    let waitset = uwbnav_node::waitset()?;
    let _guards = [
        uwbnav_node::attach(&waitset, &ctl_listener)?,
        uwbnav_node::attach(&waitset, &cmd_listener)?,
    ];
    let _sweep_guard = match &uwb_listener {
        Some(listener) => Some(uwbnav_node::attach(&waitset, listener)?),
        None => None,
    };
    let frame = Duration::from_millis(u64::from(rosarduino::PID_INTERVAL_MS));
    let _tick = uwbnav_node::attach_interval(&waitset, frame)?;
    let ts_ns = (lf.rates.ts * 1e9) as u64;
    // without a sweep, a reading this long after the previous one (within the estimator's
    // odometry deadline, 1.5 Ts by default; beyond the tag's period and its jitter)
    let fallback_ns = ts_ns + ts_ns / 5;
    let mut last_epoch: Option<u64> = None;
    let mut probing = false;
    let mut odometer = base.odometer();
    let mut odometer_epoch = wheels.board.epoch();
    // two reads agree within what the wheels can turn between them at the robot's top speed
    // (not at the speed sent: wheels behind a PID lag it, and coast down after a stop). A
    // torn high byte is always caught; a torn low byte (up to 255 ticks) when the two reads
    // are closer in time than the wheels take to turn it (26 ms at 1.5 m/s here)
    let max_ticks_per_ns = geometry.max_wheel_speed / geometry.metres_per_tick() * 1e-9;
    let mut started = false;
    let mut next_odometry_ns = 0u64;
    let mut next_health_ns = mono_ns() + 1_000_000_000;
    let mut stamp = 0i64;
    let mut last_drive = Drive::NoCommand;
    let mut err = FirstError::default();
    let result = uwbnav_node::wait_loop(&waitset, |_id| {
        let r = (|| -> Result<()> {
            // the emergency stop first: nothing else is read before the wheels are stopped
            let mut acked = None;
            let mut changes: Vec<bool> = Vec::new();
            control.drain(&ctl_listener, |c| match c.command {
                control_command::START => started = true,
                control_command::ESTOP | control_command::ESTOP_RELEASE => {
                    changes.push(c.command == control_command::ESTOP);
                    acked = Some(c.header.seq);
                }
                _ => {}
            })?;
            for engage in changes {
                let was = safety.estopped();
                safety.estop(engage, mono_ns());
                if engage {
                    // at once, and again until the board acknowledges (within the frame)
                    let now = mono_ns();
                    if !wheels.send(Command::STOP, now, true) {
                        wheels.send(Command::STOP, mono_ns(), true);
                    }
                    if !was {
                        tracing::warn!(
                            "{ROLE}: EMERGENCY STOP: wheels stopped; motion refused until \
                             `uwbnav estop --release`"
                        );
                    }
                } else if was {
                    tracing::warn!(
                        "{ROLE}: emergency stop released: the next planner command moves the robot"
                    );
                }
            }
            let (mut refused, mut fresh) = (0, false);
            commands.drain(&cmd_listener, |c| {
                fresh = true;
                // probing is driven as moving (the library's documentation says why): said
                let now_probing = c.status == PROBING;
                if now_probing != probing {
                    probing = now_probing;
                    if probing {
                        tracing::info!(
                            "{ROLE}: the planner probes (its heading is unknown: straight ahead \
                             to observe it); driven as any command, within the limits"
                        );
                    } else {
                        tracing::info!("{ROLE}: the planner stopped probing");
                    }
                }
                let hold = c.hold_reason != hold_reason::NONE;
                if let Err(e) = safety.command(c.v, c.omega, hold, c.header.publish_mono_ns) {
                    tracing::warn!("{ROLE}: {e}");
                    refused += 1;
                }
            })?;
            for _ in 0..refused {
                commands.reject();
            }
            let mut new_sweep = false;
            if let (Some(listener), Some(input)) = (&uwb_listener, sweeps.as_mut()) {
                input.drain(listener, |r| {
                    if last_epoch.is_none_or(|e| r.epoch > e) {
                        last_epoch = Some(r.epoch);
                        new_sweep = true;
                    }
                })?;
            }
            estimates.poll(|e| {
                let degraded = e.flags & pose_flags::DEGRADED != 0;
                safety.estimate(degraded);
            })?;
            let now = mono_ns();
            if !wheels.board.reconnect(Duration::ZERO) {
                // the board is gone: nothing to drive; its own auto-stop stops it within 2 s
                odometer.reset();
            }
            let (speeds, why) = safety.drive(now);
            if why != last_drive {
                if matches!(why, Drive::Watchdog) {
                    tracing::warn!(
                        "{ROLE}: no planner command for {:.0} ms: wheels stopped",
                        lf.command_timeout() * 1e3
                    );
                }
                last_drive = why;
            }
            let cmd = base.set_speeds(speeds, max_speed);
            let stopping = cmd == Command::STOP && wheels.sent != Some(Command::STOP);
            // a fresh planner command goes to the board at once, even as the same ticks: what
            // the tag measured reaches the wheels one `m` after the planner decided
            wheels.send(cmd, now, stopping || fresh);
            if let Some(seq) = acked {
                // the estop's acknowledgement: the board has been told (and answered)
                progress.publish(TOPIC_CONTROL, seq, 0, stamp)?;
            }
            if let Some(out) = odom_out.as_mut()
                && started
                && (new_sweep || now >= next_odometry_ns)
            {
                next_odometry_ns = now + fallback_ns;
                let counters = read_counters(&mut wheels.board, max_ticks_per_ns);
                if wheels.board.epoch() != odometer_epoch {
                    // the board may have reset (its counters restarted): from these on
                    odometer_epoch = wheels.board.epoch();
                    odometer.reset();
                }
                if let Some((left, right, arrival)) = counters {
                    let sample = rosarduino::encoder_sample(left, right, (arrival / 1_000) as u32);
                    match odometer.update(sample) {
                        Ok(Some(r)) => {
                            stamp = arrival as i64;
                            out.publish(stamp, arrival, 0, |header| WheelOdometry {
                                header,
                                v: r.v,
                                omega: r.omega,
                                dt: r.dt,
                            })?;
                        }
                        Ok(None) => {}
                        Err(e) => {
                            wheels.board.stream.rejected += 1;
                            tracing::debug!("{ROLE}: encoder reading rejected: {e}");
                        }
                    }
                }
            }
            if now >= next_health_ns {
                next_health_ns = now + 1_000_000_000;
                health.cycles = wheels.commands_sent;
                health.publish(
                    health_state::RUNNING,
                    stamp,
                    &streams(
                        &commands.health,
                        &estimates.health,
                        &wheels,
                        safety.watchdog_trips,
                    ),
                )?;
            }
            Ok(())
        })();
        err.check(r)
    })?;
    tracing::info!("{ROLE}: {}", run_result_text(&result));
    health.cycles = wheels.commands_sent;
    let last = streams(
        &commands.health,
        &estimates.health,
        &wheels,
        safety.watchdog_trips,
    );
    // wheels to zero before the last health sample
    drop(wheels);
    health.finish(stamp, &last);
    err.into_result()
}

fn main() -> std::process::ExitCode {
    uwbnav_node::run_process(
        ROLE,
        "The motor driver (a ROSArduinoBridge board on a serial port, per launch file)",
        run,
    )
}
