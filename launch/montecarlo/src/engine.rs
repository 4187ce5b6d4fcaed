//! Running a campaign: every run of every condition of a shard, over worker threads, with
//! results that do not depend on the thread count nor on sharding.
//!
//! Determinism: run `r` of every condition draws from the stream `run_rng(seed, r)`
//! ([`robot_sim::rng::run_rng`]), so conditions share their random numbers (common random
//! numbers make the comparisons between conditions sharper), and a run's result depends only
//! on `(condition, seed, r)`. Workers take chunks of runs from a channel and send results back;
//! the collector puts them in place by index and reduces a condition, in run order, only when
//! all its runs are in. A shard is a contiguous block of conditions, so a sharded campaign's
//! rows are computed by the same code on the same inputs in the same order as the unsharded
//! one: merged, they are equal byte for byte.

use std::num::NonZeroUsize;

use crossbeam::channel;
use obf_estimator::ResidualTest;
use robot_sim::rng::run_rng;
use robot_sim::{ClosedLoop, NoiseTape};

use crate::campaign::{Campaign, Condition, ReferenceConfig};
use crate::graph::{self, CostModel, ReferenceResult};
use crate::lanes::{self, LaneLoop, Width};
pub use crate::run::{RunResult, simulate, simulate_with};
use crate::stats::{self, ConditionStats};

/// Shard `k` of `n` (0-based, as a Slurm array index or a Kubernetes completion index).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, `0 ≤ k < n`.
    pub k: usize,
    /// Number of shards.
    pub n: usize,
}

impl Shard {
    /// The whole campaign.
    pub const ALL: Shard = Shard { k: 0, n: 1 };

    /// Parse `K/N`.
    pub fn parse(s: &str) -> Result<Self, String> {
        let (k, n) = s
            .split_once('/')
            .ok_or_else(|| format!("`{s}`: expected K/N, e.g. 0/4 (K counts from 0)"))?;
        let k: usize = k
            .trim()
            .parse()
            .map_err(|_| format!("`{s}`: K must be a whole number"))?;
        let n: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("`{s}`: N must be a whole number"))?;
        if n == 0 || k >= n {
            return Err(format!("`{s}`: need 0 ≤ K < N"));
        }
        Ok(Self { k, n })
    }

    /// The conditions `[lo, hi)` of this shard among `count`.
    pub fn range(self, count: usize) -> (usize, usize) {
        (self.k * count / self.n, (self.k + 1) * count / self.n)
    }
}

/// What one condition produced.
#[derive(Debug, Clone)]
pub struct ConditionResult {
    /// Condition index.
    pub index: usize,
    /// Statistics over its runs.
    pub stats: ConditionStats,
    /// The runs, in order (empty when the campaign does not keep them).
    pub runs: Vec<RunResult>,
    /// The optimal reference, when the campaign asks for one.
    pub reference: Option<ReferenceResult>,
}

/// How a campaign is run.
#[derive(Debug, Clone, Copy)]
pub struct RunOptions {
    /// Runs per condition.
    pub runs: u32,
    /// Campaign seed.
    pub seed: u64,
    /// Worker threads.
    pub threads: NonZeroUsize,
    /// Which shard.
    pub shard: Shard,
    /// Keep every run's result.
    pub keep_runs: bool,
    /// Runs per batch of the lane loop ([`crate::lanes`]; [`Width::Scalar`]: the scalar loop
    /// only). The results are the same bits whatever the width.
    pub width: Width,
}

/// Runs per work item: small enough to balance the threads and to show progress, big enough
/// that the channel is not the cost.
const CHUNK: u32 = 64;

/// Conditions per work item: the runs `lo..hi` of up to this many conditions share their
/// random streams (common random numbers), so a worker draws each stream's normals once
/// onto a tape and replays it for every condition of the item.
const COND_BLOCK: usize = 64;

enum Job {
    Runs {
        conds: (usize, usize),
        lo: u32,
        hi: u32,
    },
    Reference {
        cond: usize,
    },
}

enum Done {
    Runs {
        cond: usize,
        lo: u32,
        results: Vec<RunResult>,
    },
    Reference {
        cond: usize,
        result: ReferenceResult,
    },
}

struct Pending {
    runs: Vec<RunResult>,
    filled: u32,
    reference: Option<ReferenceResult>,
}

/// The closed loops of `conds`, their χ² tests made once per `[fence] window` and
/// `significance` (a campaign's conditions rarely vary them, and the quantiles of a test take
/// longer than a run).
fn closed_loops(conds: &[Condition]) -> Vec<ClosedLoop> {
    let mut tests: Vec<((u32, u64), ResidualTest)> = Vec::new();
    conds
        .iter()
        .map(|c| {
            let key = (c.launch.fence.window, c.launch.fence.significance.to_bits());
            let test = match tests.iter().find(|(k, _)| *k == key) {
                Some((_, t)) => t.clone(),
                None => {
                    let t = ResidualTest::from_config(&c.launch);
                    tests.push((key, t.clone()));
                    t
                }
            };
            ClosedLoop::with_plausibility(&c.launch, test)
        })
        .collect()
}

/// Run the conditions of `opts.shard`; `progress(done, total)` is called (on the calling
/// thread) as runs complete. Results are in condition order.
pub fn run_campaign(
    campaign: &Campaign,
    opts: &RunOptions,
    mut progress: impl FnMut(u64, u64),
) -> Vec<ConditionResult> {
    let (lo, hi) = opts.shard.range(campaign.conditions.len());
    let conds = &campaign.conditions[lo..hi];
    let reference = campaign.spec.reference;
    let runs = opts.runs.max(1);
    let costs: Vec<Option<CostModel>> = conds
        .iter()
        .map(|c| reference.map(|_| CostModel::from_launch(&c.launch)))
        .collect();
    let total = conds.len() as u64 * runs as u64;
    let (job_tx, job_rx) = channel::unbounded::<Job>();
    let (done_tx, done_rx) = channel::unbounded::<Done>();
    let loops = closed_loops(conds);
    // the lane form of the conditions that have one (those with a reference run the scalar
    // loop: it also integrates the path's cost)
    let lane_loops: Vec<Option<LaneLoop>> = loops
        .iter()
        .map(|cl| {
            (opts.width != Width::Scalar && reference.is_none())
                .then(|| LaneLoop::new(cl))
                .flatten()
        })
        .collect();
    let width = opts.width;
    let mut c0 = 0;
    while c0 < conds.len() {
        let c1 = (c0 + COND_BLOCK).min(conds.len());
        if reference.is_some() {
            for i in c0..c1 {
                let _ = job_tx.send(Job::Reference { cond: i });
            }
        }
        let mut r = 0;
        while r < runs {
            let e = (r + CHUNK).min(runs);
            let _ = job_tx.send(Job::Runs {
                conds: (c0, c1),
                lo: r,
                hi: e,
            });
            r = e;
        }
        c0 = c1;
    }
    drop(job_tx);
    let mut pending: Vec<Option<Pending>> = (0..conds.len())
        .map(|_| {
            Some(Pending {
                runs: Vec::new(),
                filled: 0,
                reference: None,
            })
        })
        .collect();
    let mut out: Vec<Option<ConditionResult>> = (0..conds.len()).map(|_| None).collect();
    let seed = opts.seed;
    crossbeam::scope(|s| {
        for _ in 0..opts.threads.get() {
            let job_rx = job_rx.clone();
            let done_tx = done_tx.clone();
            let costs = &costs;
            let loops = &loops;
            let lane_loops = &lane_loops;
            s.spawn(move |_| {
                // the tapes of the runs lo..hi of the current item, reused from item to item
                let mut tape = Vec::new();
                let mut rests = Vec::new();
                for job in job_rx.iter() {
                    match job {
                        Job::Runs {
                            conds: (c0, c1),
                            lo,
                            hi,
                        } => {
                            let taped = loops[c0..c1].iter().filter(|l| l.draws_only_normals());
                            let len = taped.map(ClosedLoop::max_normals).max().unwrap_or(0);
                            rests.clear();
                            tape.resize(len * (hi - lo) as usize, 0.0);
                            if len > 0 {
                                for (r, normals) in (lo..hi).zip(tape.chunks_mut(len)) {
                                    rests.push(NoiseTape::record(run_rng(seed, r as u64), normals));
                                }
                            }
                            for cond in c0..c1 {
                                let cl = &loops[cond];
                                let cost = costs[cond].as_ref();
                                let lane_loop = lane_loops[cond].as_ref();
                                let results = if let Some(ll) = lane_loop.filter(|_| len > 0) {
                                    let tapes: Vec<&[f64]> = tape.chunks(len).collect();
                                    let mut results = Vec::with_capacity(tapes.len());
                                    lanes::simulate(ll, width, &tapes, &mut results);
                                    results
                                } else if len > 0 && cl.draws_only_normals() {
                                    (lo..hi)
                                        .zip(tape.chunks(len).zip(&rests))
                                        .map(|(_, (normals, rest))| {
                                            let mut noise = NoiseTape::new(normals, rest.clone());
                                            simulate_with(cl, &mut noise, cost, None)
                                        })
                                        .collect()
                                } else {
                                    (lo..hi)
                                        .map(|r| {
                                            simulate_with(
                                                cl,
                                                &mut run_rng(seed, r as u64),
                                                cost,
                                                None,
                                            )
                                        })
                                        .collect()
                                };
                                if done_tx.send(Done::Runs { cond, lo, results }).is_err() {
                                    return;
                                }
                            }
                        }
                        Job::Reference { cond } => {
                            let cfg = reference.unwrap_or(ReferenceConfig {
                                area: [0.0, 0.0, 1.0, 1.0],
                                resolution: 1.0,
                                apf_paths: 0,
                            });
                            let result = reference_for(&conds[cond], &cfg, seed, runs);
                            if done_tx.send(Done::Reference { cond, result }).is_err() {
                                return;
                            }
                        }
                    }
                }
            });
        }
        drop(done_tx);
        let mut done_runs = 0u64;
        for d in done_rx.iter() {
            let cond = match d {
                Done::Runs { cond, lo, results } => {
                    if let Some(p) = pending[cond].as_mut() {
                        // allocated when the condition's first results arrive: only the
                        // conditions in flight hold memory
                        if p.runs.is_empty() {
                            p.runs = vec![RunResult::default(); runs as usize];
                        }
                        let n = results.len() as u32;
                        p.runs[lo as usize..lo as usize + results.len()].copy_from_slice(&results);
                        p.filled += n;
                        done_runs += n as u64;
                        progress(done_runs, total);
                    }
                    cond
                }
                Done::Reference { cond, result } => {
                    if let Some(p) = pending[cond].as_mut() {
                        p.reference = Some(result);
                    }
                    cond
                }
            };
            let complete = pending[cond].as_ref().is_some_and(|p| {
                p.filled == runs && (reference.is_none() || p.reference.is_some())
            });
            if complete && let Some(p) = pending[cond].take() {
                let stats = stats::reduce(&p.runs);
                out[cond] = Some(ConditionResult {
                    index: lo + cond,
                    stats,
                    runs: if opts.keep_runs { p.runs } else { Vec::new() },
                    reference: p.reference,
                });
            }
        }
    })
    .unwrap_or_else(|_| panic!("a campaign worker thread panicked"));
    out.into_iter().flatten().collect()
}

/// The optimal reference of a condition: the lattice plus the true paths of its first
/// `apf_paths` runs (re-simulated: a run depends only on its index).
fn reference_for(cond: &Condition, cfg: &ReferenceConfig, seed: u64, runs: u32) -> ReferenceResult {
    let lf = &cond.launch;
    let model = CostModel::from_launch(lf);
    let mut paths = Vec::new();
    for r in 0..cfg.apf_paths.min(runs) {
        let mut p = Vec::new();
        simulate(lf, seed, r as u64, Some(&model), Some(&mut p));
        paths.push(p);
    }
    graph::reference(lf, &model, cfg, &paths)
}
