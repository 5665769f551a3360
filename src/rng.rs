//! The seeded random number generator every env, actor and benchmark draws from.
//!
//! ChaCha8: fast, portable and reproducible across platforms and crate versions, so a seed fixes
//! a trajectory. Env i of a batch is seeded with `seed + i` (see [`crate::batch`]).

use rand::SeedableRng;

/// The random number generator every env draws from (ChaCha8).
pub type EnvRng = rand_chacha::ChaCha8Rng;

/// The RNG for a seed.
pub fn seeded_rng(seed: u64) -> EnvRng {
    EnvRng::seed_from_u64(seed)
}
