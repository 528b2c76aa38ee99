//! Neural-network building blocks on candle: dense layers with Keras-style initialisation,
//! the activations the reference uses, and a textual model summary.
//!
//! Weights are drawn from the run's own seeded generator (candle's CPU generator cannot be
//! seeded), so the same seed gives the same initial network on every machine.
//!
//! - [`dense`]: the [`Dense`] layer (one fused candle operation on the CPU), its initialisers
//!   and its [`Activation`];
//! - [`summary`](mod@summary): Keras-style model summaries;
//! - [`lstm`]: the fused, Keras-compatible [`Lstm`] layer;
//! - `matmul` and `cpu`: the checked single-threaded matrix product and the storage access
//!   the fused operations share;
//! - [`normalize`]: running statistics for observations and rewards;
//! - [`optim`]: the Adam and RMSprop optimisers and the global gradient norm;
//! - `orthogonal`: random orthogonal matrices, for the LSTM's recurrent kernel and
//!   [`Dense::orthogonal`].

mod cpu;
pub mod dense;
pub mod lstm;
pub(crate) mod matmul;
pub mod normalize;
pub mod optim;
mod orthogonal;
pub mod summary;

pub use dense::{Activation, Dense, DenseGradients, DensePass};
pub use lstm::{Lstm, LstmGradients, LstmOutput, LstmPass};
pub use normalize::{RewardScaler, RunningMeanStd};
pub use optim::{
    global_norm, NonFinite, Optimizer, OptimizerKind, OptimizerSettings, OptimizerState, UpdateRule,
};
pub use summary::{summary, SummaryRow};
