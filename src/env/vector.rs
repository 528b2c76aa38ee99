//! Several environments stepped together: the [`VectorEnv`] interface the rollout collector
//! steps, and [`VecEnv`], its implementation over environments of this process.

use super::{Env, Step};
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// What one step of all environments returns. Vectors hold one entry per environment, in
/// order; observations are concatenated row after row.
#[derive(Debug, Clone, PartialEq)]
pub struct VecStep {
    /// The observation each environment will act on next: the first observation of a new
    /// episode where the last one ended.
    pub observations: Vec<f64>,
    /// Rewards.
    pub rewards: Vec<f64>,
    /// Which episodes terminated.
    pub terminated: Vec<bool>,
    /// Which episodes were truncated.
    pub truncated: Vec<bool>,
    /// The true final observation of each episode that ended in this step (so a learner can
    /// bootstrap from it on truncation), `None` elsewhere.
    pub final_observations: Vec<Option<Vec<f64>>>,
}

/// Environments stepped together, one action each per step, each reset automatically when its
/// episode ends (the next observation is then the first of a new episode, and the final one is
/// in [`VecStep::final_observations`]). [`VecEnv`] implements it over environments of this
/// process; the Python package implements it over a `gymnasium.vector` environment.
pub trait VectorEnv {
    /// Number of environments.
    fn len(&self) -> usize;

    /// Always false: there is at least one environment.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Length of one observation.
    fn observation_size(&self) -> usize;

    /// Resets environment `i` with `seeds[i]` (one seed per environment) and returns their
    /// first observations, row after row. [`environment_seeds`] gives the usual seeds.
    fn reset_with(&mut self, seeds: &[u64]) -> Vec<f64>;

    /// Steps environment `i` with the `i`-th action (actions concatenated row after row), or
    /// says why the environments failed (an exception of a Python environment, a non-finite
    /// observation); a failure that happened in [`VectorEnv::reset_with`] is reported here.
    fn step(&mut self, actions: &[f64]) -> Result<VecStep, String>;

    /// The snapshots of every environment, or `None` (the default) if one of them cannot be
    /// saved, which makes runs on them non-resumable.
    fn snapshot(&self) -> Option<Vec<serde_json::Value>> {
        None
    }

    /// Restores every environment from `snapshots` (one per environment, in order).
    fn restore(&mut self, snapshots: &[serde_json::Value]) -> Result<(), String> {
        let _ = snapshots;
        Err("these environments cannot restore a saved state".into())
    }

    /// The first environment's [`Env::status`], or `None`.
    fn status(&self) -> Option<String> {
        None
    }

    /// The first environment's [`Env::metrics`], or none.
    fn metrics(&self) -> Vec<(&'static str, f64)> {
        Vec::new()
    }
}

/// The seeds of environments `first` to `first + n - 1` of a vector reset with `seed`: the
/// numbers a generator seeded by `seed` draws after `first` (one rank's share of a
/// data-parallel run's environments where `first > 0`).
pub fn environment_seeds(seed: u64, first: usize, n: usize) -> Vec<u64> {
    let mut generator = ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..first {
        generator.next_u64();
    }
    (0..n).map(|_| generator.next_u64()).collect()
}

/// `N` environments, each with its own seeded generator, reset automatically when their
/// episodes end. Stepping is sequential and so deterministic, whatever the thread count.
#[derive(Debug, Clone)]
pub struct VecEnv<E> {
    envs: Vec<E>,
    observation_size: usize,
}

impl<E: Env> VecEnv<E> {
    /// Wraps `envs` (at least one).
    pub fn new(envs: Vec<E>) -> Self {
        assert!(
            !envs.is_empty(),
            "a vectorised environment needs an environment"
        );
        let observation_size = envs[0].observation_space().dim();
        Self {
            envs,
            observation_size,
        }
    }

    /// The first environment (for its spaces and id).
    pub fn first(&self) -> &E {
        &self.envs[0]
    }

    /// Resets every environment and returns their first observations. Environment `i` is
    /// seeded with the `i`-th number drawn from a generator seeded by `seed`, so runs with
    /// nearby seeds do not share episodes.
    pub fn reset(&mut self, seed: u64) -> Vec<f64> {
        self.reset_with(&environment_seeds(seed, 0, self.len()))
    }

    /// Steps environment `i` with the `i`-th action (actions concatenated row after row);
    /// an environment whose episode ends is reset (unseeded, continuing its generator).
    pub fn step(&mut self, actions: &[f64]) -> VecStep {
        let n = self.len();
        let action_size = actions.len() / n;
        let mut out = VecStep {
            observations: Vec::with_capacity(n * self.observation_size),
            rewards: Vec::with_capacity(n),
            terminated: Vec::with_capacity(n),
            truncated: Vec::with_capacity(n),
            final_observations: Vec::with_capacity(n),
        };
        for (env, action) in self.envs.iter_mut().zip(actions.chunks(action_size)) {
            let Step {
                observation,
                reward,
                terminated,
                truncated,
            } = env.step(action);
            out.rewards.push(reward);
            out.terminated.push(terminated);
            out.truncated.push(truncated);
            if terminated || truncated {
                out.observations.extend(env.reset(None));
                out.final_observations.push(Some(observation));
            } else {
                out.observations.extend(observation);
                out.final_observations.push(None);
            }
        }
        out
    }
}

impl<E: Env> VectorEnv for VecEnv<E> {
    fn len(&self) -> usize {
        self.envs.len()
    }

    fn observation_size(&self) -> usize {
        self.observation_size
    }

    /// # Panics
    /// If `seeds` does not have one seed per environment.
    fn reset_with(&mut self, seeds: &[u64]) -> Vec<f64> {
        assert_eq!(seeds.len(), self.len(), "one seed per environment");
        let mut observations = Vec::with_capacity(self.len() * self.observation_size);
        for (env, &seed) in self.envs.iter_mut().zip(seeds) {
            observations.extend(env.reset(Some(seed)));
        }
        observations
    }

    fn status(&self) -> Option<String> {
        self.envs[0].status()
    }

    fn metrics(&self) -> Vec<(&'static str, f64)> {
        self.envs[0].metrics()
    }

    fn snapshot(&self) -> Option<Vec<serde_json::Value>> {
        self.envs.iter().map(Env::snapshot).collect()
    }

    fn restore(&mut self, snapshots: &[serde_json::Value]) -> Result<(), String> {
        if snapshots.len() != self.envs.len() {
            return Err(format!(
                "{} environment states for {} environments",
                snapshots.len(),
                self.envs.len()
            ));
        }
        for (env, s) in self.envs.iter_mut().zip(snapshots) {
            env.restore(s)?;
        }
        Ok(())
    }

    fn step(&mut self, actions: &[f64]) -> Result<VecStep, String> {
        Ok(VecEnv::step(self, actions))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::{Pendulum, PendulumSettings, TimeLimit};

    fn pendulums(n: usize, limit: usize) -> VecEnv<TimeLimit<Pendulum>> {
        VecEnv::new(
            (0..n)
                .map(|_| TimeLimit::new(Pendulum::new(PendulumSettings::default()), limit))
                .collect(),
        )
    }

    #[test]
    fn each_environment_gets_its_own_seed_and_reset_is_reproducible() {
        let mut a = pendulums(3, 10);
        let obs = a.reset(5);
        assert_eq!(obs.len(), 9);
        assert_ne!(obs[0..3], obs[3..6]);
        assert_eq!(pendulums(3, 10).reset(5), obs);
        assert_ne!(pendulums(3, 10).reset(6), obs);
    }

    #[test]
    fn ended_episodes_reset_and_keep_their_final_observation() {
        let mut v = pendulums(2, 3);
        v.reset(1);
        let mut single = TimeLimit::new(Pendulum::new(PendulumSettings::default()), 3);
        let mut seeds = ChaCha8Rng::seed_from_u64(1);
        single.reset(Some(seeds.next_u64()));
        for t in 1..=3 {
            let step = v.step(&[0.5, -0.5]);
            let reference = single.step(&[0.5]);
            assert_eq!(step.rewards[0], reference.reward);
            assert_eq!(step.truncated, vec![t == 3, t == 3]);
            if t == 3 {
                assert_eq!(
                    step.final_observations[0].as_ref(),
                    Some(&reference.observation)
                );
                // The next observation is the first of a new episode.
                assert_ne!(step.observations[0..3], reference.observation[..]);
                assert_eq!(step.observations[0..3], single.reset(None)[..]);
            } else {
                assert_eq!(step.final_observations, vec![None, None]);
                assert_eq!(step.observations[0..3], reference.observation[..]);
            }
        }
    }
}
