//! What every learner shares: the losses it reports, the gradients of both networks, and the
//! two optimisers that apply them.

use crate::config::{Config, LrSchedule};
use crate::nn::{global_norm, NonFinite, Optimizer, OptimizerState};
use crate::policy::MlpActorCritic;
use candle_core::{backprop::GradStore, DType, Result, Tensor, Var};

/// The losses of one update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Losses {
    /// The actor's loss.
    pub actor: f64,
    /// The critic's loss.
    pub critic: f64,
}

/// The value of the scalar `loss`, or a [`NonFinite`] error if it is NaN or infinite.
pub(crate) fn finite_value(loss: &Tensor, what: &str) -> Result<f64> {
    let value = loss.to_dtype(DType::F64)?.to_scalar::<f64>()?;
    if value.is_finite() {
        Ok(value)
    } else {
        Err(NonFinite::error(format!("{what} ({value})")))
    }
}

/// Gradients of the combined loss, one entry per variable of the actor and of the critic (in
/// the order of [`MlpActorCritic::actor_vars`] and [`MlpActorCritic::critic_vars`]).
#[derive(Debug, Clone)]
pub struct Gradients {
    /// The actor's gradients.
    pub actor: Vec<Option<Tensor>>,
    /// The critic's gradients.
    pub critic: Vec<Option<Tensor>>,
}

impl Gradients {
    /// The gradients in `grads` of `model`'s actor and critic variables.
    pub fn of(model: &MlpActorCritic, grads: &GradStore) -> Self {
        let pick = |vars: Vec<Var>| -> Vec<Option<Tensor>> {
            vars.iter()
                .map(|v| grads.get(v.as_tensor()).cloned())
                .collect()
        };
        Self {
            actor: pick(model.actor_vars()),
            critic: pick(model.critic_vars()),
        }
    }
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
    /// Optimisers for `model`'s actor and critic as `config` says.
    pub fn new(model: &MlpActorCritic, config: &Config) -> Self {
        Self {
            actor: Optimizer::named(
                model.actor_named_vars(),
                config.optimizer_settings(config.actor_lr),
            ),
            critic: Optimizer::named(
                model.critic_named_vars(),
                config.optimizer_settings(config.critic_lr),
            ),
            base_rates: (config.actor_lr, config.critic_lr),
            schedule: config.lr_schedule,
            max_grad_norm: config.max_grad_norm,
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

    /// The gradients in `grads` of the variables these optimisers update (cheaper than
    /// [`Gradients::of`], which lists the model's variables anew).
    pub fn gradients(&self, grads: &GradStore) -> Gradients {
        Gradients {
            actor: self.actor.gradients(grads),
            critic: self.critic.gradients(grads),
        }
    }

    /// Applies `gradients`, scaled down to the global norm limit when one is set.
    pub fn apply(&mut self, gradients: &Gradients) -> Result<()> {
        let mut scale = 1.0;
        if self.max_grad_norm > 0.0 {
            let all: Vec<Option<Tensor>> = gradients
                .actor
                .iter()
                .chain(&gradients.critic)
                .cloned()
                .collect();
            let norm = global_norm(&all)?;
            if norm > self.max_grad_norm {
                scale = self.max_grad_norm / norm;
            }
        }
        self.actor.apply(&gradients.actor, scale)?;
        self.critic.apply(&gradients.critic, scale)
    }
}
