//! Operating a pipeline on the robot computer, as its engineer does: `uwbnav doctor` before a
//! launch, `uwbnav topic list|echo|hz` and `uwbnav top` into a running one. The figures the
//! observers print are checked against the run's own summary, and a run watched from start
//! to end keeps its deadlines, loses nothing and leaves nothing behind. The package and its
//! service are tested by `tests/package.sh`.
//!
//! Timing: this machine's host may pause it for up to ~150 ms, and the other tests load both
//! cores: rates are compared with a tolerance that covers a pause within the measured window,
//! and the watched run may miss a deadline only where a stall monitor in the test saw the
//! machine stall too.

#![allow(clippy::unwrap_used)] // a test: a missing key is a failure with its message

use std::os::unix::fs::PermissionsExt;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use serde_json::Value;
use uwbnav_system_tests::{
    PipelineArgs, Running, TempUser, launch, pid_in_domain, project_root, read_json, run, scratch,
    show, stdout, uwbnav,
};

fn domain(tag: &str) -> String {
    format!("op{}{tag}", std::process::id())
}

/// `uwbnav ARGS --domain D`, run to its end, in the user's own runtime directory (a
/// terminal's, whatever the launch's was).
fn observe(args: &[&str], d: &str) -> std::process::Output {
    run(uwbnav()
        .args(args)
        .args(["--domain", d])
        .env_remove("UWBNAV_RUNTIME_DIR"))
}

/// The robot launch file with its two serial devices at `uwb` and `base`.
fn robot_file(dir: &Path, uwb: &Path, base: &Path) -> std::path::PathBuf {
    let text = std::fs::read_to_string(project_root().join("launch/robot-dwm1001.toml")).unwrap();
    let text = text
        .replacen("\"/dev/ttyUSB0\"", &format!("\"{}\"", base.display()), 1)
        .replacen("\"/dev/ttyACM0\"", &format!("\"{}\"", uwb.display()), 1);
    let p = dir.join("robot.toml");
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn doctor_finds_the_simulated_default_ready() {
    let o = run(uwbnav().arg("doctor"));
    let out = stdout(&o);
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    for check in [
        "ok   launch file launch/hall-40m.toml",
        "ok   process binaries in ",
        "ok   serial devices: none",
        "ok   /dev/shm: ",
        "ok   runtime directory ",
        "info cpu governor: ",
    ] {
        assert!(out.contains(check), "no `{check}`:\n{out}");
    }
    assert!(!out.contains("FAIL"), "{out}");
    assert!(
        out.lines()
            .last()
            .unwrap()
            .starts_with("doctor: this host can run launch/hall-40m.toml"),
        "{out}"
    );
}

#[test]
fn doctor_names_a_missing_device_and_its_fix() {
    let dir = scratch("doctor-missing");
    let gone = dir.join("ttyACM-gone");
    let lf = robot_file(&dir, &gone, Path::new("/dev/null"));
    let o = run(uwbnav().arg("doctor").arg(&lf));
    let out = stdout(&o);
    assert_eq!(o.status.code(), Some(1), "{}", show(&o));
    assert!(
        out.contains(&format!(
            "FAIL uwb.device = {} (uwb-reader): No such file or directory",
            gone.display()
        )),
        "{out}"
    );
    assert!(
        out.contains("fix: plug the device in and name it by a path that stays"),
        "{out}"
    );
    // /dev/null is a character device root may open
    assert!(
        out.contains("ok   robot.base.device = /dev/null (motor-driver): crw-rw-rw- root:root"),
        "{out}"
    );
    assert!(
        out.lines()
            .last()
            .unwrap()
            .starts_with("doctor: 1 problem stops "),
        "{out}"
    );
}

#[test]
fn doctor_names_the_group_a_user_needs_for_a_device() {
    let user = TempUser::new("dr");
    let dir = scratch("doctor-group");
    std::fs::set_permissions(&*dir, std::fs::Permissions::from_mode(0o755)).unwrap();
    // a character device (the null device's numbers) of group dialout, as a tty is
    let tty = dir.join("ttyUSB-dialout");
    let o = run(Command::new("mknod").arg(&tty).args(["c", "1", "3"]));
    assert!(o.status.success(), "{}", show(&o));
    let o = run(Command::new("chgrp").arg("dialout").arg(&tty));
    assert!(o.status.success(), "{}", show(&o));
    std::fs::set_permissions(&tty, std::fs::Permissions::from_mode(0o660)).unwrap();
    let lf = robot_file(&dir, Path::new("/dev/null"), &tty);
    let rt = dir.join("rt");
    std::fs::create_dir(&rt).unwrap();
    std::fs::set_permissions(&rt, std::fs::Permissions::from_mode(0o700)).unwrap();
    nix::unistd::chown(&rt, Some(user.uid.into()), None).unwrap();
    let o = run(Command::new("runuser")
        .args(["-u", &user.name, "--"])
        .arg(uwbnav_system_tests::binary("uwbnav"))
        .arg("doctor")
        .arg(&lf)
        .env("UWBNAV_RUNTIME_DIR", &rt)
        .current_dir(&*dir));
    let out = stdout(&o);
    assert_eq!(o.status.code(), Some(1), "{}", show(&o));
    assert!(
        out.contains(&format!(
            "FAIL robot.base.device = {} (motor-driver): crw-rw---- root:dialout: user {} may \
             not open it",
            tty.display(),
            user.name
        )),
        "{out}"
    );
    assert!(
        out.contains(&format!(
            "fix: add {0} to the group dialout (`sudo usermod -aG dialout {0}`",
            user.name
        )),
        "{out}"
    );
    // the runtime directory is the user's; the real-time settings, unprivileged, a warning
    assert!(
        out.contains(&format!("ok   runtime directory {}", rt.display())),
        "{out}"
    );
}

#[test]
fn doctor_refuses_a_launch_file_it_cannot_read() {
    let dir = scratch("doctor-bad");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[rates]\nts = \"fast\"\n").unwrap();
    for file in [bad.as_path(), Path::new("/nonexistent/launch.toml")] {
        let o = run(uwbnav().arg("doctor").arg(file));
        assert_eq!(o.status.code(), Some(2), "{}", show(&o));
        assert!(
            uwbnav_system_tests::stderr(&o).contains(&file.display().to_string()),
            "{}",
            show(&o)
        );
    }
}

/// The JSON lines of `topic echo` (each a sample).
fn json_lines(text: &str) -> Vec<Value> {
    text.lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}")))
        .collect()
}

/// A number at the end of `line` after `key`: `rate 10.00 Hz` → 10.0.
fn figure(line: &str, key: &str) -> f64 {
    let rest = &line[line
        .rfind(key)
        .unwrap_or_else(|| panic!("no `{key}` in {line}"))
        + key.len()..];
    rest.split_whitespace().next().unwrap().parse().unwrap()
}

#[test]
fn topic_and_top_agree_with_the_runs_summary() {
    let d = domain("agree");
    let dir = scratch("operate-agree");
    let json = dir.join("s.json");
    // 2x: a 15 s mission; the planner is killed once, so top has a restart to show. Its
    // runtime directory is another than the observers' (a service's is), which find it in
    // the domain's lock (short: iceoryx2's socket paths must fit in 108 bytes)
    let runtime = uwbnav_system_tests::Scratch::new("uwbrt", "agree");
    let mut l = Running::spawn(
        launch(&["--time-scale", "2", "--domain", &d, "--no-record"])
            .summary_json(&json)
            .env("UWBNAV_RUNTIME_DIR", runtime.join("rt")),
    );
    l.pid_of("apf-planner");
    std::thread::sleep(Duration::from_millis(500));

    let o = observe(&["topic", "list"], &d);
    let list = stdout(&o);
    assert!(o.status.success(), "{}", show(&o));
    for (topic, ty) in [
        ("uwb/range", "uwbnav_msgs/msg/UwbRange"),
        ("estimate/pose", "uwbnav_msgs/msg/PoseEstimate"),
        ("planner/command", "uwbnav_msgs/msg/PlannerCommand"),
        ("sys/health", "uwbnav_msgs/msg/Health"),
    ] {
        let line = list
            .lines()
            .find(|l| l.starts_with(&format!("{topic} ")))
            .unwrap_or_else(|| panic!("no {topic}:\n{list}"));
        assert!(line.contains(ty), "{line}");
    }
    // 40 ranges per simulated second, 2x
    let ranges = list.lines().find(|l| l.starts_with("uwb/range ")).unwrap();
    let hz: f64 = ranges.split_whitespace().nth(2).unwrap().parse().unwrap();
    assert!((70.0..=90.0).contains(&hz), "uwb/range at {hz} Hz: {list}");

    let o = observe(&["topic", "hz", "estimate/pose", "--duration", "2"], &d);
    let hz_out = stdout(&o);
    assert!(o.status.success(), "{}", show(&o));
    let hz = figure(hz_out.lines().last().unwrap(), "rate ");

    let pid = pid_in_domain("apf-planner", &d).unwrap();
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(pid),
        nix::sys::signal::Signal::SIGKILL,
    )
    .unwrap();
    l.wait_for("apf-planner (pid");
    std::thread::sleep(Duration::from_millis(1500));
    let o = observe(&["top", "--once"], &d);
    let top = stdout(&o);
    assert!(o.status.success(), "{}", show(&o));
    let row = |p: &str| -> Vec<String> {
        top.lines()
            .find(|l| l.starts_with(&format!("{p} ")))
            .unwrap_or_else(|| panic!("no {p} in top:\n{top}"))
            .split_whitespace()
            .map(str::to_string)
            .collect()
    };
    let (status, _, err) = l.finish();
    assert!(status.success(), "{err}");
    let s = read_json(&json);
    // the rate: estimates per second of the run
    let rate = s["estimates"].as_f64().unwrap() / s["real_time_s"].as_f64().unwrap();
    assert!(
        (hz - rate).abs() < 0.1 * rate,
        "topic hz said {hz} Hz, the summary {rate:.2} Hz: {hz_out}"
    );
    // per process: the pid, the restarts, the deadline misses
    for p in s["processes"].as_array().unwrap() {
        let name = p["name"].as_str().unwrap();
        let r = row(name);
        // PROCESS PID STATE CPU% RESTARTS MISSED LOST OVERRUNS
        assert_eq!(r[1], p["pid"].to_string(), "{name}: {top}");
        assert_eq!(r[2], "running", "{name}: {top}");
        assert_eq!(r[4], p["restarts"].to_string(), "{name}: {top}");
        let missed: u64 = s["deadline_misses"]
            .as_object()
            .unwrap()
            .iter()
            .filter(|(k, _)| k.starts_with(&format!("{name}:")))
            .map(|(_, v)| v.as_u64().unwrap())
            .sum();
        assert!(r[5].parse::<u64>().unwrap() <= missed, "{name}: {top}\n{s}");
    }
    assert_eq!(row("apf-planner")[4], "1", "{top}");
    let latency = top
        .lines()
        .find(|l| l.starts_with("e2e latency over the last "))
        .unwrap_or_else(|| panic!("no latency in top:\n{top}"));
    let p50 = figure(latency, "p50 ") * 1e3; // µs
    let run_p50 = s["latency_us"]["p50"].as_f64().unwrap();
    assert!(
        p50 > 0.0 && p50 < 10.0 * run_p50.max(100.0),
        "top's p50 {p50} µs, the run's {run_p50} µs: {latency}"
    );
}

/// A gap in a 1 ms sleep loop this long is a stall of the machine (the tightest deadline of
/// the watched run, the uwb stream's at 2x, is 19 ms).
const STALL: Duration = Duration::from_millis(5);

#[test]
fn a_run_watched_from_start_to_end_keeps_its_deadlines_and_loses_nothing() {
    let d = domain("watched");
    let dir = scratch("operate-watched");
    let (json, rec) = (dir.join("s.json"), dir.join("w.mcap"));
    let mut l = Running::spawn(
        launch(&["--time-scale", "2", "--domain", &d])
            .record(&rec)
            .summary_json(&json),
    );
    l.pid_of("apf-planner");
    // this machine's own stalls while the run goes on (its host pauses it, the other tests
    // load both cores): a deadline the pipeline misses must have one behind it
    let running = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(true));
    let monitor = {
        let running = running.clone();
        std::thread::spawn(move || {
            let mut stalls = 0u64;
            let mut last = std::time::Instant::now();
            while running.load(std::sync::atomic::Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(1));
                if last.elapsed() > STALL {
                    stalls += 1;
                }
                last = std::time::Instant::now();
            }
            stalls
        })
    };
    let spawn = |args: &[&str]| {
        uwbnav()
            .args(args)
            .args(["--domain", &d])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let top = spawn(&["top", "--interval", "0.5"]);
    let echo = spawn(&["topic", "echo", "estimate/pose"]);
    let truth = spawn(&["topic", "echo", "sim/truth"]);
    let (status, _, err) = l.finish();
    running.store(false, std::sync::atomic::Ordering::Relaxed);
    let stalls = monitor.join().unwrap();
    assert!(status.success(), "{err}");
    // the observers end with the run, by themselves
    let done = |c: std::process::Child, what: &str| {
        let o = c.wait_with_output().unwrap();
        assert!(o.status.success(), "{what}: {}", show(&o));
        stdout(&o)
    };
    let top = done(top, "top");
    let echo = done(echo, "topic echo estimate/pose");
    let truth = done(truth, "topic echo sim/truth");
    let s = read_json(&json);
    assert_eq!(s["goal_reached"], true, "{s}");
    for (k, v) in s["lost_samples"].as_object().unwrap() {
        assert_eq!(v, 0, "lost_samples {k}: {s}");
    }
    // no deadline missed but where this machine stalled the test too
    let misses: u64 = s["deadline_misses"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert!(
        misses <= stalls,
        "{misses} deadline misses, {stalls} stalls of this machine over {STALL:?}: {s}"
    );
    assert_eq!(s["leftover_files"], serde_json::json!([]), "{s}");
    for p in s["processes"].as_array().unwrap() {
        assert_eq!(
            (&p["exit_code"], &p["restarts"]),
            (&0.into(), &0.into()),
            "{p}"
        );
    }
    for (topic, r) in s["recorded"].as_object().unwrap() {
        assert_eq!(r["lost"], 0, "the recorder lost {topic}: {r}");
    }
    // what the observers saw: every estimate from the first they saw on, none missed
    let seqs: Vec<u64> = json_lines(&echo)
        .iter()
        .map(|v| v["header"]["seq"].as_u64().unwrap())
        .collect();
    assert!(seqs.windows(2).all(|w| w[1] == w[0] + 1), "{seqs:?}");
    let estimates = s["estimates"].as_u64().unwrap();
    assert!(
        seqs.len() as u64 * 10 >= estimates * 9 && *seqs.last().unwrap() < estimates,
        "echo saw {} of {estimates} estimates",
        seqs.len()
    );
    assert!(json_lines(&truth).len() > 1000, "{}", truth.len());
    assert!(top.contains("obf-estimator"), "{top}");
    assert!(top.contains("the run has ended"), "{top}");
}

#[test]
fn observers_refuse_what_they_cannot_look_into() {
    // no pipeline of that name
    let o = observe(&["topic", "list"], &domain("none"));
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert!(
        uwbnav_system_tests::stderr(&o).contains("no pipeline runs in domain"),
        "{}",
        show(&o)
    );
    // a domain of another user: its lock in /dev/shm is theirs
    let theirs = domain("theirs");
    let lock = Path::new("/dev/shm").join(format!("uwbnav-{theirs}.lock"));
    std::fs::write(&lock, "pid 1\n").unwrap();
    nix::unistd::chown(&lock, Some(65534.into()), None).unwrap();
    let o = observe(&["top", "--once"], &theirs);
    std::fs::remove_file(&lock).unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert!(
        uwbnav_system_tests::stderr(&o).contains(&format!("domain {theirs} belongs to ")),
        "{}",
        show(&o)
    );
    // an unknown topic of a live one: the live topics are named
    let d = domain("unknown");
    let dir = scratch("operate-unknown");
    let json = dir.join("s.json");
    let mut l = Running::spawn(
        launch(&["--time-scale", "5", "--domain", &d, "--no-record"]).summary_json(&json),
    );
    l.pid_of("apf-planner");
    let o = observe(&["topic", "echo", "estimate/nope", "--once"], &d);
    let (status, _, err) = l.finish();
    assert!(status.success(), "{err}");
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    let e = uwbnav_system_tests::stderr(&o);
    assert!(
        e.contains("unknown topic `estimate/nope`: the topics of domain")
            && e.contains("uwb/range, odom/wheel, estimate/pose, planner/command"),
        "{e}"
    );
}
