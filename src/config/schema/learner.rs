//! The learner's section of a config: discounting, optimisers, losses and the rollouts of the
//! on-policy learners.

use crate::algo::LrSchedule;
use crate::nn::OptimizerKind;
use crate::policy::LogDensity;
use serde::{Deserialize, Serialize};

/// How experience becomes updates: every learner's keys, each saying which learners read it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnerSettings {
    /// Discount factor, in (0, 1]: of the book's one-step TD target `r + gamma * V(s')`, of
    /// A2C's n-step returns and GAE, and of the return that `normalize_rewards` tracks.
    pub gamma: f64,
    /// Learning rate of the actor (> 0; trading: of the shared LSTM trunk too); with
    /// `lr_schedule = "linear"`, the starting rate.
    pub actor_lr: f64,
    /// Learning rate of the critic (> 0; trading with the book learner: of the shared LSTM
    /// trunk too, with the critic's own loss); with `lr_schedule = "linear"`, the starting rate.
    pub critic_lr: f64,
    /// The optimiser of both networks, every learner: `"adam"` (Keras's epsilon placement,
    /// `adam_*`) or `"rmsprop"` (PyTorch's, `rmsprop_*`). Default: `"adam"`.
    #[serde(default = "super::defaults::optimizer")]
    pub optimizer: OptimizerKind,
    /// Adam's first-moment decay, in [0, 1) (Keras's default 0.9); used with
    /// `optimizer = "adam"` only.
    pub adam_beta1: f64,
    /// Adam's second-moment decay, in [0, 1) (Keras's default 0.999); used with
    /// `optimizer = "adam"` only.
    pub adam_beta2: f64,
    /// Adam's epsilon (> 0), added outside the bias correction as Keras does (Keras's default
    /// 1e-7); used with `optimizer = "adam"` only.
    pub adam_eps: f64,
    /// RMSprop's squared-gradient decay, in [0, 1); used with `optimizer = "rmsprop"` only.
    /// Default: 0.99.
    #[serde(default = "super::defaults::rmsprop_alpha")]
    pub rmsprop_alpha: f64,
    /// RMSprop's epsilon (> 0); used with `optimizer = "rmsprop"` only. Default: 1e-5.
    #[serde(default = "super::defaults::rmsprop_eps")]
    pub rmsprop_eps: f64,
    /// How the learning rates change: `"constant"`, or `"linear"` from `actor_lr` and
    /// `critic_lr` down to 0 at `max_steps` (A2C and A3C with `max_steps > 0` only).
    /// Default: `"constant"`.
    #[serde(default)]
    pub lr_schedule: LrSchedule,
    /// Largest global gradient norm of an update, >= 0 (0 turns clipping off); every learner.
    /// Default: 0.
    #[serde(default)]
    pub max_grad_norm: f64,
    /// Weight of the entropy bonus, >= 0 (0: none): the book's actor loss is
    /// `-sum(log_prob * advantage + entropy_coef * entropy)`; A2C's policy loss subtracts
    /// `entropy_coef * mean(entropy)`. Every learner.
    pub entropy_coef: f64,
    /// How every learner computes the policy's log-density: `"pdf_plus_epsilon"` is the book's
    /// `log(pdf + 1e-7)`, which saturates for unlikely actions and flattens their gradient;
    /// `"exact"` is the stable Gaussian log-density.
    pub log_density: LogDensity,
    /// Whether the action clipped to the action space (the book's choice) rather than the raw
    /// Gaussian sample is stored for training; false trains on the sample, whose log-density
    /// is the one the policy assigned. Every learner.
    pub store_clipped_action: bool,
    /// Factor (> 0) on every reward before training and scoring, so the scores of
    /// `scores.csv` are sums of scaled rewards; applied before `normalize_rewards`.
    pub reward_scale: f64,
    /// Whether a truncation by `max_episode_steps` counts as the end of the task: true never
    /// bootstraps there (the book's quirk); false bootstraps from the true final state, the
    /// correct treatment. A real end (the trading data's last window) never bootstraps.
    pub time_limit_is_terminal: bool,
    /// Book learner only: transitions kept in the replay deque (the oldest is dropped when it
    /// is full), 1 to 100000000.
    pub replay_capacity: usize,
    /// Book learner only: transitions drawn uniformly from the deque for each update (one
    /// update per environment step), 1 to `replay_capacity`.
    pub batch_size: usize,
    /// A2C and A3C: environments stepped together (per worker in A3C), 1 to 10000; each update
    /// learns from `n_envs * n_steps` transitions. The book learner steps one. Default: 1.
    #[serde(default = "super::defaults::one")]
    pub n_envs: usize,
    /// A2C and A3C: steps per environment in each rollout, 1 to 100000. Default: 5.
    #[serde(default = "super::defaults::n_steps")]
    pub n_steps: usize,
    /// A2C and A3C: GAE's lambda, in [0, 1]; 1 gives plain n-step returns. Default: 1.
    #[serde(default = "super::defaults::gae_lambda")]
    pub gae_lambda: f64,
    /// A2C and A3C: standardise the advantages within each rollout. Default: false.
    #[serde(default)]
    pub normalize_advantage: bool,
    /// A2C and PPO, at least 2 environments: start every environment with one seed (so that
    /// trading games with random starts play the same days) and subtract from each advantage
    /// the mean of the other environments' at the same step, a leave-one-out baseline that
    /// removes what the environments' rewards share (the day's market move) and keeps what
    /// each one's own action changed (docs/tuning.md). Default: false.
    #[serde(default)]
    pub group_baseline: bool,
    /// A2C and A3C: weight (>= 0) of the critic's loss in the combined loss
    /// `policy_loss + value_loss_coef * value_loss`. Default: 0.5.
    #[serde(default = "super::defaults::value_loss_coef")]
    pub value_loss_coef: f64,
    /// A2C and A3C: divide rewards (after `reward_scale`) by the running standard deviation of
    /// the discounted return. Refused by the book learner. Default: false.
    #[serde(default)]
    pub normalize_rewards: bool,
    /// A3C only: worker threads, each with its own environments and model copy, 1 to 256.
    /// Default: 1.
    #[serde(default = "super::defaults::one")]
    pub workers: usize,
    /// PPO only: passes over each rollout, 1 to 1000. Default: 10.
    #[serde(default = "super::defaults::ppo_epochs")]
    pub ppo_epochs: usize,
    /// PPO only: transitions per minibatch step, 1 to 10000000 (the last minibatch of an epoch
    /// may be smaller; one larger than the rollout is the whole rollout). Default: 64.
    #[serde(default = "super::defaults::minibatch_size")]
    pub minibatch_size: usize,
    /// PPO only: how far the probability ratio of the new to the collecting policy may move
    /// from 1 before the objective stops rewarding it, in (0, 1]. Default: 0.2.
    #[serde(default = "super::defaults::clip_range")]
    pub clip_range: f64,
    /// PPO only: how far a state's value may move from its value at collection time in the
    /// clipped value loss (OpenAI baselines' form); leave the key out for the plain squared
    /// error. Default: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clip_range_vf: Option<f64>,
}
