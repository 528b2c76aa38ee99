//! The command line: parse, call the library, print. Every command has `--help` with an
//! example.
//!
//! This file holds the parser ([`Cli`], [`Command`]) and [`run`], which hands each command to
//! its own module: `train` (with `train_trade` for the trading game), `eval`, `act`,
//! `export`, `render`, `replay`, `resume`, `backtest`, `walk_forward` and `bench`. `progress` is the bar a training run shows and
//! `outcome` what it prints when it ends.

mod act;
mod backtest;
mod bench;
mod eval;
mod export;
mod outcome;
mod progress;
mod render;
mod replay;
mod resume;
mod seeds;
mod train;
mod train_trade;
mod walk_forward;

use crate::error::{Error, Result};
use clap::{Parser, Subcommand, ValueEnum};
use std::path::Path;

/// Actor-critic learners for continuous actions (A2C, A3C, PPO and the book's agent): train,
/// evaluate, render, replay, backtest and export. The one-line `--help` summary is the
/// crate's description (Cargo.toml).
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
    /// The stock-portfolio allocation game, with the LSTM agent.
    Trade,
}

/// The commands. Each one's arguments, examples and code are in its own module (the
/// arguments accept negative numbers as values).
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Train an agent and write a run folder (config, scores.csv, checkpoint, learning curve).
    Train(train::TrainArgs),
    /// Evaluate a trained agent: mean and standard deviation of the raw return.
    Eval(eval::EvalArgs),
    /// Print a trained agent's deterministic action for each observation of a file, one line
    /// each.
    Act(act::ActArgs),
    /// Write a trained agent's deterministic policy as an ONNX model (normalisation, network,
    /// squash and clip inside the graph).
    Export(export::ExportArgs),
    /// Write an animated GIF of the pendulum driven by a trained (or an untrained) policy.
    Render(render::RenderArgs),
    /// Step the raw environment through given actions and print every step as CSV, so it can
    /// be compared number for number with another implementation.
    Replay(replay::ReplayArgs),
    /// Continue a run from its last checkpoint (after Ctrl-C, a crash, or to train longer).
    Resume(resume::ResumeArgs),
    /// Backtest an allocation policy against the baselines (equal weight, buy and hold, cash).
    Backtest(backtest::BacktestArgs),
    /// Judge the trading agent like a strategy: train fold by fold, choose checkpoints (and
    /// variants) on validation years, score them on the next untouched year, stitch the test
    /// years, and compare with equal weight and buy and hold.
    WalkForward(walk_forward::WalkForwardArgs),
    /// Measure the hot operations and the training throughput of each learner (release build
    /// recommended); prints a table, or with --json a list of {"name", "median_us", ...}.
    Bench(bench::BenchArgs),
}

/// Reads a whole number that a TOML config can hold (TOML integers are 64-bit signed): 0 to
/// `i64::MAX`, saying so for anything else (a negative number included).
fn toml_integer(text: &str) -> std::result::Result<u64, String> {
    text.parse::<u64>()
        .ok()
        .filter(|&n| n <= i64::MAX as u64)
        .ok_or_else(|| format!("expected a whole number from 0 to {}", i64::MAX))
}

/// Reads a count of at least 1 (episodes, stocks), saying so for anything else.
fn count(text: &str) -> std::result::Result<usize, String> {
    text.parse::<usize>()
        .ok()
        .filter(|&n| n >= 1)
        .ok_or_else(|| format!("expected a whole number from 1 to {}", usize::MAX))
}

/// The most trading days a decision may be traded late: about a year.
const MOST_LAG_DAYS: usize = 252;

/// Reads `--lag`: a whole number of trading days from 0 to [`MOST_LAG_DAYS`].
pub fn lag_days(text: &str) -> std::result::Result<usize, String> {
    text.parse::<usize>()
        .ok()
        .filter(|d| *d <= MOST_LAG_DAYS)
        .ok_or_else(|| format!("expected a whole number of trading days from 0 to {MOST_LAG_DAYS}"))
}

/// Reads a `--from` or `--to` date, `YYYY-MM-DD`.
pub fn iso_date(text: &str) -> std::result::Result<chrono::NaiveDate, String> {
    crate::market::file::parse_iso_date(text)
        .ok_or_else(|| format!("`{text}` is not a date in the form YYYY-MM-DD"))
}

/// `, decisions traded N days late` for a lag of N days, nothing for none: for titles.
pub fn lag_label(days: usize) -> String {
    match days {
        0 => String::new(),
        1 => ", decisions traded 1 day late".into(),
        n => format!(", decisions traded {n} days late"),
    }
}

/// `, risk-free rate 2%, financing rate 4%` for the rates that are not 0; nothing for none.
pub fn rates_label(risk_free_rate: f64, financing_rate: f64) -> String {
    [("risk-free", risk_free_rate), ("financing", financing_rate)]
        .into_iter()
        .filter(|(_, rate)| *rate != 0.0)
        .map(|(name, rate)| format!(", {name} rate {}%", rate_percent(rate)))
        .collect()
}

/// An annual rate in percent, to a hundredth of a percent (a basis point).
pub fn rate_percent(rate: f64) -> f64 {
    (rate * 10_000.0).round() / 100.0
}

/// Refuses an output path (of option `flag`) that cannot be written as a `.extension` file:
/// another extension, a folder, or a parent folder that does not exist.
pub(super) fn check_output(path: &Path, flag: &str, extension: &str) -> Result<()> {
    let refuse = |why: String| Err(Error::Argument(format!("{flag} {}: {why}", path.display())));
    if !path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case(extension))
    {
        return refuse(format!("expected a file name ending in .{extension}"));
    }
    if path.is_dir() {
        return refuse("is a folder; expected a file name".into());
    }
    match path.parent().filter(|p| !p.as_os_str().is_empty()) {
        Some(parent) if !parent.is_dir() => {
            refuse(format!("the folder {} does not exist", parent.display()))
        }
        _ => Ok(()),
    }
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Train(args) => train::run(args),
        Command::Eval(args) => eval::run(args),
        Command::Act(args) => act::run(args),
        Command::Export(args) => export::run(args),
        Command::Render(args) => render::run(args),
        Command::Replay(args) => replay::run(args),
        Command::Resume(args) => resume::run(args),
        Command::Backtest(args) => backtest::run(args),
        Command::WalkForward(args) => walk_forward::run(args),
        Command::Bench(args) => bench::run(args),
    }
}
