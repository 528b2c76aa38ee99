//! `a2c train`: the arguments, the config they make, and the Pendulum run (the trading run is
//! in `train_trade`).

use super::outcome;
use super::progress::TrainingBar;
use super::train_trade::{self, TradeArgs};
use super::{count, toml_integer, EnvName};
use crate::config::Config;
use crate::error::{Error, Result};
use crate::policy::ActorCritic;
use crate::run::{self, folder};
use std::path::{Path, PathBuf};

/// Why the trading game takes no evaluation target.
const NO_TRADING_TARGET: &str = "the trading game has no target score (its evaluation return \
    is a sum of rewards in the reward's own units); a trading run stops at --max-steps or \
    --episodes and is judged by `a2c backtest`, so leave the target out";

/// The arguments of `a2c train`.
#[derive(Debug, clap::Args)]
#[command(allow_negative_numbers = true)]
#[command(after_help = "Examples:\n  \
    a2c train pendulum\n  \
    a2c train pendulum --preset book --seed 3 --episodes 500 --out runs/book3\n  \
    a2c train pendulum --preset a2c --max-steps 200000 --target -200\n  \
    a2c train pendulum --preset a2c --seeds 0-19 --out runs/a2c-seeds\n  \
    a2c train trade --preset a2c --to 2016-12-31 --seeds 0-3\n  \
    a2c train pendulum --set gamma=0.95 --set log_density=exact\n  \
    a2c train trade --preset book --from 2005-01-01 --to 2016-12-31\n  \
    a2c train trade --preset a2c --universe 10 --cost-bps 10 --data prices/\n  \
    a2c train trade --preset a3c --to 2016-12-31\n  \
    mpirun -np 4 a2c train trade --preset a2c --set n_envs=4   (built with --features mpi)")]
pub struct TrainArgs {
    /// The environment to train on.
    pub env: EnvName,
    /// The preset to start from: book, a2c, a3c or ppo (trade: book, a2c, a3c, ppo, overlay
    /// or managed). Default: the preset named by the config file's `algorithm` key, else book.
    #[arg(long)]
    pub preset: Option<String>,
    /// A TOML file whose keys replace the preset's (it may set only some keys; a run's own
    /// config.toml reads back exactly).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Replace one setting, e.g. `--set gamma=0.95` (repeatable; applied last).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Seed of the run (same as `--set seed=N`).
    #[arg(long, value_parser = toml_integer)]
    pub seed: Option<u64>,
    /// Train one run per seed (`0-19`, `0,3,7` or a mix), as many at a time as the machine
    /// has cores, each in `OUT/seedN`, and write `OUT/seeds.csv`, `OUT/seeds.md` and
    /// `OUT/seeds.png` (every seed's curve, their mean and a band). Pendulum: each seed's
    /// latest and best-evaluated weights evaluated over 1000 episodes (as `a2c eval` does);
    /// trade: each seed's mean action backtested over its own training dates (in sample).
    #[arg(long, value_name = "SEEDS", conflicts_with = "seed", value_parser = parse_seed_list)]
    pub seeds: Option<SeedList>,
    /// Episodes to run at most (same as `--set max_episodes=N`).
    #[arg(long, value_parser = count)]
    pub episodes: Option<usize>,
    /// Environment steps (over all environments) to run at most (same as
    /// `--set max_steps=N`).
    #[arg(long, value_name = "N", value_parser = toml_integer)]
    pub max_steps: Option<u64>,
    /// Pendulum only: stop when a deterministic evaluation during training reaches this mean
    /// return (same as `--set target_eval_return=X`; needs `eval_every_steps`, which the a2c
    /// and a3c presets set).
    #[arg(long, value_name = "RETURN", allow_hyphen_values = true)]
    pub target: Option<f64>,
    /// The run folder (must be new or empty). Default: runs/ENV-PRESET-seedN.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Replace the earlier run in --out: its files (config, scores, checkpoints, resume file,
    /// plots, a --seeds summary and its seed folders) are removed first; other files stay.
    #[arg(long, requires = "out")]
    pub overwrite: bool,
    /// The trading game's options.
    #[command(flatten)]
    pub trade: TradeArgs,
}

impl TrainArgs {
    /// The preset's name and the config: the preset (or config file) of the game, then the
    /// trading options, then `--seed`, `--episodes`, `--max-steps`, `--target` and last every
    /// `--set`.
    fn config(&self) -> Result<(String, Config)> {
        let (preset, mut cfg) = match self.env {
            EnvName::Pendulum => {
                if let Some(flag) = self.trade.first_given() {
                    return Err(Error::Argument(format!(
                        "{flag} applies to `a2c train trade` only"
                    )));
                }
                Config::load(self.preset.as_deref(), self.config.as_deref())?
            }
            EnvName::Trade => Config::load_trade(self.preset.as_deref(), self.config.as_deref())?,
        };
        cfg = self.trade.apply(cfg)?;
        if let Some(seed) = self.seed {
            cfg = cfg.changed(&format!("--seed {seed}"), |c| c.run.seed = seed)?;
        }
        if let Some(episodes) = self.episodes {
            cfg = cfg.changed(&format!("--episodes {episodes}"), |c| {
                c.run.max_episodes = episodes
            })?;
        }
        if let Some(steps) = self.max_steps {
            cfg = cfg.changed(&format!("--max-steps {steps}"), |c| c.run.max_steps = steps)?;
        }
        if let Some(target) = self.target {
            if self.env == EnvName::Trade {
                return Err(Error::Argument(format!(
                    "--target {target} (target_eval_return): {NO_TRADING_TARGET}"
                )));
            }
            if !target.is_finite() {
                return Err(Error::Argument(format!(
                    "--target {target} (target_eval_return): expected a finite mean return, e.g. -200"
                )));
            }
            cfg = cfg.changed_control(&format!("--target {target}"), |c| {
                c.target_eval_return = Some(target)
            })?;
        }
        for assignment in &self.overrides {
            cfg = cfg.apply_override(assignment)?;
        }
        Ok((preset, cfg))
    }
}

/// Runs `a2c train`.
pub fn run(args: TrainArgs) -> Result<()> {
    let (preset, config) = args.config()?;
    let (out, overwrite) = (args.out.as_deref(), args.overwrite);
    let data = args.trade.data();
    match (args.env, &args.seeds) {
        (EnvName::Pendulum, Some(seeds)) => {
            super::seeds::train(&config, &preset, &seeds.0, out, overwrite)
        }
        (EnvName::Trade, Some(seeds)) => {
            super::seeds::train_trade(&config, &preset, &seeds.0, &data, out, overwrite)
        }
        (EnvName::Pendulum, None) => train_pendulum(&config, &preset, out, overwrite),
        (EnvName::Trade, None) => train_trade::train(&config, &preset, &data, out, overwrite),
    }
}

/// The seeds of `--seeds`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SeedList(pub Vec<u64>);

/// Reads `--seeds`.
pub(super) fn parse_seed_list(text: &str) -> std::result::Result<SeedList, String> {
    run::seeds::parse_seeds(text).map(SeedList)
}

/// Trains on the Pendulum with `config` and writes the run folder.
fn train_pendulum(
    config: &Config,
    preset: &str,
    out: Option<&Path>,
    overwrite: bool,
) -> Result<()> {
    let base = format!("pendulum-{preset}-seed{}", config.run.seed);
    let folder = folder::create_run_folder(out, &base, overwrite)?;
    let dir = &folder.dir;
    let mut bar = TrainingBar::pendulum(config);
    let result = run::train_pendulum(
        config,
        dir,
        |event| bar.show(event),
        |model| crate::say!("{}", model.summary()),
    );
    bar.finish();
    outcome::print_pendulum_run(&result?, config.learner.reward_scale)
}
