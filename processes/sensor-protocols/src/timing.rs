//! When a real-sensor reader publishes, and when its device has missed a deadline: the timing
//! decisions of the readers of these protocols, on the reader's clock (CLOCK_MONOTONIC, in
//! ns), which the caller reads and hands in; nothing here reads a clock.
//!
//! - [`Cadence`]: one publication per period from the start signal (the encoder-reader,
//!   source `serial`, publishes the board's odometry every Ts). A reader that fell more than
//!   a period behind (the process was stopped) starts the periods again from now rather than
//!   publishing the periods it missed in a burst.
//! - [`SilenceWatch`]: a device stream misses a deadline for each `deadline` of silence after
//!   its first good line (the encoder board's and the DWM1001 tag's); before that line
//!   silence is no miss, since a device that has not spoken yet is still waking.

/// One publication per period, counted from the start signal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Cadence {
    period_ns: u64,
    next_ns: u64,
}

impl Cadence {
    /// A period of `period_ns`, the first publication one period after `now_ns`.
    pub fn new(period_ns: u64, now_ns: u64) -> Self {
        Self {
            period_ns,
            next_ns: now_ns.saturating_add(period_ns),
        }
    }

    /// Count the periods from `now_ns` again (the start signal).
    pub fn restart(&mut self, now_ns: u64) {
        self.next_ns = now_ns.saturating_add(self.period_ns);
    }

    /// When the next publication is due, ns.
    pub fn next_ns(&self) -> u64 {
        self.next_ns
    }

    /// Whether a publication is due at `now_ns`; if it is, the next is due a period later,
    /// or a period after `now_ns` when that is already past.
    pub fn due(&mut self, now_ns: u64) -> bool {
        if now_ns < self.next_ns {
            return false;
        }
        self.next_ns = self.next_ns.saturating_add(self.period_ns);
        if self.next_ns < now_ns {
            self.next_ns = now_ns.saturating_add(self.period_ns);
        }
        true
    }
}

/// The missed deadlines of a device stream: one per `deadline` of silence after its first
/// good line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SilenceWatch {
    deadline_ns: u64,
    since_ns: u64,
    heard: bool,
}

impl SilenceWatch {
    /// A stream that must not stay silent for `deadline_ns` once heard, watched from
    /// `now_ns`.
    pub fn new(deadline_ns: u64, now_ns: u64) -> Self {
        Self {
            deadline_ns,
            since_ns: now_ns,
            heard: false,
        }
    }

    /// Count the silence from `now_ns` again (the start signal).
    pub fn restart(&mut self, now_ns: u64) {
        self.since_ns = now_ns;
    }

    /// A good line arrived at `now_ns`.
    pub fn heard(&mut self, now_ns: u64) {
        self.heard = true;
        self.since_ns = now_ns;
    }

    /// Whether the stream has missed a deadline at `now_ns`; if it has, the next is missed
    /// a deadline later.
    pub fn missed(&mut self, now_ns: u64) -> bool {
        if !self.heard || now_ns.saturating_sub(self.since_ns) < self.deadline_ns {
            return false;
        }
        self.since_ns = now_ns;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn a_cadence_is_due_once_per_period_from_its_start() {
        let mut c = Cadence::new(100 * MS, 5 * MS);
        // the start signal at 1 s: the first publication at 1.1 s
        c.restart(1_000 * MS);
        assert!(!c.due(1_099 * MS));
        assert!(c.due(1_100 * MS));
        assert!(!c.due(1_150 * MS));
        // a little late: due, and the next stays on the periods
        assert!(c.due(1_230 * MS));
        assert_eq!(c.next_ns(), 1_300 * MS);
    }

    #[test]
    fn a_cadence_far_behind_starts_its_periods_again_from_now() {
        let mut c = Cadence::new(100 * MS, 0);
        // stopped from 0.1 s to 2.05 s: one publication, not nineteen, then 2.15 s
        assert!(c.due(2_050 * MS));
        assert_eq!(c.next_ns(), 2_150 * MS);
        assert!(!c.due(2_100 * MS));
        assert!(c.due(2_150 * MS));
    }

    #[test]
    fn silence_before_the_first_line_is_no_miss() {
        let mut w = SilenceWatch::new(150 * MS, 0);
        assert!(!w.missed(10_000 * MS));
    }

    #[test]
    fn each_deadline_of_silence_after_a_line_is_one_miss() {
        let mut w = SilenceWatch::new(150 * MS, 0);
        w.heard(1_000 * MS);
        assert!(!w.missed(1_149 * MS));
        assert!(w.missed(1_150 * MS));
        // counted again only a deadline later
        assert!(!w.missed(1_200 * MS));
        assert!(w.missed(1_300 * MS));
        // a line restarts the silence
        w.heard(1_350 * MS);
        assert!(!w.missed(1_450 * MS));
        assert!(w.missed(1_500 * MS));
    }

    #[test]
    fn the_start_signal_restarts_the_silence() {
        let mut w = SilenceWatch::new(150 * MS, 0);
        w.heard(100 * MS);
        w.restart(1_000 * MS);
        assert!(!w.missed(1_100 * MS));
        assert!(w.missed(1_150 * MS));
    }
}
