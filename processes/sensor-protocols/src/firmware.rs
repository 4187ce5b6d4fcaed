//! An emulation of the ROSArduinoBridge motor-board firmware: the board's side of the serial
//! port, for hardware-in-the-loop runs.
//!
//! Why it exists: in uwbnav's hardware-in-the-loop runs the motor-driver process talks to a
//! serial port exactly as it would to the real base board, and a fake-robot process owns the
//! other end (a pseudo-terminal). That process needs a board that answers like the real one,
//! byte for byte, and tells it how far the wheels turned, so that it can integrate the
//! unicycle. [`Firmware`] is that board as a pure state machine: bytes in, reply lines out
//! ([`Firmware::receive`]); the board's `millis()` in, PID frames out ([`Firmware::advance`]),
//! each with the ticks both wheels turned during it. It does no I/O and reads no clock (the
//! caller passes the time), and allocates nothing beyond the replies it appends to the
//! caller's buffer. The host side of the same protocol is [`crate::rosarduino`], whose module
//! documentation describes the firmware in detail; the two are tested against each other.
//!
//! # Sources
//! Read from the firmware's source, as [`crate::rosarduino`] is:
//! hbrobotics/ros_arduino_bridge, branch `indigo-devel`, directory
//! `ros_arduino_firmware/src/libraries/ROSArduinoBridge/`: `ROSArduinoBridge.ino` (the byte
//! parser in `loop()`, `resetCommand()`, `runCommand()`, the PID and auto-stop checks at the
//! end of `loop()`, the initial `nextPID = PID_INTERVAL`), `commands.h` (the letters),
//! `diff_controller.h` (`resetPID()`, `updatePID()`, `moving`), `encoder_driver.ino` (the
//! `long` counters); and joshnewans/ros_arduino_bridge, branch `main`,
//! `ROSArduinoBridge/ROSArduinoBridge.ino` (`MOTOR_RAW_PWM`, the `o` command) and
//! `ROSArduinoBridge/motor_driver.ino` (`setMotorSpeed` clamps the PWM at 255). The firmware
//! emulated is the one with `USE_BASE` defined (the base controller compiled in) and the
//! joshnewans fork's `o`.
//!
//! # Emulated exactly
//! - **The parser** of `loop()`: a CR (byte 13) runs the command, then everything is cleared.
//!   Before the first space every byte overwrites the letter (`xm 3 4` is `m`); the first
//!   space starts the first argument, the second space the second; later spaces are skipped
//!   and the bytes after them appended to the second argument (`m 1 2 3` is right 23); two
//!   spaces in a row leave the first argument empty (`m  5 7` is left 0, right 57). LF is not
//!   a terminator but an ordinary byte: after a CR it becomes the letter of the next command
//!   (and is overwritten by the next letter). A bare CR runs the letter NUL. Parser state
//!   survives between calls: a partial command is completed by the next bytes (`m 12` then
//!   `e\r` is `m 12e`, left 12, right 0).
//! - **The numbers**: `atoi` as avr-libc's, into a 16-bit `int`: leading whitespace skipped
//!   (space, tab, LF, VT, FF, CR), one optional sign, digits up to the first non-digit,
//!   wrapping modulo 2¹⁶ (`m 40000 0` is left −25 536, `m 12x 0` is left 12, `m x 3` is left
//!   0). `m 65536 0` reads as `m 0 0` and stops, as on the board.
//! - **The commands** ([`crate::rosarduino`]'s table): `m` sets the wheels'
//!   `TargetTicksPerFrame` and `moving`, or, for `0 0`, stops the motors and resets the PID at
//!   once; `e` prints both `long` counters (`<left> <right>`, `-` for negatives); `r` zeroes
//!   them and resets the PID (which zeroes the targets but leaves `moving` as it is: a moving
//!   base then holds zero ticks per frame); `o` resets the PID, switches it off and applies the
//!   PWM, clamped to ±[`MAX_PWM`]; `u` is acknowledged; `b` prints [`BAUD`]. `m` and `o`
//!   restart the auto-stop timer (`lastMotorCommand = millis()`), nothing else does. Every
//!   reply is one line ended by CR LF (`Serial.println`).
//! - **The timing**: a PID frame runs when `millis() > nextPID`, then `nextPID +=
//!   PID_INTERVAL` ([`PID_INTERVAL_MS`], 33 ms); `nextPID` starts at `PID_INTERVAL` at power-on,
//!   so the first frame runs 34 ms after power-on and then every 33 ms. The auto-stop fires
//!   when `millis() - lastMotorCommand > AUTO_STOP_INTERVAL` ([`AUTO_STOP_MS`]): the motors
//!   are set to 0 and `moving = 0`, 2001 ms after the last `m` or `o`. In one pass of
//!   `loop()` the bytes come first, then the PID frame, then the auto-stop check: a frame due
//!   in the same millisecond as the auto-stop still moves the wheels.
//!
//! # Simplified
//! - **Ideal PID** (unless [`Firmware::with_motor_dynamics`]: then each wheel follows its
//!   target as a first-order system up to its full-PWM speed, and coasts down when stopped):
//!   during a PID frame in which the firmware is `moving`, each wheel turns
//!   exactly its target ticks per frame, and the counters advance by those ticks (wrapping at
//!   the 32 bits of a `long`). No acceleration, no saturation at `MAX_PWM`, no load; the gains
//!   `u` sets are acknowledged and not used. `m 0 0` and the auto-stop take effect at once: no
//!   tick from the next frame on.
//! - **Raw PWM** (`o`): by default the wheels do not move under `o`. With
//!   [`Firmware::with_raw_pwm_response`] they turn linearly with the PWM, that many ticks per
//!   frame at ±[`MAX_PWM`] (the remainders are carried from frame to frame, so the mean is
//!   exact); no dynamics either. (The firmware's `setMotorSpeed` negates the PWM in an `int`,
//!   which overflows for −32 768; here the magnitude is clamped.)
//! - **Time**: the firmware's `loop()` takes microseconds, so the emulator assumes it ran
//!   continuously between two calls: every frame due since the last call is run, in order,
//!   with the `millis()` it would have run at (`nextPID + 1`), interleaved with the auto-stop
//!   at its own millisecond. How often the caller calls changes nothing but when it learns
//!   of the frames. Bytes received at `now_ms` are handled after every frame and auto-stop
//!   due at `now_ms`, as if they arrived just after that millisecond's pass of `loop()`.
//!   `millis()` is taken to advance in whole milliseconds (on a 16 MHz AVR it occasionally
//!   skips one). The firmware compares `millis() > nextPID` as `unsigned long`, which breaks
//!   at the 49-day wrap of `millis()` (a burst of frames); the emulator compares wrapping
//!   differences and so runs through the wrap. Calls must be less than 2³¹ ms (24.8 days)
//!   apart.
//! - **Argument overflow**: the firmware's `argv1` and `argv2` hold 15 bytes and a NUL
//!   ([`ARG_CAPACITY`]) and are written with no bound check: a longer argument corrupts the
//!   firmware's memory, and what it then does is not emulated. Here the bytes beyond 15 are
//!   dropped (the command runs with the first 15) and the argument is counted in
//!   [`FirmwareStats::overflows`]: a host that makes it non-zero has a bug a real board would
//!   punish unpredictably.
//! - **The DTR auto-reset** ([`Firmware::power_on_reset`], when the caller sees the port
//!   opened): the bootloader's silence, then a fresh firmware with its counters at 0. The
//!   bootloader's own protocol (STK500) is not emulated: every byte it receives is dropped.
//! - **Torn reads** ([`Firmware::with_torn_reads`]): one byte of one counter from the
//!   previous read, as an interrupt landing mid-copy leaves it.
//! - **Not emulated**: the serial line's speed (a reply is there at once, not 57 600 baud
//!   later: the fake robot's wire paces the bytes) and the 64-byte receive buffer. The pin, analog, ping and
//!   servo commands (`a`, `c`, `d`, `p`, `s`, `t`, `w`, `x`) are answered
//!   [`INVALID_COMMAND`] here, where a real board reads or writes a pin; `u`'s argument is
//!   not split (its gains are unused).

use std::io::Write as _;

use crate::rosarduino::{
    ARG_CAPACITY, AUTO_STOP_MS, BAUD, INVALID_COMMAND, MAX_PWM, PID_INTERVAL_MS,
};

/// The reply of a command done (`Serial.println("OK")`).
const OK: &[u8] = b"OK";

/// What the emulated board has done since power-on.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FirmwareStats {
    /// Commands run: one per CR received, whatever the letter.
    pub commands: u64,
    /// `m` commands run.
    pub motor_commands: u64,
    /// `e` commands run.
    pub encoder_reads: u64,
    /// `r` commands run.
    pub resets: u64,
    /// Commands answered `Invalid Command` for an unknown letter (a bare CR is not one:
    /// `bare_crs`).
    pub invalid: u64,
    /// Bare CRs (no byte since the previous CR): the firmware runs the letter NUL and answers
    /// `Invalid Command`, but a host sends one on purpose after opening the port
    /// (`rosarduino::RESYNC`, as diffdrive_arduino does), so they are counted apart.
    pub bare_crs: u64,
    /// Arguments longer than the firmware's 15-byte buffers (truncated here; memory corrupted
    /// on a real board).
    pub overflows: u64,
    /// Auto-stops that stopped driven motors (the PID on, or a raw PWM): no `m` nor `o` for
    /// more than [`AUTO_STOP_MS`].
    pub auto_stops: u64,
    /// PID frames run, moving or not.
    pub frames: u64,
    /// `e` replies torn ([`Firmware::with_torn_reads`]): a byte of one counter from the
    /// previous read (counted when it changed the reply).
    pub torn_reads: u64,
    /// Power-on resets ([`Firmware::power_on_reset`]: the DTR auto-reset when the port is
    /// opened).
    pub power_on_resets: u64,
    /// Bytes received while the bootloader ran after a reset, dropped unanswered.
    pub dropped_while_booting: u64,
}

/// What one PID frame did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame {
    /// The firmware's `millis()` when it ran (wrapping).
    pub at_ms: u32,
    /// Ticks the left wheel turned during the frame (its counter's change, modulo 2³²).
    pub left_ticks: i32,
    /// Ticks the right wheel turned during the frame.
    pub right_ticks: i32,
}

/// One of the firmware's argument buffers: the bytes it keeps, and whether more were sent.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Arg {
    buf: [u8; ARG_CAPACITY],
    len: usize,
    overflowed: bool,
}

impl Arg {
    /// Append a byte; `true` the first time one is dropped (the argument overflows).
    fn push(&mut self, b: u8) -> bool {
        if self.len < ARG_CAPACITY {
            self.buf[self.len] = b;
            self.len += 1;
            return false;
        }
        let first = !self.overflowed;
        self.overflowed = true;
        first
    }

    /// The argument as `atoi` reads it.
    fn value(&self) -> i32 {
        i32::from(atoi(&self.buf[..self.len]))
    }
}

/// The parser state of `loop()`: `cmd`, `arg` and the two argument buffers. All zero after
/// `resetCommand()`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Parser {
    /// A byte other than CR came since the last CR (a bare CR is a host's resync).
    seen: bool,
    letter: u8,
    /// 0: the letter, 1: the first argument, 2: the second.
    field: usize,
    args: [Arg; 2],
}

/// The emulated board. See the module documentation for what is exact and what is not.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Firmware {
    /// The firmware's `nextPID`: a frame runs once `millis()` is past it.
    next_pid: u32,
    /// The firmware's `lastMotorCommand`.
    last_motor_command: u32,
    counts: (i32, i32),
    /// The firmware's `moving`: the PID drives the wheels.
    moving: bool,
    /// The wheels' `TargetTicksPerFrame` (only used while `moving`).
    targets: (i32, i32),
    /// The PWM `o` applied, while the PID is off; 0 otherwise.
    pwm: (i32, i32),
    /// `pwm × raw_pwm_ticks` not yet turned into whole ticks, in 1/255 ticks.
    pwm_remainder: (i64, i64),
    /// Ticks per frame at ±`MAX_PWM`.
    raw_pwm_ticks: i32,
    /// The wheels' first-order dynamics behind the PID ([`Firmware::with_motor_dynamics`]);
    /// none: the ideal PID.
    motors: Option<Motors>,
    /// Torn counter reads ([`Firmware::with_torn_reads`]); none: never.
    tearing: Option<Tearing>,
    /// After a power-on reset, until when the bootloader runs (none: the firmware runs).
    booting_until: Option<u32>,
    parser: Parser,
    stats: FirmwareStats,
}

impl Firmware {
    /// Powered on at `now_ms` (the firmware's `millis()`; u32, wrapping like `millis()`),
    /// counters at `counts` (left, right). Stopped; the first PID frame runs
    /// [`PID_INTERVAL_MS`] + 1 ms later. `o` moves nothing (see
    /// [`with_raw_pwm_response`](Self::with_raw_pwm_response)).
    pub fn new(now_ms: u32, counts: (i32, i32)) -> Self {
        Self {
            // the firmware's `nextPID = PID_INTERVAL`, with `millis()` 0 at power-on
            next_pid: now_ms.wrapping_add(PID_INTERVAL_MS),
            // the firmware starts it at AUTO_STOP_INTERVAL; it matters only once something
            // drives the motors, which restarts it
            last_motor_command: now_ms,
            counts,
            moving: false,
            targets: (0, 0),
            pwm: (0, 0),
            pwm_remainder: (0, 0),
            raw_pwm_ticks: 0,
            motors: None,
            tearing: None,
            booting_until: None,
            parser: Parser::default(),
            stats: FirmwareStats::default(),
        }
    }

    /// The same board, with wheels that turn under `o` (raw PWM): `ticks_per_frame_at_max_pwm`
    /// ticks per PID frame at PWM ±[`MAX_PWM`], proportionally in between (negative reverses;
    /// clamped to ±`i32::MAX`). A linear motor without dynamics, the emulator's
    /// simplification.
    pub fn with_raw_pwm_response(mut self, ticks_per_frame_at_max_pwm: i32) -> Self {
        self.raw_pwm_ticks = ticks_per_frame_at_max_pwm.max(-i32::MAX);
        self
    }

    /// The same board, with wheels that follow their targets as first-order systems of
    /// `time_constant_s` behind the PID (each frame closes `1 - e^(-T/τ)` of the gap, T the
    /// 33 ms frame), up to `max_ticks_per_frame` (the motors at full PWM), and that coast down
    /// the same way when stopped (`m 0 0`, the auto-stop) rather than stop at once. Integer
    /// arithmetic (micro-ticks), so the board stays exact and comparable. Raw PWM (`o`) is
    /// not affected. A time constant of 0 leaves the ideal PID.
    pub fn with_motor_dynamics(mut self, time_constant_s: f64, max_ticks_per_frame: i32) -> Self {
        if time_constant_s > 0.0 && time_constant_s.is_finite() {
            let t = f64::from(PID_INTERVAL_MS) * 1e-3;
            self.motors = Some(Motors {
                alpha_ppm: ((1.0 - (-t / time_constant_s).exp()) * 1e6).round() as i64,
                max_micro: i64::from(max_ticks_per_frame.max(1)) * MICRO,
                speed: (0, 0),
                carry: (0, 0),
            });
        }
        self
    }

    /// The same board, whose `e` replies are torn with `probability`: one byte of one counter
    /// is the previous read's, as when the encoder interrupt updates a `long` while the main
    /// loop copies its four bytes (an AVR reads them one at a time). Which reads, counters and
    /// bytes are torn follows from `seed` (a board is deterministic). 0: never.
    pub fn with_torn_reads(mut self, probability: f64, seed: u64) -> Self {
        if probability > 0.0 {
            self.tearing = Some(Tearing {
                ppm: (probability.min(1.0) * 1e6).round() as u64,
                // xorshift needs a state other than 0
                state: seed | 1,
                previous: self.counts,
            });
        }
        self
    }

    /// A power-on reset at `now_ms`, as the DTR line resets an Arduino when the host opens its
    /// port: for `boot_ms` the bootloader runs, drops every byte it receives and answers
    /// nothing, the motors are unpowered (the wheels coast down with motor dynamics, and stop
    /// at once without), and the counters stand still; then the firmware starts anew as
    /// [`Firmware::new`] would at that time, its counters at 0, stopped. The board's build
    /// ([`with_motor_dynamics`](Self::with_motor_dynamics), [`with_raw_pwm_response`](Self::with_raw_pwm_response),
    /// [`with_torn_reads`](Self::with_torn_reads)), the wheels' physical speeds and the
    /// statistics are kept. The PID frames keep their cadence through the boot (so that the
    /// caller's physics goes on), moving nothing but coasting wheels. Runs
    /// [`advance(now_ms)`](Self::advance) first, as [`receive`](Self::receive) does (`frame`
    /// is called for the frames due until then, which count on the board before its reset).
    pub fn power_on_reset(&mut self, now_ms: u32, boot_ms: u32, frame: impl FnMut(Frame)) {
        self.advance(now_ms, frame);
        self.stats.power_on_resets += 1;
        self.moving = false;
        self.targets = (0, 0);
        self.set_pwm((0, 0));
        self.counts = (0, 0);
        if let Some(t) = self.tearing.as_mut() {
            t.previous = (0, 0);
        }
        self.parser = Parser::default();
        let start = now_ms.wrapping_add(boot_ms);
        self.last_motor_command = start;
        self.booting_until = (boot_ms > 0).then_some(start);
    }

    /// Whether the bootloader runs at `now_ms` (after a [`power_on_reset`](Self::power_on_reset)).
    pub fn booting(&self, now_ms: u32) -> bool {
        self.booting_until
            .is_some_and(|until| (now_ms.wrapping_sub(until) as i32) < 0)
    }

    /// Whether a wheel turns: the PID drives them, or, with motor dynamics, one still coasts
    /// at half a tick per frame or more.
    pub fn turning(&self) -> bool {
        self.moving
            || self.pwm != (0, 0)
            || self
                .motors
                .is_some_and(|m| m.speed.0.abs() >= MICRO / 2 || m.speed.1.abs() >= MICRO / 2)
    }

    /// Bytes from the host received at `now_ms`: runs every command they complete and
    /// appends each reply (with CR LF) to `replies`. Runs [`advance(now_ms)`](Self::advance)
    /// first so timing is consistent (`frame` is called for the frames due until then).
    /// Bytes of an incomplete command are kept for the next call.
    pub fn receive(
        &mut self,
        bytes: &[u8],
        now_ms: u32,
        replies: &mut Vec<u8>,
        frame: impl FnMut(Frame),
    ) {
        self.advance(now_ms, frame);
        if self.booting(now_ms) {
            self.stats.dropped_while_booting += bytes.len() as u64;
            return;
        }
        self.booting_until = None;
        for &b in bytes {
            self.byte(b, now_ms, replies);
        }
    }

    /// The firmware's loop until `now_ms`: every PID frame due since the last call, in order,
    /// each at the `millis()` it runs at, and the auto-stop at its own millisecond in between
    /// (see the module documentation). `frame` is called for every PID frame run, moving or
    /// not (then with zero ticks), so the caller can integrate time exactly.
    pub fn advance(&mut self, now_ms: u32, mut frame: impl FnMut(Frame)) {
        loop {
            // How long ago each event fell due, ms; None if it is not due yet.
            let late = now_ms.wrapping_sub(self.next_pid) as i32;
            let frame_age = (late > 0).then(|| late.unsigned_abs() - 1);
            let since_command = now_ms.wrapping_sub(self.last_motor_command);
            let stop_age = (self.driven() && since_command > AUTO_STOP_MS)
                .then(|| since_command - AUTO_STOP_MS - 1);
            match (frame_age, stop_age) {
                // in one pass of loop(), the PID frame comes before the auto-stop check
                (Some(f), s) if s.is_none_or(|s| f >= s) => self.run_frame(&mut frame),
                (_, Some(_)) => self.auto_stop(),
                _ => break,
            }
        }
    }

    /// The encoder counters (left, right), as `e` prints them.
    pub fn counts(&self) -> (i32, i32) {
        self.counts
    }

    /// Target ticks per frame now (0, 0 when stopped, and under `o`).
    pub fn targets(&self) -> (i32, i32) {
        if self.moving { self.targets } else { (0, 0) }
    }

    /// Whether the PID drives the wheels (the firmware's `moving`).
    pub fn moving(&self) -> bool {
        self.moving
    }

    /// The PWM applied by `o` (0, 0 unless the last motor command was a non-zero `o` and no
    /// stop came since).
    pub fn raw_pwm(&self) -> (i32, i32) {
        self.pwm
    }

    /// What the board has done so far.
    pub fn stats(&self) -> FirmwareStats {
        self.stats
    }

    /// The time of the next PID frame, ms (so the caller can sleep until it): the first
    /// `millis()` past the firmware's `nextPID`.
    pub fn next_frame_ms(&self) -> u32 {
        self.next_pid.wrapping_add(1)
    }

    /// Whether the board drives the wheels: the PID is on (`moving`) or a raw PWM is applied.
    /// A stop (`m 0 0`, the auto-stop, a reset) ends it at once; wheels with motor dynamics
    /// then still coast ([`turning`](Self::turning)).
    pub fn driven(&self) -> bool {
        self.moving || self.pwm != (0, 0)
    }

    fn run_frame(&mut self, frame: &mut impl FnMut(Frame)) {
        let at_ms = self.next_frame_ms();
        let raw = !self.moving && self.pwm != (0, 0);
        let (left, right) = if let Some(m) = self.motors.as_mut().filter(|_| !raw) {
            let target = if self.moving { self.targets } else { (0, 0) };
            (
                m.wheel(target.0, |m| (&mut m.speed.0, &mut m.carry.0)),
                m.wheel(target.1, |m| (&mut m.speed.1, &mut m.carry.1)),
            )
        } else if self.moving {
            self.targets
        } else {
            (
                raw_ticks(self.pwm.0, self.raw_pwm_ticks, &mut self.pwm_remainder.0),
                raw_ticks(self.pwm.1, self.raw_pwm_ticks, &mut self.pwm_remainder.1),
            )
        };
        if !self.booting(at_ms) {
            self.counts = (
                self.counts.0.wrapping_add(left),
                self.counts.1.wrapping_add(right),
            );
        }
        self.next_pid = self.next_pid.wrapping_add(PID_INTERVAL_MS);
        self.stats.frames += 1;
        frame(Frame {
            at_ms,
            left_ticks: left,
            right_ticks: right,
        });
    }

    fn auto_stop(&mut self) {
        self.stats.auto_stops += 1;
        self.stop();
    }

    /// `setMotorSpeeds(0, 0); moving = 0;`
    fn stop(&mut self) {
        self.moving = false;
        self.set_pwm((0, 0));
    }

    /// `resetPID()`: in the ideal PID only the targets matter.
    fn reset_pid(&mut self) {
        self.targets = (0, 0);
    }

    fn set_pwm(&mut self, pwm: (i32, i32)) {
        self.pwm = pwm;
        self.pwm_remainder = (0, 0);
    }

    /// One byte through `loop()`'s parser.
    fn byte(&mut self, b: u8, now_ms: u32, replies: &mut Vec<u8>) {
        let p = &mut self.parser;
        if b != b'\r' {
            p.seen = true;
        }
        match (b, p.field) {
            (b'\r', _) => {
                self.run(now_ms, replies);
                self.parser = Parser::default();
            }
            (b' ', field) => p.field = (field + 1).min(2),
            (_, 0) => p.letter = b,
            (_, field) => {
                if p.args[field - 1].push(b) {
                    self.stats.overflows += 1;
                }
            }
        }
    }

    /// `runCommand()`, on the parsed command.
    fn run(&mut self, now_ms: u32, replies: &mut Vec<u8>) {
        let p = self.parser;
        let (arg1, arg2) = (p.args[0].value(), p.args[1].value());
        self.stats.commands += 1;
        match p.letter {
            b'm' => {
                self.stats.motor_commands += 1;
                self.last_motor_command = now_ms;
                if arg1 == 0 && arg2 == 0 {
                    self.stop();
                    self.reset_pid();
                } else {
                    self.moving = true;
                    // the PID takes the motors over from any raw PWM at its next frame
                    self.set_pwm((0, 0));
                }
                self.targets = (arg1, arg2);
                reply(replies, OK);
            }
            b'e' => {
                self.stats.encoder_reads += 1;
                let (mut left, mut right) = self.counts;
                if let Some(t) = self.tearing.as_mut() {
                    let draw = t.next();
                    if draw % 1_000_000 < t.ppm {
                        // an interrupt updated the counter while its 4 bytes were read: one
                        // byte of one counter is the previous read's
                        let byte = ((draw >> 20) % 4) as u32;
                        let mask = 0xffu32 << (8 * byte);
                        let torn = |now: i32, before: i32| {
                            ((now as u32 & !mask) | (before as u32 & mask)) as i32
                        };
                        if (draw >> 24) & 1 == 0 {
                            left = torn(left, t.previous.0);
                        } else {
                            right = torn(right, t.previous.1);
                        }
                        if (left, right) != self.counts {
                            self.stats.torn_reads += 1;
                        }
                    }
                    t.previous = self.counts;
                }
                // writing to a Vec cannot fail
                let _ = write!(replies, "{left} {right}\r\n");
            }
            b'r' => {
                self.stats.resets += 1;
                self.counts = (0, 0);
                self.reset_pid();
                reply(replies, OK);
            }
            b'o' => {
                self.last_motor_command = now_ms;
                self.reset_pid();
                self.moving = false;
                let c = |pwm: i32| pwm.clamp(-MAX_PWM, MAX_PWM);
                self.set_pwm((c(arg1), c(arg2)));
                reply(replies, OK);
            }
            b'u' => reply(replies, OK),
            b'b' => {
                let _ = write!(replies, "{BAUD}\r\n");
            }
            _ if !p.seen => {
                // the firmware runs the letter NUL; a host sends it on purpose
                self.stats.bare_crs += 1;
                reply(replies, INVALID_COMMAND.as_bytes());
            }
            _ => {
                self.stats.invalid += 1;
                reply(replies, INVALID_COMMAND.as_bytes());
            }
        }
    }
}

/// One reply line, CR LF added (`Serial.println`).
fn reply(replies: &mut Vec<u8>, line: &[u8]) {
    replies.extend_from_slice(line);
    replies.extend_from_slice(b"\r\n");
}

/// The whole ticks a wheel turns in one frame at `pwm`, `full` ticks per frame at `MAX_PWM`,
/// carrying the fraction (in 1/`MAX_PWM` ticks) in `remainder`.
/// Torn reads: their probability, a xorshift64 stream, the counters of the previous read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Tearing {
    ppm: u64,
    state: u64,
    previous: (i32, i32),
}

impl Tearing {
    fn next(&mut self) -> u64 {
        let mut x = self.state;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.state = x;
        x
    }
}

/// Micro-ticks in a tick (the motor dynamics' fixed point).
const MICRO: i64 = 1_000_000;

/// First-order wheel dynamics behind the PID, in micro-ticks per frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Motors {
    /// The share of the gap to the target closed each frame, parts per million.
    alpha_ppm: i64,
    /// The speed at full PWM.
    max_micro: i64,
    speed: (i64, i64),
    /// The fractions of a tick not yet turned.
    carry: (i64, i64),
}

impl Motors {
    /// One frame of one wheel toward `target` ticks per frame: the ticks it turned.
    fn wheel(&mut self, target: i32, side: impl Fn(&mut Self) -> (&mut i64, &mut i64)) -> i32 {
        let (alpha, max) = (self.alpha_ppm, self.max_micro);
        let (speed, carry) = side(self);
        let goal = (i64::from(target) * MICRO).clamp(-max, max);
        let step = i128::from(goal - *speed) * i128::from(alpha) / i128::from(MICRO);
        *speed = (*speed + step as i64).clamp(-max, max);
        let acc = *carry + *speed;
        let ticks = acc / MICRO;
        *carry = acc - ticks * MICRO;
        // |speed| <= max_micro, from an i32 tick count
        ticks as i32
    }
}

fn raw_ticks(pwm: i32, full: i32, remainder: &mut i64) -> i32 {
    let acc = *remainder + i64::from(pwm) * i64::from(full);
    let ticks = acc / i64::from(MAX_PWM);
    *remainder = acc - ticks * i64::from(MAX_PWM);
    // |pwm| <= MAX_PWM and |remainder| < MAX_PWM, so |ticks| <= |full| <= i32::MAX
    ticks as i32
}

/// avr-libc's `atoi` into a 16-bit `int`: leading whitespace, an optional sign, digits to
/// the first non-digit, no overflow check (wraps modulo 2¹⁶).
fn atoi(s: &[u8]) -> i16 {
    let is_space = |b: &u8| *b == b' ' || (b'\t'..=b'\r').contains(b);
    let mut i = s.iter().position(|b| !is_space(b)).unwrap_or(s.len());
    let negative = s.get(i) == Some(&b'-');
    if matches!(s.get(i), Some(b'-' | b'+')) {
        i += 1;
    }
    let n = s[i..]
        .iter()
        .take_while(|b| b.is_ascii_digit())
        .fold(0i16, |n, &d| {
            n.wrapping_mul(10).wrapping_add(i16::from(d - b'0'))
        });
    if negative { n.wrapping_neg() } else { n }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::framer::LineFramer;
    use crate::rosarduino::{
        Base, Command, MAX_TICKS_PER_FRAME, PidGains, RESYNC, Reply, encoder_sample,
    };
    use crate::testutil::{G, assert_rates_of_30_frames, m, ticks, wrapping_drives};
    use proptest::prelude::*;

    /// Bytes in at `t`; the reply lines, each checked to end in CR LF and to hold no other
    /// CR or LF.
    fn send(fw: &mut Firmware, bytes: &[u8], t: u32) -> Vec<String> {
        let mut out = Vec::new();
        fw.receive(bytes, t, &mut out, |_| {});
        lines(&out)
    }

    fn lines(out: &[u8]) -> Vec<String> {
        assert!(out.is_empty() || out.ends_with(b"\r\n"), "{out:?}");
        let text = std::str::from_utf8(out).unwrap();
        let lines: Vec<String> = text.split_terminator("\r\n").map(str::to_owned).collect();
        for l in &lines {
            assert!(!l.contains(['\r', '\n']), "{l:?}");
        }
        lines
    }

    /// The frames run until `t`.
    fn frames(fw: &mut Firmware, t: u32) -> Vec<Frame> {
        let mut got = Vec::new();
        fw.advance(t, |f| got.push(f));
        got
    }

    #[test]
    fn every_command_round_trips_with_the_host_side() {
        let mut fw = Firmware::new(0, (1234, -99));
        let mut framer = LineFramer::new();
        let commands = [
            Command::GetBaudrate,
            m(12, -7),
            Command::ReadEncoders,
            m(i32::MAX, i32::MIN),
            Command::UpdatePid(PidGains::FIRMWARE_DEFAULT),
            Command::UpdatePid(PidGains::new(1000, 1000, 100, 1).unwrap()),
            Command::RawPwm {
                left: -255,
                right: 100,
            },
            Command::RawPwm {
                left: 1000,
                right: -3,
            },
            Command::STOP,
            Command::ResetEncoders,
            Command::ReadEncoders,
        ];
        for (k, c) in commands.iter().enumerate() {
            let mut out = Vec::new();
            fw.receive(&c.encode(), 10 * k as u32, &mut out, |_| {});
            let mut got = Vec::new();
            framer.push(&out, |line| got.push(c.parse_reply(line)));
            assert_eq!(got.len(), 1, "{c:?}: {out:?}");
            let want = match c {
                Command::ReadEncoders => {
                    let (left, right) = fw.counts();
                    Reply::Encoders { left, right }
                }
                Command::GetBaudrate => Reply::Baudrate(BAUD),
                _ => Reply::Ok,
            };
            assert_eq!(got[0], Ok(want), "{c:?}");
            match *c {
                Command::SetSpeeds { .. } => {
                    let clamp = |t: i32| t.clamp(-MAX_TICKS_PER_FRAME, MAX_TICKS_PER_FRAME);
                    let (l, r) = ticks(*c);
                    assert_eq!(fw.targets(), (clamp(l), clamp(r)));
                    assert_eq!(fw.moving(), (l, r) != (0, 0));
                }
                Command::RawPwm { left, right } => {
                    let clamp = |p: i32| p.clamp(-MAX_PWM, MAX_PWM);
                    assert_eq!(fw.raw_pwm(), (clamp(left), clamp(right)));
                    assert!(!fw.moving());
                    assert_eq!(fw.targets(), (0, 0));
                }
                _ => {}
            }
        }
        // 10 ms apart: no frame ran, the first read shows the power-on counts
        assert_eq!(fw.stats().frames, 3);
        assert_eq!(fw.counts(), (0, 0));
        let s = fw.stats();
        assert_eq!(
            (s.commands, s.motor_commands, s.encoder_reads, s.resets),
            (11, 3, 2, 1)
        );
        assert_eq!((s.invalid, s.overflows, s.auto_stops), (0, 0, 0));
        // the resync a host sends after opening: a bare CR, answered Invalid Command
        let got = send(&mut fw, RESYNC, 200);
        assert_eq!(got, [INVALID_COMMAND]);
        assert_eq!(
            Command::ReadEncoders.parse_reply(&got[0]),
            Ok(Reply::Invalid)
        );
        // counted apart from the invalid commands
        assert_eq!((fw.stats().invalid, fw.stats().bare_crs), (0, 1));
    }

    /// Ticks of the left wheel in each of `frames` frames from `t_ms` on.
    fn left_ticks(fw: &mut Firmware, t_ms: &mut u32, frames: usize) -> Vec<i32> {
        let mut ticks = Vec::new();
        while ticks.len() < frames {
            *t_ms += 1;
            fw.advance(*t_ms, |f| ticks.push(f.left_ticks));
        }
        ticks
    }

    #[test]
    fn with_motor_dynamics_the_wheels_lag_their_targets_saturate_and_coast_down() {
        // τ = 0.1 s: each 33 ms frame closes 1 - e^-0.33 = 28.1 % of the gap
        let alpha: f64 = 1.0 - (-0.033f64 / 0.1).exp();
        let mut fw = Firmware::new(0, (0, 0)).with_motor_dynamics(0.1, 40);
        let mut t = 0;
        send(&mut fw, b"m 20 20\r", t);
        let ticks = left_ticks(&mut fw, &mut t, 30);
        // first order: after n frames the wheel has turned 20 (n - (1 - a)/a (1 - (1 - a)^n))
        for n in [1usize, 3, 10, 30] {
            let turned: i32 = ticks[..n].iter().sum();
            let n_f = n as f64;
            let expect = 20.0 * (n_f - (1.0 - alpha) / alpha * (1.0 - (1.0 - alpha).powf(n_f)));
            assert!(
                (f64::from(turned) - expect).abs() <= 1.0,
                "{n}: {turned} vs {expect}"
            );
        }
        assert_eq!(*ticks.last().unwrap(), 20, "{ticks:?}");
        // the full-PWM speed caps it
        send(&mut fw, b"m 100 100\r", t);
        let fast = left_ticks(&mut fw, &mut t, 30);
        assert!(fast.iter().all(|&k| k <= 40) && fast[29] == 40, "{fast:?}");
        // a stop cuts the PWM: the wheel coasts down, and turns no more after a while
        send(&mut fw, b"m 0 0\r", t);
        assert!(fw.turning());
        let coast = left_ticks(&mut fw, &mut t, 40);
        // (29, 21, 14, ...: the carried fractions of a tick make it not quite monotone)
        assert!(
            coast[0] > 20 && coast[10..].iter().sum::<i32>() <= 5,
            "{coast:?}"
        );
        assert_eq!(coast[39], 0, "{coast:?}");
        assert!(!fw.turning());
        // without dynamics nothing changed: the targets at once, and an instant stop
        let mut ideal = Firmware::new(0, (0, 0)).with_motor_dynamics(0.0, 40);
        let mut t = 0;
        send(&mut ideal, b"m 20 20\r", t);
        assert_eq!(left_ticks(&mut ideal, &mut t, 3), [20, 20, 20]);
    }

    #[test]
    fn a_torn_read_has_one_byte_of_one_counter_from_the_previous_read() {
        let mut fw = Firmware::new(0, (0x0001_00f0, 5)).with_torn_reads(1.0, 42);
        let mut t = 0;
        send(&mut fw, b"m 20 0\r", t);
        let mut torn = 0;
        let mut before = fw.counts();
        for _ in 0..200 {
            left_ticks(&mut fw, &mut t, 1);
            let now = fw.counts();
            let got = send(&mut fw, b"e\r", t);
            let v: Vec<i64> = got[0].split(' ').map(|x| x.parse().unwrap()).collect();
            let (l, r) = (v[0] as i32, v[1] as i32);
            // each counter is the current one, or it with one byte of the previous read
            for (got, now, was) in [(l, now.0, before.0), (r, now.1, before.1)] {
                let diff = (got ^ now) as u32;
                let ok = diff == 0
                    || (0..4).any(|b| {
                        let m = 0xffu32 << (8 * b);
                        diff & !m == 0 && (got as u32 & m) == (was as u32 & m)
                    });
                assert!(ok, "{got:#x} from {now:#x} (previous {was:#x})");
            }
            if (l, r) != now {
                torn += 1;
            }
            before = now;
        }
        assert_eq!(fw.stats().torn_reads, torn);
        // the right counter does not move and the left one's high bytes rarely do: only
        // some tears show (a quarter of half of them, about)
        assert!(torn > 5, "{torn}");
        // probability 0: never
        let mut fw = Firmware::new(0, (7, 7)).with_torn_reads(0.0, 42);
        assert_eq!(send(&mut fw, b"e\r", 0), ["7 7"]);
        assert_eq!(fw.stats().torn_reads, 0);
    }

    #[test]
    fn the_first_read_shows_the_power_on_counts() {
        let mut fw = Firmware::new(5, (i32::MIN, 7));
        assert_eq!(send(&mut fw, b"e\r", 5), ["-2147483648 7"]);
    }

    #[test]
    fn the_parser_quirks_are_the_firmwares() {
        let mut fw = Firmware::new(0, (0, 0));
        // a third argument is appended to the second
        assert_eq!(send(&mut fw, b"m 1 2 3\r", 0), ["OK"]);
        assert_eq!(fw.targets(), (1, 23));
        // two spaces skip the first argument
        send(&mut fw, b"m  5 7\r", 0);
        assert_eq!(fw.targets(), (0, 57));
        // the last letter before the first space wins
        assert_eq!(send(&mut fw, b"xm 3 4\r", 0), ["OK"]);
        assert_eq!(fw.targets(), (3, 4));
        assert_eq!(send(&mut fw, b"me\r", 0), ["0 0"]);
        // an LF after a CR is the letter of the next command, overwritten by it
        assert_eq!(send(&mut fw, b"m 8 9\r\ne\r\n", 0), ["OK", "0 0"]);
        assert_eq!(fw.targets(), (8, 9));
        // ... and an LF alone runs nothing; then the letter is LF: Invalid Command
        assert!(send(&mut fw, b"\n", 0).is_empty());
        assert_eq!(send(&mut fw, b"\r", 0), [INVALID_COMMAND]);
        // a bare CR runs the letter NUL (a resync: counted apart)
        assert_eq!(send(&mut fw, b"\r", 0), [INVALID_COMMAND]);
        // unknown letters, and the pin commands this emulator does not emulate
        for c in [b"z\r", b"a\r", b"p\r", b"\0\r"] {
            assert_eq!(send(&mut fw, c, 0), [INVALID_COMMAND]);
        }
        assert_eq!((fw.stats().invalid, fw.stats().bare_crs), (5, 1));
        // arguments of a command that takes none are ignored
        assert_eq!(send(&mut fw, b"e 5 6\r", 0), ["0 0"]);
        assert_eq!(send(&mut fw, b"b 1\r", 0), ["57600"]);
        // a partial command is completed by the next bytes: `m 12e`
        let before = fw.stats();
        assert!(send(&mut fw, b"m 12", 0).is_empty());
        assert_eq!(send(&mut fw, b"e\r", 0), ["OK"]);
        assert_eq!(fw.targets(), (12, 0));
        let after = fw.stats();
        assert_eq!(after.motor_commands, before.motor_commands + 1);
        assert_eq!(after.encoder_reads, before.encoder_reads);
        // a byte at a time is the same
        for &b in b"m -4 44" {
            assert!(send(&mut fw, &[b], 0).is_empty());
        }
        assert_eq!(send(&mut fw, b"\r", 0), ["OK"]);
        assert_eq!(fw.targets(), (-4, 44));
        // bare `m` is `m 0 0`: a stop
        assert_eq!(send(&mut fw, b"m\r", 0), ["OK"]);
        assert!(!fw.moving());
    }

    #[test]
    fn numbers_are_read_as_avr_libc_atoi_reads_them() {
        let mut fw = Firmware::new(0, (0, 0));
        for (bytes, want) in [
            (&b"m 40000 0\r"[..], (-25_536, 0)),
            (b"m 12x 0\r", (12, 0)),
            (b"m x 3\r", (0, 3)),
            (b"m -5 +6\r", (-5, 6)),
            (b"m \t7 \x0b-8\r", (7, -8)),
            (b"m \n9 1\r", (9, 1)),
            (b"m --1 1\r", (0, 1)),
            (b"m 1-2 3\r", (1, 3)),
            (b"m -32768 32767\r", (-32_768, 32_767)),
            (b"m 32768 -32769\r", (-32_768, 32_767)),
            (b"m 65537 1\r", (1, 1)),
            (b"m 000000000000012 1\r", (12, 1)),
        ] {
            assert_eq!(send(&mut fw, bytes, 0), ["OK"]);
            assert_eq!(fw.targets(), want, "{}", bytes.escape_ascii());
            assert!(fw.moving());
        }
        // 65536 wraps to 0: `m 65536 0` is a stop
        send(&mut fw, b"m 65536 0\r", 0);
        assert!(!fw.moving());
        // 15 bytes fit the firmware's buffers
        assert_eq!(fw.stats().overflows, 0);
    }

    #[test]
    fn overlong_arguments_are_truncated_and_counted() {
        let mut fw = Firmware::new(0, (0, 0));
        // 19 digits: the first 15 are kept, "123456789012345" wraps to 16-bit
        let kept = atoi(b"123456789012345");
        assert_eq!(send(&mut fw, b"m 1234567890123456789 5\r", 0), ["OK"]);
        assert_eq!(fw.targets(), (i32::from(kept), 5));
        assert_eq!(fw.stats().overflows, 1);
        // both arguments overflow: two more; the next command starts afresh
        let long = b"m 000000000000001111 000000000000002222\r";
        assert_eq!(send(&mut fw, long, 0), ["OK"]);
        assert_eq!(fw.targets(), (1, 2));
        assert_eq!(fw.stats().overflows, 3);
        assert_eq!(send(&mut fw, b"m 3 4\r", 0), ["OK"]);
        assert_eq!(fw.targets(), (3, 4));
        assert_eq!(fw.stats().overflows, 3);
        // a long `u` argument too
        assert_eq!(send(&mut fw, b"u 10000:10000:10000:1\r", 0), ["OK"]);
        assert_eq!(fw.stats().overflows, 4);
        assert_eq!(ARG_CAPACITY, 15);
    }

    #[test]
    fn frames_run_every_33_ms_and_move_the_targets() {
        let mut fw = Firmware::new(1000, (0, 0));
        // power-on: nextPID = 33, the first frame when millis() > 33
        assert_eq!(fw.next_frame_ms(), 1034);
        assert!(frames(&mut fw, 1033).is_empty());
        let got = frames(&mut fw, 1034);
        assert_eq!(
            got,
            [Frame {
                at_ms: 1034,
                left_ticks: 0,
                right_ticks: 0
            }]
        );
        assert_eq!(fw.next_frame_ms(), 1067);
        send(&mut fw, b"m 5 -3\r", 1040);
        // effective at the next frame only
        assert!(frames(&mut fw, 1066).is_empty());
        assert_eq!(fw.counts(), (0, 0));
        // 30 frames take 990 ms
        let got = frames(&mut fw, 1034 + 990);
        assert_eq!(got.len(), 30);
        for (k, f) in got.iter().enumerate() {
            assert_eq!(f.at_ms, 1067 + 33 * k as u32);
            assert_eq!((f.left_ticks, f.right_ticks), (5, -3));
        }
        assert_eq!(fw.counts(), (150, -90));
        assert_eq!(send(&mut fw, b"e\r", 2024), ["150 -90"]);
        assert_eq!(fw.stats().frames, 31);
    }

    #[test]
    fn bytes_arriving_with_a_frame_come_after_it() {
        let mut fw = Firmware::new(0, (0, 0));
        let t = fw.next_frame_ms();
        let mut got = Vec::new();
        let mut out = Vec::new();
        fw.receive(b"m 7 7\r", t, &mut out, |f| got.push(f));
        // the frame due at t ran before the command: no motion yet
        assert_eq!(got.len(), 1);
        assert_eq!((got[0].at_ms, got[0].left_ticks), (t, 0));
        assert_eq!(fw.counts(), (0, 0));
        let got = frames(&mut fw, t + 33);
        assert_eq!((got.len(), got[0].left_ticks), (1, 7));
    }

    #[test]
    fn the_auto_stop_fires_2001_ms_after_the_last_motor_command() {
        // frames at 34 + 33k; with `m` at 13, the auto-stop falls at 2014, on a frame
        let mut fw = Firmware::new(0, (0, 0));
        send(&mut fw, b"m 5 5\r", 13);
        // `e` does not restart the timer
        assert_eq!(send(&mut fw, b"e\r", 1500).len(), 1);
        let got = frames(&mut fw, 2013);
        assert!(fw.moving());
        assert!(got.iter().all(|f| f.left_ticks == 5));
        // the frame at 2014 runs before the check, then the motors stop
        let got = frames(&mut fw, 2014);
        assert_eq!(got.len(), 1);
        assert_eq!((got[0].at_ms, got[0].left_ticks), (2014, 5));
        assert!(!fw.moving());
        assert_eq!(fw.targets(), (0, 0));
        assert_eq!(fw.stats().auto_stops, 1);
        assert_eq!(fw.counts(), (5 * 61, 5 * 61));
        let got = frames(&mut fw, 5000);
        assert!(got.iter().all(|f| (f.left_ticks, f.right_ticks) == (0, 0)));
        assert_eq!(fw.stats().auto_stops, 1);
        // strictly more than 2000 ms: `m` at 5001, still moving at 7001, stopped at 7002
        send(&mut fw, b"m 1 1\r", 5001);
        frames(&mut fw, 7001);
        assert!(fw.moving());
        frames(&mut fw, 7002);
        assert!(!fw.moving());
        assert_eq!(fw.stats().auto_stops, 2);
    }

    #[test]
    fn resending_m_keeps_the_base_moving() {
        let mut fw = Firmware::new(0, (0, 0));
        for k in 0..6u32 {
            send(&mut fw, b"m 2 2\r", 1900 * k);
            frames(&mut fw, 1900 * k + 1899);
            assert!(fw.moving());
        }
        assert_eq!(fw.stats().auto_stops, 0);
        // every frame moved: the first came after the first `m`
        assert_eq!(fw.stats().frames, 345);
        assert_eq!(fw.counts(), (2 * 345, 2 * 345));
    }

    #[test]
    fn a_stop_is_immediate() {
        let mut fw = Firmware::new(0, (0, 0));
        send(&mut fw, b"m 9 -9\r", 0);
        frames(&mut fw, 100);
        assert_eq!(fw.counts(), (27, -27));
        send(&mut fw, b"m 0 0\r", 101);
        assert!(!fw.moving());
        assert_eq!(fw.targets(), (0, 0));
        let got = frames(&mut fw, 3000);
        assert!(got.iter().all(|f| (f.left_ticks, f.right_ticks) == (0, 0)));
        assert_eq!(fw.counts(), (27, -27));
        // nothing was driven: no auto-stop counted
        assert_eq!(fw.stats().auto_stops, 0);
    }

    #[test]
    fn a_reset_zeroes_the_counters_and_the_targets() {
        let mut fw = Firmware::new(0, (100, 200));
        send(&mut fw, b"m 3 4\r", 0);
        frames(&mut fw, 34);
        assert_eq!(fw.counts(), (103, 204));
        assert_eq!(send(&mut fw, b"r\r", 40), ["OK"]);
        assert_eq!(send(&mut fw, b"e\r", 40), ["0 0"]);
        // resetPID zeroes the targets, `moving` stays: the PID holds the wheels still
        assert!(fw.moving());
        assert_eq!(fw.targets(), (0, 0));
        let got = frames(&mut fw, 1000);
        assert!(got.iter().all(|f| f.left_ticks == 0 && f.right_ticks == 0));
        // still driven: the auto-stop ends it
        frames(&mut fw, 2001);
        assert!(!fw.moving());
        assert_eq!(fw.stats().auto_stops, 1);
        assert_eq!(fw.stats().resets, 1);
    }

    #[test]
    fn a_power_on_reset_drops_everything_while_booting_then_starts_anew_at_zero() {
        let mut fw = Firmware::new(0, (5000, -5000)).with_motor_dynamics(0.1, 100);
        send(&mut fw, b"m 20 20\r", 0);
        frames(&mut fw, 990);
        assert!(fw.turning());
        let mut before = Vec::new();
        fw.power_on_reset(1000, 1600, |f| before.push(f));
        // the frame due at 991 ran before the reset, and counted
        assert_eq!(before.len(), 1);
        assert!(fw.booting(1000) && fw.booting(2599) && !fw.booting(2600));
        assert!(!fw.moving(), "the motors are unpowered");
        // the bootloader drops a command and answers nothing, whole or in parts
        assert!(send(&mut fw, b"m 9", 1100).is_empty());
        assert!(send(&mut fw, b"9 99\re\r", 1200).is_empty());
        assert_eq!(fw.stats().dropped_while_booting, 10);
        // the wheels coast down while the counters stand still
        let coast = frames(&mut fw, 2599);
        assert!(coast.first().is_some_and(|f| f.left_ticks > 0), "{coast:?}");
        assert!(coast.last().is_some_and(|f| f.left_ticks == 0), "{coast:?}");
        assert_eq!(fw.counts(), (0, 0));
        // then the firmware runs, its counters from 0 and its parser empty
        assert_eq!(send(&mut fw, b"e\r", 2600), ["0 0"]);
        assert_eq!(send(&mut fw, b"m 3 3\r", 2600), ["OK"]);
        frames(&mut fw, 4000);
        assert!(fw.counts().0 > 0);
        let s = fw.stats();
        assert_eq!((s.power_on_resets, s.invalid, s.motor_commands), (1, 0, 2));
        // no frame lost its cadence through the boot
        assert_eq!(s.frames, (4000 - 34) / 33 + 1);
    }

    #[test]
    fn raw_pwm_moves_nothing_unless_asked_and_restarts_the_timer() {
        let mut fw = Firmware::new(0, (0, 0));
        assert_eq!(send(&mut fw, b"o 200 -200\r", 0), ["OK"]);
        let got = frames(&mut fw, 1000);
        assert!(got.iter().all(|f| (f.left_ticks, f.right_ticks) == (0, 0)));
        assert_eq!(fw.raw_pwm(), (200, -200));
        frames(&mut fw, 2001);
        assert_eq!(fw.raw_pwm(), (0, 0));
        assert_eq!(fw.stats().auto_stops, 1);

        // 51 ticks per frame at full PWM: -128 is -25.6 ticks per frame, exact over 5
        let mut fw = Firmware::new(0, (0, 0)).with_raw_pwm_response(51);
        send(&mut fw, b"m 4 4\r", 0);
        frames(&mut fw, 40);
        assert_eq!(fw.counts(), (4, 4));
        send(&mut fw, b"o 999 -128\r", 50);
        assert!(!fw.moving());
        let got = frames(&mut fw, 50 + 5 * 33);
        assert_eq!(got.len(), 5);
        assert!(got.iter().all(|f| f.left_ticks == 51));
        let right: Vec<i32> = got.iter().map(|f| f.right_ticks).collect();
        assert_eq!(right, [-25, -26, -25, -26, -26]);
        assert_eq!(fw.counts(), (4 + 5 * 51, 4 - 128));
        // `m` gives the wheels back to the PID
        send(&mut fw, b"m 1 2\r", 300);
        assert_eq!(fw.raw_pwm(), (0, 0));
        let got = frames(&mut fw, 340);
        assert_eq!((got[0].left_ticks, got[0].right_ticks), (1, 2));
        // a stop clears the PWM
        send(&mut fw, b"o 255 255\r", 400);
        send(&mut fw, b"m 0 0\r", 410);
        assert_eq!(fw.raw_pwm(), (0, 0));
        assert_eq!(fw.stats().motor_commands, 3);
    }

    #[test]
    fn millis_wraps_without_a_hiccup() {
        let start = u32::MAX - 100;
        let mut fw = Firmware::new(start, (0, 0));
        send(&mut fw, b"m 1 -1\r", start);
        let got = frames(&mut fw, start.wrapping_add(1000));
        assert_eq!(got.len(), 30);
        for w in got.windows(2) {
            assert_eq!(w[1].at_ms.wrapping_sub(w[0].at_ms), PID_INTERVAL_MS);
        }
        assert!(got.iter().any(|f| f.at_ms < 1000));
        assert_eq!(fw.counts(), (30, -30));
        // the auto-stop across the wrap
        frames(&mut fw, start.wrapping_add(2000));
        assert!(fw.moving());
        frames(&mut fw, start.wrapping_add(2001));
        assert!(!fw.moving());
    }

    #[test]
    fn counters_wrap_and_the_odometer_follows() {
        let base = Base::new(G);
        for (start, c) in wrapping_drives(&base) {
            let mut fw = Firmware::new(0, start);
            let mut odometer = base.odometer();
            let read = |fw: &mut Firmware, t: u32| {
                let got = send(fw, &Command::ReadEncoders.encode(), t);
                assert_eq!(got.len(), 1);
                match Command::ReadEncoders.parse_reply(&got[0]) {
                    Ok(Reply::Encoders { left, right }) => {
                        assert_eq!(got[0], format!("{left} {right}"));
                        encoder_sample(left, right, t.wrapping_mul(1000))
                    }
                    other => panic!("{other:?}"),
                }
            };
            // just after the first frame, start driving; read; 30 frames later, read again
            frames(&mut fw, 34);
            send(&mut fw, &c.encode(), 34);
            assert_eq!(odometer.update(read(&mut fw, 34)), Ok(None));
            let got = frames(&mut fw, 34 + 990);
            assert_eq!(got.len(), 30);
            let end = fw.counts();
            assert!(end.0 < start.0 || end.1 > start.1, "no wrap: {end:?}");
            let (tl, tr) = ticks(c);
            assert_eq!(
                end,
                (start.0.wrapping_add(30 * tl), start.1.wrapping_add(30 * tr))
            );
            let sample = read(&mut fw, 34 + 990);
            // the firmware prints the wrapped counter with its sign
            assert!(
                (end.0 < 0 && start.0 > 0) || (end.1 > 0 && start.1 < 0),
                "{end:?}"
            );
            let rates = odometer.update(sample).unwrap().unwrap();
            assert_rates_of_30_frames(&rates, &base, (tl, tr));
        }
    }

    #[test]
    fn the_local_atoi_is_avr_libcs() {
        assert_eq!(atoi(b""), 0);
        assert_eq!(atoi(b"   "), 0);
        assert_eq!(atoi(b"-"), 0);
        assert_eq!(atoi(b"+12"), 12);
        assert_eq!(atoi(b" \t\r\n\x0b\x0c-3"), -3);
        assert_eq!(atoi(b"- 3"), 0);
        assert_eq!(atoi(b"40000"), -25_536);
        assert_eq!(atoi(b"-32768"), i16::MIN);
        assert_eq!(atoi(b"99999999999"), 99_999_999_999i64 as i16);
        assert_eq!(atoi(b"12\x003"), 12);
    }

    /// Bytes weighted toward the protocol's own.
    fn protocol_bytes() -> impl Strategy<Value = Vec<u8>> {
        let byte = prop_oneof![
            any::<u8>(),
            prop::sample::select(b"merobuxz0123456789-+: \r\r\r\n\t".to_vec()),
        ];
        prop::collection::vec(byte, 0..200)
    }

    /// A line the firmware is allowed to print.
    fn allowed(line: &str) -> bool {
        if matches!(line, "OK" | "57600") || line == INVALID_COMMAND {
            return true;
        }
        match Command::ReadEncoders.parse_reply(line) {
            Ok(Reply::Encoders { left, right }) => format!("{left} {right}") == line,
            _ => false,
        }
    }

    /// A host's session: commands, each after a pause, ms.
    fn session() -> impl Strategy<Value = Vec<(u32, Command)>> {
        let command = prop_oneof![
            (-50i32..50, -50i32..50).prop_map(|(l, r)| m(l, r)),
            Just(Command::STOP),
            Just(Command::ReadEncoders),
            Just(Command::ResetEncoders),
            (-300i32..300, -300i32..300).prop_map(|(left, right)| Command::RawPwm { left, right }),
        ];
        prop::collection::vec((0u32..2500, command), 0..20)
    }

    proptest! {
        #[test]
        fn arbitrary_bytes_never_panic_and_get_only_firmware_replies(
            bytes in protocol_bytes(),
            cuts in prop::collection::vec((0usize..200, 0u32..3000), 0..8),
            start in any::<u32>(),
            counts in any::<(i32, i32)>(),
        ) {
            let mut fw = Firmware::new(start, counts).with_raw_pwm_response(40);
            let mut out = Vec::new();
            let mut t = start;
            let mut rest = &bytes[..];
            for (at, dt) in cuts {
                let (now, later) = rest.split_at(at.min(rest.len()));
                t = t.wrapping_add(dt);
                fw.receive(now, t, &mut out, |_| {});
                rest = later;
            }
            fw.receive(rest, t, &mut out, |_| {});
            let got = lines(&out);
            let crs = bytes.iter().filter(|&&b| b == b'\r').count();
            prop_assert_eq!(got.len(), crs);
            prop_assert_eq!(fw.stats().commands, crs as u64);
            for l in &got {
                prop_assert!(allowed(l), "{:?}", l);
            }
        }

        #[test]
        fn late_calls_see_the_same_frames_as_calls_every_millisecond(
            steps in session(),
            start in any::<u32>(),
        ) {
            let mut sparse = Firmware::new(start, (0, 0)).with_raw_pwm_response(17);
            let mut dense = sparse.clone();
            let (mut fs, mut fd) = (Vec::new(), Vec::new());
            let (mut rs, mut rd) = (Vec::new(), Vec::new());
            let mut t = start;
            for (dt, c) in steps.iter().chain([(4000, Command::ReadEncoders)].iter()) {
                for _ in 0..*dt {
                    t = t.wrapping_add(1);
                    dense.advance(t, |f| fd.push(f));
                }
                sparse.receive(&c.encode(), t, &mut rs, |f| fs.push(f));
                dense.receive(&c.encode(), t, &mut rd, |f| fd.push(f));
                // every frame the firmware ran moved the counters by its ticks
                prop_assert_eq!(sparse.counts(), dense.counts());
            }
            prop_assert_eq!(&fs, &fd);
            prop_assert_eq!(rs, rd);
            prop_assert_eq!(sparse.stats(), dense.stats());
            prop_assert_eq!(sparse.stats().frames, fs.len() as u64);
            for w in fs.windows(2) {
                prop_assert_eq!(w[1].at_ms.wrapping_sub(w[0].at_ms), PID_INTERVAL_MS);
            }
            // 4 s without a motor command at the end: stopped
            prop_assert!(!sparse.moving());
            prop_assert_eq!(sparse.raw_pwm(), (0, 0));
        }
    }
}
