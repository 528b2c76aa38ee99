//! The settings stage: the one place where a validated [`Config`] becomes the settings struct
//! of each component (learner, optimisers, network shapes, game, environment), the way
//! ripgrep turns its low-level flags into high-level arguments. Components take their own
//! settings, never the whole config, so what each one depends on is visible in its type.

use super::schema::{Config, GameSettings, MlpNetwork, TradingSettings};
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
        let sde_sample_freq = match &self.game {
            GameSettings::Control(control) => control.network.sde_sample_freq,
            GameSettings::Trading(_) => 0,
        };
        A2cSettings {
            gamma: self.learner.gamma,
            gae_lambda: self.learner.gae_lambda,
            n_steps: self.learner.n_steps,
            entropy_coef: self.learner.entropy_coef,
            value_loss_coef: self.learner.value_loss_coef,
            normalize_advantage: self.learner.normalize_advantage,
            group_baseline: self.learner.group_baseline,
            log_density: self.learner.log_density,
            reward_scale: self.learner.reward_scale,
            normalize_rewards: self.learner.normalize_rewards,
            time_limit_is_terminal: self.learner.time_limit_is_terminal,
            store_clipped_action: self.learner.store_clipped_action,
            sde_sample_freq,
        }
    }

    /// The PPO learner's settings (A2C's, and its epochs, minibatches and clipping).
    pub fn ppo_settings(&self) -> PpoSettings {
        PpoSettings {
            rollout: self.a2c_settings(),
            epochs: self.learner.ppo_epochs,
            minibatch_size: self.learner.minibatch_size,
            clip_range: self.learner.clip_range,
            clip_range_vf: self.learner.clip_range_vf,
        }
    }

    /// The book learner's settings.
    pub fn book_settings(&self) -> BookSettings {
        BookSettings {
            gamma: self.learner.gamma,
            entropy_coef: self.learner.entropy_coef,
            batch_size: self.learner.batch_size,
            log_density: self.learner.log_density,
            replay_capacity: self.learner.replay_capacity,
        }
    }

    /// The settings of the actor's and the critic's optimisers.
    pub fn optimization(&self) -> OptimizationSettings {
        OptimizationSettings {
            actor: self.optimizer_settings(self.learner.actor_lr),
            critic: self.optimizer_settings(self.learner.critic_lr),
            lr_schedule: self.learner.lr_schedule,
            max_grad_norm: self.learner.max_grad_norm,
        }
    }

    /// The optimiser settings for a network with learning rate `lr`.
    fn optimizer_settings(&self, lr: f64) -> OptimizerSettings {
        match self.learner.optimizer {
            OptimizerKind::Adam => OptimizerSettings {
                rule: UpdateRule::Adam {
                    beta1: self.learner.adam_beta1,
                    beta2: self.learner.adam_beta2,
                },
                lr,
                eps: self.learner.adam_eps,
            },
            OptimizerKind::Rmsprop => OptimizerSettings {
                rule: UpdateRule::Rmsprop {
                    alpha: self.learner.rmsprop_alpha,
                },
                lr,
                eps: self.learner.rmsprop_eps,
            },
        }
    }
}

impl MlpNetwork {
    /// The MLP actor-critic's shape for observations of `observation_size` values and
    /// `action_size` actions bounded by `action_bound`.
    pub fn shape(
        &self,
        observation_size: usize,
        action_size: usize,
        action_bound: f64,
    ) -> MlpShape {
        MlpShape {
            observation_size,
            action_size,
            hidden_layers: self.hidden_layers.clone(),
            hidden_activation: self.hidden_activation,
            weight_init: self.weight_init,
            action_bound,
            spread: self.policy_spread,
            log_std_init: self.log_std_init,
            mean_init_scale: self.mean_init_scale,
            squash_mean: self.squash_mean,
        }
    }
}

impl TradingSettings {
    /// The LSTM trading agent's shape for `stocks` stocks observed over `lookback` days.
    pub fn lstm_shape(&self, stocks: usize, lookback: usize) -> LstmShape {
        let network = &self.network;
        LstmShape {
            stocks,
            lookback,
            lstm_units: network.lstm_units.clone(),
            actor_hidden: network.actor_hidden_units,
            critic_hidden: network.critic_hidden_units,
            mean_init_scale: network.mean_init_scale,
            initial_variance: network.initial_variance,
            input_scale: network.input_scale,
            features: network.features.clone(),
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

    /// The trading game's settings, with episodes truncated after `max_episode_steps` days.
    pub fn portfolio_settings(&self, max_episode_steps: usize) -> PortfolioSettings {
        PortfolioSettings {
            universe_size: self.universe_size,
            trading: self.trading_rules(),
            allocation: self.allocation,
            exposure_action: self.exposure_action,
            reward: self.reward,
            random_start: self.random_start,
            max_episode_steps: Some(max_episode_steps),
        }
    }
}

impl EnvSpec {
    /// The Pendulum of `config` (physics and time limit); an error where the config is the
    /// trading game's.
    pub fn pendulum_from(config: &Config) -> crate::error::Result<Self> {
        let control = config.control()?;
        Ok(EnvSpec::Pendulum {
            settings: PendulumSettings {
                g: control.pendulum_g,
                version: control.pendulum_version,
            },
            max_episode_steps: config.run.max_episode_steps,
        })
    }
}
