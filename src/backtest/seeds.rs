//! The trading agent's seeds (`a2c train trade --seeds A-B`), scored by a backtest: each seed
//! trained as `a2c train trade` trains it (by [`crate::run::seeds`]'s runner, which serves
//! both games), then its mean action played over its own training dates with its own costs
//! and exposure limit: an *in-sample* backtest, which says how well each seed fitted the years
//! it saw and ranks the seeds, but says nothing of later years (that is `a2c backtest RUN
//! --from ...` on dates after training).

use super::{backtest, AgentPolicy, BacktestSettings, Metrics};
use crate::config::Config;
use crate::error::Result;
use crate::market::{DataSource, Market};
use crate::records::{csv_text, Plain, Seconds};
use crate::run::drive::TrainingOutcome;
use crate::run::pipeline::RunFiles;
use crate::run::seeds::{summary_line, HasDir, SeedGame};
use crate::run::{checkpoint, trading};
use chrono::NaiveDate;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Points of each seed's learning curve in `seeds.png` (the rolling training score sampled
/// at the same steps for every seed, so their mean and band can be drawn).
const CURVE_POINTS: u64 = 40;

/// One trading seed's run and its in-sample backtest.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct TradeSeedResult {
    /// The seed.
    pub seed: u64,
    /// Its run folder.
    pub dir: PathBuf,
    /// Environment steps it trained.
    pub steps: u64,
    /// Episodes it finished.
    pub episodes: usize,
    /// Seconds it trained (its backtest excluded).
    pub wall_seconds: f64,
    /// The rolling mean of its last training scores (`solve_window` episodes), if any ended.
    pub final_score: Option<f64>,
    /// Its mean action backtested over its training dates, with its costs and exposure limit.
    pub in_sample: Metrics,
    /// The day that backtest lost everything, if it did (then it has no ratios).
    pub ruined_on: Option<NaiveDate>,
    /// The rolling training score at [`CURVE_POINTS`] evenly spaced steps of the run.
    pub curve: Vec<(u64, f64)>,
}

/// The trading game as a [`SeedGame`]: each seed trained on `market` (the prices of `data`
/// over the config's dates), then its mean action backtested over those dates.
#[derive(Debug, Clone, Copy)]
pub struct TradingSeeds<'a> {
    /// The data source, as the seeds' checkpoints name it.
    pub data: &'a DataSource,
    /// The prices of the config's dates.
    pub market: &'a Market,
}

impl SeedGame for TradingSeeds<'_> {
    type Result = TradeSeedResult;
    const NAME: &'static str = "Trading";

    fn train(&self, config: &Config, dir: &Path) -> Result<TrainingOutcome> {
        let game = trading::prepare_game(config, self.market.clone())?;
        let run = trading::train_trade(config, self.data, game, dir, |_| {}, |_| {})?;
        Ok(run.outcome)
    }

    fn resume(&self, dir: &Path, edit: impl FnOnce(Config) -> Result<Config>) -> Result<RunFiles> {
        trading::resume_trade(dir, edit, |_, _| {}, |_| {})
    }

    fn score(
        &self,
        config: &Config,
        seed: u64,
        dir: &Path,
        outcome: &TrainingOutcome,
        wall_seconds: f64,
    ) -> Result<TradeSeedResult> {
        let agent = trading::load(&dir.join(checkpoint::METADATA_FILE))?;
        let mut policy = AgentPolicy::new(agent, &format!("seed {seed}"));
        let settings = BacktestSettings {
            trading: config.trading()?.trading_rules(),
            reward: config.trading()?.reward,
            ..BacktestSettings::default()
        };
        let backtested = backtest(self.market, &mut policy, &settings, |_, _| {})?;
        let episodes = &outcome.scoreboard.records;
        let result = TradeSeedResult {
            seed,
            dir: dir.to_path_buf(),
            steps: outcome.steps,
            episodes: episodes.len(),
            wall_seconds,
            final_score: episodes.last().map(|e| e.rolling_mean),
            in_sample: backtested.metrics,
            ruined_on: backtested.ruined_on,
            curve: sampled_curve(
                &episodes
                    .iter()
                    .map(|e| (e.steps, e.rolling_mean))
                    .collect::<Vec<_>>(),
                outcome.steps,
            ),
        };
        Ok(result)
    }

    fn progress_message(result: &TradeSeedResult) -> String {
        let sharpe = result
            .in_sample
            .sharpe
            .map_or("n/a".into(), |s| format!("{s:.3}"));
        format!("seed {}: in-sample Sharpe {sharpe}", result.seed)
    }

    fn csv(results: &[TradeSeedResult]) -> String {
        csv_text(results.iter().map(|r| {
            let m = &r.in_sample;
            TradeSeedRow {
                seed: r.seed,
                steps: r.steps,
                episodes: r.episodes,
                wall_seconds: Seconds(r.wall_seconds),
                final_score: r.final_score.map(Plain),
                in_sample_days: m.days,
                in_sample_total_return: Plain(m.total_return),
                in_sample_sharpe: m.sharpe.map(Plain),
                in_sample_volatility: m.annualised_volatility.map(Plain),
                in_sample_max_drawdown: Plain(m.max_drawdown),
                in_sample_turnover: Plain(m.average_turnover),
                in_sample_ruined_on: r.ruined_on.map(|d| d.to_string()),
            }
        }))
    }

    fn markdown(results: &[TradeSeedResult], title: &str) -> String {
        let mut out = format!(
            "# {title}\n\nIn sample: each seed's mean action over its own training dates, with its costs and exposure limit.\n\n\
             | seed | steps | episodes | wall s | final training score | in-sample total return | Sharpe | volatility | max drawdown | daily turnover |\n\
             |---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"
        );
        let percent = |x: f64| format!("{:.2}%", 100.0 * x);
        for r in results {
            let m = &r.in_sample;
            out.push_str(&format!(
                "| {} | {} | {} | {:.1} | {} | {} | {} | {} | {} | {} |\n",
                r.seed,
                r.steps,
                r.episodes,
                r.wall_seconds,
                r.final_score.map_or("-".into(), |s| format!("{s:.2}")),
                percent(m.total_return),
                match (r.ruined_on, m.sharpe) {
                    (Some(day), _) => format!("ruined {day}"),
                    (None, Some(s)) => format!("{s:.3}"),
                    (None, None) => "n/a".into(),
                },
                m.annualised_volatility.map_or("n/a".into(), percent),
                percent(m.max_drawdown),
                percent(m.average_turnover),
            ));
        }
        out.push('\n');
        let sharpes: Vec<(u64, f64)> = results
            .iter()
            .filter_map(|r| r.in_sample.sharpe.map(|s| (r.seed, s)))
            .collect();
        out.push_str(&summary_line("in-sample Sharpe ratio", &sharpes, 3));
        let without: Vec<String> = results
            .iter()
            .filter(|r| r.in_sample.sharpe.is_none())
            .map(|r| match r.ruined_on {
                Some(day) => format!("seed {} (ruined {day})", r.seed),
                None => format!("seed {}", r.seed),
            })
            .collect();
        if !without.is_empty() {
            out.push_str(&format!(
                "without a Sharpe ratio, so not in that mean: {}\n",
                without.join(", ")
            ));
        }
        out
    }

    fn curve(result: &TradeSeedResult) -> &[(u64, f64)] {
        &result.curve
    }

    fn curve_axis(config: &Config) -> String {
        format!(
            "training score: mean of the last {} episodes",
            config.run.solve_window
        )
    }
}

impl HasDir for TradeSeedResult {
    fn set_dir(&mut self, dir: PathBuf) {
        self.dir = dir;
    }
}

/// The value of the step function `points` (the last point at or before each step) at
/// [`CURVE_POINTS`] evenly spaced steps up to `last_step`, from the first step at which it
/// has a value.
fn sampled_curve(points: &[(u64, f64)], last_step: u64) -> Vec<(u64, f64)> {
    (1..=CURVE_POINTS)
        .map(|k| last_step * k / CURVE_POINTS)
        .filter_map(|step| {
            let at = points.iter().take_while(|p| p.0 <= step).last()?;
            Some((step, at.1))
        })
        .collect()
}

/// One row of a trading run's `seeds.csv`.
#[derive(Serialize, Default)]
struct TradeSeedRow {
    seed: u64,
    steps: u64,
    episodes: usize,
    wall_seconds: Seconds,
    final_score: Option<Plain>,
    in_sample_days: usize,
    in_sample_total_return: Plain,
    in_sample_sharpe: Option<Plain>,
    in_sample_volatility: Option<Plain>,
    in_sample_max_drawdown: Plain,
    in_sample_turnover: Plain,
    in_sample_ruined_on: Option<String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_curve_holds_the_last_value_at_each_sampled_step() {
        let points = [(30, -1.0), (50, -0.5), (95, 0.25)];
        let curve = sampled_curve(&points, 100);
        // Steps 2, 5, 7, ..., 100 (100 k / 40); none before 30 has a value.
        assert_eq!(curve.len(), 29, "{curve:?}");
        assert_eq!(curve[0], (30, -1.0));
        assert_eq!(curve.iter().find(|p| p.0 == 50).unwrap().1, -0.5);
        assert_eq!(curve.iter().find(|p| p.0 == 90).unwrap().1, -0.5);
        assert_eq!(curve.last().unwrap(), &(100, 0.25));
    }
}
