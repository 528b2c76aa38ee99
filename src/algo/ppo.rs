//! Proximal policy optimisation (PPO, clipped objective).
//!
//! The rollout is collected exactly as A2C's (step 1 of [`crate::algo::a2c`]: the same
//! collector, reward scaling and truncation bootstrap) and its advantages and returns come
//! from the same GAE (the advantages, with `group_baseline`, less the same baseline). The
//! update differs: instead of one gradient step, `ppo_epochs` passes over the rollout, each
//! in minibatches of `minibatch_size` transitions drawn without replacement in a shuffled
//! order, each minibatch one optimiser step on
//! `policy_loss + value_loss_coef * value_loss`, where
//!
//! - `policy_loss` is the clipped surrogate of [`crate::policy::clipped`] with the
//!   log-probabilities of the collecting policy as `old` (so the policy cannot move far from
//!   it however many steps are taken), and the entropy bonus;
//! - `value_loss` is `mean((V - return)^2)`, or with `clip_range_vf` the clipped value loss
//!   around the values at collection time.
//!
//! With `normalize_advantage` the advantages are standardised within each minibatch (as
//! Stable-Baselines3 does). The global gradient norm of each step is clipped to
//! `max_grad_norm`.

use crate::algo::a2c::A2cSettings;
use crate::algo::rollout::{gae, subtract_group_baseline, Rollout};
use crate::algo::shared::{
    finite_value, mean_entropy, Losses, NetworkOptimizers, OptimizationSettings, TrunkUpdates,
};
use crate::cluster::{standardize, Cluster};
use crate::policy::{
    clipped_surrogate_loss, clipped_value_loss, critic_loss, log_probs, values_of, ActorCritic,
    MlpActorCritic, Surrogate,
};
use candle_core::{Result, Tensor};
use rand::seq::SliceRandom;
use rand::Rng;

/// The settings of the PPO learner (see [`crate::config::Config`] for each key).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PpoSettings {
    /// What PPO shares with A2C: discount, GAE, loss weights, rollout and reward settings.
    pub rollout: A2cSettings,
    /// Passes over each rollout.
    pub epochs: usize,
    /// Transitions per minibatch (the last of an epoch may be smaller; one larger than the
    /// rollout is the whole rollout).
    pub minibatch_size: usize,
    /// How far the probability ratio may move from 1 before the objective stops rewarding it.
    pub clip_range: f64,
    /// How far the value may move from its value at collection time in the clipped value
    /// loss; none: the plain squared error.
    pub clip_range_vf: Option<f64>,
}

/// The PPO learner: the model, its optimisers and the settings. A trunk shared by the actor
/// and the critic is updated by the actor's optimiser, with the gradient of the combined loss
/// (as A2C's).
#[derive(Debug)]
pub struct PpoLearner<M = MlpActorCritic> {
    /// The actor-critic being trained.
    pub model: M,
    /// Its optimisers.
    pub optimizers: NetworkOptimizers,
    /// The learner's settings.
    pub settings: PpoSettings,
    /// The ranks whose minibatches each step averages over (this process alone by default):
    /// minibatch `k` of an update is every rank's minibatch `k` together.
    pub cluster: Cluster,
}

impl<M: ActorCritic> PpoLearner<M> {
    /// A learner for `model` with `settings` and optimisers with `optimization`.
    pub fn new(model: M, settings: PpoSettings, optimization: &OptimizationSettings) -> Self {
        Self {
            optimizers: NetworkOptimizers::new(&model, optimization, TrunkUpdates::ActorOnly),
            settings,
            model,
            cluster: Cluster::single(),
        }
    }

    /// `epochs` passes of minibatch steps over `rollout`, the minibatches drawn with `rng`;
    /// returns the losses of the last step.
    pub fn update(&mut self, rollout: &Rollout, rng: &mut impl Rng) -> Result<Losses> {
        let s = self.settings;
        let (mut advantages, returns) = gae(rollout, s.rollout.gamma, s.rollout.gae_lambda);
        if s.rollout.group_baseline {
            subtract_group_baseline(&mut advantages, rollout.n_envs, &self.cluster);
        }
        let rows = advantages.len();
        let obs_size = rollout.observations.len() / rows;
        let act_size = rollout.actions.len() / rows;
        // The collecting policy's log-probabilities: the weights have not moved since the
        // rollout was collected, and the observations are stored as the networks saw them.
        let input = self.model.input_tensor(&rollout.observations)?;
        let (mean, variance) = self.model.policy(&input)?;
        let (mean, variance) = (values_of(&mean)?, values_of(&variance)?);
        let kind = s.rollout.log_density;
        let old_log_probs = log_probs(&mean, &variance, &rollout.actions, rows, kind);
        let mut order: Vec<usize> = (0..rows).collect();
        let mut losses = Losses::default();
        for _ in 0..s.epochs {
            order.shuffle(rng);
            for batch in order.chunks(s.minibatch_size.max(1)) {
                let pick = |xs: &[f64], width: usize| -> Vec<f64> {
                    batch
                        .iter()
                        .flat_map(|&i| xs[i * width..(i + 1) * width].iter().copied())
                        .collect()
                };
                let minibatch = Minibatch {
                    observations: pick(&rollout.observations, obs_size),
                    actions: pick(&rollout.actions, act_size),
                    advantages: pick(&advantages, 1),
                    returns: pick(&returns, 1),
                    old_log_probs: pick(&old_log_probs, 1),
                    old_values: pick(&rollout.values, 1),
                };
                losses = self.step(&minibatch)?;
            }
        }
        Ok(losses)
    }

    /// One optimiser step on one minibatch.
    fn step(&mut self, batch: &Minibatch) -> Result<Losses> {
        let s = self.settings;
        let n = batch.advantages.len() as f64;
        let mut advantages = batch.advantages.clone();
        if s.rollout.normalize_advantage {
            // Over this minibatch of every rank.
            standardize(&mut advantages, &self.cluster);
        }
        // The loss op sums over the minibatch; dividing by its size makes both terms means.
        let weights: Vec<f64> = advantages.iter().map(|a| a / n).collect();
        let input = self.model.input_tensor(&batch.observations)?;
        let (mean, variance, values) = self.model.policy_and_value(&input)?;
        let terms = Surrogate {
            actions: &batch.actions,
            old_log_probs: &batch.old_log_probs,
            advantages: &weights,
            clip_range: s.clip_range,
            entropy_coef: s.rollout.entropy_coef / n,
            kind: s.rollout.log_density,
        };
        let policy_loss = clipped_surrogate_loss(&mean, &variance, &terms)?;
        let value_loss = match s.clip_range_vf {
            Some(clip) => clipped_value_loss(&values, &batch.returns, &batch.old_values, clip)?,
            None => critic_loss(&values, &batch.returns)?,
        };
        let actor = finite_value(&policy_loss, "actor loss")?;
        let critic = finite_value(&value_loss, "critic loss")?;
        let entropy = mean_entropy(&values_of(&variance)?, self.model.action_size());
        let total: Tensor = (&policy_loss + value_loss.affine(s.rollout.value_loss_coef, 0.0)?)?;
        let grads = total.backward()?;
        let gradients = self.optimizers.gradients(&grads).averaged(&self.cluster)?;
        let grad_norm = self.optimizers.apply(&gradients)?;
        Ok(Losses {
            actor,
            critic,
            entropy: Some(entropy),
            grad_norm,
        })
    }
}

/// The rows of one minibatch, each field row after row.
struct Minibatch {
    observations: Vec<f64>,
    actions: Vec<f64>,
    advantages: Vec<f64>,
    returns: Vec<f64>,
    old_log_probs: Vec<f64>,
    old_values: Vec<f64>,
}
