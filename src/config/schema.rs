//! The schema of a run's settings: every key of [`Config`], with its meaning documented once,
//! here, and the presets shipped with the project.

use crate::algo::LrSchedule;
use crate::env::portfolio::Reward;
use crate::env::PendulumVersion;
use crate::nn::OptimizerKind;
use crate::policy::{LogDensity, Spread};
use serde::{Deserialize, Serialize};

/// The presets shipped with the project: name, TOML text.
pub const PRESETS: &[(&str, &str)] = &[
    ("book", include_str!("../../presets/book.toml")),
    ("a2c", include_str!("../../presets/a2c.toml")),
    ("a3c", include_str!("../../presets/a3c.toml")),
    ("trade-book", include_str!("../../presets/trade-book.toml")),
    ("trade-a2c", include_str!("../../presets/trade-a2c.toml")),
];

/// The learner that turns experience into updates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Algorithm {
    /// The reference: one update per environment step on transitions replayed from a deque.
    Book,
    /// Synchronous advantage actor-critic: rollouts of `n_steps` on `n_envs` environments,
    /// GAE, one batched update per rollout.
    A2c,
    /// Asynchronous advantage actor-critic: `workers` threads, each running A2C rollouts on its
    /// own environments and applying its gradients to shared parameters without waiting.
    A3c,
}

/// Defaults of the keys that the book preset does not set (so older config files and
/// checkpoints still load). Their meaning is documented in `presets/a2c.toml`.
mod defaults {
    use crate::nn::OptimizerKind;
    use crate::policy::Spread;
    pub fn one() -> usize {
        1
    }
    pub fn yes() -> bool {
        true
    }
    pub fn one_f64() -> f64 {
        1.0
    }
    pub fn n_steps() -> usize {
        5
    }
    pub fn gae_lambda() -> f64 {
        1.0
    }
    pub fn value_loss_coef() -> f64 {
        0.5
    }
    pub fn optimizer() -> OptimizerKind {
        OptimizerKind::Adam
    }
    pub fn rmsprop_alpha() -> f64 {
        0.99
    }
    pub fn rmsprop_eps() -> f64 {
        1e-5
    }
    pub fn spread() -> Spread {
        Spread::VarianceHead
    }
    pub fn observation_clip() -> f64 {
        10.0
    }
    pub fn checkpoint_every_steps() -> u64 {
        50_000
    }
    pub fn eval_episodes() -> usize {
        10
    }
    pub fn lstm_units() -> Vec<usize> {
        vec![120, 100]
    }
    pub fn actor_hidden_units() -> usize {
        100
    }
    pub fn critic_hidden_units() -> usize {
        30
    }
    pub fn data_from() -> String {
        "2005-01-01".into()
    }
}

/// Every setting of a training run. The meaning of each key is documented in
/// `presets/book.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// The learner.
    pub algorithm: Algorithm,
    /// Seed of every random draw of the run.
    pub seed: u64,
    /// Episodes to run at most.
    pub max_episodes: usize,
    /// Steps after which an episode is truncated.
    pub max_episode_steps: usize,
    /// Discount factor.
    pub gamma: f64,
    /// Actor learning rate.
    pub actor_lr: f64,
    /// Critic learning rate.
    pub critic_lr: f64,
    /// Adam's first-moment decay.
    pub adam_beta1: f64,
    /// Adam's second-moment decay.
    pub adam_beta2: f64,
    /// Adam's epsilon.
    pub adam_eps: f64,
    /// Weight of the entropy bonus.
    pub entropy_coef: f64,
    /// Units of each hidden layer of the actor and of the critic.
    pub hidden_layers: Vec<usize>,
    /// Capacity of the replay deque.
    pub replay_capacity: usize,
    /// Transitions per update.
    pub batch_size: usize,
    /// Factor applied to rewards before training and scoring.
    pub reward_scale: f64,
    /// Whether the time limit counts as termination (no bootstrap).
    pub time_limit_is_terminal: bool,
    /// Whether the clipped action (rather than the raw sample) is stored for training.
    pub store_clipped_action: bool,
    /// How the log-density is computed.
    pub log_density: LogDensity,
    /// Rolling-mean score above which the run stops as solved.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solve_threshold: Option<f64>,
    /// Episodes in that rolling mean.
    pub solve_window: usize,
    /// Pendulum's gravity.
    pub pendulum_g: f64,
    /// Pendulum's dynamics version.
    pub pendulum_version: PendulumVersion,
    /// How the actor expresses its spread.
    #[serde(default = "defaults::spread")]
    pub policy_spread: Spread,
    /// Initial log standard deviation (for `policy_spread = "log_std"`).
    #[serde(default)]
    pub log_std_init: f64,
    /// Factor on the initial weights of the actor's mean head.
    #[serde(default = "defaults::one_f64")]
    pub mean_init_scale: f64,
    /// Bound the mean with `tanh(...) * action_bound` (the reference); false: unbounded.
    #[serde(default = "defaults::yes")]
    pub squash_mean: bool,
    /// Environments stepped together (A2C, and per worker in A3C).
    #[serde(default = "defaults::one")]
    pub n_envs: usize,
    /// Steps per environment in each rollout.
    #[serde(default = "defaults::n_steps")]
    pub n_steps: usize,
    /// GAE's lambda; 1 gives plain n-step returns.
    #[serde(default = "defaults::gae_lambda")]
    pub gae_lambda: f64,
    /// Normalise advantages within each rollout.
    #[serde(default)]
    pub normalize_advantage: bool,
    /// Weight of the critic's loss in the combined loss.
    #[serde(default = "defaults::value_loss_coef")]
    pub value_loss_coef: f64,
    /// Largest global gradient norm; 0 turns clipping off.
    #[serde(default)]
    pub max_grad_norm: f64,
    /// The optimiser of both networks.
    #[serde(default = "defaults::optimizer")]
    pub optimizer: OptimizerKind,
    /// RMSprop's squared-gradient decay.
    #[serde(default = "defaults::rmsprop_alpha")]
    pub rmsprop_alpha: f64,
    /// RMSprop's epsilon.
    #[serde(default = "defaults::rmsprop_eps")]
    pub rmsprop_eps: f64,
    /// How the learning rates change over the run.
    #[serde(default)]
    pub lr_schedule: LrSchedule,
    /// Normalise observations with running statistics (saved with the model).
    #[serde(default)]
    pub normalize_observations: bool,
    /// Bound of normalised observations.
    #[serde(default = "defaults::observation_clip")]
    pub observation_clip: f64,
    /// Scale rewards by the running std of the discounted return (after `reward_scale`).
    #[serde(default)]
    pub normalize_rewards: bool,
    /// Environment steps (over all environments) after which the run stops; 0: no limit.
    #[serde(default)]
    pub max_steps: u64,
    /// Environment steps between deterministic evaluations; 0: no evaluation.
    #[serde(default)]
    pub eval_every_steps: u64,
    /// Episodes of each evaluation.
    #[serde(default = "defaults::eval_episodes")]
    pub eval_episodes: usize,
    /// The run stops when an evaluation's mean return reaches this; `inf`: never.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_eval_return: Option<f64>,
    /// Environment steps between checkpoints (with the resume file); 0: only at the end.
    #[serde(default = "defaults::checkpoint_every_steps")]
    pub checkpoint_every_steps: u64,
    /// A3C worker threads.
    #[serde(default = "defaults::one")]
    pub workers: usize,
    /// Trading game: stocks drawn at each reset; none: all stocks of the data, up to 100.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub universe_size: Option<usize>,
    /// Trading game: the first day of data (ISO date).
    #[serde(default = "defaults::data_from")]
    pub data_from: String,
    /// Trading game: the last day of data (ISO date); none: the end of the data.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub data_to: Option<String>,
    /// Trading game: costs in basis points of the value traded.
    #[serde(default)]
    pub cost_bps: f64,
    /// Trading game: the largest gross exposure `sum |w|`; none: no limit (the book).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_gross_exposure: Option<f64>,
    /// Trading game: how a day's portfolio return becomes a reward.
    #[serde(default)]
    pub reward: Reward,
    /// Trading game: start each episode at a random window.
    #[serde(default)]
    pub random_start: bool,
    /// Trading agent: units of the LSTM layers of the shared trunk.
    #[serde(default = "defaults::lstm_units")]
    pub lstm_units: Vec<usize>,
    /// Trading agent: units of the actor's relu layer.
    #[serde(default = "defaults::actor_hidden_units")]
    pub actor_hidden_units: usize,
    /// Trading agent: units of the critic's relu layer.
    #[serde(default = "defaults::critic_hidden_units")]
    pub critic_hidden_units: usize,
    /// Trading agent: the policy's initial variance; none: the book's zero-bias head.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_variance: Option<f64>,
    /// Trading agent: factor on the returns before the LSTM sees them.
    #[serde(default = "defaults::one_f64")]
    pub input_scale: f64,
}
