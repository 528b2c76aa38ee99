//! Backtests of allocation policies with standard performance metrics.
//!
//! A backtest plays an [`AllocationPolicy`] over a [`Market`] by the rules of the portfolio
//! game ([`crate::env::portfolio`]): the first [`LOOKBACK`] trading days are the first
//! observation's lookback, so the first scored day is the 101st. For each scored day `t`, the
//! policy sees the game's observation (the 100 days of returns before `t`) and the weights it
//! holds, and decides, at the close of day `t-1`, the weights that earn day `t`'s return. The
//! [`TradingRules`] (costs, exposure limit) and the [`Reward`] are the game's, so the reward
//! column is exactly what the game would have paid. Unlike the game, which drops the last
//! window, a backtest scores every day up to the last one.
//!
//! The built-in [`baselines`] are equal weight rebalanced daily, buy and hold, and cash;
//! [`weights_file::WeightsFile`] plays dated weights from a CSV file; [`AgentPolicy`] plays a
//! trained trading agent's mean action, [`EnsemblePolicy`] the average of several agents'; [`seeds`] trains several seeds of the trading agent
//! and backtests each in sample. Every backtest also measures the policy's [`activity`]: how
//! far its returns are from those of one fixed portfolio.

pub mod activity;
pub mod agent;
pub mod baselines;
pub mod ensemble;
pub mod metrics;
pub mod plot;
pub mod seeds;
pub mod walk_forward;
pub mod weights_file;

pub use activity::{Activity, ActivitySums};
pub use agent::AgentPolicy;
pub use baselines::{Baseline, BuyAndHold, Cash, EqualWeight};
pub use ensemble::EnsemblePolicy;
pub use metrics::Metrics;
pub use weights_file::WeightsFile;

use crate::env::portfolio::{Reward, RewardTracker, LOOKBACK};
use crate::error::{Error, Result};
use crate::files::write_atomic;
use crate::market::trading::{
    gross_exposure, Account, EqualWeightBenchmark, TradingRules, TRADING_DAYS_PER_YEAR,
};
use crate::market::Market;
use chrono::NaiveDate;
use std::path::Path;

/// What a policy knows when it decides, at the close of the day before [`Decision::date`].
#[derive(Debug, Clone, Copy)]
pub struct Decision<'a> {
    /// The day whose return the chosen weights will earn.
    pub date: NaiveDate,
    /// The stocks, in the order of the weights.
    pub tickers: &'a [String],
    /// The game's observation: the [`LOOKBACK`] days of returns before `date`, row-major
    /// (`LOOKBACK x tickers.len()`), oldest first.
    pub observation: &'a [f64],
    /// The weights held now: yesterday's, drifted by yesterday's returns (all 0 at the start).
    pub holdings: &'a [f64],
    /// Whether each stock has had a price by now (a stock that has not is not yet listed).
    pub available: &'a [bool],
}

/// Anything that turns what it knows at a close into target weights.
pub trait AllocationPolicy {
    /// A short name for tables and plots.
    fn name(&self) -> &str;

    /// The stocks it allocates over; `None`: all stocks of the data.
    fn universe(&self) -> Option<&[String]> {
        None
    }

    /// The target weights, one per ticker of the decision, each in `[-1, 1]` (the game's
    /// rules clip and scale them).
    fn weights(&mut self, decision: &Decision<'_>) -> Result<Vec<f64>>;

    /// The action behind the last answer of [`weights`](Self::weights), each coordinate in
    /// `[-1, 1]`, for a policy whose weights come from a bounded action (an agent's squashed
    /// mean action); `None` for a policy that has none (the default). The backtest counts the
    /// days on which it is saturated ([`activity::is_saturated`]).
    fn last_action(&self) -> Option<&[f64]> {
        None
    }
}

/// How a backtest trades and scores; the default is the book game's (no costs, rolling
/// Sharpe).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BacktestSettings {
    /// Costs, slippage and exposure limit.
    pub trading: TradingRules,
    /// The game reward reported for each day.
    pub reward: Reward,
    /// Trading days by which a policy's information lags its trade: 0 decides on the returns
    /// up to the close it trades at (the game's rule); 1 on the returns up to the close
    /// before, as if each decision were traded a day late (what signals computed at a close
    /// earn when they can only be traded at the next one). The holdings and which stocks
    /// have a price are today's; the first `execution_lag` days, which have no lagged window
    /// yet, are held in cash.
    pub execution_lag: usize,
}

/// One scored day.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DailyRecord {
    /// The day.
    pub date: NaiveDate,
    /// The portfolio's return that day, net of costs.
    pub portfolio_return: f64,
    /// The portfolio's value after the day, starting from 1.
    pub equity: f64,
    /// The value traded at the close before the day, as a fraction of the portfolio's value.
    pub turnover: f64,
    /// The game's reward for the day.
    pub reward: f64,
    /// The gross exposure held over the day, `sum |w|` of the weights traded to at the close
    /// before it (1: fully invested; below 1: partly in cash); 0 in a record written before
    /// it was kept.
    #[serde(default)]
    pub gross_exposure: f64,
}

/// The outcome of a backtest.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BacktestResult {
    /// The policy's name.
    pub name: String,
    /// The stocks it allocated over.
    pub tickers: Vec<String>,
    /// The first day of the first observation's lookback.
    pub lookback_start: NaiveDate,
    /// Every scored day.
    pub days: Vec<DailyRecord>,
    /// The metrics of the scored days.
    pub metrics: Metrics,
    /// The sums over the scored days from which the policy's [`Activity`] is computed
    /// ([`activity`](Self::activity)); empty in a record written before they were kept.
    #[serde(default)]
    pub activity_sums: ActivitySums,
    /// The day the portfolio's value reached zero, if it did: the backtest stops there (a
    /// ruined account cannot trade on), and its ratios are not given.
    pub ruined_on: Option<NaiveDate>,
    /// The annual risk-free rate of the trading rules: what cash earned, and what the Sharpe
    /// and Sortino ratios are in excess of.
    #[serde(default)]
    pub risk_free_rate: f64,
}

impl BacktestResult {
    /// The daily returns in excess of the risk-free rate, those whose Sharpe ratio the metrics
    /// give.
    pub fn excess_returns(&self) -> Vec<f64> {
        let risk_free = self.risk_free_rate / TRADING_DAYS_PER_YEAR;
        self.days
            .iter()
            .map(|d| d.portfolio_return - risk_free)
            .collect()
    }

    /// The policy's activity over the scored days.
    pub fn activity(&self) -> Activity {
        self.activity_sums.summary()
    }

    /// The daily record as CSV: `date,portfolio_return,equity,turnover,reward,gross_exposure`,
    /// numbers at full precision (they read back as the same `f64`).
    pub fn daily_csv(&self) -> String {
        let mut writer = csv::Writer::from_writer(Vec::new());
        for day in &self.days {
            writer
                .serialize(day)
                .expect("a daily record serialises to CSV");
        }
        let bytes = writer.into_inner().expect("writing to memory cannot fail");
        String::from_utf8(bytes).expect("the CSV of dates and numbers is UTF-8")
    }

    /// Writes [`daily_csv`](Self::daily_csv) to `path`, atomically.
    pub fn write_daily_csv(&self, path: &Path) -> Result<()> {
        write_atomic(path, self.daily_csv().as_bytes())
    }
}

/// Plays `policy` over `data` (restricted to the policy's universe, as if only those stocks
/// had been loaded), calling `progress(done, total)` after each scored day. A day that loses
/// the whole portfolio (or more: a loss is at most everything) ends the backtest there.
///
/// Fails if the policy's universe has a ticker the data lacks, the market has fewer than
/// `LOOKBACK + 1` days, the settings are invalid, or the policy fails or answers with the
/// wrong number of weights or a weight that is not a number.
pub fn backtest(
    data: &Market,
    policy: &mut dyn AllocationPolicy,
    settings: &BacktestSettings,
    mut progress: impl FnMut(usize, usize),
) -> Result<BacktestResult> {
    settings.trading.validate()?;
    let selected;
    let market = match policy.universe() {
        None => data,
        Some(tickers) => {
            let columns = data.columns_of(tickers).map_err(|t| {
                Error::Argument(format!(
                    "policy {}: the data has no stock {t}",
                    policy.name()
                ))
            })?;
            selected = data.select(&columns);
            &selected
        }
    };
    let (days, n) = (market.n_days(), market.n_stocks());
    if days <= LOOKBACK {
        return Err(Error::Argument(format!(
            "the chosen dates hold {days} trading days; a backtest needs at least {}: {LOOKBACK} of lookback and one to score",
            LOOKBACK + 1
        )));
    }
    let dates = market.dates();
    let mut account = Account::new(n);
    let mut tracker = RewardTracker::new(settings.reward);
    let mut benchmark = EqualWeightBenchmark::new(n);
    let mut available = vec![false; n];
    let mut equity = 1.0;
    let mut ruined_on = None;
    let mut records = Vec::with_capacity(days - LOOKBACK);
    let mut activity_sums = ActivitySums::new(n);
    let lag = settings.execution_lag;
    for (t, &date) in dates.iter().enumerate().skip(LOOKBACK) {
        for (col, a) in available.iter_mut().enumerate() {
            *a = market.has_price(t - 1, col);
        }
        // Until a whole lagged window exists, the account holds what it has: cash.
        let target = match t.checked_sub(LOOKBACK + lag) {
            None => account.holdings().to_vec(),
            Some(start) => {
                let decision = Decision {
                    date,
                    tickers: market.tickers(),
                    observation: market.rows(start..t - lag),
                    holdings: account.holdings(),
                    available: &available,
                };
                let weights = policy.weights(&decision)?;
                check_weights(policy.name(), &decision, &weights)?;
                settings.trading.target(&weights)
            }
        };
        let trade = account.trade(&target, market.row(t), &settings.trading);
        activity_sums.push(
            market.row(t),
            &target,
            trade.gross_return,
            policy.last_action(),
        );
        let benchmark_return = match settings.reward.needs_benchmark() {
            true => benchmark.trade(&available, market.row(t), &settings.trading),
            false => 0.0,
        };
        // A loss of everything or more (leverage, costs) ends the account.
        let net_return = trade.net_return.max(-1.0);
        equity *= 1.0 + net_return;
        records.push(DailyRecord {
            date,
            portfolio_return: net_return,
            equity,
            turnover: trade.turnover,
            reward: tracker.push(net_return, benchmark_return),
            gross_exposure: gross_exposure(&target),
        });
        progress(t + 1 - LOOKBACK, days - LOOKBACK);
        if equity <= 0.0 {
            ruined_on = Some(date);
            break;
        }
    }
    let risk_free_rate = settings.trading.risk_free_rate;
    let metrics = record_metrics(&records, risk_free_rate, ruined_on.is_some());
    Ok(BacktestResult {
        name: policy.name().to_string(),
        tickers: market.tickers().to_vec(),
        lookback_start: dates[0],
        days: records,
        metrics,
        activity_sums,
        ruined_on,
        risk_free_rate,
    })
}

/// The metrics of a daily record at the annual `risk_free_rate`; those of a ruined account
/// (no ratios) if `ruined`.
fn record_metrics(days: &[DailyRecord], risk_free_rate: f64, ruined: bool) -> Metrics {
    let column = |f: fn(&DailyRecord) -> f64| days.iter().map(f).collect::<Vec<f64>>();
    let metrics = Metrics::compute(
        &column(|d| d.portfolio_return),
        risk_free_rate / TRADING_DAYS_PER_YEAR,
        &column(|d| d.turnover),
        &column(|d| d.reward),
    );
    match ruined {
        true => metrics.ruined(),
        false => metrics,
    }
}

/// A policy's answer must have one number per stock.
fn check_weights(name: &str, decision: &Decision<'_>, weights: &[f64]) -> Result<()> {
    if weights.len() != decision.tickers.len() {
        return Err(Error::Argument(format!(
            "policy {name} gave {} weights for {} stocks on {}",
            weights.len(),
            decision.tickers.len(),
            decision.date
        )));
    }
    if let Some(i) = weights.iter().position(|w| w.is_nan()) {
        return Err(Error::Argument(format!(
            "policy {name} gave weight NaN to {} on {}",
            decision.tickers[i], decision.date
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    /// 103 days of two stocks: returns 0 during the lookback, then A +10%, -10%, +10% and
    /// B 0%, +20%, -50%.
    fn market() -> Market {
        let start = NaiveDate::from_ymd_opt(2020, 1, 1).unwrap();
        let dates = (0..103).map(|d| start + chrono::Days::new(d)).collect();
        let mut returns = vec![0.0; 100 * 2];
        returns.extend([0.1, 0.0, -0.1, 0.2, 0.1, -0.5]);
        Market::from_returns(vec!["A".into(), "B".into()], dates, returns).unwrap()
    }

    /// All in A, then all in B, then all in A: one stock a day, by the day.
    struct Alternating(usize);

    impl AllocationPolicy for Alternating {
        fn name(&self) -> &str {
            "alternating"
        }

        fn weights(&mut self, _: &Decision<'_>) -> Result<Vec<f64>> {
            self.0 += 1;
            Ok(match self.0 % 2 {
                1 => vec![1.0, 0.0],
                _ => vec![0.0, 1.0],
            })
        }
    }

    #[test]
    fn a_lag_decides_on_the_window_a_day_older_and_holds_cash_until_one_exists() {
        let returns = |lag: usize| -> Vec<f64> {
            let settings = BacktestSettings {
                execution_lag: lag,
                ..BacktestSettings::default()
            };
            let result = backtest(&market(), &mut Alternating(0), &settings, |_, _| {}).unwrap();
            result.days.iter().map(|d| d.portfolio_return).collect()
        };
        // Days 1-3: A +10%, -10%, +10%; B 0%, +20%, -50%. Without a lag the decisions A, B,
        // A earn A's day 1, B's day 2, A's day 3; with one, cash on day 1 (no window yet),
        // then A's day 2 and B's day 3.
        assert_eq!(returns(0), [0.1, 0.2, 0.1]);
        assert_eq!(returns(1), [0.0, -0.1, -0.5]);
        assert_eq!(returns(3), [0.0, 0.0, 0.0]);
        // The k-th decision a day late sees the window the k-th decision without a lag saw.
        struct Recording(Vec<Vec<f64>>);
        impl AllocationPolicy for Recording {
            fn name(&self) -> &str {
                "recording"
            }
            fn weights(&mut self, decision: &Decision<'_>) -> Result<Vec<f64>> {
                self.0.push(decision.observation.to_vec());
                Ok(vec![0.5, 0.5])
            }
        }
        let seen = |lag: usize| {
            let settings = BacktestSettings {
                execution_lag: lag,
                ..BacktestSettings::default()
            };
            let mut policy = Recording(Vec::new());
            backtest(&market(), &mut policy, &settings, |_, _| {}).unwrap();
            policy.0
        };
        let (now, late) = (seen(0), seen(1));
        assert_eq!((now.len(), late.len()), (3, 2));
        assert_eq!(late[..], now[..2]);
    }

    #[test]
    fn equal_weight_with_costs_by_hand() {
        let settings = BacktestSettings {
            trading: TradingRules {
                cost_bps: 100.0,
                ..TradingRules::default()
            },
            ..BacktestSettings::default()
        };
        let result = backtest(&market(), &mut EqualWeight, &settings, |_, _| {}).unwrap();
        let d = &result.days;
        assert_eq!(d.len(), 3);
        assert_eq!(d[0].date.to_string(), "2020-04-10");
        // Day 1: buy [0.5, 0.5] from cash: turnover 1, cost 0.01; gross 0.05; net 0.04.
        assert_abs_diff_eq!(d[0].turnover, 1.0, epsilon = 1e-15);
        assert_abs_diff_eq!(d[0].portfolio_return, 0.04, epsilon = 1e-15);
        // Held after day 1: [0.55, 0.5] / 1.04. Rebalance: |0.5 - 0.55/1.04| + |0.5 - 0.5/1.04|
        // = (0.55 - 0.52)/1.04 + (0.52 - 0.5)/1.04 = 0.05/1.04.
        let turnover2 = 0.05 / 1.04;
        assert_abs_diff_eq!(d[1].turnover, turnover2, epsilon = 1e-15);
        // Day 2: gross 0.5*(-0.1) + 0.5*0.2 = 0.05; net 0.05 - 0.01 * turnover2.
        let net2 = 0.05 - 0.01 * turnover2;
        assert_abs_diff_eq!(d[1].portfolio_return, net2, epsilon = 1e-15);
        assert_abs_diff_eq!(d[1].equity, 1.04 * (1.0 + net2), epsilon = 1e-15);
        // Fewer than 20 returns: the book reward is 0.
        assert!(d.iter().all(|r| r.reward == 0.0));
        assert_eq!(result.metrics.days, 3);
        assert_eq!(result.lookback_start.to_string(), "2020-01-01");
    }

    #[test]
    fn buy_and_hold_trades_once_and_cash_never() {
        let settings = BacktestSettings::default();
        let held = backtest(&market(), &mut BuyAndHold::default(), &settings, |_, _| {}).unwrap();
        let turnover: Vec<f64> = held.days.iter().map(|d| d.turnover).collect();
        assert_abs_diff_eq!(turnover[0], 1.0, epsilon = 1e-15);
        assert!(
            turnover[1..].iter().all(|t| t.abs() < 1e-15),
            "{turnover:?}"
        );
        // Its value is the mean of the two stocks' values: A 1.1*0.9*1.1 = 1.089,
        // B 1*1.2*0.5 = 0.6, so the equity ends at (1.089 + 0.6) / 2 = 0.8445.
        assert_abs_diff_eq!(held.days[2].equity, 0.8445, epsilon = 1e-14);
        let cash = backtest(&market(), &mut Cash, &settings, |_, _| {}).unwrap();
        assert!(cash
            .days
            .iter()
            .all(|d| d.equity == 1.0 && d.turnover == 0.0));
    }

    #[test]
    fn the_daily_csv_keeps_full_precision() {
        let result = backtest(
            &market(),
            &mut EqualWeight,
            &BacktestSettings::default(),
            |_, _| {},
        )
        .unwrap();
        let csv = result.daily_csv();
        let mut lines = csv.lines();
        assert_eq!(
            lines.next(),
            Some("date,portfolio_return,equity,turnover,reward,gross_exposure")
        );
        for (line, day) in lines.zip(&result.days) {
            let fields: Vec<&str> = line.split(',').collect();
            assert_eq!(fields[0], day.date.to_string());
            assert_eq!(fields[1].parse::<f64>().unwrap(), day.portfolio_return);
            assert_eq!(fields[2].parse::<f64>().unwrap(), day.equity);
            assert_eq!(fields[5].parse::<f64>().unwrap(), day.gross_exposure);
        }
        // Equal weight holds everything from the first scored day.
        assert!(result
            .days
            .iter()
            .all(|d| (d.gross_exposure - 1.0).abs() < 1e-12));
    }

    #[test]
    fn progress_counts_every_scored_day() {
        let mut calls = Vec::new();
        backtest(
            &market(),
            &mut Cash,
            &BacktestSettings::default(),
            |done, total| calls.push((done, total)),
        )
        .unwrap();
        assert_eq!(calls, [(1, 3), (2, 3), (3, 3)]);
    }

    /// 100 days of lookback, then `scored` days of `n` stocks' returns uniform in [-2%, 2%].
    fn random_market(n: usize, scored: usize) -> Market {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let start = NaiveDate::from_ymd_opt(2020, 1, 1).unwrap();
        let dates = (0..(LOOKBACK + scored) as u64)
            .map(|d| start + chrono::Days::new(d))
            .collect();
        let returns = (0..(LOOKBACK + scored) * n)
            .map(|_| rng.random_range(-0.02..0.02))
            .collect();
        let tickers = (0..n).map(|i| format!("S{i}")).collect();
        Market::from_returns(tickers, dates, returns).unwrap()
    }

    /// All in the one stock after a day it rose, all out after a day it fell.
    struct FollowsYesterday;

    impl AllocationPolicy for FollowsYesterday {
        fn name(&self) -> &str {
            "follows yesterday"
        }
        fn weights(&mut self, decision: &Decision<'_>) -> Result<Vec<f64>> {
            let yesterday = decision.observation[decision.observation.len() - 1];
            Ok(vec![if yesterday > 0.0 { 1.0 } else { 0.0 }])
        }
    }

    #[test]
    fn the_activity_fits_the_return_before_costs() {
        let settings = BacktestSettings {
            trading: TradingRules {
                cost_bps: 25.0,
                ..TradingRules::default()
            },
            ..BacktestSettings::default()
        };
        // Equal weight over 4 stocks pays to undo each day's drift, but before costs it earns
        // exactly the fixed portfolio's return.
        let result = backtest(
            &random_market(4, 80),
            &mut EqualWeight,
            &settings,
            |_, _| {},
        )
        .unwrap();
        let activity = result.activity();
        assert_abs_diff_eq!(activity.static_r2.unwrap(), 1.0, epsilon = 1e-12);
        assert!(activity.is_static);
        assert_eq!(activity.days, 80);
        assert_eq!(activity.saturated_share, None);
        // One stock, switched in and out: the R² is the squared correlation of the return
        // before costs (the net return plus turnover times the cost rate) with the stock's.
        let market = random_market(1, 300);
        let result = backtest(&market, &mut FollowsYesterday, &settings, |_, _| {}).unwrap();
        let gross: Vec<f64> = result
            .days
            .iter()
            .map(|d| d.portfolio_return + d.turnover * 25e-4)
            .collect();
        let stock: Vec<f64> = (LOOKBACK..market.n_days())
            .map(|t| market.row(t)[0])
            .collect();
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let (mx, my) = (mean(&stock), mean(&gross));
        let s = |a: &[f64], ma: f64, b: &[f64], mb: f64| -> f64 {
            a.iter().zip(b).map(|(a, b)| (a - ma) * (b - mb)).sum()
        };
        let expected = s(&stock, mx, &gross, my).powi(2)
            / (s(&stock, mx, &stock, mx) * s(&gross, my, &gross, my));
        let r2 = result.activity().static_r2.unwrap();
        assert_abs_diff_eq!(r2, expected, epsilon = 1e-10);
        assert!(r2 < 0.8, "{r2}");
        assert!(!result.activity().is_static);
    }

    /// A policy that answers with the wrong number of weights.
    struct Broken;

    impl AllocationPolicy for Broken {
        fn name(&self) -> &str {
            "broken"
        }
        fn weights(&mut self, _: &Decision<'_>) -> Result<Vec<f64>> {
            Ok(vec![0.0])
        }
    }

    #[test]
    fn bad_answers_and_short_ranges_are_errors() {
        let settings = BacktestSettings::default();
        let e = backtest(&market(), &mut Broken, &settings, |_, _| {}).unwrap_err();
        assert!(e
            .to_string()
            .contains("policy broken gave 1 weights for 2 stocks"));
        let short = market().select(&[0]);
        let dates = short.dates()[..100].to_vec();
        let tiny = Market::from_returns(vec!["A".into()], dates, vec![0.0; 100]).unwrap();
        let e = backtest(&tiny, &mut Cash, &settings, |_, _| {}).unwrap_err();
        assert!(e.to_string().contains("hold 100 trading days"), "{e}");
    }
}
