//! The real-sensor readers as a user runs them: `uwbnav launch` on a launch file whose
//! `[uwb]` is a DWM1001 and whose `[encoder]` is a serial encoder board, both scripted fake
//! devices on pseudo-terminals behind the symlinks the launch file names (see
//! `uwbnav_system_tests::fake_serial`). Real processes, real iceoryx2, real serial ports.
//!
//! Timing: this machine's host may pause it for up to ~150 ms, so the counts asserted are
//! bounds (at least the injected faults; nothing about the absence of a late sample).

#![allow(clippy::unwrap_used)] // a test: a missing key is a failure with its message

use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;
use uwbnav_recording::channels::AnySample;
use uwbnav_system_tests::fake_serial::{
    FakePort, FakeRobot, TICKS_PER_REV, WHEEL_RADIUS, enc_line, lec_line, mono_ns,
};
use uwbnav_system_tests::recordings::{of_kind, read_samples};
use uwbnav_system_tests::{
    PipelineArgs, Scratch, lockstep_replay, process_names, read_json, run, scratch, show, stderr,
    stdout, uwbnav,
};
use uwbnav_types::samples::{Health, PoseEstimate, UwbRange, WheelOdometry, name_str, pose_flags};

fn domain(tag: &str) -> String {
    format!("s{}{tag}", std::process::id())
}

/// The launch file of the fake robot: four of the fake tag's five anchors.
fn launch_file(dir: &Path) -> PathBuf {
    let text = format!(
        r#"
name = "fake-robot"
anchors = [
  {{ id = 0x1C2B, x = -3.0, y = -3.0 }},
  {{ id = 0x9A04, x = 3.0, y = -3.0 }},
  {{ id = 0x0A3F, x = 3.0, y = 3.0 }},
  {{ id = 0xD2E1, x = -3.0, y = 3.0 }},
]
start = {{ x = -1.0, y = 0.5 }}
goal = {{ x = 2.5, y = 2.5, tolerance = 0.2 }}
[noise]
range_std = 0.05
v_std = 0.02
omega_std = 0.02
[planner]
v_max = 0.4
[robot]
wheel_radius = {WHEEL_RADIUS}
wheel_base = 0.16
ticks_per_rev = {TICKS_PER_REV}
max_wheel_speed = 1.5
[uwb]
source = "dwm1001"
device = "{dwm}"
reopen_interval = 0.2
[encoder]
source = "serial"
device = "{enc}"
counter_bits = 16
reopen_interval = 0.2
"#,
        dwm = dir.join("dwm").display(),
        enc = dir.join("enc").display(),
    );
    let p = dir.join("fake-robot.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// What a fake device does, in order.
#[derive(Debug, Clone, Copy)]
enum Step {
    /// Print lines for this long; with `garbage`, every fifth line is followed by junk.
    Stream(Duration, bool),
    /// Print nothing for this long.
    Silent(Duration),
    /// Disappear for this long, then come back behind the same link.
    Unplug(Duration),
}

/// What a fake device did.
#[derive(Debug, Default, Clone)]
struct Did {
    /// When each junk line was printed (each counts as one rejected line).
    junk: Vec<i64>,
    /// Monotonic times at which each streaming step started.
    streams: Vec<i64>,
}

/// Follow `script` on `port`: a streaming step calls `lines(port, k, garbage)` for k = 0, 1,
/// ... every `period` for its duration (it returns how many junk lines it wrote), after
/// `connect(port)` at the first streaming step and the first after each unplugging.
fn play(
    mut port: FakePort,
    script: Vec<Step>,
    period: Duration,
    connect: impl Fn(&mut FakePort),
    lines: impl Fn(&mut FakePort, u64, bool) -> usize,
) -> Did {
    let mut did = Did::default();
    let mut connected = false;
    for step in script {
        match step {
            Step::Stream(d, garbage) => {
                if !connected {
                    connect(&mut port);
                    connected = true;
                }
                did.streams.push(mono_ns());
                let t0 = Instant::now();
                let mut k = 0u64;
                while t0.elapsed() < d {
                    let junk = lines(&mut port, k, garbage);
                    did.junk.extend(std::iter::repeat_n(mono_ns(), junk));
                    k += 1;
                    std::thread::sleep(period);
                }
            }
            Step::Silent(d) => std::thread::sleep(d),
            Step::Unplug(d) => {
                port.unplug();
                std::thread::sleep(d);
                port.plug();
                connected = false;
            }
        }
    }
    did
}

/// The fake DWM1001: waits for the reader's `lec` before it streams (and again after every
/// reconnection), 10 lines a second.
fn fake_dwm(port: FakePort, robot: FakeRobot, script: Vec<Step>) -> Did {
    let wake = |port: &mut FakePort| {
        assert!(
            port.wait_for(b"\r\r", Duration::from_secs(20)),
            "the reader woke no shell"
        );
        assert!(
            port.wait_for(b"lec\r", Duration::from_secs(20)),
            "the reader started no lec stream"
        );
    };
    play(
        port,
        script,
        Duration::from_millis(100),
        wake,
        |port, k, garbage| {
            let (x, y) = robot.at(mono_ns());
            let line = lec_line(x, y);
            if k % 7 == 3 {
                // one good line in two pieces
                let (a, b) = line.split_at(line.len() / 2);
                port.write(a.as_bytes());
                std::thread::sleep(Duration::from_millis(5));
                port.write(b.as_bytes());
            } else {
                port.write(line.as_bytes());
            }
            if !(garbage && k % 5 == 4) {
                return 0;
            }
            port.write(b"\x00\xff\xfe binary noise \xc3\r\n");
            port.write(&line.as_bytes()[..40]);
            port.write(b"\r\n");
            port.write(b"#&%! not a DIST line\r\n");
            3
        },
    )
}

/// The fake encoder board: 50 lines a second, from the start.
fn fake_encoder(port: FakePort, robot: FakeRobot, script: Vec<Step>) -> Did {
    play(
        port,
        script,
        Duration::from_millis(20),
        |_| {},
        |port, k, garbage| {
            let line = enc_line(&robot, mono_ns(), k.is_multiple_of(2));
            port.write(line.as_bytes());
            if !(garbage && k % 10 == 9) {
                return 0;
            }
            port.write(b"ENC,12,34\r\n");
            let mut bad = enc_line(&robot, mono_ns(), true);
            bad.replace_range(4..5, if &bad[4..5] == "7" { "8" } else { "7" });
            port.write(bad.as_bytes());
            port.write(line.as_bytes()); // a duplicate device time
            3
        },
    )
}

/// A launch of the fake robot with both fakes following their scripts.
struct Run {
    out: Output,
    summary: Value,
    samples: Vec<AnySample>,
    rec: PathBuf,
    robot: FakeRobot,
    dwm: Did,
    enc: Did,
    /// The run's directory (its recording): removed when the test has done with the run.
    _dir: Scratch,
}

fn launch(tag: &str, dwm: Vec<Step>, enc: Vec<Step>, seconds: f64) -> Run {
    let dir = scratch(&format!("real-{tag}"));
    let lf = launch_file(&dir);
    let robot = FakeRobot { t0_ns: mono_ns() };
    let dwm_port = FakePort::new(&dir.join("dwm"));
    let enc_port = FakePort::new(&dir.join("enc"));
    let rec = dir.join("run.mcap");
    let json = dir.join("s.json");
    let child = uwbnav()
        .arg("launch")
        .arg(&lf)
        .args(["--duration", &seconds.to_string(), "--domain", &domain(tag)])
        .record(&rec)
        .summary_json(&json)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("uwbnav launch");
    let d = std::thread::spawn(move || fake_dwm(dwm_port, robot, dwm));
    let e = std::thread::spawn(move || fake_encoder(enc_port, robot, enc));
    let out = child.wait_with_output().expect("uwbnav launch");
    let (dwm, enc) = match (d.join(), e.join()) {
        (Ok(d), Ok(e)) => (d, e),
        _ => panic!(
            "a fake device failed (above); the launch said: {}",
            show(&out)
        ),
    };
    assert!(
        json.is_file(),
        "no summary: {}\n(fake devices: {dwm:?} {enc:?})",
        show(&out)
    );
    let summary = read_json(&json);
    let samples = read_samples(&rec);
    Run {
        out,
        summary,
        samples,
        rec,
        robot,
        dwm,
        enc,
        _dir: dir,
    }
}

impl Run {
    /// The run ended at its duration and every process exited cleanly.
    fn check_clean(&self) {
        let s = &self.summary;
        assert_eq!(s["ended"], "duration", "{}", show(&self.out));
        assert_eq!(s["real_sensors"], true, "{s}");
        assert_eq!(self.out.status.code(), Some(1), "{}", show(&self.out));
        let names = process_names(s);
        assert!(!names.contains(&"robot-sim"), "{names:?}");
        for p in s["processes"].as_array().unwrap() {
            assert_eq!(p["exit_code"], 0, "{p}: {}", show(&self.out));
        }
    }

    /// The last health sample of a process's stream.
    fn stream(&self, process: &str, stream: &str) -> uwbnav_types::samples::StreamHealth {
        let last: Option<Health> = self
            .samples
            .iter()
            .filter_map(|s| match s {
                AnySample::Health(h) if name_str(&h.process) == process => Some(*h),
                _ => None,
            })
            .next_back();
        let h = last.unwrap_or_else(|| panic!("no health of {process}"));
        *h.streams[..h.n_streams as usize]
            .iter()
            .find(|s| name_str(&s.name) == stream)
            .unwrap_or_else(|| panic!("{process} has no stream {stream}"))
    }

    fn count(&self, k: &str, key: &str) -> u64 {
        self.summary[k][key]
            .as_u64()
            .unwrap_or_else(|| panic!("no {k}.{key}: {}", self.summary))
    }

    /// Estimates with a position fix after `t_ns`, and their RMS and largest error against
    /// the fake robot.
    fn fixes_after(&self, t_ns: i64) -> (usize, f64, f64) {
        let robot = self.robot;
        let errs: Vec<f64> = self
            .samples
            .iter()
            .filter_map(|s| match s {
                AnySample::Estimate(e) if e.header.stamp_ns > t_ns && e.flags & 1 != 0 => {
                    let (x, y) = robot.at(e.header.stamp_ns);
                    Some((e.x - x).hypot(e.y - y))
                }
                _ => None,
            })
            .collect();
        let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len().max(1) as f64).sqrt();
        (errs.len(), rms, errs.iter().copied().fold(0.0, f64::max))
    }

    fn ranges_after(&self, t_ns: i64) -> usize {
        self.samples
            .iter()
            .filter(|s| matches!(s, AnySample::Range(r) if r.header.stamp_ns > t_ns))
            .count()
    }

    /// The tag's stream came `back` (after the `what`): at least 40 ranges after it, and from
    /// 0.3 s after it at least `fixes` position fixes, within 0.15 m RMS.
    fn resumed(&self, back: i64, fixes: usize, what: &str) {
        let ranges = self.ranges_after(back);
        assert!(ranges >= 40, "{ranges} ranges after the {what}");
        let (n, rms, _) = self.fixes_after(back + 300_000_000);
        assert!(
            n >= fixes && rms < 0.15,
            "{n} fixes after the {what}, rms {rms}"
        );
    }
}

fn secs(s: f64) -> Duration {
    Duration::from_secs_f64(s)
}

#[test]
fn streams_with_garbage_and_partial_lines_become_ranges_odometry_and_estimates_and_replay() {
    let r = launch(
        "streams",
        vec![Step::Stream(secs(4.0), true)],
        vec![Step::Stream(secs(7.0), true)],
        5.0,
    );
    r.check_clean();
    // every good line is one sweep of the four listed anchors, stamped on arrival
    let lines = r.stream("uwb-reader", "dwm1001");
    let ranges = r.stream("uwb-reader", "dwm1001/ranges");
    assert!(lines.received >= 25, "{lines:?}");
    assert_eq!(ranges.received, 4 * lines.received, "{ranges:?}");
    assert_eq!(
        ranges.rejected, lines.received,
        "one unlisted anchor per line"
    );
    // the junk printed while the readers published is counted, and at most the junk before
    // and after and the partial first lines besides
    let span = |f: fn(&AnySample) -> bool| {
        let t: Vec<i64> = r
            .samples
            .iter()
            .filter(|s| f(s))
            .map(|s| s.header().publish_mono_ns as i64)
            .collect();
        (
            t.iter().copied().min().unwrap(),
            t.iter().copied().max().unwrap(),
        )
    };
    for (key, did, (from, to)) in [
        (
            "uwb-reader:dwm1001",
            &r.dwm,
            span(|s| matches!(s, AnySample::Range(_))),
        ),
        (
            "encoder-reader:encoder",
            &r.enc,
            span(|s| matches!(s, AnySample::Odometry(_))),
        ),
    ] {
        let counted = r.count("rejected_samples", key);
        let during = did.junk.iter().filter(|t| (from..to).contains(*t)).count() as u64;
        let all = did.junk.len() as u64;
        assert!(
            during >= 9 && counted >= during && counted <= all + 3,
            "{key}: rejected {counted}, junk sent {all}, {during} of it while publishing"
        );
    }
    let recorded = of_kind::<UwbRange>(&r.samples);
    assert_eq!(recorded.len() as u64, ranges.received);
    for (k, w) in recorded.chunks(4).enumerate() {
        assert!(
            w.iter().all(|x| x.sweep_len == 4 && x.epoch == k as u64),
            "{w:?}"
        );
        assert_eq!(
            w.iter().map(|x| x.slot).collect::<Vec<_>>(),
            vec![0, 1, 2, 3]
        );
        assert!(w.iter().all(|x| x.header.stamp_ns == w[0].header.stamp_ns));
        assert!(w.iter().all(|x| x.epoch_ns == w[0].header.stamp_ns));
        // pipeline time is CLOCK_MONOTONIC: the stamp is the arrival, just before publication
        let lag = w[0].header.publish_mono_ns as i64 - w[0].header.stamp_ns;
        assert!(
            (0..50_000_000).contains(&lag),
            "stamp {lag} ns before publication"
        );
    }
    // odometry every Ts, from tick differences across both counters' wrap-around
    let odo = of_kind::<WheelOdometry>(&r.samples);
    assert!(odo.len() >= 30, "{} odometry samples", odo.len());
    let (sv, sdt) = odo
        .iter()
        .fold((0.0, 0.0), |(a, b), o| (a + o.v * o.dt, b + o.dt));
    assert!(
        (sv / sdt - FakeRobot::V).abs() < 0.01,
        "mean v {}",
        sv / sdt
    );
    assert!(
        odo.iter().all(|o| o.omega.abs() < 0.05 && o.dt > 0.0),
        "{odo:?}"
    );
    let gaps: Vec<i64> = odo
        .windows(2)
        .map(|w| w[1].header.publish_mono_ns as i64 - w[0].header.publish_mono_ns as i64)
        .collect();
    let median = {
        let mut g = gaps.clone();
        g.sort();
        g[g.len() / 2]
    };
    assert!(
        (90_000_000..110_000_000).contains(&median),
        "median period {median} ns"
    );
    // the estimates follow the fake robot
    let (n, rms, worst) = r.fixes_after(0);
    assert!(n >= 20, "{n} fixes: {}", show(&r.out));
    assert!(rms < 0.1 && worst < 0.3, "rms {rms} worst {worst} over {n}");
    // the recording replays like any other: lockstep, bit-identical outputs
    let again = r.rec.with_file_name("replay.mcap");
    let o = run(lockstep_replay(&r.rec, &domain("streamsr")).record(&again));
    assert!(o.status.success(), "{}", show(&o));
    // identical: the replay's processes take no input the recorded ones had no time to
    // take while the launch stopped (a reader's last range, the estimator's last estimate
    // after the planner had gone)
    let d = run(uwbnav().arg("diff").arg(&r.rec).arg(&again).arg("--json"));
    let j: Value =
        serde_json::from_str(&stdout(&d)).unwrap_or_else(|e| panic!("{e}: {}", show(&d)));
    for t in j["topics"].as_array().unwrap() {
        let topic = t["topic"].as_str().unwrap();
        assert_eq!(t["identical"], true, "{topic}: {t}");
    }
}

#[test]
fn silent_devices_are_deadline_misses_and_the_pipeline_goes_on() {
    let (a, gap, b) = (secs(1.5), secs(1.2), secs(2.0));
    let r = launch(
        "silent",
        vec![
            Step::Stream(a, false),
            Step::Silent(gap),
            Step::Stream(b, false),
        ],
        // the tag streams from about 1 s after the start (the reader wakes its shell, then
        // starts `lec` a second later); the encoder board from the start. It goes silent
        // 0.6 s before the tag does, so that complete sweeps wait for odometry that does not
        // come (ODOMETRY_STALE) whichever deadline the WaitSet reports first, then the tag's
        // silence outlasts the board's (UWB deadlines, degraded estimates, holds)
        vec![
            Step::Stream(a + secs(0.4), false),
            Step::Silent(gap),
            Step::Stream(b, false),
        ],
        5.5,
    );
    r.check_clean();
    // 1.2 s of silence against 150 ms deadlines
    for (stream, at_least) in [
        ("uwb-reader:dwm1001", 3),
        ("encoder-reader:encoder", 3),
        ("obf-estimator:uwb/range", 1),
        ("obf-estimator:odom/wheel", 1),
    ] {
        assert!(
            r.count("deadline_misses", stream) >= at_least,
            "{stream}: {}",
            r.summary
        );
    }
    // the estimator reported the missing ranges, the planner held
    assert!(
        r.summary["degraded_estimates"].as_u64().unwrap() >= 1,
        "{}",
        r.summary
    );
    let stale = r
        .samples
        .iter()
        .any(|s| matches!(s, AnySample::Estimate(e) if e.flags & pose_flags::ODOMETRY_STALE != 0));
    let triggers: Vec<(i64, u32, u32)> = of_kind::<PoseEstimate>(&r.samples)
        .iter()
        .map(|e| (e.header.stamp_ns / 1_000_000, e.trigger, e.flags))
        .collect();
    assert!(
        stale,
        "no estimate flagged ODOMETRY_STALE; (stamp ms, trigger, flags): {triggers:?}"
    );
    assert!(
        r.summary["holding_commands"].as_u64().unwrap() >= 1,
        "{}",
        r.summary
    );
    // and everything resumed
    r.resumed(r.dwm.streams[1], 8, "silence");
}

#[test]
fn unplugged_devices_are_reopened_by_path_and_the_pipeline_goes_on() {
    let r = launch(
        "unplug",
        vec![
            Step::Stream(secs(1.5), false),
            Step::Unplug(secs(0.8)),
            Step::Stream(secs(2.5), false),
        ],
        vec![
            Step::Stream(secs(2.5), false),
            Step::Unplug(secs(0.8)),
            Step::Stream(secs(3.0), false),
        ],
        6.0,
    );
    r.check_clean();
    let err = stderr(&r.out);
    for (role, link) in [("uwb-reader", "dwm"), ("encoder-reader", "enc")] {
        assert!(
            err.contains(&format!("{role}: ")) && err.contains(&format!("{link} lost")),
            "{role} did not report its device lost: {err}"
        );
        assert!(
            err.contains(&format!("{link} reopened")),
            "{role} did not reopen: {err}"
        );
    }
    r.resumed(r.dwm.streams[1], 10, "return");
    let enc_back = r.enc.streams[1];
    let odo_after = r
        .samples
        .iter()
        .filter(|s| matches!(s, AnySample::Odometry(o) if o.header.stamp_ns > enc_back))
        .count();
    assert!(
        odo_after >= 10,
        "{odo_after} odometry samples after the return"
    );
}

#[test]
fn the_robot_launch_file_fails_naming_the_missing_serial_device() {
    let o = run(uwbnav().args(["launch", "launch/robot-dwm1001.toml", "--no-record"]));
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    let e = stderr(&o);
    assert!(
        e.contains("launch/robot-dwm1001.toml: key `uwb.device`: the serial device /dev/ttyACM0 does not exist"),
        "{e}"
    );
    assert!(!e.contains("panicked"), "{e}");
    // and with the tag there but not the motor board, the board is named
    let dir = scratch("robot-missing");
    let fake = FakePort::new(&dir.join("tag"));
    let text = std::fs::read_to_string(
        uwbnav_system_tests::project_root().join("launch/robot-dwm1001.toml"),
    )
    .unwrap()
    .replace("/dev/ttyACM0", &fake.link().display().to_string())
    .replace("/dev/ttyUSB0", "/dev/serial/by-id/no-such-board");
    let lf = dir.join("robot.toml");
    std::fs::write(&lf, text).unwrap();
    let o = run(uwbnav().arg("launch").arg(&lf).arg("--no-record"));
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert!(
        stderr(&o).contains("key `robot.base.device`: the serial device /dev/serial/by-id/no-such-board does not exist"),
        "{}",
        show(&o)
    );
    // real sensors run in real time
    let o = run(uwbnav()
        .arg("launch")
        .arg(&lf)
        .args(["--no-record", "--time-scale", "10"]));
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert!(stderr(&o).contains("real time"), "{}", show(&o));
}
