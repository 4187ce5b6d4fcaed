//! The clock of the pipeline: CLOCK_MONOTONIC stamps, pipeline time in nanoseconds, and the
//! real-time length of an input's deadline.
//!
//! Every process stamps its samples from the same system-wide clock, so that the stamps of
//! two processes compare; pipeline time is simulated time in `i64` nanoseconds.

use std::time::Duration;

pub use uwbnav_types::s_to_ns;

/// CLOCK_MONOTONIC now, ns. System-wide, so stamps compare across processes.
pub fn mono_ns() -> u64 {
    match nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC) {
        Ok(ts) => (ts.tv_sec() as u64).saturating_mul(1_000_000_000) + ts.tv_nsec() as u64,
        // CLOCK_MONOTONIC cannot fail on Linux; 0 marks "unknown" if it ever did
        Err(_) => 0,
    }
}

/// How long an input stream may stay silent, in real time: its period (pipeline time) times
/// the tolerance, divided by the time scale.
pub fn deadline(period_s: f64, tolerance: f64, time_scale: f64) -> Duration {
    Duration::from_secs_f64((period_s * tolerance / time_scale).max(1e-4))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deadlines_scale_with_time() {
        assert_eq!(deadline(0.1, 1.5, 1.0), Duration::from_millis(150));
        assert_eq!(deadline(0.1, 1.5, 10.0), Duration::from_millis(15));
    }

    #[test]
    fn monotonic_clock_advances() {
        let a = mono_ns();
        std::thread::sleep(Duration::from_millis(2));
        assert!(mono_ns() >= a + 2_000_000);
    }
}
