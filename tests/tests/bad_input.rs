//! The bad-input matrix of the fault-tolerance issue: one test per row, each at the level a
//! user meets it. The answer to bad input is always a clear error or a counted rejection,
//! never a panic and never a NaN in a published sample.
//!
//! Rows about what reaches the estimator (ranges, timestamps, odometry, anchors in view) are
//! tested on a *doctored recording*: the inputs of `recordings/fig4-tm.mcap` with the fault
//! written into them, replayed in lockstep (`uwbnav replay --lockstep --record`) into the real
//! estimator and planner processes. Each test then reads what the processes published: every
//! estimate and command finite, the estimator's health (`sys/health`, stream `uwb/range` or
//! `odom/wheel`) counting the rejected samples, the pipeline going on to the end. Lockstep makes
//! this exact: no timing is involved.
//!
//! Rows tested where their input enters, in other files:
//! - corrupt or foreign MCAP files: `record_replay.rs` (`a_truncated_recording_...`,
//!   `bad_files_get_a_clear_error_and_no_panic`);
//! - serial garbage, partial lines, silent and vanishing devices: `real_sensors.rs`;
//! - bad CSV and dataset files for `uwbnav import`: `realdata.rs`;
//! - random input to every parser (launch file, DWM1001 lines, encoder lines, CSV and TUC
//!   import, MCAP): the proptests of `shared-types`, `sensor-protocols`, `dataset` and
//!   `recording`.

#![allow(clippy::unwrap_used)] // a test: a missing value is a failure with its message

use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use serde_json::Value;
use uwbnav_recording::channels::{AnySample, samples};
use uwbnav_system_tests::recordings::{of_kind, write_recording};
use uwbnav_system_tests::{
    PipelineArgs, launch, lockstep_replay, project_root, read_json, run, scratch, stderr, stdout,
    uwbnav,
};
use uwbnav_types::samples::{
    GroundTruth, Health, PlannerCommand, PoseEstimate, UwbRange, pose_flags,
};

fn domain(tag: &str) -> String {
    format!("b{}{tag}", std::process::id())
}

/// The base recording's launch file text and its inputs (ranges, odometry, truth), in
/// publication order.
fn base() -> (String, Vec<AnySample>) {
    let path = project_root().join("recordings/fig4-tm.mcap");
    let rec = uwbnav_recording::read_file(&path).unwrap();
    let launch = rec.metadata("uwbnav").unwrap()["launch_file"].clone();
    let inputs = samples(&rec)
        .unwrap()
        .into_iter()
        .filter(|s| {
            matches!(
                s,
                AnySample::Range(_) | AnySample::Odometry(_) | AnySample::Truth(_)
            )
        })
        .collect();
    (launch, inputs)
}

/// Number the samples of each topic 0, 1, ... in order (after samples were inserted or
/// removed), as a reader would have published them.
fn renumber(samples: &mut [AnySample]) {
    let mut next = std::collections::HashMap::<&str, u64>::new();
    for s in samples.iter_mut() {
        let n = next.entry(s.topic()).or_default();
        let h = match s {
            AnySample::Range(r) => &mut r.header,
            AnySample::Odometry(o) => &mut o.header,
            AnySample::Truth(t) => &mut t.header,
            _ => continue,
        };
        h.seq = *n;
        *n += 1;
    }
}

/// Index of the range of `epoch` in `slot`.
fn range_at(samples: &[AnySample], epoch: u64, slot: u32) -> usize {
    samples
        .iter()
        .position(|s| matches!(s, AnySample::Range(r) if r.epoch == epoch && r.slot == slot))
        .unwrap_or_else(|| panic!("no range of epoch {epoch} slot {slot}"))
}

/// Index of the `k`-th odometry sample.
fn odometry_at(samples: &[AnySample], k: usize) -> usize {
    samples
        .iter()
        .enumerate()
        .filter(|(_, s)| matches!(s, AnySample::Odometry(_)))
        .nth(k)
        .map(|(i, _)| i)
        .unwrap()
}

/// What the pipeline published when the doctored inputs were replayed into it.
struct Outcome {
    summary: Value,
    estimates: Vec<PoseEstimate>,
    commands: Vec<PlannerCommand>,
    /// The estimator's last health report.
    health: Health,
    sweeps: usize,
}

impl Outcome {
    /// Samples the estimator rejected on `stream`.
    fn rejected(&self, stream: &str) -> u64 {
        self.health.streams[..self.health.n_streams as usize]
            .iter()
            .find(|s| name(&s.name) == stream)
            .unwrap_or_else(|| panic!("no stream {stream} in the estimator's health"))
            .rejected
    }
}

fn name(bytes: &[u8]) -> String {
    let end = bytes.iter().position(|b| *b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

/// Write the base inputs with `doctor` applied, replay them in lockstep, and return what the
/// pipeline published, after checking what holds for every row: the replay succeeds, and
/// every published estimate and command is finite.
fn replay_doctored(tag: &str, doctor: impl FnOnce(&mut Vec<AnySample>)) -> Outcome {
    let dir = scratch(&format!("bad-{tag}"));
    let (launch, mut inputs) = base();
    doctor(&mut inputs);
    let sweeps = of_kind::<UwbRange>(&inputs)
        .iter()
        .map(|r| r.epoch)
        .collect::<std::collections::BTreeSet<_>>()
        .len();
    let file = dir.join("doctored.mcap");
    write_recording(&file, &launch, 7, &inputs).unwrap();
    let out = dir.join("out.mcap");
    let json = dir.join("s.json");
    let o = run(lockstep_replay(&file, &domain(tag))
        .record(&out)
        .summary_json(&json));
    assert!(o.status.success(), "{}{}", stdout(&o), stderr(&o));
    assert!(
        !stderr(&o).contains("panicked"),
        "a process panicked: {}",
        stderr(&o)
    );
    let summary = read_json(&json);
    let rec = uwbnav_recording::read_file(&out).unwrap();
    let (mut estimates, mut commands, mut health) = (Vec::new(), Vec::new(), None);
    for s in samples(&rec).unwrap() {
        match s {
            AnySample::Estimate(e) => estimates.push(e),
            AnySample::Command(c) => commands.push(c),
            AnySample::Health(h) if name(&h.process) == "obf-estimator" => health = Some(h),
            _ => {}
        }
    }
    for e in &estimates {
        assert!(
            [e.x, e.y, e.theta]
                .iter()
                .chain(&e.cov)
                .all(|v| v.is_finite()),
            "non-finite estimate published: {e:?}"
        );
    }
    for c in &commands {
        assert!(
            c.v.is_finite() && c.omega.is_finite(),
            "non-finite command published: {c:?}"
        );
    }
    Outcome {
        summary,
        estimates,
        commands,
        health: health.expect("the estimator's health in the recording"),
        sweeps,
    }
}

/// The pipeline went on to the end: an estimate for every sweep, a command for every
/// estimate.
fn went_on(o: &Outcome) {
    assert!(
        o.estimates.len() + 1 >= o.sweeps,
        "{} estimates for {} sweeps: {}",
        o.estimates.len(),
        o.sweeps,
        o.summary
    );
    assert_eq!(o.commands.len(), o.estimates.len(), "{}", o.summary);
}

/// Set the range of sweeps `epochs`, slot 0, to `value`.
fn bad_range_values(tag: &str, value: f64) -> Outcome {
    let o = replay_doctored(tag, |s| {
        for epoch in 30..36 {
            let i = range_at(s, epoch, 0);
            if let AnySample::Range(r) = &mut s[i] {
                r.range = value;
            }
        }
    });
    went_on(&o);
    assert_eq!(o.rejected("uwb/range"), 6, "{}", o.summary);
    o
}

#[test]
fn nan_ranges_are_rejected_and_counted() {
    bad_range_values("nan", f64::NAN);
}

#[test]
fn infinite_ranges_are_rejected_and_counted() {
    bad_range_values("inf", f64::INFINITY);
}

#[test]
fn negative_ranges_are_rejected_and_counted() {
    bad_range_values("neg", -3.0);
}

#[test]
fn absurdly_large_ranges_are_rejected_and_counted() {
    bad_range_values("huge", 1.0e9);
}

#[test]
fn ranges_with_a_nan_variance_or_anchor_are_rejected_and_counted() {
    let o = replay_doctored("nanvar", |s| {
        for (k, epoch) in (30..34).enumerate() {
            let i = range_at(s, epoch, 1);
            if let AnySample::Range(r) = &mut s[i] {
                match k {
                    0 => r.variance = f64::NAN,
                    1 => r.variance = -1.0,
                    2 => r.anchor[0] = f64::NAN,
                    _ => r.anchor[1] = f64::INFINITY,
                }
            }
        }
    });
    went_on(&o);
    assert_eq!(o.rejected("uwb/range"), 4, "{}", o.summary);
}

#[test]
fn ranges_from_unknown_anchors_are_rejected_and_counted() {
    let o = replay_doctored("unknown", |s| {
        for epoch in [20, 40, 60] {
            let i = range_at(s, epoch, 1);
            let AnySample::Range(mut r) = s[i] else {
                unreachable!()
            };
            r.anchor_id = 999;
            r.anchor = [50.0, 50.0, 0.0];
            s.insert(i + 1, AnySample::Range(r));
        }
        renumber(s);
    });
    went_on(&o);
    assert_eq!(o.rejected("uwb/range"), 3, "{}", o.summary);
    // the intruder changed nothing: every estimate used its sweep's three ranges
    assert!(
        o.estimates.iter().skip(1).all(|e| e.ranges_used == 3),
        "{:?}",
        o.estimates
            .iter()
            .map(|e| e.ranges_used)
            .collect::<Vec<_>>()
    );
}

#[test]
fn duplicated_ranges_are_rejected_and_counted() {
    let o = replay_doctored("dup", |s| {
        for epoch in [25, 50, 75] {
            let i = range_at(s, epoch, 0);
            let copy = s[i];
            s.insert(i + 1, copy);
        }
        renumber(s);
    });
    went_on(&o);
    assert_eq!(o.rejected("uwb/range"), 3, "{}", o.summary);
    assert!(o.estimates.iter().skip(1).all(|e| e.ranges_used == 3));
}

#[test]
fn out_of_order_ranges_are_rejected_and_counted() {
    // the last range of sweep 50 arrives (is published) after the first of sweep 51: sweep 50
    // was closed without it (as for a lost range), the late one is of a sweep already done
    let o = replay_doctored("ooo", |s| {
        let i = range_at(s, 50, 2);
        let mut late = s.remove(i);
        let j = range_at(s, 51, 0);
        let after = s[j].header().publish_mono_ns + 1_000;
        if let AnySample::Range(r) = &mut late {
            r.header.publish_mono_ns = after;
        }
        s.insert(j + 1, late);
        renumber(s);
    });
    went_on(&o);
    assert_eq!(o.rejected("uwb/range"), 1, "{}", o.summary);
    let e50 = o.estimates.iter().find(|e| e.epoch == 50).unwrap();
    assert!(e50.ranges_used < 3, "{e50:?}");
    assert_ne!(e50.flags & pose_flags::DEGRADED, 0, "{e50:?}");
}

#[test]
fn ranges_with_backwards_timestamps_are_rejected_and_counted() {
    // sweep 60 claims to be older than sweep 59: a clock that jumped back
    let o = replay_doctored("back", |s| {
        let t59 = match s[range_at(s, 59, 0)] {
            AnySample::Range(r) => r.epoch_ns,
            _ => unreachable!(),
        };
        for slot in 0..3 {
            let i = range_at(s, 60, slot);
            if let AnySample::Range(r) = &mut s[i] {
                r.epoch_ns = t59 - 50_000_000;
                r.header.stamp_ns = t59 - 50_000_000;
            }
        }
    });
    assert_eq!(o.rejected("uwb/range"), 3, "{}", o.summary);
    assert!(o.estimates.iter().all(|e| e.epoch != 60), "sweep 60 used");
    // the stamps of the estimates never go backwards
    for w in o.estimates.windows(2) {
        assert!(
            w[1].header.stamp_ns >= w[0].header.stamp_ns,
            "estimate stamps go back: {:?} then {:?}",
            w[0].header,
            w[1].header
        );
    }
}

#[test]
fn odometry_with_duplicated_or_backwards_timestamps_is_rejected_and_counted() {
    let o = replay_doctored("odoback", |s| {
        // a sample delivered twice
        let i = odometry_at(s, 30);
        let copy = s[i];
        s.insert(i + 1, copy);
        // a sample stamped before its predecessor
        let j = odometry_at(s, 61);
        let before = match s[odometry_at(s, 59)] {
            AnySample::Odometry(o) => o.header.stamp_ns,
            _ => unreachable!(),
        };
        if let AnySample::Odometry(o) = &mut s[j] {
            o.header.stamp_ns = before;
        }
        renumber(s);
    });
    went_on(&o);
    assert_eq!(o.rejected("odom/wheel"), 2, "{}", o.summary);
}

#[test]
fn odometry_spikes_and_nans_are_rejected_and_counted() {
    let (_, clean) = base();
    let o = replay_doctored("spike", |s| {
        for (k, n) in [20usize, 40, 60, 80].into_iter().enumerate() {
            let i = odometry_at(s, n);
            if let AnySample::Odometry(o) = &mut s[i] {
                match k {
                    0 => o.v = 250.0,     // an encoder glitch
                    1 => o.omega = -90.0, // rad/s
                    2 => o.v = f64::NAN,
                    _ => o.dt = -0.1,
                }
            }
        }
    });
    went_on(&o);
    assert_eq!(o.rejected("odom/wheel"), 4, "{}", o.summary);
    // the spikes did not throw the estimate off: every position within 0.5 m of the clean
    // replay's truth path (the truth is in the base recording)
    let truth = of_kind::<GroundTruth>(&clean);
    for e in o.estimates.iter().filter(|e| e.flags & 1 != 0) {
        let i = truth
            .partition_point(|t| t.header.stamp_ns < e.header.stamp_ns)
            .min(truth.len() - 1);
        let d = ((e.x - truth[i].x).powi(2) + (e.y - truth[i].y).powi(2)).sqrt();
        assert!(d < 0.5, "estimate {d:.2} m off the truth: {e:?}");
    }
}

#[test]
fn fewer_than_three_anchors_in_view_degrades_the_estimate_and_the_planner_holds() {
    // anchor 3 (slot 2) is out of view for sweeps 40..60
    let o = replay_doctored("two", |s| {
        for epoch in 40..60 {
            let i = range_at(s, epoch, 2);
            s.remove(i);
        }
        renumber(s);
    });
    went_on(&o);
    let degraded: Vec<&PoseEstimate> = o
        .estimates
        .iter()
        .filter(|e| (40..60).contains(&e.epoch))
        .collect();
    assert_eq!(degraded.len(), 20);
    for e in &degraded {
        assert_ne!(e.flags & pose_flags::DEGRADED, 0, "{e:?}");
        assert!(e.ranges_used < 3, "{e:?}");
    }
    // after a few degraded estimates in a row the planner holds: zero velocity, until the
    // anchors are back in view
    let cmd_for = |e: &PoseEstimate| {
        o.commands
            .iter()
            .find(|c| c.header.cause_seq == e.header.seq)
            .unwrap_or_else(|| panic!("no command for estimate {}", e.header.seq))
    };
    let held: Vec<bool> = degraded
        .iter()
        .map(|e| {
            let c = cmd_for(e);
            c.v == 0.0 && c.omega == 0.0
        })
        .collect();
    assert!(held[10..].iter().all(|h| *h), "held: {held:?}");
    let back = o.estimates.iter().find(|e| e.epoch == 62).unwrap();
    assert!(cmd_for(back).v > 0.0, "{:?}", cmd_for(back));
}

/// A launch file with `edit` applied to `launch/paper-fig4.toml`, given to `uwbnav launch`
/// and `uwbnav simulate`: both exit 2, naming the file and each of `expect`. Returns what
/// `simulate` said.
fn refused(tag: &str, edit: impl Fn(&str) -> String, expect: &[&str]) -> String {
    let good = std::fs::read_to_string(project_root().join("launch/paper-fig4.toml")).unwrap();
    let dir = scratch(&format!("badlf-{tag}"));
    let file: PathBuf = dir.join(format!("{tag}.toml"));
    std::fs::write(&file, edit(&good)).unwrap();
    let mut said = String::new();
    for cmd in [
        vec![
            "launch".to_string(),
            "--no-record".into(),
            "--domain".into(),
            domain(tag),
        ],
        vec!["simulate".to_string()],
    ] {
        let o = run(uwbnav().arg(&cmd[0]).arg(&file).args(&cmd[1..]));
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{cmd:?}: {}{err}", stdout(&o));
        assert!(!err.contains("panicked"), "{err}");
        assert!(
            err.contains(&file.display().to_string()),
            "file not named: {err}"
        );
        for e in expect {
            assert!(err.contains(e), "{cmd:?}: {e:?} not in: {err}");
        }
        said = err;
    }
    said
}

#[test]
fn collinear_anchors_are_rejected_at_launch() {
    refused(
        "collinear",
        |t| {
            t.replace("x = 16.0, y = 12.0", "x = 16.0, y = 6.0")
                .replace("x = 8.0, y = 15.0", "x = 4.0, y = 6.0")
        },
        &["collinear"],
    );
}

#[test]
fn launch_file_values_out_of_their_physical_bounds_name_the_key_and_the_bound() {
    // one key of each class: speeds, turn rates, rates and periods, coordinates, noise,
    // tolerances, gains, counts, ranges, process settings; NaN and infinities too
    let cases: [(&str, &str, &str, &[&str]); 13] = [
        (
            "speed",
            "v_max = 1.0 ",
            "v_max = 1e308 ",
            &["key `planner.v_max`: 1e308 is out of bounds: expected 0 < v_max ≤ 10 m/s"],
        ),
        (
            "turn",
            "omega_max = 3.0",
            "omega_max = 500.0",
            &["key `planner.omega_max`: 500 is out of bounds: expected 0 < omega_max ≤ 50 rad/s"],
        ),
        (
            "period",
            "ts = 0.1 ",
            "ts = 1e-9 ",
            &["key `rates.ts`: 1e-9 is out of bounds: expected 0.001 ≤ ts ≤ 10 s"],
        ),
        (
            "slot",
            "uwb_slot = 0.025",
            "uwb_slot = inf",
            &["key `rates.uwb_slot`: inf is out of bounds: expected 0.0001 ≤ uwb_slot ≤ 10 s"],
        ),
        (
            "coordinate",
            "start = { x = 2.0",
            "start = { x = -2e4",
            &["key `start.x`: -20000 is out of bounds: expected -10000 ≤ x ≤ 10000 m"],
        ),
        (
            "goal",
            "goal = { x = 12.0",
            "goal = { x = 1e300",
            &["key `goal.x`: 1e300 is out of bounds"],
        ),
        (
            "noise",
            "range_std = 0.05",
            "range_std = 1e3",
            &["key `noise.range_std`: 1000 is out of bounds: expected 0 < range_std ≤ 10 m"],
        ),
        (
            "nan",
            "v_std = 0.01",
            "v_std = nan",
            &["key `noise.v_std`: not a number (nan): expected 0 ≤ v_std ≤ 10 m/s"],
        ),
        (
            "tolerance",
            "tolerance = 0.3",
            "tolerance = 1e6",
            &["key `goal.tolerance`: 1e6 is out of bounds: expected 0 < tolerance ≤ 100 m"],
        ),
        (
            "gain",
            "value = 30.0",
            "value = 1e12",
            &["key `planner.alpha.value`: 1e12 is out of bounds: expected 0 < value ≤ 1e6"],
        ),
        (
            "count",
            "max_steps = 600",
            "max_steps = 4000000000",
            &["key `planner.max_steps`: 4e9 is out of bounds: expected 1 ≤ max_steps ≤ 1e8"],
        ),
        (
            "range",
            "kind = \"obf\"",
            "kind = \"obf\"\nmax_range = -inf",
            &["key `estimator.max_range`: -inf is out of bounds: expected 0 < max_range ≤ 10000 m"],
        ),
        (
            "cpu",
            "heading = \"fused\"",
            "heading = \"fused\"\n[pipeline.obf_estimator]\ncpu = 5000",
            &["key `pipeline.obf_estimator.cpu`: 5000 is out of bounds: expected 0 ≤ cpu ≤ 1023"],
        ),
    ];
    for (tag, from, to, expect) in cases {
        refused(tag, |t| t.replacen(from, to, 1), expect);
    }
}

#[test]
fn anchors_at_1e300_are_out_of_bounds_not_collinear() {
    let err = refused(
        "far",
        |t| {
            t.replace("x = 10.0, y = 6.0", "x = 1e300, y = 6.0")
                .replace("x = 16.0, y = 12.0", "x = 1e300, y = 1e300")
        },
        &["key `anchors[0].x`: 1e300 is out of bounds: expected -10000 ≤ x ≤ 10000 m"],
    );
    assert!(!err.contains("collinear"), "{err}");
}

#[test]
fn collinear_anchors_far_from_the_origin_are_still_collinear() {
    refused(
        "farline",
        |t| {
            t.replace("x = 10.0, y = 6.0", "x = 9000.0, y = 9000.0")
                .replace("x = 16.0, y = 12.0", "x = 9000.5, y = 9000.5")
                .replace("x = 8.0, y = 15.0", "x = 9001.0, y = 9001.0")
                .replace(
                    "start = { x = 2.0, y = 8.0",
                    "start = { x = 9000.0, y = 8990.0",
                )
                .replace(
                    "goal = { x = 12.0, y = 10.0",
                    "goal = { x = 9005.0, y = 8990.0",
                )
        },
        &["key `anchors`: the anchors are collinear"],
    );
}

#[test]
fn a_campaign_override_out_of_its_bound_names_the_key_the_bound_and_the_condition() {
    let d = scratch("mc-bound");
    let c = d.join("c.toml");
    let text = format!(
        "analysis = \"none\"\nbase = \"{}\"\nruns = 1\n[[axes]]\nname = \"speed\"\n\
         key = \"planner.v_max\"\nvalues = [1.0, 1e308]\n",
        project_root().join("launch/paper-fig4.toml").display()
    );
    std::fs::write(&c, text).unwrap();
    let o = run(uwbnav()
        .arg("montecarlo")
        .arg(&c)
        .arg("--out")
        .arg(d.join("out")));
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    for e in [
        "(condition speed=",
        "key `planner.v_max`: 1e308 is out of bounds: expected 0 < v_max ≤ 10 m/s",
    ] {
        assert!(err.contains(e), "{e:?} not in: {err}");
    }
}

#[test]
fn malformed_launch_files_name_the_key_and_what_is_expected() {
    let cases: [(&str, &str, &str, &[&str]); 5] = [
        // a value of the wrong type
        (
            "type",
            "ts = 0.1 ",
            "ts = \"fast\" ",
            &["rates.ts", "line 29", "expected f64"],
        ),
        // out of range (a tag of its own: the tag names the scratch directory and the domain,
        // and the bounds test has its "range")
        (
            "negative",
            "range_std = 0.05",
            "range_std = -0.05",
            &[
                "noise.range_std",
                "-0.05 is out of bounds",
                "expected 0 < range_std ≤ 10 m",
            ],
        ),
        // a misspelt key
        (
            "unknown",
            "v_max = 1.0",
            "vmax = 1.0",
            &["planner.vmax", "unknown field", "expected one of"],
        ),
        // a missing table
        (
            "missing",
            "goal = { x = 12.0, y = 10.0, tolerance = 0.3 }",
            "",
            &["missing field `goal`"],
        ),
        // not TOML at all: the line is named
        (
            "syntax",
            "[planner]",
            "[planner",
            &["line 33", "unclosed table"],
        ),
    ];
    for (tag, from, to, expect) in cases {
        refused(tag, |t| t.replace(from, to), expect);
    }
}

/// A pipe whose reader is already gone: every write into it fails (EPIPE) or raises SIGPIPE,
/// as for `uwbnav ... | head -1` once `head` has exited.
fn closed_pipe() -> Stdio {
    let (read, write) = nix::unistd::pipe().unwrap();
    drop(read);
    Stdio::from(write)
}

/// Run `cmd` with its standard output (and with `stderr_too` its standard error) into a closed
/// pipe, and check that it ended quietly: exit 0 or killed by SIGPIPE (status 141 in a shell),
/// no panic. Returns the output (standard error captured unless closed too).
fn into_closed_pipe(what: &str, cmd: &mut Command, stderr_too: bool) -> Output {
    cmd.stdout(closed_pipe());
    if stderr_too {
        cmd.stderr(closed_pipe());
    }
    let o = run(cmd);
    let err = stderr(&o);
    assert!(
        !err.contains("panicked") && !err.contains("Broken pipe"),
        "{what}: {err}"
    );
    assert!(
        o.status.success() || o.status.signal() == Some(nix::libc::SIGPIPE),
        "{what}: {:?} (101 is a panic): {err}",
        o.status
    );
    o
}

/// A small campaign of 2 conditions of 2 runs, on launch/paper-fig4.toml.
fn tiny_campaign(dir: &Path) -> PathBuf {
    let base = project_root().join("launch/paper-fig4.toml");
    let text = format!(
        "analysis = \"none\"\nbase = \"{}\"\nruns = 2\nset = {{ planner = {{ max_steps = 50 }} }}\n\
         [[axes]]\nname = \"potential\"\nkey = \"planner.potential\"\nvalues = [\"tm\", \"gm\"]\n",
        base.display()
    );
    let p = dir.join("tiny.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// Ground-truth CSV inputs of `uwbnav import --format csv`: 4 anchors, 40 ranges.
fn tiny_csv(dir: &Path) -> (PathBuf, PathBuf) {
    let anchors = [(1, 0.0, 0.0), (2, 6.0, 0.0), (3, 6.0, 6.0), (4, 0.0, 6.0)];
    let mut a = String::from("anchor_id,x_m,y_m\n");
    for (id, x, y) in anchors {
        a.push_str(&format!("{id},{x},{y}\n"));
    }
    let mut r = String::from("t_s,anchor_id,range_m\n");
    for k in 0..40 {
        let ts = k as f64 * 0.05;
        let (id, ax, ay) = anchors[k % 4];
        r.push_str(&format!(
            "{ts},{id},{}\n",
            (1.0 + 0.3 * ts - ax).hypot(2.0 - ay)
        ));
    }
    let (pa, pr) = (dir.join("a.csv"), dir.join("r.csv"));
    std::fs::write(&pa, a).unwrap();
    std::fs::write(&pr, r).unwrap();
    (pa, pr)
}

#[test]
fn every_command_into_a_closed_pipe_ends_quietly() {
    let d = scratch("closed-pipe");
    let rec = "recordings/fig4-tm.mcap";
    let other = "recordings/fig4-gm.mcap";
    let bytes = std::fs::read(project_root().join(rec)).unwrap();
    let cut = d.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let campaign = tiny_campaign(&d);
    let (anchors, ranges) = tiny_csv(&d);
    let p = |p: &Path| p.display().to_string();
    let (cut, fixed, csv) = (p(&cut), p(&d.join("fixed.mcap")), p(&d.join("csv.mcap")));
    let (anchors, ranges, campaign) = (p(&anchors), p(&ranges), p(&campaign));
    let (mc, field) = (p(&d.join("mc")), p(&d.join("field")));
    let commands: Vec<Vec<&str>> = vec![
        vec!["--help"],
        vec!["--version"],
        vec!["launch", "--help"],
        vec!["info", rec],
        vec!["info", rec, "--json"],
        vec!["diff", rec, other],
        vec!["diff", rec, rec, "--json"],
        vec!["latency", rec],
        vec!["latency", rec, "--json"],
        vec!["evaluate", rec],
        vec!["evaluate", rec, "--json"],
        vec!["recover", &cut, "-o", &fixed],
        vec![
            "import",
            "--format",
            "csv",
            "--ranges",
            &ranges,
            "--anchors",
            &anchors,
            "-o",
            &csv,
        ],
        vec!["simulate", "launch/paper-fig4.toml"],
        vec!["simulate", "launch/paper-fig4.toml", "--json"],
        vec!["montecarlo", &campaign, "--threads", "1", "--out", &mc],
        vec!["plot", "field", "launch/paper-fig4.toml", "--out", &field],
    ];
    for c in &commands {
        into_closed_pipe(&c.join(" "), uwbnav().args(c), false);
    }
}

/// `uwbnav launch launch/paper-fig4.toml --no-record --time-scale 10 --domain DOMAIN`.
fn fig4_launch(domain: &str) -> Command {
    let mut c = launch(&["--no-record", "--time-scale", "10", "--domain", domain]);
    c.arg("launch/paper-fig4.toml");
    c
}

#[test]
fn the_pipeline_commands_into_a_closed_pipe_finish_their_run() {
    // launch, replay and bench supervise processes: a reader that goes away drops their
    // output, never the run; the summary JSON is still written and the exit code is the run's
    let d = scratch("closed-pipe-run");
    let json = d.join("launch.json");
    into_closed_pipe(
        "launch",
        fig4_launch(&domain("cpl")).summary_json(&json),
        false,
    );
    assert_eq!(read_json(&json)["ended"], "goal");
    let json = d.join("replay.json");
    into_closed_pipe(
        "replay",
        uwbnav()
            .args(["replay", "recordings/fig4-tm.mcap", "--lockstep"])
            .args(["--domain", &domain("cpr"), "--summary-json"])
            .arg(&json),
        false,
    );
    assert!(json.is_file(), "no replay summary");
    into_closed_pipe(
        "bench latency",
        uwbnav().args(["bench", "latency", "--cycles", "20"]).args([
            "--rounds",
            "1",
            "--priority",
            "0",
        ]),
        false,
    );
}

#[test]
fn a_launch_with_its_standard_error_closed_too_runs_to_the_goal() {
    // every process logs (RUST_LOG=info) into the launcher's closed standard error: none may
    // panic, the launcher's status lines are dropped, the run reaches its goal
    let d = scratch("closed-stderr");
    let json = d.join("s.json");
    let o = into_closed_pipe(
        "launch",
        fig4_launch(&domain("cse"))
            .env("RUST_LOG", "info")
            .summary_json(&json),
        true,
    );
    assert!(o.status.success(), "{:?}", o.status);
    let s = read_json(&json);
    assert_eq!(s["ended"], "goal", "{s}");
    for p in s["processes"].as_array().unwrap() {
        assert_eq!(p["exit_code"], 0, "{p}");
        assert_eq!(p["restarts"], 0, "{p}");
    }
    // a command that only reports an error into a closed standard error ends quietly too
    into_closed_pipe(
        "info of a missing file",
        uwbnav().arg("info").arg(d.join("missing.mcap")),
        true,
    );
}

#[test]
fn a_standard_output_on_a_full_disk_is_an_error_not_a_panic() {
    // /dev/full: every write fails with ENOSPC. The output is lost, so the command says so
    // and fails; a launch says so and keeps its run's exit code (the goal is reached)
    let full = || Stdio::from(std::fs::File::create("/dev/full").unwrap());
    for args in [
        vec!["info", "recordings/fig4-tm.mcap"],
        vec!["simulate", "launch/paper-fig4.toml", "--json"],
    ] {
        let o = run(uwbnav().args(&args).stdout(full()));
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(
            err.contains("uwbnav: error: cannot write to standard output: No space left on device"),
            "{args:?}: {err}"
        );
    }
    let o = run(fig4_launch(&domain("full")).stdout(full()));
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(err.contains("cannot write to standard output"), "{err}");
}
