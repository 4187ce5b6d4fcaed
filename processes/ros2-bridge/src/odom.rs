//! The robot's own odometry (`nav_msgs/Odometry` on `/odom`) as the pipeline's wheel odometry.
//!
//! A ROS 2 base publishes its odometry at its own rate (often 20-100 Hz), each message the
//! pose of `base_link` in `odom` and the measured twist in `base_link`. The estimator wants
//! one `odom/wheel` a period, as the encoder-reader gives it: the mean (v, ω) over the period
//! that ends at the tag's epoch, and its length. [`OdomInput`] takes each message, refuses what
//! must never become odometry, and keeps the twists of the accepted ones over the intervals
//! between their stamps (the twist a message carries is taken over the interval that ends at
//! it). [`OdomInput::period_to`] gives the mean up to an instant, splitting the interval that
//! holds it, and keeps the rest for the next period. [`EpochCuts`] says when: at each epoch of
//! the tag's sweeps once the odometry has reached it (the estimator closes a sweep as soon as
//! it has odometry to its epoch, so no sweep waits for more than the message past it), and
//! every Ts on its own when no sweep comes.

use std::collections::VecDeque;
use std::fmt;

/// Poses kept for [`OdomInput::pose_at`]: two seconds at 50 Hz.
const RECENT: usize = 100;
/// Intervals kept until a period takes them: five seconds at 50 Hz (periods are Ts long; the
/// oldest go first, and the period then covers less time than it spans).
const SEGMENTS: usize = 256;

/// One interval between two accepted messages and the twist the later one carried: start,
/// end (ROS time, ns), v, ω.
type Segment = (i64, i64, f64, f64);

/// One `nav_msgs/Odometry`, as far as the bridge uses it.
#[derive(Debug, Clone, PartialEq)]
pub struct OdomSample {
    /// Its header's stamp, ns since the UNIX epoch (ROS time).
    pub stamp_ns: i64,
    /// Its header's frame (the odometry frame).
    pub frame_id: String,
    /// Its moving frame (the robot's base).
    pub child_frame_id: String,
    /// The base's pose in the odometry frame: x, y (m), yaw (rad).
    pub pose: (f64, f64, f64),
    /// The measured forward speed, m/s, and turn rate, rad/s.
    pub twist: (f64, f64),
}

/// Why a message was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum OdomRefused {
    /// A field is NaN or infinite.
    NotFinite,
    /// Its twist implies a wheel faster than `robot.max_wheel_speed`, m/s.
    TooFast(f64),
    /// Its frames are not the launch file's: (frame_id, child_frame_id).
    WrongFrame(String, String),
    /// Its stamp is not after the last accepted one.
    Backwards,
    /// Its stamp lies this far from ROS time now, s.
    FarFromNow(f64),
    /// It came less than [`MIN_INTERVAL_NS`] after the last accepted one: a burst.
    Burst,
}

impl fmt::Display for OdomRefused {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotFinite => write!(f, "a NaN or infinite field"),
            Self::TooFast(s) => write!(f, "a wheel at {s:.2} m/s, beyond robot.max_wheel_speed"),
            Self::WrongFrame(a, b) => write!(f, "frames {a:?} -> {b:?}, not the launch file's"),
            Self::Backwards => write!(f, "a stamp not after the previous one"),
            Self::FarFromNow(s) => write!(f, "a stamp {s:.2} s away from ROS time now"),
            Self::Burst => write!(f, "less than 1 ms after the previous one (a burst)"),
        }
    }
}

/// Odometry faster than 1 kHz is a burst (no base publishes so fast).
pub const MIN_INTERVAL_NS: i64 = 1_000_000;

/// A longer silence between two messages is a publisher that vanished (or stalled) and came
/// back: the interval is not taken as measured, ns (a base publishes at 10 Hz or faster).
pub const MAX_INTERVAL_NS: i64 = 500_000_000;

/// The odometry input: validation and the period's mean.
#[derive(Debug, Clone)]
pub struct OdomInput {
    odom_frame: String,
    base_frame: String,
    max_wheel_speed: f64,
    half_base: f64,
    max_skew_ns: Option<i64>,
    last_stamp_ns: Option<i64>,
    latest_pose: Option<(i64, (f64, f64, f64))>,
    recent: VecDeque<(i64, (f64, f64, f64))>,
    silences: u64,
    segments: VecDeque<Segment>,
}

impl OdomInput {
    /// For messages in `odom_frame` of `base_frame`, wheels `wheel_base` apart turning at
    /// most `max_wheel_speed`, stamped within `max_skew_s` of ROS time now (none: any stamp,
    /// for a simulator's time).
    pub fn new(
        odom_frame: &str,
        base_frame: &str,
        max_wheel_speed: f64,
        wheel_base: f64,
        max_skew_s: Option<f64>,
    ) -> Self {
        Self {
            odom_frame: odom_frame.to_string(),
            base_frame: base_frame.to_string(),
            max_wheel_speed,
            half_base: 0.5 * wheel_base,
            max_skew_ns: max_skew_s.map(|s| (s * 1e9) as i64),
            last_stamp_ns: None,
            latest_pose: None,
            recent: VecDeque::with_capacity(RECENT),
            silences: 0,
            segments: VecDeque::with_capacity(SEGMENTS),
        }
    }

    /// Take one message, received when ROS time was `now_ns`.
    pub fn take(&mut self, s: &OdomSample, now_ns: i64) -> Result<(), OdomRefused> {
        let (x, y, yaw) = s.pose;
        let (v, omega) = s.twist;
        if ![x, y, yaw, v, omega].iter().all(|f| f.is_finite()) {
            return Err(OdomRefused::NotFinite);
        }
        let wheel = v.abs() + omega.abs() * self.half_base;
        if wheel > self.max_wheel_speed {
            return Err(OdomRefused::TooFast(wheel));
        }
        if s.frame_id != self.odom_frame || s.child_frame_id != self.base_frame {
            return Err(OdomRefused::WrongFrame(
                s.frame_id.clone(),
                s.child_frame_id.clone(),
            ));
        }
        if let Some(max) = self.max_skew_ns {
            let skew = s.stamp_ns.saturating_sub(now_ns);
            if skew.abs() > max {
                return Err(OdomRefused::FarFromNow(skew as f64 * 1e-9));
            }
        }
        if let Some(last) = self.last_stamp_ns {
            let gap = s.stamp_ns.saturating_sub(last);
            if gap <= 0 {
                return Err(OdomRefused::Backwards);
            }
            if gap < MIN_INTERVAL_NS {
                return Err(OdomRefused::Burst);
            }
            // after a silence the message is a new start: its twist says nothing of the
            // whole gap (the estimator sees the gap as unobserved motion)
            if gap <= MAX_INTERVAL_NS {
                if self.segments.len() == SEGMENTS {
                    self.segments.pop_front();
                }
                self.segments.push_back((last, s.stamp_ns, v, omega));
            } else {
                self.silences += 1;
            }
        }
        self.last_stamp_ns = Some(s.stamp_ns);
        self.latest_pose = Some((s.stamp_ns, s.pose));
        if self.recent.len() == RECENT {
            self.recent.pop_front();
        }
        self.recent.push_back((s.stamp_ns, s.pose));
        Ok(())
    }

    /// The mean (v, ω) and the length (s) of the time the accepted messages covered up to
    /// `until_ns` (ROS time) since the last period, the interval holding `until_ns` split
    /// there (its rest starts the next period); none when they covered nothing.
    pub fn period_to(&mut self, until_ns: i64) -> Option<(f64, f64, f64)> {
        let (mut v_dt, mut omega_dt, mut dt) = (0.0, 0.0, 0.0);
        while let Some(seg) = self.segments.front_mut() {
            let (t0, t1, v, omega) = *seg;
            if t0 >= until_ns {
                break;
            }
            let end = t1.min(until_ns);
            let d = (end - t0) as f64 * 1e-9;
            v_dt += v * d;
            omega_dt += omega * d;
            dt += d;
            if t1 > until_ns {
                seg.0 = until_ns;
                break;
            }
            self.segments.pop_front();
        }
        (dt > 0.0).then(|| (v_dt / dt, omega_dt / dt, dt))
    }

    /// [`OdomInput::period_to`] the newest message: everything taken so far.
    pub fn period(&mut self) -> Option<(f64, f64, f64)> {
        self.period_to(i64::MAX)
    }

    /// The newest accepted pose in the odometry frame, with its stamp.
    pub fn latest_pose(&self) -> Option<(i64, (f64, f64, f64))> {
        self.latest_pose
    }

    /// The accepted pose stamped nearest to `stamp_ns` among the recent ones (none yet).
    pub fn pose_at(&self, stamp_ns: i64) -> Option<(f64, f64, f64)> {
        self.recent
            .iter()
            .min_by_key(|(t, _)| t.abs_diff(stamp_ns))
            .map(|&(_, p)| p)
    }

    /// The silences longer than [`MAX_INTERVAL_NS`] so far (a publisher that vanished and
    /// came back), none of which was taken as motion.
    pub fn silences(&self) -> u64 {
        self.silences
    }
}

/// Epochs kept until the odometry reaches them (a second of sweeps at Ts = 0.1 s).
const KNOWN: usize = 10;

/// When the odometry is cut into periods: at the tag's epochs (pipeline time, ns), each once
/// the odometry has reached it; without sweeps, every Ts after the last cut once the odometry
/// is a fifth of a period past it (a silent tag, or none yet: the estimator then dead-reckons
/// on the odometry alone).
#[derive(Debug, Clone)]
pub struct EpochCuts {
    ts_ns: i64,
    /// The last cut, or where the odometry started (no cut yet).
    last: Option<i64>,
    /// Epochs announced by the tag's sweeps after the last cut, ascending.
    known: VecDeque<i64>,
}

impl EpochCuts {
    /// For sweeps `ts_ns` apart.
    pub fn new(ts_ns: i64) -> Self {
        Self {
            ts_ns: ts_ns.max(1),
            last: None,
            known: VecDeque::with_capacity(KNOWN),
        }
    }

    /// A sweep's epoch (each range carries its sweep's: the first range announces it a
    /// sweep early).
    pub fn epoch(&mut self, epoch_ns: i64) {
        if self.last.is_some_and(|l| epoch_ns <= l) || self.known.contains(&epoch_ns) {
            return;
        }
        if self.known.len() == KNOWN {
            self.known.pop_front();
        }
        let at = self.known.partition_point(|&e| e < epoch_ns);
        self.known.insert(at, epoch_ns);
    }

    /// The next cut now that the odometry reaches `odom_to_ns` (pipeline time), if one is
    /// due; call until none.
    pub fn due(&mut self, odom_to_ns: i64) -> Option<i64> {
        let Some(last) = self.last else {
            // the odometry's start: the first period begins there
            self.last = Some(odom_to_ns);
            return None;
        };
        let cut = match self.known.front() {
            Some(&e) if e <= odom_to_ns => {
                self.known.pop_front();
                e
            }
            // a sweep is announced and not reached yet: wait for it, unless it is more
            // than a period and a fifth away from the last cut
            Some(&e) if e <= last + self.ts_ns + self.ts_ns / 5 => return None,
            _ if odom_to_ns >= last + self.ts_ns + self.ts_ns / 5 => last + self.ts_ns,
            _ => return None,
        };
        self.last = Some(cut);
        Some(cut)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: i64 = 1_000_000;

    fn sample(t_ms: i64, v: f64, omega: f64) -> OdomSample {
        OdomSample {
            stamp_ns: 1_766_545_200_000 * MS + t_ms * MS,
            frame_id: "odom".into(),
            child_frame_id: "base_link".into(),
            pose: (0.1 * t_ms as f64, 0.0, 0.0),
            twist: (v, omega),
        }
    }

    fn input() -> OdomInput {
        OdomInput::new("odom", "base_link", 1.5, 0.2, Some(1.0))
    }

    #[test]
    fn a_period_is_the_interval_weighted_mean_of_the_twists() {
        let mut o = input();
        let now = sample(0, 0.0, 0.0).stamp_ns;
        o.take(&sample(0, 9.0 / 10.0, 0.0), now).unwrap();
        // 20 ms at 0.2 m/s, then 60 ms at 0.6 m/s and 1 rad/s
        o.take(&sample(20, 0.2, 0.0), now).unwrap();
        o.take(&sample(80, 0.6, 1.0), now).unwrap();
        let (v, w, dt) = o.period().unwrap();
        assert!((dt - 0.08).abs() < 1e-12);
        assert!((v - (0.2 * 0.02 + 0.6 * 0.06) / 0.08).abs() < 1e-12, "{v}");
        assert!((w - 0.06 / 0.08).abs() < 1e-12, "{w}");
        assert_eq!(o.period(), None, "nothing since");
        o.take(&sample(100, 0.1, 0.0), now).unwrap();
        assert!((o.period().unwrap().2 - 0.02).abs() < 1e-12);
        assert_eq!(o.latest_pose().unwrap().1, (10.0, 0.0, 0.0));
        // the pose nearest in time
        let at = |t_ms: i64| o.pose_at(sample(t_ms, 0.0, 0.0).stamp_ns).unwrap().0;
        assert_eq!((at(-50), at(12), at(75), at(1000)), (0.0, 2.0, 8.0, 10.0));
    }

    #[test]
    fn a_period_ends_at_the_cut_and_the_interval_holding_it_is_split() {
        let mut o = input();
        let now = sample(0, 0.0, 0.0).stamp_ns;
        let t = |ms: i64| sample(ms, 0.0, 0.0).stamp_ns;
        o.take(&sample(0, 0.0, 0.0), now).unwrap();
        o.take(&sample(40, 0.2, 0.0), now).unwrap();
        o.take(&sample(80, 0.6, 0.5), now).unwrap();
        o.take(&sample(120, 0.4, 0.0), now).unwrap();
        // a cut at 100 ms: 40 ms at 0.2, 40 ms at 0.6, 20 ms of the 0.4 interval
        let (v, w, dt) = o.period_to(t(100)).unwrap();
        assert!((dt - 0.1).abs() < 1e-12, "{dt}");
        assert!(
            (v - (0.2 * 0.04 + 0.6 * 0.04 + 0.4 * 0.02) / 0.1).abs() < 1e-12,
            "{v}"
        );
        assert!((w - 0.5 * 0.04 / 0.1).abs() < 1e-12, "{w}");
        // the rest of it is the next period's
        let (v, _, dt) = o.period_to(t(200)).unwrap();
        assert!(
            (dt - 0.02).abs() < 1e-12 && (v - 0.4).abs() < 1e-12,
            "{v} {dt}"
        );
        assert_eq!(o.period_to(t(300)), None, "nothing since");
        // a cut before anything new covers nothing and keeps it
        o.take(&sample(140, 0.1, 0.0), now).unwrap();
        assert_eq!(o.period_to(t(120)), None);
        assert!((o.period().unwrap().2 - 0.02).abs() < 1e-12);
    }

    #[test]
    fn cutting_anywhere_keeps_every_metre_and_radian() {
        // 50 Hz odometry with a changing twist, cut every 100 ms at odd offsets and once
        // within an interval twice: the periods add up to the messages' own motion
        for offset_ms in [0, 3, 17, 20, 33] {
            let mut o = input();
            let now = sample(0, 0.0, 0.0).stamp_ns;
            let (mut dist, mut turn) = (0.0, 0.0);
            for k in 0..=50 {
                let (v, w) = (0.01 * k as f64, 0.3 - 0.01 * k as f64);
                o.take(&sample(20 * k, v, w), now).unwrap();
                if k > 0 {
                    dist += v * 0.02;
                    turn += w * 0.02;
                }
            }
            let (mut d, mut t, mut covered) = (0.0, 0.0, 0.0);
            let cuts = (0..12)
                .map(|c| 100 * c + offset_ms)
                .chain([1_000 + offset_ms + 1, 2_000]);
            for c in cuts {
                if let Some((v, w, dt)) = o.period_to(sample(c, 0.0, 0.0).stamp_ns) {
                    d += v * dt;
                    t += w * dt;
                    covered += dt;
                }
            }
            assert!((d - dist).abs() < 1e-12, "{offset_ms}: {d} {dist}");
            assert!((t - turn).abs() < 1e-12, "{offset_ms}: {t} {turn}");
            assert!((covered - 1.0).abs() < 1e-12, "{offset_ms}: {covered}");
        }
    }

    #[test]
    fn the_odometry_is_cut_at_the_tag_s_epochs_once_it_reaches_them() {
        let ms = MS;
        let mut c = EpochCuts::new(100 * ms);
        // the odometry starts at 30 ms; the sweep of epoch 100 ms is announced (by each of
        // its ranges) before the odometry reaches it
        assert_eq!(c.due(30 * ms), None);
        for _ in 0..4 {
            c.epoch(100 * ms);
        }
        assert_eq!(c.due(90 * ms), None);
        assert_eq!(c.due(110 * ms), Some(100 * ms));
        assert_eq!(c.due(110 * ms), None);
        // an epoch already cut, or before, is not cut again
        c.epoch(100 * ms);
        c.epoch(50 * ms);
        assert_eq!(c.due(190 * ms), None);
        // the next sweep announced late, once the odometry is past it: cut at once
        c.epoch(203 * ms);
        assert_eq!(c.due(215 * ms), Some(203 * ms));
        // no sweep: every Ts, once the odometry is a fifth of a period past
        assert_eq!(c.due(310 * ms), None);
        assert_eq!(c.due(325 * ms), Some(303 * ms));
        // the odometry jumped (a stall): the periods it passed, one call each
        assert_eq!(c.due(650 * ms), Some(403 * ms));
        assert_eq!(c.due(650 * ms), Some(503 * ms));
        assert_eq!(c.due(650 * ms), Some(603 * ms));
        assert_eq!(c.due(650 * ms), None);
        // sweeps back, announced out of order: cut in order
        c.epoch(803 * ms);
        c.epoch(703 * ms);
        assert_eq!(c.due(810 * ms), Some(703 * ms));
        assert_eq!(c.due(810 * ms), Some(803 * ms));
        assert_eq!(c.due(810 * ms), None);
    }

    #[test]
    fn bad_messages_are_refused_and_never_counted() {
        let mut o = input();
        let now = sample(0, 0.0, 0.0).stamp_ns;
        o.take(&sample(0, 0.1, 0.0), now).unwrap();
        let mut nan = sample(10, f64::NAN, 0.0);
        assert_eq!(o.take(&nan, now), Err(OdomRefused::NotFinite));
        nan.twist = (0.1, 0.0);
        nan.pose.2 = f64::INFINITY;
        assert_eq!(o.take(&nan, now), Err(OdomRefused::NotFinite));
        // 1.4 m/s and 2 rad/s on a 0.2 m base: a wheel at 1.6 m/s
        assert!(
            matches!(o.take(&sample(10, 1.4, 2.0), now), Err(OdomRefused::TooFast(s)) if (s - 1.6).abs() < 1e-12)
        );
        let mut wrong = sample(10, 0.1, 0.0);
        wrong.frame_id = "map".into();
        assert!(matches!(
            o.take(&wrong, now),
            Err(OdomRefused::WrongFrame(..))
        ));
        assert_eq!(
            o.take(&sample(0, 0.1, 0.0), now),
            Err(OdomRefused::Backwards)
        );
        assert_eq!(
            o.take(&sample(-5, 0.1, 0.0), now),
            Err(OdomRefused::Backwards)
        );
        assert!(
            matches!(o.take(&sample(5000, 0.1, 0.0), now), Err(OdomRefused::FarFromNow(s)) if (s - 5.0).abs() < 1e-9)
        );
        let mut burst = sample(0, 0.1, 0.0);
        burst.stamp_ns += MS / 2;
        assert_eq!(o.take(&burst, now), Err(OdomRefused::Burst));
        // none of them moved the odometry
        assert_eq!(o.period(), None);
        o.take(&sample(50, 0.3, 0.0), now).unwrap();
        let (v, _, dt) = o.period().unwrap();
        assert!((v - 0.3).abs() < 1e-12 && (dt - 0.05).abs() < 1e-12);
    }

    #[test]
    fn a_simulator_s_time_is_taken_without_a_skew_bound_and_a_silence_spans_no_interval() {
        let mut o = OdomInput::new("odom", "base_link", 1.5, 0.2, None);
        let mut s = sample(0, 0.1, 0.0);
        s.stamp_ns = 12 * MS;
        o.take(&s, 1_766_545_200_000 * MS).unwrap();
        // the publisher was gone for two seconds: its first message back is a new start
        s.stamp_ns = 2_000 * MS;
        s.twist = (0.5, 0.0);
        o.take(&s, 1_766_545_200_000 * MS).unwrap();
        assert_eq!(o.period(), None, "no interval across the silence");
        assert_eq!(o.silences(), 1);
        // and the intervals after it are taken
        s.stamp_ns = 2_020 * MS;
        o.take(&s, 1_766_545_200_000 * MS).unwrap();
        let (v, _, dt) = o.period().unwrap();
        assert!((v - 0.5).abs() < 1e-12 && (dt - 0.02).abs() < 1e-12);
        // 500 ms is still an interval
        s.stamp_ns = 2_520 * MS;
        o.take(&s, 1_766_545_200_000 * MS).unwrap();
        assert!((o.period().unwrap().2 - 0.5).abs() < 1e-12);
        assert_eq!(o.silences(), 1);
    }
}
