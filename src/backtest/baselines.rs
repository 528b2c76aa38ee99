//! The yardsticks every policy is compared with: equal weight rebalanced daily, buy and hold,
//! and cash.
//!
//! Stocks that have no price yet at a decision (not yet listed in the data) get no weight, so
//! that no baseline knows the future.

use super::{AllocationPolicy, Decision};
use crate::error::Result;
use crate::market::trading::equal_weights;

/// The built-in baselines, by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Baseline {
    /// [`EqualWeight`].
    EqualWeight,
    /// [`BuyAndHold`].
    BuyAndHold,
    /// [`Cash`].
    Cash,
}

impl Baseline {
    /// Every baseline, in the order tables show them.
    pub const ALL: [Baseline; 3] = [Baseline::EqualWeight, Baseline::BuyAndHold, Baseline::Cash];

    /// The name on the command line: `equal-weight`, `buy-and-hold` or `cash`.
    pub fn name(self) -> &'static str {
        match self {
            Baseline::EqualWeight => "equal-weight",
            Baseline::BuyAndHold => "buy-and-hold",
            Baseline::Cash => "cash",
        }
    }

    /// The baseline called `name`, if any.
    pub fn from_name(name: &str) -> Option<Baseline> {
        Self::ALL.into_iter().find(|b| b.name() == name)
    }

    /// A fresh policy playing the baseline.
    pub fn policy(self) -> Box<dyn AllocationPolicy> {
        match self {
            Baseline::EqualWeight => Box::new(EqualWeight),
            Baseline::BuyAndHold => Box::new(BuyAndHold::default()),
            Baseline::Cash => Box::new(Cash),
        }
    }
}

/// `1/k` in each of the `k` stocks that have a price, every day: the portfolio is rebalanced
/// at each close.
#[derive(Debug, Clone, Copy, Default)]
pub struct EqualWeight;

impl AllocationPolicy for EqualWeight {
    fn name(&self) -> &str {
        Baseline::EqualWeight.name()
    }

    fn weights(&mut self, decision: &Decision<'_>) -> Result<Vec<f64>> {
        Ok(equal_weights(decision.available))
    }
}

/// Equal weights in the stocks that have a price at the first decision, then never trades
/// again: the weights drift with the prices.
#[derive(Debug, Clone, Default)]
pub struct BuyAndHold {
    bought: bool,
}

impl AllocationPolicy for BuyAndHold {
    fn name(&self) -> &str {
        Baseline::BuyAndHold.name()
    }

    fn weights(&mut self, decision: &Decision<'_>) -> Result<Vec<f64>> {
        if self.bought {
            return Ok(decision.holdings.to_vec());
        }
        self.bought = true;
        Ok(equal_weights(decision.available))
    }
}

/// Holds nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct Cash;

impl AllocationPolicy for Cash {
    fn name(&self) -> &str {
        Baseline::Cash.name()
    }

    fn weights(&mut self, decision: &Decision<'_>) -> Result<Vec<f64>> {
        Ok(vec![0.0; decision.tickers.len()])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use chrono::NaiveDate;

    #[test]
    fn names_round_trip() {
        for b in Baseline::ALL {
            assert_eq!(Baseline::from_name(b.name()), Some(b));
            assert_eq!(b.policy().name(), b.name());
        }
        assert_eq!(Baseline::from_name("equal"), None);
    }

    #[test]
    fn stocks_without_a_price_get_no_weight() {
        let tickers = ["A".to_string(), "B".into(), "C".into()];
        let decision = Decision {
            date: NaiveDate::from_ymd_opt(2020, 1, 1).unwrap(),
            tickers: &tickers,
            observation: &[],
            holdings: &[0.0; 3],
            available: &[true, false, true],
        };
        assert_eq!(EqualWeight.weights(&decision).unwrap(), [0.5, 0.0, 0.5]);
        let mut held = BuyAndHold::default();
        assert_eq!(held.weights(&decision).unwrap(), [0.5, 0.0, 0.5]);
        let later = Decision {
            holdings: &[0.6, 0.0, 0.3],
            available: &[true; 3],
            ..decision
        };
        assert_eq!(held.weights(&later).unwrap(), [0.6, 0.0, 0.3]);
        assert_eq!(Cash.weights(&later).unwrap(), [0.0; 3]);
    }
}
