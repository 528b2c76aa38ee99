//! What the trading agent may compute from its window of returns besides the returns
//! themselves: each day's trailing volatility per stock, the market's trailing volatility
//! and drawdown, each stock's momentum and its rank among the stocks.
//!
//! A day's features are computed from the window alone (the [`LOOKBACK`](super::trading::LOOKBACK)
//! days of returns the agent observes), from that day and the days before it in the window, so
//! that the observation of the game, of a backtest and of `a2c act` stays the window of
//! returns, and the features of the window's first days use what the window holds of their
//! past. Every feature is in the units of a daily return (a few hundredths at most), so that
//! the agent's one `input_scale` brings them all to numbers of order one:
//!
//! - `volatility`: for each stock, the root mean square of its last [`TRAILING_DAYS`] daily
//!   returns (that day's included), the usual estimate of a daily volatility without its
//!   small mean;
//! - `market`: two numbers for the day. The market's return is the mean of the day's returns
//!   over the universe (an equal-weight portfolio rebalanced daily). The first number is its
//!   root mean square over the last [`TRAILING_DAYS`] days; the second is the market's
//!   drawdown since the window's first day, `value / running peak - 1`, divided by
//!   [`DRAWDOWN_DIVISOR`] (a drawdown of 10% reads as -0.01, a daily return's order);
//! - `momentum`: for each stock, its mean daily return from the window's first day to
//!   [`MOMENTUM_SKIP_DAYS`] days before the day (the last month left out, as in the 12-1
//!   month momentum of Jegadeesh and Titman, 1993, whose short-term reversal it skips; the
//!   window holds at most `LOOKBACK - MOMENTUM_SKIP_DAYS` = 79 such days, not twelve
//!   months), 0 for the window's first days, which have none;
//! - `momentum_rank`: for each stock, the rank of that momentum among the day's stocks,
//!   mapped linearly onto `[-1, 1]` (lowest -1, highest +1, ties sharing their mean rank)
//!   and times [`RANK_SCALE`] (a daily return's order): a cross-sectional signal that does
//!   not move with the market as a whole.
//!
//! A day's input row is its returns, then each feature asked for in the order of
//! [`Feature::ALL`]: each stock's volatility, the two market numbers, each stock's momentum,
//! each stock's momentum rank.

use serde::{Deserialize, Serialize};

/// Days of the trailing windows of the volatilities (about a trading month).
pub const TRAILING_DAYS: usize = 20;

/// The market's drawdown is divided by this so that it reads in a daily return's units.
pub const DRAWDOWN_DIVISOR: f64 = 10.0;

/// The most recent days a stock's momentum leaves out (about a trading month).
pub const MOMENTUM_SKIP_DAYS: usize = 21;

/// The momentum ranks, in `[-1, 1]`, are multiplied by this so that they read in a daily
/// return's units.
pub const RANK_SCALE: f64 = 0.01;

/// A feature the agent computes from its window, beside the returns; see the
/// [module documentation](self).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Feature {
    /// Each stock's trailing volatility.
    Volatility,
    /// The market's trailing volatility and its drawdown.
    Market,
    /// Each stock's mean daily return over the window, its last month left out.
    Momentum,
    /// Each stock's rank of that momentum among the stocks, in `[-1, 1]` times [`RANK_SCALE`].
    MomentumRank,
}

impl Feature {
    /// Every feature, in the order a day's row holds them.
    pub const ALL: [Feature; 4] = [
        Feature::Volatility,
        Feature::Market,
        Feature::Momentum,
        Feature::MomentumRank,
    ];

    /// The feature's name in a config.
    pub fn name(self) -> &'static str {
        match self {
            Feature::Volatility => "volatility",
            Feature::Market => "market",
            Feature::Momentum => "momentum",
            Feature::MomentumRank => "momentum_rank",
        }
    }

    /// The numbers it adds to a day's row for `stocks` stocks.
    fn width(self, stocks: usize) -> usize {
        match self {
            Feature::Volatility | Feature::Momentum | Feature::MomentumRank => stocks,
            Feature::Market => 2,
        }
    }
}

/// The numbers of one day's input row: the `stocks` returns and every feature of `features`.
pub fn row_width(stocks: usize, features: &[Feature]) -> usize {
    stocks + features.iter().map(|f| f.width(stocks)).sum::<usize>()
}

/// Appends to `out` the input rows of one window (`window.len() / stocks` days of `stocks`
/// returns, row-major, oldest first), each [`row_width`] numbers: the day's returns, then the
/// features of `features` in the order of [`Feature::ALL`].
///
/// # Panics
/// If `stocks` is 0 or the window is not whole days.
pub fn append_rows(window: &[f64], stocks: usize, features: &[Feature], out: &mut Vec<f64>) {
    assert!(
        stocks > 0 && window.len().is_multiple_of(stocks),
        "a window of {} values is not whole days of {stocks} stocks",
        window.len()
    );
    let volatility = features.contains(&Feature::Volatility);
    let market = features.contains(&Feature::Market);
    let momentum = features.contains(&Feature::Momentum);
    let momentum_rank = features.contains(&Feature::MomentumRank);
    let days: Vec<&[f64]> = window.chunks_exact(stocks).collect();
    // Sums of squares over the trailing days: one per stock, and the market's.
    let mut squares = vec![0.0; stocks];
    let mut market_squares = 0.0;
    let market_returns: Vec<f64> = days
        .iter()
        .map(|day| day.iter().sum::<f64>() / stocks as f64)
        .collect();
    let (mut value, mut peak) = (1.0_f64, 1.0_f64);
    // Sums of each stock's returns from the window's first day to MOMENTUM_SKIP_DAYS before.
    let mut momentum_sums = vec![0.0; stocks];
    let mut momenta = vec![0.0; stocks];
    for (t, day) in days.iter().enumerate() {
        out.extend_from_slice(day);
        // Days t - TRAILING_DAYS + 1 ..= t, or from the window's first.
        let leaving = t.checked_sub(TRAILING_DAYS).map(|s| days[s]);
        let counted = (t + 1).min(TRAILING_DAYS) as f64;
        for (i, square) in squares.iter_mut().enumerate() {
            *square += day[i] * day[i] - leaving.map_or(0.0, |d| d[i] * d[i]);
        }
        if volatility {
            out.extend(squares.iter().map(|s| (s.max(0.0) / counted).sqrt()));
        }
        let m = market_returns[t];
        market_squares += m * m
            - t.checked_sub(TRAILING_DAYS)
                .map_or(0.0, |s| market_returns[s] * market_returns[s]);
        value *= 1.0 + m;
        peak = peak.max(value);
        if market {
            out.push((market_squares.max(0.0) / counted).sqrt());
            out.push((value / peak - 1.0) / DRAWDOWN_DIVISOR);
        }
        let last = t.checked_sub(MOMENTUM_SKIP_DAYS);
        if let (Some(last), true) = (last, momentum || momentum_rank) {
            for ((sum, mean), r) in momentum_sums.iter_mut().zip(&mut momenta).zip(days[last]) {
                *sum += r;
                *mean = *sum / (last + 1) as f64;
            }
        }
        if momentum {
            out.extend_from_slice(&momenta);
        }
        if momentum_rank {
            append_ranks(&momenta, out);
        }
    }
}

/// Appends the rank of each of `values` among them, mapped onto `[-1, 1]` (ties share their
/// mean rank; all 0 for one value) and times [`RANK_SCALE`].
fn append_ranks(values: &[f64], out: &mut Vec<f64>) {
    let n = values.len();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
    let start = out.len();
    out.resize(start + n, 0.0);
    let mut first = 0;
    while first < n {
        // The run of equal values order[first..end] shares the mean of ranks first..end-1.
        let mut end = first + 1;
        while end < n && values[order[end]] == values[order[first]] {
            end += 1;
        }
        let mean_rank = (first + end - 1) as f64 / 2.0;
        let spread = match n {
            1 => 0.0,
            _ => 2.0 * mean_rank / (n - 1) as f64 - 1.0,
        };
        for &i in &order[first..end] {
            out[start + i] = spread * RANK_SCALE;
        }
        first = end;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    /// The features of day `t` computed from their definitions, directly.
    fn by_definition(window: &[f64], stocks: usize, t: usize) -> (Vec<f64>, f64, f64) {
        let day = |d: usize| &window[d * stocks..(d + 1) * stocks];
        let first = (t + 1).saturating_sub(TRAILING_DAYS);
        let n = (t + 1 - first) as f64;
        let rms = |xs: Vec<f64>| (xs.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
        let vols = (0..stocks)
            .map(|i| rms((first..=t).map(|d| day(d)[i]).collect()))
            .collect();
        let market = |d: usize| day(d).iter().sum::<f64>() / stocks as f64;
        let market_vol = rms((first..=t).map(market).collect());
        let values: Vec<f64> = (0..=t)
            .scan(1.0, |v, d| {
                *v *= 1.0 + market(d);
                Some(*v)
            })
            .collect();
        let peak = values.iter().cloned().fold(1.0, f64::max);
        (
            vols,
            market_vol,
            (values[t] / peak - 1.0) / DRAWDOWN_DIVISOR,
        )
    }

    #[test]
    fn each_days_row_holds_its_returns_then_the_features_by_their_definitions() {
        let stocks = 3;
        let days = 45;
        // Returns that rise, then fall: the market has a drawdown in the window's second half.
        let window: Vec<f64> = (0..days * stocks)
            .map(|k| {
                let (d, i) = (k / stocks, k % stocks);
                let trend = if d < 25 { 0.004 } else { -0.006 };
                trend + 0.01 * ((k * 7 % 11) as f64 / 11.0 - 0.5) * (i + 1) as f64
            })
            .collect();
        let features = [Feature::Volatility, Feature::Market];
        let width = row_width(stocks, &features);
        assert_eq!(width, 3 + 3 + 2);
        let mut rows = Vec::new();
        append_rows(&window, stocks, &features, &mut rows);
        assert_eq!(rows.len(), days * width);
        let mut deepest: f64 = 0.0;
        for t in 0..days {
            let row = &rows[t * width..(t + 1) * width];
            assert_eq!(row[..stocks], window[t * stocks..(t + 1) * stocks]);
            let (vols, market_vol, drawdown) = by_definition(&window, stocks, t);
            for i in 0..stocks {
                assert_abs_diff_eq!(row[stocks + i], vols[i], epsilon = 1e-15);
            }
            assert_abs_diff_eq!(row[2 * stocks], market_vol, epsilon = 1e-15);
            assert_abs_diff_eq!(row[2 * stocks + 1], drawdown, epsilon = 1e-15);
            deepest = deepest.min(drawdown);
        }
        assert!(
            deepest < -0.001,
            "the falling half is a drawdown: {deepest}"
        );
    }

    #[test]
    fn the_momentum_and_its_rank_follow_their_definitions_day_by_day() {
        let stocks = 4;
        let days = 60;
        let window: Vec<f64> = (0..days * stocks)
            .map(|k| 0.01 * ((k * 13 % 17) as f64 / 17.0 - 0.5) + 0.0005 * (k % stocks) as f64)
            .collect();
        let features = [Feature::Market, Feature::Momentum, Feature::MomentumRank];
        let width = row_width(stocks, &features);
        assert_eq!(width, stocks + 2 + 2 * stocks);
        let mut rows = Vec::new();
        append_rows(&window, stocks, &features, &mut rows);
        for t in 0..days {
            let row = &rows[t * width..(t + 1) * width];
            let (momenta, ranks) = row[stocks + 2..].split_at(stocks);
            for i in 0..stocks {
                // The mean of days 0 ..= t - 21, each summed directly.
                let expected = match t.checked_sub(MOMENTUM_SKIP_DAYS) {
                    None => 0.0,
                    Some(last) => {
                        (0..=last).map(|d| window[d * stocks + i]).sum::<f64>() / (last + 1) as f64
                    }
                };
                assert_abs_diff_eq!(momenta[i], expected, epsilon = 1e-15);
                // Rank by counting: the stocks below, and half of those tied (itself too).
                let below = momenta.iter().filter(|m| **m < momenta[i]).count() as f64;
                let tied = momenta.iter().filter(|m| **m == momenta[i]).count() as f64;
                let rank = below + (tied - 1.0) / 2.0;
                let spread = 2.0 * rank / (stocks - 1) as f64 - 1.0;
                assert_abs_diff_eq!(ranks[i], spread * RANK_SCALE, epsilon = 1e-15);
            }
        }
        // Before a month has passed there is no momentum: every rank is the shared middle.
        assert!(rows[stocks + 2 + stocks..width].iter().all(|r| *r == 0.0));
    }

    #[test]
    fn ranks_by_hand_with_a_tie() {
        // Appended after what the row already holds.
        let mut out = vec![7.0];
        append_ranks(&[0.3, -0.1, 0.3, 0.0], &mut out);
        assert_eq!(out[0], 7.0);
        // Sorted: -0.1 (rank 0), 0.0 (rank 1), then 0.3 twice (ranks 2 and 3: 2.5 each);
        // rank r of 4 maps to 2r/3 - 1.
        let expected = [2.0 / 3.0, -1.0, 2.0 / 3.0, -1.0 / 3.0];
        for (got, want) in out[1..].iter().zip(expected) {
            assert_abs_diff_eq!(*got, want * RANK_SCALE, epsilon = 1e-15);
        }
        let mut one = Vec::new();
        append_ranks(&[0.02], &mut one);
        assert_eq!(one, [0.0]);
    }

    #[test]
    fn the_returns_alone_are_the_window_itself() {
        let window = [0.01, -0.02, 0.03, 0.0];
        let mut rows = Vec::new();
        append_rows(&window, 2, &[], &mut rows);
        assert_eq!(rows, window);
        assert_eq!(row_width(2, &[]), 2);
        let mut market_only = Vec::new();
        append_rows(&window, 2, &[Feature::Market], &mut market_only);
        assert_eq!(row_width(2, &[Feature::Market]), 4);
        // Day 0: market -0.005, rms 0.005, value 0.995 below its peak 1.
        assert_abs_diff_eq!(market_only[2], 0.005, epsilon = 1e-15);
        assert_abs_diff_eq!(market_only[3], -0.0005, epsilon = 1e-15);
    }
}
