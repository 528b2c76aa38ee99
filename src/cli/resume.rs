//! `a2c resume`: a Pendulum or trading run continued from its resume file, optionally with new
//! limits.

use super::outcome;
use super::progress::TrainingBar;
use super::toml_integer;
use super::train_trade;
use crate::cluster;
use crate::config::Config;
use crate::error::{Error, Result};
use crate::market::{DataSource, Market};
use crate::run::seeds::SEEDS_RECORD;
use crate::run::{self, Event};
use std::cell::{Cell, RefCell};
use std::path::PathBuf;

/// The arguments of `a2c resume`.
#[derive(Debug, clap::Args)]
#[command(allow_negative_numbers = true)]
#[command(after_help = "Examples:\n  \
    a2c resume runs/pendulum-a2c-seed0\n  \
    a2c resume runs/pendulum-book-seed0 --episodes 4000\n  \
    a2c resume runs/trade-a2c-seed0 --max-steps 40000\n  \
    a2c resume runs/a2c-seeds   (a `train --seeds` folder: finishes its unfinished seeds)")]
pub struct ResumeArgs {
    /// The run folder (it holds resume.safetensors), or the folder of an unfinished
    /// `a2c train --seeds` (it holds seeds.json and one folder per seed).
    pub run_dir: PathBuf,
    /// A new limit of environment steps, counted from the start of the run (at least 1).
    #[arg(long, value_name = "N", conflicts_with = "episodes", value_parser = step_limit)]
    pub max_steps: Option<u64>,
    /// A new limit of episodes, counted from the start of the run.
    #[arg(long, value_name = "N", value_parser = super::count)]
    pub episodes: Option<usize>,
}

/// Reads the new step limit of `--max-steps`: 1 or more (a resumed run's config would read
/// 0 as no limit at all).
fn step_limit(text: &str) -> std::result::Result<u64, String> {
    toml_integer(text)
        .ok()
        .filter(|&n| n >= 1)
        .ok_or_else(|| {
            format!(
                "expected the new total of environment steps, a whole number from 1 to {} (0 would remove the limit)",
                i64::MAX
            )
        })
}

/// Runs `a2c resume`.
pub fn run(args: ResumeArgs) -> Result<()> {
    let ResumeArgs {
        run_dir: dir,
        max_steps,
        episodes,
    } = args;
    let is_seeds_folder =
        dir.join(SEEDS_RECORD).is_file() && !dir.join(run::resume::RESUME_FILE).exists();
    if is_seeds_folder {
        let limit = match (max_steps, episodes) {
            (Some(_), _) => Some("--max-steps"),
            (None, Some(_)) => Some("--episodes"),
            (None, None) => None,
        };
        if let Some(flag) = limit {
            return Err(Error::Argument(format!(
                "{flag}: {} is a `--seeds` folder, whose seeds train to the limits of the command that made it; resume it without {flag}, or resume one seed's folder (seedN inside it) with {flag}",
                dir.display()
            )));
        }
        return super::seeds::resume(&dir);
    }
    let edit_config = |config: Config| -> Result<Config> {
        let mut config = config;
        if let Some(steps) = max_steps {
            config =
                config.changed(&format!("--max-steps {steps}"), |c| c.run.max_steps = steps)?;
        }
        if let Some(episodes) = episodes {
            config = config.changed(&format!("--episodes {episodes}"), |c| {
                c.run.max_episodes = episodes
            })?;
        }
        Ok(config)
    };
    // The closures reach the bar: one creates it once the saved config (and, for trading, the
    // prices) are known.
    let bar: RefCell<Option<TrainingBar>> = RefCell::new(None);
    // The resumed Pendulum run's reward scale, for the scores it prints at its end.
    let reward_scale = Cell::new(1.0);
    let show = |event: Event<'_>| {
        if let Some(bar) = bar.borrow_mut().as_mut() {
            bar.show(event);
        }
    };
    // Rank 0 reads the folder (the others of a data-parallel run may run where it is not).
    let trading = cluster::for_training().root_decides(run::trading::is_trading_checkpoint(&dir));
    let result = if trading {
        let on_market = |market: &Market, config: &Config| {
            *bar.borrow_mut() = train_trade::trading_bar(market, config).ok();
        };
        run::trading::resume_trade(&dir, edit_config, on_market, show)
    } else {
        let edit_config = |config: Config| {
            let config = edit_config(config)?;
            *bar.borrow_mut() = Some(TrainingBar::pendulum(&config));
            reward_scale.set(config.learner.reward_scale);
            Ok(config)
        };
        run::resume_pendulum(&dir, edit_config, show)
    };
    if let Some(bar) = bar.borrow().as_ref() {
        bar.finish();
    }
    match trading {
        true => {
            let run = result?;
            let metadata = run::trading::load(&run.dir)?.metadata;
            let data = DataSource::from_label(&metadata.details.data_dir);
            train_trade::print_trading_run(&run, &data, &metadata.config)
        }
        false => outcome::print_pendulum_run(&result?, reward_scale.get()),
    }
}
