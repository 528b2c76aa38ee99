//! The schema of a run's settings: every key of [`Config`], with its meaning documented once,
//! here, and the presets shipped with the project.

use crate::algo::LrSchedule;
use crate::env::portfolio::Reward;
use crate::env::PendulumVersion;
use crate::market::features::Feature;
use crate::market::trading::Allocation;
use crate::nn::OptimizerKind;
use crate::policy::{LogDensity, Spread};
use serde::{Deserialize, Serialize};

/// The presets shipped with the project: name, TOML text.
pub const PRESETS: &[(&str, &str)] = &[
    ("book", include_str!("../../presets/book.toml")),
    ("a2c", include_str!("../../presets/a2c.toml")),
    ("a3c", include_str!("../../presets/a3c.toml")),
    ("ppo", include_str!("../../presets/ppo.toml")),
    ("ppo-mujoco", include_str!("../../presets/ppo-mujoco.toml")),
    ("trade-book", include_str!("../../presets/trade-book.toml")),
    ("trade-a2c", include_str!("../../presets/trade-a2c.toml")),
    ("trade-a3c", include_str!("../../presets/trade-a3c.toml")),
    ("trade-ppo", include_str!("../../presets/trade-ppo.toml")),
    (
        "trade-overlay",
        include_str!("../../presets/trade-overlay.toml"),
    ),
    (
        "trade-managed",
        include_str!("../../presets/trade-managed.toml"),
    ),
];

/// The keys that mean something for the trading game only; `a2c train pendulum --set` refuses
/// them.
pub const TRADING_ONLY_KEYS: &[&str] = &[
    "universe_size",
    "data_from",
    "data_to",
    "cost_bps",
    "max_gross_exposure",
    "risk_free_rate",
    "financing_rate",
    "reward",
    "allocation",
    "random_start",
    "lstm_units",
    "actor_hidden_units",
    "critic_hidden_units",
    "initial_variance",
    "input_scale",
    "features",
    "exposure_action",
];

/// The keys that mean something for Pendulum only; `a2c train trade --set` refuses them.
pub const PENDULUM_ONLY_KEYS: &[&str] = &[
    "pendulum_g",
    "pendulum_version",
    "policy_spread",
    "hidden_layers",
    "squash_mean",
    "normalize_observations",
    "observation_clip",
    "log_std_init",
    "sde_sample_freq",
    // A mean evaluation return to stop at: the trading game's runs are judged by a backtest,
    // not by a target in the reward's units.
    "target_eval_return",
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
    /// Proximal policy optimisation: A2C's rollouts and GAE, then `ppo_epochs` passes of
    /// minibatch steps on the clipped surrogate objective per rollout.
    Ppo,
}

impl Algorithm {
    /// The learner's name as people write it: `book`, `A2C`, `A3C`, `PPO`.
    pub fn name(self) -> &'static str {
        match self {
            Algorithm::Book => "book",
            Algorithm::A2c => "A2C",
            Algorithm::A3c => "A3C",
            Algorithm::Ppo => "PPO",
        }
    }
}

/// Defaults of the keys that the book preset does not set (so older config files and
/// checkpoints still load). Each key, and its default, is documented on its field of `Config`.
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
    pub fn ppo_epochs() -> usize {
        10
    }
    pub fn minibatch_size() -> usize {
        64
    }
    pub fn clip_range() -> f64 {
        0.2
    }
    pub fn checkpoint_every_steps() -> u64 {
        50_000
    }
    pub fn eval_episodes() -> usize {
        100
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

/// Every setting of a training run: one flat key each, documented here and only here (its
/// meaning, range, the learners and games that use it, and its default). The presets in
/// `presets/` set every key they need and comment only why they chose each value; a file or
/// `--set KEY=VALUE` replaces single values on top of a preset. "Default" below is the value
/// when a preset (or an older config or checkpoint) leaves the key out; a key without one must
/// be set by every preset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// The learner: `"book"` (one update per environment step on transitions replayed from a
    /// deque), `"a2c"` (rollouts on `n_envs` environments, one batched update per rollout),
    /// `"a3c"` (`workers` threads of A2C on shared parameters; not resumable) or `"ppo"`
    /// (A2C's rollouts, then `ppo_epochs` passes of clipped minibatch updates). In a config
    /// file given without `--preset`, it also names the preset laid under it.
    pub algorithm: Algorithm,
    /// Seed of every random draw of the run: initial weights, action noise and replay sampling,
    /// training environments (trading: universes and starts) and the evaluation environment.
    pub seed: u64,
    /// Episodes after which the run stops, at least 1 (whichever stopping rule holds first:
    /// this, `max_steps`, `solve_threshold` or `target_eval_return`).
    pub max_episodes: usize,
    /// Steps (trading: days) after which an episode is truncated, at least 1;
    /// `time_limit_is_terminal` says whether the learners bootstrap there.
    pub max_episode_steps: usize,
    /// Discount factor, in (0, 1]: of the book's one-step TD target `r + gamma * V(s')`, of
    /// A2C's n-step returns and GAE, and of the return that `normalize_rewards` tracks.
    pub gamma: f64,
    /// Learning rate of the actor (> 0; trading: of the shared LSTM trunk too); with
    /// `lr_schedule = "linear"`, the starting rate.
    pub actor_lr: f64,
    /// Learning rate of the critic (> 0; trading with the book learner: of the shared LSTM
    /// trunk too, with the critic's own loss); with `lr_schedule = "linear"`, the starting rate.
    pub critic_lr: f64,
    /// Adam's first-moment decay, in [0, 1) (Keras's default 0.9); used with
    /// `optimizer = "adam"` only.
    pub adam_beta1: f64,
    /// Adam's second-moment decay, in [0, 1) (Keras's default 0.999); used with
    /// `optimizer = "adam"` only.
    pub adam_beta2: f64,
    /// Adam's epsilon (> 0), added outside the bias correction as Keras does (Keras's default
    /// 1e-7); used with `optimizer = "adam"` only.
    pub adam_eps: f64,
    /// Weight of the entropy bonus, >= 0 (0: none): the book's actor loss is
    /// `-sum(log_prob * advantage + entropy_coef * entropy)`; A2C's policy loss subtracts
    /// `entropy_coef * mean(entropy)`. Every learner.
    pub entropy_coef: f64,
    /// Units of each relu hidden layer of the Pendulum actor and of the Pendulum critic (each
    /// has its own layers), e.g. `[64, 64]`: 1 to 16 layers of 1 to 65536 units. Unused by the
    /// trading agent (see `lstm_units`).
    pub hidden_layers: Vec<usize>,
    /// Book learner only: transitions kept in the replay deque (the oldest is dropped when it
    /// is full), 1 to 100000000.
    pub replay_capacity: usize,
    /// Book learner only: transitions drawn uniformly from the deque for each update (one
    /// update per environment step), 1 to `replay_capacity`.
    pub batch_size: usize,
    /// Factor (> 0) on every reward before training and scoring, so the scores of
    /// `scores.csv` are sums of scaled rewards; applied before `normalize_rewards`.
    pub reward_scale: f64,
    /// Whether a truncation by `max_episode_steps` counts as the end of the task: true never
    /// bootstraps there (the book's quirk); false bootstraps from the true final state, the
    /// correct treatment. A real end (the trading data's last window) never bootstraps.
    pub time_limit_is_terminal: bool,
    /// Whether the action clipped to the action space (the book's choice) rather than the raw
    /// Gaussian sample is stored for training; false trains on the sample, whose log-density
    /// is the one the policy assigned. Every learner.
    pub store_clipped_action: bool,
    /// How every learner computes the policy's log-density: `"pdf_plus_epsilon"` is the book's
    /// `log(pdf + 1e-7)`, which saturates for unlikely actions and flattens their gradient;
    /// `"exact"` is the stable Gaussian log-density.
    pub log_density: LogDensity,
    /// The run stops as solved once the mean score of the last `solve_window` episodes exceeds
    /// this (scores are sums of scaled rewards: with `reward_scale = 0.1`, -20 is a raw return
    /// of -200). Default: none, no such rule.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solve_threshold: Option<f64>,
    /// Episodes in the rolling mean of `scores.csv` and of `solve_threshold`'s rule (fewer at
    /// the start of the run), at least 1.
    pub solve_window: usize,
    /// Pendulum's gravitational acceleration, 0 to 1e6 (Gymnasium's is 10). Unused by the
    /// trading game.
    pub pendulum_g: f64,
    /// Pendulum's dynamics: `"v1"` (Gymnasium's `Pendulum-v1`: the speed is clipped, then the
    /// angle moves) or `"v0"` (old Gym: the speed is clipped after the angle moves). Unused by
    /// the trading game.
    pub pendulum_version: PendulumVersion,
    /// How the Pendulum actor expresses its spread: `"variance_head"` (the book's
    /// state-dependent `Dense(A, softplus) + 1e-4` variance), `"log_std"` (a learned,
    /// state-independent log standard deviation) or `"state_dependent"` (gSDE, as
    /// Stable-Baselines3's `use_sde`: the noise is a linear function of the actor's last hidden
    /// features, through an exploration matrix drawn every `sde_sample_freq` steps; a2c, a3c
    /// and ppo only). Default: `"variance_head"`. Unused by the trading agent (see
    /// `initial_variance`).
    #[serde(default = "defaults::spread")]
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
    /// Factor (> 0) on the initial weights of the actor's mean head (Pendulum and trading
    /// agents); a small one starts near a zero mean. Default: 1, the book's initialisation.
    #[serde(default = "defaults::one_f64")]
    pub mean_init_scale: f64,
    /// Whether the Pendulum actor bounds its mean with `tanh(...) * action_bound` (the book);
    /// false: an unbounded mean (actions are still clipped). Default: true.
    #[serde(default = "defaults::yes")]
    pub squash_mean: bool,
    /// A2C and A3C: environments stepped together (per worker in A3C), 1 to 10000; each update
    /// learns from `n_envs * n_steps` transitions. The book learner steps one. Default: 1.
    #[serde(default = "defaults::one")]
    pub n_envs: usize,
    /// A2C and A3C: steps per environment in each rollout, 1 to 100000. Default: 5.
    #[serde(default = "defaults::n_steps")]
    pub n_steps: usize,
    /// A2C and A3C: GAE's lambda, in [0, 1]; 1 gives plain n-step returns. Default: 1.
    #[serde(default = "defaults::gae_lambda")]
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
    #[serde(default = "defaults::value_loss_coef")]
    pub value_loss_coef: f64,
    /// Largest global gradient norm of an update, >= 0 (0 turns clipping off); every learner.
    /// Default: 0.
    #[serde(default)]
    pub max_grad_norm: f64,
    /// The optimiser of both networks, every learner: `"adam"` (Keras's epsilon placement,
    /// `adam_*`) or `"rmsprop"` (PyTorch's, `rmsprop_*`). Default: `"adam"`.
    #[serde(default = "defaults::optimizer")]
    pub optimizer: OptimizerKind,
    /// RMSprop's squared-gradient decay, in [0, 1); used with `optimizer = "rmsprop"` only.
    /// Default: 0.99.
    #[serde(default = "defaults::rmsprop_alpha")]
    pub rmsprop_alpha: f64,
    /// RMSprop's epsilon (> 0); used with `optimizer = "rmsprop"` only. Default: 1e-5.
    #[serde(default = "defaults::rmsprop_eps")]
    pub rmsprop_eps: f64,
    /// How the learning rates change: `"constant"`, or `"linear"` from `actor_lr` and
    /// `critic_lr` down to 0 at `max_steps` (A2C and A3C with `max_steps > 0` only).
    /// Default: `"constant"`.
    #[serde(default)]
    pub lr_schedule: LrSchedule,
    /// A2C and A3C on Pendulum: normalise observations with running statistics (saved with
    /// the model, frozen at evaluation). Refused by the book learner and the trading agent.
    /// Default: false.
    #[serde(default)]
    pub normalize_observations: bool,
    /// Bound (> 0) of normalised observations; used with `normalize_observations` only.
    /// Default: 10.
    #[serde(default = "defaults::observation_clip")]
    pub observation_clip: f64,
    /// A2C and A3C: divide rewards (after `reward_scale`) by the running standard deviation of
    /// the discounted return. Refused by the book learner. Default: false.
    #[serde(default)]
    pub normalize_rewards: bool,
    /// Environment steps (over all environments and workers) after which the run stops; 0: no
    /// limit (`max_episodes` stops it). Also the end of `lr_schedule = "linear"`. Default: 0.
    #[serde(default)]
    pub max_steps: u64,
    /// Environment steps between deterministic evaluations (mean actions, on an environment of
    /// their own, in `evals.csv`); 0: no evaluation. Every learner. Default: 0.
    #[serde(default)]
    pub eval_every_steps: u64,
    /// Episodes of each evaluation, 1 to 100000: every evaluation of a run plays the same start
    /// states (its environment is seeded once from the run's seed), so successive evaluations
    /// differ only by the policy. Default: 100.
    #[serde(default = "defaults::eval_episodes")]
    pub eval_episodes: usize,
    /// The run stops once an evaluation's mean return reaches this (a finite number).
    /// Default: none, no such rule.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_eval_return: Option<f64>,
    /// Environment steps between checkpoints (with the resume file); 0: only at the end. A3C
    /// writes only the final one. Default: 50000.
    #[serde(default = "defaults::checkpoint_every_steps")]
    pub checkpoint_every_steps: u64,
    /// Keep every regular checkpoint, not only the latest: each is also written to the run
    /// folder's `checkpoints/step-NNNNNNNN/` (`checkpoint.json` and `.safetensors`, readable
    /// wherever a run folder is, for example by `a2c backtest`), so that a checkpoint can be
    /// chosen afterwards on validation data (`a2c walk-forward` does). Default: false.
    #[serde(default)]
    pub keep_checkpoints: bool,
    /// Write TensorBoard event files into the run folder's `tb/` (`tensorboard --logdir
    /// runs/`): every episode's score and rolling mean, every evaluation's mean and standard
    /// error, and at most every 1000 steps the losses, the policy's entropy (A2C, PPO), the
    /// learning rate, the gradient norm (where clipping is on) and the steps per second (the
    /// book learner, A2C and PPO; A3C's workers log episodes and evaluations only).
    /// Default: true.
    #[serde(default = "defaults::yes")]
    pub tensorboard: bool,
    /// A3C only: worker threads, each with its own environments and model copy, 1 to 256.
    /// Default: 1.
    #[serde(default = "defaults::one")]
    pub workers: usize,
    /// PPO only: passes over each rollout, 1 to 1000. Default: 10.
    #[serde(default = "defaults::ppo_epochs")]
    pub ppo_epochs: usize,
    /// PPO only: transitions per minibatch step, 1 to 10000000 (the last minibatch of an epoch
    /// may be smaller; one larger than the rollout is the whole rollout). Default: 64.
    #[serde(default = "defaults::minibatch_size")]
    pub minibatch_size: usize,
    /// PPO only: how far the probability ratio of the new to the collecting policy may move
    /// from 1 before the objective stops rewarding it, in (0, 1]. Default: 0.2.
    #[serde(default = "defaults::clip_range")]
    pub clip_range: f64,
    /// PPO only: how far a state's value may move from its value at collection time in the
    /// clipped value loss (OpenAI baselines' form); leave the key out for the plain squared
    /// error. Default: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clip_range_vf: Option<f64>,
    /// Trading game: stocks drawn at each reset, 1 to 10000 (at most the stocks of the data;
    /// `--universe` sets it). Default: none, all stocks of the data up to 100 (the book).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub universe_size: Option<usize>,
    /// Trading game: the first day of data, `"YYYY-MM-DD"` (`--from` sets it).
    /// Default: `"2005-01-01"`.
    #[serde(default = "defaults::data_from")]
    pub data_from: String,
    /// Trading game: the last day of data, `"YYYY-MM-DD"`, not before `data_from` (`--to` sets
    /// it). Default: none, the end of the data.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub data_to: Option<String>,
    /// Trading game: costs in basis points of the value traded (the turnover), 0 to 10000
    /// (`--cost-bps` sets it). Default: 0, the book's.
    #[serde(default)]
    pub cost_bps: f64,
    /// Trading game: the largest gross exposure `sum |w|`, in (0, 10000]; larger allocations
    /// are scaled down to it. Default: none, no limit (the book).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_gross_exposure: Option<f64>,
    /// Trading game: the annual rate cash earns, a fraction from 0 to 1 (0.02 is 2%, accrued
    /// over 252 days a year): each day the uninvested part `max(0, 1 - sum |w|)` earns
    /// `risk_free_rate / 252`, and Sharpe and Sortino ratios are computed on the returns in
    /// excess of it. Default: 0, the book's.
    #[serde(default)]
    pub risk_free_rate: f64,
    /// Trading game: the annual rate paid on the gross exposure above 1 (money borrowed to
    /// hold it), a fraction from 0 to 1: each day `max(0, sum |w| - 1)` pays
    /// `financing_rate / 252`. Default: 0, the book's.
    #[serde(default)]
    pub financing_rate: f64,
    /// Trading game: how a day's portfolio return (net of costs) becomes a reward:
    /// `"rolling_sharpe"` (the book's mean / (std + 1e-4) of the last 20 daily returns),
    /// `"log_return"` (`ln(1 + return)`), `"excess_log_return"` (`ln(1 + return)` minus the
    /// same for equal weight rebalanced daily over the same stocks, net of the same costs) or
    /// `{ differential_sharpe = { eta = 0.01 } }` (Moody and Saffell's, `eta` in (0, 1]) or
    /// `{ mean_variance = { risk_aversion = 5.0 } }` (`R - risk_aversion * R^2 / 2`, a
    /// risk-averse investor's daily utility, `risk_aversion` in [0, 1000]).
    /// Default: `"rolling_sharpe"`.
    #[serde(default)]
    pub reward: Reward,
    /// Trading game: how the agent's action becomes an allocation: `"direct"` (the action is
    /// the weights, the book's) or `{ residual = { max_tilt = 1.0 } }` (a tilt away from equal
    /// weight, `w_i = (1 + max_tilt * a_i) / N` over the N stocks, `max_tilt` in (0, 100]: an
    /// action of zero is equal weight) or `{ managed_residual = { max_tilt = 1.0 } }` (the same
    /// tilt away from the volatility-managed equal weight, `w_i = m (1 + max_tilt * a_i) / N`,
    /// where `m = min(2, var_100 / var_21)` is the ratio of equal weight's variance over the
    /// window's 100 days to that over its last 21, as the `volatility-managed` baseline
    /// invests: an action of zero is that baseline). Default: `"direct"`.
    #[serde(default)]
    pub allocation: Allocation,
    /// Trading game: start each episode at a random window (such that a full
    /// `max_episode_steps` episode fits); false: at the first window, as the book does.
    /// Default: false.
    #[serde(default)]
    pub random_start: bool,
    /// Trading agent: units of the LSTM layers of the shared trunk, 1 to 4 layers of 1 to 1024
    /// (each but the last outputs every day, the last only the last day). Default: the book's
    /// `[120, 100]`.
    #[serde(default = "defaults::lstm_units")]
    pub lstm_units: Vec<usize>,
    /// Trading agent: units of the actor's relu layer, before the tanh mean and softplus
    /// variance heads, 1 to 4096. Default: the book's 100.
    #[serde(default = "defaults::actor_hidden_units")]
    pub actor_hidden_units: usize,
    /// Trading agent: units of the critic's relu layer, before the linear value, 1 to 4096.
    /// Default: the book's 30.
    #[serde(default = "defaults::critic_hidden_units")]
    pub critic_hidden_units: usize,
    /// Trading agent: the policy's initial variance per weight, in (0.0002, 100] (set through
    /// the variance head's bias). Default: none, the book's zero-bias head (a standard
    /// deviation near 0.83).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_variance: Option<f64>,
    /// Trading agent: factor (> 0) on the daily returns before the LSTM sees them (and on
    /// the `features`). Default: 1, the book's (none).
    #[serde(default = "defaults::one_f64")]
    pub input_scale: f64,
    /// Trading agent: features of each day the agent computes from its window of returns and
    /// reads beside them, a list of distinct names: `"volatility"` (each stock's trailing
    /// 20-day volatility), `"market"` (the market's trailing 20-day volatility and its
    /// drawdown within the window), `"momentum"` (each stock's mean daily return over the
    /// window but its last 21 days) and `"momentum_rank"` (each stock's rank of that
    /// momentum among the stocks, in `[-1, 1]` times 0.01); see `src/market/features.rs`.
    /// Default: `[]`, the returns alone (the book).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub features: Vec<Feature>,
    /// Trading game: the action has one coordinate more than the stocks, `e` in `[-1, 1]`,
    /// and the portfolio invests the share `(1 + e) / 2` of the allocation the other
    /// coordinates ask for, holding the rest in cash (an exposure overlay: the agent can lower
    /// its exposure, not only tilt between stocks). Default: false, the book's.
    #[serde(default)]
    pub exposure_action: bool,
}
