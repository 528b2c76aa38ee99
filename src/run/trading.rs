//! Trading runs: the LSTM actor-critic of docs/reference.md section 3 on the portfolio game, trained by
//! the book learner or by A2C, as a [`Game`] of the run pipeline, and its checkpoints.
//!
//! The run folder holds what a Pendulum run's does (`config.toml`, `scores.csv`,
//! `checkpoint.json` and `checkpoint.safetensors`, `learning_curve.png`); the checkpoint's
//! game part names the data folder and the stocks in the order of the agent's actions, and
//! [`load`] rebuilds the network from it and the config. The game saves its state (see
//! `env/portfolio/saved.rs`), so a trading run keeps a resume file as a Pendulum run does, and
//! [`resume_trade`] continues it.

use super::checkpoint::{self, Checkpoint, GameDetails};
use super::drive::Event;
use super::pipeline::{self, Game, RunFiles};
use crate::cluster;
use crate::config::{Config, GameKind, TradingSettings};
use crate::env::portfolio::{Portfolio, LOOKBACK};
use crate::error::{Error, Result};
use crate::market::{DataSource, LoadOptions, Loaded, Market};
use crate::policy::LstmActorCritic;
use crate::rng::{run_rng, RngPurpose};
use candle_core::{DType, Device};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Loads the prices of `data` over the days `config` asks for.
pub fn load_market(data: &DataSource, config: &Config) -> Result<Loaded> {
    check_data(data)?;
    let options = LoadOptions {
        range: config.trading()?.date_range(),
        ..LoadOptions::default()
    };
    // Dates outside the data are named with the data's own first or last day.
    data.load(&options).map_err(|e| {
        let names = ("--from (data_from)", "--to (data_to)");
        let dates = data.check_dates(options.range, None, names);
        dates.err().unwrap_or(e)
    })
}

/// A freshly initialised trading agent for `stocks` stocks, its weights drawn from the run's
/// seed.
pub fn new_model(config: &Config, stocks: usize) -> Result<LstmActorCritic> {
    let mut rng = run_rng(config.run.seed, RngPurpose::Weights);
    Ok(LstmActorCritic::new(
        config.trading()?.lstm_shape(stocks, LOOKBACK),
        &mut rng,
        DType::F32,
        &Device::Cpu,
    )?)
}

/// The game of `config` on `market`, after refusing the settings a trading run cannot honour.
pub fn prepare_game(config: &Config, market: Market) -> Result<Portfolio> {
    check_config(config)?;
    let settings = config.trading()?;
    Portfolio::new(
        market,
        settings.portfolio_settings(config.run.max_episode_steps),
    )
}

/// Refuses a data folder whose path the checkpoint's metadata (JSON text) cannot record.
fn check_data(data: &DataSource) -> Result<()> {
    match data {
        DataSource::Folder(dir) if dir.to_str().is_none() => Err(Error::Argument(format!(
            "{}: the data folder's path is not UTF-8 text, which a checkpoint's metadata cannot \
             record; rename the folder or link to it from a UTF-8 path",
            dir.display()
        ))),
        _ => Ok(()),
    }
}

/// Refuses a config of another game: the trading agent's settings are the trading section's
/// (its spread is its variance head, its inputs scaled by `input_scale`).
fn check_config(config: &Config) -> Result<()> {
    config.trading().map(|_| ())
}

/// The portfolio game on the prices of a data folder, as a game of the run pipeline.
#[derive(Debug, Clone)]
pub struct TradingGame {
    game: Portfolio,
    data_dir: PathBuf,
}

impl Game for TradingGame {
    type Env = Portfolio;
    type Model = LstmActorCritic;
    type Details = TradingDetails;
    const COMMAND: &'static str = "trade";
    const TITLE: &'static str = "Trading game";
    const SCORE_UNITS: &'static str = "the reward's units";

    fn check(&self, config: &Config) -> Result<()> {
        check_config(config)
    }

    fn make_env(&self) -> Portfolio {
        self.game.clone()
    }

    fn new_model(&self, config: &Config) -> Result<LstmActorCritic> {
        new_model(config, self.game.universe_size())
    }

    fn details(&self) -> TradingDetails {
        let stocks = self.game.universe_size();
        TradingDetails {
            data_dir: self.data_dir.clone(),
            tickers: self.game.market().tickers()[..stocks].to_vec(),
            market_stocks: self.game.market().n_stocks(),
            lookback: LOOKBACK,
        }
    }

    fn goals(&self, _config: &Config) -> (Option<f64>, Option<f64>) {
        (None, None)
    }
}

/// Trains the trading agent on `game` (from [`prepare_game`], on the prices of `data_dir`)
/// and writes the run folder `dir` (see [`pipeline::train`]).
pub fn train_trade(
    config: &Config,
    data: &DataSource,
    game: Portfolio,
    dir: &Path,
    on_event: impl FnMut(Event<'_>),
    on_start: impl FnOnce(&LstmActorCritic),
) -> Result<RunFiles> {
    check_data(data)?;
    let game = TradingGame {
        game,
        data_dir: data.label(),
    };
    pipeline::train(&game, config, dir, on_event, on_start)
}

/// Continues the trading run in `dir` from its resume file (see [`pipeline::resume()`]), on
/// the prices its checkpoint names: the same data source and dates, which the game checks
/// against the prices the run played. `edit_config` may change the limits; `on_market` sees
/// the loaded prices before training continues.
pub fn resume_trade(
    dir: &Path,
    edit_config: impl FnOnce(Config) -> Result<Config>,
    on_market: impl FnOnce(&Market, &Config),
    on_event: impl FnMut(Event<'_>),
) -> Result<RunFiles> {
    // Rank 0 reads the folder; in a data-parallel run it tells the other ranks.
    let cluster = cluster::for_training();
    let mut label = match cluster.is_root() {
        true => load(dir)?
            .metadata
            .details
            .data_dir
            .to_string_lossy()
            .into_owned(),
        false => String::new(),
    }
    .into_bytes();
    cluster.broadcast(&mut label);
    let label = PathBuf::from(String::from_utf8_lossy(&label).into_owned());
    let data = DataSource::from_label(&label);
    let make_game = |config: &Config| -> Result<TradingGame> {
        let loaded = load_market(&data, config)?;
        on_market(&loaded.market, config);
        Ok(TradingGame {
            game: prepare_game(config, loaded.market)?,
            data_dir: data.label(),
        })
    };
    pipeline::resume(dir, edit_config, make_game, on_event)
}

/// The trading part of a checkpoint's metadata.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TradingDetails {
    /// The data folder the agent was trained on, as given, or `bundled:sp500` for the data
    /// compiled into the program.
    pub data_dir: PathBuf,
    /// The stocks of the agent's universe, in the order of its actions (when the config
    /// draws fewer than all stocks, the first `universe_size` of the data, alphabetically).
    pub tickers: Vec<String>,
    /// The number of stocks of the data the universes were drawn from.
    pub market_stocks: usize,
    /// Days in one observation.
    pub lookback: usize,
}

impl GameDetails for TradingDetails {
    type Model = LstmActorCritic;
    const FORMAT: &'static str = checkpoint::TRADING_FORMAT;
    const GAME: GameKind = GameKind::Trading;

    fn check(&self, _config: &Config) -> std::result::Result<(), String> {
        if self.lookback != LOOKBACK {
            return Err(format!(
                "lookback {} days: this build's game observes {LOOKBACK}",
                self.lookback
            ));
        }
        if self.tickers.is_empty() {
            return Err("field `tickers` is empty".into());
        }
        Ok(())
    }

    fn empty_model(&self, config: &Config) -> Result<LstmActorCritic> {
        new_model(config, self.tickers.len())
    }
}

/// A loaded trading checkpoint.
pub type TradingCheckpoint = Checkpoint<TradingDetails>;

impl TradingCheckpoint {
    /// The trading settings the agent was trained with.
    pub fn trading(&self) -> &TradingSettings {
        self.metadata
            .config
            .trading()
            .expect("checkpoint::load refuses a trading checkpoint of another game's config")
    }
}

/// Whether `path` (a run folder, or its `checkpoint.json` or `checkpoint.safetensors`)
/// holds a trading checkpoint's metadata.
pub fn is_trading_checkpoint(path: &Path) -> bool {
    checkpoint::has_format(path, checkpoint::TRADING_FORMAT)
}

/// Loads the trading checkpoint at `path` (a run folder, or its `checkpoint.json` or
/// `checkpoint.safetensors`), checking the metadata against the weights.
pub fn load(path: &Path) -> Result<TradingCheckpoint> {
    checkpoint::load(path)
}
