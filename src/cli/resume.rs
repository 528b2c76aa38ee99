//! `a2c resume`: a Pendulum or trading run continued from its resume file, optionally with new
//! limits.

use super::outcome;
use super::progress::TrainingBar;
use super::toml_integer;
use super::train_trade;
use crate::cluster;
use crate::config::Config;
use crate::error::Result;
use crate::market::Market;
use crate::run::{self, Event};
use std::cell::RefCell;
use std::path::PathBuf;

/// The arguments of `a2c resume`.
#[derive(Debug, clap::Args)]
#[command(allow_negative_numbers = true)]
#[command(after_help = "Examples:\n  \
    a2c resume runs/pendulum-a2c-seed0\n  \
    a2c resume runs/pendulum-book-seed0 --episodes 4000\n  \
    a2c resume runs/trade-a2c-seed0 --max-steps 40000")]
pub struct ResumeArgs {
    /// The run folder (it holds resume.safetensors).
    pub run_dir: PathBuf,
    /// A new limit of environment steps, counted from the start of the run.
    #[arg(long, value_name = "N", conflicts_with = "episodes", value_parser = toml_integer)]
    pub max_steps: Option<u64>,
    /// A new limit of episodes, counted from the start of the run.
    #[arg(long, value_name = "N", value_parser = super::count)]
    pub episodes: Option<usize>,
}

/// Runs `a2c resume`.
pub fn run(args: ResumeArgs) -> Result<()> {
    let ResumeArgs {
        run_dir: dir,
        max_steps,
        episodes,
    } = args;
    let edit_config = |config: Config| -> Result<Config> {
        let mut config = config;
        if let Some(steps) = max_steps {
            config = config.apply_override(&format!("max_steps={steps}"))?;
        }
        if let Some(episodes) = episodes {
            config = config.apply_override(&format!("max_episodes={episodes}"))?;
        }
        Ok(config)
    };
    // The closures reach the bar: one creates it once the saved config (and, for trading, the
    // prices) are known.
    let bar: RefCell<Option<TrainingBar>> = RefCell::new(None);
    let show = |event: Event<'_>| {
        if let Some(bar) = bar.borrow_mut().as_mut() {
            bar.show(event);
        }
    };
    // Rank 0 reads the folder (the others of a data-parallel run may run where it is not).
    let trading = cluster::for_training().root_decides(run::trading::is_trading_checkpoint(&dir));
    let result = if trading {
        let on_market = |market: &Market, config: &Config| {
            *bar.borrow_mut() = Some(train_trade::trading_bar(market, config));
        };
        run::trading::resume_trade(&dir, edit_config, on_market, show)
    } else {
        let edit_config = |config: Config| {
            let config = edit_config(config)?;
            *bar.borrow_mut() = Some(TrainingBar::pendulum(&config));
            Ok(config)
        };
        run::resume_pendulum(&dir, edit_config, show)
    };
    if let Some(bar) = bar.borrow().as_ref() {
        bar.finish();
    }
    match trading {
        true => train_trade::print_trading_run(&result?),
        false => outcome::print_pendulum_run(&result?),
    }
}
