//! The book learner's replay deque in a resume file. Where the environment describes its
//! observations by short keys ([`Env::observation_key`]; the trading game's window index and
//! universe), the deque is saved as those keys, each distinct key once, instead of as every
//! number of every observation: 2,000 trading windows of 20 stocks are 16 million returns
//! as numbers (about 300 MB of JSON), and about 60 kB as keys (the actions and rewards are
//! saved as they are).

use crate::algo::{ReplayBuffer, Transition};
use crate::env::Env;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// The keys of the replay deque's observations, oldest first, kept beside the learner's deque
/// while every observation has one.
#[derive(Debug)]
pub(crate) struct ReplayKeys {
    /// `(observation, next observation)` of each stored transition.
    keys: VecDeque<(serde_json::Value, serde_json::Value)>,
    capacity: usize,
    /// False once an observation came without a key: the deque is then saved whole.
    complete: bool,
}

/// A replay deque saved by keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KeyedReplay {
    /// The distinct keys, in the order of their first use.
    pub keys: Vec<serde_json::Value>,
    /// The transitions, oldest first.
    pub transitions: Vec<KeyedTransition>,
}

/// A [`Transition`] whose observations are indices into [`KeyedReplay::keys`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KeyedTransition {
    /// The key of the observation the action was taken in.
    pub observation: usize,
    /// The action stored for training.
    pub action: Vec<f64>,
    /// The scaled reward.
    pub reward: f64,
    /// The key of the observation after the step.
    pub next_observation: usize,
    /// Whether the learner treats the step as the end of the task.
    pub done: bool,
}

impl ReplayKeys {
    /// Keys for a deque of `capacity` transitions, none yet.
    pub(crate) fn new(capacity: usize) -> Self {
        Self {
            keys: VecDeque::new(),
            capacity,
            complete: true,
        }
    }

    /// Records the keys of the transition just pushed onto the learner's deque.
    pub(crate) fn push(
        &mut self,
        observation: Option<serde_json::Value>,
        next_observation: Option<serde_json::Value>,
    ) {
        let (Some(key), Some(next), true) = (observation, next_observation, self.complete) else {
            self.complete = false;
            self.keys.clear();
            return;
        };
        if self.keys.len() == self.capacity {
            self.keys.pop_front();
        }
        self.keys.push_back((key, next));
    }

    /// `replay` by keys, where every transition of it has its keys.
    pub(crate) fn save(&self, replay: &ReplayBuffer) -> Option<KeyedReplay> {
        if !self.complete || self.keys.len() != replay.len() || replay.is_empty() {
            return None;
        }
        let mut keys: Vec<serde_json::Value> = Vec::new();
        let mut index_of = |key: &serde_json::Value| -> usize {
            // Consecutive transitions share a key (one's next observation is the next one's
            // observation), so the last key is the one to compare with.
            if keys.last() != Some(key) {
                keys.push(key.clone());
            }
            keys.len() - 1
        };
        let transitions = replay
            .transitions()
            .zip(&self.keys)
            .map(|(t, (key, next))| KeyedTransition {
                observation: index_of(key),
                action: t.action.clone(),
                reward: t.reward,
                next_observation: index_of(next),
                done: t.done,
            })
            .collect();
        Some(KeyedReplay { keys, transitions })
    }

    /// The transitions of `saved`, their observations rebuilt by `env`, and their keys.
    pub(crate) fn restore(
        saved: &KeyedReplay,
        env: &impl Env,
        capacity: usize,
    ) -> Result<(Vec<Transition>, Self), String> {
        let observations = env.observations_from_keys(&saved.keys)?;
        let observation = |i: usize| {
            observations.get(i).ok_or(format!(
                "the replay refers to key {i} of {}",
                observations.len()
            ))
        };
        let mut keys = Self::new(capacity);
        let mut transitions = Vec::with_capacity(saved.transitions.len());
        for t in &saved.transitions {
            transitions.push(Transition {
                observation: observation(t.observation)?.clone(),
                action: t.action.clone(),
                reward: t.reward,
                next_observation: observation(t.next_observation)?.clone(),
                done: t.done,
            });
            keys.push(
                Some(saved.keys[t.observation].clone()),
                Some(saved.keys[t.next_observation].clone()),
            );
        }
        Ok((transitions, keys))
    }
}
