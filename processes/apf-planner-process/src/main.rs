//! `apf-planner`: the planning process of the pipeline.
//!
//! One [`PlannerCommand`] per [`PoseEstimate`]. What to command is the library's
//! [`PlannerNode`] (its module doc lists the rules: the estimate deadline, the degraded
//! streak, the guard's holds, the goal reached, the emergency stop, shutdown); this shell
//! subscribes to the estimates and the control topic, calls the node, publishes what it
//! returns and logs what changed. A planner restarted during an emergency stop starts held
//! (`--estop-latched`). In lockstep replay (`--lockstep`) the wall-clock deadline is not
//! acted on: the replayer's control messages stand for the recorded run's clock.
//!
//! The command's header carries the estimate's stamp and `origin_mono_ns` (the acquisition of
//! the newest range used) so that `publish_mono_ns - origin_mono_ns` is the end-to-end latency.

use anyhow::Result;
use apf_planner::{ControlEffect, PlannerNode, Publish, wire};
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
    p: &Publish,
    stamp: i64,
    origin: u64,
    cause: u64,
) -> Result<u64> {
    out.publish(stamp, origin, cause, |header| {
        wire::sample_of(&p.command, header, p.hold, p.trigger)
    })
}

fn run(node: NodeArgs, flags: Flags) -> Result<()> {
    let Flags {
        lockstep: Lockstep { lockstep },
        estop: EstopLatched { estop_latched },
    } = flags;
    let (lf, ipc) = uwbnav_node::start(ROLE, &node)?;
    let mut planner = PlannerNode::from_config(&lf, lockstep, estop_latched);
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
    // the control messages of one wake-up, acted on after the drain (publishing returns errors)
    let mut controls: Vec<Control> = Vec::with_capacity(uwbnav_node::BUFFER);
    let (mut stamp, mut last_seq) = (0i64, 0u64);
    let mut err = FirstError::default();
    let result = waker.run(|id| {
        let r = (|| -> Result<()> {
            let mut missed = !lockstep && id.has_missed_deadline(g_est);
            let misses = estimates.health.missed_deadlines;
            let mut last_control = None;
            if id.has_event_from(g_ctl) {
                controls.clear();
                control.drain(&ctl_listener, |c| controls.push(c))?;
            }
            for c in controls.drain(..) {
                last_control = Some(c.header.seq);
                match planner.on_control(&c) {
                    ControlEffect::None => {}
                    ControlEffect::Deadline => missed = true,
                    ControlEffect::Estop(engaged, p) => {
                        if engaged {
                            tracing::warn!("{ROLE}: emergency stop: holding until it is released");
                        } else {
                            tracing::warn!("{ROLE}: emergency stop released: planning again");
                        }
                        publish(&mut out, &p, stamp, mono_ns(), last_seq)?;
                    }
                }
            }
            if id.has_event_from(g_est) {
                buf.clear();
                estimates.drain(&est_listener, |e| buf.push(e))?;
                for s in buf.iter() {
                    let h = s.header;
                    let Some(d) = planner.on_estimate(s) else {
                        // processed, by not taking it: the recorded planner had stopped
                        progress.publish(TOPIC_POSE_ESTIMATE, h.seq, out.next_seq(), h.stamp_ns)?;
                        continue;
                    };
                    stamp = h.stamp_ns;
                    last_seq = h.seq;
                    // an event, not a line per estimate
                    match d.guard_changed {
                        None => {}
                        Some(hold_reason::NONE) => tracing::info!(
                            "{ROLE}: the estimate at ({:.2}, {:.2}) is usable again: planning",
                            s.x,
                            s.y
                        ),
                        Some(r) => tracing::warn!(
                            "{ROLE}: holding ({}): estimate at ({:.2}, {:.2}), fence {}",
                            hold_reason::name(r),
                            s.x,
                            s.y,
                            planner.guard().fence().describe()
                        ),
                    }
                    if d.reached {
                        tracing::info!("{ROLE}: goal reached at step {}", d.publish.command.step);
                    }
                    publish(&mut out, &d.publish, h.stamp_ns, h.origin_mono_ns, h.seq)?;
                    health.cycles += 1;
                    progress.publish(TOPIC_POSE_ESTIMATE, h.seq, out.next_seq(), h.stamp_ns)?;
                }
            } else if missed && estimates.missed_deadline() {
                let p = planner.on_deadline();
                publish(&mut out, &p, stamp, mono_ns(), last_seq)?;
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
    // the last act of a planner that stops (told to, its launcher dead, an error): wheels to
    // zero, whoever drives them
    if let Some(p) = planner.on_shutdown()
        && let Err(e) = publish(&mut out, &p, stamp, mono_ns(), last_seq)
    {
        tracing::warn!("{ROLE}: cannot publish the final zero command: {e:#}");
    }
    health.finish(stamp, &[estimates.health]);
    err.into_result()
}

fn main() -> std::process::ExitCode {
    uwbnav_node::run_process(ROLE, "The planner process", run)
}
