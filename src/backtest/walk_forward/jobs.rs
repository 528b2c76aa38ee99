//! The work of a walk-forward evaluation: for every fold, variant and seed, a training run
//! on the fold's training period that keeps its checkpoints; the checkpoint with the best
//! validation Sharpe ratio; that checkpoint's test backtest; then, for every fold and
//! variant, the ensemble of the seeds' chosen checkpoints; the baselines; and the variant
//! chosen on validation.
//!
//! Each training run's folder is `OUT/fold-TEST/VARIANT/seedN`, and when its run and scores
//! are done it holds `walk_forward.json` (the config it trained with, its fold, and the
//! scores). A command run again with the same settings reuses the runs that finished (an
//! interrupted walk-forward loses only the runs it was training, which train again from the
//! start); a run whose config or training prices differ trains again, and one whose scoring
//! rules or validation and test prices differ is scored again without training.

use super::{scoring_market, select_by_validation, Fold};
use crate::backtest::{
    backtest, AgentPolicy, AllocationPolicy, BacktestResult, BacktestSettings, Baseline,
    EnsemblePolicy, Metrics,
};
use crate::cluster;
use crate::config::Config;
use crate::env::portfolio::LOOKBACK;
use crate::error::{Error, Result};
use crate::files::write_atomic;
use crate::market::{DataSource, DateRange, LoadOptions, Market};
use crate::run::folder::{create_run_folder, kept_checkpoint_dir, KEPT_CHECKPOINTS};
use crate::run::seeds::train_seeds;
use crate::run::trading;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The file a finished training run of a walk-forward keeps in its folder.
pub const JOB_FILE: &str = "walk_forward.json";

/// One way of training the agent: a preset with its settings.
#[derive(Debug, Clone)]
pub struct Variant {
    /// Its name in tables: the preset's, with `+residual` for a residual twin.
    pub name: String,
    /// The settings (the seed and the dates are set per run).
    pub config: Config,
}

impl Variant {
    /// The residual twin of this variant, named `NAME+residual`: its actions are tilts away
    /// from equal weight (`allocation = { residual = { max_tilt } }`), and its reward is the
    /// day's log growth in excess of equal weight's (`reward = "excess_log_return"`, net of
    /// the variant's costs). Equal weight's day does not depend on the action, so the
    /// excess reward has the same best policy as the log return, with the market's common
    /// swings taken out of the reward the critic has to predict.
    pub fn residual_twin(&self, max_tilt: f64) -> Result<Variant> {
        let config = self
            .config
            .apply_override(&format!(
                "allocation={{ residual = {{ max_tilt = {max_tilt:?} }} }}"
            ))?
            .apply_override("reward=\"excess_log_return\"")?;
        Ok(Variant {
            name: format!("{}+residual", self.name),
            config,
        })
    }
}

/// Everything a walk-forward evaluation is asked to do.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The folds, checked by [`super::check_folds`].
    pub folds: Vec<Fold>,
    /// The variants, each trained in every fold with every seed.
    pub variants: Vec<Variant>,
    /// The seeds.
    pub seeds: Vec<u64>,
    /// The prices.
    pub data: DataSource,
    /// The folder of the runs and the reports.
    pub out: PathBuf,
    /// About how many checkpoints each run keeps for the selection (the last is always one).
    pub candidates: usize,
    /// Runs trained at once.
    pub threads: usize,
    /// How validation and test periods are traded and scored (the costs).
    pub settings: BacktestSettings,
}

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

/// A policy judged on one fold's validation and test periods.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Judged {
    /// On the validation period.
    pub validation: BacktestResult,
    /// On the test period.
    pub test: BacktestResult,
}

/// Everything a walk-forward evaluation found.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The plan's folds.
    pub folds: Vec<Fold>,
    /// The variants' names.
    pub variants: Vec<String>,
    /// The seeds.
    pub seeds: Vec<u64>,
    /// Every run, fold by fold, then variant by variant, then seed by seed.
    pub jobs: Vec<JobResult>,
    /// For each fold, each variant's ensemble of its seeds' chosen checkpoints.
    pub ensembles: Vec<Vec<Judged>>,
    /// For each fold, equal weight and buy and hold.
    pub baselines: Vec<[Judged; 2]>,
    /// For each fold, the variant whose ensemble had the best validation Sharpe ratio.
    pub selected: Vec<usize>,
}

impl Outcome {
    /// The run of `fold`, `variant` and the `seed_index`-th seed.
    pub fn job(&self, fold: usize, variant: usize, seed_index: usize) -> &JobResult {
        let (v, s) = (self.variants.len(), self.seeds.len());
        &self.jobs[(fold * v + variant) * s + seed_index]
    }
}

/// Progress a walk-forward reports.
pub enum Progress<'a> {
    /// A run is trained (or reused) and scored.
    Job(&'a JobResult),
    /// The ensembles and baselines are being scored.
    Ensembles,
}

/// Carries out `plan`: trains (or reuses) every run, `plan.threads` at a time, selects,
/// tests, builds the ensembles and the baselines. A stop request (Ctrl-C) stops the running
/// runs after their checkpoint and starts no more: the command is [`Error::Interrupted`], and
/// running it again continues. Refused under `mpirun`: it runs on one process.
pub fn run(plan: &Plan, on_progress: impl Fn(Progress<'_>) + Sync) -> Result<Outcome> {
    if cluster::world().is_distributed() {
        return Err(Error::Argument(
            "a walk-forward runs on one process (it trains --jobs runs at a time); run it \
             without mpirun"
                .into(),
        ));
    }
    let market = load_all(plan)?;
    // Periods the data cannot train or score are refused before hours of training, not after.
    let first_day = market.dates()[0];
    for fold in &plan.folds {
        if first_day > fold.train.from + chrono::Days::new(14) {
            return Err(Error::Argument(format!(
                "fold {}: the data starts on {first_day}, after the first day of its training \
                 period ({}); choose later folds or fewer --train-years",
                fold.name(),
                fold.train.from
            )));
        }
        for (name, period) in [("validation", &fold.validation), ("test", &fold.test)] {
            scoring_market(&market, period).map_err(|e| {
                Error::Argument(format!("fold {}, {name} period: {e}", fold.name()))
            })?;
        }
    }
    let (f, v, s) = (plan.folds.len(), plan.variants.len(), plan.seeds.len());
    let ids: Vec<u64> = (0..(f * v * s) as u64).collect();
    let outcome = train_seeds(
        &ids,
        plan.threads,
        |id| {
            let id = id as usize;
            let (fold, rest) = (id / (v * s), id % (v * s));
            let (variant, seed_index) = (rest / s, rest % s);
            run_job(plan, &market, fold, variant, plan.seeds[seed_index])
        },
        |result| on_progress(Progress::Job(result)),
    );
    let interrupted = !outcome.not_started.is_empty()
        || outcome
            .failed
            .iter()
            .any(|(_, e)| matches!(e, Error::Interrupted));
    if interrupted {
        return Err(Error::Interrupted);
    }
    for (id, e) in &outcome.failed {
        eprintln!("run {} failed: {e}", describe_job(plan, *id as usize));
    }
    if let Some((_, e)) = outcome.failed.into_iter().next() {
        return Err(e);
    }
    let jobs = outcome.done;
    on_progress(Progress::Ensembles);
    let mut ensembles = Vec::with_capacity(f);
    let mut baselines = Vec::with_capacity(f);
    let mut selected = Vec::with_capacity(f);
    for (k, fold) in plan.folds.iter().enumerate() {
        let validation = scoring_market(&market, &fold.validation)?;
        let test = scoring_market(&market, &fold.test)?;
        // A fresh policy for each period: a policy may keep state (buy and hold does).
        let judge = |make: &dyn Fn() -> Result<Box<dyn AllocationPolicy>>| -> Result<Judged> {
            Ok(Judged {
                validation: backtest(&validation, make()?.as_mut(), &plan.settings, |_, _| {})?,
                test: backtest(&test, make()?.as_mut(), &plan.settings, |_, _| {})?,
            })
        };
        let mut of_fold = Vec::with_capacity(v);
        for (j, variant) in plan.variants.iter().enumerate() {
            let members: Vec<&JobResult> = (0..s).map(|i| &jobs[(k * v + j) * s + i]).collect();
            let ensemble = || -> Result<Box<dyn AllocationPolicy>> {
                let labels: Vec<String> = members
                    .iter()
                    .map(|m| m.chosen_dir.display().to_string())
                    .collect();
                let agents = members
                    .iter()
                    .map(|m| {
                        Ok(AgentPolicy::new(
                            trading::load(&m.chosen_dir)?,
                            &variant.name,
                        ))
                    })
                    .collect::<Result<Vec<_>>>()?;
                let name = format!("{} ensemble", variant.name);
                Ok(Box::new(EnsemblePolicy::new(&name, agents, &labels)?))
            };
            of_fold.push(judge(&ensemble)?);
        }
        let best = (0..v)
            .max_by(|a, b| {
                let sharpe = |i: usize| super::ranking_sharpe(&of_fold[i].validation.metrics);
                sharpe(*a).total_cmp(&sharpe(*b)).then(b.cmp(a))
            })
            .expect("at least one variant");
        selected.push(best);
        ensembles.push(of_fold);
        baselines.push([
            judge(&|| Ok(Baseline::EqualWeight.policy()))?,
            judge(&|| Ok(Baseline::BuyAndHold.policy()))?,
        ]);
    }
    Ok(Outcome {
        folds: plan.folds.clone(),
        variants: plan.variants.iter().map(|v| v.name.clone()).collect(),
        seeds: plan.seeds.clone(),
        jobs,
        ensembles,
        baselines,
        selected,
    })
}

/// "fold 2021, a2c+residual, seed 3" for the run with index `id`.
fn describe_job(plan: &Plan, id: usize) -> String {
    let (v, s) = (plan.variants.len(), plan.seeds.len());
    let (fold, rest) = (id / (v * s), id % (v * s));
    format!(
        "fold {}, {}, seed {}",
        plan.folds[fold].name(),
        plan.variants[rest / s].name,
        plan.seeds[rest % s]
    )
}

/// The prices of every period of the plan (from the first training day to the last test
/// day), on which the validation and test periods are cut.
fn load_all(plan: &Plan) -> Result<Market> {
    let from = plan.folds.iter().map(|f| f.train.from).min();
    let to = plan.folds.iter().map(|f| f.test.to).max();
    let options = LoadOptions {
        range: DateRange { from, to },
        ..LoadOptions::default()
    };
    Ok(plan.data.load(&options)?.market)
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
    let config = variant
        .config
        .apply_override(&format!("seed={seed}"))?
        .apply_override(&format!("data_from=\"{}\"", fold.train.from))?
        .apply_override(&format!("data_to=\"{}\"", fold.train.to))?
        .apply_override("keep_checkpoints=true")?;
    Ok(config)
}

/// Trains (or reuses) one run, then selects and tests its checkpoint.
fn run_job(
    plan: &Plan,
    market: &Market,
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
    let config = config.apply_override(&format!("checkpoint_every_steps={every}"))?;
    // What the scores depend on besides the weights: the rules, and the prices of the periods.
    let scoring = format!(
        "{:?}; validation {}; test {}",
        plan.settings,
        scoring_market(market, &fold.validation)?.fingerprint(),
        scoring_market(market, &fold.test)?.fingerprint()
    );
    let prices = loaded.market.fingerprint();
    let record_path = dir.join(JOB_FILE);
    let earlier = read_record(&record_path)
        .filter(|r| r.fold == *fold && r.config == config.to_toml() && r.prices == prices);
    let wall_seconds = match earlier {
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
        Some(r) => r.result.wall_seconds,
        None => {
            let game = trading::prepare_game(&config, loaded.market)?;
            let folder = create_run_folder(Some(&dir), "", true)?;
            let start = Instant::now();
            let run = trading::train_trade(&config, &plan.data, game, &folder.dir, |_| {}, |_| {})?;
            if run.outcome.interrupted {
                return Err(Error::Interrupted);
            }
            start.elapsed().as_secs_f64()
        }
    };
    let result = score_job(
        plan,
        market,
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
    let episode = windows.min(config.max_episode_steps as u64).max(1);
    let by_episodes = episode.saturating_mul(config.max_episodes as u64);
    match config.max_steps {
        0 => by_episodes,
        limit => limit.min(by_episodes),
    }
}

/// Backtests every kept checkpoint of the run in `dir` on the fold's validation period,
/// chooses the best, and backtests it on the test period.
fn score_job(
    plan: &Plan,
    market: &Market,
    fold_index: usize,
    variant_index: usize,
    seed: u64,
    dir: &Path,
    wall_seconds: f64,
) -> Result<JobResult> {
    let fold = &plan.folds[fold_index];
    let kept = kept_checkpoints(dir)?;
    let validation = scoring_market(market, &fold.validation)?;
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
    let (chosen, results) = select_by_validation(&mut candidates, &validation, &plan.settings)?;
    let test = scoring_market(market, &fold.test)?;
    let name = format!("{} seed {seed}", plan.variants[variant_index].name);
    let mut test_result = backtest(&test, &mut agents[chosen], &plan.settings, |_, _| {})?;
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
