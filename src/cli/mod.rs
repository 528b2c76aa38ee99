//! The command line: parse, call the library, print. Every command has `--help` with an
//! example.

mod backtest;
mod trade;

use crate::config::Config;
use crate::env::{Env, Pendulum, PendulumSettings, PendulumVersion};
use crate::error::{Error, Result};
use crate::policy::ActorCritic;
use crate::report::render::{render_gif, RenderSettings};
use crate::run::{self, folder, pendulum};
use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

/// Advantage actor-critic (A2C) for continuous actions: train, evaluate, render and replay.
#[derive(Debug, Parser)]
#[command(name = "a2c", version, about, long_about = None)]
#[command(
    after_help = "Example:\n  a2c train pendulum --seed 1\n  a2c eval runs/pendulum-book-seed1"
)]
pub struct Cli {
    /// The command to run.
    #[command(subcommand)]
    pub command: Command,
}

/// The environments `train` knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum EnvName {
    /// Gymnasium's Pendulum-v1 swing-up.
    Pendulum,
    /// The stock-portfolio allocation game, with the LSTM agent (`train` only).
    Trade,
}

/// The commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Train an agent and write a run folder (config, scores.csv, checkpoint, learning curve).
    #[command(after_help = "Examples:\n  \
        a2c train pendulum\n  \
        a2c train pendulum --preset book --seed 3 --episodes 500 --out runs/book3\n  \
        a2c train pendulum --preset a2c --max-steps 200000 --target -200\n  \
        a2c train pendulum --set gamma=0.95 --set log_density=exact\n  \
        a2c train trade --preset book --from 2005-01-01 --to 2016-12-31\n  \
        a2c train trade --preset a2c --universe 10 --cost-bps 10 --data prices/")]
    #[command(allow_negative_numbers = true)]
    Train {
        /// The environment to train on.
        env: EnvName,
        /// The preset to start from: book, a2c or a3c (trade: book or a2c). Default: the preset
        /// named by the config file's `algorithm` key, else book.
        #[arg(long)]
        preset: Option<String>,
        /// A TOML file whose keys replace the preset's (it may set only some keys; a run's own
        /// config.toml reads back exactly).
        #[arg(long, value_name = "FILE")]
        config: Option<PathBuf>,
        /// Replace one setting, e.g. `--set gamma=0.95` (repeatable; applied last).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
        /// Seed of the run (same as `--set seed=N`).
        #[arg(long, value_parser = toml_integer())]
        seed: Option<u64>,
        /// Episodes to run at most (same as `--set max_episodes=N`).
        #[arg(long)]
        episodes: Option<usize>,
        /// Environment steps (over all environments) to run at most (same as
        /// `--set max_steps=N`).
        #[arg(long, value_name = "N", value_parser = toml_integer())]
        max_steps: Option<u64>,
        /// Stop when a deterministic evaluation during training reaches this mean return (same
        /// as `--set target_eval_return=X`; needs `eval_every_steps`, which the a2c and a3c
        /// presets set).
        #[arg(long, value_name = "RETURN", allow_hyphen_values = true)]
        target: Option<f64>,
        /// The run folder (must be new or empty). Default: runs/ENV-PRESET-seedN.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// The trading game's options.
        #[command(flatten)]
        trade: trade::TradeArgs,
    },
    /// Evaluate a trained agent: mean and standard deviation of the raw return.
    #[command(after_help = "Examples:\n  \
        a2c eval runs/pendulum-book-seed0\n  \
        a2c eval runs/pendulum-book-seed0/checkpoint.safetensors --episodes 20 --stochastic --json")]
    #[command(allow_negative_numbers = true)]
    Eval {
        /// A run folder, or its checkpoint.json or checkpoint.safetensors.
        checkpoint: PathBuf,
        /// Episodes to run.
        #[arg(long, default_value_t = 100)]
        episodes: usize,
        /// Sample actions instead of playing the mean action.
        #[arg(long)]
        stochastic: bool,
        /// Seed of the first reset (and of the action noise). Training uses the run's own seed,
        /// so the default differs from every default training seed.
        #[arg(long, default_value_t = 1000)]
        seed: u64,
        /// Print `{"episodes": .., "mean_return": .., "std_return": ..}`.
        #[arg(long)]
        json: bool,
    },
    /// Write an animated GIF of the pendulum driven by a trained (or an untrained) policy.
    #[command(after_help = "Examples:\n  \
        a2c render runs/pendulum-book-seed0 --out pendulum.gif\n  \
        a2c render --random --out untrained.gif --steps 100")]
    #[command(allow_negative_numbers = true)]
    Render {
        /// A run folder or checkpoint (omit with --random).
        #[arg(required_unless_present = "random", conflicts_with = "random")]
        checkpoint: Option<PathBuf>,
        /// Use a freshly initialised, untrained policy (the book network, seeded by --seed).
        #[arg(long)]
        random: bool,
        /// The GIF to write.
        #[arg(long, default_value = "pendulum.gif")]
        out: PathBuf,
        /// Steps to simulate (1 to 100000); one frame each, at real time (0.05 s).
        #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u32).range(1..=100_000))]
        steps: u32,
        /// Seed of the initial state.
        #[arg(long, default_value_t = 1000)]
        seed: u64,
        /// Sample actions instead of playing the mean action.
        #[arg(long)]
        stochastic: bool,
    },
    /// Step the raw environment through given actions and print every step as CSV, so it can
    /// be compared number for number with another implementation.
    #[command(after_help = "Example:\n  \
        printf '1.5\\n-2\\n0.25\\n' > actions.txt\n  \
        a2c replay pendulum --init-state 3.0,-0.5 --actions actions.txt")]
    #[command(allow_negative_numbers = true)]
    Replay {
        /// The environment.
        env: EnvName,
        /// The initial state `THETA,THETA_DOT` (theta = 0 is upright).
        #[arg(long, value_name = "THETA,THETA_DOT", allow_hyphen_values = true)]
        init_state: String,
        /// Gravitational acceleration.
        #[arg(long, default_value_t = 10.0)]
        g: f64,
        /// Use the old Pendulum-v0 dynamics (speed clipped after the angle moves).
        #[arg(long)]
        v0: bool,
        /// A file with one action per line.
        #[arg(long, value_name = "FILE")]
        actions: PathBuf,
    },
    /// Continue a run from its last checkpoint (after Ctrl-C, a crash, or to train longer).
    #[command(after_help = "Examples:\n  \
        a2c resume runs/pendulum-a2c-seed0\n  \
        a2c resume runs/pendulum-book-seed0 --episodes 4000")]
    #[command(allow_negative_numbers = true)]
    Resume {
        /// The run folder (it holds resume.safetensors).
        run_dir: PathBuf,
        /// A new limit of environment steps, counted from the start of the run.
        #[arg(long, value_name = "N", conflicts_with = "episodes", value_parser = toml_integer())]
        max_steps: Option<u64>,
        /// A new limit of episodes, counted from the start of the run.
        #[arg(long, value_name = "N")]
        episodes: Option<usize>,
    },
    /// Backtest an allocation policy against the baselines (equal weight, buy and hold, cash).
    #[command(allow_negative_numbers = true)]
    Backtest(backtest::BacktestArgs),
    /// Measure the hot operations and the training throughput of each learner (release build
    /// recommended); prints a table, or with --json a list of {"name", "median_us", ...}.
    #[command(after_help = "Examples:\n  \
        cargo run --release -- bench\n  \
        a2c bench --json > bench.json")]
    #[command(allow_negative_numbers = true)]
    Bench {
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
        /// Short runs (seconds instead of a minute); figures are noisier.
        #[arg(long)]
        quick: bool,
        /// Only the rows whose names start with this, e.g. `lstm` or `a2c_32`.
        #[arg(long, value_name = "PREFIX", default_value = "")]
        only: String,
    },
}

/// Whole numbers that a TOML config can hold (TOML integers are 64-bit signed).
fn toml_integer() -> clap::builder::RangedU64ValueParser<u64> {
    clap::value_parser!(u64).range(..=i64::MAX as u64)
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Train {
            env,
            preset,
            config,
            overrides,
            seed,
            episodes,
            max_steps,
            target,
            out,
            trade,
        } => {
            let (preset, mut cfg) = match env {
                EnvName::Pendulum => {
                    if let Some(flag) = trade.first_given() {
                        return Err(Error::Argument(format!(
                            "{flag} applies to `a2c train trade` only"
                        )));
                    }
                    Config::load(preset.as_deref(), config.as_deref())?
                }
                EnvName::Trade => Config::load_trade(preset.as_deref(), config.as_deref())?,
            };
            cfg = trade.apply(cfg)?;
            if let Some(seed) = seed {
                cfg = cfg.apply_override(&format!("seed={seed}"))?;
            }
            if let Some(episodes) = episodes {
                cfg = cfg.apply_override(&format!("max_episodes={episodes}"))?;
            }
            if let Some(steps) = max_steps {
                cfg = cfg.apply_override(&format!("max_steps={steps}"))?;
            }
            if let Some(target) = target {
                if !target.is_finite() {
                    return Err(Error::Argument(format!(
                        "--target {target} (target_eval_return): expected a finite mean return, e.g. -200"
                    )));
                }
                cfg = cfg.apply_override(&format!("target_eval_return={target:?}"))?;
            }
            for assignment in &overrides {
                cfg = cfg.apply_override(assignment)?;
            }
            match env {
                EnvName::Pendulum => train_pendulum(&cfg, &preset, out.as_deref()),
                EnvName::Trade => trade::train(&cfg, &preset, &trade.data_dir(), out.as_deref()),
            }
        }
        Command::Eval {
            checkpoint,
            episodes,
            stochastic,
            seed,
            json,
        } => {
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
        Command::Render {
            checkpoint,
            random,
            out,
            steps,
            seed,
            stochastic,
        } => {
            let (model, env, label) = if random {
                let cfg = Config::preset("book")?;
                let env = Pendulum::new(PendulumSettings::default());
                let model = run::new_model(&env, &cfg.apply_override(&format!("seed={seed}"))?)?;
                (model, env, "untrained policy".to_string())
            } else {
                let path = checkpoint.expect("clap requires a checkpoint without --random");
                let ckpt = pendulum::load(&path)?;
                let run::EnvSpec::Pendulum { settings, .. } = ckpt.metadata.details.env;
                let progress = &ckpt.metadata.progress;
                let name = ckpt.path.parent().and_then(|d| d.file_name()).map_or_else(
                    || path.display().to_string(),
                    |n| n.to_string_lossy().into(),
                );
                let label = format!(
                    "{name}: {:?}, {} training steps",
                    ckpt.metadata.config.algorithm, progress.steps
                );
                (ckpt.model, Pendulum::new(settings), label)
            };
            let settings = RenderSettings {
                steps: steps as usize,
                seed,
                stochastic,
                label,
            };
            let total = render_gif(&model, env, &settings, &out)?;
            println!("wrote {} ({steps} steps, return {total:.1})", out.display());
            Ok(())
        }
        Command::Replay {
            env: EnvName::Pendulum,
            init_state,
            g,
            v0,
            actions,
        } => replay_pendulum(&init_state, g, v0, &actions),
        Command::Replay {
            env: EnvName::Trade,
            ..
        } => Err(Error::Argument(
            "`a2c replay` steps the Pendulum only; `a2c backtest` plays a trading agent".into(),
        )),
        Command::Resume {
            run_dir,
            max_steps,
            episodes,
        } => resume(&run_dir, max_steps, episodes),
        Command::Backtest(args) => backtest::run(args),
        Command::Bench { json, quick, only } => {
            let rows = crate::bench::run_all(quick, &only, |name| {
                if !json {
                    eprintln!("measuring {name} ...");
                }
            })?;
            if json {
                let text = serde_json::to_string_pretty(&rows).expect("rows serialise");
                println!("{text}");
            } else {
                print!("{}", crate::bench::table(&rows));
            }
            Ok(())
        }
    }
}

fn train_pendulum(config: &Config, preset: &str, out: Option<&Path>) -> Result<()> {
    let base = format!("pendulum-{preset}-seed{}", config.seed);
    let dir = folder::create_run_folder(out, &base)?;
    let mut progress = Progress::new(config);
    let result = run::train_pendulum(
        config,
        &dir,
        |event| progress.show(event),
        |model| println!("{}", model.summary()),
    );
    progress.bar.finish_and_clear();
    report(&result?)
}

fn resume(dir: &Path, max_steps: Option<u64>, episodes: Option<usize>) -> Result<()> {
    if run::trading::is_trading_checkpoint(dir) {
        return Err(Error::Argument(format!(
            "{}: trading runs cannot be resumed yet (the game does not save its state); start a new run",
            dir.display()
        )));
    }
    // Both closures reach the bar: the first creates it once the saved config is known.
    let progress: std::cell::RefCell<Option<Progress>> = std::cell::RefCell::new(None);
    let result = run::resume_pendulum(
        dir,
        |config| {
            let mut config = config;
            if let Some(steps) = max_steps {
                config = config.apply_override(&format!("max_steps={steps}"))?;
            }
            if let Some(episodes) = episodes {
                config = config.apply_override(&format!("max_episodes={episodes}"))?;
            }
            *progress.borrow_mut() = Some(Progress::new(&config));
            Ok(config)
        },
        |event| {
            if let Some(p) = progress.borrow_mut().as_mut() {
                p.show(event);
            }
        },
    );
    if let Some(p) = progress.borrow().as_ref() {
        p.bar.finish_and_clear();
    }
    report(&result?)
}

/// The progress bar of a training run: steps when the run is bounded by steps, episodes
/// otherwise.
struct Progress {
    bar: ProgressBar,
    by_steps: bool,
    window: usize,
    last_eval: String,
}

impl Progress {
    fn new(config: &Config) -> Self {
        let by_steps = config.max_steps > 0;
        let (length, unit) = if by_steps {
            (config.max_steps, "steps")
        } else {
            (config.max_episodes as u64, "episodes")
        };
        let bar = ProgressBar::new(length);
        bar.set_style(
            ProgressStyle::with_template(&format!(
                "{{bar:30}} {{pos}}/{{len}} {unit}  {{msg}}  [{{elapsed_precise}}, eta {{eta}}]"
            ))
            .expect("the template is valid"),
        );
        Self {
            bar,
            by_steps,
            window: config.solve_window,
            last_eval: String::new(),
        }
    }

    fn show(&mut self, event: run::Event<'_>) {
        match event {
            run::Event::Episode(record) => {
                self.bar.set_position(if self.by_steps {
                    record.steps
                } else {
                    record.episode as u64
                });
                self.bar.set_message(format!(
                    "episode {}  score {:8.2}  mean{} {:8.2}{}",
                    record.episode, record.score, self.window, record.rolling_mean, self.last_eval
                ));
            }
            run::Event::Evaluation(record) => {
                self.last_eval = format!("  eval {:8.2}", record.mean_return);
            }
            run::Event::Step(_) => {}
        }
    }
}

/// Prints why a run stopped (`after_interrupt` follows the step count of an interrupted
/// one) and its last episode.
fn print_outcome(outcome: &run::TrainingOutcome, after_interrupt: &str) {
    let board = &outcome.scoreboard;
    if outcome.interrupted {
        println!(
            "interrupted after {} steps; checkpoint written; {after_interrupt}",
            outcome.steps
        );
    } else {
        println!("{}", board.stop_reason(outcome.steps));
    }
    if let Some(last) = board.records.last() {
        println!(
            "last episode {}: score {:.2}, rolling mean {:.2}",
            last.episode, last.score, last.rolling_mean
        );
    }
}

/// Prints how a run ended and where it wrote.
fn report(result: &run::RunFiles) -> Result<()> {
    let outcome = &result.outcome;
    let board = &outcome.scoreboard;
    let resume = format!("`a2c resume {}` continues", result.dir.display());
    print_outcome(outcome, &resume);
    if let Some(eval) = board.evals.last() {
        println!(
            "last evaluation after {} steps: mean return {:.2} ± {:.2}",
            eval.steps, eval.mean_return, eval.std_return
        );
    }
    println!(
        "{} steps in {:.1} s; wrote {}/{{config.toml, scores.csv, {}checkpoint.safetensors, checkpoint.json, resume.safetensors, learning_curve.png}}",
        outcome.steps,
        board.elapsed(),
        result.dir.display(),
        if board.evals.is_empty() { "" } else { "evals.csv, " },
    );
    if outcome.interrupted {
        return Err(Error::Interrupted);
    }
    Ok(())
}

/// Parses `THETA,THETA_DOT`.
fn parse_state(text: &str) -> Result<(f64, f64)> {
    let bad = || {
        Error::Argument(format!(
            "--init-state {text}: expected two finite numbers THETA,THETA_DOT, e.g. 3.0,-0.5"
        ))
    };
    let (a, b) = text.split_once(',').ok_or_else(bad)?;
    let a: f64 = a.trim().parse().map_err(|_| bad())?;
    let b: f64 = b.trim().parse().map_err(|_| bad())?;
    if !(a.is_finite() && b.is_finite()) {
        return Err(bad());
    }
    Ok((a, b))
}

/// Reads one finite number per line; blank lines are skipped.
fn read_actions(path: &Path) -> Result<Vec<f64>> {
    let text =
        std::fs::read(path).map_err(|e| Error::bad_file(path, format!("cannot be read: {e}")))?;
    let text = String::from_utf8(text).map_err(|e| {
        Error::bad_file(
            path,
            format!("is not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
        )
    })?;
    let mut actions = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        match line.parse::<f64>() {
            Ok(a) if a.is_finite() => actions.push(a),
            _ => {
                return Err(Error::bad_file(
                    path,
                    format!(
                        "line {}: `{line}` is not a finite number (one action per line)",
                        i + 1
                    ),
                ))
            }
        }
    }
    if actions.is_empty() {
        return Err(Error::bad_file(
            path,
            "holds no action (one number per line)",
        ));
    }
    Ok(actions)
}

fn replay_pendulum(init_state: &str, g: f64, v0: bool, actions: &Path) -> Result<()> {
    let (theta, theta_dot) = parse_state(init_state)?;
    if !(0.0..=crate::config::MAX_GRAVITY).contains(&g) {
        return Err(Error::Argument(format!(
            "--g {g}: expected a number from 0 to {}",
            crate::config::MAX_GRAVITY
        )));
    }
    let actions = read_actions(actions)?;
    let version = if v0 {
        PendulumVersion::V0
    } else {
        PendulumVersion::V1
    };
    let mut env = Pendulum::new(PendulumSettings { g, version });
    env.set_state(theta, theta_dot);
    let mut out =
        String::from("step,action,cos_theta,sin_theta,theta_dot,reward,terminated,truncated\n");
    for (i, action) in actions.iter().enumerate() {
        let step = env.step(&[*action]);
        let o = &step.observation;
        out.push_str(&format!(
            "{},{},{},{},{},{},{},{}\n",
            i + 1,
            action,
            o[0],
            o[1],
            o[2],
            step.reward,
            step.terminated,
            step.truncated
        ));
    }
    print!("{out}");
    Ok(())
}
