//! `a2c train trade`: the options only the trading game has, and the run of the LSTM
//! actor-critic on that game.

use super::outcome::{interrupted_is_an_error, print_outcome, print_written, resume_advice};
use super::progress::TrainingBar;
use crate::config::{Config, TradingSettings};
use crate::env::portfolio::LOOKBACK;
use crate::error::{Error, Result};
use crate::market::{DataSource, Market};
use crate::policy::ActorCritic;
use crate::run::pipeline::Game;
use crate::run::trading::TradingGame;
use crate::run::{folder, trading, RunFiles, ScoreScale};
use chrono::NaiveDate;
use std::path::{Path, PathBuf};

/// The options of `a2c train` that only the trading game has.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct TradeArgs {
    /// Trading only: the folder of daily price files, `*.csv` or `*.txt` with Date and Close
    /// columns (default: the bundled 20 S&P 500 stocks).
    #[arg(long, value_name = "DIR")]
    pub data: Option<PathBuf>,
    /// Trading only: stocks in the universe (same as `--set universe_size=N`; default: all,
    /// up to 100).
    #[arg(long, value_name = "N", value_parser = super::count)]
    pub universe: Option<usize>,
    /// Trading only: the first day of data (same as `--set data_from=D`).
    #[arg(long, value_name = "YYYY-MM-DD")]
    pub from: Option<String>,
    /// Trading only: the last day of data (same as `--set data_to=D`; default: the end).
    #[arg(long, value_name = "YYYY-MM-DD")]
    pub to: Option<String>,
    /// Trading only: costs in basis points of the value traded (same as `--set cost_bps=X`).
    #[arg(long, value_name = "BPS")]
    pub cost_bps: Option<f64>,
}

impl TradeArgs {
    /// The first trading option given, by its flag, if any.
    pub fn first_given(&self) -> Option<&'static str> {
        [
            (self.data.is_some(), "--data"),
            (self.universe.is_some(), "--universe"),
            (self.from.is_some(), "--from"),
            (self.to.is_some(), "--to"),
            (self.cost_bps.is_some(), "--cost-bps"),
        ]
        .into_iter()
        .find_map(|(given, flag)| given.then_some(flag))
    }

    /// `config` with the keys these options set.
    pub fn apply(&self, mut config: Config) -> Result<Config> {
        if let Some(n) = self.universe {
            config = config
                .changed_trading(&format!("--universe {n}"), |t| t.universe_size = Some(n))?;
        }
        if let Some(from) = &self.from {
            config = config
                .changed_trading(&format!("--from {from}"), |t| t.data_from = from.clone())?;
        }
        if let Some(to) = &self.to {
            config =
                config.changed_trading(&format!("--to {to}"), |t| t.data_to = Some(to.clone()))?;
        }
        if let Some(bps) = self.cost_bps {
            config = config.changed_trading(&format!("--cost-bps {bps}"), |t| t.cost_bps = bps)?;
        }
        Ok(config)
    }

    /// The data: `--data DIR`, else the bundled data set.
    pub fn data(&self) -> DataSource {
        DataSource::from_option(self.data.clone())
    }
}

/// Trains the trading agent with `config` on the prices in `data` and writes the run folder.
pub fn train(
    config: &Config,
    preset: &str,
    data: &DataSource,
    out: Option<&Path>,
    overwrite: bool,
) -> Result<()> {
    let loaded = trading::load_market(data, config)?;
    let market = &loaded.market;
    let days = market.n_days();
    if days < LOOKBACK + 2 {
        return Err(Error::Argument(format!(
            "{}: {days} trading days from {} to {}; the game needs at least {}",
            data,
            config.trading()?.data_from,
            config.trading()?.data_to.as_deref().unwrap_or("the end"),
            LOOKBACK + 2
        )));
    }
    crate::say!(
        "{} stocks of {}, {} to {} ({days} trading days, episodes of {} steps)",
        market.n_stocks(),
        data,
        market.dates()[0],
        market.dates()[days - 1],
        episode_steps(market, config),
    );
    let mut bar = trading_bar(market, config)?;
    let game = trading::prepare_game(config, loaded.market)?;
    let base = format!("trade-{preset}-seed{}", config.run.seed);
    let folder = folder::create_run_folder(out, &base, overwrite)?;
    let result = trading::train_trade(
        config,
        data,
        game,
        &folder.dir,
        |event| bar.show(event),
        |model| crate::say!("{}", model.summary()),
    );
    bar.finish();
    print_trading_run(&result?, data, config)
}

/// Steps of one episode of `config`'s game on `market`.
fn episode_steps(market: &Market, config: &Config) -> u64 {
    let windows = market.n_days().saturating_sub(LOOKBACK + 1);
    windows.min(config.run.max_episode_steps) as u64
}

/// The progress bar of a trading run of `config` on `market`: up to the step limit, or the
/// episode limit's steps.
pub fn trading_bar(market: &Market, config: &Config) -> Result<TrainingBar> {
    let total = match config.run.max_steps {
        0 => (config.run.max_episodes as u64).saturating_mul(episode_steps(market, config)),
        limit => limit,
    };
    Ok(TrainingBar::trading(total, config.trading()?.reward))
}

/// Prints how a trading run ended, where it wrote, and how to resume and backtest it (it
/// trained with `config` on `data`); an interrupted run is
/// [`Error::Interrupted`](crate::error::Error::Interrupted).
pub fn print_trading_run(result: &RunFiles, data: &DataSource, config: &Config) -> Result<()> {
    let outcome = &result.outcome;
    let resume = resume_advice(result);
    let scale = ScoreScale::new(config.learner.reward_scale, TradingGame::SCORE_UNITS);
    print_outcome(outcome, &resume, &scale);
    print_written(result);
    match OutOfSample::of(data, config.trading()?) {
        OutOfSample::From(day) => crate::say!(
            "backtest it out of sample, on the dates after training: `a2c backtest {} --from {day} --cost-bps 10`",
            result.dir.display()
        ),
        none => crate::say!("{none}"),
    }
    interrupted_is_an_error(outcome)
}

/// Where a trading run's out-of-sample backtest can start: the day after its training dates,
/// if the data goes on after them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum OutOfSample {
    /// The first day after the training dates, before the data ends.
    From(NaiveDate),
    /// The run trained up to the end of the data (its last day, where known; the data, as
    /// it is named).
    None(Option<NaiveDate>, String),
}

impl OutOfSample {
    /// Where the out-of-sample backtest of a run trained with `trading` on `data` can start.
    pub fn of(data: &DataSource, trading: &TradingSettings) -> OutOfSample {
        let last = data.span(None).ok().flatten().map(|(_, last)| last);
        let after = trading.date_range().to.and_then(|to| to.succ_opt());
        match (after, last) {
            (Some(day), Some(last)) if day <= last => OutOfSample::From(day),
            _ => OutOfSample::None(last, data.to_string()),
        }
    }
}

impl std::fmt::Display for OutOfSample {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            OutOfSample::From(day) => write!(f, "out of sample from {day}"),
            OutOfSample::None(last, data) => {
                let end = last.map_or(String::new(), |d| format!(", {d}"));
                write!(
                    f,
                    "training reached the end of {data}{end}, so no later data is left for an out-of-sample backtest; train with --to YYYY-MM-DD to keep later years out"
                )
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_out_of_sample_backtest_starts_after_training_while_the_data_goes_on() {
        let config = |to: &str| {
            Config::load_trade(Some("a2c"), None)
                .unwrap()
                .1
                .changed_trading("a test", |t| t.data_to = Some(to.into()))
                .unwrap()
        };
        let data = DataSource::Bundled;
        let day = |s: &str| NaiveDate::parse_from_str(s, "%Y-%m-%d").unwrap();
        assert_eq!(
            OutOfSample::of(&data, config("2016-12-31").trading().unwrap()),
            OutOfSample::From(day("2017-01-01"))
        );
        let last = OutOfSample::of(&data, config("2022-12-28").trading().unwrap());
        assert_eq!(
            last.to_string(),
            "training reached the end of the bundled data (bundled:sp500), 2022-12-28, so no later data is left for an out-of-sample backtest; train with --to YYYY-MM-DD to keep later years out"
        );
        assert_eq!(
            OutOfSample::of(&data, config("2030-01-01").trading().unwrap()),
            last
        );
        let whole = Config::load_trade(Some("a2c"), None).unwrap().1;
        assert_eq!(OutOfSample::of(&data, whole.trading().unwrap()), last);
    }
}
