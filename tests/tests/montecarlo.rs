//! `uwbnav montecarlo` and `uwbnav plot` as a user runs them: determinism across thread
//! counts, shard-merge equality, every shipped campaign runs, the plots are written, the
//! TM-vs-GM result is either reproduced or reported as not reproduced in launch/README.md.

#![allow(clippy::unwrap_used)] // test helpers: a failure is a test failure

use std::path::{Path, PathBuf};

use uwbnav_system_tests::{project_root, read_json, run, scratch, stderr, stdout, uwbnav};

/// The small campaign written into `dir`: its path, as an argument.
fn small_campaign(dir: &Path) -> String {
    let base = project_root().join("launch/paper-fig4.toml");
    let text = format!(
        r#"
name = "small"
analysis = "tm-vs-gm"
base = "{}"
seed = 4
runs = 12
set = {{ planner = {{ max_steps = 200 }} }}
[[axes]]
name = "noise"
levels = [
  {{ label = "low", set = {{ noise = {{ range_std = 0.02, v_std = 0.01, omega_std = 0.01 }} }} }},
  {{ label = "mid", set = {{ noise = {{ range_std = 0.05, v_std = 0.05, omega_std = 0.05 }} }} }},
  {{ label = "high", set = {{ noise = {{ range_std = 0.1, v_std = 0.2, omega_std = 0.2 }} }} }},
]
[[axes]]
name = "potential"
key = "planner.potential"
values = ["tm", "gm"]
"#,
        base.display()
    );
    let p = dir.join("small.toml");
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

/// `dir/name`, as an argument.
fn out(dir: &Path, name: &str) -> String {
    dir.join(name).display().to_string()
}

fn mc(args: &[&str]) -> std::process::Output {
    let o = run(uwbnav().arg("montecarlo").args(args));
    assert!(
        o.status.success(),
        "uwbnav montecarlo {args:?} failed: {}{}",
        stdout(&o),
        stderr(&o)
    );
    o
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The result files of the campaign outputs `a` and `b` are the same, byte for byte.
fn same_results(a: &Path, b: &Path, what: &str) {
    for f in ["conditions.csv", "runs.csv", "summary.json", "table.csv"] {
        assert_eq!(read(&a.join(f)), read(&b.join(f)), "{f}: {what}");
    }
}

#[test]
fn results_do_not_depend_on_threads_nor_on_sharding() {
    let d = scratch("mc-determinism");
    let c = small_campaign(&d);
    mc(&[&c, "--threads", "1", "--out", &out(&d, "one"), "--no-plots"]);
    mc(&[&c, "--threads", "2", "--out", &out(&d, "two"), "--no-plots"]);
    same_results(&d.join("one"), &d.join("two"), "1 and 2 threads differ");
    // 6 conditions over 4 shards (one shard gets one condition), given out of order to merge
    for k in 0..4 {
        mc(&[
            &c,
            "--threads",
            "2",
            "--shard",
            &format!("{k}/4"),
            "--out",
            &out(&d, &format!("s{k}")),
        ]);
        assert!(
            !d.join(format!("s{k}/summary.json")).exists(),
            "a shard has no summary"
        );
    }
    mc(&[
        "merge",
        &out(&d, "s2"),
        &out(&d, "s0"),
        &out(&d, "s3"),
        &out(&d, "s1"),
        "--out",
        &out(&d, "merged"),
        "--no-plots",
    ]);
    same_results(
        &d.join("one"),
        &d.join("merged"),
        "the merged shards differ from the unsharded run",
    );
    let runs = String::from_utf8(read(&d.join("one/runs.csv"))).unwrap();
    assert_eq!(runs.lines().count(), 1 + 6 * 12);
    // another seed gives other results
    mc(&[&c, "--seed", "5", "--out", &out(&d, "other"), "--no-plots"]);
    assert_ne!(
        read(&d.join("one/runs.csv")),
        read(&d.join("other/runs.csv"))
    );
}

#[test]
fn merge_refuses_incomplete_or_mixed_shards() {
    let d = scratch("mc-merge-errors");
    let c = small_campaign(&d);
    mc(&[&c, "--runs", "2", "--shard", "0/2", "--out", &out(&d, "a")]);
    mc(&[
        &c,
        "--runs",
        "2",
        "--shard",
        "1/2",
        "--seed",
        "8",
        "--out",
        &out(&d, "b"),
    ]);
    let o = run(uwbnav().args(["montecarlo", "merge", &out(&d, "a"), "--out", &out(&d, "m")]));
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("0..2"), "{}", stderr(&o));
    let o = run(uwbnav().args([
        "montecarlo",
        "merge",
        &out(&d, "a"),
        &out(&d, "b"),
        "--out",
        &out(&d, "m"),
    ]));
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("another campaign run"),
        "{}",
        stderr(&o)
    );
    let o = run(uwbnav().args(["montecarlo", &c, "--runs", "0", "--out", &out(&d, "x")]));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--runs"), "{}", stderr(&o));
    let o = run(uwbnav().args(["montecarlo", &c, "--shard", "2/2", "--out", &out(&d, "x")]));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("K < N"), "{}", stderr(&o));
}

#[test]
fn bad_campaign_files_get_clear_errors() {
    let d = scratch("mc-bad");
    let c = small_campaign(&d);
    let good = std::fs::read_to_string(&c).unwrap();
    for (bad, want) in [
        (good.replace("runs = 12", "runs = 12\nrunz = 1"), "runz"),
        (
            good.replace("range_std = 0.05", "range_std = -1.0"),
            "noise.range_std",
        ),
        (
            good.replace("name = \"potential\"", "name = \"pot\""),
            "potential",
        ),
        (good.replace("\"gm\"]", "\"gdop\"]"), "planner.potential"),
    ] {
        let p = d.join("bad.toml");
        std::fs::write(&p, &bad).unwrap();
        let o = run(uwbnav().args([
            "montecarlo",
            p.to_str().unwrap(),
            "--out",
            d.join("o").to_str().unwrap(),
        ]));
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        let e = stderr(&o);
        assert!(e.contains("bad.toml"), "names the file: {e}");
        assert!(e.contains(want), "names `{want}`: {e}");
        assert!(!e.contains("panicked"), "{e}");
    }
}

fn campaigns() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(project_root().join("launch/campaigns"))
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    v.sort();
    v
}

fn non_empty(p: &Path) {
    let n = std::fs::metadata(p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .len();
    assert!(n > 1000, "{} is only {n} bytes", p.display());
}

#[test]
fn every_shipped_campaign_runs_and_writes_its_summary_and_plots() {
    let list = campaigns();
    for want in [
        "tm-vs-gm",
        "alpha-exp",
        "alpha-info",
        "optimality",
        "experiment-sim",
    ] {
        assert!(
            list.iter().any(|p| p.file_stem().unwrap() == want),
            "launch/campaigns/{want}.toml is missing"
        );
    }
    let d = scratch("mc-all");
    for c in &list {
        let name = c.file_stem().unwrap().to_str().unwrap();
        let out = d.join(name);
        mc(&[
            c.to_str().unwrap(),
            "--runs",
            "2",
            "--out",
            out.to_str().unwrap(),
        ]);
        let s = read_json(&out.join("summary.json"));
        let claims = s["claims"].as_array().expect("claims");
        assert!(!claims.is_empty(), "{name}: no claim checked");
        for cl in claims {
            assert!(cl["holds"].is_boolean(), "{name}: {cl}");
            assert!(!cl["paper"].as_str().unwrap().is_empty());
            assert!(!cl["ours"].as_str().unwrap().is_empty());
        }
        assert!(!s["paper_claim"].as_str().unwrap().is_empty(), "{name}");
        let plots: Vec<PathBuf> = std::fs::read_dir(out.join("plots"))
            .unwrap()
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect();
        assert!(
            plots
                .iter()
                .any(|p| p.extension().is_some_and(|x| x == "png"))
                && plots
                    .iter()
                    .any(|p| p.extension().is_some_and(|x| x == "svg")),
            "{name}: PNG and SVG plots expected, found {plots:?}"
        );
        for p in &plots {
            non_empty(p);
            if p.extension().is_some_and(|x| x == "png") {
                assert_eq!(&read(p)[..8], b"\x89PNG\r\n\x1a\n", "{}", p.display());
            }
        }
        let conds = String::from_utf8(read(&out.join("conditions.csv"))).unwrap();
        let n = s["conditions"].as_u64().unwrap() as usize;
        assert_eq!(conds.lines().count(), n + 1, "{name}");
    }
}

/// The lane loop gives the scalar loop's results bit for bit, so every shipped
/// campaign writes the same bytes whatever the lane width, and meta.json says which ran.
#[test]
fn every_shipped_campaign_writes_the_same_bytes_at_every_lane_width() {
    let d = scratch("mc-lanes");
    for c in &campaigns() {
        let name = c.file_stem().unwrap().to_str().unwrap();
        let dirs: Vec<PathBuf> = ["1", "2", "4", "8", "auto"]
            .iter()
            .map(|w| {
                let out = d.join(format!("{name}-{w}"));
                let o = mc(&[
                    c.to_str().unwrap(),
                    "--runs",
                    "3",
                    "--lanes",
                    w,
                    "--no-plots",
                    "--out",
                    out.to_str().unwrap(),
                ]);
                // the throughput line names what ran, as the user reads it
                let e = stderr(&o);
                let want = match *w {
                    "1" => "lanes scalar (",
                    "2" => "lanes f64x2 (",
                    "4" => "lanes f64x4",
                    "8" => "lanes f64x8",
                    _ => " lanes f64x",
                };
                assert!(e.contains(want) && e.contains(" trajectories/s)"), "{e}");
                out
            })
            .collect();
        for (w, dir) in ["scalar", "f64x2", "f64x4", "f64x8"].iter().zip(&dirs) {
            let meta = read_json(&dir.join("meta.json"));
            let lanes = meta["lanes"]
                .as_str()
                .expect("meta.json names the lane width");
            assert!(lanes.starts_with(w), "{name}: {lanes} for {w}");
        }
        for dir in &dirs[1..] {
            for f in ["conditions.csv", "runs.csv", "summary.json", "table.csv"] {
                let (a, b) = (dirs[0].join(f), dir.join(f));
                if a.exists() || b.exists() {
                    assert!(
                        read(&a) == read(&b),
                        "{name}: {f} differs between the scalar loop and {}",
                        dir.display()
                    );
                }
            }
        }
    }
    let o = run(uwbnav().args(["montecarlo", "x.toml", "--lanes", "3", "--out", "y"]));
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("expected auto, 1 (the scalar loop), 2, 4 or 8"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn plot_field_and_trajectory_write_png_and_svg() {
    let d = scratch("plots");
    for pot in ["tm", "gm"] {
        let stem = d.join(format!("field-{pot}"));
        let o = run(uwbnav().args([
            "plot",
            "field",
            "launch/paper-fig4.toml",
            "--potential",
            pot,
            "--out",
            stem.to_str().unwrap(),
        ]));
        assert!(o.status.success(), "{}", stderr(&o));
        non_empty(&stem.with_extension("png"));
        non_empty(&stem.with_extension("svg"));
    }
    let csv = d.join("run.csv");
    let o = run(uwbnav().args(["simulate", "--trajectory", csv.to_str().unwrap()]));
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(uwbnav().args(["plot", "trajectory", csv.to_str().unwrap()]));
    assert!(o.status.success(), "{}", stderr(&o));
    non_empty(&d.join("run.png"));
    non_empty(&d.join("run.svg"));
    // not a trajectory: a clear error, no panic
    let o = run(uwbnav().args(["plot", "trajectory", "launch/paper-fig4.toml"]));
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("x_m"), "{}", stderr(&o));
}

/// Fig. 5's claim at low noise (TM the lower position RMSE, GM the lower heading RMSE) is not
/// what our reproduction gives, and launch/README.md says why: with the paper's α = 30 the
/// goal term dominates the gradient, TM and GM steer along practically the same line, and
/// their RMSEs agree within 2 % in every noise condition (1.3 % at most, 200 runs), so neither is consistently lower.
/// The test asserts that outcome, so a change that makes the claim hold (or the two potentials
/// part) fails here until the README says what then holds.
#[test]
fn tm_vs_gm_agree_within_two_percent_and_the_readme_says_the_claim_does_not_hold() {
    let d = scratch("mc-tmgm");
    let out = d.join("o");
    mc(&[
        "launch/campaigns/tm-vs-gm.toml",
        "--runs",
        "200",
        "--no-plots",
        "--out",
        out.to_str().unwrap(),
    ]);
    let s = read_json(&out.join("summary.json"));
    let claims = s["claims"].as_array().unwrap();
    let holds: Vec<bool> = claims
        .iter()
        .map(|c| c["holds"].as_bool().unwrap())
        .collect();
    assert_eq!(
        holds[..2],
        [false, false],
        "the TM-vs-GM claim now holds: update launch/README.md's \"Fig. 5\" finding: {claims:?}"
    );
    let table = std::fs::read_to_string(out.join("table.csv")).unwrap();
    let mut rows = 0;
    for line in table.lines().skip(1) {
        let v: Vec<f64> = line
            .split(',')
            .skip(1)
            .map(|x| x.parse().unwrap())
            .collect();
        let (tm_xy, gm_xy, tm_th, gm_th) = (v[0], v[1], v[2], v[3]);
        for (what, tm, gm) in [("position", tm_xy, gm_xy), ("heading", tm_th, gm_th)] {
            assert!(
                (tm - gm).abs() <= 0.02 * tm.max(gm),
                "{what} RMSE of TM {tm} and GM {gm} differ by more than 2 %: {line}"
            );
        }
        rows += 1;
    }
    assert_eq!(rows, 15, "one row per noise condition: {table}");
    let readme = std::fs::read_to_string(project_root().join("launch/README.md")).unwrap();
    assert!(
        readme.contains("Fig. 5: our reproduction disagrees"),
        "launch/README.md no longer says that the TM-vs-GM claim does not hold"
    );
}

/// Fig. 4's final headings from fixed-length runs: both runs go the full
/// `max_steps` past the goal, their paths agree up to it, and the report says how far apart
/// the headings end.
#[test]
fn fig4_headings_runs_both_potentials_past_the_goal() {
    let o = run(uwbnav().args(["fig4-headings", "--json"]));
    assert!(o.status.success(), "{}", stderr(&o));
    let h: serde_json::Value = serde_json::from_str(&stdout(&o)).expect("JSON");
    let runs = h["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2);
    for (r, pot) in runs.iter().zip(["tm", "gm"]) {
        assert_eq!(r["potential"], pot);
        // paper-fig4.toml's max_steps: no goal stop
        assert_eq!(r["steps"], 600, "{r}");
        assert!(r["goal_step"].as_u64().is_some_and(|k| k < 300), "{r}");
        let theta = r["final_pose"][2].as_f64().unwrap();
        assert!(theta.abs() <= std::f64::consts::PI, "{r}");
    }
    let near = h["path_distance_to_goal_m"].as_f64().unwrap();
    let all = h["path_distance_m"].as_f64().unwrap();
    assert!(near < 0.05, "the paths differ by {near} m before the goal");
    assert!(all >= near);
    let d = h["final_heading_difference_rad"].as_f64().unwrap();
    let want =
        runs[1]["final_pose"][2].as_f64().unwrap() - runs[0]["final_pose"][2].as_f64().unwrap();
    let wrapped =
        (want + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
    assert!(
        (d - wrapped).abs() < 1e-9 || (d.abs() - std::f64::consts::PI).abs() < 1e-9,
        "{d} vs {wrapped}"
    );
    // --steps overrides the length; a bad value is a usage error
    let o = run(uwbnav().args(["fig4-headings", "--json", "--steps", "150"]));
    assert!(o.status.success(), "{}", stderr(&o));
    let h: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(h["runs"][0]["steps"], 150);
    let o = run(uwbnav().args(["fig4-headings", "--steps", "0"]));
    assert_eq!(o.status.code(), Some(2));
}
