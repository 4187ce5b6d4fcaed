//! `uwbnav simulate` as a user runs it: every shipped scenario reaches its goal, runs are
//! reproducible from their seed, and bad launch files are refused with a clear message.

use uwbnav_system_tests::{
    PipelineArgs, project_root, read_json, run, scratch, stderr, stdout, uwbnav,
};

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
