//! Synchronous advantage actor-critic (A2C).
//!
//! Each update reads top to bottom:
//!
//! 1. **Collect** a rollout ([`crate::run::drive::RolloutCollector`]): `n_steps` steps of `n_envs` environments with the current policy
//!    (actions sampled from the Gaussian, clipped to the bounds for the environment). Rewards
//!    are multiplied by `reward_scale` and, with `normalize_rewards`, divided by the running
//!    standard deviation of the discounted return. Where an episode was *truncated* (not
//!    terminated), the reward gets `gamma * V(final observation)` added, which is exactly
//!    bootstrapping there (unless `time_limit_is_terminal`, the book's quirk).
//! 2. **Estimate advantages** with GAE(`gae_lambda`) from the values seen during collection
//!    and the value of the state after the rollout; `gae_lambda = 1` gives n-step returns.
//!    Returns are advantages plus values. With `group_baseline` each advantage loses the
//!    mean of the other environments' at the same step (the environments started alike:
//!    [`crate::algo::rollout::subtract_group_baseline`]); the returns keep GAE's. With
//!    `normalize_advantage` the advantages of the rollout are then standardised.
//! 3. **Update** both networks with one gradient step on
//!    `policy_loss + value_loss_coef * value_loss`, where `policy_loss = -mean(log_prob *
//!    advantage) - entropy_coef * mean(entropy)` and `value_loss = mean((V - return)^2)`; the
//!    global gradient norm is clipped to `max_grad_norm`.
//!
//! The gradient computation is separate from its application, so A3C's workers can compute
//! gradients on their own copy of the model and apply them to shared parameters.

use crate::algo::rollout::{gae, subtract_group_baseline, Rollout};
use crate::algo::shared::{
    finite_value, mean_entropy, Gradients, Losses, NetworkOptimizers, OptimizationSettings,
    TrunkUpdates,
};
use crate::cluster::{standardize, Cluster};
use crate::policy::{actor_loss, critic_loss, values_of, ActorCritic, LogDensity, MlpActorCritic};
use candle_core::{backprop::GradStore, Result};

/// The settings of the A2C learner and its rollout collector (see [`crate::config::Config`]
/// for each key).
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
    /// Standardise advantages per rollout.
    pub normalize_advantage: bool,
    /// Start every environment alike and subtract from each advantage the mean of the other
    /// environments' at the same step ([`subtract_group_baseline`]).
    pub group_baseline: bool,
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
    /// gSDE only: steps of each environment between fresh exploration matrices (0: one per
    /// rollout).
    pub sde_sample_freq: usize,
}

/// The gradients of the A2C loss on `rollout` with respect to `model`'s weights (in the order
/// of [`Gradients::of`]), and the two losses.
pub fn compute_gradients(
    model: &impl ActorCritic,
    rollout: &Rollout,
    settings: &A2cSettings,
) -> Result<(Gradients, Losses)> {
    compute_gradients_across(model, rollout, settings, &Cluster::single())
}

/// The gradients an update of a data-parallel run applies: those of the A2C loss over every
/// rank's rollout in `cluster` (this rank's is `rollout`), the same on every rank; and this
/// rank's two losses.
pub fn compute_gradients_across(
    model: &impl ActorCritic,
    rollout: &Rollout,
    settings: &A2cSettings,
    cluster: &Cluster,
) -> Result<(Gradients, Losses)> {
    let (grads, losses) = backward(model, rollout, settings, cluster)?;
    Ok((Gradients::of(model, &grads).averaged(cluster)?, losses))
}

/// The backward pass of the A2C loss on `rollout`, and the two losses; the advantages are
/// standardised with the statistics of every rank's rollout in `cluster`.
fn backward(
    model: &impl ActorCritic,
    rollout: &Rollout,
    settings: &A2cSettings,
    cluster: &Cluster,
) -> Result<(GradStore, Losses)> {
    let (mut advantages, returns) = gae(rollout, settings.gamma, settings.gae_lambda);
    if settings.group_baseline {
        subtract_group_baseline(&mut advantages, rollout.n_envs, cluster);
    }
    if settings.normalize_advantage {
        standardize(&mut advantages, cluster);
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
        entropy: Some(mean_entropy(&values_of(&variance)?, model.action_size())),
        grad_norm: None,
    };
    let total = (&policy_loss + value_loss.affine(settings.value_loss_coef, 0.0)?)?;
    Ok((total.backward()?, losses))
}

/// The A2C learner: the model and its optimisers. A trunk shared by the actor and the critic
/// is updated once per rollout, by the actor's optimiser, with the gradient of the combined
/// loss. In a data-parallel run each rank's learner averages its gradients with the others'
/// (see [`crate::cluster`]).
#[derive(Debug)]
pub struct A2cLearner<M = MlpActorCritic> {
    /// The actor-critic being trained.
    pub model: M,
    /// Its optimisers.
    pub optimizers: NetworkOptimizers,
    /// The learner's settings.
    pub settings: A2cSettings,
    /// The ranks whose rollouts each update averages over (this process alone by default).
    pub cluster: Cluster,
}

impl<M: ActorCritic> A2cLearner<M> {
    /// A learner for `model` with `settings` and optimisers with `optimization`.
    pub fn new(model: M, settings: A2cSettings, optimization: &OptimizationSettings) -> Self {
        Self {
            optimizers: NetworkOptimizers::new(&model, optimization, TrunkUpdates::ActorOnly),
            settings,
            model,
            cluster: Cluster::single(),
        }
    }

    /// One update on `rollout` (with every rank's, in a data-parallel run).
    pub fn update(&mut self, rollout: &Rollout) -> Result<Losses> {
        let (grads, losses) = backward(&self.model, rollout, &self.settings, &self.cluster)?;
        let gradients = self.optimizers.gradients(&grads).averaged(&self.cluster)?;
        let grad_norm = self.optimizers.apply(&gradients)?;
        Ok(Losses {
            grad_norm,
            ..losses
        })
    }
}
