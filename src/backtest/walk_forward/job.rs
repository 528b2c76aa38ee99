//! One run of a walk-forward: trained on its fold's training period (or reused from an
//! earlier command), its kept checkpoints backtested on the validation period, the best one
//! chosen and backtested on the test period. A finished run's folder holds [`JOB_FILE`], the
//! record that lets a later command reuse it.

use super::plan::{Plan, Variant};
use super::{select_by_validation, Fold, FoldMarkets};
use crate::backtest::{backtest, AgentPolicy, AllocationPolicy, BacktestResult, Metrics};
use crate::config::{Config, GameKind};
use crate::env::portfolio::LOOKBACK;
use crate::error::{Error, Result};
use crate::files::write_atomic;
use crate::market::Market;
use crate::run::folder::{create_run_folder, kept_checkpoint_dir, FolderLock, KEPT_CHECKPOINTS};
use crate::run::trading;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The file a finished training run of a walk-forward keeps in its folder.
pub const JOB_FILE: &str = "walk_forward.json";

/// What a job record's scores hold besides the metrics: a record whose scores lack them (one
/// written by an earlier version) is scored again, without training again.
const SCORES_HOLD: &str = "with activity";

/// A kept checkpoint and its validation metrics.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CandidateScore {
    /// Its training step.
    pub steps: u64,
    /// Its backtest on the validation period.
    pub validation: Metrics,
}

/// One training run of a walk-forward, with its selection and its test.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct JobResult {
    /// The fold's index.
    pub fold: usize,
    /// The variant's index.
    pub variant: usize,
    /// The seed.
    pub seed: u64,
    /// The run folder.
    pub dir: PathBuf,
    /// Seconds it trained.
    pub wall_seconds: f64,
    /// Whether this command found it trained and scored already (and reused it).
    #[serde(default)]
    pub reused: bool,
    /// Every kept checkpoint, by step.
    pub candidates: Vec<CandidateScore>,
    /// The index of the chosen one in `candidates`.
    pub chosen: usize,
    /// The chosen checkpoint's folder.
    pub chosen_dir: PathBuf,
    /// The chosen checkpoint on the validation period.
    pub validation: BacktestResult,
    /// The chosen checkpoint on the test period.
    pub test: BacktestResult,
}

/// What a finished run's [`JOB_FILE`] holds.
#[derive(Debug, Serialize, Deserialize)]
struct JobRecord {
    /// The config the run trained with, as TOML.
    config: String,
    /// The fold.
    fold: Fold,
    /// The prices it trained on ([`Market::fingerprint`]).
    prices: String,
    /// What its scores were computed with: the scoring rules (their debug form) and the
    /// fingerprints of the validation and test prices.
    scoring: String,
    /// The scores.
    result: JobResult,
}

impl JobRecord {
    /// Whether the run trained with `config`: the record's TOML read back as a config (so a
    /// record written before configs named their game, or with its keys in another order,
    /// still matches).
    fn config_is(&self, config: &Config) -> bool {
        Config::from_stored_toml(&self.config, GameKind::Trading).is_ok_and(|c| c == *config)
    }
}

/// The folder of a run: `OUT/fold-TEST/VARIANT/seedN`.
pub fn job_dir(plan: &Plan, fold: &Fold, variant: &Variant, seed: u64) -> PathBuf {
    plan.out
        .join(format!("fold-{}", fold.name()))
        .join(&variant.name)
        .join(format!("seed{seed}"))
}

/// The config of a run: the variant's, with the seed, the fold's training dates, and its
/// checkpoints kept.
fn job_config(fold: &Fold, variant: &Variant, seed: u64) -> Result<Config> {
    let origin = format!(
        "seed {seed}, training {} to {}",
        fold.train.from, fold.train.to
    );
    variant
        .config
        .changed(&origin, |c| {
            c.run.seed = seed;
            c.run.keep_checkpoints = true;
        })?
        .changed_trading(&origin, |t| {
            t.data_from = fold.train.from.to_string();
            t.data_to = Some(fold.train.to.to_string());
        })
}

/// Trains (or reuses) one run, then selects and tests its checkpoint.
pub(super) fn run_job(
    plan: &Plan,
    scored: &FoldMarkets,
    fold_index: usize,
    variant_index: usize,
    seed: u64,
) -> Result<JobResult> {
    let fold = &plan.folds[fold_index];
    let variant = &plan.variants[variant_index];
    let dir = job_dir(plan, fold, variant, seed);
    let config = job_config(fold, variant, seed)?;
    let loaded = trading::load_market(&plan.data, &config)?;
    let steps = expected_steps(&config, &loaded.market);
    let every = steps.div_ceil(plan.candidates.max(1) as u64).max(1);
    let config = config.changed(&format!("a checkpoint every {every} steps"), |c| {
        c.run.checkpoint_every_steps = every
    })?;
    // What the scores depend on besides the weights: the rules, the prices of the periods,
    // and what the scores hold.
    let scoring = format!(
        "{:?}; validation {}; test {}; {SCORES_HOLD}",
        plan.settings,
        scored.validation.fingerprint(),
        scored.test.fingerprint()
    );
    let prices = loaded.market.fingerprint();
    let record_path = dir.join(JOB_FILE);
    let earlier = read_record(&record_path)
        .filter(|r| r.fold == *fold && r.config_is(&config) && r.prices == prices);
    // The run's folder stays locked from its training to its record: no `a2c resume` or
    // other command writes it while its checkpoints are scored.
    let (wall_seconds, _folder) = match earlier {
        Some(r) if r.scoring == scoring => {
            // The run's place in this plan, which may list other folds or variants.
            let chosen_dir = kept_checkpoint_dir(&dir, r.result.candidates[r.result.chosen].steps);
            return Ok(JobResult {
                fold: fold_index,
                variant: variant_index,
                seed,
                dir,
                chosen_dir,
                reused: true,
                ..r.result
            });
        }
        Some(r) => (r.result.wall_seconds, FolderLock::take(&dir)?),
        None => {
            let game = trading::prepare_game(&config, loaded.market)?;
            let folder = create_run_folder(Some(&dir), "", true)?;
            let start = Instant::now();
            let run = trading::train_trade(&config, &plan.data, game, &folder.dir, |_| {}, |_| {})?;
            if run.outcome.interrupted {
                return Err(Error::Interrupted);
            }
            let lock = folder
                .lock
                .expect("a walk-forward runs on one process, which holds its folders");
            (start.elapsed().as_secs_f64(), lock)
        }
    };
    let result = score_job(
        plan,
        scored,
        fold_index,
        variant_index,
        seed,
        &dir,
        wall_seconds,
    )?;
    let record = JobRecord {
        config: config.to_toml(),
        fold: *fold,
        prices,
        scoring,
        result: result.clone(),
    };
    let json = serde_json::to_string(&record).expect("a job record serialises");
    write_atomic(&record_path, json.as_bytes())?;
    Ok(result)
}

/// The record of an earlier run in this folder, if there is a readable one.
fn read_record(path: &Path) -> Option<JobRecord> {
    let text = std::fs::read(path).ok()?;
    serde_json::from_slice(&text).ok()
}

/// About how many steps a run of `config` on `market` takes: its step limit, or its episodes
/// times the episode's length, whichever comes first.
fn expected_steps(config: &Config, market: &Market) -> u64 {
    let windows = market.n_days().saturating_sub(LOOKBACK + 1) as u64;
    let episode = windows.min(config.run.max_episode_steps as u64).max(1);
    let by_episodes = episode.saturating_mul(config.run.max_episodes as u64);
    match config.run.max_steps {
        0 => by_episodes,
        limit => limit.min(by_episodes),
    }
}

/// Backtests every kept checkpoint of the run in `dir` on the fold's validation period,
/// chooses the best, and backtests it on the test period.
fn score_job(
    plan: &Plan,
    scored: &FoldMarkets,
    fold_index: usize,
    variant_index: usize,
    seed: u64,
    dir: &Path,
    wall_seconds: f64,
) -> Result<JobResult> {
    let kept = kept_checkpoints(dir)?;
    let mut agents = kept
        .iter()
        .map(|(steps, path)| {
            Ok(AgentPolicy::new(
                trading::load(path)?,
                &format!("step {steps}"),
            ))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut candidates: Vec<&mut dyn AllocationPolicy> = agents
        .iter_mut()
        .map(|a| a as &mut dyn AllocationPolicy)
        .collect();
    let (chosen, results) =
        select_by_validation(&mut candidates, &scored.validation, &plan.settings)?;
    let name = format!("{} seed {seed}", plan.variants[variant_index].name);
    let mut test_result = backtest(&scored.test, &mut agents[chosen], &plan.settings, |_, _| {})?;
    test_result.name = name.clone();
    let mut validation_result = results[chosen].clone();
    validation_result.name = name;
    Ok(JobResult {
        fold: fold_index,
        variant: variant_index,
        seed,
        dir: dir.to_path_buf(),
        wall_seconds,
        reused: false,
        candidates: kept
            .iter()
            .zip(&results)
            .map(|((steps, _), r)| CandidateScore {
                steps: *steps,
                validation: r.metrics,
            })
            .collect(),
        chosen,
        chosen_dir: kept[chosen].1.clone(),
        validation: validation_result,
        test: test_result,
    })
}

/// The kept checkpoints of the run in `dir` (`checkpoints/step-N`), by step.
fn kept_checkpoints(dir: &Path) -> Result<Vec<(u64, PathBuf)>> {
    let folder = dir.join(KEPT_CHECKPOINTS);
    let entries = std::fs::read_dir(&folder).map_err(|e| Error::io(&folder, e))?;
    let mut kept: Vec<(u64, PathBuf)> = entries
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let steps = name.strip_prefix("step-")?.parse().ok()?;
            Some((steps, e.path()))
        })
        .collect();
    kept.sort();
    if kept.is_empty() {
        return Err(Error::bad_file(
            &folder,
            "holds no kept checkpoint (step-N folder)",
        ));
    }
    Ok(kept)
}
