//! `a2c eval`: a trained agent's mean return, with its standard error and 95% interval.

use crate::env::Env;
use crate::error::{Error, Result};
use crate::run::{self, checkpoint, pendulum};
use std::path::PathBuf;

/// The arguments of `a2c eval`.
#[derive(Debug, clap::Args)]
#[command(allow_negative_numbers = true)]
#[command(after_help = "Examples:\n  \
    a2c eval runs/pendulum-a2c-seed0\n  \
    a2c eval runs/pendulum-a2c-seed0 --best\n  \
    a2c eval runs/pendulum-book-seed0/checkpoint.safetensors --episodes 20 --stochastic --json")]
pub struct EvalArgs {
    /// A run folder, or its checkpoint.json or checkpoint.safetensors (or best.json).
    pub checkpoint: PathBuf,
    /// Evaluate the run's best-evaluated weights (best.json, kept by runs that evaluate during
    /// training) instead of its latest.
    #[arg(long)]
    pub best: bool,
    /// Episodes to run (Pendulum's returns vary with the start state: 1000 episodes give a
    /// good policy a standard error of about 4).
    #[arg(long, default_value_t = 1000)]
    pub episodes: usize,
    /// Sample actions instead of playing the mean action.
    #[arg(long)]
    pub stochastic: bool,
    /// Seed of the first reset (and of the action noise). Training uses the run's own seed,
    /// so the default differs from every default training seed.
    #[arg(long, default_value_t = 1000)]
    pub seed: u64,
    /// Print `{"episodes": .., "mean_return": .., "std_return": .., "standard_error": ..,
    /// "ci95": [low, high]}`.
    #[arg(long)]
    pub json: bool,
}

/// Runs `a2c eval`.
pub fn run(args: EvalArgs) -> Result<()> {
    let EvalArgs {
        checkpoint,
        best,
        episodes,
        stochastic,
        seed,
        json,
    } = args;
    if episodes == 0 {
        return Err(Error::Argument("--episodes must be at least 1".into()));
    }
    let ckpt = pendulum::load(&checkpoint::chosen(&checkpoint, best)?)?;
    let mut env = ckpt.metadata.details.env.make();
    let summary = run::evaluate(&ckpt.model, &mut env, episodes, !stochastic, seed)?;
    if json {
        println!(
            "{}",
            serde_json::to_string(&summary).expect("a summary serialises")
        );
    } else {
        println!(
            "{}: mean return {}, std {:.1}, over {} episodes of {} ({}, seed {seed})",
            ckpt.path.display(),
            summary.describe(),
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
