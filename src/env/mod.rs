//! Environments in the Gymnasium style.
//!
//! An [`Env`] is reset with an optional seed and then stepped with actions until an episode
//! ends. Every [`Step`] says separately whether the episode *terminated* (the task itself ended,
//! so the value of the next state is zero) or was *truncated* (an outside limit such as a time
//! limit cut it short, so the next state still has a value and a learner should bootstrap from
//! it). [`TimeLimit`] adds that truncation to any environment.
//!
//! Users implement [`Env`] for their own environments; the training loop needs nothing else.

pub mod pendulum;
pub mod portfolio;
pub mod spec;
pub mod vector;

pub use pendulum::{Pendulum, PendulumSettings, PendulumVersion};
pub use spec::EnvSpec;
pub use vector::{environment_seeds, VecEnv, VecStep, VectorEnv};

/// A box-shaped space: every coordinate `i` lies in `[low[i], high[i]]`.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxSpace {
    /// Lower bound of each coordinate.
    pub low: Vec<f64>,
    /// Upper bound of each coordinate.
    pub high: Vec<f64>,
}

impl BoxSpace {
    /// A space of `dim` coordinates, each in `[-bound, bound]`.
    pub fn symmetric(dim: usize, bound: f64) -> Self {
        Self {
            low: vec![-bound; dim],
            high: vec![bound; dim],
        }
    }

    /// A space with one `[-b, b]` interval per entry of `bounds`.
    pub fn from_bounds(bounds: &[f64]) -> Self {
        Self {
            low: bounds.iter().map(|b| -b).collect(),
            high: bounds.to_vec(),
        }
    }

    /// Number of coordinates.
    pub fn dim(&self) -> usize {
        self.low.len()
    }

    /// Clips `x` coordinate by coordinate into the space.
    pub fn clip(&self, x: &mut [f64]) {
        for ((v, lo), hi) in x.iter_mut().zip(&self.low).zip(&self.high) {
            *v = v.clamp(*lo, *hi);
        }
    }
}

/// What one call of [`Env::step`] returns.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// The observation after the step. When the episode ended, this is the true final
    /// observation (not the first observation of a new episode).
    pub observation: Vec<f64>,
    /// The reward for the step.
    pub reward: f64,
    /// The episode ended inside the task: the next state has no value.
    pub terminated: bool,
    /// The episode was cut short from outside (for example a time limit): the next state
    /// still has a value.
    pub truncated: bool,
}

impl Step {
    /// True when the episode is over for either reason.
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// A reinforcement-learning environment with continuous observations and actions.
pub trait Env {
    /// A short identifier such as `"Pendulum-v1"`.
    fn id(&self) -> &str;
    /// Bounds of the observations.
    fn observation_space(&self) -> BoxSpace;
    /// Bounds of the actions. Actions outside it are the environment's to handle (Pendulum
    /// clips them).
    fn action_space(&self) -> BoxSpace;
    /// Starts a new episode and returns its first observation. With `Some(seed)` the
    /// environment's random generator is re-seeded first, so the same seed gives the same
    /// episode; with `None` it continues from its current state.
    fn reset(&mut self, seed: Option<u64>) -> Vec<f64>;
    /// Applies `action` and advances the environment by one step.
    fn step(&mut self, action: &[f64]) -> Step;

    /// The environment's complete state (including its random generator), so that a resumed
    /// training run continues exactly; `None` if it cannot be saved (the default), which
    /// makes runs on it non-resumable.
    fn snapshot(&self) -> Option<serde_json::Value> {
        None
    }

    /// Puts the environment back in a state returned by [`Env::snapshot`].
    fn restore(&mut self, snapshot: &serde_json::Value) -> Result<(), String> {
        let _ = snapshot;
        Err(format!("{} cannot restore a saved state", self.id()))
    }

    /// A short key for the observation the environment returned last (from `reset` or
    /// `step`), from which [`Env::observations_from_keys`] rebuilds it exactly, or `None` (the
    /// default) where the observation is its own shortest description. The book learner's
    /// resume file stores its replay deque's observations as keys where there are any (the
    /// trading game's: a window index and a universe instead of 100 days of returns).
    fn observation_key(&self) -> Option<serde_json::Value> {
        None
    }

    /// The observations that `keys` from [`Env::observation_key`] describe, in order.
    fn observations_from_keys(&self, keys: &[serde_json::Value]) -> Result<Vec<Vec<f64>>, String> {
        let _ = keys;
        Err(format!("{} has no observation keys", self.id()))
    }

    /// A short account of the current episode for a progress display (the trading game: the
    /// portfolio's rolling Sharpe ratio and value, whatever the reward), or `None` (the
    /// default) where the reward says it all.
    fn status(&self) -> Option<String> {
        None
    }

    /// Numbers about the current episode worth logging, by name (the trading game: the
    /// portfolio's value and its 20-day Sharpe ratio), or none (the default).
    fn metrics(&self) -> Vec<(&'static str, f64)> {
        Vec::new()
    }
}

/// Truncates episodes of the wrapped environment after `max_episode_steps` steps.
///
/// A step that the inner environment marks as terminated stays terminated; the limit only ever
/// sets `truncated`.
#[derive(Debug, Clone)]
pub struct TimeLimit<E> {
    inner: E,
    max_episode_steps: usize,
    elapsed: usize,
}

impl<E: Env> TimeLimit<E> {
    /// Wraps `inner` so that every episode lasts at most `max_episode_steps` steps.
    pub fn new(inner: E, max_episode_steps: usize) -> Self {
        Self {
            inner,
            max_episode_steps,
            elapsed: 0,
        }
    }

    /// The wrapped environment.
    pub fn inner(&self) -> &E {
        &self.inner
    }

    /// The wrapped environment, mutably (for example to set its state).
    pub fn inner_mut(&mut self) -> &mut E {
        &mut self.inner
    }

    /// Steps taken in the current episode.
    pub fn elapsed_steps(&self) -> usize {
        self.elapsed
    }
}

impl<E: Env> Env for TimeLimit<E> {
    fn id(&self) -> &str {
        self.inner.id()
    }

    fn observation_space(&self) -> BoxSpace {
        self.inner.observation_space()
    }

    fn action_space(&self) -> BoxSpace {
        self.inner.action_space()
    }

    fn reset(&mut self, seed: Option<u64>) -> Vec<f64> {
        self.elapsed = 0;
        self.inner.reset(seed)
    }

    fn step(&mut self, action: &[f64]) -> Step {
        let mut step = self.inner.step(action);
        self.elapsed += 1;
        if self.elapsed >= self.max_episode_steps {
            step.truncated = true;
        }
        step
    }

    fn status(&self) -> Option<String> {
        self.inner.status()
    }

    fn metrics(&self) -> Vec<(&'static str, f64)> {
        self.inner.metrics()
    }

    fn observation_key(&self) -> Option<serde_json::Value> {
        self.inner.observation_key()
    }

    fn observations_from_keys(&self, keys: &[serde_json::Value]) -> Result<Vec<Vec<f64>>, String> {
        self.inner.observations_from_keys(keys)
    }

    fn snapshot(&self) -> Option<serde_json::Value> {
        let inner = self.inner.snapshot()?;
        Some(serde_json::json!({ "elapsed": self.elapsed, "inner": inner }))
    }

    fn restore(&mut self, snapshot: &serde_json::Value) -> Result<(), String> {
        let elapsed = snapshot["elapsed"]
            .as_u64()
            .ok_or("time-limit state lacks `elapsed`")?;
        self.inner.restore(&snapshot["inner"])?;
        self.elapsed = elapsed as usize;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A counter that terminates when it reaches 3.
    struct Counter(u32);

    impl Env for Counter {
        fn id(&self) -> &str {
            "Counter"
        }
        fn observation_space(&self) -> BoxSpace {
            BoxSpace::symmetric(1, 10.0)
        }
        fn action_space(&self) -> BoxSpace {
            BoxSpace::symmetric(1, 1.0)
        }
        fn reset(&mut self, _seed: Option<u64>) -> Vec<f64> {
            self.0 = 0;
            vec![0.0]
        }
        fn step(&mut self, _action: &[f64]) -> Step {
            self.0 += 1;
            Step {
                observation: vec![self.0 as f64],
                reward: 1.0,
                terminated: self.0 >= 3,
                truncated: false,
            }
        }
    }

    #[test]
    fn time_limit_truncates_at_the_limit_and_not_before() {
        let mut env = TimeLimit::new(Counter(0), 2);
        env.reset(None);
        let first = env.step(&[0.0]);
        assert!(!first.truncated && !first.terminated);
        let second = env.step(&[0.0]);
        assert!(second.truncated && !second.terminated);
        assert_eq!(second.observation, vec![2.0]);
        env.reset(None);
        assert_eq!(env.elapsed_steps(), 0);
    }

    #[test]
    fn time_limit_keeps_termination_of_the_inner_env() {
        let mut env = TimeLimit::new(Counter(0), 10);
        env.reset(None);
        env.step(&[0.0]);
        env.step(&[0.0]);
        let third = env.step(&[0.0]);
        assert!(third.terminated && !third.truncated && third.done());
    }

    #[test]
    fn box_space_clips_into_bounds() {
        let space = BoxSpace::from_bounds(&[1.0, 8.0]);
        let mut x = [3.0, -9.0];
        space.clip(&mut x);
        assert_eq!(x, [1.0, -8.0]);
        assert_eq!(space.dim(), 2);
    }
}
