//! `a2c train trade`: the options only the trading game has, and the run of the LSTM
//! actor-critic on that game.

use super::outcome::{interrupted_is_an_error, print_outcome, print_written};
use super::progress::TrainingBar;
use crate::config::Config;
use crate::env::portfolio::LOOKBACK;
use crate::error::{Error, Result};
use crate::market::DataSource;
use crate::policy::ActorCritic;
use crate::run::{folder, trading};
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
            config = config.apply_override(&format!("universe_size={n}"))?;
        }
        if let Some(from) = &self.from {
            config = config.apply_override(&format!("data_from={from:?}"))?;
        }
        if let Some(to) = &self.to {
            config = config.apply_override(&format!("data_to={to:?}"))?;
        }
        if let Some(bps) = self.cost_bps {
            config = config.apply_override(&format!("cost_bps={bps:?}"))?;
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
            config.data_from,
            config.data_to.as_deref().unwrap_or("the end"),
            LOOKBACK + 2
        )));
    }
    let episode_steps = (days - LOOKBACK - 1).min(config.max_episode_steps) as u64;
    println!(
        "{} stocks of {}, {} to {} ({days} trading days, episodes of {episode_steps} steps)",
        market.n_stocks(),
        data,
        market.dates()[0],
        market.dates()[days - 1],
    );
    let game = trading::prepare_game(config, loaded.market)?;
    let base = format!("trade-{preset}-seed{}", config.seed);
    let folder = folder::create_run_folder(out, &base, overwrite)?;
    let dir = &folder.dir;
    let total = if config.max_steps > 0 {
        config.max_steps
    } else {
        (config.max_episodes as u64).saturating_mul(episode_steps)
    };
    let mut bar = TrainingBar::trading(total, config.reward);
    let result = trading::train_trade(
        config,
        data,
        game,
        dir,
        |event| bar.show(event),
        |model| println!("{}", model.summary()),
    );
    bar.finish();
    let result = result?;
    let outcome = &result.outcome;
    print_outcome(
        outcome,
        "trading runs cannot be resumed yet; its weights are in checkpoint.safetensors",
    );
    print_written(&result);
    println!(
        "backtest it: a2c backtest {} --from 2017-01-01 --cost-bps 10",
        result.dir.display()
    );
    interrupted_is_an_error(outcome)
}
