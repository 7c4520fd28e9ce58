//! Every random stream of a run derives from the run's seed, here and nowhere else.
//!
//! A stream is named by a constant tag (the initial-pose draws, the sensor noise, the
//! learner's exploration, network initialisation …) and, where needed, an index such as the
//! episode number. Deriving streams by hashing instead of sharing one generator keeps a
//! run byte-for-byte reproducible even when one consumer draws a different amount.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The generator used for every stream.
pub type Rng = ChaCha8Rng;

/// Named random streams of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    /// Initial tilt and lateral offset of each episode.
    InitialPose = 1,
    /// Force/torque sensor noise.
    SensorNoise = 2,
    /// ε-greedy choices or Gaussian action noise of a learner.
    Exploration = 3,
    /// Initial network weights.
    NetworkInit = 4,
    /// Minibatch sampling from the replay memory.
    Replay = 5,
    /// Free-space poses of the gravity-compensation calibration.
    Calibration = 6,
    /// Bootstrap resampling of the reports (Table 3, aggregate figures); used with run
    /// seed 0 and one index per table cell or figure.
    Bootstrap = 7,
}

/// SplitMix64 finaliser: a bijective mix with good avalanche, so nearby inputs give
/// unrelated seeds.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of stream `stream`, item `index`, of the run seeded with `run_seed`.
pub fn derive(run_seed: u64, stream: Stream, index: u64) -> u64 {
    mix(mix(mix(run_seed) ^ stream as u64) ^ index)
}

/// A generator for stream `stream`, item `index`, of the run seeded with `run_seed`.
pub fn rng(run_seed: u64, stream: Stream, index: u64) -> Rng {
    Rng::seed_from_u64(derive(run_seed, stream, index))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_differ_and_repeat() {
        assert_eq!(derive(7, Stream::Exploration, 3), derive(7, Stream::Exploration, 3));
        assert_ne!(derive(7, Stream::Exploration, 3), derive(7, Stream::Exploration, 4));
        assert_ne!(derive(7, Stream::Exploration, 3), derive(7, Stream::Replay, 3));
        assert_ne!(derive(7, Stream::Exploration, 3), derive(8, Stream::Exploration, 3));
    }
}
