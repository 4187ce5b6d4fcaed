//! When the simulated sensors take their samples: the ranges of each sweep, the ranges
//! `noise.range_outage` loses, and the odometry of each period.
//!
//! Why a module of its own: the closed loop ([`crate::ClosedLoop`], behind `uwbnav simulate`
//! and the campaigns) and the pipeline's simulated readers (the uwb-reader and the
//! encoder-reader, source `sim`) must take each sample at the same instant and lose the same
//! ranges, or a simulation and a live run of one launch file disagree. This is the one
//! definition they both step.
//!
//! - [`RangeSchedule`]: the sweep of epoch `k` ends at `k·Ts`. Ranged simultaneously, every
//!   anchor is taken at the epoch; with TDMA, anchor `j` of `m` is taken `(m-1-j)` slots
//!   before it, so the ranges of epoch 0 fall before time 0, when the robot stood at its
//!   start pose. A range is lost when its time `t` falls in the outage,
//!   `start <= t < start + duration`.
//! - [`RoundRobin`]: the uwb-reader's cursor over that schedule, one range after another in
//!   time order; a reader restarted mid-run resumes at the next sweep.
//! - [`OdometrySchedule`]: when the encoder-reader's odometry sample is due: at time 0, then
//!   at the end of every period; a reader restarted mid-run resumes at the next period end.
//!   The closed loop needs no such schedule: it takes one odometry sample per step of Ts by
//!   construction, the first (at time 0) over no time, as this schedule's first.
//!
//! Time is the pipeline's: integer nanoseconds (`header.stamp_ns`), Ts, the slot and the
//! outage each rounded to the nanosecond once. The ranges the uwb-reader publishes carry
//! these times as their stamps, and the outage is tested on the same integers in both
//! shells, so it is exact at its boundaries: a range stamped at the outage's start is lost,
//! one stamped at its end is kept. (In seconds, `1 · 0.1 − 3 · 0.025` is
//! `0.024999999999999994`: a test in seconds would keep the range stamped 25 ms when an
//! outage starts at 0.025 s.) The age of a range in seconds, [`RangeSchedule::age`], is what the
//! closed loop moves the truth back by and what its ranges carry for TDMA alignment.
//!
//! Everything here is `Copy`, allocation-free and reads no clock.

use uwbnav_types::{LaunchFile, MAX_ANCHORS, RangeOutage, RangingMode, s_to_ns as ns};

/// When each range of a sweep is taken, and whether the outage loses it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeSchedule {
    m: usize,
    ranging: RangingMode,
    slot: f64,
    ts_ns: i64,
    slot_ns: i64,
    outage: Option<RangeOutage>,
    /// The outage as `[start, end)`, ns.
    outage_ns: Option<(i64, i64)>,
}

impl RangeSchedule {
    /// `m` anchors (at least one), a sweep per `ts` s, ranged as `ranging` says (one per
    /// `slot` s with TDMA), the ranges in `outage` lost.
    pub fn new(
        m: usize,
        ts: f64,
        slot: f64,
        ranging: RangingMode,
        outage: Option<RangeOutage>,
    ) -> Self {
        Self {
            m,
            ranging,
            slot,
            ts_ns: ns(ts),
            slot_ns: ns(slot),
            outage,
            outage_ns: outage.map(|o| (ns(o.start), ns(o.start) + ns(o.duration))),
        }
    }

    /// The schedule of `lf`'s closed loop: its anchors, `rates.ts`, `rates.uwb_slot`,
    /// `rates.ranging` and `noise.range_outage`.
    pub fn from_config(lf: &LaunchFile) -> Self {
        Self::with_ranging(lf, lf.rates.ranging)
    }

    /// The schedule of the pipeline's simulated tag, which ranges one anchor per slot
    /// whatever `rates.ranging` says (the launch file's validation checks that a sweep fits
    /// in Ts).
    pub fn one_per_slot(lf: &LaunchFile) -> Self {
        Self::with_ranging(lf, RangingMode::Tdma)
    }

    fn with_ranging(lf: &LaunchFile, ranging: RangingMode) -> Self {
        Self::new(
            lf.anchors.len().min(MAX_ANCHORS),
            lf.rates.ts,
            lf.rates.uwb_slot,
            ranging,
            lf.noise.range_outage,
        )
    }

    /// The number of anchors of a sweep.
    pub fn m(&self) -> usize {
        self.m
    }

    /// How the anchors are ranged.
    pub fn ranging(&self) -> RangingMode {
        self.ranging
    }

    /// `noise.range_outage`.
    pub fn outage(&self) -> Option<RangeOutage> {
        self.outage
    }

    /// The period Ts, ns.
    pub fn ts_ns(&self) -> i64 {
        self.ts_ns
    }

    /// How many slots before its epoch the range of slot `j` is taken.
    #[inline]
    fn slots_before_epoch(&self, j: usize) -> usize {
        match self.ranging {
            RangingMode::Simultaneous => 0,
            RangingMode::Tdma => self.m - 1 - j,
        }
    }

    /// How long before its epoch the range of slot `j` is taken, s: `(m-1-j) · slot` with
    /// TDMA, 0 when simultaneous.
    #[inline]
    pub fn age(&self, j: usize) -> f64 {
        self.slots_before_epoch(j) as f64 * self.slot
    }

    /// [`RangeSchedule::age`] in ns.
    #[inline]
    pub fn age_ns(&self, j: usize) -> i64 {
        self.slots_before_epoch(j) as i64 * self.slot_ns
    }

    /// The time of epoch `k`, `k · Ts`, ns.
    #[inline]
    pub fn epoch_ns(&self, k: u64) -> i64 {
        k as i64 * self.ts_ns
    }

    /// When the range of epoch `k`, slot `j` is taken, ns.
    #[inline]
    pub fn time_ns(&self, k: u64, j: usize) -> i64 {
        self.epoch_ns(k) - self.age_ns(j)
    }

    /// A range taken at `t_ns` is lost in the outage.
    #[inline]
    pub fn lost_at(&self, t_ns: i64) -> bool {
        self.outage_ns
            .is_some_and(|(start, end)| t_ns >= start && t_ns < end)
    }

    /// The range of epoch `k`, slot `j` is lost in the outage.
    #[inline]
    pub fn is_lost(&self, k: u64, j: usize) -> bool {
        self.outage_ns.is_some() && self.lost_at(self.time_ns(k, j))
    }
}

/// One range of the round robin: which it is, when it is taken, whether it is lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScheduledRange {
    /// The epoch (sweep) it belongs to.
    pub epoch: u64,
    /// Its slot in the sweep: the anchor's index.
    pub slot: usize,
    /// The time of its epoch, ns.
    pub epoch_ns: i64,
    /// When it is taken, ns.
    pub time_ns: i64,
    /// Lost in the outage.
    pub lost: bool,
}

/// The uwb-reader's cursor over a [`RangeSchedule`]: the next range to take, one after
/// another in time order, slot by slot and sweep by sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoundRobin {
    schedule: RangeSchedule,
    epoch: u64,
    slot: usize,
}

impl RoundRobin {
    /// At the first range of epoch 0.
    pub fn new(schedule: RangeSchedule) -> Self {
        Self {
            schedule,
            epoch: 0,
            slot: 0,
        }
    }

    /// The schedule it walks.
    pub fn schedule(&self) -> &RangeSchedule {
        &self.schedule
    }

    /// The epoch of the next range.
    pub fn epoch(&self) -> u64 {
        self.epoch
    }

    /// The slot of the next range.
    pub fn slot(&self) -> usize {
        self.slot
    }

    /// When the next range is taken, ns.
    pub fn time_ns(&self) -> i64 {
        self.schedule.time_ns(self.epoch, self.slot)
    }

    /// Start at the first sweep after `t_ns` when the next range is more than a period
    /// behind it: a reader restarted mid-run resumes at the next epoch instead of ranging
    /// every epoch it missed at once.
    pub fn catch_up(&mut self, t_ns: i64) {
        let ts_ns = self.schedule.ts_ns;
        if t_ns - self.time_ns() > ts_ns {
            self.epoch = (t_ns.div_euclid(ts_ns) + 1) as u64;
            self.slot = 0;
        }
    }

    /// Move to the next range: the next slot, after the last one the first of the next
    /// epoch.
    pub fn advance(&mut self) {
        self.slot += 1;
        if self.slot >= self.schedule.m {
            self.slot = 0;
            self.epoch += 1;
        }
    }

    /// The next range if it is taken at or before `t_ns`, and the cursor moved past it;
    /// none when it is later.
    pub fn next_due(&mut self, t_ns: i64) -> Option<ScheduledRange> {
        let time_ns = self.time_ns();
        if time_ns > t_ns {
            return None;
        }
        let due = ScheduledRange {
            epoch: self.epoch,
            slot: self.slot,
            epoch_ns: self.schedule.epoch_ns(self.epoch),
            time_ns,
            lost: self.schedule.lost_at(time_ns),
        };
        self.advance();
        Some(due)
    }
}

/// When the simulated encoder-reader's odometry sample is due: at time 0, then at the end of
/// every period Ts, in pipeline nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OdometrySchedule {
    ts_ns: i64,
    due_ns: i64,
}

impl OdometrySchedule {
    /// A period of `ts` s; the first sample due at time 0.
    pub fn new(ts: f64) -> Self {
        Self {
            ts_ns: ns(ts),
            due_ns: 0,
        }
    }

    /// When the next sample is due, ns.
    pub fn due_ns(&self) -> i64 {
        self.due_ns
    }

    /// At a truth sample of `stamp_ns`, the sample due not yet taken stays due, unless a
    /// whole period has passed since (the reader was restarted mid-run, or stalled): then
    /// the first period end at or after `stamp_ns` is. The periods missed are skipped, not
    /// made up for with a burst of samples.
    pub fn catch_up(&mut self, stamp_ns: i64) {
        if stamp_ns >= self.due_ns + self.ts_ns {
            let ts = self.ts_ns;
            self.due_ns = stamp_ns.div_euclid(ts) * ts + if stamp_ns % ts == 0 { 0 } else { ts };
        }
    }

    /// At a truth sample of `stamp_ns`: whether the sample is due, once
    /// [`OdometrySchedule::catch_up`] has skipped the periods missed; if it is, it is taken,
    /// and the next is due a period later.
    pub fn take(&mut self, stamp_ns: i64) -> bool {
        self.catch_up(stamp_ns);
        if stamp_ns < self.due_ns {
            return false;
        }
        self.due_ns += self.ts_ns;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: i64 = 1_000_000;

    fn tdma(m: usize, outage: Option<(f64, f64)>) -> RangeSchedule {
        RangeSchedule::new(
            m,
            0.1,
            0.025,
            RangingMode::Tdma,
            outage.map(|(start, duration)| RangeOutage { start, duration }),
        )
    }

    #[test]
    fn tdma_ages_count_the_slots_to_the_end_of_the_sweep() {
        let s = tdma(4, None);
        let ages: Vec<_> = (0..4).map(|j| s.age(j)).collect();
        // the f64 products of the closed loop, bit for bit
        assert_eq!(ages, [3.0 * 0.025, 2.0 * 0.025, 0.025, 0.0]);
        let ages_ns: Vec<_> = (0..4).map(|j| s.age_ns(j)).collect();
        assert_eq!(ages_ns, [75 * MS, 50 * MS, 25 * MS, 0]);
    }

    #[test]
    fn simultaneous_ranges_are_all_taken_at_the_epoch() {
        let s = RangeSchedule::new(4, 0.1, 0.025, RangingMode::Simultaneous, None);
        for j in 0..4 {
            assert_eq!(s.age(j), 0.0);
            assert_eq!(s.time_ns(3, j), 300 * MS);
        }
    }

    #[test]
    fn epoch_zero_is_ranged_before_time_zero() {
        let s = tdma(3, None);
        let times: Vec<_> = (0..3).map(|j| s.time_ns(0, j)).collect();
        assert_eq!(times, [-50 * MS, -25 * MS, 0]);
        assert_eq!(s.epoch_ns(0), 0);
        assert_eq!(s.time_ns(7, 0), 650 * MS);
    }

    #[test]
    fn the_outage_loses_from_its_start_up_to_its_end() {
        // 0.5 s to 0.6 s: the ranges stamped 0.5 s (epoch 5, slot 3) up to 0.575 s are lost,
        // the one at 0.6 s (epoch 6, slot 3) is kept, as are those just before 0.5 s
        let s = tdma(4, Some((0.5, 0.1)));
        assert!(!s.is_lost(5, 2)); // 0.475 s
        assert!(s.is_lost(5, 3)); // 0.5 s
        assert!(s.is_lost(6, 0)); // 0.525 s
        assert!(s.is_lost(6, 2)); // 0.575 s
        assert!(!s.is_lost(6, 3)); // 0.6 s
        assert!(s.lost_at(600 * MS - 1) && !s.lost_at(500 * MS - 1));
        assert!(!tdma(4, None).is_lost(5, 3));
    }

    #[test]
    fn the_outage_is_tested_on_the_stamps_not_on_rounded_seconds() {
        // epoch 1, slot 0 of 4 is stamped 25 ms; in seconds 0.1 - 3 · 0.025 is just below
        // 0.025, but the range is the one stamped at the outage's start: lost
        let s = tdma(4, Some((0.025, 0.05)));
        assert!(0.1 - s.age(0) < 0.025);
        assert_eq!(s.time_ns(1, 0), 25 * MS);
        assert!(s.is_lost(1, 0));
        assert!(!s.is_lost(1, 2)); // 75 ms: the end, kept
    }

    #[test]
    fn the_round_robin_takes_slot_after_slot_and_wraps_into_the_next_epoch() {
        // the instants of the closed loop with ranging = "tdma"
        let mut r = RoundRobin::new(tdma(3, None));
        let mut times = Vec::new();
        for _ in 0..6 {
            times.push((r.epoch(), r.slot(), r.time_ns()));
            r.advance();
        }
        assert_eq!(
            times,
            vec![
                (0, 0, -50 * MS),
                (0, 1, -25 * MS),
                (0, 2, 0),
                (1, 0, 50 * MS),
                (1, 1, 75 * MS),
                (1, 2, 100 * MS),
            ]
        );
    }

    #[test]
    fn next_due_hands_out_the_ranges_up_to_the_truth_and_says_which_are_lost() {
        let mut r = RoundRobin::new(tdma(3, Some((0.075, 0.025))));
        // the first truth (time 0): the three ranges of epoch 0
        let first: Vec<_> = std::iter::from_fn(|| r.next_due(0)).collect();
        assert_eq!(first.len(), 3);
        assert!(
            first
                .iter()
                .all(|d| d.epoch == 0 && d.epoch_ns == 0 && !d.lost)
        );
        assert_eq!(r.next_due(49 * MS), None);
        let d = r.next_due(80 * MS).unwrap();
        assert_eq!((d.epoch, d.slot, d.time_ns, d.lost), (1, 0, 50 * MS, false));
        let d = r.next_due(80 * MS).unwrap();
        assert_eq!(
            (d.epoch, d.slot, d.epoch_ns, d.time_ns),
            (1, 1, 100 * MS, 75 * MS)
        );
        assert!(d.lost);
        assert_eq!(r.next_due(80 * MS), None);
    }

    #[test]
    fn a_restarted_reader_resumes_at_the_next_sweep() {
        let mut r = RoundRobin::new(tdma(4, None));
        // restarted at 9.095 s: not the 91 sweeps missed, the one of epoch 91 (9.1 s)
        r.catch_up(9_095 * MS);
        assert_eq!((r.epoch(), r.slot()), (91, 0));
        assert_eq!(r.time_ns(), 9_025 * MS);
        // on schedule, or less than a period behind: unchanged
        let mut r = RoundRobin::new(tdma(4, None));
        r.catch_up(0);
        assert_eq!((r.epoch(), r.slot()), (0, 0));
        r.catch_up(25 * MS); // 100 ms behind the first range, at -75 ms: a period, not more
        assert_eq!((r.epoch(), r.slot()), (0, 0));
        r.catch_up(26 * MS);
        assert_eq!((r.epoch(), r.slot()), (1, 0));
    }

    #[test]
    fn the_pipelines_tag_ranges_one_per_slot_whatever_the_launch_file_ranging() {
        let lf = LaunchFile::from_toml_str(
            r#"
            anchors = [ { id = 1, x = 0.0, y = 0.0 }, { id = 2, x = 10.0, y = 0.0 },
                        { id = 3, x = 10.0, y = 10.0 } ]
            start = { x = 1.0, y = 1.0 }
            goal = { x = 9.0, y = 8.0 }
            [noise]
            range_outage = { start = 1.0, duration = 0.5 }
            "#,
            "t.toml",
        )
        .expect("a valid launch file");
        assert_eq!(lf.rates.ranging, RangingMode::Simultaneous);
        let closed_loop = RangeSchedule::from_config(&lf);
        let tag = RangeSchedule::one_per_slot(&lf);
        assert_eq!(closed_loop.ranging(), RangingMode::Simultaneous);
        assert_eq!(tag.ranging(), RangingMode::Tdma);
        for s in [closed_loop, tag] {
            assert_eq!((s.m(), s.ts_ns()), (3, 100 * MS));
            assert_eq!(s.outage(), lf.noise.range_outage);
        }
        assert_eq!(tag.time_ns(1, 0), 50 * MS);
    }

    #[test]
    fn odometry_is_due_at_time_zero_then_every_period() {
        let mut o = OdometrySchedule::new(0.1);
        assert!(o.take(0));
        assert_eq!(o.due_ns(), 100 * MS);
        assert!(!o.take(5 * MS) && !o.take(95 * MS));
        assert!(o.take(100 * MS));
        // a truth a little late: still that period's sample, and the next on the grid
        assert!(!o.take(195 * MS));
        assert!(o.take(203 * MS));
        assert_eq!(o.due_ns(), 300 * MS);
    }

    #[test]
    fn a_reader_that_missed_periods_skips_them_instead_of_bursting() {
        let at = |due_ns: i64, stamp_ns: i64| {
            let mut o = OdometrySchedule::new(0.1);
            o.due_ns = due_ns;
            o.catch_up(stamp_ns);
            o.due_ns()
        };
        // on schedule: the sample due is still due
        assert_eq!(at(0, 0), 0);
        assert_eq!(at(100 * MS, 95 * MS), 100 * MS);
        assert_eq!(at(100 * MS, 103 * MS), 100 * MS);
        // restarted at 9.095 s, nothing taken since 0: the next is at 9.1 s (not at once,
        // 5 ms before it, and not the 90 periods missed)
        assert_eq!(at(0, 9_095 * MS), 9_100 * MS);
        // on a period end after missed ones: that one
        assert_eq!(at(100 * MS, 900 * MS), 900 * MS);
        assert_eq!(at(100 * MS, 200 * MS), 200 * MS);
    }
}
