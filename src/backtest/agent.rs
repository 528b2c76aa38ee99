//! A trained trading agent as an [`AllocationPolicy`]: it allocates its mean action.

use super::{AllocationPolicy, Decision};
use crate::error::{Error, Result};
use crate::market::trading::{action_target, Allocation, TradingRules};
use crate::policy::{ActorCritic, LstmActorCritic};
use crate::run::trading::TradingCheckpoint;

/// The deterministic policy of a trained agent: on each day, the mean of its Gaussian for the
/// last [`LOOKBACK`](crate::env::portfolio::LOOKBACK) days of returns, turned into an
/// allocation as the agent was trained to (directly, or as a tilt away from equal weight),
/// clipped to `[-1, 1]` and scaled down to the gross-exposure limit it was trained under, if
/// any, and scaled by the share it invests where its action has an exposure coordinate.
#[derive(Debug)]
pub struct AgentPolicy {
    name: String,
    tickers: Vec<String>,
    model: LstmActorCritic,
    allocation: Allocation,
    /// Whether the last action coordinate is the share invested.
    exposure_action: bool,
    rules: TradingRules,
    /// The mean action behind the last weights.
    last_action: Vec<f64>,
}

impl AgentPolicy {
    /// The policy of a loaded checkpoint, named `name` in tables and plots.
    pub fn new(checkpoint: TradingCheckpoint, name: &str) -> Self {
        let trading = checkpoint.trading();
        let rules = TradingRules {
            max_gross_exposure: trading.max_gross_exposure,
            ..TradingRules::default()
        };
        let (allocation, exposure_action) = (trading.allocation, trading.exposure_action);
        Self {
            name: name.to_string(),
            tickers: checkpoint.metadata.details.tickers,
            model: checkpoint.model,
            allocation,
            exposure_action,
            rules,
            last_action: Vec::new(),
        }
    }
}

impl AgentPolicy {
    /// The agent's mean action for `decision`, before it becomes an allocation.
    pub fn mean_action(&self, decision: &Decision<'_>) -> Result<Vec<f64>> {
        if decision.tickers != self.tickers.as_slice() {
            return Err(Error::Argument(format!(
                "the agent allocates over {}, the backtest offers {}",
                self.tickers.join(", "),
                decision.tickers.join(", ")
            )));
        }
        if decision.observation.len() != self.model.observation_size() {
            return Err(Error::Argument(format!(
                "the agent observes {} values, the backtest offers {}",
                self.model.observation_size(),
                decision.observation.len()
            )));
        }
        Ok(self.model.distribution(decision.observation)?.0)
    }

    /// The target weights of an action on the window of returns `window`: the agent's
    /// allocation rule, then its exposure limit, then its exposure coordinate if it has one.
    pub fn allocate(&self, action: &[f64], available: &[bool], window: &[f64]) -> Vec<f64> {
        action_target(
            &self.rules,
            self.allocation,
            self.exposure_action,
            action,
            available,
            window,
        )
    }

    /// How the agent's actions become allocations.
    pub fn allocation(&self) -> Allocation {
        self.allocation
    }

    /// Whether its action's last coordinate is the share it invests.
    pub fn exposure_action(&self) -> bool {
        self.exposure_action
    }

    /// The exposure limit it was trained under.
    pub fn rules(&self) -> TradingRules {
        self.rules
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
        self.last_action = self.mean_action(decision)?;
        Ok(self.allocate(&self.last_action, decision.available, decision.observation))
    }

    /// The mean action (the tanh of the actor's mean head, in `(-1, 1)`), before the
    /// allocation rule: its bound is what a direct allocation's weight or a residual tilt's
    /// `max_tilt` reaches.
    fn last_action(&self) -> Option<&[f64]> {
        Some(&self.last_action)
    }
}
