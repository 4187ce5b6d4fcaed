//! Latency of the crate's `atan2` and `sin_cos` against the C library's, each call's
//! argument depending on the previous result (as on the closed loop's critical path), and
//! their throughput on independent arguments. One iteration is 256 calls.
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

const N: usize = 256;

fn bench(c: &mut Criterion) {
    let args: Vec<(f64, f64)> = (0..N)
        .map(|i| {
            let a = i as f64 * 0.731;
            (a.sin() + 0.1, a.cos() - 0.2)
        })
        .collect();
    let args = black_box(args);
    let mut g = c.benchmark_group("atan2");
    g.bench_function("libm_chained", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for &(y, x) in &args {
                acc = (y + 1e-3 * acc).atan2(x);
            }
            acc
        })
    });
    g.bench_function("unicycle_chained", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for &(y, x) in &args {
                acc = unicycle::atan2(y + 1e-3 * acc, x);
            }
            acc
        })
    });
    g.bench_function("libm_independent", |b| {
        b.iter(|| args.iter().map(|&(y, x)| y.atan2(x)).sum::<f64>())
    });
    g.bench_function("unicycle_independent", |b| {
        b.iter(|| {
            args.iter()
                .map(|&(y, x)| unicycle::atan2(y, x))
                .sum::<f64>()
        })
    });
    g.finish();
    let mut g = c.benchmark_group("sin_cos");
    g.bench_function("libm_chained", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for &(a, _) in &args {
                let (s, c) = (4.0 * a + 1e-3 * acc).sin_cos();
                acc = s + c;
            }
            acc
        })
    });
    g.bench_function("unicycle_chained", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for &(a, _) in &args {
                let (s, c) = unicycle::sin_cos(4.0 * a + 1e-3 * acc);
                acc = s + c;
            }
            acc
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
