//! `a2c train pendulum --seeds A-B`: one run per seed, concurrently, and their summary.

use crate::config::Config;
use crate::error::{Error, Result};
use crate::files::write_atomic;
use crate::report::plot::seed_curves;
use crate::run::folder;
use crate::run::seeds::{seeds_csv, seeds_markdown, train_seeds, FinalEvaluation, SeedResult};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::Path;

/// The final evaluation of every seed: `a2c eval`'s defaults.
const FINAL_EVALUATION: FinalEvaluation = FinalEvaluation {
    episodes: 1000,
    seed: 1000,
};

/// Trains `config` once per seed into a fresh folder (`out`, or `runs/pendulum-PRESET-seeds`)
/// and writes and prints the summary.
pub fn train(config: &Config, preset: &str, seeds: &[u64], out: Option<&Path>) -> Result<()> {
    let root = folder::create_run_folder(out, &format!("pendulum-{preset}-seeds"))?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = cores.min(seeds.len()).max(1);
    let bar = ProgressBar::new(seeds.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} seeds, {elapsed}  {msg}")
            .expect("a valid template"),
    );
    println!(
        "{} seeds of preset {preset}, {threads} at a time, into {}",
        seeds.len(),
        root.display()
    );
    let outcome = train_seeds(config, seeds, &root, threads, FINAL_EVALUATION, |r| {
        bar.inc(1);
        bar.set_message(format!("seed {}: eval {:.1}", r.seed, r.latest.mean_return));
    });
    bar.finish_and_clear();
    let results = outcome.done;
    if results.is_empty() {
        return finish(outcome.failed, &outcome.not_started, &root, seeds.len(), 0);
    }
    let title = format!("Pendulum, preset {preset}, {} seeds", results.len());
    let markdown = seeds_markdown(&results, &title);
    write_atomic(&root.join("seeds.csv"), seeds_csv(&results).as_bytes())?;
    write_atomic(&root.join("seeds.md"), markdown.as_bytes())?;
    let curves: Vec<Vec<(u64, f64)>> = results.iter().map(|r| r.curve.clone()).collect();
    let plotted = curves.iter().all(|c| !c.is_empty());
    if plotted {
        seed_curves(&curves, &title, &root.join("seeds.png"))?;
    }
    print!("{markdown}");
    println!(
        "wrote {}/{{seeds.csv, seeds.md{}}} and one run folder per seed",
        root.display(),
        if plotted { ", seeds.png" } else { "" }
    );
    print_eval_command(&results);
    finish(
        outcome.failed,
        &outcome.not_started,
        &root,
        seeds.len(),
        results.len(),
    )
}

/// Reports the seeds that did not finish; an interrupted or unstarted seed makes the command
/// [`Error::Interrupted`], a failed one an error naming it.
fn finish(
    failed: Vec<(u64, Error)>,
    not_started: &[u64],
    root: &Path,
    seeds: usize,
    summarised: usize,
) -> Result<()> {
    let mut interrupted = !not_started.is_empty();
    for (seed, e) in &failed {
        match e {
            Error::Interrupted => {
                interrupted = true;
                eprintln!(
                    "seed {seed}: interrupted; `a2c resume {}` continues it",
                    root.join(format!("seed{seed}")).display()
                );
            }
            e => eprintln!("seed {seed} failed: {e}"),
        }
    }
    if !not_started.is_empty() {
        eprintln!("not started (stopped): seeds {not_started:?}");
    }
    if summarised < seeds {
        eprintln!("the summary covers {summarised} of the {seeds} seeds");
    }
    if interrupted {
        return Err(Error::Interrupted);
    }
    // The first failure is the command's error (the others were listed above).
    match failed.into_iter().next() {
        Some((_, e)) => Err(e),
        None => Ok(()),
    }
}

/// How to check one seed's figure by hand.
fn print_eval_command(results: &[SeedResult]) {
    if let Some(first) = results.first() {
        println!(
            "each eval is `a2c eval {}` ({} episodes, seed {}; add --best for the best-checkpoint column)",
            first.dir.display(),
            FINAL_EVALUATION.episodes,
            FINAL_EVALUATION.seed
        );
    }
}
