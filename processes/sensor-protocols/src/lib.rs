//! Pure parsers of the serial line protocols the robot's devices speak.
//!
//! Why a crate of its own: serial input is where the outside world enters the pipeline
//! byte by byte: garbage, partial lines, unplugged cables. The parsing is kept apart from
//! the port handling (in the reader processes) so it can be tested exhaustively and fuzzed
//! (property tests assert that no input panics), and it allocates nothing per line.
//!
//! - [`framer`]: bytes to complete lines, with a length cap, discarding partial and overlong
//!   lines and counting what it discards.
//! - [`dwm1001`]: the `lec` CSV stream of the Decawave/Qorvo DWM1001 UART shell
//!   (`DIST,<n>,AN0,<id>,<x>,<y>,<z>,<dist>,...[,POS,<x>,<y>,<z>,<qf>]`).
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
#![forbid(unsafe_code)]

pub mod dwm1001;
pub mod encoder;
pub mod firmware;
pub mod framer;
pub mod rosarduino;
