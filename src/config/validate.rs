//! Validation: every value of a [`Config`] checked against its allowed range, and the
//! settings that contradict each other refused, each with the key, the value and what was
//! expected.

use super::schema::{Algorithm, Config, ControlSettings, GameSettings, TradingSettings};
use crate::error::{Error, Result};
use crate::market::file::parse_iso_date;
use crate::policy::Spread;
use crate::text::quote;

/// The largest gravity accepted: beyond it the dynamics overflow (`3 g / 2` times the time step
/// stops being a meaningful speed change long before `f64` runs out).
pub const MAX_GRAVITY: f64 = 1e6;

impl Config {
    /// Checks every value against its allowed range.
    pub fn validate(&self, origin: &str) -> Result<()> {
        let fail = |key: &str, value: String, expected: &str| refuse(origin, key, value, expected);
        let positive = [
            ("actor_lr", self.learner.actor_lr),
            ("critic_lr", self.learner.critic_lr),
            ("adam_eps", self.learner.adam_eps),
            ("reward_scale", self.learner.reward_scale),
            ("rmsprop_eps", self.learner.rmsprop_eps),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return fail(key, v.to_string(), "a finite number > 0");
            }
        }
        if !(self.learner.gamma > 0.0 && self.learner.gamma <= 1.0) {
            return fail(
                "gamma",
                self.learner.gamma.to_string(),
                "a number in (0, 1]",
            );
        }
        for (key, v) in [
            ("adam_beta1", self.learner.adam_beta1),
            ("adam_beta2", self.learner.adam_beta2),
            ("rmsprop_alpha", self.learner.rmsprop_alpha),
        ] {
            if !(0.0..1.0).contains(&v) {
                return fail(key, v.to_string(), "a number in [0, 1)");
            }
        }
        for (key, v) in [
            ("entropy_coef", self.learner.entropy_coef),
            ("value_loss_coef", self.learner.value_loss_coef),
            ("max_grad_norm", self.learner.max_grad_norm),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return fail(key, v.to_string(), "a finite number >= 0");
            }
        }
        if !(0.0..=1.0).contains(&self.learner.gae_lambda) {
            let v = self.learner.gae_lambda.to_string();
            return fail("gae_lambda", v, "a number in [0, 1]");
        }
        // Upper bounds keep a typo from asking for more memory than any machine has.
        for (key, v, max) in [
            ("max_episodes", self.run.max_episodes, 1_000_000_000_000),
            (
                "max_episode_steps",
                self.run.max_episode_steps,
                1_000_000_000_000,
            ),
            ("n_envs", self.learner.n_envs, 10_000),
            ("n_steps", self.learner.n_steps, 100_000),
            ("eval_episodes", self.run.eval_episodes, 100_000),
            ("workers", self.learner.workers, 256),
            ("ppo_epochs", self.learner.ppo_epochs, 1000),
            ("minibatch_size", self.learner.minibatch_size, 10_000_000),
            ("replay_capacity", self.learner.replay_capacity, 100_000_000),
            ("batch_size", self.learner.batch_size, 1_000_000),
            ("solve_window", self.run.solve_window, 1_000_000),
        ] {
            if !(1..=max).contains(&v) {
                return fail(
                    key,
                    v.to_string(),
                    &format!("a whole number from 1 to {max}"),
                );
            }
        }
        if !(self.learner.clip_range > 0.0 && self.learner.clip_range <= 1.0) {
            return fail(
                "clip_range",
                self.learner.clip_range.to_string(),
                "a number in (0, 1]",
            );
        }
        if let Some(v) = self
            .learner
            .clip_range_vf
            .filter(|v| !(v.is_finite() && *v > 0.0))
        {
            let expected = "a finite number > 0 (leave the key out for no value clipping)";
            return fail("clip_range_vf", v.to_string(), expected);
        }
        if self.learner.group_baseline
            && (self.learner.n_envs < 2
                || !matches!(self.run.algorithm, Algorithm::A2c | Algorithm::Ppo))
        {
            return fail(
                "group_baseline",
                "true".into(),
                "false, or algorithm \"a2c\" or \"ppo\" with n_envs of at least 2 (the \
                 baseline of an environment is the mean of the others at the same step)",
            );
        }
        if self.learner.n_envs * self.learner.n_steps > 10_000_000 {
            let v = format!("{} x {}", self.learner.n_envs, self.learner.n_steps);
            return fail(
                "n_envs x n_steps",
                v,
                "at most 10000000 transitions per rollout",
            );
        }
        if self.run.algorithm == Algorithm::Book && self.learner.normalize_rewards {
            // The book learner has no running statistics; silently ignoring the key would be
            // worse than saying so.
            return fail(
                "normalize_rewards",
                "true".into(),
                "false with algorithm \"book\" (a2c and a3c normalise)",
            );
        }
        if self.learner.batch_size > self.learner.replay_capacity {
            let expected = format!("at most replay_capacity ({})", self.learner.replay_capacity);
            return fail("batch_size", self.learner.batch_size.to_string(), &expected);
        }
        if let Some(v) = self.run.solve_threshold.filter(|v| !v.is_finite()) {
            let expected = "a finite number (leave the key out for none)";
            return fail("solve_threshold", v.to_string(), expected);
        }
        match &self.game {
            GameSettings::Control(control) => validate_control(control, self.run.algorithm, origin),
            GameSettings::Trading(trading) => validate_trading(trading, origin),
        }
    }
}

/// Checks the keys of a continuous-control game and its MLP, trained by `algorithm`.
fn validate_control(control: &ControlSettings, algorithm: Algorithm, origin: &str) -> Result<()> {
    let fail = |key: &str, value: String, expected: &str| refuse(origin, key, value, expected);
    let network = &control.network;
    for (key, v) in [
        ("mean_init_scale", network.mean_init_scale),
        ("observation_clip", network.observation_clip),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return fail(key, v.to_string(), "a finite number > 0");
        }
    }
    if !network.log_std_init.is_finite() {
        let v = network.log_std_init.to_string();
        return fail("log_std_init", v, "a finite number");
    }
    let layers = &network.hidden_layers;
    if layers.is_empty() || layers.contains(&0) {
        let expected = "a non-empty list of whole numbers >= 1, e.g. [64, 64]";
        return fail("hidden_layers", format!("{layers:?}"), expected);
    }
    if layers.len() > 16 || layers.iter().any(|&u| u > 65_536) {
        let expected = "at most 16 layers of at most 65536 units";
        return fail("hidden_layers", format!("{layers:?}"), expected);
    }
    if algorithm == Algorithm::Book && network.normalize_observations {
        return fail(
            "normalize_observations",
            "true".into(),
            "false with algorithm \"book\" (a2c and a3c normalise)",
        );
    }
    if network.sde_sample_freq > 100_000 {
        let v = network.sde_sample_freq.to_string();
        return fail("sde_sample_freq", v, "a whole number from 0 to 100000");
    }
    if algorithm == Algorithm::Book && network.policy_spread == Spread::StateDependent {
        return fail(
            "policy_spread",
            "\"state_dependent\"".into(),
            "\"variance_head\" or \"log_std\" with algorithm \"book\" (gSDE's exploration \
             matrices belong to the rollout learners a2c, a3c and ppo)",
        );
    }
    if let Some(v) = control.target_eval_return.filter(|v| !v.is_finite()) {
        let expected = "a finite number (leave the key out for none)";
        return fail("target_eval_return", v.to_string(), expected);
    }
    if !(0.0..=MAX_GRAVITY).contains(&control.pendulum_g) {
        let v = control.pendulum_g.to_string();
        let expected = format!("a number from 0 to {MAX_GRAVITY}");
        return fail("pendulum_g", v, &expected);
    }
    Ok(())
}

/// Checks the keys of the trading game and its LSTM agent.
fn validate_trading(trading: &TradingSettings, origin: &str) -> Result<()> {
    let network = &trading.network;
    if !(network.mean_init_scale.is_finite() && network.mean_init_scale > 0.0) {
        let v = network.mean_init_scale.to_string();
        return refuse(origin, "mean_init_scale", v, "a finite number > 0");
    }
    let fail = |key: &str, value: String, expected: &str| refuse(origin, key, value, expected);
    if let Some(n) = trading.universe_size.filter(|n| !(1..=10_000).contains(n)) {
        return fail(
            "universe_size",
            n.to_string(),
            "a whole number from 1 to 10000",
        );
    }
    let from = parse_iso_date(&trading.data_from);
    if from.is_none() {
        return fail(
            "data_from",
            format!("{:?}", trading.data_from),
            "a date YYYY-MM-DD",
        );
    }
    if let Some(to) = &trading.data_to {
        match parse_iso_date(to) {
            None => return fail("data_to", format!("{to:?}"), "a date YYYY-MM-DD"),
            Some(day) if Some(day) < from => {
                let expected = format!("a date on or after data_from ({})", trading.data_from);
                return fail("data_to", format!("{to:?}"), &expected);
            }
            Some(_) => {}
        }
    }
    if !(trading.cost_bps.is_finite() && (0.0..=10_000.0).contains(&trading.cost_bps)) {
        return fail(
            "cost_bps",
            trading.cost_bps.to_string(),
            "a number from 0 to 10000",
        );
    }
    if let Some(g) = trading
        .max_gross_exposure
        .filter(|g| !(g.is_finite() && (0.0..=10_000.0).contains(g) && *g > 0.0))
    {
        return fail(
            "max_gross_exposure",
            g.to_string(),
            "a number in (0, 10000]",
        );
    }
    for (key, rate) in [
        ("risk_free_rate", trading.risk_free_rate),
        ("financing_rate", trading.financing_rate),
    ] {
        if !(rate.is_finite() && (0.0..=1.0).contains(&rate)) {
            return fail(
                key,
                rate.to_string(),
                "an annual rate from 0 to 1 (0.02 is 2%)",
            );
        }
    }
    for check in [trading.allocation.check(), trading.reward.check()] {
        if let Err(e) = check {
            return fail(e.key, e.value.to_string(), e.expected);
        }
    }
    if network.lstm_units.is_empty()
        || network.lstm_units.len() > 4
        || network.lstm_units.iter().any(|&u| !(1..=1024).contains(&u))
    {
        let v = format!("{:?}", network.lstm_units);
        return fail(
            "lstm_units",
            v,
            "1 to 4 layers of 1 to 1024 units, e.g. [120, 100]",
        );
    }
    for (key, v) in [
        ("actor_hidden_units", network.actor_hidden_units),
        ("critic_hidden_units", network.critic_hidden_units),
    ] {
        if !(1..=4096).contains(&v) {
            return fail(key, v.to_string(), "a whole number from 1 to 4096");
        }
    }
    if let Some(v) = network
        .initial_variance
        .filter(|v| !(v.is_finite() && *v > 2e-4 && *v <= 100.0))
    {
        return fail(
            "initial_variance",
            v.to_string(),
            "a number in (0.0002, 100]",
        );
    }
    if !(network.input_scale.is_finite() && network.input_scale > 0.0) {
        return fail(
            "input_scale",
            network.input_scale.to_string(),
            "a finite number > 0",
        );
    }
    let mut features = network.features.clone();
    features.sort_unstable();
    features.dedup();
    if features.len() != network.features.len() {
        let names: Vec<&str> = network.features.iter().map(|f| f.name()).collect();
        return fail(
            "features",
            format!("{names:?}"),
            "distinct names, each at most once",
        );
    }
    Ok(())
}

/// The error for `key` holding `value` where `expected` was wanted, from `origin`.
fn refuse(origin: &str, key: &str, value: String, expected: &str) -> Result<()> {
    Err(Error::Config {
        origin: origin.to_string(),
        message: format!("`{key}` = {}: expected {expected}", quote(&value)),
    })
}
