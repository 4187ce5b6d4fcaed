//! What a closed standard output or error does to `uwbnav`: never a panic.
//!
//! Every `print!`, `println!`, `eprint!` and `eprintln!` of this crate is the crate's own
//! macro (defined in `main.rs` before the modules, so it shadows the standard one in all of
//! them): it writes through [`stdout`] or [`stderr`], which drop what cannot be written
//! (a reader that went away, a full disk) instead of panicking as the standard macros do.
//!
//! What happens next depends on the command ([`end_on_closed_pipe`]):
//! - the commands that only read and print (`info`, `diff`, `simulate`, `montecarlo`, ...)
//!   end at their next write into a closed pipe, killed by SIGPIPE as coreutils are
//!   (`uwbnav info FILE | head -1`: status 141 in the shell, nothing on standard error);
//! - the commands that supervise pipeline processes (`launch`, `replay`, `bench`) ignore
//!   SIGPIPE, as Rust programs do by default: a reader that goes away must not kill the
//!   launcher in the middle of a mission (its processes would be left running, the robot
//!   with its last command). What they would have printed is dropped; the run goes on, the
//!   summary JSON is written and the exit code is the run's.

use std::fmt;
use std::io::Write;

/// Write to standard output; what cannot be written is dropped.
pub fn stdout(args: fmt::Arguments<'_>) {
    let _ = std::io::stdout().lock().write_fmt(args);
}

/// Write to standard error; what cannot be written is dropped.
pub fn stderr(args: fmt::Arguments<'_>) {
    let _ = std::io::stderr().lock().write_fmt(args);
}

/// Restore SIGPIPE's default disposition, so that a write into a closed pipe ends the
/// process quietly (status 141 in the shell), as coreutils do; Rust's runtime ignores
/// SIGPIPE, which turns that write into an error. Only for commands that start no
/// process and hold no socket (see the module documentation).
#[allow(unsafe_code)]
pub fn end_on_closed_pipe() {
    use nix::sys::signal::{SigHandler, Signal, signal};
    // SAFETY: SIG_DFL installs no handler, so no code runs in signal context; `signal` only
    // replaces the disposition of SIGPIPE, which nothing else in this process relies on
    // (called before any thread or child process exists).
    let _ = unsafe { signal(Signal::SIGPIPE, SigHandler::SigDfl) };
}
