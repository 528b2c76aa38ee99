//! `a2c train pendulum --seeds A-B`: one run per seed, concurrently, and their summary.

use crate::config::Config;
use crate::error::Result;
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
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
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
    let results = train_seeds(config, seeds, &root, threads, FINAL_EVALUATION, |r| {
        bar.inc(1);
        bar.set_message(format!("seed {}: eval {:.1}", r.seed, r.latest.mean_return));
    });
    bar.finish_and_clear();
    let results = results?;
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
    Ok(())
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
