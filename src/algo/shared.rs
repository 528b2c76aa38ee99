//! What every learner shares: the losses it reports, the gradients of both networks, and the
//! two optimisers that apply them.

use crate::cluster::Cluster;
use crate::nn::{global_norm, NonFinite, Optimizer, OptimizerSettings, OptimizerState};
use crate::policy::ActorCritic;
use candle_core::{backprop::GradStore, DType, Result, Tensor, Var};
use serde::{Deserialize, Serialize};

/// How the learning rates change over a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LrSchedule {
    /// The configured rates throughout.
    #[default]
    Constant,
    /// Linearly from the configured rates down to zero at the run's step limit.
    Linear,
}

/// The settings of the two optimisers ([`NetworkOptimizers`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OptimizationSettings {
    /// The actor's optimiser (its learning rate is the schedule's starting rate).
    pub actor: OptimizerSettings,
    /// The critic's optimiser.
    pub critic: OptimizerSettings,
    /// How both learning rates change over the run.
    pub lr_schedule: LrSchedule,
    /// Largest global gradient norm of an update; 0 turns clipping off.
    pub max_grad_norm: f64,
}

/// The losses of one update, and what else it measured on the way.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Losses {
    /// The actor's loss.
    pub actor: f64,
    /// The critic's loss.
    pub critic: f64,
    /// The policy's mean entropy over the batch (sum over action coordinates), where the
    /// learner computes it (A2C, PPO: its last minibatch).
    pub entropy: Option<f64>,
    /// The global gradient norm before clipping, where clipping is on (it is measured then).
    pub grad_norm: Option<f64>,
}

/// The mean over rows of the entropy of the Gaussians with these variances (row after row,
/// `per_row` coordinates each, summed within a row).
pub(crate) fn mean_entropy(variances: &[f64], per_row: usize) -> f64 {
    let rows = (variances.len() / per_row.max(1)).max(1);
    let total: f64 = variances.iter().map(|&v| crate::policy::entropy(v).0).sum();
    total / rows as f64
}

/// The value of the scalar `loss`, or a [`NonFinite`] error if it is NaN or infinite.
pub(crate) fn finite_value(loss: &Tensor, what: &str) -> Result<f64> {
    finite_number(loss.to_dtype(DType::F64)?.to_scalar::<f64>()?, what)
}

/// `value`, or a [`NonFinite`] error naming `what` if it is NaN or infinite.
pub(crate) fn finite_number(value: f64, what: &str) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(NonFinite::error(format!("{what} ({value})")))
    }
}

/// Gradients for the two optimisers, one entry per variable each updates (in the order of
/// [`NetworkOptimizers`]'s variable lists).
#[derive(Debug, Clone)]
pub struct Gradients {
    /// The actor's gradients.
    pub actor: Vec<Option<Tensor>>,
    /// The critic's gradients.
    pub critic: Vec<Option<Tensor>>,
}

impl Gradients {
    /// The gradients in `grads` of `model`'s variables in the order of the optimisers that
    /// [`NetworkOptimizers::new`] makes for it with [`TrunkUpdates::ActorOnly`] (for a model
    /// other than the one the optimisers update: A3C's workers).
    pub fn of(model: &impl ActorCritic, grads: &GradStore) -> Self {
        let pick = |vars: Vec<(String, Var)>| -> Vec<Option<Tensor>> {
            vars.iter()
                .map(|(_, v)| grads.get(v.as_tensor()).cloned())
                .collect()
        };
        Self {
            actor: pick(actor_side(model)),
            critic: pick(model.critic_named_vars()),
        }
    }
}

impl Gradients {
    /// The mean over the ranks of `cluster` of every rank's gradients, the same on every rank
    /// (these gradients themselves on one process): one sum of all of them, flattened into one
    /// buffer, then a division by the number of ranks. Every rank's loss is a mean over its
    /// own rollout, all of one size, so the mean of the gradients is the gradient of the mean
    /// loss over every rank's rollout.
    pub fn averaged(self, cluster: &Cluster) -> Result<Self> {
        if !cluster.is_distributed() {
            return Ok(self);
        }
        let present = || self.actor.iter().chain(&self.critic).flatten();
        let mut flat: Vec<f32> = Vec::new();
        for g in present() {
            flat.extend(g.flatten_all()?.to_dtype(DType::F32)?.to_vec1::<f32>()?);
        }
        cluster.sum_f32(&mut flat);
        let ranks = cluster.size() as f32;
        let mut offset = 0;
        let mut mean_of = |g: &Tensor| -> Result<Tensor> {
            let n = g.elem_count();
            let mean: Vec<f32> = flat[offset..offset + n].iter().map(|x| x / ranks).collect();
            offset += n;
            Tensor::from_vec(mean, g.shape(), g.device())?.to_dtype(g.dtype())
        };
        let mut average = |side: &[Option<Tensor>]| -> Result<Vec<Option<Tensor>>> {
            side.iter()
                .map(|g| g.as_ref().map(&mut mean_of).transpose())
                .collect()
        };
        Ok(Self {
            actor: average(&self.actor)?,
            critic: average(&self.critic)?,
        })
    }
}

/// What the actor's optimiser updates: the trunk's variables, then the actor's own.
fn actor_side(model: &impl ActorCritic) -> Vec<(String, Var)> {
    let mut vars = model.trunk_named_vars();
    vars.extend(model.actor_named_vars());
    vars
}

/// Which optimisers update a trunk that the actor and the critic share.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrunkUpdates {
    /// Both, each with the gradient of its own loss (the book: two Keras models over the same
    /// layers, each fitted with its own optimiser).
    Both,
    /// The actor's, with the gradient of the combined loss (A2C's single update).
    ActorOnly,
}

/// The optimisers of the actor and of the critic, updated together.
#[derive(Debug)]
pub struct NetworkOptimizers {
    actor: Optimizer,
    critic: Optimizer,
    base_rates: (f64, f64),
    schedule: LrSchedule,
    max_grad_norm: f64,
}

impl NetworkOptimizers {
    /// Optimisers for `model`'s actor and critic with `settings`; `trunk` says which of them
    /// also update the variables the two share (the trunk's come first in their lists).
    pub fn new(
        model: &impl ActorCritic,
        settings: &OptimizationSettings,
        trunk: TrunkUpdates,
    ) -> Self {
        let actor = actor_side(model);
        let mut critic = match trunk {
            TrunkUpdates::Both => model.trunk_named_vars(),
            TrunkUpdates::ActorOnly => Vec::new(),
        };
        critic.extend(model.critic_named_vars());
        Self {
            actor: Optimizer::named(actor, settings.actor),
            critic: Optimizer::named(critic, settings.critic),
            base_rates: (settings.actor.lr, settings.critic.lr),
            schedule: settings.lr_schedule,
            max_grad_norm: settings.max_grad_norm,
        }
    }

    /// The optimisers' states, actor first (for resuming).
    pub fn states(&self) -> Vec<OptimizerState> {
        vec![self.actor.state(), self.critic.state()]
    }

    /// Restores states saved by [`NetworkOptimizers::states`].
    pub fn restore(&mut self, states: Vec<OptimizerState>) -> std::result::Result<(), String> {
        let [actor, critic]: [OptimizerState; 2] = states
            .try_into()
            .map_err(|_| "expected the states of two optimisers".to_string())?;
        self.actor.restore(actor)?;
        self.critic.restore(critic)
    }

    /// Sets the learning rates for a run that is `progress` (0 to 1) of the way through.
    pub fn set_progress(&mut self, progress: f64) {
        let factor = match self.schedule {
            LrSchedule::Constant => 1.0,
            LrSchedule::Linear => (1.0 - progress).max(0.0),
        };
        self.actor.set_learning_rate(self.base_rates.0 * factor);
        self.critic.set_learning_rate(self.base_rates.1 * factor);
    }

    /// The gradients in `grads` of the variables these optimisers update.
    pub fn gradients(&self, grads: &GradStore) -> Gradients {
        Gradients {
            actor: self.actor.gradients(grads),
            critic: self.critic.gradients(grads),
        }
    }

    /// Applies the actor's gradients in `grads` to the actor's variables only, scaled down to
    /// the norm limit when one is set.
    pub fn apply_actor(&mut self, grads: &GradStore) -> Result<()> {
        let gradients = self.actor.gradients(grads);
        self.apply_actor_gradients(&gradients)
    }

    /// [`apply_actor`](Self::apply_actor) of gradients given in the order of the actor's
    /// variables (the trunk's first; [`Gradients::actor`]).
    pub fn apply_actor_gradients(&mut self, gradients: &[Option<Tensor>]) -> Result<()> {
        let (scale, _) = self.clip_scale(gradients)?;
        self.actor.apply(gradients, scale)
    }

    /// Applies the critic's gradients in `grads` to the critic's variables only, scaled down
    /// to the norm limit when one is set.
    pub fn apply_critic(&mut self, grads: &GradStore) -> Result<()> {
        let gradients = self.critic.gradients(grads);
        self.apply_critic_gradients(&gradients)
    }

    /// [`apply_critic`](Self::apply_critic) of gradients given in the order of the critic's
    /// variables (the trunk's first where the critic updates it; [`Gradients::critic`]).
    pub fn apply_critic_gradients(&mut self, gradients: &[Option<Tensor>]) -> Result<()> {
        let (scale, _) = self.clip_scale(gradients)?;
        self.critic.apply(gradients, scale)
    }

    /// The factor that brings `gradients` down to the global norm limit (1 when within it, or
    /// when there is no limit), and their norm where a limit made it be measured.
    fn clip_scale(&self, gradients: &[Option<Tensor>]) -> Result<(f64, Option<f64>)> {
        if self.max_grad_norm > 0.0 {
            let norm = global_norm(gradients)?;
            let scale = if norm > self.max_grad_norm {
                self.max_grad_norm / norm
            } else {
                1.0
            };
            return Ok((scale, Some(norm)));
        }
        Ok((1.0, None))
    }

    /// Applies `gradients`, scaled down to the global norm limit when one is set; returns
    /// their global norm before clipping where the limit measured it.
    pub fn apply(&mut self, gradients: &Gradients) -> Result<Option<f64>> {
        let all: Vec<Option<Tensor>> = gradients
            .actor
            .iter()
            .chain(&gradients.critic)
            .cloned()
            .collect();
        let (scale, norm) = self.clip_scale(&all)?;
        self.actor.apply(&gradients.actor, scale)?;
        self.critic.apply(&gradients.critic, scale)?;
        Ok(norm)
    }

    /// The actor's learning rate now (after the schedule).
    pub fn actor_learning_rate(&self) -> f64 {
        self.actor.settings().lr
    }
}
