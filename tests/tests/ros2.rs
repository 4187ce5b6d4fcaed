//! A ROS 2 robot as its user meets it: `uwbnav launch launch/ros2-sim.toml` drives a robot
//! that belongs to the ROS 2 side, played by `tests/ros2_peer.py` (a unicycle and its
//! simulator in plain Cyclone DDS, ROS 2 Jazzy's wire), through the ros2-bridge.
//!
//! Network rule: every DDS participant runs in a private network namespace that holds only
//! loopback (`unshare --net`; multicast discovery also gets `lo`'s multicast flag and route),
//! so nothing is sent to any address but loopback. The peer needs the `cyclonedds` wheel in
//! `${UWBNAV_ROS2_VENV:-~/.cache/uwbnav-ros2-venv}` (`tests/setup.sh` makes it).

#![allow(clippy::unwrap_used)] // a test: a missing key is a failure with its message

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;
use uwbnav_system_tests::{
    binary, lockstep_replay, project_root, read_json, run, scratch, show, stdout, uwbnav,
};

/// How the two sides discover each other.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Discovery {
    /// ROS 2's default: multicast (on `lo` here).
    Multicast,
    /// `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`: unicast to this host only, no multicast.
    Localhost,
    /// `ROS_LOCALHOST_ONLY=1`, Humble's spelling of [`Discovery::Localhost`].
    LocalhostOnly,
}

fn venv_python() -> PathBuf {
    let venv = std::env::var_os("UWBNAV_ROS2_VENV").map_or_else(
        || {
            PathBuf::from(std::env::var_os("HOME").unwrap_or_default())
                .join(".cache/uwbnav-ros2-venv")
        },
        PathBuf::from,
    );
    venv.join("bin/python")
}

/// Cyclone DDS on `lo` by unicast only, its peers the participants of this host.
const UNICAST_XML: &str = r#"<CycloneDDS xmlns="https://cdds.io/config"><Domain Id="any">
  <General><Interfaces><NetworkInterface name="lo"/></Interfaces><AllowMulticast>false</AllowMulticast></General>
  <Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>
    <Peers><Peer address="localhost"/></Peers></Discovery>
</Domain></CycloneDDS>"#;

/// One mission of `launch/ros2-sim.toml` against the peer, in a namespace of its own: the
/// launch's summary and the peer's report.
fn mission(dir: &Path, discovery: Discovery, peer_args: &str, tag: &str) -> (Value, Value) {
    mission_with(dir, discovery, peer_args, tag, |_| {})
}

/// The launch file of the missions.
const ROS2_SIM: &str = "launch/ros2-sim.toml";

/// [`mission`], running `during` (given the pipeline's domain) on this thread while the
/// launch runs: iceoryx2 is shared memory, so `uwbnav estop` reaches the pipeline from outside
/// its network namespace.
fn mission_with(
    dir: &Path,
    discovery: Discovery,
    peer_args: &str,
    tag: &str,
    during: impl FnOnce(&str),
) -> (Value, Value) {
    mission_of(Path::new(ROS2_SIM), dir, discovery, peer_args, tag, during)
}

/// [`mission_with`] of the launch file `launch_file`.
fn mission_of(
    launch_file: &Path,
    dir: &Path,
    discovery: Discovery,
    peer_args: &str,
    tag: &str,
    during: impl FnOnce(&str),
) -> (Value, Value) {
    let py = venv_python();
    assert!(
        py.exists(),
        "{}: no cyclonedds venv (tests/setup.sh makes it)",
        py.display()
    );
    let (summary, report, xml) = (
        dir.join(format!("{tag}.summary.json")),
        dir.join(format!("{tag}.peer.json")),
        dir.join("unicast.xml"),
    );
    std::fs::write(&xml, UNICAST_XML).unwrap();
    let domain = format!("r2{}{tag}", std::process::id());
    let (net, env) = match discovery {
        Discovery::Multicast => (
            "ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo",
            String::new(),
        ),
        Discovery::Localhost => (
            "true",
            format!(
                "export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST CYCLONEDDS_URI=file://{}",
                xml.display()
            ),
        ),
        Discovery::LocalhostOnly => (
            "true",
            format!(
                "export ROS_LOCALHOST_ONLY=1 CYCLONEDDS_URI=file://{}",
                xml.display()
            ),
        ),
    };
    let script = format!(
        "set -u; ip link set lo up; {net}
         [ \"$(ip -o link | wc -l)\" = 1 ] || {{ echo 'the namespace holds more than lo'; exit 99; }}
         {env}
         {py} {peer} -2.0 -1.5 0.0 {report} {peer_args} > {dir}/{tag}.peer.out 2>&1 &
         peer=$!
         sleep 1.5
         timeout 120 {uwbnav} launch {launch_file} --record {dir}/{tag}.mcap --domain {domain} \
           --summary-json {summary} > {dir}/{tag}.launch.out 2>&1
         code=$?
         sleep 0.5; kill -TERM $peer; wait $peer
         exit $code",
        py = py.display(),
        peer = project_root().join("tests/ros2_peer.py").display(),
        report = report.display(),
        dir = dir.display(),
        uwbnav = binary("uwbnav").display(),
        summary = summary.display(),
        launch_file = launch_file.display(),
    );
    let child = Command::new("unshare")
        .args(["--net", "--fork", "bash", "-c", &script])
        .current_dir(project_root())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    during(&domain);
    let o = child.wait_with_output().unwrap();
    let launch_out =
        std::fs::read_to_string(dir.join(format!("{tag}.launch.out"))).unwrap_or_default();
    assert!(o.status.success(), "{}\n{launch_out}", show(&o));
    if !peer_args.contains("--teleop") {
        // the bridge's own writer on /cmd_vel is not another node's
        assert!(!launch_out.contains("other writer(s)"), "{launch_out}");
    }
    (read_json(&summary), read_json(&report))
}

/// What every mission must show, by the ROS 2 side's own account.
fn reached(s: &Value, p: &Value, what: &str) {
    assert_eq!(s["goal_reached"], true, "{what}: {s:#}");
    let names: Vec<&str> = s["processes"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|q| q["name"].as_str())
        .collect();
    assert!(names.contains(&"ros2-bridge"), "{what}: {names:?}");
    for n in ["robot-sim", "encoder-reader", "fake-robot"] {
        assert!(!names.contains(&n), "{what}: {n} ran: {names:?}");
    }
    // the ROS 2 robot is at the goal by its own truth
    let f = p["final_pose"].as_array().unwrap();
    let (x, y) = (f[0].as_f64().unwrap(), f[1].as_f64().unwrap());
    let d = (x - 2.0).hypot(y - 0.5);
    assert!(
        d <= 0.25 + 0.2,
        "{what}: the robot ended {d:.2} m from the goal: {p}"
    );
    assert!(p["cmd_vel_moving"].as_u64().unwrap() >= 20, "{what}: {p}");
    let last: Vec<f64> = p["last_cmd_vel"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(
        last.iter().all(|v| *v == 0.0),
        "{what}: the last /cmd_vel {last:?}"
    );
    assert!(p["poses"].as_u64().unwrap() >= 50, "{what}: {p}");
    // the bridge's own account, in the summary: at least what the ROS 2 side received (a
    // bridge killed with SIGKILL takes the counts since its last health sample with it: up
    // to a second's)
    let r = &s["ros2"];
    let n = |k: &str| {
        r[k].as_u64()
            .unwrap_or_else(|| panic!("{what}: no ros2.{k}: {s:#}"))
    };
    let restarted = s["processes"]
        .as_array()
        .unwrap()
        .iter()
        .any(|q| q["name"] == "ros2-bridge" && q["restarts"].as_u64() > Some(0));
    let slack = if restarted { 25 } else { 0 };
    assert!(
        n("pose_sent") + slack >= p["poses"].as_u64().unwrap(),
        "{what}: {r} {p}"
    );
    assert!(
        n("cmd_vel_sent") + slack >= p["cmd_vel"].as_u64().unwrap(),
        "{what}: {r} {p}"
    );
    assert!(
        n("odom_received") >= 100 && n("ground_truth_received") >= 100,
        "{what}: {r}"
    );
    assert_eq!(
        (n("pose_dropped"), n("cmd_vel_dropped")),
        (0, 0),
        "{what}: {r}"
    );
    assert_eq!(p["pose_frames"], serde_json::json!(["map"]), "{what}");
    let e: Vec<f64> = p["pose_errors_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let mean = e.iter().sum::<f64>() / e.len().max(1) as f64;
    assert!(
        mean < 0.3,
        "{what}: the poses are {mean:.3} m from the truth on average"
    );
    assert!(
        p["tf_pairs"]
            .as_array()
            .unwrap()
            .contains(&serde_json::json!(["map", "odom"])),
        "{what}: {p}"
    );
    assert!(
        p["nodes"]
            .as_array()
            .unwrap()
            .contains(&serde_json::json!("/uwbnav/ros2_bridge")),
        "{what}: {p}"
    );
}

#[test]
fn a_ros2_robot_reaches_the_goal_in_both_discovery_modes() {
    let dir = scratch("ros2-modes");
    for (mode, tag) in [(Discovery::Multicast, "m"), (Discovery::Localhost, "u")] {
        let (s, p) = mission(&dir, mode, "", tag);
        reached(&s, &p, &format!("{mode:?}"));
    }
    // what the bridge brought in (the robot's odometry, the simulator's truth) is recorded
    // like any input, and the recording replays in lockstep bit-identically, without DDS
    let rec = dir.join("m.mcap");
    let again = dir.join("m-replay.mcap");
    let o = run(
        lockstep_replay(&rec, &format!("r2rp{}", std::process::id()))
            .arg("--record")
            .arg(&again),
    );
    assert!(o.status.success(), "{}", show(&o));
    let d = run(uwbnav().arg("diff").arg(&rec).arg(&again));
    assert!(d.status.success(), "{}", show(&d));
    let info = run(uwbnav().arg("info").arg(&rec));
    let text = stdout(&info);
    for topic in [
        "odom/wheel",
        "sim/truth",
        "estimate/pose",
        "planner/command",
    ] {
        let line = text
            .lines()
            .find(|l| l.trim_start().starts_with(topic))
            .unwrap_or_else(|| panic!("no {topic} in: {text}"));
        let n: u64 = line.split_whitespace().nth(1).unwrap().parse().unwrap();
        assert!(n > 50, "{line}");
    }
}

/// The ROS 2 side stops publishing `/odom` for a second: the pipeline holds (a degraded
/// estimate) and `/cmd_vel` is zero while it lasts, then the mission goes on to the goal.
#[test]
fn a_stale_odom_holds_the_robot_at_zero_then_it_recovers() {
    let dir = scratch("ros2-stale");
    let (s, p) = mission(&dir, Discovery::Multicast, "--stale-odom-at 6", "s");
    reached(&s, &p, "stale odom");
    let during = p["cmd_vel_while_stale"].as_array().unwrap();
    assert!(!during.is_empty(), "no /cmd_vel while /odom was stale: {p}");
    for c in during {
        assert!(
            c.as_array()
                .unwrap()
                .iter()
                .all(|v| v.as_f64() == Some(0.0)),
            "a moving /cmd_vel while /odom was stale: {c}: {p}"
        );
    }
    assert!(s["holds"].to_string().contains("degraded"), "{s:#}");
}

/// `uwbnav estop` on a ROS 2 robot: the bridge acknowledges with a zero on `/cmd_vel`, nothing
/// but zeros reach the robot while the stop holds, and after the release it goes on to the
/// goal.
#[test]
fn an_estop_zeroes_cmd_vel_until_it_is_released() {
    let dir = scratch("ros2-estop");
    let mut times = (0.0, 0.0);
    let mut outs = Vec::new();
    let (s, p) = mission_with(&dir, Discovery::Multicast, "--teleop", "e", |domain| {
        let unix = || {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap()
                .as_secs_f64()
        };
        // the peer starts 1.5 s before the launch; the robot moves from about 3 s on
        std::thread::sleep(std::time::Duration::from_secs(6));
        let o = run(uwbnav().args(["estop", "--domain", domain]));
        times.0 = unix();
        outs.push(o);
        std::thread::sleep(std::time::Duration::from_secs(2));
        times.1 = unix();
        outs.push(run(uwbnav().args([
            "estop",
            "--release",
            "--domain",
            domain,
        ])));
    });
    let (engage, release) = (&outs[0], &outs[1]);
    assert_eq!(engage.status.code(), Some(0), "{}", show(engage));
    let text = stdout(engage);
    assert!(
        text.contains("ros2-bridge stopped the wheels (a zero on /cmd_vel)")
            && text.contains("apf-planner holds, reason estop"),
        "{text}"
    );
    assert_eq!(release.status.code(), Some(0), "{}", show(release));
    assert!(
        stdout(release).contains("ros2-bridge released the wheels"),
        "{}",
        show(release)
    );
    reached(&s, &p, "estop");
    let log = p["cmd_vel_log"].as_array().unwrap();
    let during: Vec<&Value> = log
        .iter()
        .filter(|c| {
            let t = c[0].as_f64().unwrap();
            // from the acknowledgement (the zero was published before it) to the release
            t > times.0 + 0.05 && t < times.1
        })
        .collect();
    assert!(
        during.len() >= 10,
        "{} /cmd_vel during the stop: {p}",
        during.len()
    );
    for c in &during {
        assert!(
            c[1].as_f64() == Some(0.0) && c[2].as_f64() == Some(0.0),
            "a moving /cmd_vel during the stop: {c}"
        );
    }
    let moving_before = log
        .iter()
        .any(|c| c[0].as_f64().unwrap() < times.0 - 0.5 && c[1].as_f64() != Some(0.0));
    assert!(moving_before, "the robot never moved before the stop");
    let e = &s["estop"];
    assert_eq!(
        (e["engaged"].as_u64(), e["released"].as_u64()),
        (Some(1), Some(1)),
        "{e}"
    );
    // the peer's silent teleop writer on /cmd_vel: reported once
    let out = std::fs::read_to_string(dir.join("e.launch.out")).unwrap();
    let said = out.matches("other writer(s) on /cmd_vel").count();
    assert_eq!(said, 1, "{out}");
}

/// The ros2-bridge killed with SIGKILL mid-mission (no last zero is possible): `/cmd_vel`
/// stops, the ROS 2 base's own timeout stops the robot, the launcher restarts the bridge and
/// the robot goes on to the goal; the summary counts both incarnations.
#[test]
fn a_killed_bridge_is_restarted_and_the_mission_goes_on() {
    let dir = scratch("ros2-kill");
    let mut killed_at = 0.0;
    let (s, p) = mission_with(&dir, Discovery::Multicast, "", "k", |domain| {
        std::thread::sleep(std::time::Duration::from_secs(6));
        let pid = uwbnav_system_tests::pid_in_domain("ros2-bridge", domain)
            .unwrap_or_else(|| panic!("no ros2-bridge in {domain}"));
        nix::sys::signal::kill(
            nix::unistd::Pid::from_raw(pid),
            nix::sys::signal::Signal::SIGKILL,
        )
        .unwrap();
        killed_at = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_secs_f64();
    });
    reached(&s, &p, "bridge killed");
    let bridge = s["processes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|q| q["name"] == "ros2-bridge")
        .unwrap();
    assert_eq!(bridge["restarts"], 1, "{bridge}");
    // nothing reached the robot for a while after the kill, then the new bridge drove it
    let log = p["cmd_vel_log"].as_array().unwrap();
    let t = |c: &Value| c[0].as_f64().unwrap();
    let next = log
        .iter()
        .find(|c| t(c) > killed_at)
        .unwrap_or_else(|| panic!("no /cmd_vel after the kill: {p}"));
    assert!(
        t(next) - killed_at > 0.05,
        "a /cmd_vel {next} right after the kill"
    );
    assert!(
        log.iter()
            .any(|c| t(c) > killed_at && c[1].as_f64() != Some(0.0)),
        "the restarted bridge never moved the robot"
    );
    // both incarnations' counts: more than the restarted bridge sent alone
    let sent = s["ros2"]["cmd_vel_sent"].as_u64().unwrap();
    let after = log.iter().filter(|c| t(c) > killed_at).count() as u64;
    assert!(
        sent > after + 20,
        "{sent} sent, {after} after the kill: {s:#}"
    );
}

/// `launch/ros2-robot.toml` on a computer without its tag: refused before anything starts,
/// naming the key and the device (in a namespace of its own all the same: no DDS participant
/// ever runs outside one).
#[test]
fn the_ros2_robot_launch_file_fails_naming_the_missing_tag() {
    let o = run(Command::new("unshare")
        .args(["--net", "--fork"])
        .arg(binary("uwbnav"))
        .args(["launch", "launch/ros2-robot.toml", "--no-record"])
        .current_dir(project_root()));
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    let e = uwbnav_system_tests::stderr(&o);
    assert!(
        e.contains(
            "launch/ros2-robot.toml: key `uwb.device`: the serial device /dev/ttyACM0 does not exist"
        ),
        "{e}"
    );
    assert!(!e.contains("panicked"), "{e}");
}

/// A Humble robot: `[ros2] distro = "humble"` runs `ros2-bridge-humble`, whose graph entry
/// carries Humble's 24-byte GIDs: a ROS 2 side that decodes `ros_discovery_info` as Humble does
/// (`--gid-length 24`) lists the bridge's node, discovered with Humble's
/// `ROS_LOCALHOST_ONLY=1`; and the mission reaches the goal as on Jazzy. The Jazzy bridge asked
/// to speak Humble refuses, naming the binary that does.
#[test]
fn a_humble_robot_lists_the_bridge_and_reaches_the_goal() {
    let dir = scratch("ros2-humble");
    let text = std::fs::read_to_string(project_root().join(ROS2_SIM)).unwrap();
    assert!(text.contains("\n[ros2]\n"), "{text}");
    let humble = dir.join("ros2-humble.toml");
    std::fs::write(
        &humble,
        text.replacen("\n[ros2]\n", "\n[ros2]\ndistro = \"humble\"\n", 1),
    )
    .unwrap();
    let (s, p) = mission_of(
        &humble,
        &dir,
        Discovery::LocalhostOnly,
        "--gid-length 24",
        "h",
        |_| {},
    );
    reached(&s, &p, "humble");
    // the Jazzy binary, run by hand for a Humble launch file, says which binary speaks it
    let o = run(Command::new("unshare")
        .args(["--net", "--fork"])
        .arg(binary("ros2-bridge"))
        .arg("--launch")
        .arg(&humble)
        .args(["--domain", &format!("r2hj{}", std::process::id())])
        .current_dir(project_root()));
    assert!(!o.status.success(), "{}", show(&o));
    let e = uwbnav_system_tests::stderr(&o);
    assert!(
        e.contains("needs 24-byte GIDs") && e.contains("ros2-bridge-humble"),
        "{e}"
    );
}

/// `uwbnav bench ros2` as a user runs it: the bridge's latency (estimate → `/uwbnav/pose`,
/// command → `/cmd_vel`) against Cyclone DDS's own between two processes, the bridge's CPU
/// and memory; every figure there and consistent with the others. No figure is held to a
/// target here (a benchmark's figures go in the notes; this machine's host pauses it).
#[test]
fn bench_ros2_measures_the_bridge_against_cyclone_dds() {
    let o = run(uwbnav()
        .args(["bench", "ros2", "--cycles", "30", "--rounds", "1", "--json"])
        .current_dir(project_root()));
    assert!(o.status.success(), "{}", show(&o));
    let j: Value = serde_json::from_str(&stdout(&o)).unwrap();
    let f = |k: &str| j[k].as_f64().unwrap_or_else(|| panic!("no {k}: {j:#}"));
    let lost = j["lost"].as_u64().unwrap();
    assert!(lost <= 3, "{j:#}");
    for path in [
        "pose_bridge_us",
        "pose_baseline_us",
        "cmd_vel_bridge_us",
        "cmd_vel_baseline_us",
    ] {
        let p = &j[path];
        let (p50, p99, n) = (
            p["p50"].as_f64().unwrap(),
            p["p99"].as_f64().unwrap(),
            p["count"].as_u64().unwrap(),
        );
        assert!(n + lost >= 30 && n <= 30, "{path}: {j:#}");
        assert!(p50 > 0.0 && p50 <= p99, "{path}: {j:#}");
    }
    let r = f("ratio_pose_p50");
    let want = j["pose_bridge_us"]["p50"].as_f64().unwrap()
        / j["pose_baseline_us"]["p50"].as_f64().unwrap();
    assert!((r - want).abs() < 1e-9, "{j:#}");
    assert_eq!(
        j["latency_within_2x"].as_bool(),
        Some(r <= 2.0 && f("ratio_cmd_vel_p50") <= 2.0),
        "{j:#}"
    );
    // the real bridge process ran: its CPU and memory were read from /proc
    assert!(
        f("bridge_cpu_pct") > 0.0 && f("bridge_cpu_pct") < 100.0,
        "{j:#}"
    );
    assert!(f("bridge_rss_peak_mb") > 1.0, "{j:#}");
    assert_eq!(j["cycles"], 30);
}

/// `uwbnav bench ros2` refuses what it cannot measure, naming it (exit 2).
#[test]
fn bench_ros2_refuses_bad_input_naming_it() {
    for (args, says) in [
        (
            &["--rounds", "0"][..],
            "bad --cycles 300 / --rounds 0: at least 5 cycles per round",
        ),
        (&["launch/hall-40m.toml"][..], "no [ros2]"),
        (
            &["--python", "/nonexistent/python"][..],
            "/nonexistent/python: no Python with the cyclonedds wheel",
        ),
    ] {
        let o = run(uwbnav()
            .args(["bench", "ros2"])
            .args(args)
            .current_dir(project_root()));
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", show(&o));
        let e = uwbnav_system_tests::stderr(&o);
        assert!(e.contains(says), "{args:?}: {e}");
    }
}

/// A Humble launch file on a computer where only the workspace was built: the launcher refuses
/// it before anything starts, naming the missing `ros2-bridge-humble` and the command that
/// builds it (exit 2). The `uwbnav` run is a copy in a directory of its own, where no Humble
/// bridge lies (the launcher looks for the process binaries next to itself).
#[test]
fn a_humble_launch_without_the_humble_bridge_names_its_build_command() {
    let dir = scratch("ros2-humble-missing");
    let text = std::fs::read_to_string(project_root().join(ROS2_SIM)).unwrap();
    let humble = dir.join("ros2-humble.toml");
    std::fs::write(
        &humble,
        text.replacen("\n[ros2]\n", "\n[ros2]\ndistro = \"humble\"\n", 1),
    )
    .unwrap();
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    for b in ["uwbnav", "obf-estimator"] {
        std::fs::copy(binary(b), bin.join(b)).unwrap();
    }
    let o = run(Command::new("unshare")
        .args(["--net", "--fork"])
        .arg(bin.join("uwbnav"))
        .arg("launch")
        .arg(&humble)
        .args([
            "--no-record",
            "--domain",
            &format!("r2hm{}", std::process::id()),
        ])
        .current_dir(project_root()));
    assert_eq!(o.status.code(), Some(2), "{}", show(&o));
    let e = uwbnav_system_tests::stderr(&o);
    assert!(
        e.contains(&format!(
            "[ros2] distro = \"humble\" runs {}, which is not built: build it with `cargo build \
             --release -p ros2-bridge-process --no-default-features --features humble`",
            bin.join("ros2-bridge-humble").display()
        )),
        "{e}"
    );
    // nothing was started
    assert!(!e.contains(" pid "), "{e}");
}
