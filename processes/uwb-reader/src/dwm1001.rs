//! Source `dwm1001`: a DWM1001 tag on a serial port, in UART shell mode, `lec` stream.
//!
//! After every (re)open it wakes the shell (`\r\r`) and, one second later, starts the CSV
//! stream (`lec\r`), unless `uwb.start_shell = false`. Every `DIST` line is one sweep: each
//! range of a listed anchor becomes one [`UwbRange`], all of them stamped with the line's
//! arrival (pipeline time is CLOCK_MONOTONIC on a robot), with the line's epoch (counted from
//! 0, continued across reopens: `sensor_protocols::dwm1001::SweepEpochs`) and their slot in the
//! line, so the estimator updates as soon as the line is in. Ranges of anchors the launch file does not list are counted and dropped, or,
//! with `uwb.unknown_anchors = "device"`, taken at the coordinates the device reports; listed
//! anchors are always at the launch file's coordinates.
//!
//! Health streams: `dwm1001` (lines: `received` good ones, `rejected` malformed, partial,
//! overlong or binary ones, `missed_deadlines` each `uwb.update_period` ×
//! `pipeline.deadline_tolerance` of silence after the first line,
//! `sensor_protocols::timing::SilenceWatch`) and `dwm1001/ranges`
//! (`received` ranges published, `rejected` ranges of unlisted anchors or repeated in a line).
//! A lost device (unplugged: a read fails or hits end of file) is logged and reopened by its
//! path every `uwb.reopen_interval`; the pipeline meanwhile sees a silent stream. No read waits
//! longer than 20 ms, so the process always answers its deadlines and a stop request.
//!
//! Nothing is published before the launcher's start signal (every process connected): the
//! bytes that arrive before it are read and dropped, so the first range published is fresh and
//! a recording of the run replays with the same estimates.

use std::time::{Duration, Instant};

use anyhow::Result;
use sensor_protocols::dwm1001::{KnownAnchor, SweepEpochs, is_shell_chatter, parse_lec, sweep_of};
use sensor_protocols::framer::LineFramer;
use sensor_protocols::timing::SilenceWatch;
use uwbnav_node::serial::{DeviceKeys, ReadEvent, SerialDevice};
use uwbnav_node::{HealthReporter, Ipc, mono_ns};
use uwbnav_types::samples::*;
use uwbnav_types::{LaunchFile, UnknownAnchors};

use crate::ROLE;

/// Longest wait of one read.
const POLL: Duration = Duration::from_millis(20);
/// From waking the shell to starting the stream.
const SHELL_WAKE: Duration = Duration::from_secs(1);

/// What the reader has counted.
struct Counters {
    lines: StreamHealth,
    ranges: StreamHealth,
    parse_errors: u64,
}

impl Counters {
    fn streams(&self, framer: &LineFramer) -> [StreamHealth; 2] {
        let f = framer.stats();
        let mut lines = self.lines;
        lines.rejected = self.parse_errors + f.overlong + f.not_utf8 + f.partial;
        [lines, self.ranges]
    }
}

/// Everything one line needs to become ranges.
struct Publisher {
    out: uwbnav_node::Output<UwbRange>,
    known: Vec<KnownAnchor>,
    adopt_unknown: bool,
    variance: f64,
    epochs: SweepEpochs,
}

impl Publisher {
    /// Handle one complete line that arrived at `arrival_ns` (pipeline time).
    fn line(&mut self, line: &str, arrival_ns: i64, c: &mut Counters) -> Result<bool> {
        if is_shell_chatter(line) {
            return Ok(false);
        }
        let parsed = match parse_lec(line) {
            Ok(l) => l,
            Err(e) => {
                c.parse_errors += 1;
                tracing::debug!("{ROLE}: line rejected ({e}): {line:?}");
                return Ok(false);
            }
        };
        c.lines.received += 1;
        let sweep = sweep_of(&parsed, &self.known, self.adopt_unknown);
        c.ranges.rejected += (sweep.unknown + sweep.duplicate) as u64;
        let Some(epoch) = self.epochs.number(&sweep) else {
            return Ok(true);
        };
        let n = sweep.ranges().len();
        let origin = arrival_ns as u64;
        for (slot, r) in sweep.ranges().iter().enumerate() {
            let variance = self.variance;
            self.out.publish(arrival_ns, origin, 0, |header| UwbRange {
                header,
                anchor_id: r.anchor_id,
                quality: 0,
                anchor: r.position,
                range: r.distance,
                variance,
                epoch_ns: arrival_ns,
                epoch,
                slot: slot as u32,
                sweep_len: n as u32,
            })?;
            c.ranges.received += 1;
        }
        Ok(true)
    }
}

/// Run the `dwm1001` source until a stop request.
pub fn run(lf: &LaunchFile, ipc: &Ipc, time_scale: f64) -> Result<()> {
    let mut dev = DeviceKeys {
        section: "uwb",
        source: "dwm1001",
        device: lf.uwb.device.as_deref(),
        baud: lf.uwb.baud,
        reopen_interval: lf.uwb.reopen_interval,
    }
    .open(ROLE, time_scale)?;
    let (ctl_listener, mut control) = ipc.subscriber::<Control>(TOPIC_CONTROL)?;
    let mut publisher = Publisher {
        out: ipc.publisher::<UwbRange>(TOPIC_UWB_RANGE)?,
        known: lf
            .anchors
            .iter()
            .map(|a| KnownAnchor {
                id: a.id,
                position: a.position(),
            })
            .collect(),
        adopt_unknown: lf.uwb.unknown_anchors == UnknownAnchors::Device,
        variance: lf.noise.range_std * lf.noise.range_std,
        epochs: SweepEpochs::default(),
    };
    let mut health = HealthReporter::new(ipc, ROLE)?;
    let mut c = Counters {
        lines: StreamHealth {
            name: fixed_name("dwm1001"),
            ..StreamHealth::default()
        },
        ranges: StreamHealth {
            name: fixed_name("dwm1001/ranges"),
            ..StreamHealth::default()
        },
        parse_errors: 0,
    };
    let mut framer = LineFramer::new();
    health.publish(health_state::READY, 0, &c.streams(&framer))?;
    let deadline = Duration::from_secs_f64(lf.uwb_update_period() * lf.pipeline.deadline_tolerance);
    let poll = POLL.min(deadline / 2);
    let shell = lf.uwb.start_shell;
    // when to send `lec`: the shell was woken on open
    let mut lec_due = None;
    if shell {
        lec_due = wake_shell(&mut dev);
    }
    let mut started = false;
    let mut silence = SilenceWatch::new(deadline.as_nanos() as u64, mono_ns());
    let mut last_health = Instant::now();
    let mut stamp = 0i64;
    let mut buf = [0u8; 512];
    let result = (|| -> Result<()> {
        while uwbnav_node::sleep(ipc, Duration::ZERO) {
            control.drain(&ctl_listener, |s| {
                if s.command == control_command::START && !started {
                    started = true;
                    framer.resync();
                    silence.restart(mono_ns());
                }
            })?;
            match dev.read(&mut buf, poll) {
                ReadEvent::Data(n) if started => {
                    let arrival = mono_ns() as i64;
                    let mut first_err = None;
                    framer.push(&buf[..n], |line| {
                        if first_err.is_some() {
                            return;
                        }
                        match publisher.line(line, arrival, &mut c) {
                            Ok(true) => {
                                silence.heard(mono_ns());
                                stamp = arrival;
                            }
                            Ok(false) => {}
                            Err(e) => first_err = Some(e),
                        }
                    });
                    if let Some(e) = first_err {
                        return Err(e);
                    }
                }
                ReadEvent::Data(_) | ReadEvent::Idle => {}
                ReadEvent::Lost(why) => {
                    dev.log_lost(ROLE, &why);
                    lec_due = None;
                }
                ReadEvent::Reopened => {
                    dev.log_reopened(ROLE);
                    framer.resync();
                    if shell {
                        lec_due = wake_shell(&mut dev);
                    }
                }
            }
            if lec_due.is_some_and(|t| Instant::now() >= t) {
                lec_due = None;
                if let Some(ReadEvent::Lost(why)) = dev.write(b"lec\r") {
                    tracing::warn!("{ROLE}: {} lost ({why})", dev.path());
                }
            }
            if started && silence.missed(mono_ns()) {
                c.lines.missed_deadlines += 1;
            }
            if last_health.elapsed() >= Duration::from_secs(1) {
                last_health = Instant::now();
                health.cycles = c.lines.received;
                health.publish(health_state::RUNNING, stamp, &c.streams(&framer))?;
            }
        }
        Ok(())
    })();
    dev.log_account(ROLE);
    health.finish(stamp, &c.streams(&framer));
    result
}

/// Wake the UART shell: two carriage returns (they also stop a `lec` stream that was
/// running); returns when to start the stream.
fn wake_shell(dev: &mut SerialDevice) -> Option<Instant> {
    dev.discard_input();
    match dev.write(b"\r\r") {
        None => Some(Instant::now() + SHELL_WAKE),
        Some(_) => None,
    }
}
