//! `a2c act`: the deterministic action of a trained agent for each observation of a file,
//! the reference an exported ONNX model is checked against.

use crate::error::Result;
use crate::export::read_observations;
use crate::market::trading::{action_target, TradingRules};
use crate::policy::ActorCritic;
use crate::run::{checkpoint, pendulum, trading};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;

/// The arguments of `a2c act`.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    printf '1 0 0\\n0 1 -2\\n' > observations.txt\n  \
    a2c act runs/pendulum-a2c-seed0 --observations observations.txt\n  \
    a2c act runs/trade-a2c-seed0 --best --observations windows.txt\n\n\
    A Pendulum agent prints its action: the Gaussian's mean, clipped to the action bounds. A \
    trading agent reads a window of daily returns per line (100 days of one return per stock, \
    day after day, oldest first) and prints the day's target weights: its mean action under \
    its allocation rule and exposure limit, every stock taken to have a price.")]
pub struct ActArgs {
    /// A run folder, or its checkpoint.json or checkpoint.safetensors (or best.json).
    pub checkpoint: PathBuf,
    /// Act with the run's best-evaluated weights (best.json) instead of its latest.
    #[arg(long)]
    pub best: bool,
    /// The observations: one per line, its numbers separated by whitespace. Each line's
    /// action is printed on a line of its own, its coordinates separated by spaces, every
    /// number in full precision.
    #[arg(long, value_name = "FILE")]
    pub observations: PathBuf,
}

/// Runs `a2c act`.
pub fn run(args: ActArgs) -> Result<()> {
    let path = checkpoint::chosen(&args.checkpoint, args.best)?;
    let there = "act there: `a2c.load(DIR).predict(observations, deterministic=True)`";
    super::export::refuse_python_agent(&path, there)?;
    let actions = if trading::is_trading_checkpoint(&path) {
        trading_weights(&trading::load(&path)?, &args.observations)?
    } else {
        let model = pendulum::load(&path)?.model;
        let observations = read_observations(&args.observations, model.observation_size())?;
        // A deterministic action draws nothing; the generator is only the signature's.
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        observations
            .iter()
            .map(|observation| Ok(model.act(observation, true, &mut rng)?))
            .collect::<Result<_>>()?
    };
    for action in &actions {
        crate::say!("{}", line_of(action));
    }
    Ok(())
}

/// The target weights a trading agent allocates for each window of the file `path`, as a
/// backtest computes them on a day every stock has a price.
fn trading_weights(
    saved: &trading::TradingCheckpoint,
    path: &std::path::Path,
) -> Result<Vec<Vec<f64>>> {
    let model = &saved.model;
    let config = saved.trading();
    let rules = TradingRules {
        max_gross_exposure: config.max_gross_exposure,
        ..TradingRules::default()
    };
    let available = vec![true; model.shape().stocks];
    read_observations(path, model.observation_size())?
        .iter()
        .map(|window| {
            let (mean, _) = model.distribution(window)?;
            Ok(action_target(
                &rules,
                config.allocation,
                config.exposure_action,
                &mean,
                &available,
                window,
            ))
        })
        .collect()
}

/// `values` separated by spaces, each as `{}` writes it (the shortest text that reads back
/// as the same number).
fn line_of(values: &[f64]) -> String {
    let texts: Vec<String> = values.iter().map(f64::to_string).collect();
    texts.join(" ")
}
