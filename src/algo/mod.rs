//! Learners: update rules only. Each takes its own settings and a batch of experience (one
//! replayed transition, one rollout) and turns it into gradients and an optimiser step, as
//! Stable-Baselines3's `train()` is to its `learn()`; the loops that gather the experience
//! are the training drivers of [`crate::run::drive`]. Each learner is one file that reads top
//! to bottom.

pub mod a2c;
pub mod book;
pub mod ppo;
pub mod rollout;
pub mod shared;

pub use a2c::{compute_gradients, compute_gradients_across, A2cLearner, A2cSettings};
pub use book::{BookLearner, BookSettings, ReplayBuffer, Transition};
pub use ppo::{PpoLearner, PpoSettings};
pub use rollout::{gae, Rollout};
pub use shared::{
    Gradients, Losses, LrSchedule, NetworkOptimizers, OptimizationSettings, TrunkUpdates,
};
