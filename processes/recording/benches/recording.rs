//! What bounds the recorder's writer thread and the readers: encoding a sample to CDR and
//! writing it (exact channel + ROS mirror, zstd chunks) into a file, and decoding it back.
//! The recorder process's own throughput with zero loss is measured end to end by
//! `uwbnav replay --rate R --record` (tests/README.md, "Performance").
#![allow(missing_docs)]

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use uwbnav_recording::channels::{AnySample, add_channels, decode, samples, write_sample};
use uwbnav_recording::{RecordingWriter, read_file};
use uwbnav_types::samples::{GroundTruth, Header, PoseEstimate};

/// The header of sample `i` of a publisher of period `period_ns`.
fn header(i: u64, period_ns: i64, cause_seq: u64) -> Header {
    Header {
        seq: i,
        stamp_ns: i as i64 * period_ns,
        origin_mono_ns: 1_000 + i,
        publish_mono_ns: 2_000 + i * 1000,
        cause_seq,
    }
}

fn truth(i: u64) -> AnySample {
    AnySample::Truth(GroundTruth {
        header: header(i, 5_000_000, i / 20),
        x: 2.0 + i as f64 * 1e-3,
        y: 8.0 - i as f64 * 2e-3,
        theta: 0.1 * (i as f64).sin(),
        v: 0.8,
        omega: 0.01,
        dt: 0.005,
    })
}

fn estimate(i: u64) -> AnySample {
    AnySample::Estimate(PoseEstimate {
        header: header(i, 100_000_000, 3 * i),
        x: 2.0 + i as f64 * 1e-2,
        y: 8.0,
        theta: 0.3,
        cov: [1e-3, 1e-5, 0.0, 1e-5, 2e-3, 0.0, 0.0, 0.0, 1e-2],
        oldest_origin_mono_ns: 900 + i,
        flags: 0,
        ranges_used: 3,
        ranges_rejected: 0,
        epoch: i as u32,
        trigger: 0,
        reserved: 0,
        last_range_seq: 3 * i,
        last_odometry_seq: i,
    })
}

fn bench(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("uwbnav-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch dir");
    let path = dir.join("bench.mcap");
    const N: u64 = 10_000;
    let mut g = c.benchmark_group("recording");
    g.throughput(Throughput::Elements(N));
    for (name, make) in [
        (
            "write 10k truth (exact + mirror)",
            truth as fn(u64) -> AnySample,
        ),
        ("write 10k estimates (exact + mirror)", estimate),
    ] {
        let batch: Vec<AnySample> = (0..N).map(make).collect();
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut w = RecordingWriter::create(&path, "bench").expect("create");
                add_channels(&mut w).expect("channels");
                for s in &batch {
                    write_sample(&mut w, black_box(s)).expect("write");
                }
                w.finish().expect("finish")
            })
        });
    }
    // decode: the file of the last case
    let rec = read_file(&path).expect("read");
    g.bench_function("decode 10k estimates", |b| {
        b.iter(|| {
            let mut n = 0;
            for m in &rec.messages {
                if decode(&rec.channels[m.channel], black_box(&m.data))
                    .expect("decode")
                    .is_some()
                {
                    n += 1;
                }
            }
            n
        })
    });
    g.bench_function("read + decode the file (samples())", |b| {
        b.iter(|| {
            samples(&read_file(&path).expect("read"))
                .expect("samples")
                .len()
        })
    });
    g.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, bench);
criterion_main!(benches);
