//! `uwbnav bench latency` and the launch file's `wake` key as a user runs them.
//!
//! Timing: this machine's host may pause it for up to ~150 ms, and other builds share its two
//! cores. Nothing here asserts a latency figure: the benchmark's JSON must be complete and
//! consistent (positive medians, ordered percentiles, the ratio computed from the medians it
//! reports), and every wake strategy must drive the pipeline to the goal.

#![allow(clippy::unwrap_used)] // a test: a missing key is a failure with its message

use serde_json::Value;
use std::process::Output;

use uwbnav_system_tests::{
    PipelineArgs, launch, project_root, read_json, run, scratch, stderr, stdout, summary_process,
    uwbnav,
};

/// One at a time: the spinning strategies take both cores, and the figures of one test should
/// not be those of another's load.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn domain(tag: &str) -> String {
    format!("t{}{tag}", std::process::id())
}

fn num(v: &Value, what: &str) -> f64 {
    v.as_f64()
        .unwrap_or_else(|| panic!("{what} is not a number: {v}"))
}

/// One measured chain: percentiles positive and ordered, CPU per process, count.
fn check_chain(c: &Value, what: &str, cycles: u64) {
    let p50 = num(&c["p50_us"], &format!("{what}.p50_us"));
    assert!(p50 > 0.0, "{what}: p50 {p50}: {c}");
    let mut last = p50;
    for k in ["p90_us", "p99_us", "p999_us", "max_us"] {
        let v = num(&c[k], &format!("{what}.{k}"));
        assert!(
            v >= last,
            "{what}: {k} {v} below the previous percentile {last}: {c}"
        );
        last = v;
    }
    // a latency is not more than the 150 ms a host pause can add to it, plus its own
    assert!(last < 1e6, "{what}: max {last} us: {c}");
    assert!(
        c["count"].as_u64().unwrap() >= cycles,
        "{what}: fewer samples than cycles: {c}"
    );
    let cpu = num(&c["cpu_pct"], &format!("{what}.cpu_pct"));
    assert!(cpu > 0.0 && cpu.is_finite(), "{what}: cpu {cpu}: {c}");
    let procs = c["processes"].as_array().unwrap();
    assert!(procs.len() >= 3, "{what}: processes {procs:?}");
    for p in procs {
        assert!(p["name"].is_string(), "{p}");
        assert!(num(&p["cpu_pct"], "cpu_pct") >= 0.0, "{p}");
    }
}

fn check_strategy(s: &Value, cycles: u64) {
    for k in ["pipeline", "bare_iceoryx2", "unix_socket"] {
        check_chain(&s[k], k, cycles);
    }
    let p = num(&s["pipeline"]["p50_us"], "p50");
    for (chain, ratio) in [
        ("bare_iceoryx2", "ratio_pipeline_to_bare_p50"),
        ("unix_socket", "ratio_pipeline_to_socket_p50"),
    ] {
        let b = num(&s[chain]["p50_us"], "p50");
        let r = num(&s[ratio], ratio);
        assert!(
            (r - p / b).abs() < 1e-9 * r.max(1.0),
            "{ratio} {r} != {p} / {b}: {s}"
        );
    }
    // the pipeline's hops are measured, so is the share of its two processes' work
    let hops = s["pipeline"]["hops_us"].as_object().unwrap();
    assert!(hops.contains_key("uwb/range -> estimate/pose"), "{hops:?}");
    assert!(
        hops.contains_key("estimate/pose -> planner/command"),
        "{hops:?}"
    );
}

/// `uwbnav bench latency --cycles CYCLES --rounds 1 ARGS`; asserts it succeeded.
fn bench(cycles: u64, args: &[&str]) -> Output {
    let o = run(uwbnav()
        .args(["bench", "latency", "--rounds", "1", "--cycles"])
        .arg(cycles.to_string())
        .args(args));
    assert!(o.status.success(), "{}{}", stdout(&o), stderr(&o));
    o
}

#[test]
fn bench_latency_json_has_every_figure_and_consistent_ratios() {
    let _one = serial();
    let cycles = 30;
    let o = bench(cycles, &["--json"]);
    let d: Value = serde_json::from_str(&stdout(&o))
        .unwrap_or_else(|e| panic!("not JSON ({e}): {}", stdout(&o)));
    // the top level is the first (here the only, default) strategy: event
    assert_eq!(d["wake"], "event", "{d}");
    assert_eq!(d["cycles"], cycles, "{d}");
    check_strategy(&d, cycles);
    assert_eq!(d["runs"].as_array().unwrap().len(), 1, "{d}");
    // progress went to standard error, one line per measurement at least
    let err = stderr(&o);
    for what in [
        "the pipeline",
        "the bare iceoryx2 chain",
        "the Unix-socket chain",
    ] {
        assert!(err.contains(what), "no progress for {what}: {err}");
    }
}

#[test]
fn bench_latency_measures_every_wake_strategy_and_prints_a_table() {
    let _one = serial();
    let cycles = 20;
    let o = bench(cycles, &["--wake", "all", "--json"]);
    let d: Value = serde_json::from_str(&stdout(&o)).unwrap();
    let runs = d["runs"].as_array().unwrap();
    let names: Vec<&str> = runs.iter().map(|r| r["wake"].as_str().unwrap()).collect();
    assert_eq!(names, ["event", "spin", "predictive"], "{d}");
    for r in runs {
        check_strategy(r, cycles);
    }
    // the table, without --json
    let o = bench(10, &["--wake", "predictive"]);
    let out = stdout(&o);
    for w in [
        "wake predictive",
        "pipeline",
        "bare iceoryx2",
        "unix socket",
        "p99.9",
        "ratio p50",
    ] {
        assert!(out.contains(w), "no `{w}` in the table: {out}");
    }
}

#[test]
fn bench_latency_help_and_bad_arguments() {
    let o = run(uwbnav().args(["bench", "latency", "--help"]));
    assert!(o.status.success(), "{}", stderr(&o));
    let help = stdout(&o);
    for w in [
        "--cycles",
        "--rate",
        "--json",
        "--wake",
        "bare iceoryx2",
        "Unix",
    ] {
        assert!(help.contains(w), "no `{w}` in --help: {help}");
    }
    for bad in [
        &["--wake", "sometimes"][..],
        &["--cycles", "2"][..],
        &["--rate", "0"][..],
        &["--priority", "100"][..],
    ] {
        let o = run(uwbnav().args(["bench", "latency"]).args(bad));
        assert_eq!(
            o.status.code(),
            Some(2),
            "{bad:?}: {}{}",
            stdout(&o),
            stderr(&o)
        );
        assert!(!stderr(&o).contains("panicked"), "{bad:?}: {}", stderr(&o));
    }
}

/// The Fig. 4 launch file with `wake` set for every process of the pipeline.
fn with_wake(dir: &std::path::Path, wake: &str) -> std::path::PathBuf {
    let mut text = std::fs::read_to_string(project_root().join("launch/paper-fig4.toml"))
        .expect("launch/paper-fig4.toml");
    for p in [
        "robot_sim",
        "uwb_reader",
        "encoder_reader",
        "obf_estimator",
        "apf_planner",
    ] {
        text.push_str(&format!("\n[pipeline.{p}]\nwake = \"{wake}\"\n"));
    }
    let f = dir.join(format!("fig4-{wake}.toml"));
    std::fs::write(&f, text).unwrap();
    f
}

#[test]
fn every_wake_strategy_drives_the_pipeline_to_the_goal() {
    let _one = serial();
    let dir = scratch("wake");
    let mut estimator_cpu = Vec::new();
    for wake in ["event", "spin", "predictive"] {
        let file = with_wake(&dir, wake);
        let json = dir.join(format!("{wake}.json"));
        let d = domain(&format!("w{}", &wake[..2]));
        let o = run(
            launch(&["--time-scale", "10", "--no-record", "--domain", &d])
                .arg(&file)
                .summary_json(&json),
        );
        assert!(
            o.status.success(),
            "wake {wake}: {}{}",
            stdout(&o),
            stderr(&o)
        );
        let s = read_json(&json);
        assert_eq!(s["goal_reached"], true, "wake {wake}: {s}");
        assert!(
            num(&s["final_error_m"], "final_error_m") < 0.5,
            "wake {wake}: {s}"
        );
        assert!(
            s["latency_us"]["count"].as_u64().unwrap() > 20,
            "wake {wake}: {s}"
        );
        for p in s["processes"].as_array().unwrap() {
            assert_eq!(p["exit_code"], 0, "wake {wake}: {p}");
            assert_eq!(p["killed"], false, "wake {wake}: {p}");
        }
        let est = summary_process(&s, "obf-estimator");
        estimator_cpu.push(num(&est["cpu_per_sim_s"], "cpu_per_sim_s"));
    }
    // the key took effect: a spinning estimator uses far more CPU than a blocking one
    assert!(
        estimator_cpu[1] > 3.0 * estimator_cpu[0],
        "estimator CPU per simulated s, event / spin / predictive: {estimator_cpu:?}"
    );
}

#[test]
fn a_bad_wake_value_is_named_with_its_key() {
    let dir = scratch("badwake");
    let mut text = std::fs::read_to_string(project_root().join("launch/paper-fig4.toml")).unwrap();
    text.push_str("\n[pipeline.apf_planner]\nwake = \"busy\"\n");
    let f = dir.join("bad.toml");
    std::fs::write(&f, text).unwrap();
    let o = run(launch(&["--no-record"]).arg(&f));
    assert_eq!(o.status.code(), Some(2), "{}{}", stdout(&o), stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("pipeline.apf_planner.wake"), "{e}");
    assert!(e.contains("predictive"), "{e}");
}
