//! The Pendulum's seeds: each scored by one long deterministic evaluation of its latest and of
//! its best-evaluated weights on the same start states, so that the seeds can be compared and
//! summarised.

use super::{summary_line, HasDir, SeedGame};
use crate::config::Config;
use crate::env::EnvSpec;
use crate::error::Result;
use crate::records::{csv_text, Plain, Seconds};
use crate::run::checkpoint::{self, BEST};
use crate::run::drive::{Event, TrainingOutcome};
use crate::run::eval::{EvalEnvs, EvalSummary};
use crate::run::pendulum::{self, train_pendulum};
use crate::run::pipeline::RunFiles;
use serde::Serialize;
use std::path::{Path, PathBuf};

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

impl HasDir for SeedResult {
    fn set_dir(&mut self, dir: PathBuf) {
        self.dir = dir;
    }
}

/// The Pendulum as a [`SeedGame`]: each seed's latest and best-evaluated weights evaluated as
/// `evaluation` says.
#[derive(Debug, Clone, Copy)]
pub struct PendulumSeeds {
    /// The final evaluations.
    pub evaluation: FinalEvaluation,
}

impl SeedGame for PendulumSeeds {
    type Result = SeedResult;
    const NAME: &'static str = "Pendulum";

    fn train(&self, config: &Config, dir: &Path) -> Result<TrainingOutcome> {
        let run = train_pendulum(config, dir, |_: Event<'_>| {}, |_| {})?;
        Ok(run.outcome)
    }

    fn resume(&self, dir: &Path, edit: impl FnOnce(Config) -> Result<Config>) -> Result<RunFiles> {
        pendulum::resume_pendulum(dir, edit, |_: Event<'_>| {})
    }

    fn score(
        &self,
        config: &Config,
        seed: u64,
        dir: &Path,
        outcome: &TrainingOutcome,
        wall_seconds: f64,
    ) -> Result<SeedResult> {
        let spec = EnvSpec::pendulum_from(config)?;
        let mut envs = EvalEnvs::new(|| spec.make(), self.evaluation.episodes);
        let mut final_evaluation = |metadata: &Path| -> Result<EvalSummary> {
            let ckpt = pendulum::load(metadata)?;
            envs.evaluate(&ckpt.model, self.evaluation.episodes, self.evaluation.seed)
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
        Ok(result)
    }

    fn progress_message(result: &SeedResult) -> String {
        format!(
            "seed {}: eval {:.1}",
            result.seed, result.latest.mean_return
        )
    }

    fn csv(results: &[SeedResult]) -> String {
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

    fn markdown(results: &[SeedResult], title: &str) -> String {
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

    fn curve(result: &SeedResult) -> &[(u64, f64)] {
        &result.curve
    }

    fn curve_axis(_config: &Config) -> String {
        "deterministic eval: mean return".into()
    }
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
        let csv = PendulumSeeds::csv(&results);
        assert!(csv
            .lines()
            .nth(1)
            .unwrap()
            .starts_with("0,100,1.000,2,-150,"));
        let md = PendulumSeeds::markdown(&results, "t");
        assert!(
            md.contains("| 1 | 100 | 1.0 | -200.0 +- 10.0 | - |"),
            "{md}"
        );
    }
}
