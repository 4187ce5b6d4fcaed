//! Source `serial`: an encoder board on a serial port printing uwbnav's `ENC` lines
//! (`ENC,<device_time_us>,<left_ticks>,<right_ticks>[*<checksum>]`, see
//! `sensor_protocols::encoder`).
//!
//! Each line is parsed and turned, with the previous one, into the wheels' mean forward
//! speed and turn rate over the interval between them (tick and clock differences taken
//! modulo their counter widths; the wheel geometry is the launch file's `robot.wheel_radius`,
//! `robot.wheel_base`, `robot.ticks_per_rev`, the counters' width `encoder.counter_bits`).
//! Every Ts of CLOCK_MONOTONIC (pipeline time on a robot) from the start signal
//! (`sensor_protocols::timing::Cadence`; far behind, the periods start again from now) the
//! intervals that arrived since the last publication become one [`WheelOdometry`]: their
//! interval-weighted mean `v`, `ω` and the sum of their intervals `dt`, stamped with the
//! arrival of the newest line. A period without any line publishes nothing: the estimator's
//! odometry deadline handles it.
//!
//! Health stream `encoder`: `received` good lines, `rejected` malformed, checksum-failed,
//! partial, duplicate, backwards or spiking ones, `missed_deadlines` each Ts ×
//! `pipeline.deadline_tolerance` of silence after the first line
//! (`sensor_protocols::timing::SilenceWatch`). A lost device is logged and
//! reopened by its path every `encoder.reopen_interval`; the first line after a reopen starts
//! a new interval (the gap cannot be bridged). No read waits longer than 10 ms. As for every
//! real source, nothing is published before the launcher's start signal.

use std::time::{Duration, Instant};

use anyhow::Result;
use sensor_protocols::encoder::{Odometer, RateWindow, WheelGeometry, parse_enc};
use sensor_protocols::framer::LineFramer;
use sensor_protocols::timing::{Cadence, SilenceWatch};
use uwbnav_node::serial::{DeviceKeys, ReadEvent};
use uwbnav_node::{HealthReporter, Ipc, mono_ns};
use uwbnav_types::LaunchFile;
use uwbnav_types::samples::*;

use crate::ROLE;

/// Longest wait of one read.
const POLL: Duration = Duration::from_millis(10);

/// Run the `serial` source until a stop request.
pub fn run(lf: &LaunchFile, ipc: &Ipc, time_scale: f64) -> Result<()> {
    let mut odometer = Odometer::new(WheelGeometry::of_launch_file(lf, lf.encoder.counter_bits)?);
    let mut dev = DeviceKeys {
        section: "encoder",
        source: "serial",
        device: lf.encoder.device.as_deref(),
        baud: lf.encoder.baud,
        reopen_interval: lf.encoder.reopen_interval,
    }
    .open(ROLE, time_scale)?;
    let (ctl_listener, mut control) = ipc.subscriber::<Control>(TOPIC_CONTROL)?;
    let mut out = ipc.publisher::<WheelOdometry>(TOPIC_WHEEL_ODOMETRY)?;
    let mut health = HealthReporter::new(ipc, ROLE)?;
    let mut stream = StreamHealth {
        name: fixed_name("encoder"),
        ..StreamHealth::default()
    };
    let mut parse_errors = 0u64;
    let mut framer = LineFramer::new();
    let streams = |s: &StreamHealth, parse_errors: u64, f: &LineFramer| {
        let fs = f.stats();
        let mut s = *s;
        s.rejected = parse_errors + fs.overlong + fs.not_utf8 + fs.partial;
        [s]
    };
    health.publish(health_state::READY, 0, &streams(&stream, 0, &framer))?;
    let ts = Duration::from_secs_f64(lf.rates.ts);
    let deadline = Duration::from_secs_f64(lf.rates.ts * lf.pipeline.deadline_tolerance);
    let poll = POLL.min(ts / 4);
    let mut window = RateWindow::default();
    let mut newest_ns = 0i64;
    let mut started = false;
    let mut cadence = Cadence::new(ts.as_nanos() as u64, mono_ns());
    let mut silence = SilenceWatch::new(deadline.as_nanos() as u64, mono_ns());
    let mut last_health = Instant::now();
    let mut buf = [0u8; 512];
    let result = (|| -> Result<()> {
        while uwbnav_node::sleep(ipc, Duration::ZERO) {
            control.drain(&ctl_listener, |s| {
                if s.command == control_command::START && !started {
                    started = true;
                    framer.resync();
                    odometer.reset();
                    let now = mono_ns();
                    silence.restart(now);
                    cadence.restart(now);
                }
            })?;
            match dev.read(&mut buf, poll) {
                ReadEvent::Data(n) if started => {
                    let arrival = mono_ns() as i64;
                    framer.push(&buf[..n], |line| {
                        if line.trim().is_empty() {
                            return;
                        }
                        let sample = match parse_enc(line) {
                            Ok(s) => s,
                            Err(e) => {
                                parse_errors += 1;
                                tracing::debug!("{ROLE}: line rejected ({e}): {line:?}");
                                return;
                            }
                        };
                        match odometer.update(sample) {
                            Ok(rates) => {
                                stream.received += 1;
                                silence.heard(mono_ns());
                                if let Some(r) = rates {
                                    window.add(r);
                                    newest_ns = arrival;
                                }
                            }
                            Err(e) => {
                                parse_errors += 1;
                                tracing::debug!("{ROLE}: sample rejected ({e}): {line:?}");
                            }
                        }
                    });
                }
                ReadEvent::Data(_) | ReadEvent::Idle => {}
                ReadEvent::Lost(why) => {
                    dev.log_lost(ROLE, &why);
                    odometer.reset();
                }
                ReadEvent::Reopened => {
                    dev.log_reopened(ROLE);
                    framer.resync();
                    odometer.reset();
                }
            }
            let now = mono_ns();
            // a period without a line publishes nothing
            if started
                && cadence.due(now)
                && let Some(r) = window.take()
            {
                let (v, omega, dt) = (r.v, r.omega, r.dt);
                out.publish(newest_ns, newest_ns as u64, 0, |header| WheelOdometry {
                    header,
                    v,
                    omega,
                    dt,
                })?;
                health.cycles += 1;
            }
            if started && silence.missed(now) {
                stream.missed_deadlines += 1;
            }
            if last_health.elapsed() >= Duration::from_secs(1) {
                last_health = Instant::now();
                health.publish(
                    health_state::RUNNING,
                    newest_ns,
                    &streams(&stream, parse_errors, &framer),
                )?;
            }
        }
        Ok(())
    })();
    dev.log_account(ROLE);
    health.finish(newest_ns, &streams(&stream, parse_errors, &framer));
    result
}
