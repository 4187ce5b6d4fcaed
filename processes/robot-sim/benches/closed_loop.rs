//! One whole simulated run of the paper's Fig. 4 scenario (TM and GM, ObF and EKF).
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use uwbnav_types::{EstimatorKind, LaunchFile, Potential};

fn bench(c: &mut Criterion) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../launch/paper-fig4.toml");
    let base = LaunchFile::from_path(std::path::Path::new(path)).expect("launch/paper-fig4.toml");
    for (pot, est) in [
        (Potential::Tm, EstimatorKind::Obf),
        (Potential::Gm, EstimatorKind::Obf),
        (Potential::Tm, EstimatorKind::Ekf),
    ] {
        let mut lf = base.clone();
        lf.planner.potential = pot;
        lf.estimator.kind = est;
        let mut stream = 0u64;
        c.bench_function(&format!("run_fig4_{}_{}", pot.name(), est.name()), |b| {
            b.iter(|| {
                stream += 1;
                black_box(robot_sim::run(&lf, 7, stream, |_| {}))
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
