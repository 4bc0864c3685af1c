//! Seeded random streams: every random draw of a run comes from one ChaCha8 generator per purpose
//! (initial weights, episodes, exploration noise, sampling), all from the run's one seed.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The generator of stream `id` of `seed`: independent of every other stream of that seed.
pub fn stream(seed: u64, id: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(id);
    rng
}
