//! Validation: every value of a [`Config`] checked against its allowed range, and the
//! settings that contradict each other refused, each with the key, the value and what was
//! expected.

use super::schema::{Algorithm, Config};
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
            ("ppo_epochs", self.ppo_epochs, 1000),
            ("minibatch_size", self.minibatch_size, 10_000_000),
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
        if self.sde_sample_freq > 100_000 {
            let v = self.sde_sample_freq.to_string();
            return fail("sde_sample_freq", v, "a whole number from 0 to 100000");
        }
        if self.algorithm == Algorithm::Book && self.policy_spread == Spread::StateDependent {
            return fail(
                "policy_spread",
                "\"state_dependent\"".into(),
                "\"variance_head\" or \"log_std\" with algorithm \"book\" (gSDE's exploration \
                 matrices belong to the rollout learners a2c, a3c and ppo)",
            );
        }
        if !(self.clip_range > 0.0 && self.clip_range <= 1.0) {
            return fail(
                "clip_range",
                self.clip_range.to_string(),
                "a number in (0, 1]",
            );
        }
        if let Some(v) = self.clip_range_vf.filter(|v| !(v.is_finite() && *v > 0.0)) {
            let expected = "a finite number > 0 (leave the key out for no value clipping)";
            return fail("clip_range_vf", v.to_string(), expected);
        }
        if self.group_baseline
            && (self.n_envs < 2 || !matches!(self.algorithm, Algorithm::A2c | Algorithm::Ppo))
        {
            return fail(
                "group_baseline",
                "true".into(),
                "false, or algorithm \"a2c\" or \"ppo\" with n_envs of at least 2 (the \
                 baseline of an environment is the mean of the others at the same step)",
            );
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
        for (key, rate) in [
            ("risk_free_rate", self.risk_free_rate),
            ("financing_rate", self.financing_rate),
        ] {
            if !(rate.is_finite() && (0.0..=1.0).contains(&rate)) {
                return fail(
                    key,
                    rate.to_string(),
                    "an annual rate from 0 to 1 (0.02 is 2%)",
                );
            }
        }
        for check in [self.allocation.check(), self.reward.check()] {
            if let Err(e) = check {
                return fail(e.key, e.value.to_string(), e.expected);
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
        let mut features = self.features.clone();
        features.sort_unstable();
        features.dedup();
        if features.len() != self.features.len() {
            let names: Vec<&str> = self.features.iter().map(|f| f.name()).collect();
            return fail(
                "features",
                format!("{names:?}"),
                "distinct names, each at most once",
            );
        }
        Ok(())
    }
}

/// The error for `key` holding `value` where `expected` was wanted, from `origin`.
fn refuse(origin: &str, key: &str, value: String, expected: &str) -> Result<()> {
    Err(Error::Config {
        origin: origin.to_string(),
        message: format!("`{key}` = {}: expected {expected}", quote(&value)),
    })
}
