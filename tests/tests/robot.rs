//! "Drive a real robot", as its user meets it: the robot's process set on a fake
//! robot behind pseudo-terminals (hardware in the loop), a planner frozen mid-mission, an
//! emergency stop from another terminal, the run's recording replayed; and the motor-driver
//! alone against a motor board that misbehaves (garbage, cut lines, silence, an unplug).
//! Every test runs the real binaries.
//!
//! Timing: this machine's host may pause it for up to ~150 ms. The bounds below are the
//! issue's targets plus that allowance; the figures measured are printed (and quoted in the
//! notes); `uwbnav` figures against the bare targets are in tests/README.md.

#![allow(clippy::unwrap_used)] // a test: a missing key is a failure with its message

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use sensor_protocols::firmware::Firmware;
use serde_json::Value;
use uwbnav_recording::channels::{AnySample, samples};
use uwbnav_system_tests::fake_serial::FakePort;
use uwbnav_system_tests::{
    PipelineArgs, binary, lockstep_replay, pid_in_domain, process_names, project_root, read_json,
    run, scratch, show, stderr, stdout, uwbnav,
};
use uwbnav_types::samples::*;

/// What a host pause may add to a time bound here.
const PAUSE_MS: f64 = 150.0;

fn signal(pid: i32, sig: nix::sys::signal::Signal) {
    nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), sig).unwrap();
}

/// Wait until `file` contains `text`.
fn wait_for_text(file: &Path, text: &str, timeout: Duration) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < timeout {
        if std::fs::read_to_string(file).is_ok_and(|s| s.contains(text)) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

/// The launch file simulated: robot-hil.toml without its devices and its fake robot.
fn simulated_twin(dir: &Path) -> std::path::PathBuf {
    let text = std::fs::read_to_string(project_root().join("launch/robot-hil.toml")).unwrap();
    let mut out = String::new();
    let mut skip = false;
    for line in text.lines() {
        if line.starts_with('[') {
            let table = line.split('#').next().unwrap().trim();
            skip = ["[robot.base]", "[uwb]", "[encoder]", "[motor]", "[hil]"].contains(&table);
        }
        if !skip {
            out.push_str(line);
            out.push('\n');
        }
    }
    let p = dir.join("twin.toml");
    std::fs::write(&p, out).unwrap();
    p
}

/// The position RMSE of the HIL mission's simulated twin, the mean over three seeds of
/// `uwbnav simulate`, and each seed's.
fn simulated_rmse(dir: &Path) -> (f64, Vec<f64>) {
    let twin = simulated_twin(dir);
    let mut sim = Vec::new();
    for seed in ["1", "2", "3"] {
        let o = run(uwbnav()
            .arg("simulate")
            .arg(&twin)
            .args(["--seed", seed, "--json"]));
        assert!(o.status.success(), "{}", show(&o));
        let j: Value = serde_json::from_str(&stdout(&o)).unwrap();
        sim.push(j["rmse_xy_m"].as_f64().unwrap());
    }
    (sim.iter().sum::<f64>() / sim.len() as f64, sim)
}

#[test]
fn a_hil_mission_reaches_the_goal_over_serial_stops_without_commands_and_on_estop_and_replays() {
    hil_mission("launch/robot-hil.toml", "m");
}

/// The same mission with the fake devices as unkind as real ones
/// (`launch/robot-hil-harsh.toml`: baud-paced links behind 16 ms USB adapters, wheels of
/// 0.1 s behind the PID that slip by 5 %, torn counter reads, a board that resets when its
/// port is opened): every figure of the ideal run holds, and also a tag line never reaches
/// the wheels faster than the serial links and the tag's adapter carry it, the torn reads
/// are caught, and the board is never told to move before it has answered after its reset.
#[test]
fn a_hil_mission_with_harsh_devices_holds_every_figure_of_the_ideal_one() {
    hil_mission("launch/robot-hil-harsh.toml", "h");
}

/// A HIL mission of `file` (robot-hil.toml's scenario): a planner frozen for 1.5 s, an
/// emergency stop and its release; the run scored, its recording replayed in lockstep.
fn hil_mission(file: &str, tag: &str) {
    let dir = scratch(&format!("hil-{tag}"));
    let dom = format!("rb{}{tag}", std::process::id());
    let harsh = std::fs::read_to_string(project_root().join(file))
        .unwrap()
        .contains("\nreset_on_open = true");
    let (rec, sum, log) = (
        dir.join("r.mcap"),
        dir.join("s.json"),
        dir.join("launch.log"),
    );
    let mut launch = Killed(
        uwbnav()
            .args(["launch", file, "--domain", &dom])
            .record(&rec)
            .summary_json(&sum)
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).unwrap())
            .spawn()
            .unwrap(),
    );
    assert!(
        wait_for_text(&log, "time started", Duration::from_secs(20)),
        "{}",
        std::fs::read_to_string(&log).unwrap_or_default()
    );
    // moving (the tag's stream starts a second after the open)
    std::thread::sleep(Duration::from_secs(4));
    let planner = pid_in_domain("apf-planner", &dom).expect("an apf-planner");
    signal(planner, nix::sys::signal::Signal::SIGSTOP);
    std::thread::sleep(Duration::from_millis(1500));
    signal(planner, nix::sys::signal::Signal::SIGCONT);
    std::thread::sleep(Duration::from_millis(1500));
    let o = run(uwbnav().args(["estop", "--domain", &dom]));
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    assert!(
        stdout(&o).contains("emergency stop acknowledged")
            && stdout(&o).contains("motor-driver stopped the wheels")
            && stdout(&o).contains("apf-planner holds, reason estop")
            // and it let go of its sample once every observer had it
            && stdout(&o).contains("seen by launcher, recorder, fake-robot")
            && stdout(&o).contains(&format!("uwbnav estop --release --domain {dom}")),
        "{}",
        show(&o)
    );
    // latched: a second stop changes nothing and is acknowledged again
    let o = run(uwbnav().args(["estop", "--domain", &dom]));
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    std::thread::sleep(Duration::from_secs(2));
    let o = run(uwbnav().args(["estop", "--release", "--domain", &dom]));
    assert_eq!(o.status.code(), Some(0), "{}", show(&o));
    assert!(stdout(&o).contains("release acknowledged"), "{}", show(&o));
    let status = launch.0.wait().unwrap();
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(status.success(), "{status:?}\n{text}");
    assert!(
        text.contains("EMERGENCY STOP engaged") && text.contains("released"),
        "{text}"
    );
    assert!(
        text.contains("owned by motor-driver (a pseudo-terminal of the fake robot)"),
        "{text}"
    );

    let s = read_json(&sum);
    assert_eq!(s["goal_reached"], Value::Bool(true), "{s:#}");
    let names = process_names(&s);
    for n in [
        "fake-robot",
        "uwb-reader",
        "motor-driver",
        "obf-estimator",
        "apf-planner",
    ] {
        assert!(names.contains(&n), "{names:?}");
    }
    assert!(
        !names.contains(&"robot-sim") && !names.contains(&"encoder-reader"),
        "{names:?}"
    );
    let hil = &s["hil"];
    let f = |k: &str| {
        hil[k]
            .as_f64()
            .unwrap_or_else(|| panic!("hil.{k}: {hil:#}"))
    };
    let (coast, stop, moved) = (
        f("max_moving_without_command_ms"),
        f("estop_to_zero_ms"),
        f("moved_during_estop_m"),
    );
    eprintln!(
        "HIL: {} motor commands, coast {coast:.0} ms, estop {stop:.1} ms, moved {moved:.3} m, \
         RMSE {:.4} m",
        f("motor_commands"),
        s["rmse_xy_m"]
    );
    // the watchdog acted (a 1.5 s freeze: the coast reached the 200 ms timeout) within
    // timeout + one PID frame
    assert!((190.0..=300.0 + PAUSE_MS).contains(&coast), "{hil:#}");
    assert!(stop <= 100.0 + PAUSE_MS, "{hil:#}");
    assert!(moved <= 0.05, "{hil:#}");
    assert!(
        f("motor_commands") > 100.0 && f("encoder_reads") > 100.0,
        "{hil:#}"
    );
    assert_eq!(f("estops"), 1.0, "{hil:#}");
    // the tag lines are timed to the wheels, next to the serial links' floor (figures, not
    // timings: those are the robot-realtime bench's); the driver's resync CR at the port's
    // open is counted apart, so a run without faults counts no invalid command
    let l2m = &hil["line_to_motor_ms"];
    let (p50, p99) = (l2m["p50"].as_f64().unwrap(), l2m["p99"].as_f64().unwrap());
    assert!(
        l2m["n"].as_u64().unwrap() >= 50 && 0.0 < p50 && p50 <= p99 && f("serial_floor_ms") > 0.0,
        "{hil:#}"
    );
    assert_eq!(f("invalid_commands"), 0.0, "{hil:#}");
    if harsh {
        // the resync CR fell into the board's boot (dropped); the driver probed the silent
        // board and sent it no wheel command before it answered
        assert_eq!(
            (f("board_resets"), f("moved_before_answer")),
            (1.0, 0.0),
            "{hil:#}"
        );
        // no faster than the wire and the tag's adapter
        assert!(p50 >= f("serial_floor_ms") && p50 >= 16.0, "{hil:#}");
        // the board tore some of its counter reads; the driver caught them (those of a torn
        // high byte always, of a low byte when its two reads were close enough in time)
        let rejected = s["rejected_samples"]["motor-driver:base"]
            .as_u64()
            .unwrap_or(0) as f64;
        assert!(
            f("torn_reads") >= 3.0 && rejected >= 1.0 && rejected <= f("torn_reads"),
            "{rejected} rejected: {hil:#}"
        );
    } else {
        assert!(f("resyncs") >= 1.0, "{hil:#}");
    }
    // the watchdog trip is counted in the driver's health
    assert!(
        s["deadline_misses"]["motor-driver:planner/command"]
            .as_u64()
            .unwrap()
            >= 1,
        "{s:#}"
    );
    let e = &s["estop"];
    assert_eq!(
        (e["engaged"].as_u64(), e["released"].as_u64()),
        (Some(1), Some(1)),
        "{e}"
    );
    assert!(e["holding_commands"].as_u64().unwrap() >= 10, "{e}");
    assert_eq!(e["latched_at_end"], Value::Bool(false));

    // the estimate is as good as in simulation (the same scenario, three seeds)
    let (sim_rmse, sim) = simulated_rmse(&dir);
    let hil_rmse = s["rmse_xy_m"].as_f64().unwrap();
    assert!(
        hil_rmse <= 1.5 * sim_rmse,
        "HIL RMSE {hil_rmse} against {sim_rmse} simulated ({sim:?})"
    );

    // the stop and its release are in the recording
    let r = uwbnav_recording::read_file(&rec).unwrap();
    let all = samples(&r).unwrap();
    let controls: Vec<u32> = all
        .iter()
        .filter_map(|s| match s {
            AnySample::Control(c) if c.command != control_command::START => Some(c.command),
            _ => None,
        })
        .collect();
    assert_eq!(
        controls,
        [
            control_command::ESTOP,
            control_command::ESTOP,
            control_command::ESTOP_RELEASE
        ]
    );
    let triggers: Vec<u8> = all
        .iter()
        .filter_map(|s| match s {
            AnySample::Command(c) if c.hold_reason == hold_reason::ESTOP => Some(c.trigger),
            _ => None,
        })
        .collect();
    assert_eq!(
        triggers.first(),
        Some(&command_trigger::ESTOP),
        "{triggers:?}"
    );
    assert_eq!(
        triggers.last(),
        Some(&command_trigger::ESTOP_RELEASE),
        "{triggers:?}"
    );

    // and the recording replays in lockstep bit-identically
    let re = dir.join("re.mcap");
    let o = run(lockstep_replay(&rec, &format!("{dom}p")).record(&re));
    assert!(o.status.success(), "{}", show(&o));
    let o = run(uwbnav().arg("diff").arg(&rec).arg(&re));
    assert!(o.status.success(), "{}", show(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn estop_names_what_it_cannot_stop_and_explains_itself() {
    let o = run(uwbnav().args(["estop", "--domain", "nosuchpipeline"]));
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert!(
        stderr(&o).contains("no pipeline runs in domain nosuchpipeline"),
        "{}",
        show(&o)
    );
    let o = run(uwbnav().args(["estop", "--domain", "bad/name"]));
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    let o = run(uwbnav().args(["estop", "--help"]));
    assert!(o.status.success());
    for w in ["--release", "--domain", "motor-driver", "Exit codes"] {
        assert!(stdout(&o).contains(w), "{w}: {}", show(&o));
    }
}

/// A child process killed when the test ends, however it ends (a failed assertion must not
/// leave a driver running: it would reopen a later test's pseudo-terminal).
struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// How the scripted board answers.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Board {
    Good,
    Garbage,
    Cut,
    Silent,
}

/// The motor-driver alone, with the test as its planner (iceoryx2) and as its motor board
/// (a pseudo-terminal, the firmware emulator answering, or not, or badly).
#[test]
fn the_motor_driver_never_sends_a_wrong_speed_whatever_the_board_does() {
    let dir = scratch("bad-board");
    let dom = format!("rb{}d", std::process::id());
    let mut port = FakePort::new(&dir.join("base"));
    let text = std::fs::read_to_string(project_root().join("launch/robot-hil.toml"))
        .unwrap()
        .replace("{run_dir}/base", &port.link().display().to_string())
        .replace("{run_dir}/tag", &dir.join("tag").display().to_string())
        .replace("[hil]", "[pipeline]")
        .replace("counter_start = 2147470000", "")
        .replace(
            "reply_timeout = 0.05",
            "reply_timeout = 0.05\nreopen_interval = 0.2",
        );
    let lf = dir.join("driver.toml");
    std::fs::write(&lf, text).unwrap();
    let log = dir.join("driver.log");
    let ipc = uwbnav_node::Ipc::new(&dom, "test-health").unwrap();
    let mut health = ipc.poller::<Health>(TOPIC_HEALTH).unwrap();
    let mut driver = Killed(
        Command::new(binary("motor-driver"))
            .arg("--launch")
            .arg(&lf)
            .args(["--domain", &dom])
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).unwrap())
            .spawn()
            .unwrap(),
    );
    let mut streams: Option<[StreamHealth; MAX_STREAMS]> = None;
    let mut ready = false;
    let t_ready = Instant::now();
    while !ready {
        assert!(
            t_ready.elapsed() < Duration::from_secs(10),
            "no ready motor-driver"
        );
        health
            .poll(|h| {
                if name_str(&h.process) == "motor-driver" {
                    ready = true;
                    streams = Some(h.streams);
                }
            })
            .unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
    // the planner: a command every 100 ms while `commanding`, in a thread of its own (so
    // that it goes on while the board is unplugged); the start signal first
    let commanding = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(true));
    let last_published = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let planner = {
        let (dom, commanding, last_published) =
            (dom.clone(), commanding.clone(), last_published.clone());
        std::thread::spawn(move || {
            let ipc = uwbnav_node::Ipc::new(&dom, "test-planner").unwrap();
            let mut commands = ipc
                .publisher::<PlannerCommand>(TOPIC_PLANNER_COMMAND)
                .unwrap();
            let mut control = ipc.publisher::<Control>(TOPIC_CONTROL).unwrap();
            control
                .publish(0, uwbnav_node::mono_ns(), 0, |header| Control {
                    header,
                    command: control_command::START,
                    reserved: 0,
                    input: [0; NAME_LEN],
                })
                .unwrap();
            while commanding.load(std::sync::atomic::Ordering::SeqCst) {
                commands
                    .publish(0, uwbnav_node::mono_ns(), 0, |header| PlannerCommand {
                        header,
                        v: 0.2,
                        omega: 0.5,
                        alpha: 1.0,
                        gamma: 0.02,
                        v_goal: 1.0,
                        v_tilde: 0.0,
                        grad: [0.0; 2],
                        step: 0,
                        status: 0,
                        hold_reason: hold_reason::NONE,
                        trigger: command_trigger::ESTIMATE,
                        reserved: 0,
                    })
                    .unwrap();
                last_published.store(uwbnav_node::mono_ns(), std::sync::atomic::Ordering::SeqCst);
                std::thread::sleep(Duration::from_millis(100));
            }
            // stays until the driver has read the last one
            std::thread::sleep(Duration::from_secs(1));
        })
    };
    // v 0.2 m/s, ω 0.5 rad/s on a 0.16 m base: wheels 0.16 and 0.24 m/s, 35 and 52 ticks
    // per 33 ms frame (1440 ticks per turn of a 35 mm wheel)
    let (big_l, big_r) = (35i64, 52i64);
    let mut fw = Firmware::new(0, (0, 0));
    let t0 = Instant::now();
    let t0_mono = uwbnav_node::mono_ns();
    let mut m_commands: Vec<(f64, i64, i64)> = Vec::new();
    // the `m` commands the board answered `OK`, and the driver's count of those it sent
    let answered = std::cell::Cell::new(0u64);
    let sent = std::cell::Cell::new(0u64);
    // every command the board received: when, and what
    let received = std::cell::RefCell::new(Vec::<(f64, String)>::new());
    let mut serve = |port: &mut FakePort,
                     fw: &mut Firmware,
                     mode: Board,
                     secs: f64,
                     m_commands: &mut Vec<(f64, i64, i64)>| {
        let until = Instant::now() + Duration::from_secs_f64(secs);
        while Instant::now() < until {
            health
                .poll(|h| {
                    if name_str(&h.process) == "motor-driver" {
                        streams = Some(h.streams);
                        sent.set(h.cycles);
                    }
                })
                .unwrap();
            let Some(cmd) = port.next_command(Duration::from_millis(5)) else {
                continue;
            };
            let now_ms = t0.elapsed().as_millis() as u32;
            let mut reply = Vec::new();
            fw.receive(&cmd, now_ms, &mut reply, |_| {});
            let text = String::from_utf8_lossy(&cmd).to_string();
            received
                .borrow_mut()
                .push((t0.elapsed().as_secs_f64(), text.clone()));
            if let Some(args) = text.trim_end_matches('\r').strip_prefix("m ") {
                let v: Vec<i64> = args.split(' ').map(|a| a.parse().unwrap()).collect();
                assert_eq!(v.len(), 2, "{text:?}");
                m_commands.push((t0.elapsed().as_secs_f64(), v[0], v[1]));
            }
            if mode == Board::Good && cmd.starts_with(b"m ") && !reply.is_empty() {
                answered.set(answered.get() + 1);
            }
            match mode {
                Board::Good => port.write(&reply),
                Board::Garbage => port.write(b"\x07#\xffgarbage 12 x\r\n"),
                Board::Cut => {
                    let line = &reply[..reply.len().saturating_sub(2)];
                    let mut cut = line[..line.len() / 3].to_vec();
                    cut.extend_from_slice(b"\r\n");
                    port.write(&cut);
                }
                Board::Silent => {}
            }
        }
    };
    for (mode, secs) in [
        (Board::Good, 1.0),
        (Board::Garbage, 0.5),
        (Board::Good, 0.5),
        (Board::Cut, 0.5),
        (Board::Good, 0.5),
        (Board::Silent, 0.6),
        (Board::Good, 0.8),
    ] {
        serve(&mut port, &mut fw, mode, secs, &mut m_commands);
    }
    // unplugged for 0.6 s, then back under the same path
    port.unplug();
    std::thread::sleep(Duration::from_millis(600));
    port.plug();
    let plugged_at = t0.elapsed().as_secs_f64();
    serve(&mut port, &mut fw, Board::Good, 1.5, &mut m_commands);
    // the board resets (a brown-out, or its DTR): 1.6 s of silence that drops every byte,
    // then its counters at 0. The driver sends it no wheel command before it has answered
    // (and, its silence lasting, reopens the port by path)
    let reset_ms = t0.elapsed().as_millis() as u32;
    fw.power_on_reset(reset_ms, 1600, |_| {});
    let booted = f64::from(reset_ms + 1600) * 1e-3;
    serve(&mut port, &mut fw, Board::Good, 2.6, &mut m_commands);
    // once a command has gone unanswered (50 ms, and a margin for a host pause), only probes
    let silent: Vec<(f64, String)> = received
        .borrow()
        .iter()
        .filter(|(t, c)| {
            (f64::from(reset_ms) * 1e-3 + 0.25..booted).contains(t) && c.starts_with("m ")
        })
        .cloned()
        .collect();
    assert!(
        silent.is_empty(),
        "wheel commands to a silent board: {silent:?}"
    );
    let after: Vec<(f64, String)> = received
        .borrow()
        .iter()
        .filter(|(t, _)| *t >= booted)
        .cloned()
        .collect();
    let first = after
        .iter()
        .position(|(_, c)| c != "\r")
        .unwrap_or_else(|| panic!("nothing after the reset: {after:?}"));
    assert!(
        !after[first].1.starts_with("m ") || after[first].1 == "m 0 0\r",
        "the first command after the reset moves the wheels: {after:?}"
    );
    assert!(
        after
            .iter()
            .any(|(_, c)| c.starts_with(&format!("m {big_l} "))),
        "no full speed after the reset: {after:?}"
    );
    // the planner goes silent: the watchdog stops the wheels
    commanding.store(false, std::sync::atomic::Ordering::SeqCst);
    std::thread::sleep(Duration::from_millis(150));
    let silent_from =
        (last_published.load(std::sync::atomic::Ordering::SeqCst) - t0_mono) as f64 * 1e-9;
    serve(&mut port, &mut fw, Board::Good, 0.8, &mut m_commands);
    planner.join().unwrap();
    let stop = m_commands
        .iter()
        .find(|(t, l, r)| *t > silent_from && (*l, *r) == (0, 0))
        .copied()
        .unwrap_or_else(|| panic!("no stop after the commands stopped: {m_commands:?}"));
    let watchdog_ms = (stop.0 - silent_from) * 1e3;
    eprintln!("watchdog: wheels at zero {watchdog_ms:.0} ms after the last command");
    assert!(
        watchdog_ms <= 300.0 + PAUSE_MS,
        "{watchdog_ms} ms; last command at {silent_from:.3} s; {m_commands:?}"
    );
    assert!(watchdog_ms >= 190.0, "{watchdog_ms} ms: before the timeout");

    // every speed sent is the command's, ramped by one factor on both wheels: never another
    for &(t, l, r) in &m_commands {
        assert!(
            (0..=big_l).contains(&l) && (0..=big_r).contains(&r),
            "{t}: m {l} {r}"
        );
        // the wheels' speeds are 0.16 : 0.24 = 2 : 3 exactly; each is rounded to a whole
        // tick per frame, so 3l - 2r is off by at most 3/2 + 2/2
        assert!(
            (3 * l - 2 * r).abs() <= 2,
            "{t}: m {l} {r} is not the command's curvature"
        );
    }
    assert!(
        m_commands
            .iter()
            .filter(|(t, l, _)| *t > plugged_at && *l == big_l)
            .count()
            >= 1,
        "no full speed after the board came back: {m_commands:?}"
    );

    // the health counts what the board did; SIGTERM stops the wheels
    signal(driver.0.id() as i32, nix::sys::signal::Signal::SIGTERM);
    // the board answers until the driver is gone; its last words to the board are a stop.
    // Its last health sample is read while it is still there (a sample lives in its
    // publisher's shared memory).
    let mut last = None;
    let status = loop {
        if let Some(cmd) = port.next_command(Duration::from_millis(2)) {
            let mut reply = Vec::new();
            fw.receive(&cmd, t0.elapsed().as_millis() as u32, &mut reply, |_| {});
            port.write(&reply);
            if cmd.starts_with(b"m ") {
                answered.set(answered.get() + 1);
            }
            last = Some(cmd);
        }
        health
            .poll(|h| {
                if name_str(&h.process) == "motor-driver" {
                    streams = Some(h.streams);
                    sent.set(h.cycles);
                }
            })
            .unwrap();
        if let Some(st) = driver.0.try_wait().unwrap() {
            break st;
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    let log_text = std::fs::read_to_string(&log).unwrap();
    assert!(status.success(), "{status:?}\n{log_text}");
    assert_eq!(last.as_deref(), Some(&b"m 0 0\r"[..]), "{log_text}");
    let streams = streams.expect("the driver's health");
    let base = streams
        .iter()
        .find(|s| name_str(&s.name) == "base")
        .unwrap();
    eprintln!(
        "base: received {} rejected {} lost {} losses {}",
        base.received, base.rejected, base.lost, base.missed_deadlines
    );
    assert!(base.rejected >= 4, "{base:?}");
    assert!(base.lost >= 3, "{base:?}");
    assert!(base.missed_deadlines >= 2, "silence and unplug: {base:?}");
    assert!(
        log_text.matches("reopened").count() >= 2,
        "a silent board and an unplugged one are reopened by path: {log_text}"
    );
    let cmd = streams
        .iter()
        .find(|s| name_str(&s.name) == TOPIC_PLANNER_COMMAND)
        .unwrap();
    assert!(cmd.received >= 40 && cmd.missed_deadlines >= 1, "{cmd:?}");
    // a command counts as sent once the board answered it: those written to a board that
    // sent garbage, cut its line or was silent are not
    assert!(
        0 < sent.get() && sent.get() <= answered.get(),
        "{} sent, {} answered OK, {} written",
        sent.get(),
        answered.get(),
        m_commands.len()
    );
    // no launcher cleans this domain: its node counter would stay in /dev/shm
    drop(health);
    drop(ipc);
    uwbnav_system_tests::remove_domain_files(&dom);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_hil_launch_runs_in_real_time_only() {
    let o = run(uwbnav().args([
        "launch",
        "launch/robot-hil.toml",
        "--no-record",
        "--time-scale",
        "10",
    ]));
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    assert!(stderr(&o).contains("real time"), "{}", show(&o));
    assert!(!stderr(&o).contains("panicked"), "{}", show(&o));
}
