//! `robot-sim`: the simulated plant of the pipeline, and the owner of simulated time.
//!
//! It waits for the launcher's start signal (every process connected), then integrates the
//! exact unicycle ([`unicycle::step`]) under the latest [`PlannerCommand`] at a fine step
//! (`pipeline.sim_step`, 5 ms), sleeping (as its `wake` strategy says: `spin` and
//! `predictive` poll the clock for the last part, for a publication on time to the µs) so
//! that simulated time runs at `--time-scale` times real time, and publishes [`GroundTruth`] after every step (and at time 0). The simulated
//! readers turn that truth into measurements. The truth is *sent* every step but its
//! listeners are *woken* only at the uwb slot boundaries (every 25 ms of simulated time): the
//! readers need it no more often, and waking three processes at 2 kHz (at `--time-scale 10`)
//! would only load the CPUs the latency-critical hops run on. The readers drain every step's
//! sample at each wake-up (the queues hold 64).
//!
//! Without commands for longer than their deadline (the planner died or stalled) it stops
//! the robot (zero velocity), as a motor driver's watchdog does. Restarted by the launcher, it
//! resumes from the last truth (`--resume`) instead of starting the run again.
//!
//! When the host stalls it (or the machine is paused) by more than 20 ms of real time, it does
//! not race to catch up: simulated time slips, the step counts as an overrun, and the
//! pipeline sees a pause rather than a burst.

use std::time::Duration;

use anyhow::Result;
use clap::Parser;
use unicycle::{Pose, Twist};
use uwbnav_node::{HealthReporter, NodeArgs, exit_code, mono_ns, s_to_ns};
use uwbnav_types::samples::*;

const ROLE: &str = "robot-sim";
/// Beyond this lag behind schedule (real time) simulated time slips instead of catching up.
const MAX_LAG: Duration = Duration::from_millis(20);

/// The simulated robot (plant) and the owner of simulated time.
#[derive(Debug, Parser)]
#[command(name = "robot-sim", version, about)]
struct Cli {
    #[command(flatten)]
    node: NodeArgs,
    /// Resume a run instead of starting one: simulated time (ns) and the true pose
    /// `T_NS,X,Y,THETA` (the launcher passes the last truth when it restarts robot-sim).
    #[arg(long, value_name = "T_NS,X,Y,THETA")]
    resume: Option<uwbnav_node::ResumeTruth>,
}

fn run(cli: Cli) -> Result<()> {
    let (lf, ipc) = uwbnav_node::start(ROLE, &cli.node)?;
    let resume = cli.resume.map(|r| (r.t_ns, Pose::new(r.x, r.y, r.theta)));
    let k = cli.node.time_scale;
    let step_s = lf.pipeline.sim_step;
    let step_ns = s_to_ns(step_s);
    let step_real_ns = (step_s * 1e9 / k).round() as u64;
    let (control_listener, mut control) = ipc.subscriber::<Control>(TOPIC_CONTROL)?;
    let (cmd_listener, mut commands) = ipc.subscriber::<PlannerCommand>(TOPIC_PLANNER_COMMAND)?;
    let mut out = ipc.publisher::<GroundTruth>(TOPIC_GROUND_TRUTH)?;
    let mut health = HealthReporter::new(&ipc, ROLE)?;
    health.publish(health_state::READY, 0, &[commands.health])?;

    // wait for the start signal (or a signal to stop)
    let mut started = false;
    while !started {
        match uwbnav_node::sleep(&ipc, Duration::from_millis(5)) {
            true => {}
            false => {
                tracing::info!("{ROLE}: stopped before the start");
                health.finish(0, &[commands.health]);
                return Ok(());
            }
        }
        control.drain(&control_listener, |c| {
            if c.command == control_command::START {
                started = true;
            }
        })?;
    }

    let (mut t_ns, mut pose) =
        resume.unwrap_or((0, Pose::new(lf.start.x, lf.start.y, lf.start.theta)));
    if resume.is_some() {
        tracing::info!("{ROLE}: resuming at t = {:.3} s", t_ns as f64 * 1e-9);
    }
    let mut twist = Twist::ZERO;
    let mut cmd_seq = 0u64;
    let slot_ns = s_to_ns(lf.rates.uwb_slot);
    let publish = |out: &mut uwbnav_node::Output<GroundTruth>,
                   t_ns: i64,
                   pose: Pose,
                   twist: Twist,
                   dt: f64,
                   cause: u64|
     -> Result<()> {
        out.send(t_ns, mono_ns(), cause, |header| GroundTruth {
            header,
            x: pose.x,
            y: pose.y,
            theta: pose.theta,
            v: twist.v,
            omega: twist.omega,
            dt,
        })?;
        if t_ns % slot_ns == 0 {
            out.notify()?;
        }
        Ok(())
    };
    publish(&mut out, t_ns, pose, twist, 0.0, 0)?;
    let mut origin = mono_ns();
    let mut n: u64 = 0;
    let mut last_health = origin;
    let command_deadline_ns = (lf.rates.ts * lf.pipeline.deadline_tolerance * 1e9 / k) as u64;
    let mut last_cmd_mono: Option<u64> = None;
    let mut misses_in_row = 0u64;
    let wake = uwbnav_node::wake_strategy(&lf, ROLE);
    let mut reported_misses = 0u64;
    loop {
        let target = origin + (n + 1) * step_real_ns;
        let now = mono_ns();
        if now < target {
            if !uwbnav_node::wake::sleep_until(&ipc, wake, target) {
                break;
            }
        } else if now - target > MAX_LAG.as_nanos() as u64 {
            health.overruns += 1;
            origin += now - target;
        }
        commands.drain(&cmd_listener, |c| {
            if c.v.is_finite() && c.omega.is_finite() {
                twist = Twist::new(c.v, c.omega);
                cmd_seq = c.header.seq;
            }
            last_cmd_mono = Some(mono_ns());
            misses_in_row = 0;
        })?;
        let now = mono_ns();
        if let Some(last) = last_cmd_mono
            && now.saturating_sub(last) > command_deadline_ns * (misses_in_row + 1)
        {
            // the motor driver's safe stop: without commands the robot does not drive on
            misses_in_row += 1;
            commands.missed_deadline();
            twist = Twist::ZERO;
        }
        pose = unicycle::step(pose, twist, step_s);
        t_ns += step_ns;
        n += 1;
        health.cycles += 1;
        publish(&mut out, t_ns, pose, twist, step_s, cmd_seq)?;
        // once a second, and at once on a missed deadline
        if now.saturating_sub(last_health) >= 1_000_000_000
            || commands.health.missed_deadlines != reported_misses
        {
            reported_misses = commands.health.missed_deadlines;
            last_health = now;
            health.publish(health_state::RUNNING, t_ns, &[commands.health])?;
        }
    }
    tracing::info!("{ROLE}: stopped at t = {:.3} s", t_ns as f64 * 1e-9);
    health.finish(t_ns, &[commands.health]);
    Ok(())
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    exit_code(ROLE, run(cli))
}
