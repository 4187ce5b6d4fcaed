//! Fault injection as a user would do it to a running robot: SIGKILL each process of a launch
//! in turn, and the launch still reaches its goal.
//!
//! Timing: this machine's host may pause it for up to ~150 ms. The test asserts what a user
//! would notice (the goal reached, the restarts, the gaps reported, nothing left in shared
//! memory), not how many samples a pause delayed.

#![allow(clippy::unwrap_used)] // a test: a missing key is a failure with its message

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use uwbnav_recording::channels::{AnySample, samples};
use uwbnav_system_tests::{Running, domain_files, goal_summary, pid_in_domain, scratch};
use uwbnav_types::samples::{name_str, pose_flags};

fn domain(tag: &str) -> String {
    format!("f{}{tag}", std::process::id())
}

#[test]
fn every_process_killed_in_turn_is_restarted_and_the_run_reaches_the_goal() {
    let dir = scratch("killall");
    let d = domain("k");
    let json = dir.join("s.json");
    let mut live = Running::recorded_launch(
        &["--time-scale", "5", "--seed", "4", "--domain", &d],
        &dir.join("run.mcap"),
        &json,
    );
    live.wait_for("time started");
    // one process every 0.2 s of real time (1 s simulated), the whole set, within the first
    // 1.2 s of the about 6 s the run takes at 5x (each fault holds the robot for a while, so
    // it takes longer). At 5x rather than 10x: a restart's real time (backoff, a fresh
    // process, its iceoryx2 node; up to about 200 ms on a loaded machine) is then 1 s of the
    // robot's time rather than 2 s, nearer a real robot's 0.2 s. (Each lost stretch of
    // odometry holds the robot, and makes its heading unknown until a driven chord finds it
    // again: at 10x too, 30 runs in 30 under two CPU hogs reached the goal.)
    // (the recorder first, so that the estimator's restart falls in the second part, which
    // is closed cleanly: the first part loses its last unflushed second)
    let order = [
        "recorder",
        "uwb-reader",
        "robot-sim",
        "encoder-reader",
        "obf-estimator",
        "apf-planner",
    ];
    for role in order {
        std::thread::sleep(Duration::from_millis(200));
        let pid = pid_in_domain(role, &d)
            .unwrap_or_else(|| panic!("no {role} in {d}"))
            .to_string();
        let st = Command::new("kill").args(["-KILL", &pid]).status().unwrap();
        assert!(st.success(), "kill {role} {pid}");
    }
    let (status, _, log) = live.finish();
    assert!(status.success(), "{log}");
    let s = goal_summary(&json, 1, &log);
    // the gaps are reported: the consumers of the killed processes missed their deadlines
    // (each process publishes its health at once on a miss), the estimator flagged the
    // estimates of the missing sweeps
    let misses = &s["deadline_misses"];
    for k in [
        "obf-estimator:uwb/range",
        "apf-planner:estimate/pose",
        "robot-sim:planner/command",
    ] {
        assert!(misses[k].as_u64().unwrap_or(0) >= 1, "{k}: {s}");
    }
    assert!(s["uwb_deadline_estimates"].as_u64().unwrap() >= 1, "{s}");
    // nothing of the domain left in shared memory
    assert!(domain_files(&d).is_empty(), "{:?}", domain_files(&d));
    // the recording is in two parts; together they miss at most a second of real time
    // (at 5x: 5 s of simulated truth at 200 Hz), plus the restart's backoff
    let parts = s["recording_parts"].as_array().unwrap();
    assert_eq!(parts.len(), 2, "{s}");
    let lost_truth = s["recorded"]["sim/truth"]["lost"].as_u64().unwrap();
    assert!(
        lost_truth <= 1_000 + 400,
        "lost {lost_truth} truth samples: {s}"
    );

    // the restarted estimator resumed from its predecessor's last estimate (never from
    // nothing): its second estimate is near the truth. It continued its predecessor's seqs:
    // the estimate topic is one publisher whose seqs only increase
    let (mut estimates, mut truth, mut health) = (Vec::new(), Vec::new(), Vec::new());
    for p in parts {
        let r = uwbnav_recording::read_file(Path::new(p.as_str().unwrap())).unwrap();
        for smp in samples(&r).unwrap() {
            match smp {
                AnySample::Estimate(e) => estimates.push(e),
                AnySample::Truth(t) => truth.push(t),
                AnySample::Health(h) if name_str(&h.process) == "obf-estimator" => health.push(h),
                _ => {}
            }
        }
    }
    let seqs: Vec<u64> = estimates.iter().map(|e| e.header.seq).collect();
    assert!(
        seqs.windows(2).all(|w| w[1] > w[0]),
        "the estimate seqs go back (a restart started again): {seqs:?}"
    );
    // the restarted incarnation: its first health sample has a new pid
    let first_pid = health.first().map(|h| h.pid);
    let reborn = health
        .iter()
        .find(|h| Some(h.pid) != first_pid)
        .unwrap_or_else(|| panic!("no health sample of a restarted estimator: {health:?}"));
    let restart = estimates
        .iter()
        .position(|e| e.header.publish_mono_ns > reborn.header.publish_mono_ns)
        .unwrap_or_else(|| panic!("no estimate after the estimator's restart: {seqs:?}"));
    let (first, second) = (estimates[restart], estimates[restart + 1]);
    assert_eq!(second.header.seq, first.header.seq + 1);
    let before = estimates[restart
        .checked_sub(1)
        .expect("an estimate before the restart")];
    let jump = (first.x - before.x).hypot(first.y - before.y);
    assert!(
        jump < 1.0,
        "resumed {jump} m away: {before:?} then {first:?}"
    );
    assert_eq!(second.flags & pose_flags::DEGRADED, 0, "{second:?}");
    let t = truth
        .iter()
        .min_by_key(|t| (t.header.stamp_ns - second.header.stamp_ns).abs())
        .unwrap();
    // near the truth as its own covariance says: a single fix's error is random (σ up to
    // 0.2 m across the hall here), so a fixed bound in metres fails now and then on a good
    // fix; a fix that did not re-acquire is metres off, thousands of standard deviations
    let (ex, ey) = (second.x - t.x, second.y - t.y);
    let (cxx, cxy, cyy) = (second.cov[0], second.cov[1], second.cov[4]);
    let det = cxx * cyy - cxy * cxy;
    let d2 = (cyy * ex * ex - 2.0 * cxy * ex * ey + cxx * ey * ey) / det;
    // χ²(2) at 1 - 10⁻⁴
    assert!(
        det > 0.0 && d2 < 18.42,
        "{} m, Mahalanobis² {d2} from the truth: {second:?} vs {t:?}",
        ex.hypot(ey)
    );
}

/// SIGTERM, what systemd and `timeout` send, ends a launch as Ctrl-C does: every process
/// stopped, the summary written ("interrupted", exit 130), within 2 s, in the run and while
/// the launch is still starting its processes alike; never a death by the signal (exit 143)
/// that leaves the domain behind, nor an error without a summary.
#[test]
fn sigterm_ends_a_launch_as_ctrl_c_does_in_the_run_and_while_it_starts() {
    use std::os::unix::process::ExitStatusExt;
    let dir = scratch("sigterm");
    for (tag, after) in [
        ("run", Duration::from_millis(1500)),
        ("start", Duration::from_millis(15)),
    ] {
        let d = domain(&format!("t{tag}"));
        let json = dir.join(format!("{tag}.json"));
        let child =
            uwbnav_system_tests::launch(&["--time-scale", "2", "--no-record", "--domain", &d])
                .arg("--summary-json")
                .arg(&json)
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap();
        std::thread::sleep(after);
        let t0 = std::time::Instant::now();
        nix::sys::signal::kill(
            nix::unistd::Pid::from_raw(child.id() as i32),
            nix::sys::signal::Signal::SIGTERM,
        )
        .unwrap();
        let out = child.wait_with_output().unwrap();
        let took = t0.elapsed();
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert_eq!(
            out.status.signal(),
            None,
            "{tag}: killed by a signal: {err}"
        );
        // 2 s, plus what a host pause may add
        assert!(
            took < Duration::from_millis(2500),
            "{tag}: {took:?} to end: {err}"
        );
        // in the run and while starting alike: exit 130 and the summary written
        assert_eq!(out.status.code(), Some(130), "{tag}: {err}");
        let s = uwbnav_system_tests::read_json(&json);
        assert_eq!(s["ended"], "interrupted", "{tag}: {s}");
        assert_eq!(s["goal_reached"], false, "{tag}: {s}");
        // nothing of the domain is left, and no process of it runs on
        std::thread::sleep(Duration::from_millis(300));
        assert!(domain_files(&d).is_empty(), "{tag}: {:?}", domain_files(&d));
        for role in uwbnav_system_tests::SIMULATED_PIPELINE {
            assert_eq!(
                pid_in_domain(role, &d),
                None,
                "{tag}: {role} outlived the launch"
            );
        }
    }
}

/// Ctrl-C on a terminal reaches the launcher and every process of its group at once: a
/// process that leaves on it before the launcher has acted on the signal is the
/// interruption, not a process that died (exit 130 and the summary, never exit 2 with
/// "exited with code 0 during the run"). Repeated: the race it guards against is narrow.
#[test]
fn ctrl_c_to_the_whole_process_group_ends_the_run_as_interrupted() {
    use std::os::unix::process::CommandExt;
    let dir = scratch("sigint-group");
    for k in 0..4 {
        let d = domain(&format!("g{k}"));
        let json = dir.join(format!("{k}.json"));
        let mut cmd =
            uwbnav_system_tests::launch(&["--time-scale", "2", "--no-record", "--domain", &d]);
        cmd.arg("--summary-json").arg(&json).process_group(0);
        let mut live = Running::spawn(&mut cmd);
        live.wait_for("time started");
        std::thread::sleep(Duration::from_millis(300 + 150 * k));
        // the whole group, as a terminal's Ctrl-C
        let pgid = nix::unistd::Pid::from_raw(-(live.child.id() as i32));
        nix::sys::signal::kill(pgid, nix::sys::signal::Signal::SIGINT).unwrap();
        let (status, _, log) = live.finish();
        assert_eq!(status.code(), Some(130), "run {k}: {log}");
        let s = uwbnav_system_tests::read_json(&json);
        assert_eq!(s["ended"], "interrupted", "run {k}: {s}");
    }
}
