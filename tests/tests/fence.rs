//! The fence (`[fence]`) as a user meets it through `uwbnav launch`: an
//! estimate outside the operating area holds the robot with reason `fence`, ranges that
//! cannot explain the estimate hold it with reason `implausible`, the summary says which and
//! when, and the shipped missions (the default one, the hardware-in-the-loop one) are never
//! held by either.

#![allow(clippy::unwrap_used)] // a test: a missing key is a failure with its message

use std::path::{Path, PathBuf};
use std::process::Stdio;

use serde_json::Value;
use uwbnav_recording::channels::{AnySample, samples};
use uwbnav_system_tests::{
    PipelineArgs, launch, project_root, read_json, run, scratch, show, stdout, uwbnav,
};
use uwbnav_types::samples::{PlannerCommand, command_trigger, hold_reason};

fn domain(tag: &str) -> String {
    format!("fe{}{tag}", std::process::id())
}

/// `launch/arena-6m-tdma.toml` with `edit` applied to its text and `extra` appended, written
/// to `dir/name.toml`.
fn arena_variant(dir: &Path, name: &str, edit: impl Fn(String) -> String, extra: &str) -> PathBuf {
    let text = std::fs::read_to_string(project_root().join("launch/arena-6m-tdma.toml")).unwrap();
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, format!("{}\n{extra}", edit(text))).unwrap();
    p
}

/// The recording's commands and truth positions.
fn commands_and_truth(rec: &Path) -> (Vec<PlannerCommand>, Vec<(f64, f64)>) {
    let r = uwbnav_recording::read_file(rec).unwrap();
    let (mut cmds, mut truth) = (Vec::new(), Vec::new());
    for s in samples(&r).unwrap() {
        match s {
            AnySample::Command(c) => cmds.push(c),
            AnySample::Truth(t) => truth.push((t.x, t.y)),
            _ => {}
        }
    }
    (cmds, truth)
}

/// The holds of `reason` in a summary: (commands, holds, first at s).
fn holds(s: &Value, reason: &str) -> (u64, u64, Option<f64>) {
    let h = &s["holds"][reason];
    (
        h["commands"]
            .as_u64()
            .unwrap_or_else(|| panic!("no holds.{reason} in the summary: {s:#}")),
        h["episodes"].as_u64().unwrap(),
        h["first_at_s"].as_f64(),
    )
}

#[test]
fn an_estimate_that_leaves_the_fence_polygon_holds_the_robot_with_reason_fence() {
    let dir = scratch("fence-out");
    // the 6 m arena fenced by its walls with a wall across it at y = 0.3 .. 0.8, open only
    // at its left end (x < -2.5): the start (1.2, 2.2) and the goal (1.5, -1) are inside,
    // the path between them (down through x ≈ 0.3) runs into the wall
    let file = arena_variant(
        &dir,
        "walled",
        |t| t,
        "[fence]\npolygon = [{ x = -4, y = -4 }, { x = 4, y = -4 }, { x = 4, y = 0.3 }, \
         { x = -2.5, y = 0.3 }, { x = -2.5, y = 0.8 }, { x = 4, y = 0.8 }, { x = 4, y = 4 }, \
         { x = -4, y = 4 }]\n",
    );
    let (rec, json) = (dir.join("r.mcap"), dir.join("s.json"));
    let o = run(launch(&[
        "--time-scale",
        "10",
        "--duration",
        "15",
        "--domain",
        &domain("o"),
    ])
    .arg(&file)
    .record(&rec)
    .summary_json(&json));
    // held to the end: the run ends at its duration, the goal unreached
    assert_eq!(o.status.code(), Some(1), "{}", show(&o));
    let s = read_json(&json);
    assert_eq!(s["ended"], "duration", "{s:#}");
    assert_eq!(s["goal_reached"], false);
    let (commands, episodes, first) = holds(&s, "fence");
    assert!(commands >= 20, "{s:#}");
    assert!(episodes >= 1, "{s:#}");
    let first = first.unwrap();
    assert!(
        (0.5..10.0).contains(&first),
        "first fence hold at {first} s"
    );
    assert_eq!(holds(&s, "implausible").0, 0, "{s:#}");
    let f = &s["fence"];
    assert_eq!(f["area"], "polygon", "{f}");
    assert_eq!(f["vertices"].as_array().unwrap().len(), 8, "{f}");
    assert!(f["estimates_outside"].as_u64().unwrap() >= 1, "{f}");
    assert!(f["min_clearance_m"].as_f64().unwrap() < 0.0, "{f}");
    // the printed summary says so too
    let out = stdout(&o);
    assert!(
        out.lines()
            .any(|l| l.starts_with("holds") && l.contains("fence ") && l.contains("first at")),
        "{out}"
    );
    assert!(out.contains("estimates OUTSIDE"), "{out}");
    // every command held for the fence is a zero command, and the robot stopped at the wall
    let (cmds, truth) = commands_and_truth(&rec);
    let held: Vec<&PlannerCommand> = cmds
        .iter()
        .filter(|c| c.hold_reason == hold_reason::FENCE)
        .collect();
    assert!(!held.is_empty());
    assert!(held.iter().all(|c| c.v == 0.0 && c.omega == 0.0));
    // and it is held at the end (the last command planned on an estimate: a deadline may
    // fire while the pipeline stops), short of the wall's far side
    assert_eq!(
        cmds.iter()
            .rev()
            .find(|c| c.trigger == command_trigger::ESTIMATE)
            .map(|c| c.hold_reason),
        Some(hold_reason::FENCE),
        "the last command on an estimate"
    );
    let lowest = truth.iter().map(|t| t.1).fold(f64::INFINITY, f64::min);
    assert!(
        lowest > 0.3,
        "the robot went through the wall to y = {lowest}"
    );
}

#[test]
fn ranges_the_estimate_cannot_explain_hold_the_robot_with_reason_implausible() {
    let dir = scratch("fence-implausible");
    // one anchor's simulated ranges 1 m long (a wrong antenna delay): no position explains
    // the four ranges, and the estimator is not told
    let file = arena_variant(
        &dir,
        "biased",
        |t| {
            let a = "{ id = 3, x = 3.0, y = 3.0 }";
            assert!(t.contains(a), "{t}");
            t.replace(a, "{ id = 3, x = 3.0, y = 3.0, bias = 1.0 }")
        },
        "",
    );
    let (rec, json) = (dir.join("r.mcap"), dir.join("s.json"));
    let o = run(launch(&[
        "--time-scale",
        "10",
        "--duration",
        "10",
        "--domain",
        &domain("i"),
    ])
    .arg(&file)
    .record(&rec)
    .summary_json(&json));
    assert_eq!(o.status.code(), Some(1), "{}", show(&o));
    let s = read_json(&json);
    assert_eq!(s["goal_reached"], false, "{s:#}");
    let (commands, _, first) = holds(&s, "implausible");
    assert!(commands >= 50, "{s:#}");
    // within the first second of estimates (the window's first epochs)
    let first = first.unwrap();
    assert!(first < 1.5, "first implausible hold at {first} s: {s:#}");
    let f = &s["fence"];
    assert!(f["implausible_estimates"].as_u64().unwrap() >= 50, "{f}");
    assert_eq!(holds(&s, "fence").0, 0, "{s:#}");
    let out = stdout(&o);
    assert!(
        out.lines()
            .any(|l| l.starts_with("holds") && l.contains("implausible ")),
        "{out}"
    );
    // held from its first estimates: the robot hardly moved
    let (cmds, truth) = commands_and_truth(&rec);
    assert!(
        cmds.iter()
            .filter(|c| c.hold_reason == hold_reason::IMPLAUSIBLE)
            .all(|c| c.v == 0.0 && c.omega == 0.0)
    );
    let (x0, y0) = truth[0];
    let moved = truth
        .iter()
        .map(|t| (t.0 - x0).hypot(t.1 - y0))
        .fold(0.0, f64::max);
    assert!(
        moved < 0.3,
        "the robot moved {moved} m on implausible estimates"
    );
}

/// A summary that reached the goal without a fence or an implausible hold.
fn never_held(s: &Value, what: &str) {
    assert_eq!(s["goal_reached"], true, "{what}: {s:#}");
    assert_eq!(holds(s, "fence").0, 0, "{what}: {s:#}");
    assert_eq!(holds(s, "implausible").0, 0, "{what}: {s:#}");
    let f = &s["fence"];
    assert_eq!(f["area"], "hull+margin", "{what}: {f}");
    assert_eq!(f["margin_m"], 3.0, "{what}: {f}");
    assert_eq!(f["estimates_outside"], 0, "{what}: {f}");
    assert_eq!(f["implausible_estimates"], 0, "{what}: {f}");
    let clearance = f["min_clearance_m"].as_f64().unwrap();
    assert!(clearance > 0.0, "{what}: {f}");
    eprintln!("{what}: the estimates came within {clearance:.2} m of the fence");
}

#[test]
fn the_default_mission_and_the_hil_mission_are_never_held_by_the_fence() {
    let dir = scratch("fence-shipped");
    let json = dir.join("default.json");
    let o = run(launch(&[
        "--time-scale",
        "10",
        "--no-record",
        "--domain",
        &domain("d"),
    ])
    .summary_json(&json));
    assert!(o.status.success(), "{}", show(&o));
    let s = read_json(&json);
    assert_eq!(s["scenario"], "hall-40m");
    never_held(&s, "the default mission");

    // the robot's own path, with ideal and with harsh fake devices
    for (file, tag) in [
        ("launch/robot-hil.toml", "h"),
        ("launch/robot-hil-harsh.toml", "hh"),
    ] {
        let json = dir.join(format!("{tag}.json"));
        let o = run(uwbnav()
            .args(["launch", file, "--no-record", "--domain", &domain(tag)])
            .summary_json(&json)
            .stdin(Stdio::null()));
        assert!(o.status.success(), "{}", show(&o));
        never_held(&read_json(&json), file);
    }
}
