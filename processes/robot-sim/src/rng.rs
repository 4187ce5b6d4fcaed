//! Seeded random streams. A run is identified by `(seed, run)`: ChaCha8 keyed by `seed`,
//! stream number `run`. Streams are independent and cheap to create, and a campaign's
//! results do not depend on which thread runs which run, nor on sharding.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The random stream of run `run` of a campaign seeded with `seed`.
pub fn run_rng(seed: u64, run: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(run);
    rng
}
