//! The trading game's section of a config: the data, the rules of trading, the reward, how an
//! action becomes an allocation, and the LSTM actor-critic.

use crate::env::portfolio::Reward;
use crate::market::features::Feature;
use crate::market::trading::Allocation;
use serde::{Deserialize, Serialize};

/// The keys of the trading game (`game = "trading"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TradingSettings {
    /// Trading game: stocks drawn at each reset, 1 to 10000 (at most the stocks of the data;
    /// `--universe` sets it). Default: none, all stocks of the data up to 100 (the book).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub universe_size: Option<usize>,
    /// Trading game: the first day of data, `"YYYY-MM-DD"` (`--from` sets it).
    /// Default: `"2005-01-01"`.
    #[serde(default = "super::defaults::data_from")]
    pub data_from: String,
    /// Trading game: the last day of data, `"YYYY-MM-DD"`, not before `data_from` (`--to` sets
    /// it). Default: none, the end of the data.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub data_to: Option<String>,
    /// Trading game: costs in basis points of the value traded (the turnover), 0 to 10000
    /// (`--cost-bps` sets it). Default: 0, the book's.
    #[serde(default)]
    pub cost_bps: f64,
    /// Trading game: the largest gross exposure `sum |w|`, in (0, 10000]; larger allocations
    /// are scaled down to it. Default: none, no limit (the book).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_gross_exposure: Option<f64>,
    /// Trading game: the annual rate cash earns, a fraction from 0 to 1 (0.02 is 2%, accrued
    /// over 252 days a year): each day the uninvested part `max(0, 1 - sum |w|)` earns
    /// `risk_free_rate / 252`, and Sharpe and Sortino ratios are computed on the returns in
    /// excess of it. Default: 0, the book's.
    #[serde(default)]
    pub risk_free_rate: f64,
    /// Trading game: the annual rate paid on the gross exposure above 1 (money borrowed to
    /// hold it), a fraction from 0 to 1: each day `max(0, sum |w| - 1)` pays
    /// `financing_rate / 252`. Default: 0, the book's.
    #[serde(default)]
    pub financing_rate: f64,
    /// Trading game: how a day's portfolio return (net of costs) becomes a reward:
    /// `"rolling_sharpe"` (the book's mean / (std + 1e-4) of the last 20 daily returns),
    /// `"log_return"` (`ln(1 + return)`), `"excess_log_return"` (`ln(1 + return)` minus the
    /// same for equal weight rebalanced daily over the same stocks, net of the same costs) or
    /// `{ differential_sharpe = { eta = 0.01 } }` (Moody and Saffell's, `eta` in (0, 1]) or
    /// `{ mean_variance = { risk_aversion = 5.0 } }` (`R - risk_aversion * R^2 / 2`, a
    /// risk-averse investor's daily utility, `risk_aversion` in [0, 1000]).
    /// Default: `"rolling_sharpe"`.
    #[serde(default)]
    pub reward: Reward,
    /// Trading game: how the agent's action becomes an allocation: `"direct"` (the action is
    /// the weights, the book's) or `{ residual = { max_tilt = 1.0 } }` (a tilt away from equal
    /// weight, `w_i = (1 + max_tilt * a_i) / N` over the N stocks, `max_tilt` in (0, 100]: an
    /// action of zero is equal weight) or `{ managed_residual = { max_tilt = 1.0 } }` (the same
    /// tilt away from the volatility-managed equal weight, `w_i = m (1 + max_tilt * a_i) / N`,
    /// where `m = min(2, var_100 / var_21)` is the ratio of equal weight's variance over the
    /// window's 100 days to that over its last 21, as the `volatility-managed` baseline
    /// invests: an action of zero is that baseline). Default: `"direct"`.
    #[serde(default)]
    pub allocation: Allocation,
    /// Trading game: start each episode at a random window (such that a full
    /// `max_episode_steps` episode fits); false: at the first window, as the book does.
    /// Default: false.
    #[serde(default)]
    pub random_start: bool,
    /// Trading game: the action has one coordinate more than the stocks, `e` in `[-1, 1]`,
    /// and the portfolio invests the share `(1 + e) / 2` of the allocation the other
    /// coordinates ask for, holding the rest in cash (an exposure overlay: the agent can lower
    /// its exposure, not only tilt between stocks). Default: false, the book's.
    #[serde(default)]
    pub exposure_action: bool,
    /// The LSTM actor-critic.
    #[serde(flatten)]
    pub network: LstmNetwork,
}

/// The LSTM trading agent: its trunk, heads, initial spread and inputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LstmNetwork {
    /// Trading agent: units of the LSTM layers of the shared trunk, 1 to 4 layers of 1 to 1024
    /// (each but the last outputs every day, the last only the last day). Default: the book's
    /// `[120, 100]`.
    #[serde(default = "super::defaults::lstm_units")]
    pub lstm_units: Vec<usize>,
    /// Trading agent: units of the actor's relu layer, before the tanh mean and softplus
    /// variance heads, 1 to 4096. Default: the book's 100.
    #[serde(default = "super::defaults::actor_hidden_units")]
    pub actor_hidden_units: usize,
    /// Trading agent: units of the critic's relu layer, before the linear value, 1 to 4096.
    /// Default: the book's 30.
    #[serde(default = "super::defaults::critic_hidden_units")]
    pub critic_hidden_units: usize,
    /// Trading agent: the policy's initial variance per weight, in (0.0002, 100] (set through
    /// the variance head's bias). Default: none, the book's zero-bias head (a standard
    /// deviation near 0.83).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_variance: Option<f64>,
    /// Trading agent: factor (> 0) on the daily returns before the LSTM sees them (and on
    /// the `features`). Default: 1, the book's (none).
    #[serde(default = "super::defaults::one_f64")]
    pub input_scale: f64,
    /// Trading agent: features of each day the agent computes from its window of returns and
    /// reads beside them, a list of distinct names: `"volatility"` (each stock's trailing
    /// 20-day volatility), `"market"` (the market's trailing 20-day volatility and its
    /// drawdown within the window), `"momentum"` (each stock's mean daily return over the
    /// window but its last 21 days) and `"momentum_rank"` (each stock's rank of that
    /// momentum among the stocks, in `[-1, 1]` times 0.01); see `src/market/features.rs`.
    /// Default: `[]`, the returns alone (the book).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub features: Vec<Feature>,
    /// Factor (> 0) on the initial weights of the trading actor's mean head; a small one
    /// starts near a zero mean (an action near zero). Default: 1, the book's initialisation.
    #[serde(default = "super::defaults::one_f64")]
    pub mean_init_scale: f64,
}
