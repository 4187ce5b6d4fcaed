//! Seeded random streams. A run is identified by `(seed, run)`: ChaCha8 keyed by `seed`,
//! stream number `run`. Streams are independent and cheap to create, and a campaign's
//! results do not depend on which thread runs which run, nor on sharding.
//!
//! Also the sources a run draws its noise from ([`Noise`]: a stream itself, or a
//! [`NoiseTape`] of its first normals), here because both the sensors and the closed loop
//! draw from them.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// A run's random stream.
pub type RunRng = ChaCha8Rng;

/// The random stream of run `run` of a campaign seeded with `seed`.
pub fn run_rng(seed: u64, run: u64) -> RunRng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(run);
    rng
}

/// Where a run's random numbers come from, in the order the loop draws them: per step one
/// normal per anchor (plus, with NLOS outliers on, the uniforms of
/// [`Sensors::range`](crate::sensors::Sensors::range)), then two normals for the odometry.
pub trait Noise {
    /// A standard normal sample.
    fn normal(&mut self) -> f64;
    /// A uniform sample in `[0, 1)`.
    fn uniform(&mut self) -> f64;
}

impl Noise for ChaCha8Rng {
    #[inline]
    fn normal(&mut self) -> f64 {
        self.sample(StandardNormal)
    }
    #[inline]
    fn uniform(&mut self) -> f64 {
        self.random::<f64>()
    }
}

/// The first normals of a run's stream, drawn beforehand, then the stream itself: the same
/// numbers in the same order as drawing from the stream, so a run fed from a tape is the
/// run fed from its stream, bit for bit. A campaign's conditions share their streams
/// (common random numbers), so their runs can share the tapes: the normals of a stream are
/// then drawn once for many conditions instead of once per run. Only for runs that draw
/// nothing but normals (no NLOS outliers): a uniform comes from the stream after the tape.
#[derive(Debug)]
pub struct NoiseTape<'a> {
    normals: &'a [f64],
    next: usize,
    rest: ChaCha8Rng,
}

impl<'a> NoiseTape<'a> {
    /// Draw the first `normals.len()` normals of `rng` into `normals`; returns `rng` after
    /// them, for [`NoiseTape::new`].
    pub fn record(mut rng: ChaCha8Rng, normals: &mut [f64]) -> ChaCha8Rng {
        for n in normals.iter_mut() {
            *n = rng.sample(StandardNormal);
        }
        rng
    }

    /// A tape of `normals` recorded from a stream, `rest` that stream after them.
    pub fn new(normals: &'a [f64], rest: ChaCha8Rng) -> Self {
        Self {
            normals,
            next: 0,
            rest,
        }
    }
}

impl Noise for NoiseTape<'_> {
    #[inline]
    fn normal(&mut self) -> f64 {
        match self.normals.get(self.next) {
            Some(&n) => {
                self.next += 1;
                n
            }
            None => self.rest.sample(StandardNormal),
        }
    }
    #[inline]
    fn uniform(&mut self) -> f64 {
        self.rest.random::<f64>()
    }
}
