//! `a2c resume`: a Pendulum run continued from its resume file, optionally with new limits.

use super::outcome;
use super::progress::TrainingBar;
use super::toml_integer;
use crate::error::{Error, Result};
use crate::run;
use std::cell::RefCell;
use std::path::PathBuf;

/// The arguments of `a2c resume`.
#[derive(Debug, clap::Args)]
#[command(allow_negative_numbers = true)]
#[command(after_help = "Examples:\n  \
    a2c resume runs/pendulum-a2c-seed0\n  \
    a2c resume runs/pendulum-book-seed0 --episodes 4000")]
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
    if run::trading::is_trading_checkpoint(&dir) {
        return Err(Error::Argument(format!(
            "{}: trading runs cannot be resumed yet (the game does not save its state); start a new run",
            dir.display()
        )));
    }
    // Both closures reach the bar: the first creates it once the saved config is known.
    let bar: RefCell<Option<TrainingBar>> = RefCell::new(None);
    let result = run::resume_pendulum(
        &dir,
        |config| {
            let mut config = config;
            if let Some(steps) = max_steps {
                config = config.apply_override(&format!("max_steps={steps}"))?;
            }
            if let Some(episodes) = episodes {
                config = config.apply_override(&format!("max_episodes={episodes}"))?;
            }
            *bar.borrow_mut() = Some(TrainingBar::pendulum(&config));
            Ok(config)
        },
        |event| {
            if let Some(bar) = bar.borrow_mut().as_mut() {
                bar.show(event);
            }
        },
    );
    if let Some(bar) = bar.borrow().as_ref() {
        bar.finish();
    }
    outcome::print_pendulum_run(&result?)
}
