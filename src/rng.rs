//! The run's random generators: one seeded stream per purpose, all derived from the run's
//! seed, and their saved states, so that a resumed run draws exactly the numbers the
//! uninterrupted run would have drawn.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// What a random stream of a run is used for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RngPurpose {
    /// Initial weights.
    Weights = 0,
    /// Action noise and replay sampling (A3C's worker `k`, or rank `k` of a data-parallel
    /// run, uses stream `Learner + 16 k`).
    Learner = 1,
    /// Seeds of the training environments.
    Environments = 2,
    /// Seed of the evaluation environment.
    Evaluation = 3,
    /// PPO's minibatch order (update `k` uses the stream `k` of a seed derived from this one).
    Minibatches = 4,
}

/// The random generator of one named purpose in a run: every stream comes from the run's seed,
/// so the same seed gives the same numbers, and the purposes draw independently.
pub fn run_rng(seed: u64, purpose: RngPurpose) -> ChaCha8Rng {
    stream_rng(seed, purpose as u64)
}

/// The action-noise generator of A3C's worker `worker`, or of rank `worker` of a data-parallel
/// run (stream `Learner + 16 worker`; worker or rank 0's is the [`RngPurpose::Learner`]
/// stream itself).
pub fn worker_rng(seed: u64, worker: usize) -> ChaCha8Rng {
    stream_rng(seed, RngPurpose::Learner as u64 + 16 * worker as u64)
}

fn stream_rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// The generator of PPO's minibatch order in update `update` (from 0) of the run of `seed`:
/// a function of the two alone, so that a resumed run needs no saved state for it.
pub fn minibatch_rng(seed: u64, update: u64) -> ChaCha8Rng {
    stream_rng(derived_seed(seed, RngPurpose::Minibatches), update)
}

/// The seed of the environments of a run, or of its evaluations.
pub fn derived_seed(seed: u64, purpose: RngPurpose) -> u64 {
    use rand::RngCore;
    run_rng(seed, purpose).next_u64()
}

/// The complete state of a [`ChaCha8Rng`]: its seed, stream and position in the stream.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RngState {
    /// The 32-byte seed.
    pub seed: [u8; 32],
    /// The stream number.
    pub stream: u64,
    /// The position in the stream, in 32-bit words (a decimal string: JSON numbers cannot
    /// hold all 128 bits).
    pub word_pos: String,
}

impl RngState {
    /// The state of `rng`.
    pub fn of(rng: &ChaCha8Rng) -> Self {
        Self {
            seed: rng.get_seed(),
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos().to_string(),
        }
    }

    /// A generator in this state.
    pub fn restore(&self) -> Result<ChaCha8Rng, String> {
        let word_pos: u128 = self
            .word_pos
            .parse()
            .map_err(|_| format!("generator position `{}` is not a number", self.word_pos))?;
        let mut rng = ChaCha8Rng::from_seed(self.seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(word_pos);
        Ok(rng)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn a_restored_generator_continues_the_same_sequence() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        rng.set_stream(3);
        for _ in 0..13 {
            rng.random::<u32>();
        }
        let state = RngState::of(&rng);
        let json = serde_json::to_string(&state).unwrap();
        let mut restored = serde_json::from_str::<RngState>(&json)
            .unwrap()
            .restore()
            .unwrap();
        let a: Vec<f64> = (0..5).map(|_| rng.random()).collect();
        let b: Vec<f64> = (0..5).map(|_| restored.random()).collect();
        assert_eq!(a, b);
    }
}
