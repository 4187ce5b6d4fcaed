//! What a closed standard output or error does to `uwbnav`: never a panic.
//!
//! Every `print!`, `println!`, `eprint!` and `eprintln!` of this crate is the crate's own
//! macro (defined in `main.rs` before the modules, so it shadows the standard one in all of
//! them): it writes through [`stdout`] or [`stderr`], which drop what cannot be written
//! (a reader that went away, a full disk) instead of panicking as the standard macros do.
//!
//! A write that fails for another reason (a full disk: `uwbnav info FILE > /dev/full`) is
//! an error all the same: the first one is kept ([`stdout_error`]) and `main` reports it
//! once the command is done ("cannot write to standard output: No space left on device"),
//! with exit code 2 (the run's own exit code for `launch`, `replay` and `bench`).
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
use std::io::{ErrorKind, Write};
use std::sync::OnceLock;

/// The first failure to write to standard output other than a closed pipe.
static STDOUT_ERROR: OnceLock<String> = OnceLock::new();

fn keep(r: std::io::Result<()>) {
    if let Err(e) = r
        && e.kind() != ErrorKind::BrokenPipe
    {
        let _ = STDOUT_ERROR.set(e.to_string());
    }
}

/// Write to standard output; what cannot be written is dropped (see [`stdout_error`]).
pub fn stdout(args: fmt::Arguments<'_>) {
    keep(std::io::stdout().lock().write_fmt(args));
}

/// Flush standard output, then the first failure to write to it other than a closed pipe,
/// if there was one.
pub fn stdout_error() -> Option<&'static str> {
    keep(std::io::stdout().lock().flush());
    STDOUT_ERROR.get().map(String::as_str)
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
