//! The motor driver's safety layer: what wheel speeds the board is sent, whatever the planner
//! does.
//!
//! Why a pure core: the layer that stands between software and a moving robot must be right
//! in every case, and every case must be testable without a board, a clock or a planner. The
//! process shell (`processes/motor-driver-process`) feeds it the planner's commands, the
//! estimates' degraded flag and the emergency stop as they arrive, asks it every PID frame
//! what to drive, and writes the answer to the board. It decides, in this order:
//!
//! 1. **Emergency stop** latched ([`Safety::estop`]): zero, until released; after a release
//!    the wheels stay at zero until a command published after the release arrives (a command
//!    from before the stop never restarts the robot).
//! 2. **No command yet**: zero.
//! 3. **Watchdog**: the last command was published more than `command_timeout` ago (by its
//!    CLOCK_MONOTONIC publish time, so that commands delayed in a queue are not fresh): zero,
//!    one trip counted per silence.
//! 4. **Planner hold** (the command holds, for any reason) or a **degraded estimate** (the
//!    newest estimate was dead-reckoned for lack of ranges): zero.
//! 5. Otherwise the command's (v, ω) as wheel speeds, saturated at `max_wheel_speed` (both
//!    wheels by one factor, keeping the curvature) and ramped at `max_wheel_accel`
//!    ([`WheelLimiter`]).
//!
//! The planner's status is not a rule: a **probing** command (status 1: the heading is unknown,
//! so the planner drives straight ahead by its longest step to make it observable) is driven
//! like any moving command, within the limits and under the watchdog, since probing is how
//! the estimator finds the heading again; a holding command is rule 4 by its hold reason; a
//! command at the goal or the step limit is a zero command. The process logs when the planner
//! starts and stops probing.
//!
//! Every stop is immediate ([`WheelLimiter::halt`]), never a ramp: the firmware's `m 0 0`
//! cuts the PWM at once, and a ramp would break the stop-time targets. Speeds back from zero
//! ramp as usual.

pub mod limiter;

pub use limiter::{LimitError, WheelLimiter};
use sensor_protocols::rosarduino::WheelSpeeds;

/// The safety layer's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyParams {
    /// No fresh command for this long: zero, ns.
    pub command_timeout_ns: u64,
    /// Wheel speed limit, m/s.
    pub max_wheel_speed: f64,
    /// Wheel acceleration limit, m/s².
    pub max_wheel_accel: f64,
    /// Distance between the wheels, m.
    pub wheel_base: f64,
}

impl SafetyParams {
    /// The launch file's `[motor]` limits and command timeout, for wheels `wheel_base` apart.
    pub fn of_launch_file(lf: &uwbnav_types::LaunchFile, wheel_base: f64) -> Self {
        Self {
            command_timeout_ns: (lf.command_timeout() * 1e9) as u64,
            max_wheel_speed: lf.motor.max_wheel_speed,
            max_wheel_accel: lf.motor.max_wheel_accel,
            wheel_base,
        }
    }
}

/// Why the wheels are driven as they are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Drive {
    /// Driving the planner's command (within the limits).
    Command,
    /// Zero: the emergency stop is engaged.
    Estop,
    /// Zero: no command since the start (or since the emergency stop was released).
    NoCommand,
    /// Zero: the last command is older than `command_timeout`.
    Watchdog,
    /// Zero: the planner holds.
    Hold,
    /// Zero: the newest estimate is degraded.
    Degraded,
}

/// A command the layer refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Refused {
    /// A speed that is not a finite number.
    #[error("command with a non-finite speed (v {v}, ω {omega})")]
    NotFinite {
        /// Forward speed.
        v: f64,
        /// Turn rate.
        omega: f64,
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Last {
    target: WheelSpeeds,
    hold: bool,
    published_ns: u64,
}

/// The safety layer (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct Safety {
    params: SafetyParams,
    limiter: WheelLimiter,
    last: Option<Last>,
    estop: bool,
    /// Commands published before this are not obeyed (the release of an emergency stop).
    not_before_ns: u64,
    degraded: bool,
    tripped: bool,
    last_drive_ns: Option<u64>,
    /// Watchdog trips: silences of the planner longer than `command_timeout`.
    pub watchdog_trips: u64,
}

impl Safety {
    /// A layer at rest, with no command.
    pub fn new(params: SafetyParams) -> Result<Self, LimitError> {
        Ok(Self {
            limiter: WheelLimiter::new(params.max_wheel_speed, params.max_wheel_accel)?,
            params,
            last: None,
            estop: false,
            not_before_ns: 0,
            degraded: false,
            tripped: false,
            last_drive_ns: None,
            watchdog_trips: 0,
        })
    }

    /// The settings.
    pub fn params(&self) -> &SafetyParams {
        &self.params
    }

    /// A planner command (v m/s, ω rad/s), holding or not, published at `published_ns`
    /// (CLOCK_MONOTONIC). A command published before the last emergency-stop release is
    /// ignored; a non-finite one is refused (and the last good one stays in force, watched).
    pub fn command(
        &mut self,
        v: f64,
        omega: f64,
        hold: bool,
        published_ns: u64,
    ) -> Result<(), Refused> {
        if !(v.is_finite() && omega.is_finite()) {
            return Err(Refused::NotFinite { v, omega });
        }
        if published_ns < self.not_before_ns {
            return Ok(());
        }
        if self.last.is_some_and(|l| l.published_ns > published_ns) {
            // older than the one in force (out of order): not fresher
            return Ok(());
        }
        self.last = Some(Last {
            target: WheelSpeeds::of_unicycle(v, omega, self.params.wheel_base),
            hold,
            published_ns,
        });
        Ok(())
    }

    /// The newest estimate is degraded (dead-reckoned) or not.
    pub fn estimate(&mut self, degraded: bool) {
        self.degraded = degraded;
    }

    /// Engage (`true`) or release the emergency stop at `now_ns`. Engaged, it is latched:
    /// nothing moves the wheels until it is released, and after a release only a command
    /// published later does.
    pub fn estop(&mut self, engage: bool, now_ns: u64) {
        if engage {
            self.estop = true;
            self.limiter.halt();
        } else if self.estop {
            self.estop = false;
            self.last = None;
            self.not_before_ns = now_ns;
        }
    }

    /// The emergency stop is engaged.
    pub fn estopped(&self) -> bool {
        self.estop
    }

    /// The wheel speeds to drive at `now_ns` (CLOCK_MONOTONIC), and why. The ramp advances by
    /// the time since the previous call.
    pub fn drive(&mut self, now_ns: u64) -> (WheelSpeeds, Drive) {
        let dt = self
            .last_drive_ns
            .map_or(0.0, |t| now_ns.saturating_sub(t) as f64 * 1e-9);
        self.last_drive_ns = Some(now_ns);
        let why = match self.last {
            _ if self.estop => Drive::Estop,
            None => Drive::NoCommand,
            Some(l) if now_ns.saturating_sub(l.published_ns) > self.params.command_timeout_ns => {
                if !self.tripped {
                    self.tripped = true;
                    self.watchdog_trips += 1;
                }
                Drive::Watchdog
            }
            Some(l) if l.hold => Drive::Hold,
            Some(_) if self.degraded => Drive::Degraded,
            Some(_) => Drive::Command,
        };
        if why != Drive::Watchdog {
            self.tripped = false;
        }
        match (why, self.last) {
            (Drive::Command, Some(l)) => (self.limiter.step(l.target, dt), why),
            _ => {
                self.limiter.halt();
                (WheelSpeeds::ZERO, why)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn layer() -> Safety {
        Safety::new(SafetyParams {
            command_timeout_ns: 200 * MS,
            max_wheel_speed: 1.0,
            max_wheel_accel: 2.0,
            wheel_base: 0.2,
        })
        .expect("valid limits")
    }

    /// [`layer`] once it has driven at time 0.
    fn started() -> Safety {
        let mut s = layer();
        s.drive(0);
        s
    }

    fn close(a: WheelSpeeds, l: f64, r: f64) -> bool {
        (a.left - l).abs() < 1e-12 && (a.right - r).abs() < 1e-12
    }

    #[test]
    fn nothing_moves_before_the_first_command() {
        let mut s = layer();
        assert_eq!(s.drive(0), (WheelSpeeds::ZERO, Drive::NoCommand));
        assert_eq!(s.drive(10 * MS), (WheelSpeeds::ZERO, Drive::NoCommand));
    }

    #[test]
    fn a_command_ramps_at_the_acceleration_limit_and_is_then_taken_exactly() {
        let mut s = started();
        s.command(0.4, 0.0, false, 0).expect("finite");
        // 2 m/s² for 33 ms: 0.066 m/s per frame
        let (w, why) = s.drive(33 * MS);
        assert_eq!(why, Drive::Command);
        assert!(close(w, 0.066, 0.066), "{w:?}");
        s.command(0.4, 0.0, false, 33 * MS).expect("finite");
        let (w, _) = s.drive(66 * MS);
        assert!(close(w, 0.132, 0.132), "{w:?}");
        for k in 3..=7 {
            s.command(0.4, 0.0, false, k * 33 * MS).expect("finite");
            s.drive(k * 33 * MS);
        }
        s.command(0.4, 0.0, false, 231 * MS).expect("finite");
        let (w, _) = s.drive(264 * MS);
        assert!(close(w, 0.4, 0.4), "{w:?}");
    }

    #[test]
    fn a_turn_becomes_opposite_wheel_speeds_and_is_saturated_keeping_its_curvature() {
        let mut s = Safety::new(SafetyParams {
            command_timeout_ns: 200 * MS,
            max_wheel_speed: 0.5,
            max_wheel_accel: 1000.0,
            wheel_base: 0.2,
        })
        .expect("valid");
        s.drive(0);
        // v 0.9, ω 2: wheels 0.7 and 1.1, scaled to 0.318.. and 0.5
        s.command(0.9, 2.0, false, 0).expect("finite");
        let (w, _) = s.drive(10 * MS);
        assert!((w.right - 0.5).abs() < 1e-12, "{w:?}");
        assert!((w.left / w.right - 0.7 / 1.1).abs() < 1e-12, "{w:?}");
    }

    #[test]
    fn the_watchdog_stops_at_once_after_the_timeout_counts_one_trip_and_recovers() {
        let mut s = started();
        s.command(0.01, 0.0, false, 0).expect("finite");
        assert_eq!(s.drive(200 * MS).1, Drive::Command);
        let (w, why) = s.drive(201 * MS);
        assert_eq!((w, why), (WheelSpeeds::ZERO, Drive::Watchdog));
        assert_eq!(s.drive(500 * MS).1, Drive::Watchdog);
        assert_eq!(s.watchdog_trips, 1, "one silence, one trip");
        s.command(0.01, 0.0, false, 600 * MS).expect("finite");
        assert_eq!(s.drive(610 * MS).1, Drive::Command);
        assert_eq!(s.drive(900 * MS).1, Drive::Watchdog);
        assert_eq!(s.watchdog_trips, 2);
    }

    #[test]
    fn a_command_is_as_fresh_as_its_publication_not_its_arrival() {
        let mut s = started();
        // published 300 ms before it is driven (it waited in a queue): stale at once
        s.command(0.3, 0.0, false, 100 * MS).expect("finite");
        assert_eq!(s.drive(400 * MS), (WheelSpeeds::ZERO, Drive::Watchdog));
        // an older command arriving later does not refresh the watchdog
        s.command(0.3, 0.0, false, 50 * MS).expect("finite");
        assert_eq!(s.drive(401 * MS).1, Drive::Watchdog);
    }

    #[test]
    fn holds_and_degraded_estimates_stop_at_once() {
        let mut s = started();
        for k in 0..10 {
            s.command(0.2, 0.0, false, k * 10 * MS).expect("finite");
            s.drive(k * 10 * MS);
        }
        assert!(s.drive(100 * MS).0.left > 0.0);
        s.command(0.2, 0.0, true, 100 * MS).expect("finite");
        assert_eq!(s.drive(101 * MS), (WheelSpeeds::ZERO, Drive::Hold));
        s.command(0.2, 0.0, false, 110 * MS).expect("finite");
        assert_eq!(s.drive(111 * MS).1, Drive::Command);
        s.estimate(true);
        assert_eq!(s.drive(112 * MS), (WheelSpeeds::ZERO, Drive::Degraded));
        s.estimate(false);
        let (w, why) = s.drive(122 * MS);
        assert_eq!(why, Drive::Command);
        // back from zero: ramped again (2 m/s² × 10 ms)
        assert!(close(w, 0.02, 0.02), "{w:?}");
    }

    #[test]
    fn the_emergency_stop_latches_and_only_a_later_command_moves_after_its_release() {
        let mut s = started();
        s.command(0.2, 0.0, false, 0).expect("finite");
        assert_eq!(s.drive(10 * MS).1, Drive::Command);
        s.estop(true, 20 * MS);
        assert!(s.estopped());
        assert_eq!(s.drive(20 * MS), (WheelSpeeds::ZERO, Drive::Estop));
        // commands keep coming: refused while engaged
        for k in 3..10 {
            s.command(0.2, 0.0, false, k * 10 * MS).expect("finite");
            assert_eq!(s.drive(k * 10 * MS).1, Drive::Estop);
        }
        // engaging again changes nothing
        s.estop(true, 100 * MS);
        assert_eq!(s.drive(100 * MS).1, Drive::Estop);
        s.estop(false, 105 * MS);
        assert!(!s.estopped());
        assert_eq!(s.drive(106 * MS), (WheelSpeeds::ZERO, Drive::NoCommand));
        // a command published before the release is not obeyed
        s.command(0.2, 0.0, false, 104 * MS).expect("finite");
        assert_eq!(s.drive(107 * MS).1, Drive::NoCommand);
        s.command(0.2, 0.0, false, 110 * MS).expect("finite");
        assert_eq!(s.drive(111 * MS).1, Drive::Command);
    }

    #[test]
    fn a_non_finite_command_is_refused_and_the_last_good_one_stays_watched() {
        let mut s = started();
        s.command(0.1, 0.0, false, 0).expect("finite");
        assert!(s.command(f64::NAN, 0.0, false, 50 * MS).is_err());
        assert!(s.command(0.1, f64::INFINITY, false, 50 * MS).is_err());
        assert_eq!(s.drive(100 * MS).1, Drive::Command);
        assert_eq!(s.drive(201 * MS).1, Drive::Watchdog);
    }

    #[test]
    fn bad_limits_are_refused() {
        let p = |speed, accel| SafetyParams {
            command_timeout_ns: MS,
            max_wheel_speed: speed,
            max_wheel_accel: accel,
            wheel_base: 0.2,
        };
        assert!(Safety::new(p(0.0, 1.0)).is_err());
        assert!(Safety::new(p(1.0, f64::NAN)).is_err());
    }
}
