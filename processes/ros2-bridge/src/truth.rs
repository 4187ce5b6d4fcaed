//! A simulator's ground truth at the simulated tag's instants.
//!
//! Why: the simulated tag (the uwb-reader, source `sim`) ranges anchor `j` of `m` at the
//! instant of its slot, `epoch · Ts − (m − 1 − j) · slot`, from the first truth sample stamped
//! at or after that instant; robot-sim publishes its truth at exactly those instants. A ROS 2
//! simulator publishes `/ground_truth` at its own rate and phase (Gazebo's odometry plugin at
//! 50 Hz, say), so a slot would wait up to a whole truth period for its range, and the
//! estimator's deadline would close the sweep without it. [`TruthAtSlots`] keeps the newest
//! truth and gives it at each slot instant, moved along the unicycle by its own twist over the
//! few milliseconds between its stamp and the slot (exact for a constant twist, and a truth
//! period is a few tens of ms). A truth older than [`MAX_TRUTH_AGE_NS`] is not given: a
//! simulator that stopped is not extrapolated, and the tag's truth deadline says so.

use unicycle::{Pose, Twist, step};

/// The newest truth is given no more than this long after its stamp, ns.
pub const MAX_TRUTH_AGE_NS: i64 = 250_000_000;

/// The simulated tag's slot instant at or before `t_ns` (pipeline time, ns): slot `j` of `m`
/// of the epoch `e` is at `e · ts − (m − 1 − j) · slot`, the uwb-reader's schedule.
pub fn slot_at_or_before(t_ns: i64, ts_ns: i64, slot_ns: i64, m: usize) -> i64 {
    let m = m.max(1) as i64;
    let e = t_ns.div_euclid(ts_ns) + 1;
    // the slots of epoch e, latest first; epoch e - 1's last slot (its epoch instant) is at
    // or before t_ns
    (0..m)
        .map(|k| e * ts_ns - k * slot_ns)
        .find(|s| *s <= t_ns)
        .unwrap_or((e - 1) * ts_ns)
}

/// One truth given at a slot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthAt {
    /// The slot instant (pipeline time, ns).
    pub at_ns: i64,
    /// The pose at the slot.
    pub pose: Pose,
    /// The twist the truth carried.
    pub twist: Twist,
    /// Time since the previous slot given, s (0 for the first).
    pub dt: f64,
}

/// The newest truth, given at the tag's slots.
#[derive(Debug, Clone)]
pub struct TruthAtSlots {
    ts_ns: i64,
    slot_ns: i64,
    m: usize,
    newest: Option<(i64, Pose, Twist)>,
    last_given: Option<i64>,
}

impl TruthAtSlots {
    /// For a tag of `m` anchors ranging one per `slot` s, a sweep per `ts` s.
    pub fn new(ts: f64, slot: f64, m: usize) -> Self {
        Self {
            ts_ns: (ts * 1e9).round() as i64,
            slot_ns: (slot * 1e9).round() as i64,
            m,
            newest: None,
            last_given: None,
        }
    }

    /// A truth sample stamped `stamp_ns` (pipeline time).
    pub fn take(&mut self, stamp_ns: i64, pose: Pose, twist: Twist) {
        if self.newest.is_none_or(|(t, _, _)| stamp_ns > t) {
            self.newest = Some((stamp_ns, pose, twist));
        }
    }

    /// The truth at the newest slot due by `now_ns` that was not given yet (slots missed in
    /// between are not given: the tag ranges them from the one given, as it does after a
    /// pause); none when no slot is due or the newest truth is too old.
    pub fn due(&mut self, now_ns: i64) -> Option<TruthAt> {
        let slot = slot_at_or_before(now_ns, self.ts_ns, self.slot_ns, self.m);
        if self.last_given.is_some_and(|g| slot <= g) {
            return None;
        }
        let (t, pose, twist) = self.newest?;
        if slot - t > MAX_TRUTH_AGE_NS {
            return None;
        }
        let dt = self.last_given.map_or(0.0, |g| (slot - g) as f64 * 1e-9);
        self.last_given = Some(slot);
        Some(TruthAt {
            at_ns: slot,
            pose: step(pose, twist, (slot - t) as f64 * 1e-9),
            twist,
            dt,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: i64 = 1_000_000;

    #[test]
    fn the_slots_are_the_uwb_readers() {
        // 4 anchors, 25 ms slots, Ts = 100 ms: every 25 ms
        for (t, s) in [(0, 0), (24, 0), (25, 25), (99, 75), (100, 100), (-1, -25)] {
            assert_eq!(
                slot_at_or_before(t * MS, 100 * MS, 25 * MS, 4),
                s * MS,
                "t {t}"
            );
        }
        // 3 anchors, 25 ms slots: 50, 75, 100, then 150 (nothing between 100 and 150)
        for (t, s) in [
            (49, 0),
            (50, 50),
            (80, 75),
            (100, 100),
            (149, 100),
            (150, 150),
        ] {
            assert_eq!(
                slot_at_or_before(t * MS, 100 * MS, 25 * MS, 3),
                s * MS,
                "t {t}"
            );
        }
    }

    #[test]
    fn a_truth_is_given_once_per_slot_moved_to_the_slot_by_its_twist() {
        let mut r = TruthAtSlots::new(0.1, 0.025, 4);
        assert_eq!(r.due(10 * MS), None, "no truth yet");
        let twist = Twist::new(1.0, 0.0);
        r.take(20 * MS, Pose::new(1.0, 2.0, 0.0), twist);
        let a = r.due(26 * MS).unwrap();
        assert_eq!(a.at_ns, 25 * MS);
        assert!((a.pose.x - 1.005).abs() < 1e-12 && a.pose.y == 2.0, "{a:?}");
        assert_eq!(a.dt, 0.0);
        assert_eq!(r.due(40 * MS), None, "the slot at 25 ms was given");
        // a truth newer than the slot moves back to it
        r.take(60 * MS, Pose::new(2.0, 2.0, 0.0), twist);
        let b = r.due(55 * MS).unwrap();
        assert_eq!(b.at_ns, 50 * MS);
        assert!((b.pose.x - 1.99).abs() < 1e-12, "{b:?}");
        assert!((b.dt - 0.025).abs() < 1e-12);
        // slots missed in a pause: only the newest
        let c = r.due(130 * MS).unwrap();
        assert_eq!(c.at_ns, 125 * MS);
        assert!((c.dt - 0.075).abs() < 1e-12);
    }

    #[test]
    fn a_turning_truth_follows_the_arc() {
        let mut r = TruthAtSlots::new(0.1, 0.025, 4);
        r.take(0, Pose::new(0.0, 0.0, 0.0), Twist::new(1.0, 2.0));
        let a = r.due(25 * MS).unwrap();
        // the arc of radius 0.5 m over 50 mrad of heading
        let th: f64 = 0.05;
        assert!((a.pose.x - 0.5 * th.sin()).abs() < 1e-12, "{a:?}");
        assert!((a.pose.y - 0.5 * (1.0 - th.cos())).abs() < 1e-12, "{a:?}");
        assert!((a.pose.theta - th).abs() < 1e-12);
    }

    #[test]
    fn an_old_truth_is_not_extrapolated_and_an_older_sample_is_ignored() {
        let mut r = TruthAtSlots::new(0.1, 0.025, 4);
        r.take(0, Pose::new(0.0, 0.0, 0.0), Twist::new(0.5, 0.0));
        assert!(r.due(250 * MS).is_some());
        assert_eq!(r.due(300 * MS), None, "275 ms old");
        r.take(290 * MS, Pose::new(1.0, 0.0, 0.0), Twist::default());
        r.take(280 * MS, Pose::new(9.0, 9.0, 0.0), Twist::default());
        let a = r.due(300 * MS).unwrap();
        assert_eq!((a.pose.x, a.pose.y), (1.0, 0.0));
    }
}
