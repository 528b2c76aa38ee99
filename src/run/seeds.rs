//! Many seeds in one command: the same config trained once per seed, the seeds run
//! concurrently over the machine's cores ([`train_seeds`]), each in a run folder of its own,
//! then scored and summarised. One path serves both games: a [`SeedGame`] says how its seed
//! trains, resumes and is scored, and what the summary shows. A Pendulum seed is scored by one
//! long deterministic evaluation of its latest and of its best-evaluated weights on the same
//! start states ([`pendulum`]); a trading seed by a backtest over its training dates
//! (`crate::backtest::seeds`).

use super::drive::stop_requested;
use super::drive::TrainingOutcome;
use super::folder::{create_run_folder, FolderLock, RunFolder};
use super::pipeline::RunFiles;
use crate::cluster;
use crate::config::Config;
use crate::error::{Error, Result};
use crate::stats::Sample;
use serde::{de::DeserializeOwned, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

pub mod pendulum;
mod progress;

pub use pendulum::{FinalEvaluation, PendulumSeeds, SeedResult};
pub use progress::{
    resumed_outcome, resumed_wall_seconds, seed_progress, with_limits_of, write_seed_result,
    HasDir, SeedProgress, SeedsGame, SeedsRecord, SEEDS_RECORD, SEED_RESULT,
};

/// A game whose seeds a `--seeds` command trains and summarises: how one seed trains and
/// resumes, how a trained seed is scored, and what the summary shows of the scores.
pub trait SeedGame: Sync {
    /// A seed's score, written into its folder ([`SEED_RESULT`]) and read back by a resume of
    /// the `--seeds` folder.
    type Result: Send + Serialize + DeserializeOwned + HasDir;
    /// The game's name in the summary's title.
    const NAME: &'static str;

    /// Trains `config` (the seed's) into the fresh run folder `dir`.
    fn train(&self, config: &Config, dir: &Path) -> Result<TrainingOutcome>;

    /// Resumes the run in `dir`, its saved config changed by `edit_config`.
    fn resume(
        &self,
        dir: &Path,
        edit_config: impl FnOnce(Config) -> Result<Config>,
    ) -> Result<RunFiles>;

    /// The score of the seed `seed` (its `config`), trained into `dir` to `outcome` in
    /// `wall_seconds`.
    fn score(
        &self,
        config: &Config,
        seed: u64,
        dir: &Path,
        outcome: &TrainingOutcome,
        wall_seconds: f64,
    ) -> Result<Self::Result>;

    /// What the progress bar says of a finished seed.
    fn progress_message(result: &Self::Result) -> String;

    /// `seeds.csv`: one row per seed.
    fn csv(results: &[Self::Result]) -> String;

    /// `seeds.md`: the table of `seeds.csv` for people, and the summary over seeds.
    fn markdown(results: &[Self::Result], title: &str) -> String;

    /// The seed's learning curve in `seeds.png`: (steps, value).
    fn curve(result: &Self::Result) -> &[(u64, f64)];

    /// What the curves of seeds trained with `config` show, the y axis of `seeds.png`.
    fn curve_axis(config: &Config) -> String;
}

/// Trains one seed of `config` into `root/seedN` and scores it.
pub fn train_seed<G: SeedGame>(
    game: &G,
    config: &Config,
    seed: u64,
    root: &Path,
) -> Result<G::Result> {
    let config = config.changed(&format!("seed {seed}"), |c| c.run.seed = seed)?;
    let folder = seed_folder(root, seed, false)?;
    let start = Instant::now();
    let outcome = game.train(&config, &folder.dir)?;
    let wall_seconds = start.elapsed().as_secs_f64();
    scored(game, &config, seed, &folder.dir, &outcome, wall_seconds)
}

/// Finishes one seed of `config` in the `--seeds` folder `root`, as [`train_seed`] would
/// have: a finished seed is kept, a resumable one resumed (to the limits of `config`) and
/// scored, and one without a resume point trained afresh.
pub fn finish_seed<G: SeedGame>(
    game: &G,
    config: &Config,
    seed: u64,
    root: &Path,
) -> Result<G::Result> {
    match seed_progress(root, seed)? {
        SeedProgress::Finished(result) => return Ok(result),
        SeedProgress::Unstarted => {
            // Whatever a seed stopped before its first checkpoint wrote is trained again.
            drop(seed_folder(root, seed, true)?);
            return train_seed(game, config, seed, root);
        }
        SeedProgress::Resumable => {}
    }
    let dir = seed_dir(root, seed);
    let start = Instant::now();
    let to_limits = |saved: Config| Ok(with_limits_of(saved, config));
    let outcome = resumed_outcome(&dir, || game.resume(&dir, to_limits))?;
    let wall_seconds = resumed_wall_seconds(&outcome, start.elapsed().as_secs_f64());
    // The only writer again, for the scoring and the result.
    let _lock = FolderLock::take(&dir)?;
    let config = config.changed(&format!("seed {seed}"), |c| c.run.seed = seed)?;
    scored(game, &config, seed, &dir, &outcome, wall_seconds)
}

/// The score of a seed trained into `dir` to `outcome`, written into `dir`
/// ([`SEED_RESULT`]); an interrupted seed is [`Error::Interrupted`].
fn scored<G: SeedGame>(
    game: &G,
    config: &Config,
    seed: u64,
    dir: &Path,
    outcome: &TrainingOutcome,
    wall_seconds: f64,
) -> Result<G::Result> {
    if outcome.interrupted {
        return Err(Error::Interrupted);
    }
    let result = game.score(config, seed, dir, outcome, wall_seconds)?;
    write_seed_result(dir, &result)?;
    Ok(result)
}

/// What became of the seeds of [`train_seeds`], each seed's result an `R`.
#[derive(Debug)]
pub struct SeedsOutcome<R> {
    /// The seeds that trained to the end and were evaluated, in the order they were given.
    pub done: Vec<R>,
    /// The seeds that failed, with their error (an interrupted seed's is
    /// [`Error::Interrupted`]: its folder can be resumed).
    pub failed: Vec<(u64, Error)>,
    /// The seeds never started, because a stop was requested.
    pub not_started: Vec<u64>,
}

/// Runs `run_seed` once for each of `seeds`, `threads` seeds at a time. `on_done` sees each
/// seed's result as it finishes (from the thread that ran it). A seed that fails does not
/// stop the others; a requested stop (Ctrl-C) stops the running seeds after their checkpoint
/// and starts no more.
///
/// Under `mpirun` the seeds are shared out over the ranks (rank `r` of `K` trains the seeds
/// `r`, `r + K`, ... of the list, each seed on this process alone), and rank 0's outcome
/// holds every rank's results, in the order of `seeds`; the other ranks' hold their own
/// failures only.
pub fn train_seeds<R: Send + Serialize + DeserializeOwned>(
    seeds: &[u64],
    threads: usize,
    run_seed: impl Fn(u64) -> Result<R> + Sync,
    on_done: impl Fn(&R) + Sync,
) -> SeedsOutcome<R> {
    let world = cluster::world();
    let (rank, ranks) = (world.rank(), world.size());
    let mine: Vec<u64> = seeds.iter().copied().skip(rank).step_by(ranks).collect();
    let run_alone = |seed| cluster::alone(|| run_seed(seed));
    let (mut done, failed, not_started) = train_seeds_here(&mine, threads, run_alone, on_done);
    if world.is_distributed() {
        let json = serde_json::to_vec(&done).expect("seed results serialise");
        let gathered = world.gather(&json);
        done = Vec::new();
        for bytes in &gathered {
            let theirs: Vec<(u64, R)> = serde_json::from_slice(bytes).expect("seed results parse");
            done.extend(theirs);
        }
        done.sort_by_key(|(seed, _)| seeds.iter().position(|s| s == seed));
    }
    SeedsOutcome {
        done: done.into_iter().map(|(_, r)| r).collect(),
        failed,
        not_started,
    }
}

/// The results of [`train_seeds`] on this process: each finished seed with its result, the
/// failed seeds with their errors, and the seeds never started.
type LocalOutcome<R> = (Vec<(u64, R)>, Vec<(u64, Error)>, Vec<u64>);

/// [`train_seeds`] on this process.
fn train_seeds_here<R: Send>(
    seeds: &[u64],
    threads: usize,
    run_seed: impl Fn(u64) -> Result<R> + Sync,
    on_done: impl Fn(&R) + Sync,
) -> LocalOutcome<R> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<R>>>> =
        Mutex::new((0..seeds.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..threads.clamp(1, seeds.len().max(1)) {
            scope.spawn(|| loop {
                if stop_requested() {
                    return;
                }
                let i = next.fetch_add(1, Ordering::SeqCst);
                let Some(&seed) = seeds.get(i) else {
                    return;
                };
                let result = run_seed(seed);
                if let Ok(done) = &result {
                    on_done(done);
                }
                results.lock().unwrap_or_else(|e| e.into_inner())[i] = Some(result);
            });
        }
    });
    let results = results.into_inner().unwrap_or_else(|e| e.into_inner());
    let (mut done, mut failed, mut not_started) = (Vec::new(), Vec::new(), Vec::new());
    for (result, &seed) in results.into_iter().zip(seeds) {
        match result {
            Some(Ok(r)) => done.push((seed, r)),
            Some(Err(e)) => failed.push((seed, e)),
            None => not_started.push(seed),
        }
    }
    (done, failed, not_started)
}

/// The run folder of `seed` under `root`: `root/seedN`.
pub fn seed_dir(root: &Path, seed: u64) -> PathBuf {
    root.join(format!("seed{seed}"))
}

/// The run folder of `seed` under `root`, created and locked (so that no `a2c resume` writes
/// it while this process trains it): `root/seedN`, which must be new or empty, or with
/// `replace`, may hold a run's files, which are removed first.
pub fn seed_folder(root: &Path, seed: u64, replace: bool) -> Result<RunFolder> {
    let dir = seed_dir(root, seed);
    if dir.is_file() {
        return Err(Error::Argument(format!(
            "{}: is a file, where the run folder of seed {seed} must go; move it away or choose another --out",
            dir.display()
        )));
    }
    create_run_folder(Some(&dir), "", replace)
}

/// Reads a list of seeds: `A-B` (both included), `A,B,C`, or a mix (`0-4,9`). A bad item is
/// named, with the form expected.
pub fn parse_seeds(text: &str) -> std::result::Result<Vec<u64>, String> {
    let mut seeds = Vec::new();
    for part in text.split(',').map(str::trim) {
        let not_seeds = || {
            format!(
                "`{part}`: seeds are whole numbers from 0 to {} (2^63-1), given as `3`, `0-4` or `0,2,5`",
                i64::MAX
            )
        };
        let number = |s: &str| {
            s.trim()
                .parse::<u64>()
                .ok()
                .filter(|&n| n <= i64::MAX as u64)
                .ok_or_else(not_seeds)
        };
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b) = (number(a)?, number(b)?);
                if a > b {
                    return Err(format!("`{part}`: the first seed is above the last"));
                }
                if b - a >= 10_000 {
                    return Err(format!("`{part}`: at most 10000 seeds"));
                }
                seeds.extend(a..=b);
            }
            None => seeds.push(number(part)?),
        }
    }
    let mut sorted = seeds.clone();
    sorted.sort_unstable();
    if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
        return Err(format!("seed {} is listed twice", w[0]));
    }
    if seeds.len() > 10_000 {
        return Err("at most 10000 seeds".into());
    }
    Ok(seeds)
}

/// `seeds` in the form `--seeds` reads, runs of consecutive seeds as ranges: `0-3,7,9-10`.
pub fn seed_list_text(seeds: &[u64]) -> String {
    let mut runs: Vec<(u64, u64)> = Vec::new();
    for &seed in seeds {
        match runs.last_mut() {
            Some((_, last)) if last.checked_add(1) == Some(seed) => *last = seed,
            _ => runs.push((seed, seed)),
        }
    }
    let run_text = |&(first, last): &(u64, u64)| match first == last {
        true => first.to_string(),
        false => format!("{first}-{last}"),
    };
    runs.iter().map(run_text).collect::<Vec<_>>().join(",")
}

/// One line: the mean over seeds of one figure per seed (`(seed, value)`), its standard
/// error across seeds, and the worst (lowest) seed, with `decimals` decimals.
pub fn summary_line(what: &str, values: &[(u64, f64)], decimals: usize) -> String {
    let Some(&(worst_seed, worst)) = values.iter().min_by(|a, b| a.1.total_cmp(&b.1)) else {
        return String::new();
    };
    let means: Vec<f64> = values.iter().map(|v| v.1).collect();
    let summary = Sample::of(&means);
    let error = summary.standard_error().map_or(String::new(), |se| {
        format!(" +- {se:.decimals$} (standard error across seeds)")
    });
    format!(
        "{what}: mean over {} seeds {:.decimals$}{error}; worst seed {worst_seed}: {worst:.decimals$}\n",
        values.len(),
        summary.mean
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_lists_read_ranges_and_lists() {
        assert_eq!(parse_seeds("0-3").unwrap(), vec![0, 1, 2, 3]);
        assert_eq!(parse_seeds("5").unwrap(), vec![5]);
        assert_eq!(parse_seeds("0-2, 9").unwrap(), vec![0, 1, 2, 9]);
        assert!(parse_seeds("3-1").unwrap_err().contains("above"));
        assert!(parse_seeds("1,1").unwrap_err().contains("twice"));
        assert!(parse_seeds("a").unwrap_err().contains("`a`"));
        assert!(parse_seeds("0-20000").unwrap_err().contains("10000"));
        // The same range as `--seed` (TOML integers).
        assert!(parse_seeds("9223372036854775807").is_ok());
        assert!(parse_seeds("9223372036854775808").is_err());
    }

    #[test]
    fn a_bad_seed_is_named_with_the_form_expected() {
        let expected = "seeds are whole numbers from 0 to 9223372036854775807 (2^63-1), given as `3`, `0-4` or `0,2,5`";
        assert_eq!(parse_seeds("-1").unwrap_err(), format!("`-1`: {expected}"));
        assert_eq!(
            parse_seeds("0,3-").unwrap_err(),
            format!("`3-`: {expected}")
        );
        assert_eq!(parse_seeds("0, x").unwrap_err(), format!("`x`: {expected}"));
    }

    #[test]
    fn seed_lists_are_written_as_ranges() {
        assert_eq!(seed_list_text(&[0, 1, 2, 3, 7, 9, 10]), "0-3,7,9-10");
        assert_eq!(seed_list_text(&[5]), "5");
        assert_eq!(seed_list_text(&[]), "");
        assert_eq!(
            parse_seeds(&seed_list_text(&[2, 3, 4, 8])).unwrap(),
            [2, 3, 4, 8]
        );
    }
}
