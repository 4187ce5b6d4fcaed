//! The fake robot of hardware-in-the-loop runs: its physics, its tag's shell and its score,
//! pure (the process shell, `processes/fake-robot-process`, owns the pseudo-terminals and the
//! clock).
//!
//! Why: a real robot's software must be proven before it drives a real robot. In a HIL run
//! (`launch/robot-hil.toml`) every command and every measurement crosses a serial protocol, as
//! on the robot: the motor-driver talks ROSArduinoBridge to a pseudo-terminal behind which
//! `sensor_protocols::firmware::Firmware` plays the motor board, and the uwb-reader reads
//! `lec` lines from a pseudo-terminal behind which [`TagShell`] plays a DWM1001 tag. What the
//! board's wheels do moves the robot ([`Physics`]): the unicycle is integrated exactly over
//! each PID frame from the ticks the wheels turned in it, so the truth and the encoder counts
//! the driver reads agree to the tick. The tag ranges the true position with the launch file's
//! noise. [`Score`] measures what a safety review asks of the run: how long the wheels turned
//! without a fresh command, how fast an emergency stop stopped them and how far the robot
//! moved while stopped; [`WireLatency`] how long a tag line took to reach the wheels, next to
//! what the serial links alone take.

use serde::Serialize;
use unicycle::{Pose, Twist};

/// The robot's true state, moved by the board's PID frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Physics {
    /// Pose at the last frame.
    pub pose: Pose,
    /// Twist applied during the last frame.
    pub twist: Twist,
    /// Length of the last frame, s.
    pub dt: f64,
    /// Path length travelled, m.
    pub travelled: f64,
    metres_per_tick: f64,
    wheel_base: f64,
}

impl Physics {
    /// At rest at `pose`, with the wheels' geometry.
    pub fn new(pose: Pose, metres_per_tick: f64, wheel_base: f64) -> Self {
        Self {
            pose,
            twist: Twist::ZERO,
            dt: 0.0,
            travelled: 0.0,
            metres_per_tick,
            wheel_base,
        }
    }

    /// One PID frame of `dt` seconds in which the wheels turned these ticks: the unicycle
    /// integrated exactly over it (constant wheel speeds within a frame).
    pub fn frame(&mut self, left_ticks: i32, right_ticks: i32, dt: f64) {
        self.frame_slipping(left_ticks, right_ticks, dt, 0.0, (0.0, 0.0));
    }

    /// The same, with wheels that slip (`[hil] slip`): each wheel's ground motion is its ticks'
    /// distance scaled by `1 - slip`, plus `slip` times that distance times `noise` (standard
    /// normal draws, one per wheel), so the encoders overstate the motion by `slip` on average
    /// and its turns by as much, frame by frame differently. `slip = 0` is [`Physics::frame`].
    pub fn frame_slipping(
        &mut self,
        left_ticks: i32,
        right_ticks: i32,
        dt: f64,
        slip: f64,
        noise: (f64, f64),
    ) {
        let ground = |ticks: i32, n: f64| {
            let d = f64::from(ticks) * self.metres_per_tick;
            d * (1.0 - slip) + slip * d.abs() * n
        };
        let dl = ground(left_ticks, noise.0);
        let dr = ground(right_ticks, noise.1);
        self.dt = dt;
        if dt <= 0.0 {
            self.twist = Twist::ZERO;
            return;
        }
        self.twist = Twist::new(0.5 * (dl + dr) / dt, (dr - dl) / (self.wheel_base * dt));
        let before = self.pose;
        self.pose = unicycle::step(self.pose, self.twist, dt);
        self.travelled += (self.pose.x - before.x).hypot(self.pose.y - before.y);
    }
}

/// The DWM1001 UART shell, as far as a reader uses it: CR-terminated input lines; an empty
/// line prompts (`dwm> `), `lec` starts (or stops) the CSV stream, anything else while
/// streaming stops it. Bytes before the first CR are a partial line and are dropped with it
/// when they grow past 64.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TagShell {
    line: Vec<u8>,
    /// The `lec` stream is on.
    pub streaming: bool,
}

/// The shell's prompt.
pub const PROMPT: &str = "dwm> ";

impl TagShell {
    /// Bytes from the host; appends the shell's answers to `out`.
    pub fn receive(&mut self, bytes: &[u8], out: &mut Vec<u8>) {
        for &b in bytes {
            match b {
                b'\r' | b'\n' => {
                    let cmd = String::from_utf8_lossy(&self.line).trim().to_string();
                    self.line.clear();
                    if b == b'\n' && cmd.is_empty() {
                        continue;
                    }
                    if self.streaming {
                        self.streaming = cmd == "lec" && !self.streaming;
                    } else if cmd == "lec" {
                        self.streaming = true;
                    }
                    if !self.streaming {
                        out.extend_from_slice(PROMPT.as_bytes());
                    }
                }
                _ if self.line.len() < 64 => self.line.push(b),
                _ => self.line.clear(),
            }
        }
    }
}

/// What a HIL run scored (`hil` in the launch summary).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HilReport {
    /// `m` commands the fake board received.
    pub motor_commands: u64,
    /// Longest time the board drove the wheels after the last fresh planner command, ms.
    pub max_moving_without_command_ms: f64,
    /// Longest time from an emergency stop's request to wheels the board no longer drives,
    /// ms (none without a stop).
    pub estop_to_zero_ms: Option<f64>,
    /// Longest time from an emergency stop's request to wheels that no longer turn (with
    /// motor dynamics they coast down after the board stopped driving them), ms.
    pub estop_to_standstill_ms: Option<f64>,
    /// Farthest the robot moved during one emergency stop, m.
    pub moved_during_estop_m: f64,
    /// Emergency stops engaged.
    pub estops: u64,
    /// PID frames the board ran.
    pub frames: u64,
    /// `e` readings the board answered.
    pub encoder_reads: u64,
    /// Commands the board answered `Invalid Command` for an unknown letter.
    pub invalid_commands: u64,
    /// Bare CRs the board received: the motor-driver's resync after opening the port (one
    /// per open), answered `Invalid Command` by the firmware but not an invalid command.
    pub resyncs: u64,
    /// `e` replies the board tore (`[hil] torn_reads`): the driver must reject them.
    pub torn_reads: u64,
    /// Times the board's own auto-stop fired (2 s without `m`).
    pub auto_stops: u64,
    /// Times the board reset because its port was opened (`[hil] reset_on_open`).
    pub board_resets: u64,
    /// Resets after which the board set its wheels moving on a command it received before it
    /// had answered anything: a driver that commands a board it has not heard from since it
    /// reset. 0 is the target.
    pub moved_before_answer: u64,
    /// `lec` lines the tag printed.
    pub lec_lines: u64,
    /// Path length the robot travelled, m.
    pub travelled_m: f64,
    /// From the last byte of a tag line to the last byte of the first `m` command after it
    /// within one period, ms ([`WireLatency`]; none when no line reached the wheels).
    pub line_to_motor_ms: Option<Millis>,
    /// The serial links' own floor of `line_to_motor_ms`: the bytes of the `m` command and of
    /// the `e` exchanges in between at the board's baud rate, the median over the samples, ms.
    pub serial_floor_ms: Option<f64>,
}

/// The safety score of a run, from the wheels' state and the pipeline's commands and stops.
///
/// Two states of the wheels count: *driven* (the board powers them: its PID is on, or a raw
/// PWM; what the software decides) and *turning* (they still move, driven or coasting down
/// behind their inertia, `[hil] motor_time_constant`; what physics adds). The coast without a
/// command and the time from an emergency stop to zero are the software's: until the board
/// stops driving the wheels. The time to a standstill and the distance moved during a stop
/// are the robot's: until the wheels stop turning.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Score {
    last_command_ns: Option<u64>,
    max_coast_ns: u64,
    /// The emergency stop to undriven wheels.
    to_zero: StopTimer,
    /// The emergency stop to wheels that no longer turn.
    to_standstill: StopTimer,
    /// The travelled distance when the current stop was engaged.
    estop_from_m: Option<f64>,
    max_moved_m: f64,
    /// Emergency stops engaged.
    pub estops: u64,
}

/// How long it takes a state to end after a request: the longest over the requests.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct StopTimer {
    /// Since when the state has been off (none while it is on).
    off_since_ns: Option<u64>,
    /// A request not yet seen answered: its time.
    pending_ns: Option<u64>,
    max_ns: Option<u64>,
}

impl StopTimer {
    fn off_since(now_ns: u64) -> Self {
        Self {
            off_since_ns: Some(now_ns),
            ..Self::default()
        }
    }

    fn took(&mut self, ns: u64) {
        self.max_ns = Some(self.max_ns.map_or(ns, |m| m.max(ns)));
    }

    fn observe(&mut self, now_ns: u64, on: bool) {
        if on {
            self.off_since_ns = None;
        } else if self.off_since_ns.is_none() {
            self.off_since_ns = Some(now_ns);
        }
        if let (Some(p), Some(z)) = (self.pending_ns, self.off_since_ns) {
            self.pending_ns = None;
            self.took(z.saturating_sub(p));
        }
    }

    fn request(&mut self, requested_ns: u64) {
        match self.off_since_ns {
            // already off: at once (off before the request, or after it)
            Some(z) => self.took(z.saturating_sub(requested_ns)),
            None => self.pending_ns = Some(requested_ns),
        }
    }

    fn ms(&self) -> Option<f64> {
        self.max_ns.map(|n| n as f64 * 1e-6)
    }
}

impl Score {
    /// A score before anything happened, the wheels at rest since `now_ns`.
    pub fn new(now_ns: u64) -> Self {
        Self {
            to_zero: StopTimer::off_since(now_ns),
            to_standstill: StopTimer::off_since(now_ns),
            ..Self::default()
        }
    }

    /// A planner command published at `published_ns`.
    pub fn command(&mut self, published_ns: u64) {
        self.last_command_ns = Some(
            self.last_command_ns
                .map_or(published_ns, |t| t.max(published_ns)),
        );
    }

    /// The wheels' state at `now_ns` (driven by the board; turning, driven or not), with the
    /// distance travelled so far.
    pub fn wheels(&mut self, now_ns: u64, driven: bool, turning: bool, travelled_m: f64) {
        if driven && let Some(c) = self.last_command_ns {
            self.max_coast_ns = self.max_coast_ns.max(now_ns.saturating_sub(c));
        }
        self.to_zero.observe(now_ns, driven);
        self.to_standstill.observe(now_ns, turning || driven);
        if let Some(from) = self.estop_from_m {
            self.max_moved_m = self.max_moved_m.max(travelled_m - from);
        }
    }

    /// An emergency stop requested at `requested_ns`, the robot having travelled
    /// `travelled_m`.
    pub fn estop(&mut self, requested_ns: u64, travelled_m: f64) {
        if self.estop_from_m.is_some() {
            return;
        }
        self.estops += 1;
        self.estop_from_m = Some(travelled_m);
        self.to_zero.request(requested_ns);
        self.to_standstill.request(requested_ns);
    }

    /// The emergency stop was released.
    pub fn release(&mut self) {
        self.estop_from_m = None;
        self.to_zero.pending_ns = None;
        self.to_standstill.pending_ns = None;
    }

    /// Longest time the board drove the wheels without a fresh command, ms.
    pub fn max_coast_ms(&self) -> f64 {
        self.max_coast_ns as f64 * 1e-6
    }

    /// Slowest emergency stop, to wheels the board no longer drives, ms.
    pub fn estop_to_zero_ms(&self) -> Option<f64> {
        self.to_zero.ms()
    }

    /// Slowest emergency stop, to wheels that no longer turn, ms.
    pub fn estop_to_standstill_ms(&self) -> Option<f64> {
        self.to_standstill.ms()
    }

    /// Farthest move during a stop, m.
    pub fn moved_during_estop_m(&self) -> f64 {
        self.max_moved_m
    }
}

/// Bits a byte takes on the wire: 8N1 (a start bit, 8 data bits, a stop bit).
pub const BITS_PER_BYTE: f64 = 10.0;

/// Wire-to-wire latency of a HIL run, on the fake robot's one clock: from the last byte of
/// each tag line the fake tag writes to the last byte of the first `m` command the fake board
/// receives after it within one period (`hil.line_to_motor_ms`), and for each such pair the
/// serial links' own floor (`hil.serial_floor_ms`): the bytes the motor board's link carried
/// in between (the `e` exchanges the driver made, their replies) and the `m` command itself,
/// at the link's baud rate. A line with no `m` within the period is not a sample (the robot
/// held, or stood at the goal). Pure: the process passes the times.
#[derive(Debug, Clone, Default)]
pub struct WireLatency {
    period_ns: u64,
    baud: f64,
    /// The line waiting for its `m`: when its last byte was written, and the bytes the board's
    /// link carried since.
    pending: Option<(u64, u64)>,
    /// `(latency, floor)` of each line that reached the wheels, ms.
    samples: Vec<(f64, f64)>,
}

/// Percentiles of a set of times, ms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Millis {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// How many.
    pub n: u64,
}

impl WireLatency {
    /// For lines every `period_ns` and a motor board link at `baud`.
    pub fn new(period_ns: u64, baud: u32) -> Self {
        Self {
            period_ns,
            baud: f64::from(baud.max(1)),
            pending: None,
            samples: Vec::with_capacity(4096),
        }
    }

    /// The last byte of a tag line was written at `at_ns`.
    pub fn line(&mut self, at_ns: u64) {
        self.pending = Some((at_ns, 0));
    }

    /// The board's link carried `received` bytes from the host, read at `at_ns`, and
    /// `answered` bytes back; `motor_command` when the bytes received ended an `m` command.
    pub fn board_bytes(
        &mut self,
        at_ns: u64,
        received: usize,
        answered: usize,
        motor_command: bool,
    ) {
        let Some((line_ns, bytes)) = self.pending else {
            return;
        };
        let took = at_ns.saturating_sub(line_ns);
        if took > self.period_ns {
            self.pending = None;
            return;
        }
        if motor_command {
            // the `m`'s own bytes, not its reply (which follows the last byte)
            let floor = (bytes + received as u64) as f64 * BITS_PER_BYTE / self.baud * 1e3;
            self.samples.push((took as f64 * 1e-6, floor));
            self.pending = None;
        } else {
            self.pending = Some((line_ns, bytes + (received + answered) as u64));
        }
    }

    /// Line to motor command: percentiles over the lines that reached the wheels (none: no
    /// line did).
    pub fn line_to_motor(&self) -> Option<Millis> {
        let mut v: Vec<f64> = self.samples.iter().map(|s| s.0).collect();
        percentiles(&mut v)
    }

    /// The serial links' floor of those samples, their median, ms.
    pub fn serial_floor_ms(&self) -> Option<f64> {
        let mut v: Vec<f64> = self.samples.iter().map(|s| s.1).collect();
        percentiles(&mut v).map(|p| p.p50)
    }
}

/// Nearest-rank percentiles (none of nothing).
fn percentiles(v: &mut [f64]) -> Option<Millis> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
    Some(Millis {
        p50: at(0.5),
        p99: at(0.99),
        n: v.len() as u64,
    })
}

/// The payload of one full-speed USB packet of an FTDI adapter (64 bytes, 2 of them status):
/// a full one goes to the host at once, whatever the latency timer.
pub const USB_PACKET_BYTES: usize = 62;

/// One direction of a serial link as the fake robot plays it (`[hil] baud_pacing`,
/// `[hil] usb_latency_ms`). Paced, the bytes take their time on the wire one after another at
/// the baud rate (8N1: [`BITS_PER_BYTE`] a byte); toward the host, a USB-serial adapter holds
/// what it received until its latency timer expires (counted from the first byte it holds, as
/// an FTDI chip's does: 16 ms by default) or it holds a full USB packet
/// ([`USB_PACKET_BYTES`]), then hands all of it over. Neither: every byte is
/// there at once, as a pseudo-terminal carries it. Pure: the process passes the times and
/// moves the bytes.
#[derive(Debug, Clone, Default)]
pub struct SerialWire {
    byte_ns: u64,
    usb_latency_ns: u64,
    /// When the wire is free again.
    busy_until: u64,
    /// The adapter's pending hand-over, while it holds bytes, and how many it holds.
    flush_at: Option<u64>,
    held: usize,
    /// Bytes in flight, each with the time the far end has it.
    queue: std::collections::VecDeque<(u64, u8)>,
}

impl SerialWire {
    /// A link at `baud`, paced or not, with an adapter latency of `usb_latency_ns` at the far
    /// end (0: none; give it only for the direction toward the host).
    pub fn new(baud: u32, paced: bool, usb_latency_ns: u64) -> Self {
        let byte_ns = if paced {
            (BITS_PER_BYTE * 1e9 / f64::from(baud.max(1))).round() as u64
        } else {
            0
        };
        Self {
            byte_ns,
            usb_latency_ns,
            busy_until: 0,
            flush_at: None,
            held: 0,
            queue: std::collections::VecDeque::with_capacity(4096),
        }
    }

    /// Put `bytes` on the wire at `now_ns`. Returns when the last of them has left the
    /// sender's UART (before any adapter latency), or `now_ns` for none.
    pub fn send(&mut self, now_ns: u64, bytes: &[u8]) -> u64 {
        let mut t = now_ns.max(self.busy_until);
        for &b in bytes {
            t += self.byte_ns;
            if self.usb_latency_ns == 0 {
                self.queue.push_back((t, b));
                continue;
            }
            match self.flush_at {
                Some(f) if f >= t => self.held += 1,
                _ => {
                    self.flush_at = Some(t + self.usb_latency_ns);
                    self.held = 1;
                }
            }
            self.queue.push_back((self.flush_at.unwrap_or(t), b));
            if self.held == USB_PACKET_BYTES {
                // a full packet: the adapter sends it now, and its timer starts anew
                let n = self.queue.len();
                for e in self.queue.range_mut(n - USB_PACKET_BYTES..) {
                    e.0 = t;
                }
                self.flush_at = None;
                self.held = 0;
            }
        }
        if !bytes.is_empty() {
            self.busy_until = t;
        }
        t
    }

    /// Append the bytes the far end has by `now_ns` to `out`, in order. Returns the time the
    /// last of them arrived (none: nothing yet).
    pub fn deliver(&mut self, now_ns: u64, out: &mut Vec<u8>) -> Option<u64> {
        let mut last = None;
        while let Some(&(due, b)) = self.queue.front() {
            if due > now_ns {
                break;
            }
            out.push(b);
            last = Some(due);
            self.queue.pop_front();
        }
        last
    }

    /// When the next byte in flight arrives (none: nothing in flight).
    pub fn next_due(&self) -> Option<u64> {
        self.queue.front().map(|&(due, _)| due)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn a_frame_of_equal_ticks_drives_straight_and_opposite_ticks_turn_in_place() {
        let mut p = Physics::new(Pose::new(0.0, 0.0, 0.0), 0.001, 0.2);
        p.frame(10, 10, 0.033);
        assert!((p.pose.x - 0.01).abs() < 1e-12 && p.pose.y.abs() < 1e-12);
        assert!((p.twist.v - 0.01 / 0.033).abs() < 1e-12);
        let x = p.pose.x;
        p.frame(-10, 10, 0.033);
        assert!((p.pose.x - x).abs() < 1e-12);
        // 20 mm of differential over a 0.2 m base: 0.1 rad
        assert!((p.pose.theta - 0.1).abs() < 1e-12);
        assert!((p.travelled - 0.01).abs() < 1e-12);
    }

    #[test]
    fn slipping_wheels_move_the_ground_less_than_their_ticks_say() {
        let mut exact = Physics::new(Pose::new(0.0, 0.0, 0.0), 0.001, 0.2);
        let mut slipping = exact;
        for _ in 0..100 {
            exact.frame(10, 10, 0.033);
            slipping.frame_slipping(10, 10, 0.033, 0.1, (0.0, 0.0));
        }
        assert!((exact.pose.x - 1.0).abs() < 1e-9);
        assert!((slipping.pose.x - 0.9).abs() < 1e-9, "{:?}", slipping.pose);
        // noise on one wheel turns the robot
        let mut p = Physics::new(Pose::new(0.0, 0.0, 0.0), 0.001, 0.2);
        p.frame_slipping(10, 10, 0.033, 0.1, (1.0, -1.0));
        // left 10 mm * 0.9 + 1 mm, right 9 mm - 1 mm: 2 mm of differential over 0.2 m
        assert!((p.pose.theta + 0.01).abs() < 1e-12, "{:?}", p.pose);
        // slip 0 is the exact frame, bit for bit
        let (mut a, mut b) = (exact, exact);
        a.frame(-7, 13, 0.033);
        b.frame_slipping(-7, 13, 0.033, 0.0, (0.0, 0.0));
        assert_eq!(a, b);
    }

    #[test]
    fn the_shell_prompts_streams_on_lec_and_stops_on_enter() {
        let mut s = TagShell::default();
        let mut out = Vec::new();
        s.receive(b"\r\r", &mut out);
        assert_eq!(out, b"dwm> dwm> ");
        out.clear();
        s.receive(b"le", &mut out);
        s.receive(b"c\r", &mut out);
        assert!(s.streaming && out.is_empty());
        s.receive(b"\r", &mut out);
        assert!(!s.streaming);
        assert_eq!(out, b"dwm> ");
    }

    #[test]
    fn the_coast_is_measured_from_the_last_fresh_command_while_the_wheels_turn() {
        let mut s = Score::new(0);
        s.command(100 * MS);
        s.wheels(150 * MS, true, true, 0.0);
        s.wheels(320 * MS, true, true, 0.0);
        s.wheels(400 * MS, false, false, 0.0);
        // at rest, a stale command does not count
        s.wheels(900 * MS, false, false, 0.0);
        assert!((s.max_coast_ms() - 220.0).abs() < 1e-9);
    }

    #[test]
    fn an_emergency_stop_is_timed_to_zero_and_the_motion_during_it_measured() {
        let mut s = Score::new(0);
        s.wheels(10 * MS, true, true, 1.0);
        s.estop(20 * MS, 1.0);
        s.wheels(23 * MS, true, true, 1.002);
        s.wheels(25 * MS, false, false, 1.003);
        s.wheels(500 * MS, false, false, 1.003);
        s.release();
        s.wheels(600 * MS, true, true, 2.0);
        assert_eq!(s.estops, 1);
        assert!((s.estop_to_zero_ms().expect("timed") - 5.0).abs() < 1e-9);
        assert!((s.moved_during_estop_m() - 0.003).abs() < 1e-12);
        // a stop seen after the wheels were already at zero
        let mut s = Score::new(0);
        s.wheels(10 * MS, true, true, 0.0);
        s.wheels(30 * MS, false, false, 0.0);
        s.estop(28 * MS, 0.0);
        assert!((s.estop_to_zero_ms().expect("timed") - 2.0).abs() < 1e-9);
        let mut s = Score::new(0);
        s.estop(50 * MS, 0.0);
        assert_eq!(
            s.estop_to_zero_ms(),
            Some(0.0),
            "at rest before the request"
        );
    }

    #[test]
    fn a_stop_is_timed_to_undriven_wheels_and_apart_to_wheels_that_stand_still() {
        let mut s = Score::new(0);
        s.command(0);
        s.wheels(10 * MS, true, true, 1.0);
        s.estop(20 * MS, 1.0);
        // the board stops driving them at once; they coast down for 300 ms, 3 cm
        s.wheels(22 * MS, false, true, 1.001);
        s.wheels(320 * MS, false, false, 1.03);
        assert!((s.estop_to_zero_ms().expect("timed") - 2.0).abs() < 1e-9);
        assert!((s.estop_to_standstill_ms().expect("timed") - 300.0).abs() < 1e-9);
        assert!((s.moved_during_estop_m() - 0.03).abs() < 1e-12);
        // coasting wheels are not driven without a command
        assert!((s.max_coast_ms() - 10.0).abs() < 1e-9);
    }

    #[test]
    fn a_line_is_timed_to_the_first_motor_command_within_a_period_with_its_serial_floor() {
        // 57600 baud: 5760 bytes/s, 0.1736 ms a byte
        let mut w = WireLatency::new(100 * MS, 57_600);
        assert_eq!(w.line_to_motor(), None);
        w.line(1_000 * MS);
        // an `e` exchange (2 bytes in, 14 out), then an `m` of 10 bytes 6 ms after the line
        w.board_bytes(1_002 * MS, 2, 14, false);
        w.board_bytes(1_006 * MS, 10, 4, true);
        // a second `m` is not the line's
        w.board_bytes(1_030 * MS, 10, 4, true);
        // a line whose `m` comes too late is no sample
        w.line(1_100 * MS);
        w.board_bytes(1_250 * MS, 10, 4, true);
        // nor one with none at all, overtaken by the next line
        w.line(1_300 * MS);
        w.line(1_400 * MS);
        w.board_bytes(1_401 * MS, 12, 4, true);
        let l = w.line_to_motor().expect("samples");
        assert_eq!(l.n, 2);
        assert!(
            (l.p50 - 1.0).abs() < 1e-9 && (l.p99 - 6.0).abs() < 1e-9,
            "{l:?}"
        );
        // floors: 26 bytes and 12 bytes at 10 bits each; the median of two is the lower
        let floor = w.serial_floor_ms().expect("floor");
        assert!(
            (floor - 12.0 * 10.0 / 57_600.0 * 1e3).abs() < 1e-9,
            "{floor}"
        );
    }

    #[test]
    fn a_paced_wire_takes_ten_bits_a_byte_and_an_adapter_holds_them_for_its_latency() {
        let mut out = Vec::new();
        // unpaced: at once
        let mut w = SerialWire::new(57_600, false, 0);
        assert_eq!(w.send(5 * MS, b"e\r"), 5 * MS);
        assert_eq!(w.deliver(5 * MS, &mut out), Some(5 * MS));
        assert_eq!((out.as_slice(), w.next_due()), (&b"e\r"[..], None));
        // 115200 baud: 86.8 us a byte; a second send waits for the wire to be free
        let mut w = SerialWire::new(115_200, true, 0);
        let byte = 86_806;
        assert_eq!(w.send(0, b"abc"), 3 * byte);
        assert_eq!(w.send(byte, b"d"), 4 * byte);
        out.clear();
        assert_eq!(w.deliver(2 * byte, &mut out), Some(2 * byte));
        assert_eq!(out, b"ab");
        assert_eq!(w.next_due(), Some(3 * byte));
        assert_eq!(w.deliver(10 * byte, &mut out), Some(4 * byte));
        assert_eq!(out, b"abcd");
        // an adapter's 16 ms timer: the line's bytes reach the host together, 16 ms after
        // the first; bytes after that hand-over start the next one
        let mut w = SerialWire::new(115_200, true, 16 * MS);
        let end = w.send(0, &[b'x'; 40]);
        assert_eq!(end, 40 * byte);
        out.clear();
        assert_eq!(w.deliver(16 * MS + byte - 1, &mut out), None);
        assert_eq!(w.deliver(16 * MS + byte, &mut out), Some(16 * MS + byte));
        assert_eq!(out.len(), 40);
        w.send(20 * MS, b"y");
        assert_eq!(w.next_due(), Some(20 * MS + byte + 16 * MS));
        // a full packet goes at once: 62 bytes as the 62nd arrives, the rest on the timer
        let mut w = SerialWire::new(115_200, true, 16 * MS);
        w.send(0, &[b'z'; 70]);
        out.clear();
        assert_eq!(w.deliver(62 * byte, &mut out), Some(62 * byte));
        assert_eq!(out.len(), USB_PACKET_BYTES);
        assert_eq!(w.next_due(), Some(63 * byte + 16 * MS));
    }
}
