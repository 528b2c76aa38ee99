//! `a2c walk-forward`: train the trading agent fold by fold, choose its checkpoint (and the
//! variant) on validation years, score the choice on the next untouched year, and report the
//! test years stitched together against equal weight and buy and hold.

use super::train::{parse_seed_list, SeedList};
use super::{lag_days, lag_label, rate_percent};
use crate::backtest::walk_forward::jobs::{self, Progress};
use crate::backtest::walk_forward::plan::{Plan, Variant};
use crate::backtest::walk_forward::{read_folds, report, yearly_folds, Fold};
use crate::backtest::BacktestSettings;
use crate::config::Config;
use crate::error::{Error, Result};
use crate::market::trading::TradingRules;
use crate::market::DataSource;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

/// The arguments of `a2c walk-forward`.
#[derive(Debug, Clone, clap::Args)]
#[command(after_help = "Examples:\n  \
    a2c walk-forward --preset a2c --seeds 0-4\n  \
    a2c walk-forward --preset book --preset a2c --preset ppo --residual --seeds 0-4 \\\n      \
    --first-test 2020 --last-test 2022 --out runs/walk-forward\n  \
    a2c walk-forward --preset book --preset a2c --preset a2c+residual --folds folds.csv\n\n\
    The fold of test year Y trains on the --train-years years before its --validation-years\n\
    validation years, which end the year before Y. Each run keeps about --candidates\n\
    checkpoints; the one with the best Sharpe ratio net of costs on the validation years is\n\
    scored on year Y. The seeds' chosen checkpoints also play as an ensemble (the average of\n\
    their mean actions), and with several variants the one whose ensemble did best on\n\
    validation is the fold's choice. A folds file has the header\n\
    train_from,train_to,validation_from,validation_to,test_from,test_to. Running the command\n\
    again with the same settings reuses the runs it finished.")]
pub struct WalkForwardArgs {
    /// A trading preset to train (book, a2c, a3c, ppo, overlay or managed; repeatable), or `NAME+residual` for
    /// that preset's residual twin alone (see --residual). Default: a2c.
    #[arg(long = "preset", value_name = "NAME")]
    pub presets: Vec<String>,
    /// Also train each preset's residual twin: actions are tilts away from equal weight
    /// (`allocation = { residual = { max_tilt } }`) and the reward is the day's log growth in
    /// excess of equal weight's (`reward = "excess_log_return"`).
    #[arg(long)]
    pub residual: bool,
    /// The residual twins' largest tilt, as a multiple of the equal share 1/N, in (0, 100]
    /// (default: 1, weights from none to twice the equal share).
    #[arg(long, value_name = "X")]
    pub max_tilt: Option<f64>,
    /// Replace one setting of every variant, e.g. `--set max_steps=10000` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// The seeds, e.g. `0-4` or `0,3,7`.
    #[arg(long, value_name = "SEEDS", default_value = "0-4", value_parser = parse_seed_list)]
    pub seeds: SeedList,
    /// The first test year (the default, with --last-test's, gives 13 folds).
    #[arg(long, value_name = "YEAR", default_value_t = 2010)]
    pub first_test: i32,
    /// The last test year: the final test period.
    #[arg(long, value_name = "YEAR", default_value_t = 2022)]
    pub last_test: i32,
    /// Years of training in each fold (a window that rolls forward).
    #[arg(long, value_name = "N", default_value_t = 8)]
    pub train_years: u32,
    /// Years of validation in each fold, after the training years.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub validation_years: u32,
    /// Read the folds from a CSV file instead (see below).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["first_test", "last_test", "train_years", "validation_years"])]
    pub folds: Option<PathBuf>,
    /// About how many checkpoints each run keeps to choose from (evenly over its steps), 1 to
    /// 100.
    #[arg(long, value_name = "N", default_value_t = 5, value_parser = candidates)]
    pub candidates: usize,
    /// The gross-exposure limit `sum |w|` of every variant (before --set) and of the
    /// validation and test backtests, baselines included: a number above 0, or `none` for
    /// each preset's own (the book's has none).
    #[arg(long, value_name = "LIMIT", default_value = "1", value_parser = exposure_limit)]
    pub max_gross_exposure: ExposureLimit,
    /// The annual rate cash earns, in training (before --set) and in the validation and test
    /// backtests (0.02 is 2%); every Sharpe ratio of the report is in excess of it.
    #[arg(long, value_name = "RATE", default_value_t = 0.0)]
    pub risk_free_rate: f64,
    /// The annual rate paid on the gross exposure above 1, in training (before --set) and in
    /// the validation and test backtests.
    #[arg(long, value_name = "RATE", default_value_t = 0.0)]
    pub financing_rate: f64,
    /// Costs of the validation and test backtests, in basis points of the value traded.
    #[arg(long, value_name = "BPS", default_value_t = 10.0)]
    pub cost_bps: f64,
    /// Trade each decision this many trading days late in the validation and test
    /// backtests (a robustness check: 1 means the weights decided at a close are traded at
    /// the next one).
    #[arg(long, value_name = "DAYS", default_value_t = 0, value_parser = lag_days)]
    pub lag: usize,
    /// Also score the chosen policies' test periods at 0, 10, 25 and 50 bps (the choices
    /// stay those made at --cost-bps), in a table of the report.
    #[arg(long)]
    pub cost_sweep: bool,
    /// The folder of daily price files (default: the bundled 20 S&P 500 stocks).
    #[arg(long, value_name = "DIR")]
    pub data: Option<PathBuf>,
    /// The folder of the runs and the reports.
    #[arg(long, value_name = "DIR", default_value = "runs/walk-forward")]
    pub out: PathBuf,
    /// Runs trained at once (default: the machine's cores).
    #[arg(long, value_name = "N", value_parser = super::count)]
    pub jobs: Option<usize>,
}

/// The value of `--max-gross-exposure`: a limit, or none (the presets' own).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExposureLimit(pub Option<f64>);

/// Reads `--max-gross-exposure`: a finite number above 0, or `none`.
fn exposure_limit(text: &str) -> std::result::Result<ExposureLimit, String> {
    if text.trim() == "none" {
        return Ok(ExposureLimit(None));
    }
    text.trim()
        .parse::<f64>()
        .ok()
        .filter(|x| x.is_finite() && *x > 0.0)
        .map(|x| ExposureLimit(Some(x)))
        .ok_or_else(|| "expected a number above 0, or `none`".to_string())
}

/// Reads `--candidates`: 1 to 100 (each kept checkpoint is a folder of the run's weights).
fn candidates(text: &str) -> std::result::Result<usize, String> {
    text.parse::<usize>()
        .ok()
        .filter(|n| (1..=100).contains(n))
        .ok_or_else(|| "expected a whole number from 1 to 100".to_string())
}

impl WalkForwardArgs {
    /// The variants: each preset with every `--set`, and its residual twin if asked.
    fn variants(&self) -> Result<Vec<Variant>> {
        let max_tilt = self.max_tilt.unwrap_or(1.0);
        if !(max_tilt > 0.0 && max_tilt <= 100.0) {
            return Err(Error::Argument(format!(
                "--max-tilt {max_tilt}: expected a number in (0, 100]"
            )));
        }
        let presets = match self.presets.is_empty() {
            true => vec!["a2c".to_string()],
            false => self.presets.clone(),
        };
        let mut variants = Vec::new();
        for preset in presets {
            // `NAME+residual` is the residual twin of preset NAME alone.
            let (base, twin_only) = match preset.strip_suffix("+residual") {
                Some(base) => (base, true),
                None => (preset.as_str(), false),
            };
            let (name, config) = Config::load_trade(Some(base), None)?;
            let rates = "--risk-free-rate and --financing-rate";
            let mut config = config.changed_trading(rates, |t| {
                if let ExposureLimit(Some(limit)) = self.max_gross_exposure {
                    t.max_gross_exposure = Some(limit);
                }
                t.risk_free_rate = self.risk_free_rate;
                t.financing_rate = self.financing_rate;
            })?;
            for assignment in &self.overrides {
                config = config.apply_override(assignment)?;
            }
            let variant = Variant { name, config };
            if twin_only {
                variants.push(variant.residual_twin(max_tilt)?);
            } else if self.residual {
                let twin = variant.residual_twin(max_tilt)?;
                variants.push(variant);
                variants.push(twin);
            } else {
                variants.push(variant);
            }
        }
        let residual = variants.iter().any(|v| v.name.ends_with("+residual"));
        if self.max_tilt.is_some() && !residual {
            return Err(Error::Argument(
                "--max-tilt applies to residual variants; add --residual or a NAME+residual preset"
                    .into(),
            ));
        }
        if let Some(twice) = variants
            .iter()
            .enumerate()
            .find(|(i, v)| variants[..*i].iter().any(|u| u.name == v.name))
        {
            return Err(Error::Argument(format!(
                "the variant {} is asked for twice",
                twice.1.name
            )));
        }
        Ok(variants)
    }

    /// The folds: from the file, or rolling a year at a time.
    fn folds(&self) -> Result<Vec<Fold>> {
        match &self.folds {
            Some(path) => read_folds(path),
            None => yearly_folds(
                self.first_test,
                self.last_test,
                self.train_years,
                self.validation_years,
            ),
        }
    }
}

/// The costs of `--cost-sweep`, in basis points.
const COST_SWEEP_BPS: [f64; 4] = [0.0, 10.0, 25.0, 50.0];

/// Runs `a2c walk-forward`.
pub fn run(args: WalkForwardArgs) -> Result<()> {
    let folds = args.folds()?;
    let variants = args.variants()?;
    let rules = TradingRules {
        cost_bps: args.cost_bps,
        max_gross_exposure: args.max_gross_exposure.0,
        risk_free_rate: args.risk_free_rate,
        financing_rate: args.financing_rate,
        ..TradingRules::default()
    };
    rules.validate()?;
    let threads = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    let plan = Plan {
        folds,
        variants,
        seeds: args.seeds.0.clone(),
        data: DataSource::from_option(args.data.clone()),
        out: args.out.clone(),
        candidates: args.candidates,
        threads,
        settings: BacktestSettings {
            trading: rules,
            execution_lag: args.lag,
            ..BacktestSettings::default()
        },
        cost_sweep: match args.cost_sweep {
            true => COST_SWEEP_BPS.to_vec(),
            false => Vec::new(),
        },
    };
    // One writer of the output folder from the first run to the report: a second command on
    // the same --out is refused, not let in between training and scoring.
    crate::run::folder::check_out_folder(&plan.out)?;
    std::fs::create_dir_all(&plan.out).map_err(|e| Error::io(&plan.out, e))?;
    let lock = crate::run::folder::FolderLock::take(&plan.out)?;
    lock.remove_stale_temporaries();
    let names: Vec<&str> = plan.variants.iter().map(|v| v.name.as_str()).collect();
    let runs = plan.folds.len() * plan.variants.len() * plan.seeds.len();
    crate::say!(
        "walk-forward of {} on {}: {} folds (test {} to {}) x {} seeds = {runs} runs, {threads} \
         at a time, into {}",
        names.join(", "),
        plan.data,
        plan.folds.len(),
        plan.folds[0].test.label(),
        plan.folds[plan.folds.len() - 1].test.label(),
        plan.seeds.len(),
        plan.out.display()
    );
    // Until the report is written, a stop request lets the running runs checkpoint.
    let _training = crate::run::Training::begin();
    let bar = ProgressBar::new(runs as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} runs, {elapsed}  {msg}")
            .expect("a valid template"),
    );
    bar.tick();
    let outcome = jobs::run(&plan, |progress| match progress {
        Progress::Job(result) => {
            bar.inc(1);
            let chosen = &result.candidates[result.chosen];
            let line = format!(
                "fold {} {} seed {}: chose step {} ({} kept; validation Sharpe {}), test Sharpe \
                 {} ({:.0} s of training{})",
                plan.folds[result.fold].name(),
                plan.variants[result.variant].name,
                result.seed,
                chosen.steps,
                result.candidates.len(),
                sharpe(chosen.validation.sharpe),
                sharpe(result.test.metrics.sharpe),
                result.wall_seconds,
                if result.reused { ", reused" } else { "" }
            );
            // A hidden bar (output not a terminal) prints nothing of its own.
            match bar.is_hidden() {
                true => crate::say!("{line}"),
                false => bar.println(line),
            }
        }
        Progress::Ensembles => bar.set_message("scoring the ensembles and the baselines"),
    });
    bar.finish_and_clear();
    let outcome = match outcome {
        Err(Error::Interrupted) => {
            eprintln!("stopped; the finished runs are kept: the same command continues from them");
            return Err(Error::Interrupted);
        }
        other => other?,
    };
    let exposure = match args.max_gross_exposure.0 {
        Some(limit) => format!(", gross exposure <= {limit}"),
        None => String::new(),
    };
    let title = format!(
        "Walk-forward on {}, costs {} bps{exposure}, risk-free rate {}%, financing rate {}%{}, \
         seeds {}",
        plan.data,
        args.cost_bps,
        rate_percent(args.risk_free_rate),
        rate_percent(args.financing_rate),
        lag_label(args.lag),
        seeds_label(&plan.seeds)
    );
    let markdown = report::markdown(&outcome, &format!("## {title}"));
    crate::say_part!("{markdown}");
    for path in report::write(&outcome, &title, &plan.out)? {
        crate::say!("wrote {}", path.display());
    }
    Ok(())
}

/// A Sharpe ratio for a progress line.
fn sharpe(value: Option<f64>) -> String {
    value.map_or("n/a".into(), |s| format!("{s:.3}"))
}

/// `0-4` for consecutive seeds, else the list.
fn seeds_label(seeds: &[u64]) -> String {
    let consecutive = seeds.windows(2).all(|w| w[1] == w[0] + 1);
    match (consecutive, seeds.first(), seeds.last()) {
        (true, Some(a), Some(b)) if a != b => format!("{a}-{b}"),
        _ => seeds
            .iter()
            .map(u64::to_string)
            .collect::<Vec<_>>()
            .join(","),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    /// `a2c walk-forward`'s arguments alone.
    #[derive(Parser)]
    struct Command {
        #[command(flatten)]
        args: WalkForwardArgs,
    }

    fn parse(args: &[&str]) -> std::result::Result<WalkForwardArgs, clap::Error> {
        Command::try_parse_from(std::iter::once("walk-forward").chain(args.iter().copied()))
            .map(|c| c.args)
    }

    #[test]
    fn by_default_thirteen_folds_are_judged_at_a_gross_exposure_of_at_most_one() {
        let args = parse(&["--preset", "book", "--residual"]).unwrap();
        let folds = args.folds().unwrap();
        assert_eq!(folds.len(), 13);
        assert_eq!(
            folds[0].test,
            crate::backtest::walk_forward::Period::years(2010, 2010)
        );
        assert_eq!(args.max_gross_exposure, ExposureLimit(Some(1.0)));
        // The book's preset has no limit; the walk-forward gives it and its twin one.
        for variant in args.variants().unwrap() {
            assert_eq!(
                variant.config.trading().unwrap().max_gross_exposure,
                Some(1.0),
                "{}",
                variant.name
            );
        }
        // `none` leaves each preset's own, and --set still has the last word.
        let own = parse(&["--preset", "book", "--max-gross-exposure", "none"]).unwrap();
        assert_eq!(
            own.variants().unwrap()[0]
                .config
                .trading()
                .unwrap()
                .max_gross_exposure,
            None
        );
        let set = parse(&["--preset", "a2c", "--set", "max_gross_exposure=2.0"]).unwrap();
        assert_eq!(
            set.variants().unwrap()[0]
                .config
                .trading()
                .unwrap()
                .max_gross_exposure,
            Some(2.0)
        );
        // The rates reach every variant's training, before --set.
        let rates = parse(&["--risk-free-rate", "0.02", "--financing-rate", "0.04"]).unwrap();
        let config = &rates.variants().unwrap()[0].config;
        let trading = config.trading().unwrap();
        assert_eq!(
            (trading.risk_free_rate, trading.financing_rate),
            (0.02, 0.04)
        );
        let e = parse(&["--max-gross-exposure", "0"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("expected a number above 0, or `none`"), "{e}");
    }
}
