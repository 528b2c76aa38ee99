//! A trained trading agent as an [`AllocationPolicy`]: it allocates its mean action.

use super::{AllocationPolicy, Decision};
use crate::error::{Error, Result};
use crate::market::trading::TradingRules;
use crate::policy::{ActorCritic, LstmActorCritic};
use crate::run::trading::TradingCheckpoint;

/// The deterministic policy of a trained agent: on each day, the mean of its Gaussian for the
/// last [`LOOKBACK`](crate::env::portfolio::LOOKBACK) days of returns, clipped to `[-1, 1]`
/// and scaled down to the gross-exposure limit it was trained under, if any.
#[derive(Debug)]
pub struct AgentPolicy {
    name: String,
    tickers: Vec<String>,
    model: LstmActorCritic,
    rules: TradingRules,
}

impl AgentPolicy {
    /// The policy of a loaded checkpoint, named `name` in tables and plots.
    pub fn new(checkpoint: TradingCheckpoint, name: &str) -> Self {
        let rules = TradingRules {
            max_gross_exposure: checkpoint.metadata.config.max_gross_exposure,
            ..TradingRules::default()
        };
        Self {
            name: name.to_string(),
            tickers: checkpoint.metadata.details.tickers,
            model: checkpoint.model,
            rules,
        }
    }
}

impl AllocationPolicy for AgentPolicy {
    fn name(&self) -> &str {
        &self.name
    }

    fn universe(&self) -> Option<&[String]> {
        Some(&self.tickers)
    }

    fn weights(&mut self, decision: &Decision<'_>) -> Result<Vec<f64>> {
        if decision.tickers != self.tickers.as_slice() {
            return Err(Error::Argument(format!(
                "the agent allocates over {:?}, the backtest offers {:?}",
                self.tickers, decision.tickers
            )));
        }
        if decision.observation.len() != self.model.observation_size() {
            return Err(Error::Argument(format!(
                "the agent observes {} values, the backtest offers {}",
                self.model.observation_size(),
                decision.observation.len()
            )));
        }
        let (mean, _) = self.model.distribution(decision.observation)?;
        Ok(self.rules.target(&mean))
    }
}
