//! The rewards of the portfolio game: how a day's net portfolio return becomes the agent's
//! reward (docs/reference.md section 3), and the state each reward keeps within an episode.

use crate::error::OutOfRange;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Days in the rolling Sharpe ratio of the book reward.
pub const SHARPE_WINDOW: usize = 20;
/// Added to the standard deviation of the rolling Sharpe ratio.
pub const SHARPE_EPSILON: f64 = 1e-4;
/// The default adaptation rate of the differential Sharpe ratio: a memory of about 100 days.
pub const DEFAULT_DSR_ETA: f64 = 0.01;
/// The smallest `1 + return` whose logarithm the log-return reward takes, so that a loss of
/// everything gives `ln(1e-8) = -18.4` rather than minus infinity.
pub const LOG_RETURN_FLOOR: f64 = 1e-8;

/// How a step's portfolio return (net of costs) becomes a reward.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reward {
    /// The book's: the returns of the episode so far are kept; once there are at least
    /// [`SHARPE_WINDOW`], the reward is `mean / (std + 1e-4)` of the last 20 (population
    /// standard deviation), and 0 before.
    #[default]
    RollingSharpe,
    /// `ln(1 + return)`, the growth of the portfolio's log value (with `1 + return` floored at
    /// [`LOG_RETURN_FLOOR`]).
    LogReturn,
    /// `ln(1 + return) - ln(1 + benchmark)`: the day's log growth in excess of equal weight's
    /// ([`EqualWeightBenchmark`](crate::market::trading::EqualWeightBenchmark), rebalanced
    /// daily over the same stocks, net of the same costs), both floored as for `LogReturn`.
    /// Holding equal weight earns exactly 0 every day.
    ExcessLogReturn,
    /// The differential Sharpe ratio of Moody and Saffell ("Learning to trade via direct
    /// reinforcement", 2001): with exponential moving averages `A` of returns and `B` of
    /// squared returns, both starting at 0 and updated as `A += eta (R - A)` and
    /// `B += eta (R^2 - B)`, the reward is
    /// `(B_prev dA - A_prev dB / 2) / (B_prev - A_prev^2)^(3/2)` with `dA = R - A_prev` and
    /// `dB = R^2 - B_prev`: the first-order effect of this return on an exponential moving
    /// Sharpe ratio. It is 0 while the moving variance `B_prev - A_prev^2` is not positive (the
    /// first step).
    DifferentialSharpe {
        /// The adaptation rate, in `(0, 1]`; [`DEFAULT_DSR_ETA`] is a good start.
        eta: f64,
    },
    /// A day's quadratic (mean-variance) utility of the return, `R - risk_aversion * R^2 / 2`:
    /// its expectation is `mean - risk_aversion * (variance + mean^2) / 2`, so that an agent
    /// holding the share `e` of a portfolio of daily mean `m` and variance `v` does best at
    /// `e = m / (risk_aversion * (v + m^2))`, an exposure that falls where the portfolio is
    /// expected to be volatile (the volatility-managed portfolio of Moreira and Muir, 2017,
    /// derived from a utility). `ln(1 + R)` is close to the case `risk_aversion = 1`.
    MeanVariance {
        /// The coefficient of relative risk aversion, `>= 0` (0: the day's return).
        risk_aversion: f64,
    },
}

/// The state a [`Reward`] needs within an episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RewardTracker {
    reward: Reward,
    recent: VecDeque<f64>,
    mean: f64,
    mean_square: f64,
}

impl Reward {
    /// Checks the reward's parameter against its range: `eta` in (0, 1], `risk_aversion` in
    /// [0, 1000].
    pub fn check(self) -> Result<(), OutOfRange> {
        match self {
            Reward::DifferentialSharpe { eta } if !(eta > 0.0 && eta <= 1.0) => Err(OutOfRange {
                key: "reward.differential_sharpe.eta",
                value: eta,
                expected: "a number in (0, 1]",
            }),
            Reward::MeanVariance { risk_aversion } if !(0.0..=1000.0).contains(&risk_aversion) => {
                Err(OutOfRange {
                    key: "reward.mean_variance.risk_aversion",
                    value: risk_aversion,
                    expected: "a number in [0, 1000]",
                })
            }
            _ => Ok(()),
        }
    }

    /// Whether the reward compares the portfolio with the equal-weight benchmark (whose
    /// return [`RewardTracker::push`] then needs).
    pub fn needs_benchmark(self) -> bool {
        self == Reward::ExcessLogReturn
    }
}

impl RewardTracker {
    /// A tracker at the start of an episode.
    pub fn new(reward: Reward) -> Self {
        Self {
            reward,
            recent: VecDeque::with_capacity(SHARPE_WINDOW),
            mean: 0.0,
            mean_square: 0.0,
        }
    }

    /// Records the step's portfolio return and returns its reward. `benchmark` is the
    /// equal-weight benchmark's return that day, which only [`Reward::ExcessLogReturn`] reads
    /// (see [`Reward::needs_benchmark`]).
    pub fn push(&mut self, ret: f64, benchmark: f64) -> f64 {
        match self.reward {
            Reward::RollingSharpe => {
                if self.recent.len() == SHARPE_WINDOW {
                    self.recent.pop_front();
                }
                self.recent.push_back(ret);
                if self.recent.len() < SHARPE_WINDOW {
                    return 0.0;
                }
                let n = SHARPE_WINDOW as f64;
                let mean = self.recent.iter().sum::<f64>() / n;
                let variance = self.recent.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
                mean / (variance.sqrt() + SHARPE_EPSILON)
            }
            Reward::LogReturn => log_growth(ret),
            Reward::ExcessLogReturn => log_growth(ret) - log_growth(benchmark),
            Reward::DifferentialSharpe { eta } => {
                let (a, b) = (self.mean, self.mean_square);
                let (delta_a, delta_b) = (ret - a, ret * ret - b);
                self.mean = a + eta * delta_a;
                self.mean_square = b + eta * delta_b;
                let variance = b - a * a;
                if variance > 0.0 {
                    (b * delta_a - 0.5 * a * delta_b) / variance.powf(1.5)
                } else {
                    0.0
                }
            }
            Reward::MeanVariance { risk_aversion } => ret - 0.5 * risk_aversion * ret * ret,
        }
    }
}

/// `ln(1 + ret)`, with `1 + ret` floored at [`LOG_RETURN_FLOOR`].
fn log_growth(ret: f64) -> f64 {
    (1.0 + ret).max(LOG_RETURN_FLOOR).ln()
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn rolling_sharpe_is_zero_until_twenty_returns_then_mean_over_std() {
        let mut tracker = RewardTracker::new(Reward::RollingSharpe);
        // Returns 1..=19 (times 0.01) give 0; the 20th gives the Sharpe ratio of 1..=20.
        for k in 1..20 {
            assert_eq!(tracker.push(0.01 * k as f64, 0.0), 0.0);
        }
        // mean = 0.105; population variance of 0.01*(1..=20) = 1e-4 * (20^2 - 1)/12 = 0.003325.
        let expected = 0.105 / (0.003325f64.sqrt() + 1e-4);
        assert_abs_diff_eq!(tracker.push(0.2, 0.0), expected, epsilon = 1e-12);
        // The 21st return drops the first: window 0.02..=0.21, mean 0.115, same variance.
        let expected = 0.115 / (0.003325f64.sqrt() + 1e-4);
        assert_abs_diff_eq!(tracker.push(0.21, 0.0), expected, epsilon = 1e-12);
    }

    #[test]
    fn a_constant_return_has_a_sharpe_of_mean_over_epsilon() {
        let mut tracker = RewardTracker::new(Reward::RollingSharpe);
        let last = (0..20).map(|_| tracker.push(0.002, 0.0)).last().unwrap();
        assert_abs_diff_eq!(last, 0.002 / 1e-4, epsilon = 1e-9);
    }

    #[test]
    fn log_return_reward() {
        let mut tracker = RewardTracker::new(Reward::LogReturn);
        assert_abs_diff_eq!(tracker.push(0.1, 0.0), 1.1f64.ln(), epsilon = 1e-15);
        assert_abs_diff_eq!(tracker.push(-0.5, 0.0), 0.5f64.ln(), epsilon = 1e-15);
        assert_abs_diff_eq!(tracker.push(-3.0, 0.0), 1e-8f64.ln(), epsilon = 1e-12);
    }

    #[test]
    fn excess_log_return_is_zero_for_the_benchmark_and_floored() {
        let mut tracker = RewardTracker::new(Reward::ExcessLogReturn);
        assert_eq!(tracker.push(0.013, 0.013), 0.0);
        assert_abs_diff_eq!(
            tracker.push(0.02, -0.01),
            1.02f64.ln() - 0.99f64.ln(),
            epsilon = 1e-15
        );
        assert_abs_diff_eq!(tracker.push(-2.0, 0.0), 1e-8f64.ln(), epsilon = 1e-12);
        assert!(Reward::ExcessLogReturn.needs_benchmark());
        assert!(!Reward::LogReturn.needs_benchmark());
    }

    #[test]
    fn differential_sharpe_by_hand() {
        let mut tracker = RewardTracker::new(Reward::DifferentialSharpe { eta: 0.5 });
        // Step 1: A = B = 0, variance 0 -> reward 0; then A = 0.5*0.1 = 0.05, B = 0.5*0.01 = 0.005.
        assert_eq!(tracker.push(0.1, 0.0), 0.0);
        // Step 2, R = -0.1: dA = -0.15, dB = 0.01 - 0.005 = 0.005, variance 0.005 - 0.0025 =
        // 0.0025, reward = (0.005*(-0.15) - 0.5*0.05*0.005) / 0.0025^1.5
        //        = (-0.00075 - 0.000125) / 0.000125 = -7.
        assert_abs_diff_eq!(tracker.push(-0.1, 0.0), -7.0, epsilon = 1e-12);
        // Then A = 0.05 - 0.075 = -0.025, B = 0.005 + 0.0025 = 0.0075.
        // Step 3, R = 0: dA = 0.025, dB = -0.0075, variance 0.0075 - 0.000625 = 0.006875,
        // reward = (0.0075*0.025 - 0.5*(-0.025)*(-0.0075)) / 0.006875^1.5
        //        = (0.0001875 - 0.00009375) / 0.00057004... = 0.1644607...
        let expected = 0.00009375 / 0.006875f64.powf(1.5);
        assert_abs_diff_eq!(tracker.push(0.0, 0.0), expected, epsilon = 1e-12);
        assert_abs_diff_eq!(expected, 0.1644607, epsilon = 1e-7);
    }

    #[test]
    fn mean_variance_is_the_return_less_half_the_risk_aversion_times_its_square() {
        let mut tracker = RewardTracker::new(Reward::MeanVariance { risk_aversion: 4.0 });
        // 0.1 - 4 * 0.01 / 2 = 0.08; -0.1 - 0.02 = -0.12; the state carries nothing over.
        assert_abs_diff_eq!(tracker.push(0.1, 0.0), 0.08, epsilon = 1e-15);
        assert_abs_diff_eq!(tracker.push(-0.1, 0.5), -0.12, epsilon = 1e-15);
        assert_abs_diff_eq!(tracker.push(0.1, 0.0), 0.08, epsilon = 1e-15);
        let mut neutral = RewardTracker::new(Reward::MeanVariance { risk_aversion: 0.0 });
        assert_eq!(neutral.push(-0.03, 0.0), -0.03);
    }

    #[test]
    fn the_mean_variance_optimum_exposure_is_mean_over_risk_aversion_times_second_moment() {
        // Two equally likely days of a portfolio, +3% and -1% (mean 1%, second moment 5e-4):
        // the expected reward of exposure e is 0.01 e - 5 * 5e-4 e^2 / 2 at risk aversion 5,
        // largest at e = 0.01 / (5 * 5e-4) = 4; a grid of exposures finds the same.
        let reward = Reward::MeanVariance { risk_aversion: 5.0 };
        let expected = |e: f64| {
            let mut tracker = RewardTracker::new(reward);
            (tracker.push(0.03 * e, 0.0) + tracker.push(-0.01 * e, 0.0)) / 2.0
        };
        let best = (0..=800)
            .map(|k| k as f64 / 100.0)
            .max_by(|a, b| expected(*a).total_cmp(&expected(*b)))
            .unwrap();
        assert_abs_diff_eq!(best, 4.0, epsilon = 1e-12);
    }
}
