//! Throughput of the lane loop against the scalar loop on the conditions of a campaign shard,
//! the best of several trials (a host that pauses the machine only ever makes a trial slower).
//!
//! `cargo bench -p uwbnav-montecarlo --bench lanes -- [CAMPAIGN] [RUNS] [TRIALS]` (the
//! defaults: launch/campaigns/alpha-exp.toml, 40 runs, 7 trials; cargo runs a bench in its
//! crate's directory, so give CAMPAIGN as an absolute path). It compares the lane loop with
//! the scalar loop of the same build; tests/README.md says how it compares with NumPy.

use std::time::Instant;

use montecarlo::Campaign;
use montecarlo::engine::simulate_with;
use montecarlo::lanes::{self, LaneLoop, Width};
use robot_sim::rng::run_rng;
use robot_sim::{ClosedLoop, NoiseTape};

fn main() {
    // `cargo bench` adds `--bench`; it runs the bench from this crate's directory
    let mut args = std::env::args().skip(1).filter(|a| !a.starts_with("--"));
    let path = args
        .next()
        .unwrap_or(concat!(env!("CARGO_MANIFEST_DIR"), "/../campaigns/alpha-exp.toml").into());
    let runs: usize = args.next().map_or(40, |a| a.parse().expect("RUNS"));
    let trials: usize = args.next().map_or(7, |a| a.parse().expect("TRIALS"));
    let campaign = Campaign::from_path(std::path::Path::new(&path)).expect("campaign");
    // every 50th condition: a spread over the grid
    let loops: Vec<ClosedLoop> = campaign
        .conditions
        .iter()
        .step_by(50)
        .map(|c| ClosedLoop::new(&c.launch))
        .collect();
    let len = loops.iter().map(ClosedLoop::max_normals).max().unwrap_or(0);
    let mut tape = vec![0.0; len * runs];
    let mut rests = Vec::new();
    for (r, t) in tape.chunks_mut(len).enumerate() {
        rests.push(NoiseTape::record(run_rng(1, r as u64), t));
    }
    let tapes: Vec<&[f64]> = tape.chunks(len).collect();
    let lane_loops: Vec<LaneLoop> = loops.iter().filter_map(LaneLoop::new).collect();
    assert_eq!(lane_loops.len(), loops.len(), "every condition in lanes");
    let trajectories = (loops.len() * runs) as f64;
    let best = |f: &mut dyn FnMut()| {
        (0..trials)
            .map(|_| {
                let t0 = Instant::now();
                f();
                t0.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min)
    };
    let scalar = best(&mut || {
        for cl in &loops {
            for (t, rest) in tapes.iter().zip(&rests) {
                let r = simulate_with(cl, &mut NoiseTape::new(t, rest.clone()), None, None);
                std::hint::black_box(r);
            }
        }
    });
    println!(
        "scalar        {:>9.0} trajectories/s",
        trajectories / scalar
    );
    for width in [Width::X2, Width::X4, Width::X8] {
        let mut out = Vec::with_capacity(runs);
        let t = best(&mut || {
            for ll in &lane_loops {
                out.clear();
                lanes::simulate(ll, width, &tapes, &mut out);
                std::hint::black_box(&out);
            }
        });
        println!(
            "{:<13} {:>9.0} trajectories/s, {:.2}x the scalar loop",
            width.describe(),
            trajectories / t,
            scalar / t
        );
    }
}
