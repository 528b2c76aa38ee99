//! `a2c eval`: the mean and spread of a trained agent's return.

use crate::env::Env;
use crate::error::{Error, Result};
use crate::run::{self, pendulum};
use std::path::PathBuf;

/// The arguments of `a2c eval`.
#[derive(Debug, clap::Args)]
#[command(allow_negative_numbers = true)]
#[command(after_help = "Examples:\n  \
    a2c eval runs/pendulum-book-seed0\n  \
    a2c eval runs/pendulum-book-seed0/checkpoint.safetensors --episodes 20 --stochastic --json")]
pub struct EvalArgs {
    /// A run folder, or its checkpoint.json or checkpoint.safetensors.
    pub checkpoint: PathBuf,
    /// Episodes to run.
    #[arg(long, default_value_t = 100)]
    pub episodes: usize,
    /// Sample actions instead of playing the mean action.
    #[arg(long)]
    pub stochastic: bool,
    /// Seed of the first reset (and of the action noise). Training uses the run's own seed,
    /// so the default differs from every default training seed.
    #[arg(long, default_value_t = 1000)]
    pub seed: u64,
    /// Print `{"episodes": .., "mean_return": .., "std_return": ..}`.
    #[arg(long)]
    pub json: bool,
}

/// Runs `a2c eval`.
pub fn run(args: EvalArgs) -> Result<()> {
    let EvalArgs {
        checkpoint,
        episodes,
        stochastic,
        seed,
        json,
    } = args;
    if episodes == 0 {
        return Err(Error::Argument("--episodes must be at least 1".into()));
    }
    let ckpt = pendulum::load(&checkpoint)?;
    let mut env = ckpt.metadata.details.env.make();
    let summary = run::evaluate(&ckpt.model, &mut env, episodes, !stochastic, seed)?;
    if json {
        println!(
            "{}",
            serde_json::to_string(&summary).expect("a summary serialises")
        );
    } else {
        println!(
            "{}: mean return {:.2} ± {:.2} (std) over {} episodes of {} ({}, seed {seed})",
            ckpt.path.display(),
            summary.mean_return,
            summary.std_return,
            summary.episodes,
            env.id(),
            if stochastic {
                "stochastic"
            } else {
                "deterministic"
            },
        );
    }
    Ok(())
}
