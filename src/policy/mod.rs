//! The Gaussian actor-critic: an actor that maps an observation to a normal distribution over
//! each action coordinate, and a critic that maps it to a state value.
//!
//! Following the reference, the actor's second head outputs a *variance* (the reference calls
//! it sigma), and everything below (sampling, log-density, entropy) uses it as a variance.
//!
//! - [`model`]: the [`ActorCritic`] trait, what the learners need of an actor-critic;
//! - [`mlp`]: the actor-critic of two separate MLPs, [`MlpActorCritic`];
//! - [`lstm`]: the trading agent's actor-critic on a shared LSTM trunk, [`LstmActorCritic`];
//! - [`tape`]: the MLP's forward and backward passes outside candle's graph (the book's
//!   update);
//! - [`gaussian`]: the normal distribution's log-density and entropy, and the losses;
//! - [`clipped`]: PPO's clipped surrogate and clipped value losses;
//! - [`tensors`]: conversions between rows of values and tensors;
//! - [`layers`]: the variance floors and the checkpoint names of dense layers' variables.

pub mod clipped;
pub mod gaussian;
pub mod layers;
pub mod lstm;
pub mod mlp;
pub mod model;
pub mod tape;
pub mod tensors;

pub use clipped::{clipped_surrogate_loss, clipped_value_loss, log_probs, Surrogate};
pub use gaussian::{actor_loss, critic_loss, entropy, log_density, LogDensity};
pub use layers::MIN_VARIANCE;
pub use lstm::{LstmActorCritic, LstmShape};
pub use mlp::{
    HiddenActivation, MlpActor, MlpActorCritic, MlpCritic, MlpShape, Spread, WeightInit,
};
pub use model::{sample_gaussian, state_dependent_sample, ActorCritic, Basis};
pub use tape::{
    Heads, LstmTape, LstmTapeGradients, LstmTapeLayers, Tape, TapeGradients, TapeLayers, Tapes,
};
pub use tensors::{rows_tensor, values_of};
