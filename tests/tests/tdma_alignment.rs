//! TDMA time alignment in simulation, as launch/README.md reports it: `uwbnav montecarlo
//! launch/campaigns/tdma-alignment.toml` (the Section V arena, 200 runs per condition, 0.4
//! and 0.8 m/s, alignment on and off), and launch/README.md's table computed from its `runs.csv`:
//! per condition the mean of the runs' position RMSE with its 95 % confidence interval
//! (1.96 s/√n), and the paired difference stacked − aligned (run r of both conditions shares
//! its random numbers) with its interval. The test fails when launch/README.md's rows are not what
//! the campaign gives, or when alignment does not help significantly at 0.8 m/s.

#![allow(clippy::unwrap_used)] // a test: a missing key is a failure with its message

use std::collections::BTreeMap;

use uwbnav_system_tests::{project_root, run, scratch, stderr, uwbnav};

fn mean_ci(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let s = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    (m, 1.96 * s / n.sqrt())
}

#[test]
fn alignment_lowers_the_rmse_at_speed_as_the_readme_table_says() {
    let dir = scratch("tdma");
    let o = run(uwbnav()
        .args([
            "montecarlo",
            "launch/campaigns/tdma-alignment.toml",
            "--no-plots",
            "--out",
        ])
        .arg(&dir));
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(dir.join("runs.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "rmse_xy_m").unwrap();
    let mut by: BTreeMap<usize, Vec<f64>> = BTreeMap::new();
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        by.entry(f[0].parse().unwrap())
            .or_default()
            .push(f[col].parse().unwrap());
    }
    // conditions: speed slowest, then align true/false
    let readme = std::fs::read_to_string(project_root().join("launch/README.md")).unwrap();
    for (speed, aligned, stacked) in [("0.4", 0, 1), ("0.8", 2, 3)] {
        let (a, b) = (&by[&aligned], &by[&stacked]);
        assert_eq!((a.len(), b.len()), (200, 200));
        let (ma, ca) = mean_ci(a);
        let (mb, cb) = mean_ci(b);
        let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| y - x).collect();
        let (md, cd) = mean_ci(&d);
        let row = format!(
            "| {speed} m/s | {ma:.4} ± {ca:.4} m | {mb:.4} ± {cb:.4} m | {md:+.4} ± {cd:.4} m |"
        );
        assert!(
            readme.contains(&row),
            "launch/README.md's TDMA alignment table lacks the row the campaign gives:\n{row}"
        );
        if speed == "0.8" {
            assert!(
                md - cd > 0.0,
                "alignment does not help significantly: {row}"
            );
        }
    }
}
