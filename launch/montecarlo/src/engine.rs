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
use std::sync::Arc;

use crossbeam::channel;
use obf_estimator::ResidualTest;
use robot_sim::rng::{RunRng, run_rng};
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
    Runs { block: Arc<Block>, lo: u32, hi: u32 },
    Reference { cond: usize },
}

/// Up to [`COND_BLOCK`] conditions prepared to run: the conditions `first..` of the shard.
struct Block {
    first: usize,
    conds: Vec<Prepared>,
}

/// A condition's closed loop, its lane form when it has one, and its cost model when the
/// campaign asks for the optimal reference.
struct Prepared {
    cl: ClosedLoop,
    lanes: Option<LaneLoop>,
    cost: Option<CostModel>,
}

enum Done {
    /// The runs `lo..lo + n` of the conditions `conds`, condition after condition (`n` runs
    /// each): one message per job, so that the channel's wake-ups are not a cost.
    Runs {
        conds: (usize, usize),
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

/// Prepares the conditions to run, with their χ² tests made once per `[fence] window` and
/// `significance` (a campaign's conditions rarely vary them, and the quantiles of a test take
/// longer than a run).
struct Preparer {
    tests: Vec<((u32, u64), ResidualTest)>,
    /// Whether the lane loop may run (not with [`Width::Scalar`], nor with the reference:
    /// the scalar loop also integrates the path's cost).
    lanes: bool,
    reference: bool,
}

impl Preparer {
    fn prepare(&mut self, c: &Condition) -> Prepared {
        let key = (c.launch.fence.window, c.launch.fence.significance.to_bits());
        let test = match self.tests.iter().find(|(k, _)| *k == key) {
            Some((_, t)) => t.clone(),
            None => {
                let t = ResidualTest::from_config(&c.launch);
                self.tests.push((key, t.clone()));
                t
            }
        };
        let cl = ClosedLoop::with_plausibility(&c.launch, test);
        Prepared {
            lanes: self.lanes.then(|| LaneLoop::new(&cl)).flatten(),
            cost: self.reference.then(|| CostModel::from_launch(&c.launch)),
            cl,
        }
    }
}

/// Run the conditions of `opts.shard`; `progress(done, total)` is called (on the calling
/// thread) as runs complete. Results are in condition order.
///
/// The calling thread prepares the conditions block by block and hands each block's jobs to
/// the workers as soon as it is ready, so that the preparation overlaps the runs; it then
/// collects the results.
pub fn run_campaign(
    campaign: &Campaign,
    opts: &RunOptions,
    mut progress: impl FnMut(u64, u64),
) -> Vec<ConditionResult> {
    let (lo, hi) = opts.shard.range(campaign.conditions.len());
    let conds = &campaign.conditions[lo..hi];
    let reference = campaign.spec.reference;
    let runs = opts.runs.max(1);
    let total = conds.len() as u64 * runs as u64;
    let (job_tx, job_rx) = channel::unbounded::<Job>();
    let (done_tx, done_rx) = channel::unbounded::<Done>();
    let mut preparer = Preparer {
        tests: Vec::new(),
        lanes: opts.width != Width::Scalar && reference.is_none(),
        reference: reference.is_some(),
    };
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
    let width = opts.width;
    crossbeam::scope(|s| {
        for _ in 0..opts.threads.get() {
            let job_rx = job_rx.clone();
            let done_tx = done_tx.clone();
            s.spawn(move |_| {
                // the tapes of the runs lo..hi of the current item, reused from item to item
                let mut tape = Vec::new();
                let mut rests = Vec::new();
                for job in job_rx.iter() {
                    let done = match job {
                        Job::Runs { block, lo, hi } => {
                            let results =
                                run_block(&block, lo, hi, seed, width, &mut tape, &mut rests);
                            Done::Runs {
                                conds: (block.first, block.first + block.conds.len()),
                                lo,
                                results,
                            }
                        }
                        Job::Reference { cond } => {
                            let cfg = reference.unwrap_or(ReferenceConfig {
                                area: [0.0, 0.0, 1.0, 1.0],
                                resolution: 1.0,
                                apf_paths: 0,
                            });
                            let result = reference_for(&conds[cond], &cfg, seed, runs);
                            Done::Reference { cond, result }
                        }
                    };
                    if done_tx.send(done).is_err() {
                        return;
                    }
                }
            });
        }
        drop(done_tx);
        let mut c0 = 0;
        while c0 < conds.len() {
            let c1 = (c0 + COND_BLOCK).min(conds.len());
            if reference.is_some() {
                for i in c0..c1 {
                    let _ = job_tx.send(Job::Reference { cond: i });
                }
            }
            let block = Arc::new(Block {
                first: c0,
                conds: conds[c0..c1].iter().map(|c| preparer.prepare(c)).collect(),
            });
            let mut r = 0;
            while r < runs {
                let e = (r + CHUNK).min(runs);
                let _ = job_tx.send(Job::Runs {
                    block: Arc::clone(&block),
                    lo: r,
                    hi: e,
                });
                r = e;
            }
            c0 = c1;
        }
        drop(job_tx);
        let mut done_runs = 0u64;
        let mut finish = |cond: usize, pending: &mut [Option<Pending>]| {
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
        };
        for d in done_rx.iter() {
            match d {
                Done::Runs {
                    conds: (c0, c1),
                    lo,
                    results,
                } => {
                    let n = results.len() / (c1 - c0);
                    for (cond, results) in (c0..c1).zip(results.chunks(n)) {
                        if let Some(p) = pending[cond].as_mut() {
                            // allocated when the condition's first results arrive: only the
                            // conditions in flight hold memory
                            if p.runs.is_empty() {
                                p.runs = vec![RunResult::default(); runs as usize];
                            }
                            p.runs[lo as usize..lo as usize + n].copy_from_slice(results);
                            p.filled += n as u32;
                        }
                        finish(cond, &mut pending);
                    }
                    done_runs += results.len() as u64;
                    progress(done_runs, total);
                }
                Done::Reference { cond, result } => {
                    if let Some(p) = pending[cond].as_mut() {
                        p.reference = Some(result);
                    }
                    finish(cond, &mut pending);
                }
            }
        }
    })
    .unwrap_or_else(|_| panic!("a campaign worker thread panicked"));
    out.into_iter().flatten().collect()
}

/// The runs `lo..hi` of every condition of `block`, condition after condition. The runs of
/// a block share their random streams (common random numbers): each stream's normals are
/// drawn once onto `tape` (and the rest of the stream kept in `rests`) and replayed for
/// every condition that draws only normals.
fn run_block(
    block: &Block,
    lo: u32,
    hi: u32,
    seed: u64,
    width: Width,
    tape: &mut Vec<f64>,
    rests: &mut Vec<RunRng>,
) -> Vec<RunResult> {
    let taped = block.conds.iter().filter(|p| p.cl.draws_only_normals());
    let len = taped.map(|p| p.cl.max_normals()).max().unwrap_or(0);
    rests.clear();
    tape.resize(len * (hi - lo) as usize, 0.0);
    if len > 0 {
        for (r, normals) in (lo..hi).zip(tape.chunks_mut(len)) {
            rests.push(NoiseTape::record(run_rng(seed, r as u64), normals));
        }
    }
    let tapes: Vec<&[f64]> = if len > 0 {
        tape.chunks(len).collect()
    } else {
        Vec::new()
    };
    let mut results = Vec::with_capacity(block.conds.len() * (hi - lo) as usize);
    for p in &block.conds {
        let cost = p.cost.as_ref();
        if let Some(ll) = p.lanes.as_ref().filter(|_| len > 0) {
            lanes::simulate(ll, width, &tapes, &mut results);
        } else if len > 0 && p.cl.draws_only_normals() {
            results.extend(tapes.iter().zip(rests.iter()).map(|(normals, rest)| {
                let mut noise = NoiseTape::new(normals, rest.clone());
                simulate_with(&p.cl, &mut noise, cost, None)
            }));
        } else {
            results.extend(
                (lo..hi).map(|r| simulate_with(&p.cl, &mut run_rng(seed, r as u64), cost, None)),
            );
        }
    }
    results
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
