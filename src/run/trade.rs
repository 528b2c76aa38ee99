//! Trading runs: the LSTM actor-critic of SPEC.md section 3 on the portfolio game, trained by
//! the book learner or by A2C, and the run folder it leaves.
//!
//! The folder holds what a Pendulum run's does (`config.toml`, `scores.csv`, `checkpoint.json`
//! and `checkpoint.safetensors`, `learning_curve.png`), with a checkpoint of its own kind: its
//! metadata names the data folder, the stocks in the order of the agent's actions, and the
//! config, from which [`load`] rebuilds the network. The game cannot save its state, so a
//! trading run has no resume file.

use super::checkpoint::{load_weights_into, metadata_path, save_weights, Progress};
use super::{files, loops, run_rng, scores_csv, Event, RngPurpose, RunFiles, Scoreboard};
use crate::config::{Algorithm, Config};
use crate::env::portfolio::{Portfolio, PortfolioSettings, LOOKBACK};
use crate::env::Env;
use crate::error::{Error, Result};
use crate::market::file::parse_iso_date;
use crate::market::trading::TradingRules;
use crate::market::{load_folder, DateRange, LoadOptions, Loaded};
use crate::policy::{LstmActorCritic, LstmShape};
use candle_core::{DType, Device};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The `format` field of a trading checkpoint's metadata.
pub const FORMAT: &str = "a2c-trade-checkpoint";
/// The metadata version this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// The metadata file of a trading checkpoint (`checkpoint.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TradeMetadata {
    /// Always [`FORMAT`].
    pub format: String,
    /// The metadata version, [`FORMAT_VERSION`].
    pub format_version: u32,
    /// The version of this crate that wrote it.
    pub a2c_version: String,
    /// The data folder the agent was trained on.
    pub data_dir: PathBuf,
    /// The stocks of the agent's universe, in the order of its actions (when the config
    /// draws fewer than all stocks, the first `universe_size` of the data, alphabetically).
    pub tickers: Vec<String>,
    /// The number of stocks of the data the universes were drawn from.
    pub market_stocks: usize,
    /// Days in one observation.
    pub lookback: usize,
    /// The weights file, a name beside the metadata.
    pub weights_file: String,
    /// The full config of the run.
    pub config: Config,
    /// Training progress.
    pub progress: Progress,
}

/// A loaded trading checkpoint.
#[derive(Debug)]
pub struct TradeCheckpoint {
    /// The trained actor-critic.
    pub model: LstmActorCritic,
    /// Its metadata.
    pub metadata: TradeMetadata,
    /// The metadata file it was read from.
    pub path: PathBuf,
}

/// The days of data `config` asks for.
pub fn date_range(config: &Config) -> DateRange {
    // `Config::validate` has checked both dates.
    DateRange {
        from: parse_iso_date(&config.data_from),
        to: config.data_to.as_deref().and_then(parse_iso_date),
    }
}

/// Loads the price files of `data_dir` over the days `config` asks for.
pub fn load_market(data_dir: &Path, config: &Config) -> Result<Loaded> {
    let options = LoadOptions {
        range: date_range(config),
        ..LoadOptions::default()
    };
    load_folder(data_dir, &options)
}

/// The rules of trading that `config` sets.
pub fn trading_rules(config: &Config) -> TradingRules {
    TradingRules {
        cost_bps: config.cost_bps,
        max_gross_exposure: config.max_gross_exposure,
        ..TradingRules::default()
    }
}

/// The game settings that `config` sets.
pub fn game_settings(config: &Config) -> PortfolioSettings {
    PortfolioSettings {
        universe_size: config.universe_size,
        trading: trading_rules(config),
        reward: config.reward,
        random_start: config.random_start,
        max_episode_steps: Some(config.max_episode_steps),
    }
}

/// The network shape that `config` gives for `stocks` stocks.
pub fn lstm_shape(config: &Config, stocks: usize) -> LstmShape {
    LstmShape {
        stocks,
        lookback: LOOKBACK,
        lstm_units: config.lstm_units.clone(),
        actor_hidden: config.actor_hidden_units,
        critic_hidden: config.critic_hidden_units,
        mean_init_scale: config.mean_init_scale,
        initial_variance: config.initial_variance,
        input_scale: config.input_scale,
    }
}

/// A freshly initialised trading agent for `stocks` stocks, its weights drawn from the run's
/// seed.
pub fn new_model(config: &Config, stocks: usize) -> Result<LstmActorCritic> {
    let mut rng = run_rng(config.seed, RngPurpose::Weights);
    Ok(LstmActorCritic::new(
        lstm_shape(config, stocks),
        &mut rng,
        DType::F32,
        &Device::Cpu,
    )?)
}

/// The game of `config` on the market of `loaded`, after refusing the settings a trading run
/// cannot honour.
pub fn prepare_game(config: &Config, loaded: Loaded) -> Result<Portfolio> {
    check_config(config)?;
    Portfolio::new(loaded.market, game_settings(config))
}

/// Refuses the settings a trading run cannot honour.
fn check_config(config: &Config) -> Result<()> {
    let refuse = |what: &str| Err(Error::Argument(what.to_string()));
    match config.algorithm {
        Algorithm::A3c => refuse(
            "algorithm \"a3c\" does not train the trading agent yet; use the book or a2c preset",
        ),
        _ if config.normalize_observations => refuse(
            "normalize_observations = true is not supported by the trading agent (input_scale \
             scales its returns instead)",
        ),
        _ => Ok(()),
    }
}

/// Trains the trading agent on `game` (from [`prepare_game`], on the prices of `data_dir`)
/// and writes the run folder `dir`. `on_event` sees every record and progress report,
/// `on_start` the initial model (for its summary).
pub fn train_trade(
    config: &Config,
    data_dir: &Path,
    game: Portfolio,
    dir: &Path,
    mut on_event: impl FnMut(Event<'_>),
    on_start: impl FnOnce(&LstmActorCritic),
) -> Result<RunFiles> {
    check_config(config)?;
    let stocks = game.action_space().dim();
    let tickers = game.market().tickers()[..stocks].to_vec();
    let model = new_model(config, stocks)?;
    on_start(&model);
    super::write_run_config(dir, config, "trade")?;
    let metadata = |board: &Scoreboard, steps: u64| TradeMetadata {
        format: FORMAT.into(),
        format_version: FORMAT_VERSION,
        a2c_version: env!("CARGO_PKG_VERSION").into(),
        data_dir: data_dir.to_path_buf(),
        tickers: tickers.clone(),
        market_stocks: game.market().n_stocks(),
        lookback: LOOKBACK,
        weights_file: super::checkpoint::WEIGHTS_FILE.into(),
        config: config.clone(),
        progress: Progress::of(board, steps),
    };
    let mut saver = |snapshot: &loops::Snapshot<'_, LstmActorCritic>| -> Result<()> {
        save(
            dir,
            snapshot.model,
            &metadata(snapshot.board, snapshot.steps),
        )?;
        files::write_atomic(
            &dir.join("scores.csv"),
            scores_csv(&snapshot.board.records).as_bytes(),
        )
    };
    let mut observer = |event: Event<'_>| -> Result<()> {
        on_event(event);
        Ok(())
    };
    let make_env = || game.clone();
    let (_, outcome) = match config.algorithm {
        Algorithm::Book => {
            loops::BookRun::new(make_env, model, config).run(&mut observer, &mut saver)?
        }
        _ => loops::A2cRun::new(make_env, model, config).run(&mut observer, &mut saver)?,
    };
    super::finish_run(dir, config, "Trading game", (None, None), outcome)
}

/// Writes `model`'s weights and then `metadata` into `dir`, each atomically.
pub fn save(dir: &Path, model: &LstmActorCritic, metadata: &TradeMetadata) -> Result<()> {
    save_weights(&dir.join(&metadata.weights_file), model)?;
    let json = serde_json::to_string_pretty(metadata).expect("metadata always serialises");
    files::write_atomic(&dir.join(super::checkpoint::METADATA_FILE), json.as_bytes())
}

/// Whether `path` (a run folder, or its `checkpoint.json` or `checkpoint.safetensors`)
/// holds a trading checkpoint's metadata.
pub fn is_trade_checkpoint(path: &Path) -> bool {
    std::fs::read(metadata_path(path)).is_ok_and(|bytes| is_trade_metadata(&bytes))
}

/// Whether `bytes` are a JSON object whose `format` is a trading checkpoint's.
pub fn is_trade_metadata(bytes: &[u8]) -> bool {
    serde_json::from_slice::<serde_json::Value>(bytes)
        .is_ok_and(|v| v.get("format").and_then(|f| f.as_str()) == Some(FORMAT))
}

/// Loads the trading checkpoint at `path` (a run folder, or its `checkpoint.json` or
/// `checkpoint.safetensors`), checking the metadata against the weights.
pub fn load(path: &Path) -> Result<TradeCheckpoint> {
    let meta_path = metadata_path(path);
    let text = std::fs::read(&meta_path).map_err(|e| {
        Error::bad_file(
            &meta_path,
            format!(
                "cannot read checkpoint metadata: {e} (is this a run folder of `a2c train trade`?)"
            ),
        )
    })?;
    let value: serde_json::Value = serde_json::from_slice(&text)
        .map_err(|e| Error::bad_file(&meta_path, format!("not a JSON file: {e}")))?;
    match value.get("format").and_then(|f| f.as_str()) {
        Some(FORMAT) => {}
        Some(super::checkpoint::FORMAT) => {
            return Err(Error::bad_file(
                &meta_path,
                "this is a Pendulum checkpoint; a backtest needs a run of `a2c train trade`",
            ))
        }
        other => {
            return Err(Error::bad_file(
                &meta_path,
                format!("field `format` is {other:?}, expected \"{FORMAT}\""),
            ))
        }
    }
    let metadata: TradeMetadata = serde_json::from_value(value).map_err(|e| {
        Error::bad_file(
            &meta_path,
            format!("not a valid trading checkpoint metadata file: {e}"),
        )
    })?;
    let bad = |message: String| Err(Error::bad_file(&meta_path, message));
    if metadata.format_version != FORMAT_VERSION {
        return bad(format!(
            "format version {} is not supported by this build (it reads version {FORMAT_VERSION})",
            metadata.format_version
        ));
    }
    if metadata.lookback != LOOKBACK {
        return bad(format!(
            "lookback {} days: this build's game observes {LOOKBACK}",
            metadata.lookback
        ));
    }
    if metadata.tickers.is_empty() {
        return bad("field `tickers` is empty".into());
    }
    if metadata.weights_file.contains(['/', '\\']) {
        return bad(format!(
            "weights_file `{}` must be a file name beside the metadata",
            metadata.weights_file
        ));
    }
    metadata
        .config
        .validate(&format!("{}, field config", meta_path.display()))?;
    let model = new_model(&metadata.config, metadata.tickers.len())?;
    load_weights_into(&meta_path.with_file_name(&metadata.weights_file), &model)?;
    Ok(TradeCheckpoint {
        model,
        metadata,
        path: meta_path,
    })
}
