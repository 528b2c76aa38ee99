//! Run settings: presets, TOML files and `--set key=value` overrides, validated with messages
//! that name where a bad value came from and what was expected.
//!
//! A config is flat: every key is one setting with a self-explaining name. A preset is just a
//! set of values (the TOML files in `presets/`, embedded in the binary); a user file or an
//! override replaces single values on top of it, so a user file may be partial.

use crate::env::portfolio::Reward;
use crate::env::PendulumVersion;
use crate::error::{Error, Result};
use crate::market::file::parse_iso_date;
use crate::nn::{OptimizerKind, OptimizerSettings};
use crate::policy::{LogDensity, Spread};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The largest gravity accepted: beyond it the dynamics overflow (`3 g / 2` times the time step
/// stops being a meaningful speed change long before `f64` runs out).
pub const MAX_GRAVITY: f64 = 1e6;

/// The presets shipped with the project: name, TOML text.
pub const PRESETS: &[(&str, &str)] = &[
    ("book", include_str!("../presets/book.toml")),
    ("a2c", include_str!("../presets/a2c.toml")),
    ("a3c", include_str!("../presets/a3c.toml")),
    ("trade-book", include_str!("../presets/trade-book.toml")),
    ("trade-a2c", include_str!("../presets/trade-a2c.toml")),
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

/// How the learning rates change over a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LrSchedule {
    /// The configured rates throughout.
    #[default]
    Constant,
    /// Linearly from the configured rates down to zero at `max_steps`.
    Linear,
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

impl Config {
    /// The named preset.
    pub fn preset(name: &str) -> Result<Self> {
        let Some((_, text)) = PRESETS.iter().find(|(n, _)| *n == name) else {
            let names: Vec<&str> = PRESETS.iter().map(|(n, _)| *n).collect();
            return Err(Error::Argument(format!(
                "unknown preset `{name}`; the presets are: {}",
                names.join(", ")
            )));
        };
        let origin = format!("preset {name}");
        let table = parse_table(text, &origin)?;
        let config = Config::deserialize(toml::Value::Table(table)).map_err(|e| Error::Config {
            origin: origin.clone(),
            message: e.to_string(),
        })?;
        config.validate(&origin)?;
        Ok(config)
    }

    /// Replaces the values that the TOML `text` sets; `origin` names the text in messages.
    pub fn merge_toml(&self, text: &str, origin: &str) -> Result<Self> {
        let user = parse_table(text, origin)?;
        let mut config = self.clone();
        for (key, value) in user {
            let line = line_of_key(text, &key);
            let origin = match line {
                Some(line) => format!("{origin}, line {line}"),
                None => origin.to_string(),
            };
            config = config.with_value(&key, value, &origin)?;
        }
        Ok(config)
    }

    /// Replaces the values set in the TOML file at `path`.
    pub fn merge_file(&self, path: &Path) -> Result<Self> {
        self.merge_toml(&read_text(path)?, &path.display().to_string())
    }

    /// The config of a Pendulum run: `preset` (if given), else the preset named by the file's
    /// `algorithm` key (so that a run's own `config.toml` reads back exactly, keys it leaves
    /// out included), else `book`; then the values of `file`. Returns the preset's name too.
    pub fn load(preset: Option<&str>, file: Option<&Path>) -> Result<(String, Self)> {
        Self::load_for("", preset, file)
    }

    /// The config of a trading run, as [`Config::load`] but from the `trade-` presets
    /// (`--preset book` is `trade-book`). Returns the short preset name (`book`).
    pub fn load_trade(preset: Option<&str>, file: Option<&Path>) -> Result<(String, Self)> {
        if let Some(p) = preset.filter(|p| !PRESETS.iter().any(|(n, _)| *n == format!("trade-{p}")))
        {
            return Err(Error::Argument(format!(
                "unknown preset `{p}` for the trading game; its presets are: book, a2c"
            )));
        }
        let (name, config) = Self::load_for("trade-", preset, file)?;
        Ok((name.trim_start_matches("trade-").to_string(), config))
    }

    fn load_for(prefix: &str, preset: Option<&str>, file: Option<&Path>) -> Result<(String, Self)> {
        let text = file.map(read_text).transpose()?;
        let named_in_file = text
            .as_deref()
            .and_then(|t| t.parse::<toml::Table>().ok())
            .and_then(|t| t.get("algorithm")?.as_str().map(|a| format!("{prefix}{a}")))
            .filter(|a| PRESETS.iter().any(|(name, _)| name == a));
        let name = preset
            .map(|p| format!("{prefix}{p}"))
            .or(named_in_file)
            .unwrap_or_else(|| format!("{prefix}book"));
        let mut config = Config::preset(&name)?;
        if let (Some(text), Some(path)) = (text, file) {
            config = config.merge_toml(&text, &path.display().to_string())?;
        }
        Ok((name, config))
    }

    /// Applies one `key=value` override; the value is read as TOML (`0.95`, `true`, `"v0"`),
    /// and a bare word is taken as a string (`log_density=exact`).
    pub fn apply_override(&self, assignment: &str) -> Result<Self> {
        let origin = one_line(&format!("--set {assignment}"));
        let Some((key, raw)) = assignment.split_once('=') else {
            return Err(Error::Config {
                origin,
                message: "expected KEY=VALUE, for example --set gamma=0.95".into(),
            });
        };
        let (key, raw) = (key.trim(), raw.trim());
        let value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
            // A bare date (`data_from=2005-01-01`) is TOML's date type; the config holds text.
            Ok(t) if matches!(t.get("v"), Some(toml::Value::Datetime(_))) => {
                toml::Value::String(raw.to_string())
            }
            Ok(mut t) => t.remove("v").expect("the table has the key just parsed"),
            Err(_) => toml::Value::String(raw.to_string()),
        };
        self.with_value(key, value, &origin)
    }

    /// The config with `key` set to `value`, checked for type and range.
    fn with_value(&self, key: &str, value: toml::Value, origin: &str) -> Result<Self> {
        let known = known_keys();
        if !known.contains_key(key) {
            return Err(Error::Config {
                origin: origin.to_string(),
                message: one_line(&unknown_key_message(key, &known)),
            });
        }
        let mut table = self.to_table();
        table.insert(key.to_string(), value.clone());
        let config = Config::deserialize(toml::Value::Table(table)).map_err(|e| Error::Config {
            origin: origin.to_string(),
            message: one_line(&format!("`{key}` = {value}: {}", e.message())),
        })?;
        config.validate(origin)?;
        Ok(config)
    }

    /// The config as a TOML table.
    fn to_table(&self) -> toml::Table {
        toml::Table::try_from(self).expect("a config always serialises")
    }

    /// The config as TOML text, as the run folder keeps it.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a config always serialises")
    }

    /// Checks every value against its allowed range.
    pub fn validate(&self, origin: &str) -> Result<()> {
        let fail = |key: &str, value: String, expected: &str| refuse(origin, key, value, expected);
        let positive = [
            ("actor_lr", self.actor_lr),
            ("critic_lr", self.critic_lr),
            ("adam_eps", self.adam_eps),
            ("reward_scale", self.reward_scale),
            ("rmsprop_eps", self.rmsprop_eps),
            ("observation_clip", self.observation_clip),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return fail(key, v.to_string(), "a finite number > 0");
            }
        }
        if !(self.gamma > 0.0 && self.gamma <= 1.0) {
            return fail("gamma", self.gamma.to_string(), "a number in (0, 1]");
        }
        for (key, v) in [
            ("adam_beta1", self.adam_beta1),
            ("adam_beta2", self.adam_beta2),
            ("rmsprop_alpha", self.rmsprop_alpha),
        ] {
            if !(0.0..1.0).contains(&v) {
                return fail(key, v.to_string(), "a number in [0, 1)");
            }
        }
        for (key, v) in [
            ("entropy_coef", self.entropy_coef),
            ("value_loss_coef", self.value_loss_coef),
            ("max_grad_norm", self.max_grad_norm),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return fail(key, v.to_string(), "a finite number >= 0");
            }
        }
        if !(0.0..=1.0).contains(&self.gae_lambda) {
            let v = self.gae_lambda.to_string();
            return fail("gae_lambda", v, "a number in [0, 1]");
        }
        if !(self.mean_init_scale.is_finite() && self.mean_init_scale > 0.0) {
            let v = self.mean_init_scale.to_string();
            return fail("mean_init_scale", v, "a finite number > 0");
        }
        if !self.log_std_init.is_finite() {
            let v = self.log_std_init.to_string();
            return fail("log_std_init", v, "a finite number");
        }
        if self.hidden_layers.is_empty() || self.hidden_layers.contains(&0) {
            let v = format!("{:?}", self.hidden_layers);
            return fail(
                "hidden_layers",
                v,
                "a non-empty list of whole numbers >= 1, e.g. [64, 64]",
            );
        }
        // Upper bounds keep a typo from asking for more memory than any machine has.
        for (key, v, max) in [
            ("max_episodes", self.max_episodes, 1_000_000_000_000),
            (
                "max_episode_steps",
                self.max_episode_steps,
                1_000_000_000_000,
            ),
            ("n_envs", self.n_envs, 10_000),
            ("n_steps", self.n_steps, 100_000),
            ("eval_episodes", self.eval_episodes, 100_000),
            ("workers", self.workers, 256),
            ("replay_capacity", self.replay_capacity, 100_000_000),
            ("batch_size", self.batch_size, 1_000_000),
            ("solve_window", self.solve_window, 1_000_000),
        ] {
            if !(1..=max).contains(&v) {
                return fail(
                    key,
                    v.to_string(),
                    &format!("a whole number from 1 to {max}"),
                );
            }
        }
        if self.algorithm == Algorithm::Book {
            // The book learner has no running statistics; silently ignoring these would be
            // worse than saying so.
            for (key, on) in [
                ("normalize_observations", self.normalize_observations),
                ("normalize_rewards", self.normalize_rewards),
            ] {
                if on {
                    return fail(
                        key,
                        "true".into(),
                        "false with algorithm \"book\" (a2c and a3c normalise)",
                    );
                }
            }
        }
        if self.n_envs * self.n_steps > 10_000_000 {
            let v = format!("{} x {}", self.n_envs, self.n_steps);
            return fail(
                "n_envs x n_steps",
                v,
                "at most 10000000 transitions per rollout",
            );
        }
        if self.hidden_layers.len() > 16 || self.hidden_layers.iter().any(|&u| u > 65_536) {
            let v = format!("{:?}", self.hidden_layers);
            return fail(
                "hidden_layers",
                v,
                "at most 16 layers of at most 65536 units",
            );
        }
        if self.batch_size > self.replay_capacity {
            let expected = format!("at most replay_capacity ({})", self.replay_capacity);
            return fail("batch_size", self.batch_size.to_string(), &expected);
        }
        for (key, v) in [
            ("solve_threshold", self.solve_threshold),
            ("target_eval_return", self.target_eval_return),
        ] {
            if let Some(v) = v.filter(|v| !v.is_finite()) {
                return fail(
                    key,
                    v.to_string(),
                    "a finite number (leave the key out for none)",
                );
            }
        }
        self.validate_trading(origin)?;
        if !(0.0..=MAX_GRAVITY).contains(&self.pendulum_g) {
            let v = self.pendulum_g.to_string();
            return fail(
                "pendulum_g",
                v,
                &format!("a number from 0 to {MAX_GRAVITY}"),
            );
        }
        Ok(())
    }

    /// Checks the keys of the trading game and agent.
    fn validate_trading(&self, origin: &str) -> Result<()> {
        let fail = |key: &str, value: String, expected: &str| refuse(origin, key, value, expected);
        if let Some(n) = self.universe_size.filter(|n| !(1..=10_000).contains(n)) {
            return fail(
                "universe_size",
                n.to_string(),
                "a whole number from 1 to 10000",
            );
        }
        let from = parse_iso_date(&self.data_from);
        if from.is_none() {
            return fail(
                "data_from",
                format!("{:?}", self.data_from),
                "a date YYYY-MM-DD",
            );
        }
        if let Some(to) = &self.data_to {
            match parse_iso_date(to) {
                None => return fail("data_to", format!("{to:?}"), "a date YYYY-MM-DD"),
                Some(day) if Some(day) < from => {
                    let expected = format!("a date on or after data_from ({})", self.data_from);
                    return fail("data_to", format!("{to:?}"), &expected);
                }
                Some(_) => {}
            }
        }
        if !(self.cost_bps.is_finite() && (0.0..=10_000.0).contains(&self.cost_bps)) {
            return fail(
                "cost_bps",
                self.cost_bps.to_string(),
                "a number from 0 to 10000",
            );
        }
        if let Some(g) = self
            .max_gross_exposure
            .filter(|g| !(g.is_finite() && (0.0..=10_000.0).contains(g) && *g > 0.0))
        {
            return fail(
                "max_gross_exposure",
                g.to_string(),
                "a number in (0, 10000]",
            );
        }
        if let Reward::DifferentialSharpe { eta } = self.reward {
            if !(eta > 0.0 && eta <= 1.0) {
                return fail(
                    "reward.differential_sharpe.eta",
                    eta.to_string(),
                    "a number in (0, 1]",
                );
            }
        }
        if self.lstm_units.is_empty()
            || self.lstm_units.len() > 4
            || self.lstm_units.iter().any(|&u| !(1..=1024).contains(&u))
        {
            let v = format!("{:?}", self.lstm_units);
            return fail(
                "lstm_units",
                v,
                "1 to 4 layers of 1 to 1024 units, e.g. [120, 100]",
            );
        }
        for (key, v) in [
            ("actor_hidden_units", self.actor_hidden_units),
            ("critic_hidden_units", self.critic_hidden_units),
        ] {
            if !(1..=4096).contains(&v) {
                return fail(key, v.to_string(), "a whole number from 1 to 4096");
            }
        }
        if let Some(v) = self
            .initial_variance
            .filter(|v| !(v.is_finite() && *v > 2e-4 && *v <= 100.0))
        {
            return fail(
                "initial_variance",
                v.to_string(),
                "a number in (0.0002, 100]",
            );
        }
        if !(self.input_scale.is_finite() && self.input_scale > 0.0) {
            return fail(
                "input_scale",
                self.input_scale.to_string(),
                "a finite number > 0",
            );
        }
        Ok(())
    }

    /// The optimiser settings for a network with learning rate `lr`.
    pub fn optimizer_settings(&self, lr: f64) -> OptimizerSettings {
        match self.optimizer {
            OptimizerKind::Adam => OptimizerSettings {
                kind: OptimizerKind::Adam,
                lr,
                beta1: self.adam_beta1,
                beta2: self.adam_beta2,
                eps: self.adam_eps,
            },
            OptimizerKind::Rmsprop => OptimizerSettings {
                kind: OptimizerKind::Rmsprop,
                lr,
                beta1: 0.0,
                beta2: self.rmsprop_alpha,
                eps: self.rmsprop_eps,
            },
        }
    }
}

/// The error for `key` holding `value` where `expected` was wanted, from `origin`.
fn refuse(origin: &str, key: &str, value: String, expected: &str) -> Result<()> {
    Err(Error::Config {
        origin: origin.to_string(),
        message: one_line(&format!("`{key}` = {value}: expected {expected}")),
    })
}

/// Every key a config can hold (optional ones included), as a table.
fn known_keys() -> toml::Table {
    let mut all = Config::preset("book").expect("the book preset is valid");
    all.solve_threshold = Some(0.0);
    all.target_eval_return = Some(0.0);
    all.universe_size = Some(1);
    all.data_to = Some(String::new());
    all.max_gross_exposure = Some(1.0);
    all.initial_variance = Some(1.0);
    all.to_table()
}

/// The UTF-8 text of the file at `path`.
fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::InvalidData => Error::bad_file(path, "is not UTF-8 text"),
        _ => Error::bad_file(path, format!("cannot be read: {e}")),
    })
}

fn parse_table(text: &str, origin: &str) -> Result<toml::Table> {
    text.parse::<toml::Table>().map_err(|e| {
        let place = e
            .span()
            .map(|span| format!(", line {}", text[..span.start].matches('\n').count() + 1))
            .unwrap_or_default();
        Error::Config {
            origin: format!("{origin}{place}"),
            message: one_line(&format!("not valid TOML: {}", e.message())),
        }
    })
}

/// `text` with its line breaks and other control characters escaped, so that a message
/// echoing a user's value stays on one line.
fn one_line(text: &str) -> String {
    text.chars()
        .flat_map(|c| {
            if c.is_control() {
                c.escape_default().collect::<Vec<_>>()
            } else {
                vec![c]
            }
        })
        .collect()
}

/// The 1-based line on which `key` is assigned in `text`, if it can be found.
fn line_of_key(text: &str, key: &str) -> Option<usize> {
    text.lines()
        .position(|line| {
            line.trim_start()
                .strip_prefix(key)
                .is_some_and(|rest| rest.trim_start().starts_with('='))
        })
        .map(|i| i + 1)
}

fn unknown_key_message(key: &str, table: &toml::Table) -> String {
    let nearest = table
        .keys()
        .map(|k| (strsim::levenshtein(key, k), k))
        .min()
        .filter(|(d, _)| *d <= 3);
    match nearest {
        Some((_, k)) => format!("unknown key `{key}`; did you mean `{k}`?"),
        None => {
            let keys: Vec<&str> = table.keys().map(String::as_str).collect();
            format!("unknown key `{key}`; the keys are: {}", keys.join(", "))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn book() -> Config {
        Config::preset("book").unwrap()
    }

    fn message(e: Error) -> String {
        assert!(e.is_bad_input(), "{e}");
        e.to_string()
    }

    #[test]
    fn the_book_preset_has_the_reference_values() {
        let c = book();
        assert_eq!(c.algorithm, Algorithm::Book);
        assert_eq!((c.gamma, c.actor_lr, c.critic_lr), (0.9, 1e-4, 1e-3));
        assert_eq!((c.adam_beta1, c.adam_beta2, c.adam_eps), (0.9, 0.999, 1e-7));
        assert_eq!(
            (c.replay_capacity, c.batch_size, c.reward_scale),
            (2000, 1, 0.1)
        );
        assert_eq!((c.max_episodes, c.max_episode_steps), (3000, 200));
        assert!(c.time_limit_is_terminal && c.store_clipped_action);
        assert_eq!(c.log_density, LogDensity::PdfPlusEpsilon);
        assert_eq!((c.solve_threshold, c.solve_window), (Some(-20.0), 10));
        assert_eq!(c.entropy_coef, 0.01);
        assert_eq!(c.hidden_layers, vec![30]);
        assert_eq!(c.policy_spread, Spread::VarianceHead);
        assert_eq!(c.optimizer, OptimizerKind::Adam);
    }

    #[test]
    fn overrides_set_values_of_each_type() {
        let c = book()
            .apply_override("gamma=0.95")
            .unwrap()
            .apply_override("log_density=exact")
            .unwrap()
            .apply_override("time_limit_is_terminal = false")
            .unwrap()
            .apply_override("pendulum_version=\"v0\"")
            .unwrap();
        assert_eq!(c.gamma, 0.95);
        assert_eq!(c.log_density, LogDensity::Exact);
        assert!(!c.time_limit_is_terminal);
        assert_eq!(c.pendulum_version, PendulumVersion::V0);
    }

    #[test]
    fn the_written_config_reads_back_identically() {
        let c = book().apply_override("seed=42").unwrap();
        assert_eq!(book().merge_toml(&c.to_toml(), "x").unwrap(), c);
    }

    #[test]
    fn unknown_keys_suggest_the_nearest() {
        let e = message(book().apply_override("gama=0.5").unwrap_err());
        assert!(e.contains("did you mean `gamma`"), "{e}");
        let e = message(
            book()
                .merge_toml("seed = 1\nactor_rl = 0.1\n", "my.toml")
                .unwrap_err(),
        );
        assert!(
            e.starts_with("my.toml, line 2:") && e.contains("`actor_lr`"),
            "{e}"
        );
    }

    #[test]
    fn wrong_types_and_ranges_name_the_key_and_expectation() {
        let e = message(book().apply_override("gamma=fast").unwrap_err());
        assert!(
            e.contains("--set gamma=fast") && e.contains("`gamma`"),
            "{e}"
        );
        let e = message(book().apply_override("gamma=1.5").unwrap_err());
        assert!(e.contains("(0, 1]"), "{e}");
        let e = message(book().apply_override("actor_lr=-1e-3").unwrap_err());
        assert!(e.contains("`actor_lr`") && e.contains("> 0"), "{e}");
        let e = message(book().apply_override("replay_capacity=0").unwrap_err());
        assert!(e.contains("from 1 to"), "{e}");
        let e = message(book().apply_override("batch_size=5000").unwrap_err());
        assert!(e.contains("replay_capacity"), "{e}");
        let e = message(book().apply_override("seed=-3").unwrap_err());
        assert!(e.contains("`seed`"), "{e}");
        let e = message(book().apply_override("nothing").unwrap_err());
        assert!(e.contains("KEY=VALUE"), "{e}");
        let e = message(book().merge_toml("gamma = [", "bad.toml").unwrap_err());
        assert!(
            e.contains("bad.toml, line 1") && e.contains("not valid TOML"),
            "{e}"
        );
        let e = message(book().merge_toml("\n\ngamma = 0\n", "z.toml").unwrap_err());
        assert!(e.starts_with("z.toml, line 3:"), "{e}");
    }

    #[test]
    fn a_run_config_reads_back_exactly_on_the_preset_it_names() {
        let a2c = Config::preset("a2c").unwrap();
        assert_eq!(a2c.solve_threshold, None);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("config.toml");
        std::fs::write(&path, a2c.to_toml()).unwrap();
        let (name, read) = Config::load(None, Some(&path)).unwrap();
        assert_eq!((name.as_str(), &read), ("a2c", &a2c));
        // An explicit preset still wins, and no file means the book.
        assert_eq!(Config::load(Some("book"), Some(&path)).unwrap().0, "book");
        assert_eq!(
            Config::load(None, None).unwrap().1,
            Config::preset("book").unwrap()
        );
    }

    #[test]
    fn unknown_preset_lists_the_presets() {
        let e = message(Config::preset("fast").unwrap_err());
        assert!(e.contains("book"), "{e}");
    }
}
