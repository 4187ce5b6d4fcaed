//! Load: with every core busy (`stress-ng --cpu <cores>`, which `tests/setup.sh` installs), a
//! 60 s launch at 1x keeps running, records every sample, and reports its deadline misses
//! honestly: what the summary says is what the processes' own health reports in the
//! recording say.
//!
//! The test asserts that nothing crashes and nothing is lost, not that no deadline is missed:
//! a virtual machine's host pauses it for up to ~150 ms at times, and a miss then is the truth. It
//! prints the misses (`cargo test --release --test load -- --nocapture`).

#![allow(clippy::unwrap_used)] // a test: a missing key is a failure with its message

use std::collections::BTreeMap;
use std::os::unix::process::CommandExt;
use std::process::{Child, Command, Stdio};

use uwbnav_recording::channels::{AnySample, samples};
use uwbnav_system_tests::{
    PipelineArgs, project_root, read_json, run, scratch, stderr, stdout, uwbnav,
};

/// stress-ng on every core, in its own process group (killed with it when dropped).
struct Stress(Child);

impl Stress {
    fn start(seconds: u32) -> Self {
        let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
        let child = Command::new("stress-ng")
            .args([
                "--cpu",
                &cores.to_string(),
                "--timeout",
                &format!("{seconds}s"),
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .process_group(0)
            .spawn()
            .expect("stress-ng is not installed: `bash tests/setup.sh` installs it");
        Stress(child)
    }
}

impl Drop for Stress {
    fn drop(&mut self) {
        let pgid = self.0.id() as i32;
        let _ = Command::new("kill")
            .args(["-KILL", "--", &format!("-{pgid}")])
            .status();
        let _ = self.0.wait();
    }
}

fn name(bytes: &[u8]) -> String {
    let end = bytes.iter().position(|b| *b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

#[test]
fn a_60_s_launch_at_1x_with_every_core_busy_loses_nothing_and_reports_its_misses() {
    let dir = scratch("load");
    // the paper's Fig. 4 area at a walking pace, so the run lasts the whole minute
    let text = std::fs::read_to_string(project_root().join("launch/paper-fig4.toml")).unwrap();
    let text = text
        .replace("v_max = 1.0 ", "v_max = 0.15 ")
        .replace("max_steps = 600", "max_steps = 2000");
    assert!(text.contains("v_max = 0.15"), "paper-fig4.toml changed");
    let launch = dir.join("slow.toml");
    std::fs::write(&launch, text).unwrap();
    let rec = dir.join("run.mcap");
    let json = dir.join("s.json");

    let stress = Stress::start(90);
    // let stress-ng take the cores before the launch
    std::thread::sleep(std::time::Duration::from_millis(500));
    let o = run(uwbnav()
        .arg("launch")
        .arg(&launch)
        .args([
            "--duration",
            "60",
            "--domain",
            &format!("l{}", std::process::id()),
        ])
        .record(&rec)
        .summary_json(&json));
    drop(stress);
    let s = read_json(&json);
    let show = format!("{}{}", stdout(&o), stderr(&o));

    // it kept running to the end: ended on --duration (exit 1), every process exited cleanly,
    // none died or was restarted
    assert_eq!(s["ended"], "duration", "{show}");
    assert_eq!(o.status.code(), Some(1), "{show}");
    assert!(s["sim_time_s"].as_f64().unwrap() >= 60.0, "{s}");
    for p in s["processes"].as_array().unwrap() {
        assert_eq!(p["exit_code"], 0, "{p}: {show}");
        assert_eq!(p["killed"], false, "{p}");
        assert_eq!(p["restarts"].as_u64().unwrap_or(0), 0, "{p}");
    }
    assert!(!show.contains("panicked"), "{show}");

    // nothing lost: every topic complete, and the file holds the minute
    let topics = s["recorded"].as_object().unwrap();
    for (topic, t) in topics {
        assert_eq!(t["lost"], 0, "{topic} lost samples: {s}");
    }
    let n = |t: &str| topics[t]["recorded"].as_u64().unwrap();
    assert!(n("sim/truth") >= 12_000, "{s}");
    assert!(n("uwb/range") >= 1_790, "{s}");
    assert!(n("odom/wheel") >= 595, "{s}");
    assert!(n("estimate/pose") >= 595, "{s}");
    assert!(n("planner/command") >= 595, "{s}");

    // the misses the summary reports are the ones the processes reported in their health,
    // as recorded: per "process:topic", the last report of each process
    let rec = uwbnav_recording::read_file(&rec).unwrap();
    let mut last: BTreeMap<String, BTreeMap<String, u64>> = BTreeMap::new();
    for smp in samples(&rec).unwrap() {
        if let AnySample::Health(h) = smp {
            let streams = h.streams[..h.n_streams as usize]
                .iter()
                .map(|st| (name(&st.name), st.missed_deadlines))
                .collect();
            last.insert(name(&h.process), streams);
        }
    }
    let mut recorded_misses = BTreeMap::new();
    for (process, streams) in &last {
        for (topic, m) in streams {
            if *m > 0 {
                recorded_misses.insert(format!("{process}:{topic}"), *m);
            }
        }
    }
    let reported: BTreeMap<String, u64> = s["deadline_misses"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, v)| (k.clone(), v.as_u64().unwrap()))
        .filter(|(_, v)| *v > 0)
        .collect();
    assert_eq!(reported, recorded_misses, "summary vs recorded health: {s}");
    println!(
        "60 s at 1x under stress-ng: deadline misses {reported:?}, latency p50 {} us p99 {} \
         us max {} us, degraded estimates {}, holding commands {}",
        s["latency_us"]["p50"],
        s["latency_us"]["p99"],
        s["latency_us"]["max"],
        s["degraded_estimates"],
        s["holding_commands"]
    );
}
