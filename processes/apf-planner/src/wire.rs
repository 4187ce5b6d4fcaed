//! The [`PlannerCommand`] sample and the library's [`Command`], both ways.
//!
//! Why here: the planner process publishes what [`Planner::step`](crate::Planner::step)
//! returns, and the motor driver, the simulated robot and the tools read it back; one pair of
//! functions keeps the sample's rule (never a NaN: a non-finite number travels as zero) in one
//! place.

use nalgebra::Vector2;
use unicycle::Twist;
use uwbnav_types::samples::{Header, PlannerCommand};

use crate::{Command, PlanStatus};

/// The sample of a command under `header`, with the pipeline's hold reason and trigger
/// (`hold_reason::*`, `command_trigger::*`). A non-finite number is sent as zero.
pub fn sample_of(c: &Command, header: Header, hold_reason: u8, trigger: u8) -> PlannerCommand {
    let finite = |x: f64| if x.is_finite() { x } else { 0.0 };
    PlannerCommand {
        header,
        v: finite(c.twist.v),
        omega: finite(c.twist.omega),
        alpha: finite(c.alpha),
        gamma: finite(c.gamma),
        v_goal: finite(c.v_goal),
        v_tilde: finite(c.v_tilde),
        grad: [finite(c.grad.x), finite(c.grad.y)],
        step: c.step,
        status: c.status as u8,
        hold_reason,
        trigger,
        reserved: 0,
    }
}

/// The command a sample carries, or `None` for a status this build does not know. The
/// sample has no `saturated` bit: it reads back `false`.
pub fn command_of(s: &PlannerCommand) -> Option<Command> {
    Some(Command {
        twist: Twist::new(s.v, s.omega),
        status: PlanStatus::from_u8(s.status)?,
        alpha: s.alpha,
        gamma: s.gamma,
        v_goal: s.v_goal,
        v_tilde: s.v_tilde,
        grad: Vector2::new(s.grad[0], s.grad[1]),
        step: s.step,
        saturated: false,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use uwbnav_types::samples::{command_trigger, hold_reason};

    fn command() -> Command {
        Command {
            twist: Twist::new(0.3, -0.25),
            status: PlanStatus::Probing,
            alpha: 1.5,
            gamma: 0.02,
            v_goal: 3.25,
            v_tilde: 0.125,
            grad: Vector2::new(-0.5, 0.75),
            step: 42,
            saturated: false,
        }
    }

    #[test]
    fn a_command_survives_the_round_trip_bit_for_bit() {
        let s = sample_of(
            &command(),
            Header::default(),
            hold_reason::NONE,
            command_trigger::ESTIMATE,
        );
        assert_eq!(command_of(&s), Some(command()));
        assert_eq!(
            (s.hold_reason, s.trigger),
            (hold_reason::NONE, command_trigger::ESTIMATE)
        );
    }

    #[test]
    fn every_status_survives_the_round_trip() {
        for status in [
            PlanStatus::Moving,
            PlanStatus::Probing,
            PlanStatus::Holding,
            PlanStatus::Reached,
            PlanStatus::StepLimit,
        ] {
            let c = Command {
                status,
                ..command()
            };
            let s = sample_of(&c, Header::default(), 0, 0);
            assert_eq!(command_of(&s).map(|c| c.status), Some(status));
        }
        let mut s = sample_of(&command(), Header::default(), 0, 0);
        s.status = 200;
        assert_eq!(command_of(&s), None);
    }

    #[test]
    fn a_non_finite_number_travels_as_zero() {
        let c = Command {
            twist: Twist::new(f64::NAN, f64::INFINITY),
            alpha: f64::NEG_INFINITY,
            grad: Vector2::new(f64::NAN, 1.0),
            ..command()
        };
        let s = sample_of(&c, Header::default(), 0, 0);
        assert_eq!((s.v, s.omega, s.alpha, s.grad), (0.0, 0.0, 0.0, [0.0, 1.0]));
        assert_eq!(s.gamma, command().gamma);
    }
}
