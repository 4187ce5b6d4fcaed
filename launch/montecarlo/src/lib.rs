//! The Monte Carlo campaign engine that reproduces the paper's Section IV.
//!
//! Why a crate of its own: the campaigns are the project's evidence, so the engine is a pure
//! library with its own tests (determinism, statistics, the optimal reference's property
//! test), and the `uwbnav montecarlo` command is only its shell (files, progress bar, plots).
//!
//! - [`campaign`]: campaign files (a base launch file, overrides, axes) and their conditions.
//! - [`run`]: one run's outcome, what the scalar loop and the lane loop produce.
//! - [`engine`]: one run, and a campaign's runs over crossbeam worker threads,
//!   deterministic whatever the thread count or sharding.
//! - [`lanes`]: the closed loop of several runs at once in SIMD lanes, bit for bit the
//!   scalar loop. The crate's only unsafe code is there: the AVX2 intrinsics of
//!   `lanes::simd::Avx4`, and the call of the AVX2-compiled loop after detecting AVX2.
//! - [`stats`]: per-condition statistics, reduced in run order.
//! - [`rows`]: the CSV rows a shard writes and `merge` reads back.
//! - [`graph`]: the optimal reference of Table I (state lattice, Dijkstra, Bellman-Ford).
//! - [`analysis`]: the paper's claims checked against the rows, and the paper's tables.
#![deny(unsafe_code)]

pub mod analysis;
pub mod campaign;
pub mod engine;
pub mod graph;
pub mod lanes;
pub mod rows;
pub mod run;
pub mod stats;

pub use campaign::{Analysis, Campaign, CampaignError};
pub use engine::{RunOptions, Shard, run_campaign, simulate};
pub use run::RunResult;
