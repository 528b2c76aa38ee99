//! The stock-portfolio allocation game of docs/reference.md section 3.
//!
//! At each reset a universe of `N` stocks is drawn from a [`Market`]. The agent sees the last
//! [`LOOKBACK`] days of the universe's daily returns and answers with an allocation in
//! `[-1, 1]^N` (negative means short); it is scored on the next day's returns. Window `i` of
//! the universe's return matrix is rows `i..i+101`: its first 100 rows are the observation,
//! flattened row-major (`100 * N` values, oldest day first), and its last row scores the
//! action. An episode walks the windows `i = 0 .. n_days - 101` (the last possible window is
//! dropped, as the reference does).
//!
//! The default [`PortfolioSettings`] are the book's: all stocks of the data (up to
//! [`BOOK_UNIVERSE`]), no costs, no exposure limit, the rolling 20-day Sharpe reward, and
//! episodes over all windows. Every improvement is an option, off by default: costs and
//! slippage ([`TradingRules`]), a gross-exposure limit, other [`Reward`]s, random episode
//! starts and a maximum episode length. The date range is chosen when the market is loaded
//! ([`crate::market::LoadOptions::range`]), so that training and testing can use disjoint
//! periods.

use super::{BoxSpace, Env, Step};
use crate::error::{Error, Result};
use crate::market::trading::{
    action_target, Account, Allocation, EqualWeightBenchmark, Trade, TradingRules,
};
use crate::market::Market;
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

mod reward;
mod saved;

pub use crate::market::trading::LOOKBACK;
pub use reward::{
    Reward, RewardTracker, DEFAULT_DSR_ETA, LOG_RETURN_FLOOR, SHARPE_EPSILON, SHARPE_WINDOW,
};
/// The reference's universe size; the default universe is all stocks, up to this many.
pub const BOOK_UNIVERSE: usize = 100;

/// The settings of the game; the default is the book's.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PortfolioSettings {
    /// Stocks in the universe, drawn at each reset; `None`: all stocks of the market, up to
    /// [`BOOK_UNIVERSE`].
    pub universe_size: Option<usize>,
    /// Costs, slippage and exposure limit.
    pub trading: TradingRules,
    /// How an action becomes an allocation: directly (the book's), or as a tilt away from
    /// equal weight.
    #[serde(default)]
    pub allocation: Allocation,
    /// Whether the action has one coordinate more, the share of the allocation invested
    /// ([`exposure_share`](crate::market::trading::exposure_share)): the agent can then hold cash.
    #[serde(default)]
    pub exposure_action: bool,
    /// The reward.
    pub reward: Reward,
    /// Start each episode at a window drawn uniformly at random (such that a full
    /// `max_episode_steps` episode fits) instead of the first.
    pub random_start: bool,
    /// End an episode, as truncated, after this many steps.
    pub max_episode_steps: Option<usize>,
}

/// The portfolio game; see the [module documentation](self).
///
/// Observations are `LOOKBACK * N` returns, row-major; actions are `N` weights, clipped into
/// `[-1, 1]` (then scaled to the exposure limit, if any). A step that reaches the last window
/// is *terminated*; one that reaches `max_episode_steps` first is *truncated*. The final
/// step's observation is the window that would come next (the one the book drops): it has the
/// right shape, and as the step is terminated its value is never used.
#[derive(Debug, Clone)]
pub struct Portfolio {
    market: Market,
    settings: PortfolioSettings,
    universe_size: usize,
    rng: ChaCha8Rng,
    /// The columns of `market` the episode's universe holds, in order.
    columns: Vec<usize>,
    /// The market of the episode's universe; `None` when it is all of `market`.
    universe: Option<Market>,
    /// The episode in play.
    episode: Episode,
}

/// The episode in play: where it is, the account, and what the reward and the status track;
/// all of it is saved with the game (`saved.rs`), the universe beside it.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Episode {
    /// The window to be scored next.
    window: usize,
    /// The window at which the episode stops.
    end: usize,
    account: Account,
    /// The equal-weight portfolio traded alongside, where the reward compares with it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    benchmark: Option<EqualWeightBenchmark>,
    tracker: RewardTracker,
    /// The portfolio's Sharpe ratio and value this episode, for [`Env::status`].
    status: PortfolioStatus,
    last_trade: Option<Trade>,
    done: bool,
}

impl Episode {
    /// An episode of `stocks` stocks from window `start` to window `end`, nothing traded yet,
    /// with an equal-weight benchmark where `reward` compares with one.
    fn new(start: usize, end: usize, stocks: usize, reward: Reward) -> Self {
        Self {
            window: start,
            end,
            account: Account::new(stocks),
            benchmark: reward
                .needs_benchmark()
                .then(|| EqualWeightBenchmark::new(stocks)),
            tracker: RewardTracker::new(reward),
            status: PortfolioStatus::new(),
            last_trade: None,
            done: false,
        }
    }
}

/// What a person watching the training wants to know about the episode so far, whatever the
/// reward: the 20-day Sharpe ratio of the portfolio's net daily returns (the book's reward
/// formula) and the value of one unit invested at the episode's start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct PortfolioStatus {
    sharpe: RewardTracker,
    last_sharpe: f64,
    days: usize,
    value: f64,
}

impl PortfolioStatus {
    fn new() -> Self {
        Self {
            sharpe: RewardTracker::new(Reward::RollingSharpe),
            last_sharpe: 0.0,
            days: 0,
            value: 1.0,
        }
    }

    /// Records a day's net return.
    fn push(&mut self, net_return: f64) {
        self.last_sharpe = self.sharpe.push(net_return, 0.0);
        self.days += 1;
        self.value *= 1.0 + net_return;
    }

    /// One line for a progress display.
    fn describe(&self) -> String {
        if self.days < SHARPE_WINDOW {
            format!(
                "portfolio value {:.3} (Sharpe from day {SHARPE_WINDOW})",
                self.value
            )
        } else {
            format!(
                "portfolio {SHARPE_WINDOW}-day Sharpe {:+.3}, value {:.3}",
                self.last_sharpe, self.value
            )
        }
    }
}

impl Portfolio {
    /// The game on `market` with `settings`. Its random generator is seeded with 0 until the
    /// first seeded [`reset`](Env::reset); until the first reset, the episode is the one over
    /// the first `N` stocks from the first window.
    ///
    /// Fails if the universe size is 0 or larger than the market, the trading rules or the
    /// reward's rate are invalid, `max_episode_steps` is 0, or some stock has fewer than
    /// `LOOKBACK + 2` days of its own prices (then some universe would have no window).
    pub fn new(market: Market, settings: PortfolioSettings) -> Result<Self> {
        let stocks = market.n_stocks();
        let universe_size = settings.universe_size.unwrap_or(stocks.min(BOOK_UNIVERSE));
        if universe_size == 0 || universe_size > stocks {
            return Err(Error::Argument(format!(
                "universe of {universe_size} stocks: expected 1 to {stocks}, the stocks of the data"
            )));
        }
        settings.trading.validate()?;
        settings.allocation.check()?;
        settings.reward.check()?;
        if settings.max_episode_steps == Some(0) {
            return Err(Error::Argument(
                "maximum episode length 0: expected at least 1 step".into(),
            ));
        }
        let needed = LOOKBACK + 2;
        if let Some(col) = (0..stocks).find(|c| market.days_traded(*c) < needed) {
            return Err(Error::Argument(format!(
                "{} has {} days of prices in the chosen range; the game needs at least {needed}",
                market.tickers()[col],
                market.days_traded(col)
            )));
        }
        let mut game = Self {
            market,
            settings,
            universe_size,
            rng: ChaCha8Rng::seed_from_u64(0),
            columns: Vec::new(),
            universe: None,
            episode: Episode::new(0, 0, universe_size, settings.reward),
        };
        let first: Vec<usize> = (0..universe_size).collect();
        game.start_episode(&first, false);
        Ok(game)
    }

    /// The settings.
    pub fn settings(&self) -> &PortfolioSettings {
        &self.settings
    }

    /// The whole market the universes are drawn from.
    pub fn market(&self) -> &Market {
        &self.market
    }

    /// The market of the current episode's universe.
    pub fn universe(&self) -> &Market {
        self.universe.as_ref().unwrap_or(&self.market)
    }

    /// The tickers of the current universe, in the order of the action's entries.
    pub fn tickers(&self) -> &[String] {
        self.universe().tickers()
    }

    /// Stocks in each episode's universe.
    pub fn universe_size(&self) -> usize {
        self.universe_size
    }

    /// Windows of the current universe: the steps of an episode over all of them.
    pub fn windows(&self) -> usize {
        self.universe().n_days() - LOOKBACK - 1
    }

    /// Returns, turnover and cost of the last step; `None` right after a reset.
    pub fn last_trade(&self) -> Option<&Trade> {
        self.episode.last_trade.as_ref()
    }

    fn observation(&self) -> Vec<f64> {
        self.universe()
            .rows(self.episode.window..self.episode.window + LOOKBACK)
            .to_vec()
    }

    /// Starts an episode over the stocks `columns` of the market.
    fn start_episode(&mut self, columns: &[usize], random_start: bool) {
        self.universe =
            (columns.len() < self.market.n_stocks()).then(|| self.market.select(columns));
        // In the universe's order: `select` sorts the columns too.
        self.columns = columns.to_vec();
        self.columns.sort_unstable();
        let windows = self.windows();
        let length = self
            .settings
            .max_episode_steps
            .unwrap_or(windows)
            .min(windows);
        let start = if random_start {
            self.rng.random_range(0..=windows - length)
        } else {
            0
        };
        self.episode = Episode::new(start, start + length, columns.len(), self.settings.reward);
    }
}

impl Env for Portfolio {
    fn id(&self) -> &str {
        "Portfolio-v0"
    }

    /// Returns are at least -1 and have no upper bound.
    fn observation_space(&self) -> BoxSpace {
        let dim = LOOKBACK * self.universe_size;
        BoxSpace {
            low: vec![-1.0; dim],
            high: vec![f64::INFINITY; dim],
        }
    }

    /// One coordinate per stock, and one more for the exposure where the settings ask for it.
    fn action_space(&self) -> BoxSpace {
        let exposure = usize::from(self.settings.exposure_action);
        BoxSpace::symmetric(self.universe_size + exposure, 1.0)
    }

    /// Draws the universe (all stocks, in alphabetical order, when `N` is all of them;
    /// otherwise `N` distinct stocks, also kept in alphabetical order), then the start window
    /// if starts are random.
    fn reset(&mut self, seed: Option<u64>) -> Vec<f64> {
        if let Some(seed) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(seed);
        }
        let stocks = self.market.n_stocks();
        let columns: Vec<usize> = if self.universe_size == stocks {
            (0..stocks).collect()
        } else {
            rand::seq::index::sample(&mut self.rng, stocks, self.universe_size).into_vec()
        };
        self.start_episode(&columns, self.settings.random_start);
        self.observation()
    }

    /// Scores `action` on the next day's returns.
    ///
    /// # Panics
    /// If the episode is over (call [`reset`](Env::reset)), or `action` does not have one
    /// entry per stock of the universe (and one for the exposure, if the settings ask for it).
    fn step(&mut self, action: &[f64]) -> Step {
        assert!(
            !self.episode.done,
            "Portfolio::step called after the episode ended; call reset first"
        );
        // Borrow the fields one by one, so that the account can change while the row is read.
        let universe = self.universe.as_ref().unwrap_or(&self.market);
        let day = self.episode.window + LOOKBACK;
        // Which stocks have had a price by the close at which the agent decides.
        let available: Vec<bool> = (0..self.universe_size)
            .map(|col| universe.has_price(day - 1, col))
            .collect();
        let rules = &self.settings.trading;
        let target = action_target(
            rules,
            self.settings.allocation,
            self.settings.exposure_action,
            action,
            &available,
            universe.rows(self.episode.window..day),
        );
        let scored = universe.row(day);
        let trade = self.episode.account.trade(&target, scored, rules);
        let benchmark = match &mut self.episode.benchmark {
            Some(b) => b.trade(&available, scored, rules),
            None => 0.0,
        };
        let reward = self.episode.tracker.push(trade.net_return, benchmark);
        self.episode.status.push(trade.net_return);
        self.episode.last_trade = Some(trade);
        self.episode.window += 1;
        let terminated = self.episode.window == self.windows();
        let truncated = !terminated && self.episode.window == self.episode.end;
        self.episode.done = terminated || truncated;
        Step {
            observation: self.observation(),
            reward,
            terminated,
            truncated,
        }
    }

    /// The portfolio's 20-day Sharpe ratio of net daily returns and its value this episode.
    fn status(&self) -> Option<String> {
        Some(self.episode.status.describe())
    }

    /// The game in play, with its generator, universe, window, holdings and reward state
    /// (see `portfolio/saved.rs`).
    fn snapshot(&self) -> Option<serde_json::Value> {
        Some(self.saved_state())
    }

    fn restore(&mut self, snapshot: &serde_json::Value) -> std::result::Result<(), String> {
        self.restore_state(snapshot)
    }

    /// The window's first day, and the universe's stocks unless it is the whole market.
    fn observation_key(&self) -> Option<serde_json::Value> {
        Some(self.current_key())
    }

    fn observations_from_keys(
        &self,
        keys: &[serde_json::Value],
    ) -> std::result::Result<Vec<Vec<f64>>, String> {
        self.decode_keys(keys)
    }

    fn metrics(&self) -> Vec<(&'static str, f64)> {
        let mut metrics = vec![("portfolio/value", self.episode.status.value)];
        if self.episode.status.days >= SHARPE_WINDOW {
            metrics.push(("portfolio/sharpe_20d", self.episode.status.last_sharpe));
        }
        metrics
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use chrono::NaiveDate;

    /// A market of `stocks` stocks over `days` days; stock `s` returns `0.001 * (s + 1)` on
    /// even days and `-0.0005 * (s + 1)` on odd ones, and day `d` of stock 0 adds `d * 1e-6`
    /// so that windows can be told apart.
    pub(super) fn market(days: usize, stocks: usize) -> Market {
        let start = NaiveDate::from_ymd_opt(2000, 1, 1).unwrap();
        let dates = (0..days)
            .map(|d| start + chrono::Days::new(d as u64))
            .collect();
        let returns = (0..days)
            .flat_map(|d| {
                (0..stocks).map(move |s| {
                    let base = if d % 2 == 0 { 0.001 } else { -0.0005 };
                    base * (s + 1) as f64 + if s == 0 { d as f64 * 1e-6 } else { 0.0 }
                })
            })
            .collect();
        let tickers = (0..stocks).map(|s| format!("S{s:02}")).collect();
        Market::from_returns(tickers, dates, returns).unwrap()
    }

    #[test]
    fn an_episode_walks_every_window_but_the_last() {
        let m = market(130, 3);
        let mut env = Portfolio::new(m.clone(), PortfolioSettings::default()).unwrap();
        let obs = env.reset(Some(1));
        assert_eq!(obs.len(), LOOKBACK * 3);
        assert_eq!(obs, m.rows(0..100));
        assert_eq!(env.windows(), 130 - 101);
        let action = [0.2, -0.3, 0.5];
        let mut steps = 0;
        loop {
            let step = env.step(&action);
            // Window `steps` is scored on row steps + 100.
            let r = m.row(steps + 100);
            let ret = 0.2 * r[0] - 0.3 * r[1] + 0.5 * r[2];
            assert_abs_diff_eq!(env.last_trade().unwrap().net_return, ret, epsilon = 1e-15);
            steps += 1;
            assert_eq!(step.observation, m.rows(steps..steps + 100));
            assert!(!step.truncated);
            if step.terminated {
                break;
            }
        }
        assert_eq!(steps, 29);
        // The scored rows were 100..=128: the last row (129) is never scored.
    }

    #[test]
    fn actions_are_clipped_and_the_exposure_limited() {
        let m = market(110, 2);
        let settings = PortfolioSettings {
            trading: TradingRules {
                max_gross_exposure: Some(1.0),
                cost_bps: 10.0,
                ..TradingRules::default()
            },
            ..PortfolioSettings::default()
        };
        let mut env = Portfolio::new(m.clone(), settings).unwrap();
        env.reset(None);
        env.step(&[3.0, -1.0]);
        // Clipped to [1, -1], scaled to [0.5, -0.5]; from cash the turnover is 1, cost 0.001.
        let r = m.row(100);
        let trade = env.last_trade().unwrap();
        assert_abs_diff_eq!(trade.gross_return, 0.5 * r[0] - 0.5 * r[1], epsilon = 1e-15);
        assert_abs_diff_eq!(trade.turnover, 1.0, epsilon = 1e-15);
        assert_abs_diff_eq!(
            trade.net_return,
            trade.gross_return - 0.001,
            epsilon = 1e-15
        );
    }

    #[test]
    fn an_exposure_action_is_one_coordinate_more_and_can_hold_cash() {
        let m = market(110, 2);
        let settings = PortfolioSettings {
            exposure_action: true,
            ..PortfolioSettings::default()
        };
        let mut env = Portfolio::new(m.clone(), settings).unwrap();
        assert_eq!(env.action_space().dim(), 3);
        assert_eq!(env.observation_space().dim(), LOOKBACK * 2);
        env.reset(None);
        // Half of [0.4, 0.2] invested, the rest in cash.
        env.step(&[0.4, 0.2, 0.0]);
        let r = m.row(100);
        let trade = env.last_trade().unwrap();
        assert_abs_diff_eq!(trade.gross_return, 0.2 * r[0] + 0.1 * r[1], epsilon = 1e-15);
        // All in cash: nothing earned, whatever the stocks do.
        env.step(&[1.0, 1.0, -1.0]);
        assert_eq!(env.last_trade().unwrap().gross_return, 0.0);
    }

    #[test]
    fn a_managed_residual_manages_the_exposure_on_the_window_the_agent_sees() {
        // Returns whose size grows with the day: every window's last month is more volatile
        // than the window as a whole, by a little less each day.
        let days = 130;
        let start = NaiveDate::from_ymd_opt(2000, 1, 1).unwrap();
        let dates = (0..days).map(|d| start + chrono::Days::new(d)).collect();
        let returns = (0..days)
            .flat_map(|d| {
                let size = 0.001 * (1.0 + d as f64 / 10.0);
                let sign = if d % 2 == 0 { 1.0 } else { -1.0 };
                [sign * size, sign * size * 0.5]
            })
            .collect();
        let tickers = vec!["A".to_string(), "B".to_string()];
        let m = Market::from_returns(tickers, dates, returns).unwrap();
        let settings = PortfolioSettings {
            allocation: Allocation::ManagedResidual { max_tilt: 1.0 },
            ..PortfolioSettings::default()
        };
        let mut env = Portfolio::new(m.clone(), settings).unwrap();
        let mut observation = env.reset(None);
        for day in 100..110 {
            let managed =
                crate::market::trading::volatility_managed_exposure(&observation, &[true, true]);
            assert!(managed < 1.0, "{managed}");
            observation = env.step(&[0.0, 1.0]).observation;
            // Shares m/2 and, tilted by +1, 2m/2 on the day after the window.
            let r = m.row(day);
            let expected = managed * (0.5 * r[0] + r[1]);
            let trade = env.last_trade().unwrap();
            assert_abs_diff_eq!(trade.gross_return, expected, epsilon = 1e-15);
        }
    }

    #[test]
    fn the_status_reports_the_portfolio_sharpe_and_value_whatever_the_reward() {
        let m = market(140, 1);
        let settings = PortfolioSettings {
            reward: Reward::LogReturn,
            ..PortfolioSettings::default()
        };
        let mut env = Portfolio::new(m.clone(), settings).unwrap();
        env.reset(None);
        // All in the one stock from cash, no costs: each day earns that day's return.
        let returns: Vec<f64> = (0..25).map(|t| m.row(LOOKBACK + t)[0]).collect();
        for _ in 0..5 {
            env.step(&[1.0]);
        }
        let value: f64 = returns[..5].iter().map(|r| 1.0 + r).product();
        assert_eq!(
            env.status().unwrap(),
            format!("portfolio value {value:.3} (Sharpe from day 20)")
        );
        for _ in 5..25 {
            env.step(&[1.0]);
        }
        let value: f64 = returns.iter().map(|r| 1.0 + r).product();
        let last = &returns[5..];
        let mean = last.iter().sum::<f64>() / 20.0;
        let std = (last.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / 20.0).sqrt();
        let sharpe = mean / (std + 1e-4);
        assert_eq!(
            env.status().unwrap(),
            format!("portfolio 20-day Sharpe {sharpe:+.3}, value {value:.3}")
        );
        env.reset(None);
        assert_eq!(
            env.status().unwrap(),
            "portfolio value 1.000 (Sharpe from day 20)"
        );
    }

    #[test]
    fn universes_are_drawn_reproducibly_and_kept_sorted() {
        let m = market(120, 6);
        let settings = PortfolioSettings {
            universe_size: Some(3),
            ..PortfolioSettings::default()
        };
        let mut env = Portfolio::new(m.clone(), settings).unwrap();
        env.reset(Some(5));
        let first = env.tickers().to_vec();
        assert_eq!(first.len(), 3);
        assert!(first.windows(2).all(|w| w[0] < w[1]));
        let mut draws = std::collections::BTreeSet::new();
        for _ in 0..20 {
            env.reset(None);
            draws.insert(env.tickers().to_vec());
        }
        assert!(draws.len() > 1, "the universe changes between resets");
        env.reset(Some(5));
        assert_eq!(env.tickers(), first);
        // The observation holds the universe's columns.
        let cols = m.columns_of(&first).unwrap();
        let obs = env.reset(Some(5));
        assert_eq!(
            obs[..3],
            [m.row(0)[cols[0]], m.row(0)[cols[1]], m.row(0)[cols[2]]]
        );
        assert_eq!(env.action_space().dim(), 3);
        assert_eq!(env.observation_space().dim(), 300);
    }

    #[test]
    fn random_starts_and_episode_limits_truncate() {
        let m = market(200, 2);
        let settings = PortfolioSettings {
            random_start: true,
            max_episode_steps: Some(10),
            ..PortfolioSettings::default()
        };
        let mut env = Portfolio::new(m.clone(), settings).unwrap();
        let mut starts = std::collections::BTreeSet::new();
        for seed in 0..10 {
            let obs = env.reset(Some(seed));
            let start = (0..env.windows())
                .find(|i| m.rows(*i..*i + 100) == obs)
                .unwrap();
            starts.insert(start);
            for k in 1..=10 {
                let step = env.step(&[0.1, 0.1]);
                let at_data_end = start + k == env.windows();
                assert_eq!(step.terminated, at_data_end);
                assert_eq!(step.truncated, k == 10 && !at_data_end);
            }
            assert!(start + 10 <= env.windows());
        }
        assert!(starts.len() > 1);
    }

    #[test]
    #[should_panic(expected = "after the episode ended")]
    fn stepping_a_finished_episode_panics() {
        let settings = PortfolioSettings {
            max_episode_steps: Some(1),
            ..PortfolioSettings::default()
        };
        let mut env = Portfolio::new(market(110, 1), settings).unwrap();
        env.reset(None);
        assert!(env.step(&[0.0]).truncated);
        env.step(&[0.0]);
    }

    #[test]
    fn bad_settings_are_refused() {
        let bad = |settings: PortfolioSettings, days: usize| {
            Portfolio::new(market(days, 2), settings)
                .unwrap_err()
                .to_string()
        };
        let base = PortfolioSettings::default();
        let size = |n| PortfolioSettings {
            universe_size: Some(n),
            ..base
        };
        assert!(bad(size(0), 120).contains("universe of 0 stocks"));
        assert!(bad(size(3), 120).contains("expected 1 to 2"));
        assert!(bad(base, 101).contains("needs at least 102"));
        let eta = PortfolioSettings {
            reward: Reward::DifferentialSharpe { eta: 0.0 },
            ..base
        };
        assert!(bad(eta, 120).contains("`reward.differential_sharpe.eta` = 0: expected"));
        let averse = PortfolioSettings {
            reward: Reward::MeanVariance {
                risk_aversion: -1.0,
            },
            ..base
        };
        assert!(bad(averse, 120).contains("risk_aversion` = -1: expected a number in [0, 1000]"));
        let zero = PortfolioSettings {
            max_episode_steps: Some(0),
            ..base
        };
        assert!(bad(zero, 120).contains("maximum episode length 0"));
    }
}
