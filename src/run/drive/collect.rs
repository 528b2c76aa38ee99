//! Rollout collection: the policy acting in a vectorised environment for `n_steps` steps, the
//! rewards scaled (and normalised), truncated episodes bootstrapped, and the finished
//! episodes reported (see step 1 of [`crate::algo::a2c`]).

use crate::algo::{A2cSettings, Rollout};
use crate::cluster::Cluster;
use crate::env::{environment_seeds, VecStep, VectorEnv};
use crate::error::EnvironmentFailure;
use crate::nn::{NonFinite, RewardScaler};
use crate::policy::{sample_gaussian, state_dependent_sample, values_of, ActorCritic};
use crate::rng::RngState;
use candle_core::Result;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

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
    /// gSDE's standard normal draws of the environments' exploration matrices (empty without
    /// gSDE, or before the first draw).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub exploration_draws: Vec<f64>,
}

/// Runs the policy in a vectorised environment and records rollouts.
#[derive(Debug)]
pub struct RolloutCollector<V> {
    envs: V,
    observations: Vec<f64>,
    scores: Vec<f64>,
    /// The first environment's last scaled reward (for progress displays).
    last_reward: f64,
    reward_scaler: Option<RewardScaler>,
    rng: ChaCha8Rng,
    steps: u64,
    /// gSDE's exploration matrices, as standard normal draws (see [`state_dependent_sample`]).
    exploration_draws: Vec<f64>,
    settings: A2cSettings,
    /// The ranks whose observation and reward statistics are shared (this process alone
    /// unless the run is data-parallel).
    cluster: Cluster,
}

impl<V: VectorEnv> RolloutCollector<V> {
    /// A collector over `envs`, reset with `seed`; action noise is drawn from `rng`.
    pub fn new(envs: V, seed: u64, rng: ChaCha8Rng, settings: A2cSettings) -> Self {
        Self::for_rank(envs, seed, rng, settings, Cluster::single())
    }

    /// The collector of this process's rank in `cluster`: its environments are the rank's
    /// share of all ranks' (rank `r` of `K`, with `n` each, has environments `r n` to
    /// `r n + n - 1` of the `K n` that `seed` resets), and the observation and reward
    /// statistics are every rank's together. With the settings' `group_baseline` every
    /// environment of every rank is reset with the first of those seeds, so that they start
    /// alike (and, where their episodes have one length, play the same days).
    pub fn for_rank(
        mut envs: V,
        seed: u64,
        rng: ChaCha8Rng,
        settings: A2cSettings,
        cluster: Cluster,
    ) -> Self {
        let n = envs.len();
        let seeds = match settings.group_baseline {
            true => vec![environment_seeds(seed, 0, 1)[0]; n],
            false => environment_seeds(seed, cluster.rank() * n, n),
        };
        let observations = envs.reset_with(&seeds);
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
            exploration_draws: Vec::new(),
            settings,
            cluster,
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
            exploration_draws: self.exploration_draws.clone(),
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
        self.exploration_draws = state.exploration_draws;
        Ok(())
    }

    /// [`Self::state`] without the environments, their observations and their episodes'
    /// scores: what a later run on fresh environments continues from ([`Self::carry_on`]).
    pub fn carried_state(&self) -> CollectorState {
        CollectorState {
            envs: Vec::new(),
            observations: Vec::new(),
            scores: Vec::new(),
            reward_scaler: self.reward_scaler.clone(),
            rng: RngState::of(&self.rng),
            steps: self.steps,
            exploration_draws: self.exploration_draws.clone(),
        }
    }

    /// Continues the step count, the action-noise generator, gSDE's exploration draws and
    /// the reward statistics of `state` ([`Self::carried_state`]) on this collector's freshly
    /// reset environments, whose discounted returns start at zero.
    pub fn carry_on(&mut self, state: CollectorState) -> std::result::Result<(), String> {
        if state.reward_scaler.is_some() != self.reward_scaler.is_some() {
            return Err("the carried reward statistics do not match the config".into());
        }
        let n = self.envs.len();
        self.reward_scaler = state.reward_scaler.map(|scaler| RewardScaler {
            running: vec![0.0; n],
            ..scaler
        });
        self.rng = state.rng.restore()?;
        self.steps = state.steps;
        self.exploration_draws = state.exploration_draws;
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

    /// The first environment's [`crate::env::Env::status`].
    pub fn status(&self) -> Option<String> {
        self.envs.status()
    }

    /// The first environment's [`crate::env::Env::metrics`].
    pub fn metrics(&self) -> Vec<(&'static str, f64)> {
        self.envs.metrics()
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
        for t in 0..s.n_steps {
            if let Some(stats) = model.observation_normalizer_mut() {
                stats.update_across(&self.observations, &self.cluster);
            }
            let observations = model.normalized(&self.observations);
            let input = model.input_tensor(&observations)?;
            let (mean, variance, values, basis) = model.policy_value_and_basis(&input)?;
            let values = values_of(&values)?;
            let raw = match basis {
                None => sample_gaussian(&values_of(&mean)?, &values_of(&variance)?, &mut self.rng),
                Some((latent, std)) => {
                    let (latent, std) = (values_of(&latent)?, values_of(&std)?);
                    self.draw_exploration_matrices(t, n * std.len());
                    let draws = &self.exploration_draws;
                    let actions = model.action_size();
                    state_dependent_sample(&values_of(&mean)?, &latent, &std, draws, actions)
                }
            };
            if let Some(bad) = raw.iter().find(|a| !a.is_finite()) {
                return Err(NonFinite::error(format!("action ({bad})")));
            }
            let clipped: Vec<f64> = raw.iter().map(|a| a.clamp(-bound, bound)).collect();
            let step = self
                .envs
                .step(&clipped)
                .map_err(EnvironmentFailure::error)?;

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
                scaler.scale_across(&mut rewards, &ends, &self.cluster);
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

    /// gSDE: draws every environment's exploration matrix afresh (`len` standard normal
    /// draws in all) at step `t` of a rollout when one is due: at the first step of the run,
    /// then every `sde_sample_freq` steps of each environment (0: at each rollout's first).
    fn draw_exploration_matrices(&mut self, t: usize, len: usize) {
        let step = self.steps / self.envs.len() as u64;
        let due = match self.settings.sde_sample_freq as u64 {
            0 => t == 0,
            every => step.is_multiple_of(every),
        };
        if due || self.exploration_draws.len() != len {
            self.exploration_draws = (0..len)
                .map(|_| self.rng.sample::<f64, _>(StandardNormal))
                .collect();
        }
    }

    /// Adds `gamma * V(final observation)` to the reward of every truncated (and not
    /// terminated) episode of `step`.
    fn bootstrap_truncations(
        &self,
        model: &impl ActorCritic,
        step: &VecStep,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::env::{Env, VecEnv};
    use approx::assert_abs_diff_eq;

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
            ..config.a2c_settings()
        };
        let mut model = crate::run::pendulum::new_model(&make(), &config).unwrap();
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
            raw[1] + Config::preset("a2c").unwrap().learner.gamma * final_value,
            epsilon = 1e-9
        );
    }

    #[test]
    fn gsde_draws_fresh_exploration_matrices_every_sde_sample_freq_steps() {
        use crate::env::{Pendulum, PendulumSettings, TimeLimit};
        use crate::policy::Spread;
        use rand::SeedableRng;
        let mut config = Config::preset("a2c").unwrap();
        let network = &mut config.control_mut().unwrap().network;
        network.policy_spread = Spread::StateDependent;
        network.log_std_init = -1.0;
        let make = || TimeLimit::new(Pendulum::new(PendulumSettings::default()), 200);
        let settings = A2cSettings {
            n_steps: 6,
            sde_sample_freq: 4,
            ..config.a2c_settings()
        };
        let mut model = crate::run::pendulum::new_model(&make(), &config).unwrap();
        let rng = ChaCha8Rng::seed_from_u64(1);
        let envs = VecEnv::new(vec![make(), make()]);
        let mut collector = RolloutCollector::new(envs, 9, rng, settings);
        let mut actions_with_last_matrices = |collector: &mut RolloutCollector<_>| {
            let (rollout, _) = collector.collect(&mut model).unwrap();
            let draws = collector.state().unwrap().exploration_draws;
            (0..6)
                .map(|t| {
                    // Step t's two environments, replayed with the matrices drawn last.
                    let input = model
                        .input_tensor(&rollout.observations[t * 6..(t + 1) * 6])
                        .unwrap();
                    let (mean, _, _, basis) = model.policy_value_and_basis(&input).unwrap();
                    let (latent, std) = basis.unwrap();
                    let values = |x: &candle_core::Tensor| values_of(x).unwrap();
                    let replayed = state_dependent_sample(
                        &values(&mean),
                        &values(&latent),
                        &values(&std),
                        &draws,
                        1,
                    );
                    let actual = &rollout.actions[t * 2..(t + 1) * 2];
                    replayed
                        .iter()
                        .zip(actual)
                        .all(|(r, a)| (r - a).abs() < 1e-9)
                })
                .collect::<Vec<bool>>()
        };
        // Draws at steps 0 and 4 of each environment, then 8 (the second rollout's third).
        let first = actions_with_last_matrices(&mut collector);
        assert_eq!(first, [false, false, false, false, true, true]);
        let second = actions_with_last_matrices(&mut collector);
        assert_eq!(second, [false, false, true, true, true, true]);
    }

    #[test]
    fn the_book_quirk_never_bootstraps_at_the_time_limit() {
        let (rollout, raw, _) = truncated_rollout(true);
        assert_eq!(rollout.rewards, raw);
    }

    /// The first observations of three Pendulum environments reset by a collector whose
    /// settings have `group_baseline` as given.
    fn first_observations(group_baseline: bool) -> Vec<f64> {
        use crate::env::{Pendulum, PendulumSettings, TimeLimit};
        use rand::SeedableRng;
        let config = Config::preset("a2c").unwrap();
        let settings = A2cSettings {
            group_baseline,
            ..config.a2c_settings()
        };
        let make = || TimeLimit::new(Pendulum::new(PendulumSettings::default()), 200);
        let envs = VecEnv::new(vec![make(), make(), make()]);
        let rng = ChaCha8Rng::seed_from_u64(1);
        RolloutCollector::new(envs, 9, rng, settings).observations
    }

    #[test]
    fn a_group_baseline_starts_every_environment_alike() {
        let alike = first_observations(true);
        assert_eq!(alike[0..3], alike[3..6]);
        assert_eq!(alike[0..3], alike[6..9]);
        // With the first of the usual seeds: environment 0 starts as it would anyway.
        let usual = first_observations(false);
        assert_eq!(alike[0..3], usual[0..3]);
        assert_ne!(usual[0..3], usual[3..6]);
    }
}
