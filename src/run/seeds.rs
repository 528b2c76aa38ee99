//! Many seeds in one command: the same config trained once per seed, the seeds run
//! concurrently over the machine's cores ([`train_seeds`]), each in a run folder of its own.
//! A Pendulum seed is scored at the end by one long deterministic evaluation of its latest
//! and of its best-evaluated weights on the same start states, so that the seeds can be
//! compared and summarised (the trading agent's seeds are judged by a backtest, in
//! `crate::backtest::seeds`).

use super::checkpoint::{self, BEST};
use super::drive::TrainingOutcome;
use super::drive::{stop_requested, Event};
use super::eval::{EvalEnvs, EvalSummary};
use super::folder::{create_run_folder, FolderLock, RunFolder};
use super::pendulum::{self, train_pendulum};
use crate::cluster;
use crate::config::Config;
use crate::env::EnvSpec;
use crate::error::{Error, Result};
use crate::records::{csv_text, Plain, Seconds};
use crate::stats::Sample;
use serde::{de::DeserializeOwned, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

mod progress;

pub use progress::{
    resumed_outcome, resumed_wall_seconds, seed_progress, with_limits_of, write_seed_result,
    HasDir, SeedProgress, SeedsGame, SeedsRecord, SEEDS_RECORD, SEED_RESULT,
};

/// How the seeds' final evaluations are made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FinalEvaluation {
    /// Episodes of each final evaluation.
    pub episodes: usize,
    /// Seed of its first reset (the `a2c eval` default, 1000, differs from every training
    /// seed's evaluation start states).
    pub seed: u64,
}

/// One Pendulum seed's run and its final evaluations.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct SeedResult {
    /// The seed.
    pub seed: u64,
    /// Its run folder.
    pub dir: PathBuf,
    /// Environment steps it trained.
    pub steps: u64,
    /// Seconds it trained (its final evaluations excluded).
    pub wall_seconds: f64,
    /// The latest weights, evaluated.
    pub latest: EvalSummary,
    /// The best-evaluated weights, evaluated, where the run evaluates during training.
    pub best: Option<EvalSummary>,
    /// The run's evaluations during training: (steps, mean return).
    pub curve: Vec<(u64, f64)>,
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

impl HasDir for SeedResult {
    fn set_dir(&mut self, dir: PathBuf) {
        self.dir = dir;
    }
}

/// Trains one seed of the Pendulum `config` into `root/seedN` and evaluates its latest and
/// best-evaluated weights as `evaluation` says.
pub fn train_pendulum_seed(
    config: &Config,
    seed: u64,
    root: &Path,
    evaluation: FinalEvaluation,
) -> Result<SeedResult> {
    let config = config.changed(&format!("seed {seed}"), |c| c.run.seed = seed)?;
    let folder = seed_folder(root, seed, false)?;
    let start = Instant::now();
    let run = train_pendulum(&config, &folder.dir, |_: Event<'_>| {}, |_| {})?;
    let wall_seconds = start.elapsed().as_secs_f64();
    score_pendulum_seed(
        &config,
        seed,
        &folder.dir,
        &run.outcome,
        wall_seconds,
        evaluation,
    )
}

/// Finishes one seed of the Pendulum `config` in the `--seeds` folder `root`, as
/// [`train_pendulum_seed`] would have: a finished seed is kept, a resumable one resumed (to
/// the limits of `config`) and scored, and one without a resume point trained afresh.
pub fn finish_pendulum_seed(
    config: &Config,
    seed: u64,
    root: &Path,
    evaluation: FinalEvaluation,
) -> Result<SeedResult> {
    match seed_progress(root, seed)? {
        SeedProgress::Finished(result) => return Ok(result),
        SeedProgress::Unstarted => {
            // Whatever a seed stopped before its first checkpoint wrote is trained again.
            drop(seed_folder(root, seed, true)?);
            return train_pendulum_seed(config, seed, root, evaluation);
        }
        SeedProgress::Resumable => {}
    }
    let dir = seed_dir(root, seed);
    let start = Instant::now();
    let outcome = resumed_outcome(&dir, || {
        let edit = |saved: Config| Ok(with_limits_of(saved, config));
        pendulum::resume_pendulum(&dir, edit, |_: Event<'_>| {})
    })?;
    let wall_seconds = resumed_wall_seconds(&outcome, start.elapsed().as_secs_f64());
    // The only writer again, for the final evaluations and the result.
    let _lock = FolderLock::take(&dir)?;
    let config = config.changed(&format!("seed {seed}"), |c| c.run.seed = seed)?;
    score_pendulum_seed(&config, seed, &dir, &outcome, wall_seconds, evaluation)
}

/// The result of the Pendulum seed `seed` (its `config`), trained into `dir` to `outcome` in
/// `wall_seconds`: its latest and best-evaluated weights evaluated as `evaluation` says, and
/// written into `dir` ([`SEED_RESULT`]). An interrupted seed is [`Error::Interrupted`].
fn score_pendulum_seed(
    config: &Config,
    seed: u64,
    dir: &Path,
    outcome: &TrainingOutcome,
    wall_seconds: f64,
    evaluation: FinalEvaluation,
) -> Result<SeedResult> {
    if outcome.interrupted {
        return Err(Error::Interrupted);
    }
    let spec = EnvSpec::pendulum_from(config)?;
    let mut envs = EvalEnvs::new(|| spec.make(), evaluation.episodes);
    let mut final_evaluation = |metadata: &Path| -> Result<EvalSummary> {
        let ckpt = pendulum::load(metadata)?;
        envs.evaluate(&ckpt.model, evaluation.episodes, evaluation.seed)
    };
    let latest = final_evaluation(&dir.join(checkpoint::METADATA_FILE))?;
    let best_path = dir.join(BEST.metadata);
    let best = if best_path.exists() {
        Some(final_evaluation(&best_path)?)
    } else {
        None
    };
    let board = &outcome.scoreboard;
    let result = SeedResult {
        seed,
        dir: dir.to_path_buf(),
        steps: outcome.steps,
        wall_seconds,
        latest,
        best,
        curve: board
            .evals
            .iter()
            .map(|e| (e.steps, e.mean_return))
            .collect(),
    };
    write_seed_result(dir, &result)?;
    Ok(result)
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

/// One row of `seeds.csv`.
#[derive(Serialize, Default)]
struct SeedRow {
    seed: u64,
    steps: u64,
    wall_seconds: Seconds,
    eval_episodes: usize,
    eval_mean: Plain,
    eval_standard_error: Option<Plain>,
    best_eval_mean: Option<Plain>,
    best_eval_standard_error: Option<Plain>,
}

/// `seeds.csv`: one row per seed.
pub fn seeds_csv(results: &[SeedResult]) -> String {
    csv_text(results.iter().map(|r| SeedRow {
        seed: r.seed,
        steps: r.steps,
        wall_seconds: Seconds(r.wall_seconds),
        eval_episodes: r.latest.episodes,
        eval_mean: Plain(r.latest.mean_return),
        eval_standard_error: r.latest.standard_error.map(Plain),
        best_eval_mean: r.best.as_ref().map(|b| Plain(b.mean_return)),
        best_eval_standard_error: r.best.as_ref().and_then(|b| b.standard_error).map(Plain),
    }))
}

/// `seeds.md`: the table of `seeds.csv` for people, and the summary over seeds.
pub fn seeds_markdown(results: &[SeedResult], title: &str) -> String {
    let episodes = results.first().map_or(0, |r| r.latest.episodes);
    let mut out = format!(
        "# {title}\n\n| seed | steps | wall s | eval mean +- s.e. ({episodes} ep.) | best-checkpoint eval mean +- s.e. |\n|---:|---:|---:|---:|---:|\n"
    );
    let cell = |s: &EvalSummary| match s.standard_error {
        Some(se) => format!("{:.1} +- {se:.1}", s.mean_return),
        None => format!("{:.1}", s.mean_return),
    };
    for r in results {
        out.push_str(&format!(
            "| {} | {} | {:.1} | {} | {} |\n",
            r.seed,
            r.steps,
            r.wall_seconds,
            cell(&r.latest),
            r.best.as_ref().map_or("-".into(), cell)
        ));
    }
    out.push('\n');
    let latest = mean_returns(results, |r| Some(&r.latest));
    out.push_str(&summary_line("latest weights", &latest, 1));
    if results.iter().all(|r| r.best.is_some()) {
        let best = mean_returns(results, |r| r.best.as_ref());
        out.push_str(&summary_line("best-evaluated weights", &best, 1));
    }
    out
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

/// The mean returns that `pick` finds in `results`, by seed.
fn mean_returns(
    results: &[SeedResult],
    pick: impl Fn(&SeedResult) -> Option<&EvalSummary>,
) -> Vec<(u64, f64)> {
    results
        .iter()
        .filter_map(|r| pick(r).map(|s| (r.seed, s.mean_return)))
        .collect()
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

    fn result(seed: u64, latest: f64) -> SeedResult {
        SeedResult {
            seed,
            dir: PathBuf::from(format!("seed{seed}")),
            steps: 100,
            wall_seconds: 1.0,
            latest: EvalSummary::from_returns(vec![latest - 10.0, latest + 10.0]),
            best: None,
            curve: vec![],
        }
    }

    #[test]
    fn the_summary_gives_the_mean_its_standard_error_and_the_worst_seed() {
        // Means -150, -200, -250: mean -200, sample std 50, standard error 50 / sqrt(3).
        let results = [result(0, -150.0), result(1, -200.0), result(2, -250.0)];
        let line = summary_line("latest", &mean_returns(&results, |r| Some(&r.latest)), 1);
        let se = 50.0 / 3f64.sqrt();
        assert_eq!(
            line,
            format!("latest: mean over 3 seeds -200.0 +- {se:.1} (standard error across seeds); worst seed 2: -250.0\n")
        );
        let csv = seeds_csv(&results);
        assert!(csv
            .lines()
            .nth(1)
            .unwrap()
            .starts_with("0,100,1.000,2,-150,"));
        let md = seeds_markdown(&results, "t");
        assert!(
            md.contains("| 1 | 100 | 1.0 | -200.0 +- 10.0 | - |"),
            "{md}"
        );
    }
}
