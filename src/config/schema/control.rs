//! The section of a continuous-control game (Pendulum, and the Gymnasium environments of the
//! Python package): the Pendulum's physics, an evaluation target, and the MLP actor-critic.

use crate::env::PendulumVersion;
use crate::policy::{HiddenActivation, Spread, WeightInit};
use serde::{Deserialize, Serialize};

/// The keys of Pendulum and of Gymnasium environments (`game = "control"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControlSettings {
    /// Pendulum's gravitational acceleration, 0 to 1e6 (Gymnasium's is 10).
    pub pendulum_g: f64,
    /// Pendulum's dynamics: `"v1"` (Gymnasium's `Pendulum-v1`: the speed is clipped, then the
    /// angle moves) or `"v0"` (old Gym: the speed is clipped after the angle moves).
    pub pendulum_version: PendulumVersion,
    /// The run stops once an evaluation's mean return reaches this (a finite number). The
    /// trading game has no such key: its runs are judged by a backtest, not by a target in the
    /// reward's units. Default: none, no such rule.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_eval_return: Option<f64>,
    /// The MLP actor-critic.
    #[serde(flatten)]
    pub network: MlpNetwork,
}

/// The MLP actor-critic of continuous control: its layers, how it spreads its actions, and
/// how it sees observations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MlpNetwork {
    /// Units of each hidden layer of the actor and of the critic (each has its own layers),
    /// e.g. `[64, 64]`: 1 to 16 layers of 1 to 65536 units.
    pub hidden_layers: Vec<usize>,
    /// The hidden layers' activation: `"relu"` (the book's) or `"tanh"` (Stable-Baselines3's
    /// and CleanRL's default, `activation_fn=nn.Tanh`). Default: `"relu"`.
    #[serde(default)]
    pub hidden_activation: HiddenActivation,
    /// How every dense layer of the actor and of the critic draws its initial weights:
    /// `"he_uniform"` (the book's: weights uniform in `+-sqrt(6 / inputs)`, biases zero),
    /// `"torch_default"` (PyTorch's `nn.Linear` default, which Stable-Baselines3 keeps with
    /// `ortho_init=False`: weights and biases uniform in `+-1 / sqrt(inputs)`) or
    /// `"orthogonal"` (Stable-Baselines3's default, `ortho_init=True`: orthogonal weight
    /// matrices of gain `sqrt(2)` in the hidden layers and 1 in the heads, biases zero).
    /// `mean_init_scale` multiplies the mean head's weights in every case. Default:
    /// `"he_uniform"`.
    #[serde(default)]
    pub weight_init: WeightInit,
    /// How the Pendulum actor expresses its spread: `"variance_head"` (the book's
    /// state-dependent `Dense(A, softplus) + 1e-4` variance), `"log_std"` (a learned,
    /// state-independent log standard deviation) or `"state_dependent"` (gSDE, as
    /// Stable-Baselines3's `use_sde`: the noise is a linear function of the actor's last hidden
    /// features, through an exploration matrix drawn every `sde_sample_freq` steps; a2c, a3c
    /// and ppo only). Default: `"variance_head"`.
    #[serde(default = "super::defaults::spread")]
    pub policy_spread: Spread,
    /// Initial log standard deviation of the actor's spread (-0.5: a standard deviation of
    /// about 0.6), or of every entry of gSDE's exploration matrix; used with `policy_spread =
    /// "log_std"` or `"state_dependent"` only. Default: 0.
    #[serde(default)]
    pub log_std_init: f64,
    /// gSDE only (`policy_spread = "state_dependent"`): steps of each environment between
    /// fresh exploration matrices, 0 to 100000; 0 draws one per rollout (Stable-Baselines3's
    /// `sde_sample_freq = -1`). Default: 0.
    #[serde(default)]
    pub sde_sample_freq: usize,
    /// Factor (> 0) on the initial weights of the actor's mean head; a small one starts near
    /// a zero mean. Default: 1, the book's initialisation.
    #[serde(default = "super::defaults::one_f64")]
    pub mean_init_scale: f64,
    /// Whether the Pendulum actor bounds its mean with `tanh(...) * action_bound` (the book);
    /// false: an unbounded mean (actions are still clipped). Default: true.
    #[serde(default = "super::defaults::yes")]
    pub squash_mean: bool,
    /// A2C and A3C on Pendulum: normalise observations with running statistics (saved with
    /// the model, frozen at evaluation). Refused by the book learner and the trading agent.
    /// Default: false.
    #[serde(default)]
    pub normalize_observations: bool,
    /// Bound (> 0) of normalised observations; used with `normalize_observations` only.
    /// Default: 10.
    #[serde(default = "super::defaults::observation_clip")]
    pub observation_clip: f64,
}
