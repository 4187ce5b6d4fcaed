//! The serial protocol of the ROSArduinoBridge motor-board firmware, and the robot's (v, ω) in
//! its units.
//!
//! Why this protocol: it is what the Arduino differential-drive bases of the Pi Robot / HBRC
//! lineage run, and the fork of it behind ROS 2's `diffdrive_arduino` hardware interface is
//! what most hobby and teaching robots flash today. One board drives both motors with a PID on
//! encoder ticks and counts the ticks; the host sends wheel speeds and reads the counters. This
//! module is the pure half of talking to it: the exact bytes of each command, the parsing of
//! one reply line in the context of the command it answers, and the arithmetic between a
//! unicycle's (v, ω) and ticks per PID frame. The port, the clock, the watchdog, the wheel
//! speed limits and the emergency stop belong to the motor-driver process.
//!
//! # Sources
//! Everything below is read from the firmware's and the hosts' source, not their READMEs
//! (which disagree with the source in places, see the end):
//! - hbrobotics/ros_arduino_bridge, default branch `indigo-devel`, directory
//!   `ros_arduino_firmware/src/libraries/ROSArduinoBridge/`: `ROSArduinoBridge.ino` (the
//!   byte parser in `loop()`, `runCommand()`, `BAUDRATE`, `PID_RATE`, `PID_INTERVAL`,
//!   `AUTO_STOP_INTERVAL`), `commands.h` (the letters), `diff_controller.h` (the PID on ticks
//!   per frame), `encoder_driver.ino` and `encoder_driver.h` (the counters), `motor_driver.ino`;
//!   its host, `ros_arduino_python/src/ros_arduino_python/arduino_driver.py` and
//!   `base_controller.py`. Its branch `master` is a later variant (longer argument buffers, a
//!   leading space before the baud rate, IMU and servo commands).
//! - joshnewans/ros_arduino_bridge, branch `main`: `ROSArduinoBridge/ROSArduinoBridge.ino`,
//!   `ROSArduinoBridge/commands.h`, `ROSArduinoBridge/motor_driver.ino`: the same firmware
//!   with `USE_BASE`, `ARDUINO_ENC_COUNTER` (encoders on the Arduino's pins) and
//!   `L298_MOTOR_DRIVER` switched on and one command added, `o` (raw PWM).
//! - joshnewans/diffdrive_arduino, the ros2_control hardware interface that talks to it:
//!   branch `humble` (`hardware/include/diffdrive_arduino/arduino_comms.hpp`,
//!   `hardware/diffbot_system.cpp`, `description/ros2_control/diffbot.ros2_control.xacro`)
//!   and branch `main` (`src/arduino_comms.cpp`, `src/diffdrive_arduino.cpp`,
//!   `include/diffdrive_arduino/config.h`).
//!
//! # The protocol
//! 57 600 baud (`BAUDRATE`), 8N1. A command is one letter, then optionally a space and a first
//! argument, a space and a second argument, ended by a carriage return (CR, byte 13). Every
//! command is answered by exactly one line ended by CR LF (`Serial.println`): the link is
//! strictly one request, one reply, in order.
//!
//! | sent                      | does                                              | reply             |
//! |---------------------------|---------------------------------------------------|-------------------|
//! | `m <left> <right>\r`      | wheel targets, encoder ticks per PID frame        | `OK`              |
//! | `e\r`                     | read both encoder counters                        | `<left> <right>`  |
//! | `r\r`                     | zero both counters, reset the PID                 | `OK`              |
//! | `o <left> <right>\r`      | raw PWM -255..255, PID off (joshnewans fork only) | `OK`              |
//! | `u <Kp>:<Kd>:<Ki>:<Ko>\r` | PID gains                                         | `OK`              |
//! | `b\r`                     | the baud rate                                     | `57600`           |
//! | anything else             |                                                   | `Invalid Command` |
//!
//! (Plus pin, analog, servo and ping commands this crate does not use.)
//!
//! # What the firmware does with the bytes (and why the host must be careful)
//! - **Parser** (`loop()`): a CR runs the command. Before the first space every byte
//!   *overwrites* the letter (only the last one counts). The first space starts `argv1`, the
//!   second `argv2`; later spaces are skipped and the bytes after them are *appended* to
//!   `argv2` (`m 1 2 3` sets the right wheel to 23). Two spaces in a row skip an argument
//!   (`m  5 7` is left 0, right 57). LF is not a terminator: an LF after a CR becomes the
//!   letter of the next command and is overwritten by it, an LF alone runs nothing. So: one
//!   space between fields, CR alone at the end ([`Command::encode`] does exactly that).
//! - **Argument buffers**: `char argv1[16]`, `argv2[16]` (32 on hbrobotics `master`), filled
//!   with no bound check: an argument longer than 15 bytes ([`ARG_CAPACITY`]) overwrites the
//!   firmware's memory.
//! - **Numbers**: `arg1 = atoi(argv1)`. `atoi` returns an `int`, 16 bits on AVR, and
//!   avr-libc's `atoi` does not detect overflow. Nor does it reject anything: `atoi("12x")` is
//!   12 and `atoi("x")` is 0. A corrupted command is therefore not refused, it is *obeyed*
//!   with other numbers and acknowledged with `OK`. Arguments here are clamped to ±32 767
//!   ([`MAX_TICKS_PER_FRAME`]; 16-bit on every board, also those where `int` is 32-bit).
//! - **`m`** restarts the auto-stop timer (`lastMotorCommand = millis()`). `m 0 0` stops at
//!   once (`setMotorSpeeds(0, 0)`, `resetPID()`); any other pair sets the wheels'
//!   `TargetTicksPerFrame` (a `double`, but only integers arrive) and takes effect at the next
//!   PID frame. The first argument is the left wheel (`arg1` goes to `leftPID`).
//! - **PID frame**: `PID_RATE` 30 Hz, `PID_INTERVAL = 1000 / PID_RATE` in *integer*
//!   milliseconds, i.e. 33 ms; the PID runs when `millis() > nextPID`, then
//!   `nextPID += PID_INTERVAL`. The frame is therefore 33 ms (30.3 Hz), not 1/30 s: a host
//!   that divides by 30 (both hosts below do) drives 1 % faster than it asks. [`PID_FRAME`]
//!   here is the firmware's 33 ms. The PID (`doPID`) compares the target with the ticks
//!   counted since the last frame and adds `(Kp·e − Kd·Δinput + I) / Ko` to the PWM, which
//!   saturates at `MAX_PWM` 255.
//! - **Auto-stop**: when `millis() - lastMotorCommand > AUTO_STOP_INTERVAL` (2000 ms,
//!   [`AUTO_STOP_MS`]) the motors are set to 0 and the PID stops (`moving = 0`). Only `m` (and
//!   `o`) restart that timer, not `e`: a host must resend `m` at least every 2 s even when the
//!   speed does not change, and a host that dies leaves the robot driving for up to 2 s.
//! - **`e`**: `Serial.print(readEncoder(LEFT))`, a space, `Serial.println(readEncoder(RIGHT))`:
//!   two `long` (32-bit signed on AVR) in decimal, `-` for negatives. The counters
//!   (`volatile long left_enc_pos` updated by pin-change interrupts through the `ENC_STATES`
//!   quadrature table with `ARDUINO_ENC_COUNTER`, or the RoboGaia shield's counters) wrap from
//!   `i32::MAX` to `i32::MIN`. They are read without disabling interrupts: on an 8-bit AVR an
//!   interrupt can land in the middle of the 4-byte read, and one reading is then off by a
//!   multiple of 256 ticks (the next is right again); the two wheels are read one after the
//!   other. hbrobotics' `base_controller.py` (branch `master`) has an "encoder jump" check for
//!   this (`detect_enc_jump_error`).
//! - **`r`** zeroes both counters: the next `e` jumps, and the odometer must forget its
//!   previous reading ([`crate::encoder::Odometer::reset`]). So does a board reset.
//! - **`u`**: `argv1` is split on `:` by `strtok_r` into `int pid_args[4]` with no bound, in
//!   the order Kp, Kd, Ki, Ko (not P, I, D). Fewer than four leaves the rest uninitialised,
//!   more than four overwrite the stack, `Ko` divides the output (zero divides by zero), and
//!   the whole `Kp:Kd:Ki:Ko` must fit the 15-byte buffer. [`PidGains::new`] refuses anything
//!   else. The firmware's defaults are 20:12:0:50.
//! - **`o`** (joshnewans fork): resets the PID and switches it off (`moving = 0`), writes the
//!   PWM directly (clamped to 255 by `setMotorSpeed`), restarts the auto-stop timer. The
//!   hbrobotics firmware answers `Invalid Command`.
//! - **`Invalid Command`** answers an unknown letter, a bare CR (the letter is NUL) and `m`,
//!   `e`, `r`, `u` on a build without `USE_BASE`, which is hbrobotics' default
//!   (`#undef USE_BASE`): a board that answers `m` so was flashed without its base controller.
//! - **Partial commands**: bytes left in the firmware's buffer by a host that died mid-write
//!   are completed by the next ones: `m 12` followed by `e\r` runs `m 12e`, left 12, right 0.
//!   After opening a port, send [`RESYNC`] (a bare CR, as diffdrive_arduino's `sendEmptyMsg`
//!   does) and discard whatever answers it.
//! - **Opening the port resets most Arduinos** (DTR auto-reset): the bootloader runs for about
//!   a second and the counters restart at 0. ros_arduino_python sleeps 1 s after opening and
//!   then checks the `b` reply.
//!
//! # Where the hosts diverge
//! - ros_arduino_python (hbrobotics `arduino_driver.py`, `base_controller.py`): timeout 0.5 s,
//!   reads up to the CR (the LF is flushed before the next command), flushes its input before
//!   each command and retries once on an empty or `Invalid Command` reply. Speeds are
//!   `int(m/s × ticks_per_meter / 30)`: truncated toward zero, 1/30 s frames. Its
//!   `drive(right, left)` formats `m right left`, but `base_controller.py` calls
//!   `drive(v_left, v_right)`: the two swaps cancel and the bytes are left, right. It ramps
//!   the targets itself (`accel_limit`).
//! - diffdrive_arduino (joshnewans): 57 600 baud, `timeout_ms` 1000, `loop_rate` 30; flushes
//!   both buffers, writes, reads up to the LF (`humble`). Ticks per loop are
//!   `rad/s / rads_per_count / loop_rate` converted to `int`: truncated toward zero, 1/30 s
//!   frames. The `e` reply is split at its first space and each half read with `atoi`, into
//!   an `int`, with no check: garbage reads as 0 and the wheel positions are not unwrapped. It
//!   sends `u` at activation (20:12:0:50 in `humble`'s example, 30:20:0:100 in `main`);
//!   `main` sends a bare CR at start (`humble` defines `send_empty_msg` but never calls it).
//! - joshnewans' firmware README documents `p <Kp> <Kd> <Ki> <Ko>` for the PID gains: the
//!   source says `u Kp:Kd:Ki:Ko` (`p` is the ultrasonic ping).
//!
//! # Choices here
//! - Replies are parsed strictly: a line is a reply only if it is exactly what the firmware
//!   prints (canonical decimal, one space, nothing else), and only as the reply the sent
//!   command expects; anything else is an error, never a value. An `OK` where encoder counts
//!   were expected is [`ReplyError::OutOfStep`] (a late reply: the link lost a line).
//! - Wheel speeds are rounded to the nearest tick per frame, not truncated: no dead zone below
//!   one tick per frame, no bias toward slow, symmetric in sign (so a pure rotation stays
//!   one), error at most half a tick per frame.
//! - Encoder counts are signed 32-bit; their differences are taken modulo 2³² by the encoder
//!   module's [`Odometer`], which this module reuses.

use std::fmt;
use std::ops::Deref;

use crate::encoder::{EncoderSample, Odometer, WheelGeometry};

/// The firmware's baud rate (`BAUDRATE`).
pub const BAUD: u32 = 57_600;

/// The rate the firmware's PID is meant to run at (`PID_RATE`), Hz.
pub const PID_RATE_HZ: u32 = 30;

/// The PID period the firmware actually runs (`PID_INTERVAL = 1000 / PID_RATE`, integer
/// division), ms.
pub const PID_INTERVAL_MS: u32 = 1000 / PID_RATE_HZ;

/// The PID frame, s: 33 ms, the unit of time of `m`'s ticks per frame.
pub const PID_FRAME: f64 = PID_INTERVAL_MS as f64 / 1000.0;

/// Time after the last `m` (or `o`) at which the firmware stops the motors
/// (`AUTO_STOP_INTERVAL`), ms; it stops once strictly more has elapsed.
pub const AUTO_STOP_MS: u32 = 2000;

/// Largest PWM magnitude (`MAX_PWM`): the range of `o`.
pub const MAX_PWM: i32 = 255;

/// Largest ticks-per-frame magnitude sent: the 16-bit `int` that `atoi` returns on AVR
/// (symmetric, so that negating a command negates what is sent).
pub const MAX_TICKS_PER_FRAME: i32 = i16::MAX as i32;

/// Longest argument the firmware's `argv1`/`argv2` buffers hold, bytes (16 with the NUL).
pub const ARG_CAPACITY: usize = 15;

/// Longest command this module encodes, bytes: `u`, a space, a full argument, CR.
pub const MAX_COMMAND_LEN: usize = 2 + ARG_CAPACITY + 1;

/// Longest reply line the firmware prints to the commands used here, bytes (without CR LF):
/// `-2147483648 -2147483648`.
pub const MAX_REPLY_LEN: usize = 23;

/// Sent after opening a port: a bare CR ends whatever partial command the firmware holds (it
/// runs it, then answers, usually `Invalid Command`); read and discard the reply.
pub const RESYNC: &[u8] = b"\r";

/// The width of the firmware's encoder counters, bits (`long` on AVR).
pub const COUNTER_BITS: u32 = 32;

/// The firmware's reply to an unknown command.
pub const INVALID_COMMAND: &str = "Invalid Command";

/// PID gains for `u`, valid for the firmware: each within its 16-bit `int`, `Ko` (the
/// divisor) not zero, `Kp:Kd:Ki:Ko` within its 15-byte argument buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PidGains {
    kp: u16,
    kd: u16,
    ki: u16,
    ko: u16,
}

/// Why gains were refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PidGainsError {
    /// A gain above the firmware's `int`.
    #[error("PID gain {0} above 32767, the firmware's int")]
    OutOfRange(u16),
    /// `Ko` is zero: the firmware divides by it.
    #[error("Ko is 0: the firmware divides the PID output by it")]
    ZeroKo,
    /// The argument does not fit the firmware's buffer.
    #[error("`Kp:Kd:Ki:Ko` is {0} bytes: the firmware's argument buffer holds 15")]
    TooLong(usize),
}

impl PidGains {
    /// The firmware's own defaults (`diff_controller.h`): 20:12:0:50.
    pub const FIRMWARE_DEFAULT: Self = Self {
        kp: 20,
        kd: 12,
        ki: 0,
        ko: 50,
    };

    /// Gains in the firmware's order: proportional, derivative, integral, and the output
    /// divisor.
    pub fn new(kp: u16, kd: u16, ki: u16, ko: u16) -> Result<Self, PidGainsError> {
        for g in [kp, kd, ki, ko] {
            if g > i16::MAX as u16 {
                return Err(PidGainsError::OutOfRange(g));
            }
        }
        if ko == 0 {
            return Err(PidGainsError::ZeroKo);
        }
        let len = [kp, kd, ki, ko]
            .iter()
            .map(|&g| digits(g.into()))
            .sum::<usize>()
            + 3;
        if len > ARG_CAPACITY {
            return Err(PidGainsError::TooLong(len));
        }
        Ok(Self { kp, kd, ki, ko })
    }

    /// Proportional gain.
    pub fn kp(&self) -> u16 {
        self.kp
    }
    /// Derivative gain.
    pub fn kd(&self) -> u16 {
        self.kd
    }
    /// Integral gain.
    pub fn ki(&self) -> u16 {
        self.ki
    }
    /// Output divisor.
    pub fn ko(&self) -> u16 {
        self.ko
    }
}

/// A command to the board.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// `m`: closed-loop wheel speeds, encoder ticks per PID frame ([`PID_FRAME`]); sent
    /// clamped to ±[`MAX_TICKS_PER_FRAME`]. `0 0` stops at once.
    SetSpeeds {
        /// Left wheel, ticks per frame, positive forward.
        left_ticks_per_frame: i32,
        /// Right wheel, ticks per frame, positive forward.
        right_ticks_per_frame: i32,
    },
    /// `e`: read both encoder counters.
    ReadEncoders,
    /// `r`: zero both encoder counters (and the PID state).
    ResetEncoders,
    /// `o`: open-loop PWM, sent clamped to ±[`MAX_PWM`]; joshnewans' fork only.
    RawPwm {
        /// Left motor PWM.
        left: i32,
        /// Right motor PWM.
        right: i32,
    },
    /// `u`: PID gains.
    UpdatePid(PidGains),
    /// `b`: ask the baud rate (a liveness and identity check after opening).
    GetBaudrate,
}

/// What a command's reply must be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Expect {
    Ack,
    Pair,
    Number,
}

impl Command {
    /// Both wheels stopped (`m 0 0`: the firmware zeroes the PWM at once).
    pub const STOP: Self = Self::SetSpeeds {
        left_ticks_per_frame: 0,
        right_ticks_per_frame: 0,
    };

    /// The command letter.
    pub fn letter(&self) -> u8 {
        match self {
            Self::SetSpeeds { .. } => b'm',
            Self::ReadEncoders => b'e',
            Self::ResetEncoders => b'r',
            Self::RawPwm { .. } => b'o',
            Self::UpdatePid(_) => b'u',
            Self::GetBaudrate => b'b',
        }
    }

    /// The exact bytes to send, CR included: e.g. `m 12 -7\r`. Numbers are clamped to the
    /// firmware's ranges; every argument fits its buffer.
    pub fn encode(&self) -> Encoded {
        let mut out = Encoded {
            buf: [0; MAX_COMMAND_LEN],
            len: 0,
        };
        out.push(self.letter());
        match *self {
            Self::SetSpeeds {
                left_ticks_per_frame: l,
                right_ticks_per_frame: r,
            } => {
                let c = |t: i32| t.clamp(-MAX_TICKS_PER_FRAME, MAX_TICKS_PER_FRAME);
                out.push(b' ');
                out.push_int(c(l));
                out.push(b' ');
                out.push_int(c(r));
            }
            Self::RawPwm { left, right } => {
                out.push(b' ');
                out.push_int(left.clamp(-MAX_PWM, MAX_PWM));
                out.push(b' ');
                out.push_int(right.clamp(-MAX_PWM, MAX_PWM));
            }
            Self::UpdatePid(g) => {
                out.push(b' ');
                out.push_int(g.kp.into());
                out.push(b':');
                out.push_int(g.kd.into());
                out.push(b':');
                out.push_int(g.ki.into());
                out.push(b':');
                out.push_int(g.ko.into());
            }
            Self::ReadEncoders | Self::ResetEncoders | Self::GetBaudrate => {}
        }
        out.push(b'\r');
        out
    }

    fn expects(&self) -> Expect {
        match self {
            Self::ReadEncoders => Expect::Pair,
            Self::GetBaudrate => Expect::Number,
            Self::SetSpeeds { .. }
            | Self::ResetEncoders
            | Self::RawPwm { .. }
            | Self::UpdatePid(_) => Expect::Ack,
        }
    }

    /// Parse the reply to this command: one line without its CR LF (as
    /// [`LineFramer`](crate::framer::LineFramer) hands it out).
    ///
    /// `Invalid Command` is [`Reply::Invalid`] whatever was sent. Anything that is not exactly
    /// a line the firmware prints is an error; a line the firmware prints for another command
    /// is [`ReplyError::OutOfStep`].
    pub fn parse_reply(&self, line: &str) -> Result<Reply, ReplyError> {
        let shape = Shape::of(line)?;
        match (self.expects(), shape) {
            (_, Shape::Invalid) => Ok(Reply::Invalid),
            (Expect::Ack, Shape::Ok) => Ok(Reply::Ok),
            (Expect::Pair, Shape::Pair(left, right)) => Ok(Reply::Encoders { left, right }),
            (Expect::Number, Shape::Number(n)) => u32::try_from(n)
                .map(Reply::Baudrate)
                .map_err(|_| ReplyError::OutOfRange),
            _ => Err(ReplyError::OutOfStep),
        }
    }
}

/// The bytes of one command (no allocation).
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct Encoded {
    buf: [u8; MAX_COMMAND_LEN],
    len: usize,
}

impl Encoded {
    /// The bytes to write.
    pub fn as_bytes(&self) -> &[u8] {
        &self.buf[..self.len]
    }

    fn push(&mut self, b: u8) {
        self.buf[self.len] = b;
        self.len += 1;
    }

    fn push_int(&mut self, v: i32) {
        if v < 0 {
            self.push(b'-');
        }
        let mut n = v.unsigned_abs();
        let mut tmp = [0u8; 10];
        let mut k = 0;
        loop {
            tmp[k] = b'0' + (n % 10) as u8;
            k += 1;
            n /= 10;
            if n == 0 {
                break;
            }
        }
        for &d in tmp[..k].iter().rev() {
            self.push(d);
        }
    }
}

impl Deref for Encoded {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        self.as_bytes()
    }
}

impl fmt::Debug for Encoded {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "\"{}\"", self.as_bytes().escape_ascii())
    }
}

/// Decimal digits of a non-negative number.
fn digits(mut n: u32) -> usize {
    let mut d = 1;
    while n >= 10 {
        n /= 10;
        d += 1;
    }
    d
}

/// A reply of the board.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reply {
    /// `OK`: `m`, `r`, `o`, `u` done.
    Ok,
    /// `<left> <right>`: the encoder counters (signed 32-bit, wrapping).
    Encoders {
        /// Left counter.
        left: i32,
        /// Right counter.
        right: i32,
    },
    /// The reply to `b`.
    Baudrate(u32),
    /// `Invalid Command`: an unknown letter, or a firmware built without its base controller.
    Invalid,
}

/// Why a line is not the reply expected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ReplyError {
    /// An empty line.
    #[error("empty reply")]
    Empty,
    /// Longer than any reply ([`MAX_REPLY_LEN`]).
    #[error("reply longer than {MAX_REPLY_LEN} bytes")]
    Overlong,
    /// Not a line the firmware prints: garbage, a cut line, extra spaces, signs or zeros.
    #[error("malformed reply")]
    Malformed,
    /// A number outside the counters' 32-bit range (or a negative baud rate).
    #[error("number out of range")]
    OutOfRange,
    /// A well-formed reply to another command: a reply was lost or is late, the link is out
    /// of step.
    #[error("reply to another command: the link is out of step")]
    OutOfStep,
}

/// The kinds of line the firmware prints.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Shape {
    Ok,
    Invalid,
    Pair(i32, i32),
    Number(i64),
}

impl Shape {
    fn of(line: &str) -> Result<Self, ReplyError> {
        if line.is_empty() {
            return Err(ReplyError::Empty);
        }
        if line.len() > MAX_REPLY_LEN {
            return Err(ReplyError::Overlong);
        }
        if line == "OK" {
            return Ok(Self::Ok);
        }
        if line == INVALID_COMMAND {
            return Ok(Self::Invalid);
        }
        match line.split_once(' ') {
            // hbrobotics `master` prints the baud rate after a space
            Some(("", n)) => decimal(n).map(Self::Number),
            Some((l, r)) => {
                let (l, r) = (decimal(l)?, decimal(r)?);
                match (i32::try_from(l), i32::try_from(r)) {
                    (Ok(l), Ok(r)) => Ok(Self::Pair(l, r)),
                    _ => Err(ReplyError::OutOfRange),
                }
            }
            None => decimal(line).map(Self::Number),
        }
    }
}

/// A number exactly as Arduino's `Print` writes a `long`: `-` for negatives, no `+`, no
/// leading zeros, no `-0`.
fn decimal(s: &str) -> Result<i64, ReplyError> {
    let (neg, digits) = match s.strip_prefix('-') {
        Some(d) => (true, d),
        None => (false, s),
    };
    let b = digits.as_bytes();
    if b.is_empty() || !b.iter().all(u8::is_ascii_digit) {
        return Err(ReplyError::Malformed);
    }
    if b[0] == b'0' && (b.len() > 1 || neg) {
        return Err(ReplyError::Malformed);
    }
    if b.len() > 10 {
        return Err(ReplyError::OutOfRange);
    }
    let n = b.iter().fold(0i64, |n, &d| n * 10 + i64::from(d - b'0'));
    Ok(if neg { -n } else { n })
}

/// The two wheels' ground speeds, m/s, positive forward.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WheelSpeeds {
    /// Left wheel, m/s.
    pub left: f64,
    /// Right wheel, m/s.
    pub right: f64,
}

impl WheelSpeeds {
    /// Both wheels still.
    pub const ZERO: Self = Self {
        left: 0.0,
        right: 0.0,
    };

    /// The wheels of a unicycle moving at `v` (m/s) and turning at `omega` (rad/s,
    /// counter-clockwise positive) on wheels `wheel_base` (m) apart: `v ∓ ω·b/2`.
    pub fn of_unicycle(v: f64, omega: f64, wheel_base: f64) -> Self {
        let half = 0.5 * omega * wheel_base;
        Self {
            left: v - half,
            right: v + half,
        }
    }

    /// Back to (v, ω): `((l + r) / 2, (r − l) / b)`, the formulas of the encoder module's
    /// odometer.
    pub fn unicycle(&self, wheel_base: f64) -> (f64, f64) {
        (
            0.5 * (self.left + self.right),
            (self.right - self.left) / wheel_base,
        )
    }

    /// The wheels' angular speeds, rad/s (`speed / r`).
    pub fn angular(&self, wheel_radius: f64) -> (f64, f64) {
        (self.left / wheel_radius, self.right / wheel_radius)
    }

    /// The larger of the two magnitudes, m/s.
    pub fn fastest(&self) -> f64 {
        self.left.abs().max(self.right.abs())
    }

    /// Scaled down, both wheels by one factor, so that neither exceeds `max` (m/s): the
    /// wheels' ratio, hence the turn radius, is kept and only the speed along the path drops
    /// (clipping each wheel alone would bend the path). Non-finite speeds, or a `max` that is
    /// not a positive number, give zero.
    pub fn saturate(self, max: f64) -> Self {
        if max.is_nan() || max <= 0.0 || !self.left.is_finite() || !self.right.is_finite() {
            return Self::ZERO;
        }
        let fastest = self.fastest();
        if fastest <= max {
            return self;
        }
        let k = max / fastest;
        Self {
            left: (self.left * k).clamp(-max, max),
            right: (self.right * k).clamp(-max, max),
        }
    }
}

/// The wheels as the board counts them, and its PID frame: what turns m/s into `m`'s ticks
/// per frame, and the board's `e` counts back into (v, ω).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Base {
    /// Ticks per revolution, wheel radius and wheel base; `max_wheel_speed` is the odometer's
    /// spike threshold (above any commanded speed). `counter_bits` is not used: this
    /// firmware's counters are [`COUNTER_BITS`] wide.
    pub geometry: WheelGeometry,
    /// The PID frame, s: [`PID_FRAME`] for the firmware as published (a board rebuilt with
    /// another `PID_RATE` has `1000 / PID_RATE` integer ms).
    pub pid_frame: f64,
}

impl Base {
    /// The firmware as published: a frame of [`PID_FRAME`].
    pub fn new(geometry: WheelGeometry) -> Self {
        Self {
            geometry,
            pid_frame: PID_FRAME,
        }
    }

    /// The wheel speed of one tick per frame, m/s: the resolution of `m`.
    pub fn speed_per_tick(&self) -> f64 {
        self.geometry.metres_per_tick() / self.pid_frame
    }

    /// The `m` command for wheel speeds, saturated at `max_wheel_speed` (m/s, see
    /// [`WheelSpeeds::saturate`]).
    ///
    /// Each wheel is rounded to the nearest whole tick per frame (half away from zero, so the
    /// result is symmetric in sign), then capped at the largest whole number of ticks per
    /// frame not above `max_wheel_speed` (to 10⁻¹² relative, the rounding of the division) and
    /// at ±[`MAX_TICKS_PER_FRAME`]: a command never exceeds the limit. Non-finite speeds, a
    /// `max_wheel_speed` that is not a positive number, or a geometry without a finite
    /// positive tick speed give [`Command::STOP`].
    pub fn set_speeds(&self, speeds: WheelSpeeds, max_wheel_speed: f64) -> Command {
        let q = self.speed_per_tick();
        if !q.is_finite() || q <= 0.0 || max_wheel_speed.is_nan() || max_wheel_speed <= 0.0 {
            return Command::STOP;
        }
        let w = speeds.saturate(max_wheel_speed);
        let cap = (max_wheel_speed / q * (1.0 + 1e-12))
            .floor()
            .min(f64::from(MAX_TICKS_PER_FRAME));
        let ticks = |s: f64| (s / q).round().clamp(-cap, cap) as i32;
        Command::SetSpeeds {
            left_ticks_per_frame: ticks(w.left),
            right_ticks_per_frame: ticks(w.right),
        }
    }

    /// The `m` command for a unicycle's `v` (m/s) and `omega` (rad/s):
    /// [`WheelSpeeds::of_unicycle`] then [`Base::set_speeds`].
    pub fn command(&self, v: f64, omega: f64, max_wheel_speed: f64) -> Command {
        self.set_speeds(
            WheelSpeeds::of_unicycle(v, omega, self.geometry.wheel_base),
            max_wheel_speed,
        )
    }

    /// The wheel speeds that ticks per frame ask for, m/s.
    pub fn speeds_of(&self, left_ticks_per_frame: i32, right_ticks_per_frame: i32) -> WheelSpeeds {
        let q = self.speed_per_tick();
        WheelSpeeds {
            left: f64::from(left_ticks_per_frame) * q,
            right: f64::from(right_ticks_per_frame) * q,
        }
    }

    /// An odometer for this board's `e` replies (fed with [`encoder_sample`]): the encoder
    /// module's, with 32-bit counters, so differences are taken modulo 2³² and readings that
    /// imply a wheel faster than `geometry.max_wheel_speed` (a torn read) are rejected.
    pub fn odometer(&self) -> Odometer {
        Odometer::new(WheelGeometry {
            counter_bits: COUNTER_BITS,
            ..self.geometry
        })
    }
}

/// An `e` reply as the encoder module's sample. The firmware's reply has no time: `time_us` is
/// the host's clock (µs, wrapping), read consistently, e.g. when the reply's line end
/// arrived. The signed counts are taken modulo 2³², which the odometer's 32-bit differences
/// undo, so the wrap from `i32::MAX` to `i32::MIN` is one tick.
pub fn encoder_sample(left: i32, right: i32, time_us: u32) -> EncoderSample {
    EncoderSample {
        time_us,
        left: u64::from(left as u32),
        right: u64::from(right as u32),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{G, assert_rates_of_30_frames, m, ticks, wrapping_drives};
    use proptest::prelude::*;

    /// The firmware's command parser (`loop()` and the `atoi` calls of `runCommand()` in
    /// ROSArduinoBridge.ino), modelled: for each CR, the letter and the two arguments as a
    /// 16-bit `atoi` reads them. Panics where the firmware would overrun its buffers.
    fn firmware(bytes: &[u8]) -> Vec<(u8, i16, i16, Vec<u8>)> {
        fn atoi(s: &[u8]) -> i16 {
            let mut i = 0;
            while i < s.len() && (s[i] == b' ' || (9..=13).contains(&s[i])) {
                i += 1;
            }
            let neg = i < s.len() && s[i] == b'-';
            if i < s.len() && (s[i] == b'-' || s[i] == b'+') {
                i += 1;
            }
            let mut n: i16 = 0;
            while i < s.len() && s[i].is_ascii_digit() {
                n = n.wrapping_mul(10).wrapping_add((s[i] - b'0') as i16);
                i += 1;
            }
            if neg { n.wrapping_neg() } else { n }
        }
        let (mut cmd, mut arg, mut a1, mut a2) = (0u8, 0, Vec::new(), Vec::new());
        let mut out = Vec::new();
        for &c in bytes {
            if c == 13 {
                out.push((cmd, atoi(&a1), atoi(&a2), a1.clone()));
                (cmd, arg) = (0, 0);
                a1.clear();
                a2.clear();
            } else if c == b' ' {
                if arg < 2 {
                    arg += 1;
                }
            } else {
                match arg {
                    0 => cmd = c,
                    1 => a1.push(c),
                    _ => a2.push(c),
                }
                assert!(
                    a1.len() <= ARG_CAPACITY && a2.len() <= ARG_CAPACITY,
                    "overrun"
                );
            }
        }
        out
    }

    #[test]
    fn constants_are_the_firmwares() {
        assert_eq!(BAUD, 57_600);
        assert_eq!(PID_INTERVAL_MS, 33);
        assert_eq!(PID_FRAME, 0.033);
        assert_eq!(AUTO_STOP_MS, 2000);
        assert_eq!(MAX_REPLY_LEN, "-2147483648 -2147483648".len());
    }

    #[test]
    fn encodes_the_exact_bytes() {
        assert_eq!(m(12, -7).encode().as_bytes(), b"m 12 -7\r");
        assert_eq!(&*Command::STOP.encode(), b"m 0 0\r");
        assert_eq!(&*Command::ReadEncoders.encode(), b"e\r");
        assert_eq!(&*Command::ResetEncoders.encode(), b"r\r");
        assert_eq!(&*Command::GetBaudrate.encode(), b"b\r");
        assert_eq!(
            &*Command::RawPwm {
                left: -255,
                right: 100
            }
            .encode(),
            b"o -255 100\r"
        );
        assert_eq!(
            &*Command::UpdatePid(PidGains::FIRMWARE_DEFAULT).encode(),
            b"u 20:12:0:50\r"
        );
        assert_eq!(format!("{:?}", m(1, 2).encode()), r#""m 1 2\r""#);
    }

    #[test]
    fn encoding_clamps_to_what_the_firmware_reads() {
        assert_eq!(&*m(i32::MAX, i32::MIN).encode(), b"m 32767 -32767\r");
        assert_eq!(&*m(40_000, -32_768).encode(), b"m 32767 -32767\r");
        let o = Command::RawPwm {
            left: 1000,
            right: i32::MIN,
        };
        assert_eq!(&*o.encode(), b"o 255 -255\r");
        assert!(m(i32::MIN, i32::MIN).encode().len() <= MAX_COMMAND_LEN);
    }

    #[test]
    fn pid_gains_fit_the_firmware() {
        let g = PidGains::new(30, 20, 0, 100).unwrap();
        assert_eq!((g.kp(), g.kd(), g.ki(), g.ko()), (30, 20, 0, 100));
        assert_eq!(PidGains::new(1, 1, 1, 0), Err(PidGainsError::ZeroKo));
        assert_eq!(
            PidGains::new(40_000, 1, 1, 1),
            Err(PidGainsError::OutOfRange(40_000))
        );
        // "1000:1000:1000:1" is 16 bytes
        assert_eq!(
            PidGains::new(1000, 1000, 1000, 1),
            Err(PidGainsError::TooLong(16))
        );
        let g = PidGains::new(1000, 1000, 100, 1).unwrap();
        let bytes = Command::UpdatePid(g).encode();
        assert_eq!(&*bytes, b"u 1000:1000:100:1\r");
        assert_eq!(firmware(&bytes)[0].3, b"1000:1000:100:1");
    }

    #[test]
    fn the_firmware_model_reads_back_what_was_encoded() {
        for (l, r) in [
            (0, 0),
            (12, -7),
            (-1, 1),
            (32_767, -32_767),
            (99_999, -99_999),
        ] {
            let got = firmware(&m(l, r).encode());
            let c = |t: i32| t.clamp(-32_767, 32_767) as i16;
            assert_eq!(got.len(), 1);
            assert_eq!((got[0].0, got[0].1, got[0].2), (b'm', c(l), c(r)));
        }
    }

    #[test]
    fn the_firmware_quirks_the_encoding_avoids() {
        // a third argument is appended to the second
        assert_eq!(firmware(b"m 1 2 3\r")[0].2, 23);
        // two spaces skip the first argument
        let got = firmware(b"m  5 7\r");
        assert_eq!((got[0].0, got[0].1, got[0].2), (b'm', 0, 57));
        // a partial command is completed by the next one
        let got = firmware(b"m 12e\r");
        assert_eq!((got[0].0, got[0].1, got[0].2), (b'm', 12, 0));
        // the last letter before the first space wins; garbage numbers read as zero
        let got = firmware(b"xe\r\nm a 3\r");
        assert_eq!(got[0].0, b'e');
        assert_eq!((got[1].0, got[1].1, got[1].2), (b'm', 0, 3));
        // atoi overflows 16 bits
        assert_eq!(firmware(b"m 40000 0\r")[0].1, -25_536);
    }

    #[test]
    fn parses_every_reply_the_firmware_prints() {
        let e = Command::ReadEncoders;
        assert_eq!(
            e.parse_reply("12 -7"),
            Ok(Reply::Encoders {
                left: 12,
                right: -7
            })
        );
        assert_eq!(
            e.parse_reply("0 0"),
            Ok(Reply::Encoders { left: 0, right: 0 })
        );
        assert_eq!(
            e.parse_reply("2147483647 -2147483648"),
            Ok(Reply::Encoders {
                left: i32::MAX,
                right: i32::MIN
            })
        );
        for c in [
            m(1, 2),
            Command::ResetEncoders,
            Command::RawPwm { left: 1, right: 1 },
            Command::UpdatePid(PidGains::FIRMWARE_DEFAULT),
        ] {
            assert_eq!(c.parse_reply("OK"), Ok(Reply::Ok), "{c:?}");
            assert_eq!(c.parse_reply("Invalid Command"), Ok(Reply::Invalid));
        }
        assert_eq!(e.parse_reply("Invalid Command"), Ok(Reply::Invalid));
        let b = Command::GetBaudrate;
        assert_eq!(b.parse_reply("57600"), Ok(Reply::Baudrate(57_600)));
        // hbrobotics `master`
        assert_eq!(b.parse_reply(" 57600"), Ok(Reply::Baudrate(57_600)));
        assert_eq!(b.parse_reply("-5"), Err(ReplyError::OutOfRange));
    }

    #[test]
    fn anything_else_is_an_error_never_a_value() {
        let e = Command::ReadEncoders;
        for (line, want) in [
            ("", ReplyError::Empty),
            ("12", ReplyError::OutOfStep),
            ("OK", ReplyError::OutOfStep),
            ("12 ", ReplyError::Malformed),
            (" 12 7", ReplyError::Malformed),
            ("12  7", ReplyError::Malformed),
            ("12 7 ", ReplyError::Malformed),
            ("12 7\r", ReplyError::Malformed),
            ("12\t7", ReplyError::Malformed),
            ("+12 7", ReplyError::Malformed),
            ("012 7", ReplyError::Malformed),
            ("-0 7", ReplyError::Malformed),
            ("- 7", ReplyError::Malformed),
            ("1-2 7", ReplyError::Malformed),
            ("12 7 3", ReplyError::Malformed),
            ("1x 7", ReplyError::Malformed),
            ("ok", ReplyError::Malformed),
            ("Invalid Comman", ReplyError::Malformed),
            ("Invalid Command ", ReplyError::Malformed),
            ("2147483648 0", ReplyError::OutOfRange),
            ("0 -2147483649", ReplyError::OutOfRange),
            ("12345678901 0", ReplyError::OutOfRange),
            ("-2147483648 -21474836480", ReplyError::Overlong),
            ("1234567890 1234567890 12", ReplyError::Overlong),
        ] {
            assert_eq!(e.parse_reply(line), Err(want), "{line:?}");
        }
        // a cut line: the start of an encoder reply
        assert_eq!(e.parse_reply("1234 "), Err(ReplyError::Malformed));
        // acks are exactly OK
        for line in ["O", "OK ", " OK", "OKOK", "12 7", "57600"] {
            assert!(m(1, 1).parse_reply(line).is_err(), "{line:?}");
        }
        assert_eq!(m(1, 1).parse_reply("12 7"), Err(ReplyError::OutOfStep));
        assert_eq!(
            Command::GetBaudrate.parse_reply("OK"),
            Err(ReplyError::OutOfStep)
        );
    }

    #[test]
    fn unicycle_and_wheels_are_inverse() {
        let w = WheelSpeeds::of_unicycle(0.4, 1.0, 0.3);
        assert_eq!(
            w,
            WheelSpeeds {
                left: 0.25,
                right: 0.55
            }
        );
        let (v, omega) = w.unicycle(0.3);
        assert!((v - 0.4).abs() < 1e-15 && (omega - 1.0).abs() < 1e-15);
        assert_eq!(w.angular(0.05), (0.25 / 0.05, 0.55 / 0.05));
    }

    #[test]
    fn straight_lines_and_pure_rotations_are_exact() {
        let b = Base::new(G);
        let q = b.speed_per_tick();
        assert_eq!(q, 2.0 * std::f64::consts::PI * 0.05 / 1000.0 / 0.033);
        let (l, r) = ticks(b.command(0.5, 0.0, 10.0));
        assert_eq!((l, r), (53, 53)); // 0.5 / 0.00952 = 52.52
        let (l, r) = ticks(b.command(-0.5, 0.0, 10.0));
        assert_eq!((l, r), (-53, -53));
        let (l, r) = ticks(b.command(0.0, 1.2, 10.0));
        assert_eq!((l, r), (-19, 19)); // 0.18 / 0.00952 = 18.9
        let (v, omega) = b.speeds_of(l, r).unicycle(G.wheel_base);
        assert_eq!(v, 0.0);
        assert!((omega - 2.0 * 19.0 * q / 0.3).abs() < 1e-12);
        // speeds of whole ticks per frame come back as those ticks
        for k in -200..=200 {
            let w = b.speeds_of(k, -k);
            assert_eq!(ticks(b.set_speeds(w, 10.0)), (k, -k));
        }
        assert_eq!(b.command(0.0, 0.0, 1.0), Command::STOP);
    }

    #[test]
    fn saturation_keeps_the_turn_radius_and_never_exceeds_the_limit() {
        let b = Base::new(G);
        let q = b.speed_per_tick();
        let cap = (0.5 / q).floor() as i32; // 52
        assert_eq!(ticks(b.command(2.0, 0.0, 0.5)), (cap, cap));
        assert_eq!(ticks(b.command(-2.0, 0.0, 0.5)), (-cap, -cap));
        // 0.7 and 1.3 m/s scaled to 0.35 and 0.65 at 0.65 m/s
        let (l, r) = ticks(b.command(1.0, 2.0, 0.65));
        assert_eq!(
            (l, r),
            ((0.35 / q).round() as i32, (0.65 / q).floor() as i32)
        );
        // 52.52 rounds up to 53, above 0.5 m/s: capped at 52
        assert_eq!(ticks(b.command(0.5, 0.0, 0.5)), (cap, cap));
        // a limit of exactly 7 ticks per frame allows 7
        assert_eq!(ticks(b.command(1.0, 0.0, 7.0 * q)), (7, 7));
        // never past the firmware's int
        let huge = Base {
            pid_frame: 1e6,
            ..b
        };
        assert_eq!(
            ticks(huge.command(1e9, 0.0, f64::INFINITY)),
            (32_767, 32_767)
        );
    }

    #[test]
    fn nonsense_gives_a_stop() {
        let b = Base::new(G);
        for (v, omega, max) in [
            (f64::NAN, 0.0, 1.0),
            (0.3, f64::INFINITY, 1.0),
            (0.3, 0.0, f64::NAN),
            (0.3, 0.0, 0.0),
            (0.3, 0.0, -1.0),
        ] {
            assert_eq!(b.command(v, omega, max), Command::STOP, "{v} {omega} {max}");
        }
        let flat = Base::new(WheelGeometry {
            ticks_per_rev: 0.0,
            ..G
        });
        assert_eq!(flat.command(0.3, 0.0, 1.0), Command::STOP);
        let frozen = Base {
            pid_frame: 0.0,
            ..b
        };
        assert_eq!(frozen.command(0.3, 0.0, 1.0), Command::STOP);
    }

    /// A board that applies `m` exactly: its counters move by the ticks each frame, wrapping.
    fn drive(counts: (i32, i32), c: Command, frames: i32) -> (i32, i32) {
        let (l, r) = ticks(c);
        (
            counts.0.wrapping_add(l.wrapping_mul(frames)),
            counts.1.wrapping_add(r.wrapping_mul(frames)),
        )
    }

    #[test]
    fn encoder_counts_wrap_around_at_the_32_bit_limits() {
        assert_eq!(
            encoder_sample(-1, i32::MIN, 7),
            EncoderSample {
                time_us: 7,
                left: u64::from(u32::MAX),
                right: 1 << 31
            }
        );
        let b = Base::new(G);
        for (start, c) in wrapping_drives(&b) {
            let end = drive(start, c, 30);
            assert!(
                end.0 < start.0 || end.1 > start.1,
                "no wrap: {start:?} {end:?}"
            );
            let mut o = b.odometer();
            let t0 = u32::MAX - 500_000; // the host's clock wraps too
            assert_eq!(o.update(encoder_sample(start.0, start.1, t0)), Ok(None));
            let dt_us = 30 * PID_INTERVAL_MS * 1000;
            let rates = o
                .update(encoder_sample(end.0, end.1, t0.wrapping_add(dt_us)))
                .unwrap()
                .unwrap();
            let omega = assert_rates_of_30_frames(&rates, &b, ticks(c));
            assert!((rates.turn() - omega * 0.99).abs() < 1e-12);
        }
    }

    #[test]
    fn a_torn_read_is_rejected_as_a_spike() {
        let b = Base::new(WheelGeometry {
            max_wheel_speed: 1.0,
            ..G
        });
        let mut o = b.odometer();
        o.update(encoder_sample(255, 0, 0)).unwrap();
        // 255 -> 256 read as 0x1FF: 256 ticks too many in 33 ms is 2.4 m/s
        assert!(o.update(encoder_sample(511, 0, 33_000)).is_err());
    }

    /// What a parsed encoder reply must have come from: exactly the firmware's printing.
    fn only_exact_pairs(c: Command, line: &str) -> Result<(), TestCaseError> {
        if let Ok(Reply::Encoders { left, right }) = c.parse_reply(line) {
            prop_assert_eq!(format!("{left} {right}"), line);
        }
        Ok(())
    }

    proptest! {
        #[test]
        fn random_bytes_never_panic_nor_yield_counts(bytes in prop::collection::vec(any::<u8>(), 0..40)) {
            let line = String::from_utf8_lossy(&bytes);
            for c in [Command::ReadEncoders, Command::STOP, Command::GetBaudrate] {
                only_exact_pairs(c, &line)?;
            }
        }

        #[test]
        fn near_misses_never_yield_counts(line in "[-+0-9 OKIvalid\r\t]{0,30}") {
            only_exact_pairs(Command::ReadEncoders, &line)?;
            if let Ok(Reply::Encoders { .. }) = Command::STOP.parse_reply(&line) {
                prop_assert!(false, "an ack parsed as counts");
            }
        }

        #[test]
        fn every_pair_of_counts_round_trips(l in any::<i32>(), r in any::<i32>()) {
            let line = format!("{l} {r}");
            prop_assert_eq!(
                Command::ReadEncoders.parse_reply(&line),
                Ok(Reply::Encoders { left: l, right: r })
            );
        }

        #[test]
        fn every_speed_command_reads_back_clamped(l in any::<i32>(), r in any::<i32>()) {
            let bytes = m(l, r).encode();
            prop_assert!(bytes.len() <= MAX_COMMAND_LEN);
            prop_assert_eq!(bytes.iter().filter(|&&b| b == b'\r').count(), 1);
            prop_assert!(!bytes.contains(&b'\n'));
            let got = firmware(&bytes);
            let c = |t: i32| t.clamp(-MAX_TICKS_PER_FRAME, MAX_TICKS_PER_FRAME);
            prop_assert_eq!(got.len(), 1);
            prop_assert_eq!((got[0].1 as i32, got[0].2 as i32), (c(l), c(r)));
        }

        #[test]
        fn every_valid_gain_set_reads_back(kp in 0u16..40_000, kd in 0u16..40_000, ki in 0u16..2000, ko in 0u16..2000) {
            if let Ok(g) = PidGains::new(kp, kd, ki, ko) {
                let got = firmware(&Command::UpdatePid(g).encode());
                let text = format!("{kp}:{kd}:{ki}:{ko}");
                prop_assert_eq!(&got[0].3[..], text.as_bytes());
            }
        }
        #[test]
        fn wheel_commands_round_trip_within_a_tick(v in -1.0f64..1.0, omega in -3.0f64..3.0) {
            let b = Base::new(G);
            let q = b.speed_per_tick();
            let (l, r) = ticks(b.command(v, omega, 10.0));
            let w = WheelSpeeds::of_unicycle(v, omega, G.wheel_base);
            let back = b.speeds_of(l, r);
            prop_assert!((back.left - w.left).abs() <= 0.5 * q * (1.0 + 1e-9));
            prop_assert!((back.right - w.right).abs() <= 0.5 * q * (1.0 + 1e-9));
            let (v2, omega2) = back.unicycle(G.wheel_base);
            prop_assert!((v2 - v).abs() <= 0.5 * q * (1.0 + 1e-9));
            prop_assert!((omega2 - omega).abs() <= q / G.wheel_base * (1.0 + 1e-9));
            // symmetric in sign
            prop_assert_eq!(ticks(b.command(-v, -omega, 10.0)), (-l, -r));
        }

        #[test]
        fn wheel_commands_never_exceed_the_limit(v in -5.0f64..5.0, omega in -20.0f64..20.0, max in 0.0f64..2.0) {
            let b = Base::new(G);
            let (l, r) = ticks(b.command(v, omega, max));
            let w = b.speeds_of(l, r);
            prop_assert!(w.fastest() <= max * (1.0 + 1e-9), "{w:?} {max}");
        }

    }
}
