//! One estimator update with 4 and 16 anchors (the target: ObF under 1 µs for m = 4).
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use obf_estimator::{Ekf, Estimator, EstimatorParams, Obf, Odometry, Range, RangeSet};
use std::hint::black_box;
use unicycle::Twist;

fn sweep(m: usize, t: f64) -> RangeSet {
    let mut s = RangeSet::new();
    let (x, y) = (4.0 + 0.1 * t.sin(), 5.0 + 0.1 * t.cos());
    for i in 0..m {
        let a = i as f64 * std::f64::consts::TAU / m as f64;
        let (ax, ay) = (5.0 + 6.0 * a.cos(), 5.0 + 6.0 * a.sin());
        let d = (x - ax).hypot(y - ay) + 0.01 * ((i as f64 + t) * 7.3).sin();
        s.push(Range::new(Vector3::new(ax, ay, 0.0), d, 0.01));
    }
    s
}

fn params() -> EstimatorParams {
    EstimatorParams::new(0.01, 0.01)
}

fn bench(c: &mut Criterion) {
    for m in [4usize, 16] {
        let sweeps: Vec<RangeSet> = (0..64).map(|k| sweep(m, k as f64)).collect();
        let odo = Odometry::new(Twist::new(0.5, 0.1), 0.1);
        let mut obf = Obf::new(params());
        let mut k = 0;
        c.bench_function(&format!("obf_update_m{m}"), |b| {
            b.iter(|| {
                k = (k + 1) & 63;
                black_box(obf.update(black_box(&sweeps[k]), odo))
            })
        });
        let mut ekf = Ekf::new(params());
        c.bench_function(&format!("ekf_update_m{m}"), |b| {
            b.iter(|| {
                k = (k + 1) & 63;
                black_box(ekf.update(black_box(&sweeps[k]), odo))
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
