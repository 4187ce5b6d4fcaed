//! The logs of a process: one `tracing` subscriber on standard error, and iceoryx2's own log
//! level, set the same way in every process.

use iceoryx2::prelude::*;

/// Logs through `tracing`, to standard error, level from `RUST_LOG` (default `info` for our
/// crates, `warn` otherwise); iceoryx2's own log from `IOX2_LOG_LEVEL` (default warn).
///
/// A line that cannot be written (standard error is a pipe whose reader went away) is
/// dropped: the subscriber's own report of the failure would be an `eprintln!`, which
/// panics on the same closed pipe and would take a pipeline process down with it.
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .log_internal_errors(false)
        .try_init();
    set_log_level_from_env_or(LogLevel::Warn);
}
