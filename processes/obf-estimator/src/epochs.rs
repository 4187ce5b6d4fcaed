//! One epoch's inputs: the ranges of a sweep and the odometry since the previous epoch.
//!
//! Why a module of its own: the estimator process and `uwbnav evaluate` must cut the input
//! streams into epochs *the same way*, or an offline evaluation of a recording would not say
//! what the pipeline did with it. [`EpochCollector`] is that cutting, pure (no clock, no IPC):
//! the process feeds it the samples it receives and its deadline events, `uwbnav evaluate`
//! feeds it a recording's samples in publication order (as lockstep replay does), and both
//! run the estimator on the [`EpochInputs`] it hands back.
//!
//! A sweep is the set of [`UwbRange`]s with the same `epoch`; each carries its `slot` in the
//! sweep and the sweep's length `sweep_len`. The sweep is complete when every slot holds a
//! range and the odometry has caught up with the sweep's epoch time; a range of a later
//! epoch closes an incomplete sweep at once (a range was lost). The simulated reader ranges
//! anchor `j` of `m` in slot `j` of a sweep of `m`; the DWM1001 reader puts the ranges of
//! one `lec` line in slots `0..k`, `k` the ranges of the line it accepted; `uwbnav import`
//! numbers the ranges of each assembled sweep in order.
//!
//! A range is rejected (counted by the caller) when its anchor is not in the launch file
//! (unless `uwb.unknown_anchors = "device"`), its slot is outside its sweep or already
//! filled (a duplicate), its sweep length disagrees with its sweep's, it belongs to an epoch
//! already done (out of order), its sweep's time is before the previous sweep's (a clock that
//! went back), or its value is not a range: not finite, negative, above `estimator.max_range`,
//! a variance that is not positive, an anchor position that is not finite.
//!
//! An odometry sample is rejected when a value is not finite, its interval is negative, its
//! stamp is not after the previous sample's (a duplicate, or a clock that went back), or it is
//! a spike: faster than `estimator.max_odometry_speed` or turning faster than
//! `estimator.max_odometry_rate`.
//!
//! The odometry samples are the mean twist over their interval `dt`, ending at their stamp;
//! an epoch takes every sample up to its stamp and uses their `dt`-weighted mean twist over
//! the sum of their intervals.
//!
//! Time no odometry sample covered is [`Odometry::unobserved`]: a sample whose interval
//! starts more than [`ODOMETRY_GAP_NS`] after the previous sample's end (the samples between
//! were lost: the encoder-reader restarted, the board did not answer, the queue overflowed),
//! and, while the odometry is still missing (no later sample in) and overdue by half a period,
//! the time from the last sample's end beyond one more of its periods (its `dt`) to the
//! epoch. Each lost stretch counts once, in the epoch that first knows of it, or piece by
//! piece while it goes on (each epoch then also says how much of the stretch the earlier ones
//! took: [`Odometry::unobserved_before`]); a resumed estimator counts the stretch from the
//! estimate it resumed from ([`EpochCollector::resume_at`]).
//!
//! Without odometry (`estimator.odometry = "none"`) a sweep is complete when every slot holds
//! a range, odometry samples are refused, and an epoch's [`Odometry`] is the zero twist over
//! the time since the previous epoch (the estimators then know how much time passed, and
//! nothing else). A uwb deadline with no sweep then updates at the previous epoch's time, as
//! nothing tells how far time has gone.

use std::collections::VecDeque;

use nalgebra::Vector3;
use unicycle::Twist;
use uwbnav_types::samples::{UwbRange, WheelOdometry};
use uwbnav_types::{LaunchFile, MAX_ANCHORS, UnknownAnchors};

use crate::odometry::Odometry;
use crate::ranges::{Range, RangeSet};

/// "No sample received yet" in the seq fields (the samples' `NO_SEQ`).
pub const NO_SEQ: u64 = uwbnav_types::samples::NO_SEQ;

/// Odometry samples held while they wait for their epoch.
const ODOMETRY_QUEUE: usize = 64;

/// A stretch between odometry intervals up to this long is the clocks' rounding and jitter,
/// not lost samples, ns.
pub const ODOMETRY_GAP_NS: i64 = 1_000_000;

pub use crate::step::Trigger;

/// What the estimator is updated with, and what the pipeline says about it.
#[derive(Debug, Clone, Copy)]
pub struct EpochInputs {
    /// Why the epoch was closed.
    pub trigger: Trigger,
    /// Pipeline time of the update, ns: the sweep's epoch (or, on a uwb deadline, the later
    /// of it and the newest odometry).
    pub stamp_ns: i64,
    /// The sweep's ranges, each with its age before the stamp.
    pub ranges: RangeSet,
    /// The odometry since the previous epoch.
    pub odometry: Odometry,
    /// The sweep's index, when there was a sweep.
    pub epoch: Option<u64>,
    /// CLOCK_MONOTONIC acquisition of the newest range used, and that range's seq.
    pub newest: Option<(u64, u64)>,
    /// CLOCK_MONOTONIC acquisition of the oldest range used.
    pub oldest_origin_mono_ns: Option<u64>,
    /// Highest seq of each input received when the epoch was closed ([`NO_SEQ`]: none).
    pub last_range_seq: u64,
    /// See `last_range_seq`.
    pub last_odometry_seq: u64,
}

impl EpochInputs {
    /// Fresh ranges of the sweep.
    pub fn fresh(&self) -> usize {
        self.ranges.len()
    }

    /// The pipeline's bits of the estimate ([`crate::step::pipeline_flags`]).
    pub fn pipeline_flags(&self) -> u32 {
        crate::step::pipeline_flags(self.trigger, self.fresh(), &self.odometry)
    }
}

/// The highest of two seqs where [`NO_SEQ`] is below every seq.
fn max_seq(a: u64, b: u64) -> u64 {
    if a == NO_SEQ { b } else { a.max(b) }
}

/// Cuts the range and odometry streams into epochs (see the module documentation).
#[derive(Debug, Clone)]
pub struct EpochCollector {
    known: [u32; MAX_ANCHORS],
    n_known: usize,
    adopt_unknown: bool,
    max_range: f64,
    max_speed: f64,
    max_rate: f64,
    /// The epoch time of the last sweep closed.
    last_sweep_ns: i64,
    /// The sweep being collected: its epoch, its epoch time and its length.
    sweep: Option<(u64, i64, u32)>,
    slots: [Option<UwbRange>; MAX_ANCHORS],
    last_epoch_done: Option<u64>,
    odometry: VecDeque<WheelOdometry>,
    odo_stamp: i64,
    last_range_seq: u64,
    last_odo_seq: u64,
    /// The estimators use odometry: an epoch waits for it.
    uses_odometry: bool,
    /// The stamp of the previous epoch closed (`None` before the first).
    last_stamp_ns: Option<i64>,
    /// Where the odometry taken so far ends, ns (`None`: none taken yet), and the interval of
    /// its last sample: the next sample is expected to start there, within one period.
    odo_end: Option<(i64, i64)>,
    /// Of the stretch after `odo_end`, how much an epoch already counted as unobserved, ns.
    odo_charged: i64,
}

impl EpochCollector {
    /// A collector for the anchors of a launch file (and, with `uwb.unknown_anchors =
    /// "device"`, any other anchor at the position its ranges carry).
    pub fn new(lf: &LaunchFile) -> Self {
        let mut known = [0; MAX_ANCHORS];
        let n_known = lf.anchors.len().min(MAX_ANCHORS);
        for (k, a) in known.iter_mut().zip(&lf.anchors) {
            *k = a.id;
        }
        Self {
            known,
            n_known,
            adopt_unknown: lf.uwb.unknown_anchors == UnknownAnchors::Device,
            max_range: lf.estimator.max_range,
            max_speed: lf.estimator.max_odometry_speed,
            max_rate: lf.estimator.max_odometry_rate,
            last_sweep_ns: i64::MIN,
            sweep: None,
            slots: [None; MAX_ANCHORS],
            last_epoch_done: None,
            odometry: VecDeque::with_capacity(ODOMETRY_QUEUE),
            odo_stamp: i64::MIN,
            last_range_seq: NO_SEQ,
            last_odo_seq: NO_SEQ,
            uses_odometry: lf.uses_odometry(),
            last_stamp_ns: None,
            odo_end: None,
            odo_charged: 0,
        }
    }

    /// A collector taking over from an estimate of pipeline time `stamp_ns` (a restarted
    /// estimator resumes from it): the odometry is expected from that time on, and what
    /// arrives later than one period after it was not seen (the predecessor's last samples
    /// died with it).
    pub fn resume_at(&mut self, stamp_ns: i64) {
        self.last_stamp_ns = Some(stamp_ns);
        self.odo_end = Some((stamp_ns, 0));
        self.odo_charged = 0;
    }

    fn known(&self, id: u32) -> bool {
        self.adopt_unknown || self.known[..self.n_known].contains(&id)
    }

    /// Take a range. Returns whether it was accepted and, when it starts a new sweep before
    /// the current one was complete, the current one's inputs (to update with first: the
    /// range is not part of them).
    pub fn on_range(&mut self, r: UwbRange) -> (bool, Option<EpochInputs>) {
        self.last_range_seq = max_seq(self.last_range_seq, r.header.seq);
        let len = r.sweep_len as usize;
        if !self.known(r.anchor_id)
            || len == 0
            || len > MAX_ANCHORS
            || r.slot >= r.sweep_len
            || self.last_epoch_done.is_some_and(|e| r.epoch <= e)
            || !(r.range >= 0.0 && r.range <= self.max_range)
            || !(r.variance > 0.0 && r.variance.is_finite())
            || !r.anchor.iter().all(|c| c.is_finite())
            || r.epoch_ns < self.last_sweep_ns
        {
            return (false, None);
        }
        let mut closed = None;
        if let Some((e, e_ns, n)) = self.sweep {
            if r.epoch < e
                || (r.epoch == e && (r.sweep_len != n || self.slots[r.slot as usize].is_some()))
                || (r.epoch > e && r.epoch_ns < e_ns)
            {
                return (false, None);
            }
            if r.epoch != e {
                closed = Some(self.close(Trigger::NextSweep));
            }
        }
        if self.sweep.is_none() {
            self.sweep = Some((r.epoch, r.epoch_ns, r.sweep_len));
        }
        self.slots[r.slot as usize] = Some(r);
        (true, closed)
    }

    /// Queue an odometry sample; false when it is rejected (see the module documentation).
    pub fn on_odometry(&mut self, o: WheelOdometry) -> bool {
        self.last_odo_seq = max_seq(self.last_odo_seq, o.header.seq);
        if !(self.uses_odometry
            && o.v.abs() <= self.max_speed
            && o.omega.abs() <= self.max_rate
            && o.dt.is_finite()
            && o.dt >= 0.0
            && o.header.stamp_ns > self.odo_stamp)
        {
            return false;
        }
        if self.odometry.len() == ODOMETRY_QUEUE {
            self.odometry.pop_front();
        }
        self.odo_stamp = self.odo_stamp.max(o.header.stamp_ns);
        self.odometry.push_back(o);
        true
    }

    /// Fresh ranges of the sweep being collected.
    pub fn fresh(&self) -> usize {
        self.slots.iter().flatten().count()
    }

    /// Something arrived since the last epoch closed: a range of a sweep, or odometry not
    /// yet taken. A deadline with nothing new has nothing to estimate from.
    pub fn has_news(&self) -> bool {
        self.sweep.is_some() || !self.odometry.is_empty()
    }

    /// A sweep is being collected and every one of its slots holds a range.
    pub fn sweep_complete(&self) -> bool {
        self.sweep
            .is_some_and(|(_, _, n)| self.fresh() == n as usize)
    }

    /// The newest odometry stamp received (`i64::MIN` before the first).
    pub fn odometry_stamp(&self) -> i64 {
        self.odo_stamp
    }

    /// How far the inputs have brought pipeline time: the newest odometry stamp, or without
    /// odometry the previous epoch's stamp (`i64::MIN` before the first).
    pub fn input_stamp(&self) -> i64 {
        if self.uses_odometry {
            self.odo_stamp
        } else {
            self.last_stamp_ns.unwrap_or(i64::MIN)
        }
    }

    /// Highest seq of `uwb/range` received ([`NO_SEQ`] before the first).
    pub fn last_range_seq(&self) -> u64 {
        self.last_range_seq
    }

    /// Highest seq of `odom/wheel` received ([`NO_SEQ`] before the first).
    pub fn last_odometry_seq(&self) -> u64 {
        self.last_odo_seq
    }

    /// The complete sweep's inputs, once the odometry has caught up with its epoch.
    pub fn try_complete(&mut self) -> Option<EpochInputs> {
        match self.sweep {
            Some((_, epoch_ns, _))
                if self.sweep_complete() && (!self.uses_odometry || self.odo_stamp >= epoch_ns) =>
            {
                Some(self.close(Trigger::Complete))
            }
            _ => None,
        }
    }

    /// Close the epoch now with what there is (a deadline, or the next sweep) and start
    /// collecting the next one.
    pub fn close(&mut self, trigger: Trigger) -> EpochInputs {
        let stamp = match self.sweep {
            Some((_, epoch_ns, _)) if trigger != Trigger::UwbDeadline => epoch_ns,
            Some((_, epoch_ns, _)) => epoch_ns.max(self.input_stamp()),
            None => self.input_stamp(),
        };
        // pipeline time never goes backwards: a deadline with no sweep, after a sweep whose
        // epoch is later than the odometry, keeps the previous epoch's stamp
        let stamp = stamp.max(self.last_stamp_ns.unwrap_or(i64::MIN));
        // the odometry up to the stamp: mean twist over its intervals
        let (mut v_dt, mut w_dt, mut dt) = (0.0, 0.0, 0.0);
        let mut unobserved_ns = 0i64;
        // of the stretch charged, what earlier epochs already took
        let mut before_ns = 0i64;
        while let Some(o) = self.odometry.front() {
            if o.header.stamp_ns > stamp {
                break;
            }
            v_dt += o.v * o.dt;
            w_dt += o.omega * o.dt;
            dt += o.dt;
            let period = (o.dt * 1e9).round() as i64;
            if let Some((end, _)) = self.odo_end {
                let gap = o.header.stamp_ns - period - end;
                if gap > ODOMETRY_GAP_NS && gap > self.odo_charged {
                    unobserved_ns += gap - self.odo_charged;
                    before_ns = self.odo_charged;
                }
            }
            self.odo_end = Some((o.header.stamp_ns, period));
            self.odo_charged = 0;
            self.odometry.pop_front();
        }
        // the odometry still missing at the epoch: beyond one period after its last sample,
        // once it is half a period overdue (the odometry deadline's default tolerance: a
        // sample merely late, as a board read just after the tag's line is, is not lost), and
        // only while no later sample is in (it covers the time from that end on; a gap before
        // it is counted when it is taken). A sample of no interval, the first, tells no
        // period: wait for the next.
        if let Some((end, period)) = self.odo_end.filter(|&(_, period)| period > 0) {
            let open = stamp - end - period;
            if self.uses_odometry
                && self.odo_stamp <= stamp
                && open > ODOMETRY_GAP_NS.max(period / 2)
                && open > self.odo_charged
            {
                unobserved_ns += open - self.odo_charged;
                before_ns = self.odo_charged;
                self.odo_charged = open;
            }
        }
        let odometry = if !self.uses_odometry {
            // only the time that passed
            let gap = self
                .last_stamp_ns
                .map_or(0.0, |p| (stamp - p).max(0) as f64 * 1e-9);
            Odometry::new(Twist::ZERO, gap)
        } else if dt > 0.0 {
            Odometry::new(Twist::new(v_dt / dt, w_dt / dt), dt)
        } else {
            Odometry::new(Twist::ZERO, 0.0)
        }
        .with_unobserved(unobserved_ns as f64 * 1e-9, before_ns as f64 * 1e-9);
        self.last_stamp_ns = Some(stamp);
        let mut ranges = RangeSet::new();
        let (mut newest, mut oldest) = (None::<(u64, u64)>, None::<u64>);
        for r in self.slots.iter().flatten() {
            let mut range = Range::new(
                Vector3::new(r.anchor[0], r.anchor[1], r.anchor[2]),
                r.range,
                r.variance,
            );
            range.age = ((stamp - r.header.stamp_ns) as f64 * 1e-9).max(0.0);
            ranges.push(range);
            let o = r.header.origin_mono_ns;
            // ties (a DWM1001 line's ranges share their arrival): the last slot, as when
            // the same ranges are replayed one after another
            if newest.is_none_or(|(n, _)| o >= n) {
                newest = Some((o, r.header.seq));
            }
            oldest = Some(oldest.map_or(o, |x| x.min(o)));
        }
        let epoch = self.sweep.map(|(e, _, _)| e);
        if let Some((e, e_ns, _)) = self.sweep {
            self.last_epoch_done = Some(e);
            self.last_sweep_ns = e_ns;
        }
        self.sweep = None;
        self.slots = [None; MAX_ANCHORS];
        EpochInputs {
            trigger,
            stamp_ns: stamp,
            ranges,
            odometry,
            epoch,
            newest,
            oldest_origin_mono_ns: oldest,
            last_range_seq: self.last_range_seq,
            last_odometry_seq: self.last_odo_seq,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use uwbnav_types::samples::{Header, pose_flags};

    const LF: &str = r#"
        anchors = [
          { id = 1, x = 0.0, y = 0.0 },
          { id = 2, x = 10.0, y = 0.0 },
          { id = 3, x = 0.0, y = 10.0 },
        ]
        start = { x = 1.0, y = 1.0 }
        goal = { x = 9.0, y = 9.0 }
    "#;

    fn lf(extra: &str) -> LaunchFile {
        LaunchFile::from_toml_str(&format!("{LF}{extra}"), "t.toml").unwrap()
    }

    fn range(seq: u64, id: u32, epoch: u64, slot: u32, len: u32, stamp: i64) -> UwbRange {
        UwbRange {
            header: Header {
                seq,
                stamp_ns: stamp,
                origin_mono_ns: 1000 + seq,
                ..Header::default()
            },
            anchor_id: id,
            quality: 0,
            anchor: [id as f64, 0.0, 0.0],
            range: 5.0,
            variance: 0.01,
            epoch_ns: epoch as i64 * 100,
            epoch,
            slot,
            sweep_len: len,
        }
    }

    fn odo(seq: u64, stamp: i64, v: f64, dt: f64) -> WheelOdometry {
        WheelOdometry {
            header: Header {
                seq,
                stamp_ns: stamp,
                ..Header::default()
            },
            v,
            omega: 0.0,
            dt,
        }
    }

    #[test]
    fn a_complete_sweep_waits_for_its_odometry() {
        let mut c = EpochCollector::new(&lf(""));
        for (k, id) in [1, 2, 3].into_iter().enumerate() {
            let (ok, closed) = c.on_range(range(k as u64, id, 1, k as u32, 3, 50 + 25 * k as i64));
            assert!(ok && closed.is_none());
            assert!(c.try_complete().is_none(), "no odometry yet");
        }
        assert!(c.sweep_complete());
        assert!(c.on_odometry(odo(0, 50, 1.0, 0.05)));
        assert!(c.on_odometry(odo(1, 100, 3.0, 0.05)));
        let e = c.try_complete().unwrap();
        assert_eq!(
            (e.trigger, e.stamp_ns, e.epoch, e.fresh()),
            (Trigger::Complete, 100, Some(1), 3)
        );
        assert!((e.odometry.twist.v - 2.0).abs() < 1e-12 && (e.odometry.dt - 0.1).abs() < 1e-12);
        let ages: Vec<f64> = e.ranges.as_slice().iter().map(|r| r.age).collect();
        assert_eq!(ages, vec![50.0 * 1e-9, 25.0 * 1e-9, 0.0]);
        assert_eq!(e.newest, Some((1002, 2)));
        assert_eq!(e.oldest_origin_mono_ns, Some(1000));
        assert_eq!(e.pipeline_flags(), 0);
        // a range of that epoch again is late
        assert!(!c.on_range(range(3, 1, 1, 0, 3, 110)).0);
    }

    #[test]
    fn a_deadline_after_a_later_sweep_never_stamps_back_in_time() {
        // the sweep's epoch (100) is later than the odometry (90); then everything stops
        // (robot-sim SIGSTOPped) and the uwb deadline fires again and again
        let mut c = EpochCollector::new(&lf(""));
        assert!(c.on_odometry(odo(0, 90, 0.5, 0.1)));
        for (k, id) in [1, 2, 3].into_iter().enumerate() {
            c.on_range(range(k as u64, id, 1, k as u32, 3, 50 + 25 * k as i64));
        }
        let e = c.close(Trigger::UwbDeadline);
        assert_eq!(e.stamp_ns, 100);
        assert!(!c.has_news(), "everything was taken");
        let again = c.close(Trigger::UwbDeadline);
        assert_eq!(again.stamp_ns, 100, "not the odometry's 90");
        assert!(c.on_odometry(odo(1, 190, 0.5, 0.1)));
        assert!(c.has_news());
    }

    #[test]
    fn a_sweep_of_any_length_up_to_max_anchors() {
        let mut c = EpochCollector::new(&lf(""));
        c.on_odometry(odo(0, 1000, 0.0, 0.1));
        // a line of the DWM1001 that brought two of the three anchors
        assert!(c.on_range(range(0, 3, 7, 0, 2, 700)).0);
        assert!(c.try_complete().is_none());
        assert!(c.on_range(range(1, 1, 7, 1, 2, 700)).0);
        let e = c.try_complete().unwrap();
        assert_eq!(e.fresh(), 2);
        assert_ne!(e.pipeline_flags() & pose_flags::DEGRADED, 0);
    }

    #[test]
    fn the_next_sweep_closes_an_incomplete_one_first() {
        let mut c = EpochCollector::new(&lf(""));
        assert!(c.on_range(range(0, 1, 1, 0, 3, 50)).0);
        assert!(c.on_range(range(1, 2, 1, 1, 3, 75)).0);
        let (ok, closed) = c.on_range(range(2, 1, 2, 0, 3, 150));
        let e = closed.unwrap();
        assert!(ok);
        assert_eq!(
            (e.trigger, e.epoch, e.fresh(), e.stamp_ns),
            (Trigger::NextSweep, Some(1), 2, 100)
        );
        assert_eq!(e.last_range_seq, 2, "the closing range was received");
        assert_ne!(e.pipeline_flags() & pose_flags::UWB_DEADLINE, 0);
        assert_eq!(c.fresh(), 1);
    }

    #[test]
    fn bad_ranges_are_rejected() {
        let mut c = EpochCollector::new(&lf(""));
        assert!(!c.on_range(range(0, 9, 1, 0, 3, 0)).0, "unknown anchor");
        assert!(
            !c.on_range(range(1, 1, 1, 3, 3, 0)).0,
            "slot outside the sweep"
        );
        assert!(!c.on_range(range(2, 1, 1, 0, 0, 0)).0, "empty sweep");
        assert!(
            !c.on_range(range(3, 1, 1, 0, 17, 0)).0,
            "longer than MAX_ANCHORS"
        );
        let mut nan = range(4, 1, 1, 0, 3, 0);
        nan.range = f64::NAN;
        assert!(!c.on_range(nan).0);
        assert!(c.on_range(range(5, 1, 1, 0, 3, 0)).0);
        assert!(
            !c.on_range(range(6, 2, 1, 1, 4, 0)).0,
            "disagrees with its sweep's length"
        );
        assert!(!c.on_range(range(7, 2, 0, 1, 3, 0)).0, "an older epoch");
        assert_eq!(c.last_range_seq(), 7);
        assert!(!c.on_odometry(odo(0, 0, f64::INFINITY, 0.1)));
        assert!(!c.on_odometry(odo(1, 0, 0.0, -0.1)));
        assert_eq!(c.last_odometry_seq(), 1);
        // with unknown_anchors = "device", any anchor id is taken
        let mut c = EpochCollector::new(&lf("[uwb]\nunknown_anchors = \"device\"\n"));
        assert!(c.on_range(range(0, 9, 1, 0, 3, 0)).0);
    }

    #[test]
    fn values_that_are_not_ranges_are_rejected() {
        let mut c = EpochCollector::new(&lf("[estimator]\nmax_range = 50.0\n"));
        let with = |f: &dyn Fn(&mut UwbRange)| {
            let mut r = range(0, 1, 1, 0, 3, 0);
            f(&mut r);
            r
        };
        assert!(!c.on_range(with(&|r| r.range = -0.5)).0, "negative");
        assert!(!c.on_range(with(&|r| r.range = 50.5)).0, "above max_range");
        assert!(!c.on_range(with(&|r| r.range = f64::INFINITY)).0);
        assert!(!c.on_range(with(&|r| r.variance = 0.0)).0, "zero variance");
        assert!(!c.on_range(with(&|r| r.variance = f64::NAN)).0);
        assert!(!c.on_range(with(&|r| r.anchor[2] = f64::NAN)).0, "anchor");
        assert!(c.on_range(with(&|r| r.range = 49.0)).0);
        assert_eq!(c.fresh(), 1);
    }

    #[test]
    fn duplicates_and_clocks_that_go_back_are_rejected() {
        let mut c = EpochCollector::new(&lf(""));
        // ranges of sweep `epoch` stamped with the sweep's time `t`
        let at = |seq, id, epoch, slot, t| {
            let mut r = range(seq, id, epoch, slot, 3, t);
            r.epoch_ns = t;
            r
        };
        assert!(c.on_range(at(0, 1, 5, 0, 1000)).0);
        assert!(!c.on_range(at(1, 1, 5, 0, 1000)).0, "slot 0 again");
        assert!(c.on_range(at(2, 2, 5, 1, 1000)).0);
        // a later sweep that claims an earlier time neither closes this one nor starts
        assert!(!c.on_range(at(3, 1, 6, 0, 900)).0);
        assert_eq!(c.fresh(), 2);
        assert!(c.on_range(at(4, 3, 5, 2, 1000)).0);
        assert!(c.on_odometry(odo(0, 1000, 0.5, 0.1)));
        assert!(c.try_complete().is_some());
        // the next sweep may not be older than the one closed either
        assert!(!c.on_range(at(5, 1, 7, 0, 999)).0);
        assert!(c.on_range(at(6, 1, 7, 0, 1100)).0);
        // odometry: a repeated sample, one stamped before its predecessor
        assert!(!c.on_odometry(odo(0, 1000, 0.5, 0.1)), "duplicate");
        assert!(!c.on_odometry(odo(1, 950, 0.5, 0.1)), "backwards");
        assert!(c.on_odometry(odo(2, 1100, 0.5, 0.1)));
    }

    #[test]
    fn odometry_spikes_are_rejected() {
        let mut c = EpochCollector::new(&lf(
            "[estimator]\nmax_odometry_speed = 2.0\nmax_odometry_rate = 4.0\n",
        ));
        assert!(!c.on_odometry(odo(0, 100, 2.5, 0.1)), "too fast");
        assert!(!c.on_odometry(odo(1, 100, -2.5, 0.1)), "too fast backwards");
        let mut turn = odo(2, 100, 0.5, 0.1);
        turn.omega = -4.5;
        assert!(!c.on_odometry(turn), "turning too fast");
        assert!(!c.on_odometry(odo(3, 100, f64::NAN, 0.1)));
        assert!(c.on_odometry(odo(4, 100, 2.0, 0.1)));
        assert_eq!(c.odometry_stamp(), 100);
    }

    #[test]
    fn without_odometry_a_complete_sweep_closes_at_once_with_the_time_passed() {
        let mut c = EpochCollector::new(&lf("[estimator]\nodometry = \"none\"\n"));
        for (k, id) in [1, 2, 3].into_iter().enumerate() {
            assert!(c.on_range(range(k as u64, id, 1, k as u32, 3, 100)).0);
        }
        let e = c.try_complete().expect("no odometry to wait for");
        assert_eq!((e.trigger, e.stamp_ns), (Trigger::Complete, 100));
        assert_eq!(e.odometry, Odometry::new(Twist::ZERO, 0.0));
        // odometry is refused: nothing publishes it, and a stray sample must not count
        assert!(!c.on_odometry(odo(0, 150, 1.0, 0.05)));
        for (k, id) in [1, 2, 3].into_iter().enumerate() {
            assert!(c.on_range(range(3 + k as u64, id, 4, k as u32, 3, 400)).0);
        }
        let e = c.try_complete().unwrap();
        assert_eq!(e.stamp_ns, 400);
        assert_eq!(e.odometry.twist, Twist::ZERO);
        assert!((e.odometry.dt - 300e-9).abs() < 1e-18);
        assert_eq!(c.input_stamp(), 400);
        // a deadline with nothing: at the previous epoch, no time known to have passed
        let e = c.close(Trigger::UwbDeadline);
        assert_eq!((e.epoch, e.fresh(), e.stamp_ns), (None, 0, 400));
        assert_eq!(e.odometry.dt, 0.0);
    }

    #[test]
    fn a_deadline_closes_with_what_there_is() {
        let mut c = EpochCollector::new(&lf(""));
        c.on_odometry(odo(0, 300, 0.5, 0.1));
        let e = c.close(Trigger::UwbDeadline);
        assert_eq!((e.epoch, e.fresh(), e.stamp_ns), (None, 0, 300));
        assert!((e.odometry.twist.v - 0.5).abs() < 1e-12);
        c.on_range(range(0, 1, 4, 0, 3, 350));
        c.on_odometry(odo(1, 500, 0.5, 0.1));
        let e = c.close(Trigger::UwbDeadline);
        assert_eq!((e.epoch, e.fresh(), e.stamp_ns), (Some(4), 1, 500));
        assert_eq!(e.ranges.as_slice()[0].age, 150.0 * 1e-9);
    }

    const MS: i64 = 1_000_000;

    /// Epochs of three ranges every 100 ms at +50 ms, odometry of 100 ms intervals ending at
    /// every 100 ms, sample `k` (ending at `k` · 100 ms) delivered unless `lost(k)`. Each
    /// epoch is closed complete, or at its odometry deadline. Returns each epoch's
    /// unobserved time, s.
    fn unobserved_of(
        lost: impl Fn(i64) -> bool,
        epochs: std::ops::Range<i64>,
        resume: Option<i64>,
    ) -> Vec<f64> {
        let mut c = EpochCollector::new(&lf(""));
        if let Some(t) = resume {
            c.resume_at(t);
        }
        let (mut k, mut seq) = (epochs.start + 1, 0);
        let mut out = Vec::new();
        for e in epochs {
            let t = e * 100 * MS + 50 * MS;
            while k * 100 * MS <= t {
                if !lost(k) {
                    assert!(c.on_odometry(odo(seq, k * 100 * MS, 1.0, 0.1)));
                }
                (k, seq) = (k + 1, seq + 1);
            }
            for (slot, id) in [1, 2, 3].into_iter().enumerate() {
                let r = UwbRange {
                    epoch_ns: t,
                    ..range(seq, id, e as u64, slot as u32, 3, t)
                };
                assert!(c.on_range(r).0);
                seq += 1;
            }
            let inputs = c
                .try_complete()
                .unwrap_or_else(|| c.close(Trigger::OdometryDeadline));
            out.push(inputs.odometry.unobserved);
        }
        out
    }

    #[test]
    fn complete_odometry_leaves_nothing_unobserved() {
        let u = unobserved_of(|_| false, 0..30, None);
        assert!(u.iter().all(|&u| u == 0.0), "{u:?}");
    }

    #[test]
    fn a_lost_stretch_of_odometry_is_unobserved_once_from_the_epoch_that_misses_it() {
        // samples 6..=12 lost: the robot was not seen from 0.5 s to 1.2 s
        let u = unobserved_of(|k| (6..=12).contains(&k), 0..30, None);
        let total: f64 = u.iter().sum();
        assert!((total - 0.7).abs() < 1e-9, "{total}: {u:?}");
        // counted once the odometry is overdue by half a period beyond its period: not at
        // the epoch at 0.65 s (the sample ending at 0.6 s is 50 ms late), from the one at
        // 0.75 s on (all of the time beyond the last sample's period), and at each epoch after
        assert!(u[..7].iter().all(|&u| u == 0.0), "{u:?}");
        assert!(
            (u[7] - 0.15).abs() < 1e-9 && (u[8] - 0.1).abs() < 1e-9,
            "{u:?}"
        );
        assert!(u[14..].iter().all(|&u| u == 0.0), "{u:?}");
        // a single lost sample is a stretch too
        let u = unobserved_of(|k| k == 9, 0..30, None);
        assert!((u.iter().sum::<f64>() - 0.1).abs() < 1e-9, "{u:?}");
    }

    #[test]
    fn a_resumed_collector_counts_the_odometry_its_predecessor_died_with() {
        // resumed from an estimate at 1.0 s; the first sample it gets ends at 1.6 s
        let u = unobserved_of(|k| k < 16, 10..30, Some(1_000 * MS));
        assert!((u.iter().sum::<f64>() - 0.5).abs() < 1e-9, "{u:?}");
        // a resumed collector whose odometry goes on at once sees nothing lost
        let u = unobserved_of(|_| false, 10..30, Some(1_000 * MS));
        assert!(u.iter().all(|&u| u == 0.0), "{u:?}");
    }
}
