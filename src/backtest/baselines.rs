//! The yardsticks every policy is compared with: equal weight rebalanced daily, buy and hold,
//! equal weight with its exposure managed by its recent volatility, and cash.
//!
//! Stocks that have no price yet at a decision (not yet listed in the data) get no weight, so
//! that no baseline knows the future.

use super::{AllocationPolicy, Decision};
use crate::error::Result;
use crate::market::trading::{equal_weights, volatility_managed_exposure};

/// The built-in baselines, by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Baseline {
    /// [`EqualWeight`].
    EqualWeight,
    /// [`BuyAndHold`].
    BuyAndHold,
    /// [`VolatilityManaged`].
    VolatilityManaged,
    /// [`Cash`].
    Cash,
}

/// The baselines every walk-forward report scores beside its strategies (cash, which earns
/// nothing, is left out there).
pub const REPORTED_BASELINES: [Baseline; 3] = [
    Baseline::EqualWeight,
    Baseline::BuyAndHold,
    Baseline::VolatilityManaged,
];

impl Baseline {
    /// Every baseline, in the order tables show them.
    pub const ALL: [Baseline; 4] = [
        Baseline::EqualWeight,
        Baseline::BuyAndHold,
        Baseline::VolatilityManaged,
        Baseline::Cash,
    ];

    /// The name on the command line: `equal-weight`, `buy-and-hold`, `volatility-managed` or
    /// `cash`.
    pub fn name(self) -> &'static str {
        match self {
            Baseline::EqualWeight => "equal-weight",
            Baseline::BuyAndHold => "buy-and-hold",
            Baseline::VolatilityManaged => "volatility-managed",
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
            Baseline::VolatilityManaged => Box::new(VolatilityManaged),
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

/// Equal weight with its exposure scaled by the inverse of its recent variance (Moreira and
/// Muir 2017, "Volatility-Managed Portfolios"): the exposure is
/// [`volatility_managed_exposure`] of the window the decision sees, trailing only, so that
/// nothing is known of the future; the game's exposure limit, where there is one, applies
/// after it.
#[derive(Debug, Clone, Copy, Default)]
pub struct VolatilityManaged;

impl AllocationPolicy for VolatilityManaged {
    fn name(&self) -> &str {
        Baseline::VolatilityManaged.name()
    }

    fn weights(&mut self, decision: &Decision<'_>) -> Result<Vec<f64>> {
        let exposure = volatility_managed_exposure(decision.observation, decision.available);
        Ok(equal_weights(decision.available)
            .into_iter()
            .map(|w| w * exposure)
            .collect())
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
    use crate::market::trading::MOST_MANAGED_EXPOSURE;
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

    #[test]
    fn volatility_managed_exposure_is_the_long_over_the_short_variance() {
        // Two stocks, one not yet listed; the listed one moves +-1% for 79 days, then +-2% for
        // the last 21: equal weight's returns are the listed stock's.
        let daily: Vec<f64> = (0..100)
            .map(|d| {
                let size = if d < 79 { 0.01 } else { 0.02 };
                if d % 2 == 0 {
                    size
                } else {
                    -size
                }
            })
            .collect();
        let returns: Vec<f64> = daily.iter().flat_map(|r| [*r, 0.0]).collect();
        // By hand: sample variances (n - 1) of the whole window and of its last 21 days.
        let var = |x: &[f64]| {
            let mean = x.iter().sum::<f64>() / x.len() as f64;
            x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (x.len() - 1) as f64
        };
        let expected = var(&daily) / var(&daily[79..]);
        assert!(expected < 1.0);
        let exposure = volatility_managed_exposure(&returns, &[true, false]);
        assert!(
            (exposure - expected).abs() < 1e-12,
            "{exposure} vs {expected}"
        );
        let tickers = ["A".to_string(), "B".into()];
        let decision = Decision {
            date: NaiveDate::from_ymd_opt(2020, 1, 1).unwrap(),
            tickers: &tickers,
            observation: &returns,
            holdings: &[0.0; 2],
            available: &[true, false],
        };
        let weights = VolatilityManaged.weights(&decision).unwrap();
        assert!((weights[0] - expected).abs() < 1e-12 && weights[1] == 0.0);
        // Calm lately: capped at 2; a flat window or too short a one: plain equal weight.
        let calm: Vec<f64> = daily
            .iter()
            .map(|r| if r.abs() > 0.015 { r / 100.0 } else { *r })
            .collect();
        assert_eq!(
            volatility_managed_exposure(&calm, &[true]),
            MOST_MANAGED_EXPOSURE
        );
        assert_eq!(volatility_managed_exposure(&[0.0; 100], &[true]), 1.0);
        assert_eq!(volatility_managed_exposure(&daily[..30], &[true]), 1.0);
    }
}
