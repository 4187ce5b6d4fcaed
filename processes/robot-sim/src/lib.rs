//! The simulated world: plant, sensors, and the closed loop of one run.
//!
//! Why this crate: the paper's results are simulations, and the same simulation must drive
//! `uwbnav simulate`, the Monte Carlo campaigns and (as a process) the real-time pipeline.
//! It is pure and deterministic: every random number comes from a seeded ChaCha stream
//! ([`rng`]), so a run is reproducible from `(seed, run index)` whatever the thread count.
//!
//! - [`sensors`]: UWB ranges with Gaussian noise σρ, per-anchor bias and NLOS outliers;
//!   encoder v, ω with noise σv, σω.
//! - [`schedule`]: when the sensors sample: each range of a sweep (simultaneous or TDMA),
//!   the ranges `noise.range_outage` loses, the uwb-reader's round robin over them, and the
//!   encoder-reader's odometry periods; the closed loop and the pipeline's simulated readers
//!   step the same types.
//! - [`closed_loop`]: truth → measurements → estimate (ObF or EKF) → planner command → truth,
//!   once per Ts, with simultaneous or TDMA ranging; per-step records and a run summary.
#![forbid(unsafe_code)]

pub mod closed_loop;
pub mod rng;
pub mod schedule;
pub mod sensors;

pub use closed_loop::{ClosedLoop, RunSummary, StepRecord, run, run_summary};
pub use rng::{Noise, NoiseTape};
pub use schedule::{OdometrySchedule, RangeSchedule, RoundRobin};
