//! Pure parsers of the serial line protocols the robot's devices speak, and the decisions of
//! the readers that speak them.
//!
//! Why a crate of its own: serial input is where the outside world enters the pipeline
//! byte by byte: garbage, partial lines, unplugged cables. The parsing is kept apart from
//! the port handling (in the reader processes) so it can be tested exhaustively and fuzzed
//! (property tests assert that no input panics), and it allocates nothing per line.
//!
//! - [`framer`]: bytes to complete lines, with a length cap, discarding partial and overlong
//!   lines and counting what it discards.
//! - [`dwm1001`]: the `lec` CSV stream of the Decawave/Qorvo DWM1001 UART shell
//!   (`DIST,<n>,AN0,<id>,<x>,<y>,<z>,<dist>,...[,POS,<x>,<y>,<z>,<qf>]`), and the sweep and
//!   the epoch a line is to the uwb-reader.
//! - [`encoder`]: uwbnav's documented encoder line protocol
//!   (`ENC,<device_time_us>,<left_ticks>,<right_ticks>[*<checksum>]`) and the conversion of
//!   tick differences, with counter wrap-around, to forward and turn rates.
//! - [`rosarduino`]: the command/reply protocol of the ROSArduinoBridge motor-board firmware
//!   (`m <left> <right>\r` in ticks per PID frame, `e\r` answered `<left> <right>`, ...), read
//!   from its source, and the conversions between a unicycle's (v, ω) and its ticks.
//! - [`firmware`]: the other end of that link, an emulation of the ROSArduinoBridge firmware
//!   (its byte parser, replies, PID frames and auto-stop, with an ideal PID) for
//!   hardware-in-the-loop runs: bytes and the board's `millis()` in, replies and per-frame
//!   wheel ticks out.
//! - [`timing`]: when a real-sensor reader publishes (the encoder board's odometry, once per
//!   Ts) and when a silent device misses its deadline, on a clock the reader hands in.
#![forbid(unsafe_code)]

pub mod dwm1001;
pub mod encoder;
pub mod firmware;
pub mod framer;
pub mod rosarduino;
pub mod timing;

/// What the tests of several modules share.
#[cfg(test)]
mod testutil {
    use crate::encoder::{WheelGeometry, WheelRates};
    use crate::rosarduino::{Base, Command};

    /// The wheels of the tests: 1000 ticks a revolution, 5 cm wheels 30 cm apart, 16-bit
    /// counters.
    pub const G: WheelGeometry = WheelGeometry {
        ticks_per_rev: 1000.0,
        wheel_radius: 0.05,
        wheel_base: 0.3,
        counter_bits: 16,
        max_wheel_speed: 5.0,
    };

    /// `m <l> <r>`.
    pub fn m(l: i32, r: i32) -> Command {
        Command::SetSpeeds {
            left_ticks_per_frame: l,
            right_ticks_per_frame: r,
        }
    }

    /// The ticks per frame of an `m` command (anything else panics).
    pub fn ticks(c: Command) -> (i32, i32) {
        match c {
            Command::SetSpeeds {
                left_ticks_per_frame: l,
                right_ticks_per_frame: r,
            } => (l, r),
            other => panic!("{other:?}"),
        }
    }

    /// The drives of the wrap tests, on `base` with the wheels [`G`]: `(counters at the
    /// start, m command)`, 39 and 24 ticks a frame ahead, then as many back, so that 30
    /// frames take the left counter across `i32::MAX` forward and the right one across
    /// `i32::MIN` backward.
    pub fn wrapping_drives(base: &Base) -> [((i32, i32), Command); 2] {
        let ahead = base.command(0.3, -0.5, 1.0);
        let (l, r) = ticks(ahead);
        assert_eq!((l, r), (39, 24));
        [((i32::MAX - 40, 0), ahead), ((0, i32::MIN + 40), m(-l, -r))]
    }

    /// `rates`, read over 30 PID frames of `m <l> <r>` on `base` (with the wheels [`G`]), are
    /// what the board's speeds for those ticks give: interval, speeds and distance. Returns
    /// the turn rate.
    pub fn assert_rates_of_30_frames(rates: &WheelRates, base: &Base, (l, r): (i32, i32)) -> f64 {
        let (v, omega) = base.speeds_of(l, r).unicycle(G.wheel_base);
        assert!((rates.dt - 0.99).abs() < 1e-12);
        assert!((rates.v - v).abs() < 1e-12, "{rates:?} {v}");
        assert!((rates.omega - omega).abs() < 1e-12, "{rates:?} {omega}");
        let travelled = 0.5 * f64::from(l + r) * 30.0 * G.metres_per_tick();
        assert!((rates.distance() - travelled).abs() < 1e-12);
        omega
    }
}
