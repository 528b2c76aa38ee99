//! Synchronous advantage actor-critic (A2C).
//!
//! Each update reads top to bottom:
//!
//! 1. **Collect** a rollout: `n_steps` steps of `n_envs` environments with the current policy
//!    (actions sampled from the Gaussian, clipped to the bounds for the environment). Rewards
//!    are multiplied by `reward_scale` and, with `normalize_rewards`, divided by the running
//!    standard deviation of the discounted return. Where an episode was *truncated* (not
//!    terminated), the reward gets `gamma * V(final observation)` added, which is exactly
//!    bootstrapping there (unless `time_limit_is_terminal`, the book's quirk).
//! 2. **Estimate advantages** with GAE(`gae_lambda`) from the values seen during collection
//!    and the value of the state after the rollout; `gae_lambda = 1` gives n-step returns.
//!    Returns are advantages plus values. With `normalize_advantage` the advantages of the
//!    rollout are standardised.
//! 3. **Update** both networks with one gradient step on
//!    `policy_loss + value_loss_coef * value_loss`, where `policy_loss = -mean(log_prob *
//!    advantage) - entropy_coef * mean(entropy)` and `value_loss = mean((V - return)^2)`; the
//!    global gradient norm is clipped to `max_grad_norm`.
//!
//! The gradient computation is separate from its application, so A3C's workers can compute
//! gradients on their own copy of the model and apply them to shared parameters.

use crate::algo::shared::{finite_value, Gradients, Losses, NetworkOptimizers, TrunkUpdates};
use crate::config::Config;
use crate::env::{Env, VecEnv};
use crate::nn::{NonFinite, RewardScaler};
use crate::policy::{actor_loss, critic_loss, values_of, ActorCritic, LogDensity, MlpActorCritic};
use crate::rng::RngState;
use candle_core::{backprop::GradStore, Result};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// The settings of the A2C learner, taken from a [`Config`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct A2cSettings {
    /// Discount factor.
    pub gamma: f64,
    /// GAE's lambda.
    pub gae_lambda: f64,
    /// Steps per environment in each rollout.
    pub n_steps: usize,
    /// Weight of the entropy bonus.
    pub entropy_coef: f64,
    /// Weight of the value loss.
    pub value_loss_coef: f64,
    /// Largest global gradient norm (0: no clipping).
    pub max_grad_norm: f64,
    /// Standardise advantages per rollout.
    pub normalize_advantage: bool,
    /// How the log-density is computed.
    pub log_density: LogDensity,
    /// Factor applied to rewards.
    pub reward_scale: f64,
    /// Divide rewards by the running std of the discounted return.
    pub normalize_rewards: bool,
    /// Never bootstrap on truncation (the book's quirk).
    pub time_limit_is_terminal: bool,
    /// Store the clipped action rather than the raw sample.
    pub store_clipped_action: bool,
}

impl A2cSettings {
    /// The learner's settings in `config`.
    pub fn from_config(config: &Config) -> Self {
        Self {
            gamma: config.gamma,
            gae_lambda: config.gae_lambda,
            n_steps: config.n_steps,
            entropy_coef: config.entropy_coef,
            value_loss_coef: config.value_loss_coef,
            max_grad_norm: config.max_grad_norm,
            normalize_advantage: config.normalize_advantage,
            log_density: config.log_density,
            reward_scale: config.reward_scale,
            normalize_rewards: config.normalize_rewards,
            time_limit_is_terminal: config.time_limit_is_terminal,
            store_clipped_action: config.store_clipped_action,
        }
    }
}

/// One rollout of `n_steps` steps of `n_envs` environments. Entries are step-major: entry
/// `t * n_envs + i` is step `t` of environment `i`.
#[derive(Debug, Clone, PartialEq)]
pub struct Rollout {
    /// Observations as the networks saw them (normalised if the model normalises).
    pub observations: Vec<f64>,
    /// Observations as the environments gave them.
    pub raw_observations: Vec<f64>,
    /// Actions as stored for training.
    pub actions: Vec<f64>,
    /// Training rewards (scaled, normalised, with the truncation bootstrap added).
    pub rewards: Vec<f64>,
    /// Whether the episode ended at this step (terminated or truncated).
    pub episode_ends: Vec<bool>,
    /// `V(s_t)` at collection time.
    pub values: Vec<f64>,
    /// `V` of each environment's observation after the last step.
    pub last_values: Vec<f64>,
    /// Number of environments.
    pub n_envs: usize,
}

/// Generalised advantage estimates and returns (advantage + value) for a rollout:
/// `delta_t = r_t + gamma V(s_{t+1}) (1 - end_t) - V(s_t)`,
/// `A_t = delta_t + gamma lambda (1 - end_t) A_{t+1}`.
pub fn gae(rollout: &Rollout, gamma: f64, lambda: f64) -> (Vec<f64>, Vec<f64>) {
    let n = rollout.n_envs;
    let len = rollout.rewards.len();
    let mut advantages = vec![0.0; len];
    let mut running = vec![0.0; n];
    for k in (0..len).rev() {
        let i = k % n;
        let next_value = if k + n < len {
            rollout.values[k + n]
        } else {
            rollout.last_values[i]
        };
        let continues = if rollout.episode_ends[k] { 0.0 } else { 1.0 };
        let delta = rollout.rewards[k] + gamma * next_value * continues - rollout.values[k];
        running[i] = delta + gamma * lambda * continues * running[i];
        advantages[k] = running[i];
    }
    let returns = advantages
        .iter()
        .zip(&rollout.values)
        .map(|(a, v)| a + v)
        .collect();
    (advantages, returns)
}

/// An episode that ended during a rollout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FinishedEpisode {
    /// Sum of its rewards times `reward_scale` (before reward normalisation).
    pub score: f64,
    /// Steps collected by this collector, over all its environments, when it ended.
    pub collector_steps: u64,
}

/// What a [`RolloutCollector`] needs to continue after a restart.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CollectorState {
    /// Each environment's snapshot.
    pub envs: Vec<serde_json::Value>,
    /// The observations the environments are in.
    pub observations: Vec<f64>,
    /// The running score of each environment's current episode.
    pub scores: Vec<f64>,
    /// The reward scaler's statistics.
    pub reward_scaler: Option<RewardScaler>,
    /// The action-noise generator.
    pub rng: RngState,
    /// Steps collected so far.
    pub steps: u64,
}

/// Runs the policy in a vectorised environment and records rollouts.
#[derive(Debug)]
pub struct RolloutCollector<E> {
    envs: VecEnv<E>,
    observations: Vec<f64>,
    scores: Vec<f64>,
    /// The first environment's last scaled reward (for progress displays).
    last_reward: f64,
    reward_scaler: Option<RewardScaler>,
    rng: ChaCha8Rng,
    steps: u64,
    settings: A2cSettings,
}

impl<E: Env> RolloutCollector<E> {
    /// A collector over `envs`, reset with `seed`; action noise is drawn from `rng`.
    pub fn new(mut envs: VecEnv<E>, seed: u64, rng: ChaCha8Rng, settings: A2cSettings) -> Self {
        let observations = envs.reset(seed);
        let n = envs.len();
        Self {
            envs,
            observations,
            scores: vec![0.0; n],
            last_reward: 0.0,
            reward_scaler: settings
                .normalize_rewards
                .then(|| RewardScaler::new(n, settings.gamma)),
            rng,
            steps: 0,
            settings,
        }
    }

    /// Steps collected so far, over all environments.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Everything needed to continue collecting exactly where this collector is, or `None`
    /// if an environment cannot be saved.
    pub fn state(&self) -> Option<CollectorState> {
        Some(CollectorState {
            envs: self.envs.snapshot()?,
            observations: self.observations.clone(),
            scores: self.scores.clone(),
            reward_scaler: self.reward_scaler.clone(),
            rng: RngState::of(&self.rng),
            steps: self.steps,
        })
    }

    /// Continues from a saved `state` (for the same number of environments).
    pub fn restore(&mut self, state: CollectorState) -> std::result::Result<(), String> {
        let n = self.envs.len();
        if state.scores.len() != n
            || state.observations.len() != n * self.envs.observation_size()
            || state.reward_scaler.is_some() != self.reward_scaler.is_some()
        {
            return Err("the saved collector does not match the config".into());
        }
        self.envs.restore(&state.envs)?;
        self.rng = state.rng.restore()?;
        self.observations = state.observations;
        self.scores = state.scores;
        self.reward_scaler = state.reward_scaler;
        self.steps = state.steps;
        Ok(())
    }

    /// The first environment's last reward (times `reward_scale`).
    pub fn last_reward(&self) -> f64 {
        self.last_reward
    }

    /// The first environment's score so far in its current episode.
    pub fn running_score(&self) -> f64 {
        self.scores[0]
    }

    /// The first environment's [`Env::status`].
    pub fn status(&self) -> Option<String> {
        self.envs.status()
    }

    /// Collects `settings.n_steps` steps of every environment with `model`, updating the
    /// model's observation statistics (if it normalises) with every observation it sees.
    pub fn collect(
        &mut self,
        model: &mut impl ActorCritic,
    ) -> Result<(Rollout, Vec<FinishedEpisode>)> {
        let n = self.envs.len();
        let s = self.settings;
        let capacity = s.n_steps * n;
        let mut rollout = Rollout {
            observations: Vec::with_capacity(capacity * self.envs.observation_size()),
            raw_observations: Vec::with_capacity(capacity * self.envs.observation_size()),
            actions: Vec::with_capacity(capacity),
            rewards: Vec::with_capacity(capacity),
            episode_ends: Vec::with_capacity(capacity),
            values: Vec::with_capacity(capacity),
            last_values: Vec::new(),
            n_envs: n,
        };
        let mut finished = Vec::new();
        let bound = model.action_bound();
        for _ in 0..s.n_steps {
            if let Some(stats) = model.observation_normalizer_mut() {
                stats.update(&self.observations);
            }
            let observations = model.normalized(&self.observations);
            let input = model.input_tensor(&observations)?;
            let (mean, variance, values) = model.policy_and_value(&input)?;
            let values = values_of(&values)?;
            let (mean, variance) = (values_of(&mean)?, values_of(&variance)?);
            let raw: Vec<f64> = mean
                .iter()
                .zip(&variance)
                .map(|(m, v)| m + v.sqrt() * self.rng.sample::<f64, _>(StandardNormal))
                .collect();
            if let Some(bad) = raw.iter().find(|a| !a.is_finite()) {
                return Err(NonFinite::error(format!("action ({bad})")));
            }
            let clipped: Vec<f64> = raw.iter().map(|a| a.clamp(-bound, bound)).collect();
            let step = self.envs.step(&clipped);

            let mut rewards: Vec<f64> = step.rewards.iter().map(|r| r * s.reward_scale).collect();
            let ends: Vec<bool> = (0..n)
                .map(|i| step.terminated[i] || step.truncated[i])
                .collect();
            self.last_reward = rewards[0];
            for i in 0..n {
                self.scores[i] += rewards[i];
                if ends[i] {
                    finished.push(FinishedEpisode {
                        score: self.scores[i],
                        collector_steps: self.steps + n as u64,
                    });
                    self.scores[i] = 0.0;
                }
            }
            if let Some(scaler) = &mut self.reward_scaler {
                scaler.scale(&mut rewards, &ends);
            }
            if !s.time_limit_is_terminal {
                self.bootstrap_truncations(model, &step, &mut rewards)?;
            }
            rollout.observations.extend(observations);
            rollout.raw_observations.extend(&self.observations);
            rollout
                .actions
                .extend(if s.store_clipped_action { clipped } else { raw });
            rollout.rewards.extend(rewards);
            rollout.episode_ends.extend(ends);
            rollout.values.extend(values);
            self.observations = step.observations;
            self.steps += n as u64;
        }
        rollout.last_values = values_of(&model.value(&model.prepare(&self.observations)?)?)?;
        Ok((rollout, finished))
    }

    /// Adds `gamma * V(final observation)` to the reward of every truncated (and not
    /// terminated) episode of `step`.
    fn bootstrap_truncations(
        &self,
        model: &impl ActorCritic,
        step: &crate::env::VecStep,
        rewards: &mut [f64],
    ) -> Result<()> {
        let truncated: Vec<usize> = (0..rewards.len())
            .filter(|&i| step.truncated[i] && !step.terminated[i])
            .collect();
        if truncated.is_empty() {
            return Ok(());
        }
        let finals: Vec<f64> = truncated
            .iter()
            .flat_map(|&i| step.final_observations[i].clone().unwrap_or_default())
            .collect();
        let values = values_of(&model.value(&model.prepare(&finals)?)?)?;
        for (&i, v) in truncated.iter().zip(values) {
            rewards[i] += self.settings.gamma * v;
        }
        Ok(())
    }
}

/// The gradients of the A2C loss on `rollout` with respect to `model`'s weights (in the order
/// of [`Gradients::of`]), and the two losses.
pub fn compute_gradients(
    model: &impl ActorCritic,
    rollout: &Rollout,
    settings: &A2cSettings,
) -> Result<(Gradients, Losses)> {
    let (grads, losses) = backward(model, rollout, settings)?;
    Ok((Gradients::of(model, &grads), losses))
}

/// The backward pass of the A2C loss on `rollout`, and the two losses.
fn backward(
    model: &impl ActorCritic,
    rollout: &Rollout,
    settings: &A2cSettings,
) -> Result<(GradStore, Losses)> {
    let (mut advantages, returns) = gae(rollout, settings.gamma, settings.gae_lambda);
    if settings.normalize_advantage && advantages.len() > 1 {
        let n = advantages.len() as f64;
        let mean = advantages.iter().sum::<f64>() / n;
        let std = (advantages.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / n).sqrt();
        advantages
            .iter_mut()
            .for_each(|a| *a = (*a - mean) / (std + 1e-8));
    }
    // The loss op sums over the batch; dividing by its size makes both terms means.
    let batch = advantages.len() as f64;
    let weights: Vec<f64> = advantages.iter().map(|a| a / batch).collect();

    let input = model.input_tensor(&rollout.observations)?;
    let (mean, variance, values) = model.policy_and_value(&input)?;
    let policy_loss = actor_loss(
        &mean,
        &variance,
        &rollout.actions,
        &weights,
        settings.entropy_coef / batch,
        settings.log_density,
    )?;
    let value_loss = critic_loss(&values, &returns)?;
    let losses = Losses {
        actor: finite_value(&policy_loss, "actor loss")?,
        critic: finite_value(&value_loss, "critic loss")?,
    };
    let total = (&policy_loss + value_loss.affine(settings.value_loss_coef, 0.0)?)?;
    Ok((total.backward()?, losses))
}

/// The A2C learner: the model and its optimisers. A trunk shared by the actor and the critic
/// is updated once per rollout, by the actor's optimiser, with the gradient of the combined
/// loss.
#[derive(Debug)]
pub struct A2cLearner<M = MlpActorCritic> {
    /// The actor-critic being trained.
    pub model: M,
    /// Its optimisers.
    pub optimizers: NetworkOptimizers,
    /// The learner's settings.
    pub settings: A2cSettings,
}

impl<M: ActorCritic> A2cLearner<M> {
    /// A learner for `model` as `config` says.
    pub fn new(model: M, config: &Config) -> Self {
        Self {
            optimizers: NetworkOptimizers::new(&model, config, TrunkUpdates::ActorOnly),
            settings: A2cSettings::from_config(config),
            model,
        }
    }

    /// One update on `rollout`.
    pub fn update(&mut self, rollout: &Rollout) -> Result<Losses> {
        let (grads, losses) = backward(&self.model, rollout, &self.settings)?;
        self.optimizers.apply(&self.optimizers.gradients(&grads))?;
        Ok(losses)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    fn rollout(rewards: Vec<f64>, ends: Vec<bool>, values: Vec<f64>, last: Vec<f64>) -> Rollout {
        let n = last.len();
        Rollout {
            observations: vec![],
            raw_observations: vec![],
            actions: vec![],
            rewards,
            episode_ends: ends,
            values,
            last_values: last,
            n_envs: n,
        }
    }

    /// Collects two steps of one Pendulum whose time limit is 2 and recomputes them by hand.
    fn truncated_rollout(time_limit_is_terminal: bool) -> (Rollout, Vec<f64>, f64) {
        use crate::env::{Pendulum, PendulumSettings, TimeLimit};
        use rand::{RngCore, SeedableRng};
        let config = Config::preset("a2c").unwrap();
        let make = || TimeLimit::new(Pendulum::new(PendulumSettings::default()), 2);
        let settings = A2cSettings {
            n_steps: 2,
            normalize_rewards: false,
            time_limit_is_terminal,
            ..A2cSettings::from_config(&config)
        };
        let mut model = crate::run::new_model(&make(), &config).unwrap();
        let rng = ChaCha8Rng::seed_from_u64(1);
        let mut collector = RolloutCollector::new(VecEnv::new(vec![make()]), 9, rng, settings);
        let (rollout, finished) = collector.collect(&mut model).unwrap();
        assert_eq!(finished.len(), 1);
        // Replay the same two steps on a twin environment.
        let mut twin = make();
        twin.reset(Some(ChaCha8Rng::seed_from_u64(9).next_u64()));
        let mut raw_rewards = vec![];
        let mut last = None;
        for t in 0..2 {
            let action = rollout.actions[t].clamp(-2.0, 2.0);
            let step = twin.step(&[action]);
            raw_rewards.push(step.reward);
            last = Some(step.observation);
        }
        let final_value = model
            .value(&model.prepare(&last.unwrap()).unwrap())
            .unwrap();
        let final_value = values_of(&final_value).unwrap()[0];
        assert!((finished[0].score - raw_rewards.iter().sum::<f64>()).abs() < 1e-12);
        (rollout, raw_rewards, final_value)
    }

    #[test]
    fn truncation_bootstraps_from_the_true_final_observation() {
        let (rollout, raw, final_value) = truncated_rollout(false);
        assert_eq!(rollout.episode_ends, vec![false, true]);
        assert_eq!(rollout.rewards[0], raw[0]);
        assert_abs_diff_eq!(
            rollout.rewards[1],
            raw[1] + 0.9 * final_value,
            epsilon = 1e-9
        );
    }

    #[test]
    fn the_book_quirk_never_bootstraps_at_the_time_limit() {
        let (rollout, raw, _) = truncated_rollout(true);
        assert_eq!(rollout.rewards, raw);
    }

    #[test]
    fn gae_with_lambda_one_is_the_discounted_n_step_return() {
        // One environment, three steps, no episode end: returns are discounted sums
        // bootstrapped from the last value.
        let r = rollout(
            vec![1.0, 2.0, 3.0],
            vec![false; 3],
            vec![0.5, 0.25, 0.125],
            vec![10.0],
        );
        let (adv, ret) = gae(&r, 0.9, 1.0);
        let g2 = 3.0 + 0.9 * 10.0;
        let g1 = 2.0 + 0.9 * g2;
        let g0 = 1.0 + 0.9 * g1;
        for (got, want) in ret.iter().zip([g0, g1, g2]) {
            assert_abs_diff_eq!(*got, want, epsilon = 1e-12);
        }
        assert_abs_diff_eq!(adv[0], g0 - 0.5, epsilon = 1e-12);
    }

    #[test]
    fn gae_with_lambda_zero_is_the_one_step_td_error_and_stops_at_episode_ends() {
        let r = rollout(
            vec![1.0, 2.0],
            vec![true, false],
            vec![0.5, 0.25],
            vec![4.0],
        );
        let (adv, _) = gae(&r, 0.9, 0.0);
        assert_abs_diff_eq!(adv[0], 1.0 - 0.5, epsilon = 1e-12);
        assert_abs_diff_eq!(adv[1], 2.0 + 0.9 * 4.0 - 0.25, epsilon = 1e-12);
        // With lambda 0.5 the first advantage still does not see past the episode end.
        let (adv, _) = gae(&r, 0.9, 0.5);
        assert_abs_diff_eq!(adv[0], 0.5, epsilon = 1e-12);
    }

    #[test]
    fn gae_keeps_environments_apart() {
        // Two environments interleaved step-major: env 0 gets rewards 1, 1; env 1 gets 0, 0.
        let r = rollout(
            vec![1.0, 0.0, 1.0, 0.0],
            vec![false; 4],
            vec![0.0; 4],
            vec![0.0, 0.0],
        );
        let (_, ret) = gae(&r, 0.5, 1.0);
        assert_eq!(ret, vec![1.5, 0.0, 1.0, 0.0]);
    }
}
