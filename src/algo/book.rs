//! The reference ("book") learner of SPEC.md section 1.
//!
//! After every environment step the transition is appended to a replay deque (the oldest is
//! dropped when it is full); then `batch_size` transitions (one in the book) are drawn uniformly
//! from the deque, and the actor and the critic each take one Adam step on them:
//!
//! - the critic regresses `V(s)` on the one-step TD target `r + gamma * V(s')`, or `r` when the
//!   transition is marked done (the book marks the time limit as done);
//! - the actor follows `advantage * grad log pi(a | s)` with `advantage = target - V(s)`, plus
//!   `entropy_coef` times the gradient of the policy's entropy.
//!
//! `V(s)` and `V(s')` come from one forward pass of the critic over the stacked states.

use crate::algo::shared::{finite_value, Losses, NetworkOptimizers};
use crate::config::Config;
use crate::policy::{actor_loss, critic_loss, values_of, LogDensity, MlpActorCritic};
use candle_core::Result;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;

/// One stored step of experience.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Transition {
    /// The observation the action was taken in.
    pub observation: Vec<f64>,
    /// The action stored for training (the book stores the clipped one).
    pub action: Vec<f64>,
    /// The scaled reward.
    pub reward: f64,
    /// The observation after the step.
    pub next_observation: Vec<f64>,
    /// Whether the learner treats the step as the end of the task (no bootstrap).
    pub done: bool,
}

/// A first-in first-out deque of transitions with a fixed capacity.
#[derive(Debug, Clone)]
pub struct ReplayBuffer {
    items: VecDeque<Transition>,
    capacity: usize,
}

impl ReplayBuffer {
    /// An empty buffer holding at most `capacity` transitions.
    pub fn new(capacity: usize) -> Self {
        Self {
            // Grows as it fills: a large capacity costs nothing until it is used.
            items: VecDeque::with_capacity(capacity.min(4096)),
            capacity,
        }
    }

    /// Appends `t`, dropping the oldest transition when the buffer is full.
    pub fn push(&mut self, t: Transition) {
        if self.items.len() == self.capacity {
            self.items.pop_front();
        }
        self.items.push_back(t);
    }

    /// Number of stored transitions.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// True when nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// The stored transitions, oldest first.
    pub fn transitions(&self) -> impl Iterator<Item = &Transition> {
        self.items.iter()
    }

    /// The transition at `index`, oldest first.
    pub fn get(&self, index: usize) -> &Transition {
        &self.items[index]
    }

    /// `count` transitions drawn uniformly with replacement.
    pub fn sample<'a>(&'a self, count: usize, rng: &mut impl Rng) -> Vec<&'a Transition> {
        (0..count)
            .map(|_| &self.items[rng.random_range(0..self.items.len())])
            .collect()
    }
}

/// The settings of the book learner, taken from a [`Config`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BookSettings {
    /// Discount factor.
    pub gamma: f64,
    /// Weight of the entropy bonus.
    pub entropy_coef: f64,
    /// Transitions per update.
    pub batch_size: usize,
    /// How the log-density is computed.
    pub log_density: LogDensity,
}

impl BookSettings {
    /// The learner's settings in `config`.
    pub fn from_config(config: &Config) -> Self {
        Self {
            gamma: config.gamma,
            entropy_coef: config.entropy_coef,
            batch_size: config.batch_size,
            log_density: config.log_density,
        }
    }
}

/// One-step TD targets and advantages: `target = r + gamma * V(s')` (just `r` when done) and
/// `advantage = target - V(s)`.
pub fn one_step_targets(
    rewards: &[f64],
    dones: &[bool],
    values: &[f64],
    next_values: &[f64],
    gamma: f64,
) -> (Vec<f64>, Vec<f64>) {
    let targets: Vec<f64> = rewards
        .iter()
        .zip(dones)
        .zip(next_values)
        .map(|((r, &done), v_next)| if done { *r } else { r + gamma * v_next })
        .collect();
    let advantages = targets.iter().zip(values).map(|(t, v)| t - v).collect();
    (targets, advantages)
}

/// The book learner: model, its two optimisers and the replay deque.
#[derive(Debug)]
pub struct BookLearner {
    /// The actor-critic being trained.
    pub model: MlpActorCritic,
    /// The optimisers of the actor and of the critic.
    pub optimizers: NetworkOptimizers,
    /// The replay deque.
    pub replay: ReplayBuffer,
    settings: BookSettings,
}

impl BookLearner {
    /// A learner for `model` with the optimiser and replay settings of `config`.
    pub fn new(model: MlpActorCritic, config: &Config) -> Self {
        Self {
            optimizers: NetworkOptimizers::new(&model, config),
            replay: ReplayBuffer::new(config.replay_capacity),
            settings: BookSettings::from_config(config),
            model,
        }
    }

    /// Stores `transition`, then trains once on a batch drawn from the deque.
    pub fn observe_and_train(
        &mut self,
        transition: Transition,
        rng: &mut ChaCha8Rng,
    ) -> Result<Losses> {
        self.replay.push(transition);
        let batch = self.replay.sample(self.settings.batch_size, rng);
        let batch: Vec<Transition> = batch.into_iter().cloned().collect();
        self.train_on(&batch)
    }

    /// One Adam step of the actor and of the critic on `batch`.
    pub fn train_on(&mut self, batch: &[Transition]) -> Result<Losses> {
        let model = &self.model;
        let n = batch.len();
        let obs_size = batch[0].observation.len();

        // States s and s' stacked, so the critic sees both in one forward pass.
        let mut states: Vec<f64> = Vec::with_capacity(2 * n * obs_size);
        batch.iter().for_each(|t| states.extend(&t.observation));
        batch
            .iter()
            .for_each(|t| states.extend(&t.next_observation));
        let states = model.input_tensor(&states)?;
        let values = model.critic.forward(&states)?;
        let v = values_of(&values)?;

        let rewards: Vec<f64> = batch.iter().map(|t| t.reward).collect();
        let dones: Vec<bool> = batch.iter().map(|t| t.done).collect();
        let (targets, advantages) =
            one_step_targets(&rewards, &dones, &v[..n], &v[n..], self.settings.gamma);
        let critic_loss = critic_loss(&values, &targets)?;
        let critic_value = finite_value(&critic_loss, "critic loss")?;

        let observations = states.narrow(0, 0, n)?;
        let actions: Vec<f64> = batch
            .iter()
            .flat_map(|t| t.action.iter().copied())
            .collect();
        let (mean, variance) = model.actor.forward(&observations)?;
        let actor_loss = actor_loss(
            &mean,
            &variance,
            &actions,
            &advantages,
            self.settings.entropy_coef,
            self.settings.log_density,
        )?;
        let actor_value = finite_value(&actor_loss, "actor loss")?;
        // The networks share no weights, so one backward pass of the sum gives each exactly
        // the gradient of its own loss, for half the graph bookkeeping of two passes.
        let grads = (&critic_loss + &actor_loss)?.backward()?;
        let gradients = self.optimizers.gradients(&grads);
        self.optimizers.apply(&gradients)?;
        Ok(Losses {
            actor: actor_value,
            critic: critic_value,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn transition(tag: f64) -> Transition {
        Transition {
            observation: vec![tag],
            action: vec![0.0],
            reward: 0.0,
            next_observation: vec![tag],
            done: false,
        }
    }

    #[test]
    fn targets_bootstrap_only_when_not_done() {
        let (targets, advantages) = one_step_targets(
            &[1.0, -2.0],
            &[false, true],
            &[0.5, 0.25],
            &[3.0, 100.0],
            0.9,
        );
        assert_eq!(targets, vec![1.0 + 0.9 * 3.0, -2.0]);
        assert_eq!(advantages, vec![1.0 + 0.9 * 3.0 - 0.5, -2.25]);
    }

    #[test]
    fn replay_drops_the_oldest_when_full() {
        let mut buffer = ReplayBuffer::new(3);
        for i in 0..5 {
            buffer.push(transition(i as f64));
        }
        assert_eq!(buffer.len(), 3);
        assert_eq!(buffer.get(0).observation, vec![2.0]);
        assert_eq!(buffer.get(2).observation, vec![4.0]);
    }

    #[test]
    fn replay_samples_uniformly() {
        let mut buffer = ReplayBuffer::new(4);
        for i in 0..4 {
            buffer.push(transition(i as f64));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut counts = [0usize; 4];
        for t in buffer.sample(40_000, &mut rng) {
            counts[t.observation[0] as usize] += 1;
        }
        for c in counts {
            // Each count is binomial(40000, 1/4): sd ~ 87.
            assert!((c as i64 - 10_000).abs() < 500, "{counts:?}");
        }
    }
}
