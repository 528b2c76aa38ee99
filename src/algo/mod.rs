//! Learners: how experience becomes parameter updates. Each learner is one file that reads top
//! to bottom, with its hyperparameters documented where they are used.

pub mod a2c;
pub mod a3c;
pub mod book;
pub mod shared;

pub use book::{BookLearner, BookSettings, ReplayBuffer, Transition};
pub use shared::{Gradients, Losses, NetworkOptimizers};
