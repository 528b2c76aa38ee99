//! The settings stage: the one place where a validated [`Config`] becomes the settings struct
//! of each component (learner, optimisers, network shapes, game, environment), the way
//! ripgrep turns its low-level flags into high-level arguments. Components take their own
//! settings, never the whole config, so what each one depends on is visible in its type.

use super::schema::Config;
use crate::algo::{A2cSettings, BookSettings, OptimizationSettings, PpoSettings};
use crate::env::portfolio::PortfolioSettings;
use crate::env::{EnvSpec, PendulumSettings};
use crate::market::file::parse_iso_date;
use crate::market::trading::TradingRules;
use crate::market::DateRange;
use crate::nn::{OptimizerKind, OptimizerSettings, UpdateRule};
use crate::policy::{LstmShape, MlpShape};

impl Config {
    /// The A2C learner's settings (also A3C's workers' and the rollout collector's).
    pub fn a2c_settings(&self) -> A2cSettings {
        A2cSettings {
            gamma: self.gamma,
            gae_lambda: self.gae_lambda,
            n_steps: self.n_steps,
            entropy_coef: self.entropy_coef,
            value_loss_coef: self.value_loss_coef,
            normalize_advantage: self.normalize_advantage,
            group_baseline: self.group_baseline,
            log_density: self.log_density,
            reward_scale: self.reward_scale,
            normalize_rewards: self.normalize_rewards,
            time_limit_is_terminal: self.time_limit_is_terminal,
            store_clipped_action: self.store_clipped_action,
            sde_sample_freq: self.sde_sample_freq,
        }
    }

    /// The PPO learner's settings (A2C's, and its epochs, minibatches and clipping).
    pub fn ppo_settings(&self) -> PpoSettings {
        PpoSettings {
            rollout: self.a2c_settings(),
            epochs: self.ppo_epochs,
            minibatch_size: self.minibatch_size,
            clip_range: self.clip_range,
            clip_range_vf: self.clip_range_vf,
        }
    }

    /// The book learner's settings.
    pub fn book_settings(&self) -> BookSettings {
        BookSettings {
            gamma: self.gamma,
            entropy_coef: self.entropy_coef,
            batch_size: self.batch_size,
            log_density: self.log_density,
            replay_capacity: self.replay_capacity,
        }
    }

    /// The settings of the actor's and the critic's optimisers.
    pub fn optimization(&self) -> OptimizationSettings {
        OptimizationSettings {
            actor: self.optimizer_settings(self.actor_lr),
            critic: self.optimizer_settings(self.critic_lr),
            lr_schedule: self.lr_schedule,
            max_grad_norm: self.max_grad_norm,
        }
    }

    /// The optimiser settings for a network with learning rate `lr`.
    fn optimizer_settings(&self, lr: f64) -> OptimizerSettings {
        match self.optimizer {
            OptimizerKind::Adam => OptimizerSettings {
                rule: UpdateRule::Adam {
                    beta1: self.adam_beta1,
                    beta2: self.adam_beta2,
                },
                lr,
                eps: self.adam_eps,
            },
            OptimizerKind::Rmsprop => OptimizerSettings {
                rule: UpdateRule::Rmsprop {
                    alpha: self.rmsprop_alpha,
                },
                lr,
                eps: self.rmsprop_eps,
            },
        }
    }

    /// The MLP actor-critic's shape for observations of `observation_size` values and
    /// `action_size` actions bounded by `action_bound`.
    pub fn mlp_shape(
        &self,
        observation_size: usize,
        action_size: usize,
        action_bound: f64,
    ) -> MlpShape {
        MlpShape {
            observation_size,
            action_size,
            hidden_layers: self.hidden_layers.clone(),
            action_bound,
            spread: self.policy_spread,
            log_std_init: self.log_std_init,
            mean_init_scale: self.mean_init_scale,
            squash_mean: self.squash_mean,
        }
    }

    /// The LSTM trading agent's shape for `stocks` stocks observed over `lookback` days.
    pub fn lstm_shape(&self, stocks: usize, lookback: usize) -> LstmShape {
        LstmShape {
            stocks,
            lookback,
            lstm_units: self.lstm_units.clone(),
            actor_hidden: self.actor_hidden_units,
            critic_hidden: self.critic_hidden_units,
            mean_init_scale: self.mean_init_scale,
            initial_variance: self.initial_variance,
            input_scale: self.input_scale,
            features: self.features.clone(),
            exposure_action: self.exposure_action,
        }
    }

    /// The days of price data the trading game is played on.
    pub fn date_range(&self) -> DateRange {
        // `Config::validate` has checked both dates.
        DateRange {
            from: parse_iso_date(&self.data_from),
            to: self.data_to.as_deref().and_then(parse_iso_date),
        }
    }

    /// The rules of trading: costs and the exposure limit.
    pub fn trading_rules(&self) -> TradingRules {
        TradingRules {
            cost_bps: self.cost_bps,
            max_gross_exposure: self.max_gross_exposure,
            risk_free_rate: self.risk_free_rate,
            financing_rate: self.financing_rate,
            ..TradingRules::default()
        }
    }

    /// The trading game's settings.
    pub fn portfolio_settings(&self) -> PortfolioSettings {
        PortfolioSettings {
            universe_size: self.universe_size,
            trading: self.trading_rules(),
            allocation: self.allocation,
            exposure_action: self.exposure_action,
            reward: self.reward,
            random_start: self.random_start,
            max_episode_steps: Some(self.max_episode_steps),
        }
    }
}

impl EnvSpec {
    /// The Pendulum of `config` (physics and time limit).
    pub fn pendulum_from(config: &Config) -> Self {
        EnvSpec::Pendulum {
            settings: PendulumSettings {
                g: config.pendulum_g,
                version: config.pendulum_version,
            },
            max_episode_steps: config.max_episode_steps,
        }
    }
}
