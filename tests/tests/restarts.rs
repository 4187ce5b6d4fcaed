//! "Any process can die and the robot stays safe", as the harshest user of a robot
//! computer meets it: every process of the hardware-in-the-loop set killed once in a run, an
//! emergency stop during the motor-driver's restart, a lockstep replay of a run with
//! restarts, a simulator stopped with SIGSTOP, a reader restarted mid-run. Every test runs
//! the real binaries.
//!
//! Timing: this machine's host may pause it for up to ~150 ms. The bounds below are the
//! issue's targets plus that allowance.

#![allow(clippy::unwrap_used)] // a test: a missing key is a failure with its message

use std::path::Path;
use std::time::Duration;

use uwbnav_recording::channels::{AnySample, samples};
use uwbnav_system_tests::{
    PipelineArgs, Running, lockstep_replay, pid_in_domain, project_root, read_json, run, scratch,
    show, stderr, stdout, uwbnav,
};
use uwbnav_types::samples::*;

fn domain(tag: &str) -> String {
    format!("r{}{tag}", std::process::id())
}

fn signal(role: &str, domain: &str, sig: nix::sys::signal::Signal) -> i32 {
    let pid = pid_in_domain(role, domain).unwrap_or_else(|| panic!("no {role} in {domain}"));
    nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), sig).unwrap();
    pid
}

/// Every sample of the parts of a recording, in order.
fn all_samples(parts: &[&Path]) -> Vec<AnySample> {
    parts
        .iter()
        .flat_map(|p| samples(&uwbnav_recording::read_file(p).unwrap()).unwrap())
        .collect()
}

/// Kill the estimator and the uwb-reader of a simulated run mid-run: the restarted
/// estimator resumes from its predecessor's last estimate (never from x = 0), and a lockstep
/// replay of the recording reproduces what the restarted processes did, bit for bit.
#[test]
fn a_lockstep_replay_of_a_run_with_restarts_reproduces_it() {
    use nix::sys::signal::Signal::SIGKILL;
    let dir = scratch("restart-replay");
    let d = domain("rr");
    let (rec, json) = (dir.join("r.mcap"), dir.join("r.json"));
    let mut live = Running::recorded_launch(
        &["--time-scale", "4", "--seed", "3", "--domain", &d],
        &rec,
        &json,
    );
    live.wait_for("time started");
    std::thread::sleep(Duration::from_millis(1500));
    signal("obf-estimator", &d, SIGKILL);
    std::thread::sleep(Duration::from_millis(1500));
    signal("uwb-reader", &d, SIGKILL);
    let (status, _, log) = live.finish();
    assert!(status.success(), "{log}");
    let s = read_json(&json);
    for role in ["obf-estimator", "uwb-reader"] {
        let p = uwbnav_system_tests::summary_process(&s, role);
        assert_eq!(p["restarts"], 1, "{role}: {s}");
    }

    // the restarted estimator went on from where its predecessor was
    let recorded = all_samples(&[&rec]);
    let resume = recorded
        .iter()
        .find_map(|x| match x {
            AnySample::Progress(p) if name_str(&p.input) == PROGRESS_RESUME => Some(*p),
            _ => None,
        })
        .unwrap_or_else(|| panic!("no resumption announced: {log}"));
    let estimates: Vec<PoseEstimate> = recorded
        .iter()
        .filter_map(|x| match x {
            AnySample::Estimate(e) => Some(*e),
            _ => None,
        })
        .collect();
    let i = estimates
        .iter()
        .position(|e| e.header.seq == resume.watermark)
        .unwrap_or_else(|| panic!("resumed from estimate {}: not recorded", resume.watermark));
    let (before, after) = (estimates[i], estimates[i + 1]);
    // near where its predecessor was, given the time the restart took (the robot drives on
    // at up to v_max = 1 m/s until the planner's deadline holds it; a loaded machine makes a
    // restart 0.7 s of the robot's time at 4x); from x = 0 it would be 8 m off
    let jump = (after.x - before.x).hypot(after.y - before.y);
    let dt_s = (after.header.stamp_ns - before.header.stamp_ns) as f64 * 1e-9;
    assert!(
        jump < 0.3 + 1.0 * dt_s && after.cov[0] < 1.0,
        "the restarted estimator did not resume ({jump:.2} m in {dt_s:.2} s): {before:?} \
         then {after:?}"
    );
    // stamps never go back, across the restart too
    assert!(
        estimates
            .windows(2)
            .all(|w| w[1].header.stamp_ns >= w[0].header.stamp_ns)
    );

    let again = dir.join("re.mcap");
    let o = run(lockstep_replay(&rec, &domain("rp")).record(&again));
    assert!(o.status.success(), "{}", show(&o));
    assert!(
        stderr(&o).contains("resumed from estimate"),
        "the replay did not repeat the resumption: {}",
        show(&o)
    );
    let o = run(uwbnav().arg("diff").arg(&rec).arg(&again));
    assert!(o.status.success(), "the replay differs: {}", show(&o));
}

/// A recording in which the planner was restarted cannot be replayed in lockstep (what it
/// restarted from is not recorded): the replay says so and exits non-zero.
#[test]
fn a_lockstep_replay_names_a_restart_it_cannot_reproduce() {
    use nix::sys::signal::Signal::SIGKILL;
    let dir = scratch("restart-planner");
    let d = domain("rq");
    let (rec, json) = (dir.join("r.mcap"), dir.join("r.json"));
    let mut live = Running::recorded_launch(
        &["--time-scale", "8", "--seed", "5", "--domain", &d],
        &rec,
        &json,
    );
    live.wait_for("time started");
    std::thread::sleep(Duration::from_millis(700));
    signal("apf-planner", &d, SIGKILL);
    let (status, _, log) = live.finish();
    assert!(status.success(), "{log}");
    let o = run(&mut lockstep_replay(&rec, &domain("rs")));
    assert!(!o.status.success(), "{}", show(&o));
    let err = stderr(&o);
    assert!(
        err.contains("apf-planner was restarted") && err.contains("does not reproduce"),
        "{}",
        show(&o)
    );
}

/// robot-sim stopped with SIGSTOP for a while and an encoder-reader restarted: the
/// pipeline's time never goes back, nothing is published over and over while everything
/// stands, and the restarted reader does not burst the periods it missed.
#[test]
fn time_never_goes_back_and_a_restarted_reader_does_not_burst() {
    use nix::sys::signal::Signal::{SIGCONT, SIGKILL, SIGSTOP};
    let dir = scratch("restart-time");
    let d = domain("rt");
    let (rec, json) = (dir.join("r.mcap"), dir.join("r.json"));
    let mut live = Running::recorded_launch(
        &["--time-scale", "2", "--seed", "6", "--domain", &d],
        &rec,
        &json,
    );
    live.wait_for("time started");
    std::thread::sleep(Duration::from_millis(1500));
    signal("encoder-reader", &d, SIGKILL);
    std::thread::sleep(Duration::from_millis(1500));
    signal("robot-sim", &d, SIGSTOP);
    std::thread::sleep(Duration::from_millis(1500));
    signal("robot-sim", &d, SIGCONT);
    let (status, _, log) = live.finish();
    assert!(status.success(), "{log}");
    let recorded = all_samples(&[&rec]);
    let mut estimates: Vec<PoseEstimate> = recorded
        .iter()
        .filter_map(|x| match x {
            AnySample::Estimate(e) => Some(*e),
            _ => None,
        })
        .collect();
    estimates.sort_by_key(|e| e.header.seq);
    for w in estimates.windows(2) {
        assert!(
            w[1].header.stamp_ns >= w[0].header.stamp_ns,
            "time went back: estimate {} at {} ns after {} at {} ns",
            w[1].header.seq,
            w[1].header.stamp_ns,
            w[0].header.seq,
            w[0].header.stamp_ns
        );
    }
    // while robot-sim stood (1.5 s real, nothing new), no stamp repeats more than a few times
    let mut most = 1;
    let mut run_len = 1;
    for w in estimates.windows(2) {
        run_len = if w[1].header.stamp_ns == w[0].header.stamp_ns {
            run_len + 1
        } else {
            1
        };
        most = most.max(run_len);
    }
    assert!(most <= 3, "{most} estimates with one stamp");
    // the restarted encoder-reader: no two odometry samples less than Ts/2 apart
    let mut odometry: Vec<WheelOdometry> = recorded
        .iter()
        .filter_map(|x| match x {
            AnySample::Odometry(o) => Some(*o),
            _ => None,
        })
        .collect();
    odometry.sort_by_key(|o| o.header.seq);
    let closest = odometry
        .windows(2)
        .map(|w| w[1].header.stamp_ns - w[0].header.stamp_ns)
        .min()
        .unwrap();
    assert!(
        closest >= 50_000_000,
        "odometry samples {closest} ns apart: a burst"
    );
}

/// The robot's process set on its fake robot, each process SIGKILLed once during the
/// mission (the fake robot, the robot's own hardware, too), with an emergency stop during the
/// motor-driver's restart: every restart resumes (encoder polling, truth, estimates), the
/// stop holds through it and is acknowledged by the restarted driver, the robot reaches the
/// goal, and the stop of the truth while the fake robot restarted is named.
#[test]
fn every_process_of_the_robot_killed_once_and_the_robot_reaches_the_goal() {
    robot_killed_process_by_process("launch/robot-hil.toml", "rh");
}

/// The same with the fake devices as unkind as real ones: the restarted motor-driver's open
/// resets the board (1.6 s of silence), and the stop still holds through it.
#[test]
fn every_process_of_the_robot_killed_once_with_harsh_devices_and_the_robot_reaches_the_goal() {
    robot_killed_process_by_process("launch/robot-hil-harsh.toml", "rhh");
}

fn robot_killed_process_by_process(file: &str, tag: &str) {
    use nix::sys::signal::Signal::SIGKILL;
    let dir = scratch(&format!("restart-{tag}"));
    let d = domain(tag);
    let (rec, json) = (dir.join("r.mcap"), dir.join("r.json"));
    let hil = project_root().join(file);
    let mut cmd = uwbnav_system_tests::launch(&["--domain", &d]);
    cmd.arg(&hil).record(&rec).summary_json(&json);
    let mut live = Running::spawn(&mut cmd);
    live.wait_for("time started");
    // the robot's hardware first (its last incarnation then scores the rest of the run)
    std::thread::sleep(Duration::from_millis(3000));
    signal("fake-robot", &d, SIGKILL);
    // the motor-driver, with the emergency stop during its restart
    std::thread::sleep(Duration::from_millis(3000));
    signal("motor-driver", &d, SIGKILL);
    let o = run(uwbnav().args(["estop", "--domain", &d]));
    assert!(o.status.success(), "{}", show(&o));
    let out = stdout(&o);
    assert!(out.contains("stopped the wheels"), "{}", show(&o));
    assert!(!out.contains("no motor-driver"), "{}", show(&o));
    std::thread::sleep(Duration::from_millis(1500));
    let o = run(uwbnav().args(["estop", "--release", "--domain", &d]));
    assert!(o.status.success(), "{}", show(&o));
    for role in ["uwb-reader", "obf-estimator", "apf-planner", "recorder"] {
        std::thread::sleep(Duration::from_millis(2500));
        signal(role, &d, SIGKILL);
    }
    let (status, _, log) = live.finish();
    assert!(status.success(), "{log}");
    let s = read_json(&json);
    assert_eq!(s["goal_reached"], true, "{s}\n{log}");
    for p in s["processes"].as_array().unwrap() {
        assert_eq!(p["restarts"], 1, "{p}: {s}");
        assert_eq!(p["exit_code"], 0, "{p}: {s}");
    }
    let h = &s["hil"];
    // the restarted driver polled the encoders again (one `e` per Ts, a frame every 33 ms),
    // counted by the restarted fake robot since its own start
    let (reads, frames) = (
        h["encoder_reads"].as_f64().unwrap(),
        h["frames"].as_f64().unwrap(),
    );
    assert!(
        reads >= 0.5 * frames / 3.3,
        "{reads} reads for {frames} frames: {h}"
    );
    assert!(h["travelled_m"].as_f64().unwrap() < 10.0, "{h}");
    // the emergency stop during the driver's restart: zero within 100 ms, under 5 cm
    // (plus what a host pause may add: 150 ms at 0.3 m/s)
    let zero = h["estop_to_zero_ms"].as_f64().unwrap_or(f64::INFINITY);
    assert!(zero <= 100.0 + 150.0, "e-stop to zero {zero} ms: {h}");
    let moved = h["moved_during_estop_m"].as_f64().unwrap();
    assert!(
        moved <= 0.05 + 0.045,
        "moved {moved} m during the e-stop: {h}"
    );
    // the fake robot's restart stops the truth (named when longer than 0.25 s: a quick
    // restart may be shorter); nothing else does
    let gaps = s["truth_gaps"].as_array().unwrap();
    assert!(gaps.len() <= 1, "the truth gaps: {gaps:?}: {s}");
    for g in gaps {
        let (from, to) = (g["from_s"].as_f64().unwrap(), g["to_s"].as_f64());
        assert!(to.is_some_and(|t| t - from > 0.25), "{g}: {s}");
    }
}
