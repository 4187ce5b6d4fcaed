//! `apf-planner`: the planning process of the pipeline.
//!
//! One [`PlannerCommand`] per [`PoseEstimate`], from the library's [`Planner::step`]. Around
//! it, what the pipeline adds:
//!
//! - **the estimate stream misses its deadline** (nothing for Ts × tolerance): a zero-velocity
//!   command, status holding, reason `ESTIMATE_DEADLINE`, once per missed deadline;
//! - **degraded estimates** (dead-reckoned for lack of ranges, flagged `DEGRADED`, or updated
//!   without the odometry of their whole interval, flagged `ODOMETRY_STALE`): it keeps
//!   planning on up to `pipeline.max_degraded_estimates` in a row, then holds (reason
//!   `DEGRADED`) until a normal estimate arrives. A robot whose encoders went unread stops
//!   within a period or two, so the turn its estimator could not follow stays small;
//! - **implausible estimates** (flagged `IMPLAUSIBLE` by the estimator: the ranges cannot
//!   explain them): it holds (reason `IMPLAUSIBLE`) until an estimate is not flagged;
//! - **outside the fence** (`[fence]`: the hull of the anchors, the start and the goal plus
//!   a margin, or the launch file's polygon): it holds (reason `FENCE`) from the first
//!   estimate outside until an estimate is inside by three of its position standard
//!   deviations (the library's [`Guard`], which says why);
//! - **goal reached**: it stops, and keeps commanding zero (status reached) from then on;
//! - **emergency stop** ([`control_command::ESTOP`], from `uwbnav estop`): a zero command at
//!   once (trigger `ESTOP`), then zero commands held with reason `ESTOP` for every estimate,
//!   without planning, until [`control_command::ESTOP_RELEASE`] (a last zero command, trigger
//!   `ESTOP_RELEASE`); planning then resumes where it stopped. The motor-driver latches the
//!   stop on its own: this hold is what the recording and the summary show. A planner
//!   restarted during a stop starts held (`--estop-latched`);
//! - **it stops** (SIGTERM, its launcher died, an error) while the robot moves: its last act
//!   is a zero command (status holding, reason and trigger `SHUTDOWN`).
//!
//! When several apply, the first of estop, degraded, implausible, fence names the hold.
//!
//! In lockstep replay (`--lockstep`) the wall-clock deadline is not acted on: the replayer
//! sends a [`control_command::DEADLINE`] where the recorded run's deadline fired, and a
//! [`control_command::END_OF_INPUT`] when the recorded planner stopped before the recorded
//! estimator's last estimate (both got SIGTERM at once): estimates after it are not taken.
//!
//! The command's header carries the estimate's stamp and `origin_mono_ns` (the acquisition of
//! the newest range used) so that `publish_mono_ns - origin_mono_ns` is the end-to-end latency.

use anyhow::Result;
use apf_planner::{Command, Guard, PlanStatus, Planner, PlannerParams, wire};
use obf_estimator::wire::estimate_of;
use uwbnav_node::{
    EstopLatched, FirstError, HealthReporter, Lockstep, NodeArgs, Output, Waker, Watch, Watermarks,
    deadline, mono_ns, run_result_text,
};
use uwbnav_types::samples::*;

const ROLE: &str = "apf-planner";

/// The planner's flags.
#[derive(Debug, clap::Args)]
struct Flags {
    #[command(flatten)]
    lockstep: Lockstep,
    #[command(flatten)]
    estop: EstopLatched,
}

fn publish(
    out: &mut Output<PlannerCommand>,
    c: &Command,
    hold: u8,
    trigger: u8,
    stamp: i64,
    origin: u64,
    cause: u64,
) -> Result<u64> {
    out.publish(stamp, origin, cause, |header| {
        wire::sample_of(c, header, hold, trigger)
    })
}

fn run(node: NodeArgs, flags: Flags) -> Result<()> {
    let Flags {
        lockstep: Lockstep { lockstep },
        estop: EstopLatched { estop_latched },
    } = flags;
    let (lf, ipc) = uwbnav_node::start(ROLE, &node)?;
    let mut planner = Planner::new(PlannerParams::from_config(&lf));
    let mut guard = Guard::from_config(&lf);
    let mut last_guarded = hold_reason::NONE;
    let max_degraded = lf.pipeline.max_degraded_estimates;
    let (est_listener, mut estimates) = ipc.subscriber::<PoseEstimate>(TOPIC_POSE_ESTIMATE)?;
    let mut out = ipc.publisher::<PlannerCommand>(TOPIC_PLANNER_COMMAND)?;
    let mut progress = Watermarks::new(&ipc, ROLE)?;
    let (ctl_listener, mut control) = ipc.subscriber::<Control>(TOPIC_CONTROL)?;
    let mut health = HealthReporter::new(&ipc, ROLE)?;
    health.publish(health_state::READY, 0, &[estimates.health])?;

    let waitset = uwbnav_node::waitset()?;
    // the wake strategy predicts an estimate every Ts (real time)
    let mut waker = Waker::new(&waitset, uwbnav_node::wake_strategy(&lf, ROLE));
    let k = node.time_scale;
    let g_est = waker.attach(
        &est_listener,
        &estimates,
        Watch::periodic(
            std::time::Duration::from_secs_f64(lf.rates.ts / k),
            deadline(lf.rates.ts, lf.pipeline.deadline_tolerance, k),
        ),
    )?;
    let g_ctl = waker.attach(&ctl_listener, &control, Watch::plain())?;
    let g_tick = waker.interval(std::time::Duration::from_secs(1))?;
    let mut buf: Vec<PoseEstimate> = Vec::with_capacity(uwbnav_node::BUFFER);
    let mut degraded_in_row = 0u32;
    let mut reached: Option<Command> = None;
    let (mut stamp, mut last_seq) = (0i64, 0u64);
    let mut err = FirstError::default();
    // the last command published set the wheels moving
    let mut moving = false;
    let mut estopped = estop_latched;
    // a lockstep replay's end of the estimates the recorded planner took (END_OF_INPUT)
    let mut end_after: Option<u64> = None;
    let result = waker.run(|id| {
        let r = (|| -> Result<()> {
            let mut missed = !lockstep && id.has_missed_deadline(g_est);
            let misses = estimates.health.missed_deadlines;
            let mut last_control = None;
            // the emergency-stop changes, in order (engage or release); rare, and an empty
            // Vec does not allocate
            let mut estop_changes: Vec<bool> = Vec::new();
            if id.has_event_from(g_ctl) {
                control.drain(&ctl_listener, |c| {
                    last_control = Some(c.header.seq);
                    if lockstep
                        && c.command == control_command::DEADLINE
                        && name_str(&c.input) == TOPIC_POSE_ESTIMATE
                    {
                        missed = true;
                    }
                    if lockstep
                        && c.command == control_command::END_OF_INPUT
                        && name_str(&c.input) == TOPIC_POSE_ESTIMATE
                    {
                        end_after = Some(c.header.cause_seq);
                    }
                    let engage = match c.command {
                        control_command::ESTOP => true,
                        control_command::ESTOP_RELEASE => false,
                        _ => return,
                    };
                    if estopped != engage {
                        estopped = engage;
                        estop_changes.push(engage);
                    }
                })?;
            }
            for engage in estop_changes {
                let stop = Command::stop(PlanStatus::Holding, planner.steps());
                let trigger = if engage {
                    tracing::warn!("{ROLE}: emergency stop: holding until it is released");
                    command_trigger::ESTOP
                } else {
                    tracing::warn!("{ROLE}: emergency stop released: planning again");
                    command_trigger::ESTOP_RELEASE
                };
                moving = false;
                publish(
                    &mut out,
                    &stop,
                    hold_reason::ESTOP,
                    trigger,
                    stamp,
                    mono_ns(),
                    last_seq,
                )?;
            }
            if id.has_event_from(g_est) {
                buf.clear();
                estimates.drain(&est_listener, |e| buf.push(e))?;
                for s in buf.iter() {
                    let h = s.header;
                    if end_after.is_some_and(|end| h.seq > end) {
                        // processed, by not taking it: the recorded planner had stopped
                        progress.publish(TOPIC_POSE_ESTIMATE, h.seq, out.next_seq(), h.stamp_ns)?;
                        continue;
                    }
                    stamp = h.stamp_ns;
                    last_seq = h.seq;
                    // degraded: dead-reckoned for lack of ranges, or moved without the
                    // odometry that saw it (the heading may have turned unseen: the robot
                    // stops rather than keep turning blind)
                    if s.flags & (pose_flags::DEGRADED | pose_flags::ODOMETRY_STALE) != 0 {
                        degraded_in_row += 1;
                    } else {
                        degraded_in_row = 0;
                    }
                    let est = estimate_of(s);
                    // every estimate, so that the fence hold follows the estimates whatever
                    // else holds
                    let guarded = guard.check(&est, s.flags & pose_flags::IMPLAUSIBLE != 0);
                    if guarded != last_guarded && reached.is_none() {
                        // an event, not a line per estimate
                        match guarded {
                            hold_reason::NONE => tracing::info!(
                                "{ROLE}: the estimate at ({:.2}, {:.2}) is usable again: planning",
                                s.x,
                                s.y
                            ),
                            r => tracing::warn!(
                                "{ROLE}: holding ({}): estimate at ({:.2}, {:.2}), fence {}",
                                hold_reason::name(r),
                                s.x,
                                s.y,
                                guard.fence().describe()
                            ),
                        }
                        last_guarded = guarded;
                    }
                    let (cmd, hold) = if let Some(c) = reached {
                        (c, hold_reason::NONE)
                    } else if estopped {
                        (
                            Command::stop(PlanStatus::Holding, planner.steps()),
                            hold_reason::ESTOP,
                        )
                    } else if degraded_in_row > max_degraded {
                        (
                            Command::stop(PlanStatus::Holding, planner.steps()),
                            hold_reason::DEGRADED,
                        )
                    } else if guarded != hold_reason::NONE {
                        (Command::stop(PlanStatus::Holding, planner.steps()), guarded)
                    } else {
                        let c = planner.step(&est);
                        if c.status == PlanStatus::Reached {
                            reached = Some(c);
                            tracing::info!("{ROLE}: goal reached at step {}", c.step);
                        }
                        (c, hold_reason::NONE)
                    };
                    moving = cmd.twist.v != 0.0 || cmd.twist.omega != 0.0;
                    publish(
                        &mut out,
                        &cmd,
                        hold,
                        command_trigger::ESTIMATE,
                        h.stamp_ns,
                        h.origin_mono_ns,
                        h.seq,
                    )?;
                    health.cycles += 1;
                    progress.publish(TOPIC_POSE_ESTIMATE, h.seq, out.next_seq(), h.stamp_ns)?;
                }
            } else if missed && estimates.missed_deadline() {
                let (cmd, hold) = match reached {
                    Some(c) => (c, hold_reason::NONE),
                    None => (
                        Command::stop(PlanStatus::Holding, planner.steps()),
                        hold_reason::ESTIMATE_DEADLINE,
                    ),
                };
                moving = cmd.twist.v != 0.0 || cmd.twist.omega != 0.0;
                publish(
                    &mut out,
                    &cmd,
                    hold,
                    command_trigger::ESTIMATE_DEADLINE,
                    stamp,
                    mono_ns(),
                    last_seq,
                )?;
            }
            if let Some(seq) = last_control {
                progress.publish(TOPIC_CONTROL, seq, out.next_seq(), stamp)?;
            }
            // once a second, and at once on a missed deadline
            if id.has_fired(g_tick) || estimates.health.missed_deadlines != misses {
                health.publish(health_state::RUNNING, stamp, &[estimates.health])?;
            }
            Ok(())
        })();
        err.check(r)
    })?;
    tracing::info!("{ROLE}: {}", run_result_text(&result));
    if moving {
        // the last act of a planner that stops (told to, its launcher dead, an error): wheels
        // to zero, whoever drives them
        let stop = Command::stop(PlanStatus::Holding, planner.steps());
        if let Err(e) = publish(
            &mut out,
            &stop,
            hold_reason::SHUTDOWN,
            command_trigger::SHUTDOWN,
            stamp,
            mono_ns(),
            last_seq,
        ) {
            tracing::warn!("{ROLE}: cannot publish the final zero command: {e:#}");
        }
    }
    health.finish(stamp, &[estimates.health]);
    err.into_result()
}

fn main() -> std::process::ExitCode {
    uwbnav_node::run_process(ROLE, "The planner process", run)
}
