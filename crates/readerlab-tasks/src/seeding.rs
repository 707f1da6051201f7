//! Portable, seeded random streams.
//!
//! Every random draw in readerlab comes from a ChaCha8 generator (the same numbers on every
//! platform), one independent stream per purpose, so that using one stream more or less often
//! never shifts another.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

pub use rand_chacha::ChaCha8Rng as Rng;

/// What a random stream is for. The discriminant selects the ChaCha stream.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u64)]
pub enum Purpose {
    Environment = 1,
    Exploration = 2,
    Replay = 3,
    NetworkInit = 4,
    Demonstrations = 5,
    Evaluation = 6,
}

/// The generator for `purpose` under `seed`.
pub fn stream(seed: u64, purpose: Purpose) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(purpose as u64);
    rng
}
