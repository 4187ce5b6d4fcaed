//! Speed and acceleration limits on the wheels ([`WheelLimiter`]): the last stage of the
//! safety layer, between what the planner asks and what the board is sent.
//!
//! Why here and not in `sensor-protocols`: that crate holds pure parsers of the serial
//! protocols and the arithmetic of their units; the limits are a decision of the motor
//! driver's safety layer ([`crate::Safety`]), with its settings, not part of the
//! ROSArduinoBridge protocol. The wheel speeds it limits ([`WheelSpeeds`]) are the protocol's
//! type and stay there.

use sensor_protocols::rosarduino::WheelSpeeds;

/// Why limits were refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum LimitError {
    /// Not a positive finite speed.
    #[error("max_wheel_speed must be a positive finite number, not {0}")]
    Speed(f64),
    /// Not a positive finite acceleration.
    #[error("max_wheel_accel must be a positive finite number, not {0}")]
    Accel(f64),
}

/// Speed and acceleration limits on the wheels: the motor driver's safety layer between what
/// the planner asks and what the board is sent, independent of the planner.
///
/// Each [`step`](Self::step) saturates the target at `max_wheel_speed` (keeping the turn
/// radius, [`WheelSpeeds::saturate`]) and moves the current speeds toward it by at most
/// `max_wheel_accel · dt` on either wheel. The change of both wheels is scaled by one factor,
/// so both arrive together: a change of curvature is spread over the ramp and a pure rotation
/// ramps as a pure rotation. Within reach, the target is taken exactly.
///
/// Stops that must be immediate (the command watchdog, a planner hold, the emergency stop, an
/// exit) use [`halt`](Self::halt), not a ramp: the firmware's `m 0 0` cuts the PWM at once,
/// and a ramp would break the stop-time targets (0.5 m/s at 1 m/s² takes 0.5 s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelLimiter {
    max_speed: f64,
    max_accel: f64,
    current: WheelSpeeds,
}

impl WheelLimiter {
    /// A limiter at rest.
    pub fn new(max_wheel_speed: f64, max_wheel_accel: f64) -> Result<Self, LimitError> {
        if !max_wheel_speed.is_finite() || max_wheel_speed <= 0.0 {
            return Err(LimitError::Speed(max_wheel_speed));
        }
        if !max_wheel_accel.is_finite() || max_wheel_accel <= 0.0 {
            return Err(LimitError::Accel(max_wheel_accel));
        }
        Ok(Self {
            max_speed: max_wheel_speed,
            max_accel: max_wheel_accel,
            current: WheelSpeeds::ZERO,
        })
    }

    /// The speed limit, m/s.
    pub fn max_speed(&self) -> f64 {
        self.max_speed
    }

    /// The acceleration limit, m/s².
    pub fn max_accel(&self) -> f64 {
        self.max_accel
    }

    /// The speeds last handed out.
    pub fn current(&self) -> WheelSpeeds {
        self.current
    }

    /// Advance by `dt` seconds toward `target` and return the speeds to send. A non-finite
    /// target counts as zero (ramp down); a `dt` that is not positive changes nothing.
    pub fn step(&mut self, target: WheelSpeeds, dt: f64) -> WheelSpeeds {
        let target = target.saturate(self.max_speed);
        if dt.is_nan() || dt <= 0.0 {
            return self.current;
        }
        let reach = self.max_accel * dt;
        let dl = target.left - self.current.left;
        let dr = target.right - self.current.right;
        let need = dl.abs().max(dr.abs());
        self.current = if need <= reach {
            target
        } else {
            let k = reach / need;
            let m = self.max_speed;
            WheelSpeeds {
                left: (self.current.left + dl * k).clamp(-m, m),
                right: (self.current.right + dr * k).clamp(-m, m),
            }
        };
        self.current
    }

    /// Stop at once: the current speeds become zero.
    pub fn halt(&mut self) {
        self.current = WheelSpeeds::ZERO;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_limiter_ramps_and_reaches_its_target() {
        let mut lim = WheelLimiter::new(0.5, 1.0).unwrap();
        assert_eq!((lim.max_speed(), lim.max_accel()), (0.5, 1.0));
        let target = WheelSpeeds {
            left: 0.4,
            right: 0.2,
        };
        let w = lim.step(target, 0.1);
        assert!((w.left - 0.1).abs() < 1e-15 && (w.right - 0.05).abs() < 1e-15);
        for _ in 0..3 {
            lim.step(target, 0.1);
        }
        assert_eq!(lim.current(), target);
        // above the limit: saturated, turn radius kept
        let w = lim.step(
            WheelSpeeds {
                left: 2.0,
                right: 1.0,
            },
            10.0,
        );
        assert_eq!(
            w,
            WheelSpeeds {
                left: 0.5,
                right: 0.25
            }
        );
        // no time, no change; nonsense ramps down
        assert_eq!(lim.step(WheelSpeeds::ZERO, 0.0), w);
        assert_eq!(lim.step(WheelSpeeds::ZERO, f64::NAN), w);
        let nan = WheelSpeeds {
            left: f64::NAN,
            right: 0.0,
        };
        assert_eq!(
            lim.step(nan, 0.1),
            WheelSpeeds {
                left: 0.4,
                right: 0.2
            }
        );
        lim.halt();
        assert_eq!(lim.current(), WheelSpeeds::ZERO);
        // a pure rotation ramps as one
        let spin = WheelSpeeds::of_unicycle(0.0, 2.0, 0.3);
        for _ in 0..10 {
            let w = lim.step(spin, 0.033);
            assert_eq!(w.left, -w.right);
        }
        assert_eq!(lim.current(), spin);
        assert!(matches!(
            WheelLimiter::new(0.0, 1.0),
            Err(LimitError::Speed(_))
        ));
        assert!(matches!(
            WheelLimiter::new(1.0, f64::INFINITY),
            Err(LimitError::Accel(_))
        ));
        assert!(matches!(
            WheelLimiter::new(f64::NAN, 1.0),
            Err(LimitError::Speed(_))
        ));
    }

    proptest! {
        #[test]
        fn the_limiter_never_exceeds_its_bounds(
            steps in prop::collection::vec((-3.0f64..3.0, -3.0f64..3.0, 0.0f64..0.2), 1..60),
            max_speed in 0.05f64..2.0,
            max_accel in 0.05f64..5.0,
        ) {
            let mut lim = WheelLimiter::new(max_speed, max_accel).unwrap();
            for (l, r, dt) in steps {
                let before = lim.current();
                let w = lim.step(WheelSpeeds { left: l, right: r }, dt);
                let reach = max_accel * dt * (1.0 + 1e-12) + 1e-15;
                prop_assert!(w.fastest() <= max_speed);
                prop_assert!((w.left - before.left).abs() <= reach);
                prop_assert!((w.right - before.right).abs() <= reach);
            }
            // held long enough, any target is reached exactly (saturated)
            let target = WheelSpeeds { left: -3.0, right: 1.0 };
            let steps = (2.0 * max_speed / (max_accel * 0.01)).ceil() as usize + 1;
            for _ in 0..steps {
                lim.step(target, 0.01);
            }
            prop_assert_eq!(lim.current(), target.saturate(max_speed));
        }
    }
}
