//! `uwbnav estop`: the emergency stop of a running pipeline, from any terminal of the robot
//! computer.
//!
//! It joins the pipeline's domain as one more iceoryx2 node, publishes a
//! [`control_command::ESTOP`] (or, with `--release`, [`control_command::ESTOP_RELEASE`]) on
//! the control topic and waits for the acknowledgements: the wheels' driver's (the
//! motor-driver has sent `m 0 0` and the board has answered; on a ROS 2 robot the ros2-bridge
//! has published a zero on `/cmd_vel`; one being restarted, which the launcher's roles in the
//! domain lock name, acknowledges once it is back) and the planner's (it holds, reason
//! "estop"). Both are a progress watermark on the control topic published after the request.
//! The stop is latched in the driver: it refuses motion until a release, whoever sent the
//! stop, and a driver or planner restarted meanwhile starts latched (the launcher knows). The
//! estimator keeps estimating. The stop and its release are in the recording (the control
//! topic, and the planner's commands with their trigger and hold reason) and in the launch
//! summary (`estop`).
//!
//! A sample lives in its publisher's shared memory: once this command exits, a subscriber that
//! had not read it never will. So it also waits for the observers that must see the stop (each
//! acknowledges with the same watermark once it has read it): the launcher (the summary counts
//! it), the recorder (it is in the recording) and a HIL fake robot (its score times it), and
//! lets go of the sample the moment the last of them has it, never on a guess.
//!
//! Exit codes: 0 acknowledged (by the wheels' driver, or by the planner in a pipeline without
//! one: a simulation), 1 not acknowledged within `--timeout`, 2 no such pipeline or a usage
//! error.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Result, bail};
use uwbnav_node::{Ipc, mono_ns};
use uwbnav_types::samples::*;

/// The observers that must read a stop before its sample may go, besides the motor-driver
/// and the planner that act on it: the name each acknowledges under, and what it does with it.
const OBSERVERS: [(&str, &str); 3] = [
    ("launcher", "the summary"),
    ("recorder", "the recording"),
    ("fake-robot", "the HIL score"),
];

/// Emergency stop: stop the robot's wheels at once and hold them until released.
///
/// The motor-driver zeroes the wheels (`m 0 0`) and refuses motion until `uwbnav estop
/// --release`; the planner holds with the reason "estop"; the estimator keeps estimating. Run
/// it from any terminal of the robot computer, as the same user as the launch.
///
/// Exit codes: 0 acknowledged (by the motor-driver; by the planner alone in a pipeline without
/// one), 1 not acknowledged within --timeout, 2 no such pipeline or a usage error.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The pipeline's domain (the launch's --domain). Default: the one pipeline running.
    #[arg(long, value_name = "NAME")]
    pub domain: Option<String>,
    /// Release the emergency stop: the next planner command moves the robot again.
    #[arg(long)]
    pub release: bool,
    /// Wait this long for the acknowledgements, s.
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    pub timeout: f64,
}

/// Run the command.
pub fn main(args: Args) -> Result<ExitCode> {
    if !(args.timeout.is_finite() && args.timeout > 0.0 && args.timeout <= 60.0) {
        bail!(
            "bad --timeout {}: expected seconds, 0 < S <= 60",
            args.timeout
        );
    }
    let live = crate::observe::find_pipeline(args.domain.as_deref(), "nothing to stop")?;
    let running = |name: &str| {
        live.processes
            .iter()
            .any(|p| p.ends_with(&format!("({name})")))
    };
    // a process of the pipeline that is being restarted holds nothing for a moment: the
    // launcher's roles say it is there (and it starts latched, or is told again once ready)
    let has = |name: &str| running(name) || live.roles.iter().any(|r| r == name);
    // the process that drives the wheels: the motor-driver, or the ros2-bridge of a ROS 2
    // robot (it zeroes /cmd_vel)
    let wheels = crate::procs::WHEEL_DRIVERS
        .into_iter()
        .find(|r| has(r))
        .unwrap_or("motor-driver");
    let (driver, planner) = (has(wheels), has("apf-planner"));
    // the launcher owns the domain's lock (a replay's owner observes nothing)
    let launched = live.owner.split_whitespace().any(|w| w == "launch");
    let observers: Vec<(&str, &str)> = OBSERVERS
        .into_iter()
        .filter(|(name, _)| {
            if *name == "launcher" {
                launched
            } else {
                has(name)
            }
        })
        .collect();
    let mut seen: Vec<Option<f64>> = vec![None; observers.len()];
    let restarting = driver && !running(wheels);
    let ipc = Ipc::join(&live, "estop")?;
    let mut progress = ipc.poller::<Progress>(TOPIC_PROGRESS)?;
    let mut control = ipc.publisher::<Control>(TOPIC_CONTROL)?;
    let (command, what) = if args.release {
        (control_command::ESTOP_RELEASE, "release")
    } else {
        (control_command::ESTOP, "emergency stop")
    };
    let sent = mono_ns();
    control.publish(0, sent, 0, |header| Control {
        header,
        command,
        reserved: 0,
        input: [0; NAME_LEN],
    })?;
    let t0 = Instant::now();
    let timeout = Duration::from_secs_f64(args.timeout);
    let (mut driver_ms, mut planner_ms) = (None, None);
    while t0.elapsed() < timeout
        && (driver && driver_ms.is_none()
            || planner && planner_ms.is_none()
            || seen.iter().any(Option::is_none))
    {
        progress.poll(|p| {
            if name_str(&p.input) != TOPIC_CONTROL || p.header.publish_mono_ns < sent {
                return;
            }
            let ms = (p.header.publish_mono_ns - sent) as f64 * 1e-6;
            let who = name_str(&p.process);
            match who.as_str() {
                w if w == wheels => driver_ms = driver_ms.or(Some(ms)),
                "apf-planner" => planner_ms = planner_ms.or(Some(ms)),
                _ => {
                    if let Some(i) = observers.iter().position(|(n, _)| *n == who) {
                        seen[i] = seen[i].or(Some(ms));
                    }
                }
            }
        })?;
        std::thread::sleep(Duration::from_millis(1));
    }
    // every observer has it (or the time is up): the sample may go
    drop(control);
    let domain = &live.domain;
    let mut lines = Vec::new();
    match (driver, driver_ms) {
        (true, Some(ms)) if args.release => {
            lines.push(format!("{wheels} released the wheels ({ms:.1} ms)"))
        }
        (true, Some(ms)) => lines.push(format!(
            "{wheels}{} stopped the wheels{} {ms:.1} ms after the request and refuses motion",
            if restarting { " (restarting)" } else { "" },
            if wheels == "ros2-bridge" {
                " (a zero on /cmd_vel)"
            } else {
                ""
            }
        )),
        (true, None) => lines.push(format!(
            "{wheels} did NOT acknowledge within {:.1} s{}",
            args.timeout,
            if restarting {
                " (it is being restarted: it starts with the stop latched)"
            } else {
                ""
            }
        )),
        (false, _) => lines.push("no motor-driver in this pipeline (simulated wheels)".into()),
    }
    match (planner, planner_ms) {
        (true, Some(ms)) if args.release => {
            lines.push(format!("apf-planner plans again ({ms:.1} ms)"))
        }
        (true, Some(ms)) => lines.push(format!("apf-planner holds, reason estop ({ms:.1} ms)")),
        (true, None) => lines.push(format!(
            "apf-planner did not acknowledge within {:.1} s",
            args.timeout
        )),
        (false, _) => {}
    }
    let (had, missed): (Vec<_>, Vec<_>) =
        observers.iter().zip(&seen).partition(|(_, s)| s.is_some());
    if !had.is_empty() {
        let slowest = had.iter().filter_map(|(_, s)| **s).fold(0.0, f64::max);
        lines.push(format!(
            "seen by {} ({slowest:.1} ms)",
            had.iter()
                .map(|((n, _), _)| *n)
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    for ((name, what), _) in &missed {
        lines.push(format!(
            "NOT seen by the {name} within {:.1} s: it may be missing from {what}",
            args.timeout
        ));
    }
    let ok = if driver {
        driver_ms.is_some()
    } else {
        planner_ms.is_some()
    };
    println!(
        "uwbnav estop: {what} {} in domain {domain}: {}",
        if ok {
            "acknowledged"
        } else {
            "NOT acknowledged"
        },
        lines.join("; ")
    );
    if ok && !args.release {
        println!("uwbnav estop: release it with `uwbnav estop --release --domain {domain}`");
    }
    Ok(if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
