//! The run's section of a config: the learner's name, the seed, when a run stops, and what it
//! records (evaluations, checkpoints, TensorBoard).

use super::super::schema::Algorithm;
use serde::{Deserialize, Serialize};

/// When a run stops and what it records, for every game and learner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSettings {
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
    /// Environment steps (over all environments and workers) after which the run stops; 0: no
    /// limit (`max_episodes` stops it). Also the end of `lr_schedule = "linear"`. Default: 0.
    #[serde(default)]
    pub max_steps: u64,
    /// The run stops as solved once the mean score of the last `solve_window` episodes exceeds
    /// this (scores are sums of scaled rewards: with `reward_scale = 0.1`, -20 is a raw return
    /// of -200). Default: none, no such rule.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solve_threshold: Option<f64>,
    /// Episodes in the rolling mean of `scores.csv` and of `solve_threshold`'s rule (fewer at
    /// the start of the run), at least 1.
    pub solve_window: usize,
    /// Environment steps between deterministic evaluations (mean actions, on an environment of
    /// their own, in `evals.csv`); 0: no evaluation. Every learner. Default: 0.
    #[serde(default)]
    pub eval_every_steps: u64,
    /// Episodes of each evaluation, 1 to 100000: every evaluation of a run plays the same start
    /// states (its environment is seeded once from the run's seed), so successive evaluations
    /// differ only by the policy. Default: 100.
    #[serde(default = "super::defaults::eval_episodes")]
    pub eval_episodes: usize,
    /// Environment steps between checkpoints (with the resume file); 0: only at the end. A3C
    /// writes only the final one. Default: 50000.
    #[serde(default = "super::defaults::checkpoint_every_steps")]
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
    #[serde(default = "super::defaults::yes")]
    pub tensorboard: bool,
}
