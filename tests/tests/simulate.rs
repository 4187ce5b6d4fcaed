//! `uwbnav simulate` as a user runs it: every shipped scenario reaches its goal, runs are
//! reproducible from their seed, bad launch files are refused with a clear message, and the
//! planner's rules hold the robot as they do in the pipeline.

use uwbnav_system_tests::{
    PipelineArgs, launch, project_root, read_json, run, scratch, show, stderr, stdout, uwbnav,
};

#[test]
fn a_range_outage_holds_the_robot_the_same_way_in_simulate_and_in_the_pipeline() {
    // the Section V arena with no range from 1.0 s to 2.0 s: the estimator dead-reckons,
    // its estimates are degraded, and after `pipeline.max_degraded_estimates` (1) of them
    // in a row the planner holds the robot until a sweep brings ranges again
    let dir = scratch("outage");
    let text = std::fs::read_to_string(project_root().join("launch/arena-6m-tdma.toml")).unwrap();
    let file = dir.join("outage.toml");
    let noise = "[noise]\n";
    assert!(text.contains(noise), "{text}");
    std::fs::write(
        &file,
        text.replace(
            noise,
            &format!("{noise}range_outage = {{ start = 1.0, duration = 1.0 }}\n"),
        ),
    )
    .unwrap();
    let sim_json = dir.join("simulate.json");
    let o = run(uwbnav()
        .arg("simulate")
        .arg(&file)
        .arg("--summary-json")
        .arg(&sim_json));
    assert!(o.status.success(), "{}", show(&o));
    assert!(
        stdout(&o)
            .lines()
            .any(|l| l.starts_with("holds") && l.contains("degraded ")),
        "{}",
        show(&o)
    );
    let pipe_json = dir.join("launch.json");
    let domain = format!("so{}", std::process::id());
    let o = run(
        launch(&["--time-scale", "5", "--duration", "8", "--domain", &domain])
            .arg(&file)
            .summary_json(&pipe_json),
    );
    assert!(o.status.success(), "{}", show(&o));
    let (sim, pipe) = (read_json(&sim_json), read_json(&pipe_json));
    for s in [&sim, &pipe] {
        assert_eq!(s["goal_reached"], true, "{s:#}");
    }
    let degraded = |s: &serde_json::Value| {
        let h = &s["holds"]["degraded"];
        (
            h["commands"].as_u64().unwrap(),
            h["episodes"].as_u64().unwrap(),
            h["first_at_s"].as_f64().unwrap_or(f64::NAN),
        )
    };
    let (sim_d, pipe_d) = (degraded(&sim), degraded(&pipe));
    // one hold, from the second degraded estimate (1.2 s) through the last epoch whose
    // sweep the outage cut short (2.0 s): nine commands in both
    assert_eq!(sim_d, (9, 1, sim_d.2), "simulate {sim:#}");
    assert!((sim_d.2 - 1.2).abs() < 1e-6, "simulate {sim:#}");
    assert_eq!(pipe_d.1, 1, "pipeline {pipe:#}");
    assert!(
        pipe_d.0.abs_diff(sim_d.0) <= 1 && (pipe_d.2 - sim_d.2).abs() < 0.15,
        "simulate {sim_d:?}, pipeline {pipe_d:?}"
    );
    // and no other rule held either run
    for s in [&sim, &pipe] {
        for (reason, h) in s["holds"].as_object().unwrap() {
            if reason != "degraded" {
                assert_eq!(h["commands"], 0, "{reason}: {s:#}");
            }
        }
    }
}

fn shipped_scenarios() -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(project_root().join("launch"))
        .expect("launch/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        // launch/ also holds the uwbnav crate's Cargo.toml: every other .toml is a launch file
        .filter(|p| p.extension().is_some_and(|x| x == "toml") && !p.ends_with("Cargo.toml"))
        .collect();
    v.sort();
    assert!(
        v.len() >= 3,
        "expected at least the three paper scenarios, found {v:?}"
    );
    v
}

#[test]
fn every_shipped_scenario_reaches_its_goal_with_both_estimators() {
    let dir = scratch("reach");
    for file in shipped_scenarios() {
        for est in ["obf", "ekf"] {
            let json = dir.join("s.json");
            let o = run(uwbnav()
                .arg("simulate")
                .arg(&file)
                .args(["--estimator", est, "--summary-json"])
                .arg(&json));
            assert!(
                o.status.success(),
                "{} {est}: {}{}",
                file.display(),
                stdout(&o),
                stderr(&o)
            );
            let s = read_json(&json);
            assert_eq!(s["goal_reached"], true, "{} {est}: {s}", file.display());
            for key in [
                "steps",
                "final_error_m",
                "rmse_xy_m",
                "rmse_theta_rad",
                "max_std_xy_m",
            ] {
                assert!(
                    s[key].is_number(),
                    "{}: missing {key} in {s}",
                    file.display()
                );
            }
            assert!(
                s["final_error_m"].as_f64().unwrap() < 0.5,
                "{}: {s}",
                file.display()
            );
        }
    }
}

#[test]
fn same_seed_gives_identical_summaries_and_another_seed_does_not() {
    let dir = scratch("seed");
    let go = |seed: &str, name: &str| {
        let p = dir.join(name);
        let o = run(uwbnav()
            .args([
                "simulate",
                "launch/paper-fig4.toml",
                "--seed",
                seed,
                "--summary-json",
            ])
            .arg(&p));
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read(&p).unwrap()
    };
    let a = go("11", "a.json");
    let b = go("11", "b.json");
    let c = go("12", "c.json");
    assert_eq!(a, b, "same seed, different summaries");
    assert_ne!(a, c, "different seeds gave identical summaries");
}

#[test]
fn default_scenario_is_the_hall_mission_and_potential_can_be_overridden() {
    let o = run(uwbnav().args(["simulate", "--potential", "gm", "--json"]));
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(s["scenario"], "hall-40m");
    assert_eq!(s["potential"], "gm");
    assert_eq!(s["goal_reached"], true);
}

#[test]
fn trajectory_csv_has_one_row_per_step() {
    let dir = scratch("traj");
    let csv = dir.join("t.csv");
    let json = dir.join("s.json");
    let o = run(uwbnav()
        .args(["simulate", "--trajectory"])
        .arg(&csv)
        .summary_json(&json));
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&csv).unwrap();
    let steps = read_json(&json)["steps"].as_u64().unwrap() as usize;
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].starts_with("k,t_s,x_m,y_m"));
    assert_eq!(lines.len(), steps + 2, "header + steps 0..=steps");
    assert!(!text.contains("NaN"), "a NaN reached the trajectory");
}

/// Each bad launch file is refused with exit code 2 and a message naming the file, the key
/// and what is expected; never a panic.
#[test]
fn bad_launch_files_get_clear_errors() {
    let dir = scratch("bad");
    let good = std::fs::read_to_string(project_root().join("launch/symmetric-10m.toml")).unwrap();
    let cases: Vec<(&str, String, &[&str])> = vec![
        (
            "syntax",
            "this is = not [valid\n".into(),
            &["syntax.toml", "line 1"],
        ),
        (
            "two-anchors",
            good.replace("  { id = 3, x = 10.5, y = 10.5 },\n", "")
                .replace("  { id = 4, x = -0.5, y = 10.5 },\n", ""),
            &["two-anchors.toml", "`anchors`", "at least 3"],
        ),
        (
            "collinear",
            good.replace(
                "{ id = 3, x = 10.5, y = 10.5 }",
                "{ id = 3, x = 4.0, y = -0.5 }",
            )
            .replace(
                "{ id = 4, x = -0.5, y = 10.5 }",
                "{ id = 4, x = 20.0, y = -0.5 }",
            ),
            &["collinear.toml", "`anchors`", "collinear"],
        ),
        (
            "negative-noise",
            good.replace("range_std = 0.05", "range_std = -0.05"),
            &[
                "negative-noise.toml",
                "`noise.range_std`",
                "-0.05 is out of bounds: expected 0 < range_std ≤ 10 m",
            ],
        ),
        (
            "unknown-potential",
            good.replace("potential = \"tm\"", "potential = \"gdop\""),
            &[
                "unknown-potential.toml",
                "`planner.potential`",
                "gdop",
                "tm",
            ],
        ),
        (
            "typo",
            good.replace("v_std = 0.01", "v_sdt = 0.01"),
            &["typo.toml", "noise", "v_sdt", "v_std"],
        ),
        (
            "wrong-type",
            good.replace("max_steps = 300", "max_steps = \"many\""),
            &["wrong-type.toml", "`planner.max_steps`"],
        ),
    ];
    for (name, text, needles) in cases {
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(&path, text).unwrap();
        let o = run(uwbnav().arg("simulate").arg(&path));
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(!err.contains("panicked"), "{name} panicked: {err}");
        for n in needles {
            assert!(err.contains(n), "{name}: `{n}` missing from: {err}");
        }
    }
    let o = run(uwbnav().args(["simulate", "/nonexistent/scenario.toml"]));
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("/nonexistent/scenario.toml"));
}

#[test]
fn help_explains_the_command() {
    let o = run(uwbnav().args(["simulate", "--help"]));
    assert!(o.status.success());
    let h = stdout(&o);
    for n in [
        "--seed",
        "--summary-json",
        "--potential",
        "--estimator",
        "hall-40m",
    ] {
        assert!(h.contains(n), "--help lacks {n}: {h}");
    }
}
