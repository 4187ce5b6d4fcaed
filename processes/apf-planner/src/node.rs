//! The planner process's decisions: what to command for each estimate, missed deadline,
//! control message and shutdown, around [`Planner::step`].
//!
//! Why a type of its own: these rules decide whether the robot moves, so they are pure,
//! clock-free and tested one by one here; the process (`apf-planner-process`) only
//! subscribes, calls [`PlannerNode`] and publishes what it returns. The rules:
//!
//! - **the estimate stream misses its deadline** ([`PlannerNode::on_deadline`]): a zero
//!   command, status holding, reason `ESTIMATE_DEADLINE`;
//! - **degraded estimates** (flagged `DEGRADED`: dead-reckoned for lack of ranges, or
//!   `ODOMETRY_STALE`: updated without the odometry of their whole interval): planning goes
//!   on for up to `max_degraded` in a row, then holds (reason `DEGRADED`) until an estimate
//!   is neither. A robot whose encoders went unread stops within a period or two, so the turn
//!   its estimator could not follow stays small;
//! - **implausible estimates** and **outside the fence**: the [`Guard`]'s holds (reasons
//!   `IMPLAUSIBLE`, `FENCE`);
//! - **goal reached**: from then on the reached (zero) command, with no hold reason, whatever
//!   else happens;
//! - **emergency stop** (`control_command::ESTOP`): a zero command at once (trigger `ESTOP`),
//!   then zero commands held with reason `ESTOP` for every estimate, without planning, until
//!   `ESTOP_RELEASE` (a last zero command, trigger `ESTOP_RELEASE`); planning then resumes
//!   where it stopped. A node created latched starts held;
//! - **shutdown** ([`PlannerNode::on_shutdown`]): when the last command set the wheels
//!   moving, a zero command (status holding, reason and trigger `SHUTDOWN`).
//!
//! When several holds apply, the first of estop, degraded, implausible, fence names it.
//!
//! In a lockstep replay the replayer's control messages stand for the recorded run's clock:
//! `DEADLINE` for the estimate topic is a missed deadline ([`ControlEffect::Deadline`]), and
//! `END_OF_INPUT` for it ends the estimates taken: those after its `cause_seq` are not
//! planned on ([`PlannerNode::on_estimate`] returns `None`).

use uwbnav_types::LaunchFile;
use uwbnav_types::samples::{
    Control, NAME_LEN, PoseEstimate, TOPIC_POSE_ESTIMATE, command_trigger, control_command,
    fixed_name, hold_reason, pose_flags,
};

use crate::{Command, Guard, PlanStatus, Planner, PlannerParams};

/// One command to publish, with the pipeline's hold reason and trigger.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Publish {
    /// The command.
    pub command: Command,
    /// Why the robot holds (`hold_reason::*`; `NONE` when it plans).
    pub hold: u8,
    /// What made the planner publish (`command_trigger::*`).
    pub trigger: u8,
}

/// What one estimate decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// The command for the estimate.
    pub publish: Publish,
    /// The guard's verdict changed to this hold reason (`NONE`: usable again); the shell logs
    /// it. Only before the goal is reached.
    pub guard_changed: Option<u8>,
    /// The goal was reached by this estimate.
    pub reached: bool,
}

/// What a control message does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ControlEffect {
    /// Nothing the planner acts on.
    None,
    /// The emergency stop engaged (`true`) or released (`false`): publish this command.
    Estop(bool, Publish),
    /// A lockstep replay's missed estimate deadline: call [`PlannerNode::on_deadline`].
    Deadline,
}

/// The planner process's decisions (see the module documentation).
#[derive(Debug, Clone)]
pub struct PlannerNode {
    planner: Planner,
    guard: Guard,
    max_degraded: u32,
    lockstep: bool,
    degraded_in_row: u32,
    guarded: u8,
    reached: Option<Command>,
    estopped: bool,
    moving: bool,
    end_after: Option<u64>,
}

/// The estimate topic's name as control messages carry it.
fn estimate_topic() -> [u8; NAME_LEN] {
    fixed_name(TOPIC_POSE_ESTIMATE)
}

impl PlannerNode {
    /// A node around `planner` and `guard` that holds after `max_degraded` degraded
    /// estimates in a row. `lockstep`: control messages stand for the recorded run's clock.
    /// `estopped`: it starts held by an emergency stop (a planner restarted during one).
    pub fn new(
        planner: Planner,
        guard: Guard,
        max_degraded: u32,
        lockstep: bool,
        estopped: bool,
    ) -> Self {
        Self {
            planner,
            guard,
            max_degraded,
            lockstep,
            degraded_in_row: 0,
            guarded: hold_reason::NONE,
            reached: None,
            estopped,
            moving: false,
            end_after: None,
        }
    }

    /// The node of a launch file: its planner, `[fence]` and
    /// `pipeline.max_degraded_estimates`.
    pub fn from_config(lf: &LaunchFile, lockstep: bool, estopped: bool) -> Self {
        Self::new(
            Planner::new(PlannerParams::from_config(lf)),
            Guard::from_config(lf),
            lf.pipeline.max_degraded_estimates,
            lockstep,
            estopped,
        )
    }

    /// The guard (its fence, for the shell's messages).
    pub fn guard(&self) -> &Guard {
        &self.guard
    }

    /// The planner's step count.
    pub fn steps(&self) -> u32 {
        self.planner.steps()
    }

    /// The emergency stop is engaged.
    pub fn estopped(&self) -> bool {
        self.estopped
    }

    fn publish(&mut self, command: Command, hold: u8, trigger: u8) -> Publish {
        self.moving = command.twist.v != 0.0 || command.twist.omega != 0.0;
        Publish {
            command,
            hold,
            trigger,
        }
    }

    fn stop(&self) -> Command {
        Command::stop(PlanStatus::Holding, self.planner.steps())
    }

    /// The command for an estimate, or `None` when a lockstep replay's `END_OF_INPUT` said
    /// the recorded planner had stopped before it.
    pub fn on_estimate(&mut self, s: &PoseEstimate) -> Option<Decision> {
        if self.end_after.is_some_and(|end| s.header.seq > end) {
            return None;
        }
        if s.flags & (pose_flags::DEGRADED | pose_flags::ODOMETRY_STALE) != 0 {
            self.degraded_in_row += 1;
        } else {
            self.degraded_in_row = 0;
        }
        let est = obf_estimator::wire::estimate_of(s);
        // every estimate, so that the fence hold follows the estimates whatever else holds
        let guarded = self
            .guard
            .check(&est, s.flags & pose_flags::IMPLAUSIBLE != 0);
        let mut guard_changed = None;
        if guarded != self.guarded && self.reached.is_none() {
            guard_changed = Some(guarded);
            self.guarded = guarded;
        }
        let mut reached = false;
        let (command, hold) = if let Some(c) = self.reached {
            (c, hold_reason::NONE)
        } else if self.estopped {
            (self.stop(), hold_reason::ESTOP)
        } else if self.degraded_in_row > self.max_degraded {
            (self.stop(), hold_reason::DEGRADED)
        } else if guarded != hold_reason::NONE {
            (self.stop(), guarded)
        } else {
            let c = self.planner.step(&est);
            if c.status == PlanStatus::Reached {
                self.reached = Some(c);
                reached = true;
            }
            (c, hold_reason::NONE)
        };
        Some(Decision {
            publish: self.publish(command, hold, command_trigger::ESTIMATE),
            guard_changed,
            reached,
        })
    }

    /// The command for a missed deadline of the estimate stream.
    pub fn on_deadline(&mut self) -> Publish {
        let (command, hold) = match self.reached {
            Some(c) => (c, hold_reason::NONE),
            None => (self.stop(), hold_reason::ESTIMATE_DEADLINE),
        };
        self.publish(command, hold, command_trigger::ESTIMATE_DEADLINE)
    }

    /// What a control message does.
    pub fn on_control(&mut self, c: &Control) -> ControlEffect {
        let for_estimates = c.input == estimate_topic();
        match c.command {
            control_command::DEADLINE if self.lockstep && for_estimates => ControlEffect::Deadline,
            control_command::END_OF_INPUT if self.lockstep && for_estimates => {
                self.end_after = Some(c.header.cause_seq);
                ControlEffect::None
            }
            control_command::ESTOP | control_command::ESTOP_RELEASE => {
                let engage = c.command == control_command::ESTOP;
                if self.estopped == engage {
                    return ControlEffect::None;
                }
                self.estopped = engage;
                let trigger = if engage {
                    command_trigger::ESTOP
                } else {
                    command_trigger::ESTOP_RELEASE
                };
                let stop = self.stop();
                ControlEffect::Estop(engage, self.publish(stop, hold_reason::ESTOP, trigger))
            }
            _ => ControlEffect::None,
        }
    }

    /// The last command of a planner that stops (told to, its launcher gone, an error): a
    /// zero command when the last one published set the wheels moving.
    pub fn on_shutdown(&mut self) -> Option<Publish> {
        if !self.moving {
            return None;
        }
        let stop = self.stop();
        Some(self.publish(stop, hold_reason::SHUTDOWN, command_trigger::SHUTDOWN))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use obf_estimator::{Estimate, EstimateFlags};
    use uwbnav_types::samples::Header;
    use uwbnav_types::samples::control_command::{DEADLINE, END_OF_INPUT, ESTOP, ESTOP_RELEASE};

    /// Anchors on a 6 m square, start (1, 1), goal (5, 5); the default fence (the hull plus
    /// 3 m); at most `max_degraded` degraded estimates in a row.
    fn lf(max_degraded: u32) -> LaunchFile {
        LaunchFile::from_toml_str(
            &format!(
                "anchors = [{{ id = 1, x = 0, y = 0 }}, {{ id = 2, x = 6, y = 0 }}, \
                 {{ id = 3, x = 6, y = 6 }}, {{ id = 4, x = 0, y = 6 }}]\n\
                 start = {{ x = 1, y = 1, theta = 0.785 }}\ngoal = {{ x = 5, y = 5 }}\n\
                 [pipeline]\nmax_degraded_estimates = {max_degraded}\n"
            ),
            "t.toml",
        )
        .unwrap()
    }

    fn node(max_degraded: u32) -> PlannerNode {
        PlannerNode::from_config(&lf(max_degraded), false, false)
    }

    /// An estimate sample at (x, y) heading to the goal, position std 5 cm, with `flags`.
    fn at(seq: u64, x: f64, y: f64, flags: u32) -> PoseEstimate {
        let est = Estimate {
            pose: unicycle::Pose::new(x, y, 0.785),
            cov: nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(0.0025, 0.0025, 0.01)),
            flags: EstimateFlags::POSITION_FIX,
            ranges_used: 4,
            ranges_rejected: 0,
        };
        let mut s = obf_estimator::wire::sample_of(
            &est,
            Header {
                seq,
                ..Header::default()
            },
        );
        s.flags |= flags;
        s
    }

    fn est(seq: u64, flags: u32) -> PoseEstimate {
        at(seq, 1.0, 1.0, flags)
    }

    fn control(command: u32, topic: &str, cause_seq: u64) -> Control {
        Control {
            header: Header {
                cause_seq,
                ..Header::default()
            },
            command,
            reserved: 0,
            input: fixed_name(topic),
        }
    }

    fn moves(p: &Publish) -> bool {
        p.command.twist.v != 0.0 || p.command.twist.omega != 0.0
    }

    #[test]
    fn a_normal_estimate_is_planned_on_as_the_planner_alone_would() {
        let lf = lf(2);
        let mut alone = Planner::new(PlannerParams::from_config(&lf));
        let mut n = PlannerNode::from_config(&lf, false, false);
        for seq in 0..5 {
            let s = est(seq, 0);
            let d = n.on_estimate(&s).unwrap();
            assert_eq!(d.publish.command, alone.step(&wire_estimate(&s)));
            assert_eq!(
                (d.publish.hold, d.publish.trigger),
                (hold_reason::NONE, command_trigger::ESTIMATE)
            );
        }
        assert!(moves(&n.on_estimate(&est(5, 0)).unwrap().publish));
    }

    fn wire_estimate(s: &PoseEstimate) -> Estimate {
        obf_estimator::wire::estimate_of(s)
    }

    #[test]
    fn a_degraded_streak_longer_than_the_limit_holds_until_a_normal_estimate() {
        let mut n = node(2);
        for seq in 0..2 {
            let d = n.on_estimate(&est(seq, pose_flags::DEGRADED)).unwrap();
            assert_eq!(
                d.publish.hold,
                hold_reason::NONE,
                "estimate {seq} of the streak"
            );
        }
        for seq in 2..5 {
            let d = n.on_estimate(&est(seq, pose_flags::DEGRADED)).unwrap();
            assert_eq!(d.publish.hold, hold_reason::DEGRADED);
            assert_eq!(d.publish.command.status, PlanStatus::Holding);
            assert!(!moves(&d.publish));
        }
        let d = n.on_estimate(&est(5, 0)).unwrap();
        assert_eq!(d.publish.hold, hold_reason::NONE);
        assert!(moves(&d.publish));
    }

    #[test]
    fn stale_odometry_counts_as_degraded() {
        let mut n = node(0);
        let d = n.on_estimate(&est(0, pose_flags::ODOMETRY_STALE)).unwrap();
        assert_eq!(d.publish.hold, hold_reason::DEGRADED);
    }

    #[test]
    fn an_implausible_estimate_holds_while_flagged() {
        let mut n = node(2);
        let d = n.on_estimate(&est(0, pose_flags::IMPLAUSIBLE)).unwrap();
        assert_eq!(d.publish.hold, hold_reason::IMPLAUSIBLE);
        assert_eq!(d.guard_changed, Some(hold_reason::IMPLAUSIBLE));
        let d = n.on_estimate(&est(1, pose_flags::IMPLAUSIBLE)).unwrap();
        assert_eq!(d.guard_changed, None, "an event, not one per estimate");
        let d = n.on_estimate(&est(2, 0)).unwrap();
        assert_eq!(d.publish.hold, hold_reason::NONE);
        assert_eq!(d.guard_changed, Some(hold_reason::NONE));
    }

    #[test]
    fn an_estimate_outside_the_fence_holds() {
        let mut n = node(2);
        let d = n.on_estimate(&at(0, -4.0, 1.0, 0)).unwrap();
        assert_eq!(d.publish.hold, hold_reason::FENCE);
        assert!(!moves(&d.publish));
        assert_eq!(
            n.on_estimate(&est(1, 0)).unwrap().publish.hold,
            hold_reason::NONE
        );
    }

    #[test]
    fn the_first_of_estop_degraded_implausible_fence_names_the_hold() {
        let all = pose_flags::DEGRADED | pose_flags::IMPLAUSIBLE;
        let mut n = node(0);
        assert_eq!(
            n.on_estimate(&at(0, -4.0, 1.0, all)).unwrap().publish.hold,
            hold_reason::DEGRADED
        );
        assert_eq!(
            n.on_estimate(&at(1, -4.0, 1.0, pose_flags::IMPLAUSIBLE))
                .unwrap()
                .publish
                .hold,
            hold_reason::IMPLAUSIBLE
        );
        assert_eq!(
            n.on_estimate(&at(2, -4.0, 1.0, 0)).unwrap().publish.hold,
            hold_reason::FENCE
        );
        let mut n = PlannerNode::from_config(&lf(0), false, true);
        assert_eq!(
            n.on_estimate(&at(0, -4.0, 1.0, all)).unwrap().publish.hold,
            hold_reason::ESTOP
        );
    }

    #[test]
    fn the_goal_reached_is_commanded_from_then_on_whatever_else_holds() {
        let mut n = node(0);
        let d = n.on_estimate(&at(0, 5.0, 5.0, 0)).unwrap();
        assert!(d.reached);
        assert_eq!(d.publish.command.status, PlanStatus::Reached);
        let reached = d.publish.command;
        let d = n
            .on_estimate(&at(
                1,
                5.0,
                5.0,
                pose_flags::DEGRADED | pose_flags::IMPLAUSIBLE,
            ))
            .unwrap();
        assert_eq!(
            (d.publish.command, d.publish.hold, d.reached),
            (reached, hold_reason::NONE, false)
        );
        assert_eq!(d.guard_changed, None);
        let p = n.on_deadline();
        assert_eq!((p.command, p.hold), (reached, hold_reason::NONE));
    }

    #[test]
    fn an_emergency_stop_stops_at_once_holds_without_planning_and_releases() {
        let mut n = node(2);
        assert!(moves(&n.on_estimate(&est(0, 0)).unwrap().publish));
        let steps = n.steps();
        let ControlEffect::Estop(true, p) = n.on_control(&control(ESTOP, "", 0)) else {
            panic!("no stop");
        };
        assert_eq!(
            (p.hold, p.trigger, moves(&p)),
            (hold_reason::ESTOP, command_trigger::ESTOP, false)
        );
        assert_eq!(
            n.on_control(&control(ESTOP, "", 0)),
            ControlEffect::None,
            "engaged once"
        );
        for seq in 1..4 {
            let d = n.on_estimate(&est(seq, 0)).unwrap();
            assert_eq!(d.publish.hold, hold_reason::ESTOP);
        }
        assert_eq!(n.steps(), steps, "no planning while stopped");
        let ControlEffect::Estop(false, p) = n.on_control(&control(ESTOP_RELEASE, "", 0)) else {
            panic!("no release");
        };
        assert_eq!(
            (p.hold, p.trigger),
            (hold_reason::ESTOP, command_trigger::ESTOP_RELEASE)
        );
        let d = n.on_estimate(&est(4, 0)).unwrap();
        assert_eq!(d.publish.hold, hold_reason::NONE);
        assert_eq!(n.steps(), steps + 1, "planning resumes where it stopped");
    }

    #[test]
    fn a_node_created_latched_holds_until_released() {
        let mut n = PlannerNode::from_config(&lf(2), false, true);
        assert!(n.estopped());
        assert_eq!(
            n.on_estimate(&est(0, 0)).unwrap().publish.hold,
            hold_reason::ESTOP
        );
        assert!(matches!(
            n.on_control(&control(ESTOP_RELEASE, "", 0)),
            ControlEffect::Estop(false, _)
        ));
        assert_eq!(
            n.on_estimate(&est(1, 0)).unwrap().publish.hold,
            hold_reason::NONE
        );
    }

    #[test]
    fn a_missed_deadline_holds() {
        let mut n = node(2);
        n.on_estimate(&est(0, 0));
        let p = n.on_deadline();
        assert_eq!(
            (p.hold, p.trigger, p.command.status, moves(&p)),
            (
                hold_reason::ESTIMATE_DEADLINE,
                command_trigger::ESTIMATE_DEADLINE,
                PlanStatus::Holding,
                false
            )
        );
    }

    #[test]
    fn lockstep_control_stands_for_the_recorded_clock_and_only_in_lockstep() {
        let mut live = node(2);
        assert_eq!(
            live.on_control(&control(DEADLINE, TOPIC_POSE_ESTIMATE, 0)),
            ControlEffect::None
        );
        live.on_control(&control(END_OF_INPUT, TOPIC_POSE_ESTIMATE, 1));
        assert!(live.on_estimate(&est(2, 0)).is_some());

        let mut n = PlannerNode::from_config(&lf(2), true, false);
        assert_eq!(
            n.on_control(&control(DEADLINE, "odom/wheel", 0)),
            ControlEffect::None
        );
        assert_eq!(
            n.on_control(&control(DEADLINE, TOPIC_POSE_ESTIMATE, 0)),
            ControlEffect::Deadline
        );
        assert_eq!(
            n.on_control(&control(END_OF_INPUT, TOPIC_POSE_ESTIMATE, 1)),
            ControlEffect::None
        );
        assert!(n.on_estimate(&est(1, 0)).is_some());
        assert!(
            n.on_estimate(&est(2, 0)).is_none(),
            "after the recorded planner's end"
        );
    }

    #[test]
    fn a_moving_planner_stops_the_wheels_when_it_shuts_down() {
        let mut n = node(2);
        assert_eq!(n.on_shutdown(), None, "nothing moved");
        assert!(moves(&n.on_estimate(&est(0, 0)).unwrap().publish));
        let p = n.on_shutdown().unwrap();
        assert_eq!(
            (p.hold, p.trigger, moves(&p)),
            (hold_reason::SHUTDOWN, command_trigger::SHUTDOWN, false)
        );
        assert_eq!(n.on_shutdown(), None, "once");
    }
}
