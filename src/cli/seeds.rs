//! `a2c train pendulum --seeds A-B` and `a2c train trade --seeds A-B`: one run per seed,
//! concurrently, and their summary.

use super::train_trade::OutOfSample;
use crate::backtest::seeds::{TradeSeedResult, TradingSeeds};
use crate::cluster;
use crate::config::Config;
use crate::error::{Error, Result};
use crate::files::write_atomic;
use crate::market::{DataSource, Market};
use crate::report::plot::seed_curves;
use crate::run::folder::{self, FolderLock};
use crate::run::seeds::{
    finish_seed, seed_dir, seed_list_text, train_seed, train_seeds, FinalEvaluation, PendulumSeeds,
    SeedGame, SeedResult, SeedsGame, SeedsOutcome, SeedsRecord, SEEDS_RECORD, SEED_RESULT,
};
use crate::run::trading;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::Path;

/// The final evaluation of every seed: `a2c eval`'s defaults.
const FINAL_EVALUATION: FinalEvaluation = FinalEvaluation {
    episodes: 1000,
    seed: 1000,
};

/// Trains `config` once per seed into a fresh folder (`out`, or `runs/pendulum-PRESET-seeds`)
/// and writes and prints the summary.
pub fn train(
    config: &Config,
    preset: &str,
    seeds: &[u64],
    out: Option<&Path>,
    overwrite: bool,
) -> Result<()> {
    // Until the summary is written, a stop request lets the running seeds checkpoint and the
    // finished ones be summarised.
    let _training = crate::run::Training::begin();
    let folder = folder::create_run_folder(out, &format!("pendulum-{preset}-seeds"), overwrite)?;
    let record = SeedsRecord {
        game: SeedsGame::Pendulum,
        preset: preset.to_string(),
        seeds: seeds.to_vec(),
        config: config.clone(),
        data: None,
    };
    write_record(&folder.dir, &record)?;
    pendulum_seeds(&record, &folder.dir, Start::Fresh)
}

/// Trains the trading `config` once per seed on the prices of `data` into a fresh folder
/// (`out`, or `runs/trade-PRESET-seeds`), backtests each seed over its training dates, and
/// writes and prints the summary.
pub fn train_trade(
    config: &Config,
    preset: &str,
    seeds: &[u64],
    data: &DataSource,
    out: Option<&Path>,
    overwrite: bool,
) -> Result<()> {
    // The data is read, and the settings checked, once, before any folder is made.
    let market = trading::load_market(data, config)?.market;
    trading::prepare_game(config, market.clone())?;
    let _training = crate::run::Training::begin();
    let folder = folder::create_run_folder(out, &format!("trade-{preset}-seeds"), overwrite)?;
    let record = SeedsRecord {
        game: SeedsGame::Trade,
        preset: preset.to_string(),
        seeds: seeds.to_vec(),
        config: config.clone(),
        data: Some(data.label()),
    };
    write_record(&folder.dir, &record)?;
    trade_seeds(&record, data, &market, &folder.dir, Start::Fresh)
}

/// Whether the seeds of a `--seeds` folder start from scratch or continue what an earlier
/// command left.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Start {
    /// Every seed trains from scratch (the folder is new or emptied).
    Fresh,
    /// The finished seeds are kept, the stopped ones resumed, the others trained.
    Continue,
}

/// Finishes the `--seeds` folder `root` that an earlier `a2c train --seeds` left unfinished:
/// its finished seeds are kept, those with a resume point resumed, the others trained, and the
/// summary written, as the uninterrupted command would have.
pub fn resume(root: &Path) -> Result<()> {
    let record = SeedsRecord::read(root)?;
    let summarised = root.join("seeds.csv").is_file()
        && record
            .seeds
            .iter()
            .all(|&seed| seed_dir(root, seed).join(SEED_RESULT).is_file());
    if summarised {
        return Err(Error::NothingToDo(format!(
            "{}: every seed of this --seeds folder is finished and summarised (seeds.csv); train a new folder to go further",
            root.display()
        )));
    }
    let _training = crate::run::Training::begin();
    // The only writer of the folder, as the command that made it was.
    let _lock = match cluster::world().is_root() {
        true => Some(FolderLock::take(root)?),
        false => None,
    };
    match record.game {
        SeedsGame::Pendulum => pendulum_seeds(&record, root, Start::Continue),
        SeedsGame::Trade => {
            let label = record.data.clone().ok_or_else(|| {
                Error::bad_file(
                    &root.join(SEEDS_RECORD),
                    "names no data source for its trading seeds; it was edited, so the seeds cannot be resumed",
                )
            })?;
            let data = DataSource::from_label(&label);
            let market = trading::load_market(&data, &record.config)?.market;
            trading::prepare_game(&record.config, market.clone())?;
            trade_seeds(&record, &data, &market, root, Start::Continue)
        }
    }
}

/// Writes the record of the `--seeds` command into its folder `root` (rank 0 alone).
fn write_record(root: &Path, record: &SeedsRecord) -> Result<()> {
    match cluster::world().is_root() {
        true => record.write(root),
        false => Ok(()),
    }
}

/// Trains (or with [`Start::Continue`], finishes) the Pendulum seeds of `record` in `root`,
/// and writes and prints the summary.
fn pendulum_seeds(record: &SeedsRecord, root: &Path, start: Start) -> Result<()> {
    let game = PendulumSeeds {
        evaluation: FINAL_EVALUATION,
    };
    game_seeds(&game, record, root, start, print_eval_command)
}

/// Trains (or with [`Start::Continue`], finishes) the trading seeds of `record` in `root` on
/// `market` (the prices of `data` over the record's dates), and writes and prints the summary.
fn trade_seeds(
    record: &SeedsRecord,
    data: &DataSource,
    market: &Market,
    root: &Path,
    start: Start,
) -> Result<()> {
    let game = TradingSeeds { data, market };
    game_seeds(&game, record, root, start, |results| {
        print_out_of_sample_advice(results, data, &record.config)
    })
}

/// Trains (or with [`Start::Continue`], finishes) the seeds of `record` in `root`, each a
/// seed of `game`, writes and prints the summary, and then `advise`s on the results.
fn game_seeds<G: SeedGame>(
    game: &G,
    record: &SeedsRecord,
    root: &Path,
    start: Start,
    advise: impl FnOnce(&[G::Result]),
) -> Result<()> {
    let SeedsRecord {
        preset,
        seeds,
        config,
        ..
    } = record;
    let outcome = run_seeds(
        preset,
        seeds,
        root,
        |seed| match start {
            Start::Fresh => train_seed(game, config, seed, root),
            Start::Continue => finish_seed(game, config, seed, root),
        },
        G::progress_message,
    );
    let results = outcome.done;
    let summary = match results.is_empty() {
        true => Ok(()),
        false => {
            let title = format!("{}, preset {preset}, {} seeds", G::NAME, results.len());
            let markdown = G::markdown(&results, &title);
            let curves: Vec<Vec<(u64, f64)>> =
                results.iter().map(|r| G::curve(r).to_vec()).collect();
            let axis = G::curve_axis(config);
            write_summary(root, &G::csv(&results), &markdown, &curves, &title, &axis)
                .map(|()| advise(&results))
        }
    };
    finish(
        outcome.failed,
        &outcome.not_started,
        root,
        seeds.len(),
        results.len(),
        summary,
    )
}

/// How to judge the trading seeds (trained with `config` on `data`) out of sample: a
/// backtest of the dates after training, where the data goes on after them.
fn print_out_of_sample_advice(results: &[TradeSeedResult], data: &DataSource, config: &Config) {
    let Some(first) = results.first() else {
        return;
    };
    let Ok(trading) = config.trading() else {
        return;
    };
    match OutOfSample::of(data, trading) {
        OutOfSample::From(day) => crate::say!(
            "judge them out of sample, on the dates after training: `a2c backtest {} --from {day} --cost-bps 10`",
            first.dir.display()
        ),
        none => crate::say!("{none}"),
    }
}

/// Runs `run_seed` for every seed, as many at a time as the machine has cores (under
/// `mpirun`, the seeds are shared out over the ranks, and the cores over the ranks on one
/// machine), under a progress bar that shows `message` of each finished seed.
fn run_seeds<R: Send + serde::Serialize + serde::de::DeserializeOwned>(
    preset: &str,
    seeds: &[u64],
    root: &Path,
    run_seed: impl Fn(u64) -> Result<R> + Sync,
    message: impl Fn(&R) -> String + Sync,
) -> SeedsOutcome<R> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = (cores / cluster::ranks_on_this_machine()).clamp(1, seeds.len().max(1));
    let bar = ProgressBar::new(seeds.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} seeds, {elapsed}  {msg}")
            .expect("a valid template"),
    );
    let world = cluster::world();
    let ranks = match world.size() {
        1 => String::new(),
        k => format!(" on each of {k} MPI processes"),
    };
    crate::say!(
        "{} seeds of preset {preset}, {threads} at a time{ranks}, into {}",
        seeds.len(),
        root.display()
    );
    // Rank 0 makes (or empties) the folder; the others make their seed folders in it after.
    world.broadcast(&mut Vec::new());
    let outcome = train_seeds(seeds, threads, run_seed, |r| {
        bar.inc(1);
        bar.set_message(message(r));
    });
    bar.finish_and_clear();
    outcome
}

/// Writes `seeds.csv`, `seeds.md` and (where every seed has a curve) `seeds.png` into `root`,
/// and prints the table.
fn write_summary(
    root: &Path,
    csv: &str,
    markdown: &str,
    curves: &[Vec<(u64, f64)>],
    title: &str,
    axis: &str,
) -> Result<()> {
    write_atomic(&root.join("seeds.csv"), csv.as_bytes())?;
    write_atomic(&root.join("seeds.md"), markdown.as_bytes())?;
    let plotted = curves.iter().all(|c| !c.is_empty());
    if plotted {
        seed_curves(curves, title, axis, &root.join("seeds.png"))?;
    }
    crate::say_part!("{markdown}");
    crate::say!(
        "wrote {}/{{seeds.csv, seeds.md{}}} and one run folder per seed",
        root.display(),
        if plotted { ", seeds.png" } else { "" }
    );
    Ok(())
}

/// Seeds whose failure [`finish`] prints in full; the rest are counted.
const FAILURES_SHOWN: usize = 5;

/// Reports the seeds that did not finish, and the summary's failure (`summary`) if it could
/// not be written. An interrupted or unstarted seed makes the command [`Error::Interrupted`];
/// failed seeds an error that counts them (exit status 2 when every failure is the user's
/// input, else 1), each seed's own error printed before it.
fn finish(
    failed: Vec<(u64, Error)>,
    not_started: &[u64],
    root: &Path,
    seeds: usize,
    summarised: usize,
    summary: Result<()>,
) -> Result<()> {
    let (interrupted, failed): (Vec<_>, Vec<_>) = failed
        .into_iter()
        .partition(|(_, e)| matches!(e, Error::Interrupted));
    for (seed, e) in failed.iter().take(FAILURES_SHOWN) {
        eprintln!("seed {seed} failed: {e}");
    }
    if failed.len() > FAILURES_SHOWN {
        eprintln!(
            "... and {} more seeds failed (seeds {})",
            failed.len() - FAILURES_SHOWN,
            seed_list_text(
                &failed[FAILURES_SHOWN..]
                    .iter()
                    .map(|f| f.0)
                    .collect::<Vec<_>>()
            )
        );
    }
    let interrupted: Vec<u64> = interrupted.into_iter().map(|(seed, _)| seed).collect();
    if !interrupted.is_empty() {
        eprintln!(
            "interrupted (each with a resume point): seeds {}",
            seed_list_text(&interrupted)
        );
    }
    if !not_started.is_empty() {
        eprintln!(
            "not started (stopped): seeds {}",
            seed_list_text(not_started)
        );
    }
    if summarised < seeds && cluster::world().is_root() {
        eprintln!("the summary covers {summarised} of the {seeds} seeds");
    }
    let unfinished = !interrupted.is_empty() || !not_started.is_empty() || !failed.is_empty();
    if unfinished && cluster::world().is_root() {
        eprintln!(
            "`a2c resume {}` finishes the unfinished seeds and the summary",
            root.display()
        );
    }
    if failed.is_empty() {
        summary?;
    } else if let Err(e) = summary {
        eprintln!("the summary was not written: {e}");
    }
    if !interrupted.is_empty() || !not_started.is_empty() {
        return Err(Error::Interrupted);
    }
    if failed.is_empty() {
        return Ok(());
    }
    let listed = match failed.len() {
        1 => "its error is above".to_string(),
        n if n <= FAILURES_SHOWN => "their errors are above".to_string(),
        _ => format!("the first {FAILURES_SHOWN} errors are above"),
    };
    let message = format!("{} of the {seeds} seeds failed ({listed})", failed.len());
    match failed.iter().all(|(_, e)| e.is_bad_input()) {
        true => Err(Error::Argument(format!("{}: {message}", root.display()))),
        false => Err(Error::io(root, std::io::Error::other(message))),
    }
}

/// How to check one seed's figure by hand.
fn print_eval_command(results: &[SeedResult]) {
    if let Some(first) = results.first() {
        crate::say!(
            "each eval is `a2c eval {}` ({} episodes, seed {}; add --best for the best-checkpoint column)",
            first.dir.display(),
            FINAL_EVALUATION.episodes,
            FINAL_EVALUATION.seed
        );
    }
}
