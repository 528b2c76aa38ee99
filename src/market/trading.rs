//! How a portfolio trades on a market: the rules (allocation bounds, exposure limit, costs,
//! the days of history a decision sees) and the account that applies them day by day.
//!
//! A portfolio is described by its *weights*: the value held in each stock as a fraction of
//! the portfolio's value (negative for a short position); what is not invested is cash, which
//! earns nothing. At the close of day `t-1` the portfolio trades from the weights it holds to
//! its target weights `w`, and over day `t` it earns `sum_i w_i r_i`, where `r_i` are day `t`'s
//! returns.
//!
//! Cash may earn a risk-free rate and borrowing pay a financing rate, both annual and accrued
//! over [`TRADING_DAYS_PER_YEAR`] days: each day the uninvested part of the portfolio,
//! `max(0, 1 - G)` with the gross exposure `G = sum_i |w_i|`, earns `risk_free_rate / 252`, and
//! the part above 1, `max(0, G - 1)`, pays `financing_rate / 252` (the money borrowed to hold
//! it). Both are 0 by default (the book's).
//!
//! Trading costs are charged on the *turnover*, `sum_i |w_i - h_i|`, where `h` are the weights
//! held just before the trade. Those are not yesterday's targets: over a day a position grows
//! with its stock, so the held weights drift to `h_i = w_i (1 + r_i) / (1 + R)`, where `R` is
//! the portfolio's return that day (net of costs). A portfolio starts in cash (`h = 0`), so its
//! first turnover is its gross exposure `sum_i |w_i|`. Counting the drift makes the
//! comparison of baselines fair: buy-and-hold trades once and then never pays again, while an
//! equal-weight portfolio rebalanced daily pays for undoing each day's drift.

use crate::error::{Error, OutOfRange, Result};
use crate::text::quote;
use serde::{Deserialize, Serialize};

/// Days of returns a trading decision sees: one observation of the trading game, and the
/// history a price file needs before its first scored day.
pub const LOOKBACK: usize = 100;

/// Trading days in a year, for annualising rates, returns and ratios.
pub const TRADING_DAYS_PER_YEAR: f64 = 252.0;

/// A basis point: one hundredth of a percent.
pub const BASIS_POINT: f64 = 1e-4;

/// The rules of trading. The default is the book's: no costs and no exposure limit.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TradingRules {
    /// Transaction cost, in basis points of the value traded (of the turnover).
    pub cost_bps: f64,
    /// Slippage, in basis points of the value traded; it adds to the cost.
    pub slippage_bps: f64,
    /// If set, target weights are scaled down so that their gross exposure `sum |w|` is at
    /// most this.
    pub max_gross_exposure: Option<f64>,
    /// The annual rate cash earns, as a fraction (0.02 is 2%); Sharpe and Sortino ratios are
    /// computed on the returns in excess of it.
    #[serde(default)]
    pub risk_free_rate: f64,
    /// The annual rate paid on the gross exposure above 1 (money borrowed), as a fraction.
    #[serde(default)]
    pub financing_rate: f64,
}

/// How far (relative) a gross exposure may exceed the limit and still count as at it. Without
/// it, weights that sum to the limit up to rounding (twenty weights of 1/20 sum to
/// 1.0000000000000002) would be scaled by a factor one rounding step below 1, and weights that
/// went through the limit once would be scaled again by a second rule that applies it (an
/// agent's own limit, then a backtest's): the limit would not be idempotent, and equal weight
/// played by a residual agent would differ from the equal-weight baseline in the last bits.
pub const EXPOSURE_TOLERANCE: f64 = 1e-12;

/// The largest cost or slippage accepted, in basis points: all of the value traded.
pub const MAX_BPS: f64 = 10_000.0;

impl TradingRules {
    /// Checks that the costs are finite and not negative and that the limit is finite and
    /// positive.
    pub fn validate(&self) -> Result<()> {
        for (name, bps) in [("cost", self.cost_bps), ("slippage", self.slippage_bps)] {
            // 10000 basis points is the whole value traded; the config has the same bound.
            if !(bps.is_finite() && (0.0..=MAX_BPS).contains(&bps)) {
                return Err(Error::Argument(format!(
                    "{name} of {} basis points: expected a number from 0 to {MAX_BPS}",
                    quote(&bps.to_string())
                )));
            }
        }
        for (name, rate) in [
            ("risk-free", self.risk_free_rate),
            ("financing", self.financing_rate),
        ] {
            if !(rate.is_finite() && (0.0..=1.0).contains(&rate)) {
                return Err(Error::Argument(format!(
                    "{name} rate {}: expected an annual rate from 0 to 1 (0.02 is 2%)",
                    quote(&rate.to_string())
                )));
            }
        }
        if let Some(limit) = self.max_gross_exposure {
            if !(limit.is_finite() && limit > 0.0) {
                return Err(Error::Argument(format!(
                    "gross-exposure limit {limit}: expected a finite number above 0"
                )));
            }
        }
        Ok(())
    }

    /// The fraction of the value traded that is lost to costs and slippage.
    pub fn cost_rate(&self) -> f64 {
        (self.cost_bps + self.slippage_bps) * BASIS_POINT
    }

    /// The risk-free return of one day, `risk_free_rate / 252`.
    pub fn daily_risk_free(&self) -> f64 {
        self.risk_free_rate / TRADING_DAYS_PER_YEAR
    }

    /// What one day's interest adds to the return of a portfolio holding `weights`: the cash
    /// it holds, `max(0, 1 - G)`, earns the day's risk-free return, and its exposure above 1,
    /// `max(0, G - 1)`, pays the day's financing rate (`G = sum_i |w_i|`).
    pub fn interest(&self, weights: &[f64]) -> f64 {
        let gross = gross_exposure(weights);
        ((1.0 - gross).max(0.0) * self.risk_free_rate
            - (gross - 1.0).max(0.0) * self.financing_rate)
            / TRADING_DAYS_PER_YEAR
    }

    /// The weights a raw allocation asks for: each clipped into `[-1, 1]`, then, if their gross
    /// exposure exceeds the limit (by more than a relative [`EXPOSURE_TOLERANCE`]), all
    /// scaled by the same factor down to it.
    pub fn target(&self, allocation: &[f64]) -> Vec<f64> {
        let mut weights: Vec<f64> = allocation.iter().map(|a| a.clamp(-1.0, 1.0)).collect();
        if let Some(limit) = self.max_gross_exposure {
            let gross = gross_exposure(&weights);
            if gross > limit * (1.0 + EXPOSURE_TOLERANCE) {
                let scale = limit / gross;
                weights.iter_mut().for_each(|w| *w *= scale);
            }
        }
        weights
    }
}

/// How an agent's action (one number per stock, in `[-1, 1]` after clipping) becomes the
/// allocation that [`TradingRules::target`] then clips and scales. The default is the book's.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Allocation {
    /// The action is the allocation: weight `a_i` on stock `i` (the book's).
    #[default]
    Direct,
    /// The action is a tilt away from equal weight: `w_i = (1 + max_tilt * a_i) / k` on each
    /// of the `k` stocks that have a price, 0 on the others. An action of zero is exactly the
    /// equal-weight portfolio, so an agent whose mean starts near zero starts at the baseline
    /// and training moves it only where the reward says. With `max_tilt = 1` each weight lies in
    /// `[0, 2/k]`: long only, from none to twice the equal share.
    Residual {
        /// The largest tilt, as a multiple of the equal share `1/k`, in (0, 100].
        max_tilt: f64,
    },
    /// The action is a tilt away from the volatility-managed equal weight (the baseline of
    /// Moreira and Muir 2017): `w_i = m (1 + max_tilt * a_i) / k`, where `m` is the
    /// [`volatility_managed_exposure`] of the window the decision sees. An action of zero is
    /// exactly that baseline (under the same exposure limit), so the agent starts at a
    /// portfolio whose exposure already falls as volatility rises, and training moves it only
    /// where the reward says.
    ManagedResidual {
        /// The largest tilt, as a multiple of the managed share `m/k`, in (0, 100].
        max_tilt: f64,
    },
}

impl Allocation {
    /// The allocation `action` asks for, given which stocks have a price (`available`, one
    /// entry per stock, as in a backtest's decision) and the window of returns the decision
    /// sees (`window`, days x stocks, row-major, oldest first: the trading game's
    /// observation), which only [`Allocation::ManagedResidual`] reads.
    ///
    /// # Panics
    /// If `action` and `available` differ in length.
    pub fn weights(&self, action: &[f64], available: &[bool], window: &[f64]) -> Vec<f64> {
        assert_eq!(
            action.len(),
            available.len(),
            "an allocation needs one availability flag per action entry"
        );
        let tilted = |share: Vec<f64>, max_tilt: f64| {
            share
                .iter()
                .zip(action)
                .map(|(w, a)| w * (1.0 + max_tilt * a.clamp(-1.0, 1.0)))
                .collect()
        };
        match *self {
            Allocation::Direct => action.to_vec(),
            Allocation::Residual { max_tilt } => tilted(equal_weights(available), max_tilt),
            Allocation::ManagedResidual { max_tilt } => {
                let managed = volatility_managed_exposure(window, available);
                let share = equal_weights(available)
                    .iter()
                    .map(|w| w * managed)
                    .collect();
                tilted(share, max_tilt)
            }
        }
    }

    /// Checks a residual allocation's largest tilt against its range, (0, 100].
    pub fn check(&self) -> std::result::Result<(), OutOfRange> {
        let (key, max_tilt) = match *self {
            Allocation::Direct => return Ok(()),
            Allocation::Residual { max_tilt } => ("allocation.residual.max_tilt", max_tilt),
            Allocation::ManagedResidual { max_tilt } => {
                ("allocation.managed_residual.max_tilt", max_tilt)
            }
        };
        match max_tilt > 0.0 && max_tilt <= 100.0 {
            true => Ok(()),
            false => Err(OutOfRange {
                key,
                value: max_tilt,
                expected: "a number in (0, 100]",
            }),
        }
    }
}

/// The days of the short variance of [`volatility_managed_exposure`]: about a month of
/// trading.
pub const SHORT_WINDOW: usize = 21;

/// The largest exposure [`volatility_managed_exposure`] takes.
pub const MOST_MANAGED_EXPOSURE: f64 = 2.0;

/// The exposure of equal weight managed by its recent volatility (Moreira and Muir 2017,
/// "Volatility-Managed Portfolios") for the window `returns` (days x stocks, row-major,
/// oldest first) of the stocks marked `available`: `min(2, var_long / var_short)`, where
/// `var_short` is the variance of equal weight's daily return over the last [`SHORT_WINDOW`]
/// days of the window and `var_long` over all of it. Both are trailing, so nothing is known of
/// the future; the long variance stands for Moreira and Muir's constant (which they fit on the
/// whole sample), so that the exposure averages near 1, as equal weight's does, when
/// volatility is steady. The cap of [`MOST_MANAGED_EXPOSURE`] keeps a calm stretch from
/// borrowing without bound; a portfolio's exposure limit, where there is one, applies after
/// it. The exposure is 1 where a variance is zero or the window is shorter than two short
/// windows.
pub fn volatility_managed_exposure(returns: &[f64], available: &[bool]) -> f64 {
    let stocks = available.len();
    let held = available.iter().filter(|a| **a).count();
    if stocks == 0 || held == 0 || returns.len() < 2 * SHORT_WINDOW * stocks {
        return 1.0;
    }
    // Equal weight's daily return over the window.
    let daily: Vec<f64> = returns
        .chunks_exact(stocks)
        .map(|day| {
            let sum: f64 = day
                .iter()
                .zip(available)
                .filter(|(_, a)| **a)
                .map(|(r, _)| r)
                .sum();
            sum / held as f64
        })
        .collect();
    let variance = |days: &[f64]| {
        let std = crate::stats::Sample::of(days).sample_std().unwrap_or(0.0);
        std * std
    };
    let long = variance(&daily);
    let short = variance(&daily[daily.len() - SHORT_WINDOW..]);
    match short > 0.0 && long > 0.0 {
        true => (long / short).min(MOST_MANAGED_EXPOSURE),
        false => 1.0,
    }
}

/// The share of the allocation an agent's exposure coordinate invests (the rest is held in
/// cash): `(1 + e) / 2` for the coordinate `e` clipped into `[-1, 1]`, from none at `-1` to
/// all at `1` (half at the zero the policy's mean starts near).
pub fn exposure_share(coordinate: f64) -> f64 {
    (1.0 + coordinate.clamp(-1.0, 1.0)) / 2.0
}

/// The target weights of an agent's action on the window of returns `window` (the trading
/// game's observation): its first `available.len()` coordinates become an allocation by
/// `allocation`, clipped and limited by `rules` ([`TradingRules::target`]); with
/// `exposure_action`, the action has one coordinate more, which scales that target by its
/// [`exposure_share`], so that the agent can hold cash.
///
/// # Panics
/// If the action does not have one coordinate per stock (and one more with
/// `exposure_action`).
pub fn action_target(
    rules: &TradingRules,
    allocation: Allocation,
    exposure_action: bool,
    action: &[f64],
    available: &[bool],
    window: &[f64],
) -> Vec<f64> {
    let stocks = available.len();
    assert_eq!(
        action.len(),
        stocks + usize::from(exposure_action),
        "the action needs one coordinate per stock{}",
        if exposure_action {
            " and one for the exposure"
        } else {
            ""
        }
    );
    let mut target = rules.target(&allocation.weights(&action[..stocks], available, window));
    if exposure_action {
        let share = exposure_share(action[stocks]);
        target.iter_mut().for_each(|w| *w *= share);
    }
    target
}

/// `1/k` for each of the `k` available stocks, 0 for the others (all 0 if none is).
pub fn equal_weights(available: &[bool]) -> Vec<f64> {
    let k = available.iter().filter(|a| **a).count();
    available
        .iter()
        .map(|a| if *a { 1.0 / k as f64 } else { 0.0 })
        .collect()
}

/// Equal weight over the stocks that have a price, rebalanced at every close, traded by the
/// same rules on the same days as a portfolio: what a benchmark-relative reward compares the
/// portfolio's day with. Its day is exactly the equal-weight baseline's day in a backtest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EqualWeightBenchmark {
    account: Account,
}

impl EqualWeightBenchmark {
    /// The benchmark over `n` stocks, starting in cash as every portfolio does.
    pub fn new(n: usize) -> Self {
        Self {
            account: Account::new(n),
        }
    }

    /// Trades to equal weight at a close and lives through the next day (`returns`), as
    /// [`Account::trade`] does; returns the day's net return.
    pub fn trade(&mut self, available: &[bool], returns: &[f64], rules: &TradingRules) -> f64 {
        let target = rules.target(&equal_weights(available));
        self.account.trade(&target, returns, rules).net_return
    }

    /// The number of stocks it trades.
    pub fn stocks(&self) -> usize {
        self.account.holdings().len()
    }
}

/// The gross exposure of `weights`, `sum_i |w_i|`: 1 for a fully invested long portfolio,
/// less for one partly in cash, more for one that borrows or sells short.
pub fn gross_exposure(weights: &[f64]) -> f64 {
    weights.iter().map(|w| w.abs()).sum()
}

/// What one day of trading did, all as fractions of the portfolio's value before the day.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Trade {
    /// `sum_i w_i r_i`: the return before costs.
    pub gross_return: f64,
    /// `sum_i |w_i - h_i|`: the value traded.
    pub turnover: f64,
    /// `turnover * cost rate`: what the trade cost.
    pub cost: f64,
    /// What the day's cash earned less what its borrowing paid ([`TradingRules::interest`]).
    #[serde(default)]
    pub interest: f64,
    /// `gross_return + interest - cost`: the return the portfolio earned.
    pub net_return: f64,
}

/// The weights a portfolio holds between trades, starting in cash.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Account {
    holdings: Vec<f64>,
}

impl Account {
    /// An all-cash account over `n` stocks.
    pub fn new(n: usize) -> Self {
        Self {
            holdings: vec![0.0; n],
        }
    }

    /// The weights held now, drifted by the last day's returns.
    pub fn holdings(&self) -> &[f64] {
        &self.holdings
    }

    /// Trades to `target` at a close, then lives through the next day, whose returns are
    /// `returns`. Afterwards [`holdings`](Self::holdings) are the drifted weights. If the
    /// portfolio's value is gone (`1 + net return <= 0`), weights relative to it mean nothing
    /// and the targets are kept as they were.
    ///
    /// # Panics
    /// If `target` or `returns` do not have one entry per stock.
    pub fn trade(&mut self, target: &[f64], returns: &[f64], rules: &TradingRules) -> Trade {
        let n = self.holdings.len();
        assert!(
            target.len() == n && returns.len() == n,
            "an account of {n} stocks was given {} weights and {} returns",
            target.len(),
            returns.len()
        );
        let turnover: f64 = target
            .iter()
            .zip(&self.holdings)
            .map(|(w, h)| (w - h).abs())
            .sum();
        let gross_return: f64 = target.iter().zip(returns).map(|(w, r)| w * r).sum();
        let cost = turnover * rules.cost_rate();
        let interest = rules.interest(target);
        let net_return = gross_return + interest - cost;
        let growth = 1.0 + net_return;
        for ((h, w), r) in self.holdings.iter_mut().zip(target).zip(returns) {
            *h = if growth > 0.0 {
                w * (1.0 + r) / growth
            } else {
                *w
            };
        }
        Trade {
            gross_return,
            turnover,
            cost,
            interest,
            net_return,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn targets_are_clipped_then_scaled_to_the_exposure_limit() {
        let book = TradingRules::default();
        assert_eq!(book.target(&[1.5, -2.0, 0.25]), vec![1.0, -1.0, 0.25]);
        let limited = TradingRules {
            max_gross_exposure: Some(1.0),
            ..TradingRules::default()
        };
        // Clipped to [1, -1, 0.25]: gross 2.25 > 1, so everything is scaled by 1/2.25.
        let w = limited.target(&[1.5, -2.0, 0.25]);
        assert_abs_diff_eq!(w[0], 1.0 / 2.25, epsilon = 1e-15);
        assert_abs_diff_eq!(w[1], -1.0 / 2.25, epsilon = 1e-15);
        assert_abs_diff_eq!(w[2], 0.25 / 2.25, epsilon = 1e-15);
        // Under the limit nothing changes.
        assert_eq!(limited.target(&[0.5, -0.25]), vec![0.5, -0.25]);
        // At it up to rounding, nothing changes either, and the limit is idempotent.
        let twentieths = vec![1.0 / 20.0; 20];
        assert!(twentieths.iter().sum::<f64>() > 1.0);
        assert_eq!(limited.target(&twentieths), twentieths);
        let once = limited.target(&[0.7, -0.6, 0.3]);
        assert_eq!(limited.target(&once), once);
    }

    #[test]
    fn the_exposure_coordinate_scales_the_target_from_cash_to_all_of_it() {
        let rules = TradingRules {
            max_gross_exposure: Some(1.0),
            ..TradingRules::default()
        };
        let residual = Allocation::Residual { max_tilt: 1.0 };
        let available = [true, true, false, true];
        let tilts = [0.5, -0.5, 0.9, 0.0];
        let full = action_target(&rules, residual, false, &tilts, &available, &[]);
        // Equal shares of 1/3 tilted by +-50%: [0.5, 1/6, 0, 1/3].
        assert_abs_diff_eq!(full[0], 0.5, epsilon = 1e-15);
        assert_abs_diff_eq!(full[1], 1.0 / 6.0, epsilon = 1e-15);
        assert_eq!(full[2], 0.0);
        for (exposure, share) in [
            (1.0, 1.0),
            (3.0, 1.0),
            (0.0, 0.5),
            (-0.5, 0.25),
            (-2.0, 0.0),
        ] {
            assert_eq!(exposure_share(exposure), share);
            let mut action = tilts.to_vec();
            action.push(exposure);
            let scaled = action_target(&rules, residual, true, &action, &available, &[]);
            for (w, f) in scaled.iter().zip(&full) {
                assert_abs_diff_eq!(*w, f * share, epsilon = 1e-15);
            }
        }
        // The share applies after the exposure limit: a direct action over the limit is first
        // scaled to gross 1, then to half of it.
        let direct = action_target(
            &rules,
            Allocation::Direct,
            true,
            &[1.0, 1.0, 0.0],
            &[true; 2],
            &[],
        );
        assert_eq!(direct, vec![0.25, 0.25]);
    }

    #[test]
    #[should_panic(expected = "one coordinate per stock and one for the exposure")]
    fn an_action_without_its_exposure_coordinate_panics() {
        action_target(
            &TradingRules::default(),
            Allocation::Direct,
            true,
            &[0.1, 0.2],
            &[true; 2],
            &[],
        );
    }

    #[test]
    fn cash_earns_the_risk_free_rate_and_leverage_pays_the_financing_rate() {
        let rules = TradingRules {
            risk_free_rate: 0.0252,
            financing_rate: 0.0504,
            ..TradingRules::default()
        };
        assert_abs_diff_eq!(rules.daily_risk_free(), 0.0001, epsilon = 1e-18);
        // Gross 0.6 (a short counts): 0.4 in cash earns 0.4 * 0.0001.
        assert_abs_diff_eq!(rules.interest(&[0.5, -0.1]), 0.00004, epsilon = 1e-18);
        // Gross 1.5: 0.5 borrowed pays 0.5 * 0.0002; fully invested earns and pays nothing.
        assert_abs_diff_eq!(rules.interest(&[1.0, 0.5]), -0.0001, epsilon = 1e-18);
        assert_eq!(rules.interest(&[0.25; 4]), 0.0);
        // All cash: the risk-free return, in the account's net return.
        let trade = Account::new(2).trade(&[0.0, 0.0], &[0.1, -0.1], &rules);
        assert_abs_diff_eq!(trade.net_return, 0.0001, epsilon = 1e-18);
        let mut account = Account::new(2);
        let trade = account.trade(&[1.0, 0.5], &[0.02, -0.02], &rules);
        assert_abs_diff_eq!(trade.interest, -0.0001, epsilon = 1e-18);
        assert_abs_diff_eq!(trade.net_return, 0.02 - 0.01 - 0.0001, epsilon = 1e-15);
        for bad in [-0.01, 1.5, f64::NAN] {
            let e = TradingRules {
                financing_rate: bad,
                ..rules
            }
            .validate()
            .unwrap_err();
            assert!(e.to_string().contains("financing rate"), "{e}");
            let e = TradingRules {
                risk_free_rate: bad,
                ..rules
            }
            .validate()
            .unwrap_err();
            assert!(e.to_string().contains("risk-free rate"), "{e}");
        }
    }

    #[test]
    fn costs_are_charged_on_turnover_against_drifted_holdings() {
        let rules = TradingRules {
            cost_bps: 10.0,
            slippage_bps: 5.0,
            ..TradingRules::default()
        };
        assert_abs_diff_eq!(rules.cost_rate(), 0.0015, epsilon = 1e-18);
        let mut account = Account::new(2);
        // Day 1: from cash to [0.5, 0.5]; turnover 1, cost 0.0015.
        // Gross return 0.5*0.1 + 0.5*(-0.1) = 0; net -0.0015.
        let day1 = account.trade(&[0.5, 0.5], &[0.1, -0.1], &rules);
        assert_abs_diff_eq!(day1.turnover, 1.0, epsilon = 1e-15);
        assert_abs_diff_eq!(day1.gross_return, 0.0, epsilon = 1e-15);
        assert_abs_diff_eq!(day1.cost, 0.0015, epsilon = 1e-15);
        assert_abs_diff_eq!(day1.net_return, -0.0015, epsilon = 1e-15);
        // Drift: 0.5*1.1/0.9985 = 0.550826..., 0.5*0.9/0.9985 = 0.450676...
        let h = account.holdings().to_vec();
        assert_abs_diff_eq!(h[0], 0.55 / 0.9985, epsilon = 1e-15);
        assert_abs_diff_eq!(h[1], 0.45 / 0.9985, epsilon = 1e-15);
        // Day 2: back to [0.5, 0.5]: turnover |0.5 - h0| + |0.5 - h1|
        // = 0.0508262 + 0.0493240 = 0.1001502 (not 0, as yesterday's targets would say).
        let day2 = account.trade(&[0.5, 0.5], &[0.0, 0.0], &rules);
        let expected = (0.55 / 0.9985 - 0.5) + (0.5 - 0.45 / 0.9985);
        assert_abs_diff_eq!(day2.turnover, expected, epsilon = 1e-15);
        assert_abs_diff_eq!(day2.net_return, -0.0015 * expected, epsilon = 1e-15);
    }

    #[test]
    fn holding_still_costs_nothing_after_the_first_trade() {
        let rules = TradingRules {
            cost_bps: 100.0,
            ..TradingRules::default()
        };
        let mut account = Account::new(2);
        account.trade(&[0.5, 0.5], &[0.2, 0.0], &rules);
        let held = account.holdings().to_vec();
        let day2 = account.trade(&held, &[0.0, 0.1], &rules);
        assert_eq!(day2.turnover, 0.0);
        assert_eq!(day2.cost, 0.0);
    }

    #[test]
    fn a_zero_tilt_is_equal_weight_and_tilts_move_the_shares() {
        let available = [true, false, true, true];
        let residual = Allocation::Residual { max_tilt: 1.0 };
        let equal = equal_weights(&available);
        assert_eq!(equal, vec![1.0 / 3.0, 0.0, 1.0 / 3.0, 1.0 / 3.0]);
        // Bit for bit: the baseline's weights.
        assert_eq!(residual.weights(&[0.0; 4], &available, &[]), equal);
        // A tilt of 0.5 on the first, -1 on the third (and the clip of 3 to 1 on the last):
        // shares (1 + 0.5)/3, 0, 0, 2/3; the unavailable stock stays at 0 whatever its action.
        let w = residual.weights(&[0.5, 0.9, -1.0, 3.0], &available, &[]);
        assert_abs_diff_eq!(w[0], 0.5, epsilon = 1e-15);
        assert_eq!(w[1], 0.0);
        assert_eq!(w[2], 0.0);
        assert_abs_diff_eq!(w[3], 2.0 / 3.0, epsilon = 1e-15);
        let half = Allocation::Residual { max_tilt: 0.5 };
        assert_abs_diff_eq!(half.weights(&[-1.0], &[true], &[])[0], 0.5, epsilon = 1e-15);
        assert_eq!(
            Allocation::Direct.weights(&[0.3, -2.0], &[true, false], &[]),
            vec![0.3, -2.0]
        );
    }

    #[test]
    fn a_managed_residual_tilts_the_volatility_managed_shares() {
        // Two priced stocks of three, over 100 days: calm (+-1%) then, for the last month,
        // twice as volatile (+-2%); the third stock's returns are never read.
        let days: Vec<f64> = (0..100)
            .map(|d| {
                let size = if d >= 100 - SHORT_WINDOW { 0.02 } else { 0.01 };
                if d % 2 == 0 {
                    size
                } else {
                    -size
                }
            })
            .collect();
        let window: Vec<f64> = days.iter().flat_map(|r| [*r, *r, 9.0]).collect();
        let available = [true, true, false];
        // The exposure computed here from its definition: two-pass sample variances.
        let variance = |x: &[f64]| {
            let mean = x.iter().sum::<f64>() / x.len() as f64;
            x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (x.len() - 1) as f64
        };
        let managed = variance(&days) / variance(&days[100 - SHORT_WINDOW..]);
        assert!(managed > 0.3 && managed < 0.5, "{managed}");
        let exposure = volatility_managed_exposure(&window, &available);
        assert_abs_diff_eq!(exposure, managed, epsilon = 1e-12);
        let allocation = Allocation::ManagedResidual { max_tilt: 1.0 };
        assert_eq!(allocation.check(), Ok(()));
        let e = Allocation::ManagedResidual { max_tilt: 0.0 }
            .check()
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "`allocation.managed_residual.max_tilt` = 0: expected a number in (0, 100]"
        );
        // A zero action is the volatility-managed baseline; tilts move its shares.
        let w = allocation.weights(&[0.0, 0.5, 1.0], &available, &window);
        assert_abs_diff_eq!(w[0], managed / 2.0, epsilon = 1e-12);
        assert_abs_diff_eq!(w[1], 1.5 * managed / 2.0, epsilon = 1e-12);
        assert_eq!(w[2], 0.0);
        // A calm month doubles the exposure (the cap), which the limit of 1 then scales down.
        let calm: Vec<f64> = days
            .iter()
            .enumerate()
            .flat_map(|(d, r)| {
                let r = if d >= 100 - SHORT_WINDOW {
                    r / 10.0
                } else {
                    *r
                };
                [r, r]
            })
            .collect();
        assert_eq!(volatility_managed_exposure(&calm, &[true; 2]), 2.0);
        let rules = TradingRules {
            max_gross_exposure: Some(1.0),
            ..TradingRules::default()
        };
        let target = action_target(&rules, allocation, false, &[0.0; 2], &[true; 2], &calm);
        assert_eq!(target, vec![0.5, 0.5]);
    }

    #[test]
    fn the_benchmark_trades_equal_weight_against_its_drifted_holdings() {
        let rules = TradingRules {
            cost_bps: 10.0,
            ..TradingRules::default()
        };
        let mut benchmark = EqualWeightBenchmark::new(2);
        let mut account = Account::new(2);
        for returns in [[0.1, -0.1], [0.02, 0.0], [-0.05, 0.03]] {
            let expected = account.trade(&[0.5, 0.5], &returns, &rules).net_return;
            assert_eq!(benchmark.trade(&[true, true], &returns, &rules), expected);
        }
    }

    #[test]
    fn bad_rules_are_refused() {
        let bad = |rules: TradingRules| rules.validate().unwrap_err().to_string();
        let base = TradingRules::default();
        assert!(bad(TradingRules {
            cost_bps: -1.0,
            ..base
        })
        .contains("cost of -1"));
        assert!(bad(TradingRules {
            slippage_bps: f64::NAN,
            ..base
        })
        .contains("slippage"));
        let limit = TradingRules {
            max_gross_exposure: Some(0.0),
            ..base
        };
        assert!(bad(limit).contains("gross-exposure limit 0"));
        assert!(base.validate().is_ok());
    }
}
