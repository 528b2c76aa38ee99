//! The arithmetic behind each row of `a2c bench`: the multiply-adds of the matrix products a
//! measured unit performs, counted from the layers' shapes, so that the table can say how many
//! multiply-adds per nanosecond were achieved and how far that is from the machine's limit.
//!
//! Only the products with weight matrices are counted (the activations, the losses, the
//! optimiser and the bias gradients' `ones^T dz` are linear in the number of weights or
//! outputs, and small beside them). A backward pass does
//! two products per forward product, the weights' gradient and the input's, except for the
//! input of the first layer, which is data; an LSTM layer's recurrent product is needed both
//! ways (the gradient flows back through time), its input projection only for the weights
//! when its input is data.

use crate::config::{Algorithm, Config};
use crate::nn::{Dense, Lstm};
use crate::policy::{LstmActorCritic, MlpActorCritic};
use std::ops::Add;

/// Multiply-adds of the matrix products of a forward pass and of its backward pass.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Work {
    /// The forward pass's.
    pub forward: f64,
    /// The backward pass's.
    pub backward: f64,
}

impl Work {
    /// Forward and backward together.
    pub fn total(self) -> f64 {
        self.forward + self.backward
    }

    /// The forward pass alone.
    pub fn forward_only(self) -> f64 {
        self.forward
    }
}

impl Add for Work {
    type Output = Work;

    fn add(self, other: Work) -> Work {
        Work {
            forward: self.forward + other.forward,
            backward: self.backward + other.backward,
        }
    }
}

/// A dense layer on `rows` rows; its backward pass computes the input's gradient when
/// `input_gradient`.
pub fn dense(layer: &Dense, rows: usize, input_gradient: bool) -> Work {
    let product = (rows * layer.inputs() * layer.outputs()) as f64;
    Work {
        forward: product,
        backward: if input_gradient { 2.0 } else { 1.0 } * product,
    }
}

/// Dense layers on `rows` rows whose first reads data and the others read layers (so their
/// inputs get gradients): a stack with at least one hidden layer, under which every head
/// reads the last one.
pub fn dense_stack(layers: &[&Dense], rows: usize) -> Work {
    layers
        .iter()
        .enumerate()
        .map(|(i, layer)| dense(layer, rows, i > 0))
        .fold(Work::default(), Add::add)
}

/// An LSTM layer over `batch` sequences of `time` steps: the input projection of every step
/// and the recurrent product of every step but the first (whose state is zero).
pub fn lstm(layer: &Lstm, batch: usize, time: usize, input_gradient: bool) -> Work {
    let gates = 4 * layer.units();
    let projection = (batch * time * layer.input_size() * gates) as f64;
    let recurrent = (batch * (time - 1) * layer.units() * gates) as f64;
    Work {
        forward: projection + recurrent,
        backward: if input_gradient { 2.0 } else { 1.0 } * projection + 2.0 * recurrent,
    }
}

/// The trading agent's LSTM trunk over `batch` windows.
pub fn trunk(model: &LstmActorCritic, batch: usize) -> Work {
    let time = model.shape().lookback;
    model
        .trunk_layers()
        .iter()
        .enumerate()
        .map(|(i, layer)| lstm(layer, batch, time, i > 0))
        .fold(Work::default(), Add::add)
}

/// Heads of the trading agent on `rows` rows (they read the trunk, so every input gets a
/// gradient).
fn heads(layers: &[&Dense], rows: usize) -> Work {
    layers
        .iter()
        .map(|layer| dense(layer, rows, true))
        .fold(Work::default(), Add::add)
}

/// The book learner's step on Pendulum: the critic on `s` and `s'` stacked, the actor on `s`,
/// one backward pass through both.
pub fn book_step(model: &MlpActorCritic) -> f64 {
    (dense_stack(&model.critic.layers(), 2) + dense_stack(&model.actor.layers(), 1)).total()
}

/// One act: the actor's forward pass on one observation.
pub fn act(model: &MlpActorCritic) -> f64 {
    dense_stack(&model.actor.layers(), 1).forward_only()
}

/// The trading agent's reference training step: trunk and both heads on one window, forward
/// and backward.
pub fn lstm_step(model: &LstmActorCritic) -> f64 {
    let heads = heads(&model.actor_head(), 1) + heads(&model.critic_head(), 1);
    (trunk(model, 1) + heads).total()
}

/// The book learner's update of the trading agent on one transition (the book's batch): the
/// trunk and both heads on `s` and `s'` stacked, the actor's backward pass (the trunk for `s` alone, its `s'` row having no
/// gradient), then the critic's forward and backward passes on `s`.
pub fn lstm_book_update(model: &LstmActorCritic) -> f64 {
    let (actor, critic) = (model.actor_head(), model.critic_head());
    let pair = trunk(model, 2).forward + heads(&actor, 2).forward + heads(&critic, 2).forward;
    let actor_backward = trunk(model, 1).backward + heads(&actor, 2).backward;
    let critic_step = (trunk(model, 1) + heads(&critic, 1)).total();
    pair + actor_backward + critic_step
}

/// One environment step of on-policy training with `config`'s rollouts: the act (actor and
/// critic on the observation), its share of the update and of the bootstrap value (the critic
/// once per rollout). A2C's and A3C's update is one forward and backward pass on the
/// transition; PPO's, the collecting policy's forward pass on it, then `ppo_epochs` forward
/// and backward passes.
pub fn on_policy_step(model: &MlpActorCritic, config: &Config) -> f64 {
    let (actor, critic) = (
        dense_stack(&model.actor.layers(), 1),
        dense_stack(&model.critic.layers(), 1),
    );
    let act = actor.forward + critic.forward;
    let update = match config.run.algorithm {
        Algorithm::Ppo => ppo_update(model, config) / rollout_rows(config),
        _ => (actor + critic).total(),
    };
    act + update + critic.forward / config.learner.n_steps as f64
}

/// One PPO update on a rollout of `config`'s shape: the collecting policy's forward pass on
/// every transition, then `ppo_epochs` forward and backward passes of actor and critic on every
/// transition (in minibatches, which do not change the count).
pub fn ppo_update(model: &MlpActorCritic, config: &Config) -> f64 {
    let (actor, critic) = (
        dense_stack(&model.actor.layers(), 1),
        dense_stack(&model.critic.layers(), 1),
    );
    let epochs = config.learner.ppo_epochs as f64;
    rollout_rows(config) * (actor.forward + epochs * (actor + critic).total())
}

/// Transitions of one rollout of `config`.
fn rollout_rows(config: &Config) -> f64 {
    (config.learner.n_envs * config.learner.n_steps) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    #[test]
    fn the_book_step_is_counted_from_the_layer_shapes_by_hand() {
        let config = Config::preset("book").unwrap();
        let spec = crate::run::EnvSpec::pendulum_from(&config).unwrap();
        let model = crate::run::new_model(&spec.make(), &config).unwrap();
        // Critic 3 -> 30 -> 1 on two rows: forward 2 (90 + 30); backward 2 (90 + 2 * 30).
        // Actor 3 -> 30 -> {mean 1, variance 1} on one row: forward 90 + 30 + 30, backward
        // 90 + 2 * 30 + 2 * 30.
        let critic = 2.0 * (90.0 + 30.0) + 2.0 * (90.0 + 60.0);
        let actor = (90.0 + 60.0) + (90.0 + 120.0);
        assert_eq!(book_step(&model), critic + actor);
        assert_eq!(act(&model), 150.0);
    }

    #[test]
    fn a_ppo_update_counts_the_collecting_pass_and_every_epoch_by_hand() {
        let config = Config::preset("ppo")
            .unwrap()
            .changed("a test", |c| {
                c.learner.n_envs = 2;
                c.learner.n_steps = 8;
                c.learner.ppo_epochs = 3;
            })
            .unwrap()
            .changed_control("a test", |c| c.network.hidden_layers = vec![4])
            .unwrap();
        let spec = crate::run::EnvSpec::pendulum_from(&config).unwrap();
        let model = crate::run::new_model(&spec.make(), &config).unwrap();
        // Actor 3 -> 4 -> mean 1 (gSDE: its noise reads the hidden features, no head of its
        // own): forward 12 + 4, backward 12 + 2 * 4. Critic 3 -> 4 -> 1: the same.
        let (forward, backward) = (16.0, 20.0);
        let per_row = forward + 3.0 * 2.0 * (forward + backward);
        assert_eq!(ppo_update(&model, &config), 16.0 * per_row);
        // An environment step: the act, a sixteenth of the update, an eighth of a bootstrap.
        let step = 2.0 * forward + per_row + forward / 8.0;
        assert_eq!(on_policy_step(&model, &config), step);
    }

    #[test]
    fn an_lstm_layer_counts_its_projection_and_its_recurrence() {
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
        let layer = Lstm::keras_init(
            "l",
            3,
            2,
            &mut rng,
            candle_core::DType::F32,
            &candle_core::Device::Cpu,
        )
        .unwrap();
        // 2 windows of 5 steps, 8 gate columns: projection 2*5*3*8 = 240, recurrence
        // 2*4*2*8 = 128.
        let w = lstm(&layer, 2, 5, false);
        assert_eq!(w.forward, 368.0);
        assert_eq!(w.backward, 240.0 + 256.0);
        assert_eq!(lstm(&layer, 2, 5, true).backward, 480.0 + 256.0);
    }
}
