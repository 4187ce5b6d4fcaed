//! One planner step per potential (TM, GM, exact trace) with the γ search.
#![allow(missing_docs)]

use apf_planner::{Planner, PlannerParams};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Matrix3;
use obf_estimator::{Estimate, EstimateFlags};
use std::hint::black_box;
use unicycle::Pose;
use uwbnav_types::LaunchFile;

fn bench(c: &mut Criterion) {
    for pot in ["tm", "gm", "trace"] {
        let lf = LaunchFile::from_toml_str(
            &format!(
                r#"
            anchors = [ {{ id = 1, x = 0.0, y = 0.0 }}, {{ id = 2, x = 10.0, y = 0.0 }},
                        {{ id = 3, x = 10.0, y = 10.0 }}, {{ id = 4, x = 0.0, y = 10.0 }} ]
            start = {{ x = 1.0, y = 1.0 }}
            goal = {{ x = 10.0, y = 10.0 }}
            [planner]
            potential = "{pot}"
            max_steps = 100000000
            "#
            ),
            "bench.toml",
        )
        .expect("bench launch file");
        let mut planner = Planner::new(PlannerParams::from_config(&lf));
        let mut cov = Matrix3::from_diagonal_element(0.0025);
        cov[(2, 2)] = 0.01;
        let est = Estimate {
            pose: Pose::new(3.0, 4.0, 0.5),
            cov,
            flags: EstimateFlags::POSITION_FIX,
            ranges_used: 4,
            ranges_rejected: 0,
        };
        c.bench_function(&format!("planner_step_{pot}"), |b| {
            b.iter(|| black_box(planner.step(black_box(&est))))
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
