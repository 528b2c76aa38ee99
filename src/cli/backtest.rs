//! The `a2c backtest` command: a policy and the baselines, side by side, over a date range.

use crate::backtest::activity::{ACTIVITY_FIGURES, ACTIVITY_HEADERS, ACTIVITY_NOTE, STATIC_NOTE};
use crate::backtest::plot::equity_and_drawdowns;
use crate::backtest::{
    backtest, AgentPolicy, AllocationPolicy, BacktestResult, BacktestSettings, Baseline,
    EnsemblePolicy, Metrics, WeightsFile,
};
use crate::env::portfolio::LOOKBACK;
use crate::error::{Error, Result};
use crate::market::trading::TradingRules;
use crate::market::{DataSource, DateRange, LoadOptions, Skipped};
use crate::run::trading;
use chrono::NaiveDate;
use indicatif::{ProgressBar, ProgressStyle};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The arguments of `a2c backtest`.
#[derive(Debug, Clone, clap::Args)]
#[command(allow_negative_numbers = true)]
#[command(after_help = "Examples:\n  \
    a2c backtest runs/trade-book-seed0 --from 2017-01-01 --cost-bps 10\n  \
    a2c backtest equal-weight\n  \
    a2c backtest buy-and-hold --from 2017-01-01 --to 2022-12-28 --cost-bps 10\n  \
    a2c backtest weights.csv --data prices/ --daily daily.csv --plot equity.png --json\n  \
    a2c backtest runs/trade-a2c-seeds --ensemble --from 2017-01-01 --cost-bps 10\n\n\
    A weights CSV has the header `date,TICKER1,TICKER2,...`; the line dated D holds the weights\n\
    (each in [-1, 1]) that earn day D's return, decided at the close of the day before. The\n\
    first 100 trading days from --from are the first observation's lookback, so the first\n\
    scored day is the 101st.")]
pub struct BacktestArgs {
    /// `equal-weight`, `buy-and-hold`, `volatility-managed` (equal weight with its exposure
    /// scaled by its trailing variance), `cash`, a run folder of `a2c train trade` (or its
    /// checkpoint.json), or a CSV file of dated weights. With --ensemble: several run folders
    /// (a folder of `--seeds` runs stands for all its seeds).
    #[arg(value_name = "POLICY", required = true, num_args = 1..)]
    pub policies: Vec<String>,
    /// Play the run folders as one policy: the average of the agents' mean actions (they must
    /// share their stocks, allocation rule and exposure limit).
    #[arg(long)]
    pub ensemble: bool,
    /// The folder of daily price files (`*.csv` or `*.txt`, with Date and Close columns).
    /// Default: the bundled 20 S&P 500 stocks, compiled into the program.
    #[arg(long, value_name = "DIR")]
    pub data: Option<PathBuf>,
    /// The first day of data; the first 100 trading days are lookback.
    #[arg(long, value_name = "YYYY-MM-DD", default_value = "2005-01-01", value_parser = super::iso_date)]
    pub from: NaiveDate,
    /// The last day (default: the end of the data).
    #[arg(long, value_name = "YYYY-MM-DD", value_parser = super::iso_date)]
    pub to: Option<NaiveDate>,
    /// Trading costs, in basis points of the value traded.
    #[arg(long, value_name = "BPS", default_value_t = 0.0)]
    pub cost_bps: f64,
    /// The annual rate cash earns (0.02 is 2%); the Sharpe and Sortino ratios are those of
    /// the returns in excess of it.
    #[arg(long, value_name = "RATE", default_value_t = 0.0)]
    pub risk_free_rate: f64,
    /// The annual rate paid on the gross exposure above 1 (money borrowed).
    #[arg(long, value_name = "RATE", default_value_t = 0.0)]
    pub financing_rate: f64,
    /// Trade each decision this many trading days late (a robustness check: 1 means the
    /// weights decided at a close are traded at the next one), every policy alike.
    #[arg(long, value_name = "DAYS", default_value_t = 0, value_parser = super::lag_days)]
    pub lag: usize,
    /// The column prices are read from (default: `Adj Close` if present, else `Close`).
    #[arg(long, value_name = "NAME")]
    pub price_column: Option<String>,
    /// Write the policy's daily record (`date,portfolio_return,equity,turnover,reward,gross_exposure`).
    #[arg(long, value_name = "FILE")]
    pub daily: Option<PathBuf>,
    /// Draw the equity curves and drawdowns of the policy and the baselines as a PNG.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Print a JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// Runs `a2c backtest`.
pub fn run(args: BacktestArgs) -> Result<()> {
    // Checked before the work, so that a typo costs nothing.
    if let Some(path) = &args.daily {
        super::check_output(path, "--daily", "csv")?;
    }
    if let Some(path) = &args.plot {
        super::check_output(path, "--plot", "png")?;
    }
    let report = Report::compute(&args)?;
    if args.json {
        crate::say!("{}", report.json());
    } else {
        crate::say_part!("{}", report.table());
    }
    // Where the files went; on stderr with --json, whose stdout is the JSON alone.
    let wrote = |path: &Path| match args.json {
        true => eprintln!("wrote {}", path.display()),
        false => crate::say!("wrote {}", path.display()),
    };
    if let Some(path) = &args.daily {
        report.results[0].write_daily_csv(path)?;
        wrote(path);
    }
    if let Some(path) = &args.plot {
        let title = format!(
            "{} vs baselines, {} bps costs",
            report.results[0].name, args.cost_bps
        );
        equity_and_drawdowns(&report.results, &title, path)?;
        wrote(path);
    }
    Ok(())
}

/// What POLICY names.
enum Chosen {
    Baseline(Baseline),
    Agent(Box<trading::TradingCheckpoint>),
    Ensemble(Vec<trading::TradingCheckpoint>),
    File(PathBuf),
}

impl Chosen {
    /// The policy of the POLICY arguments: one policy, or with `ensemble` the agents of every
    /// run folder given.
    fn of(policies: &[String], ensemble: bool) -> Result<Chosen> {
        match (policies, ensemble) {
            ([one], false) => Chosen::parse(one),
            (_, false) => Err(Error::Argument(format!(
                "{} policies given; a backtest plays one (give --ensemble to play several run \
                 folders as one ensemble)",
                policies.len()
            ))),
            (_, true) => {
                let mut members = Vec::new();
                for policy in policies {
                    members.extend(ensemble_members(Path::new(policy))?);
                }
                Ok(Chosen::Ensemble(members))
            }
        }
    }

    fn parse(policy: &str) -> Result<Chosen> {
        if let Some(b) = Baseline::from_name(policy) {
            return Ok(Chosen::Baseline(b));
        }
        let path = PathBuf::from(policy);
        let is_json_or_weights = path
            .extension()
            .is_some_and(|e| e == "json" || e == "safetensors");
        if path.is_dir()
            || (path.is_file() && is_json_or_weights)
            || trading::is_trading_checkpoint(&path)
        {
            return Ok(Chosen::Agent(Box::new(trading::load(&path)?)));
        }
        if path.is_file() {
            return Ok(Chosen::File(path));
        }
        let nearest = Baseline::ALL
            .iter()
            .map(|b| (strsim::levenshtein(policy, b.name()), b.name()))
            .min()
            .filter(|(d, _)| *d <= 3);
        Err(Error::Argument(match nearest {
            Some((_, name)) => format!("POLICY `{policy}`: no such policy; did you mean `{name}`?"),
            None => format!(
                "POLICY `{policy}`: expected equal-weight, buy-and-hold, volatility-managed, cash, a trading run folder or a CSV file of weights, and there is no file {policy}"
            ),
        }))
    }
}

/// The trading agents an ensemble's argument `path` stands for: its checkpoint, or, for a
/// folder of `--seeds` runs (no checkpoint of its own, `seedN` folders inside), every seed's.
fn ensemble_members(path: &Path) -> Result<Vec<trading::TradingCheckpoint>> {
    if trading::is_trading_checkpoint(path) {
        return Ok(vec![trading::load(path)?]);
    }
    let seeds: Vec<PathBuf> = match std::fs::read_dir(path) {
        Ok(entries) => {
            let mut dirs: Vec<(u64, PathBuf)> = entries
                .filter_map(|e| e.ok())
                .filter_map(|e| {
                    let name = e.file_name().to_string_lossy().into_owned();
                    let seed = name.strip_prefix("seed")?.parse().ok()?;
                    trading::is_trading_checkpoint(&e.path()).then(|| (seed, e.path()))
                })
                .collect();
            dirs.sort();
            dirs.into_iter().map(|(_, dir)| dir).collect()
        }
        Err(_) => Vec::new(),
    };
    if seeds.is_empty() {
        return Err(Error::Argument(format!(
            "--ensemble {}: neither a trading run folder nor a folder of `--seeds` runs \
             (seedN folders with a trading checkpoint)",
            path.display()
        )));
    }
    seeds.iter().map(|dir| trading::load(dir)).collect()
}

/// Everything the command prints.
struct Report {
    args: BacktestArgs,
    skipped: Vec<Skipped>,
    /// What the table says before its rows: where an agent comes from, and warnings.
    notes: Vec<String>,
    /// The policy first, then the other baselines.
    results: Vec<BacktestResult>,
}

impl Report {
    fn compute(args: &BacktestArgs) -> Result<Report> {
        let chosen = Chosen::of(&args.policies, args.ensemble)?;
        if let Some(to) = args.to.filter(|to| *to < args.from) {
            return Err(Error::Argument(format!(
                "--to {to} is before --from {}",
                args.from
            )));
        }
        let agents: Vec<&trading::TradingCheckpoint> = match &chosen {
            Chosen::Agent(checkpoint) => vec![checkpoint],
            Chosen::Ensemble(members) => members.iter().collect(),
            _ => Vec::new(),
        };
        let mut notes = Vec::new();
        // Every policy plays under the agent's exposure limit (an ensemble's members share it).
        let max_gross_exposure = agents.first().and_then(|c| c.trading().max_gross_exposure);
        let settings = BacktestSettings {
            trading: TradingRules {
                cost_bps: args.cost_bps,
                risk_free_rate: args.risk_free_rate,
                financing_rate: args.financing_rate,
                max_gross_exposure,
                ..TradingRules::default()
            },
            execution_lag: args.lag,
            ..BacktestSettings::default()
        };
        if agents.len() > 1 {
            notes.push(format!(
                "ensemble of {} agents: each day the average of their mean actions",
                agents.len()
            ));
        }
        for checkpoint in &agents {
            let config = &checkpoint.metadata.config;
            let trading = checkpoint.trading();
            let trained_to = trading.data_to.as_deref().unwrap_or("the end of its data");
            notes.push(format!(
                "agent: {} ({}, seed {}), trained on {} from {} to {trained_to}, {} steps",
                checkpoint.path.display(),
                config.run.algorithm.name(),
                config.run.seed,
                checkpoint.metadata.details.data_dir.display(),
                trading.data_from,
                checkpoint.metadata.progress.steps,
            ));
            let trained = trading.date_range();
            let starts_before_training_ends = trained.to.is_none_or(|end| args.from <= end);
            let ends_after_training_starts = match (args.to, trained.from) {
                (Some(to), Some(start)) => to >= start,
                _ => true,
            };
            let overlaps = starts_before_training_ends && ends_after_training_starts;
            let (universe, drawn_from) = (
                checkpoint.metadata.details.tickers.len(),
                checkpoint.metadata.details.market_stocks,
            );
            if universe < drawn_from {
                notes.push(format!(
                    "note: the agent was trained on universes of {universe} stocks drawn at random from {drawn_from}; it plays the first {universe} alphabetically here"
                ));
            }
            if overlaps {
                notes.push(format!(
                    "warning: the backtest from {} overlaps the agent's training period (to {trained_to}): these are in-sample results",
                    args.from
                ));
            }
        }
        if let Some(limit) = max_gross_exposure {
            notes.push(format!(
                "every policy at gross exposure <= {limit}, the agent's limit"
            ));
        }
        settings
            .trading
            .validate()
            .map_err(|e| Error::Argument(format!("--cost-bps: {e}")))?;
        let options = LoadOptions {
            range: DateRange {
                from: Some(args.from),
                to: args.to,
            },
            price_column: args.price_column.clone(),
            min_stocks: 1,
            min_days: 1,
        };
        let source = DataSource::from_option(args.data.clone());
        // Dates outside the data are named with the data's own first or last day (the load's
        // error would list every file).
        let loaded = source.load(&options).map_err(|e| {
            let dates = source.check_dates(
                options.range,
                options.price_column.as_deref(),
                ("--from", "--to"),
            );
            dates.err().unwrap_or(e)
        })?;
        let data = &loaded.market;
        let mut policies: Vec<Box<dyn AllocationPolicy>> = match chosen {
            Chosen::Agent(checkpoint) => {
                let name = format!("agent-{}", checkpoint.metadata.config.run.algorithm.name())
                    .to_lowercase();
                vec![Box::new(AgentPolicy::new(*checkpoint, &name))]
            }
            Chosen::Ensemble(members) => {
                vec![Box::new(EnsemblePolicy::of_checkpoints(
                    "ensemble", members,
                )?)]
            }
            Chosen::Baseline(b) => vec![b.policy()],
            Chosen::File(path) => vec![Box::new(WeightsFile::read(&path, data)?)],
        };
        let main_name = policies[0].name().to_string();
        policies.extend(
            Baseline::ALL
                .iter()
                .filter(|b| b.name() != main_name)
                .map(|b| b.policy()),
        );
        let per_run = data.n_days().saturating_sub(LOOKBACK) as u64;
        let bar = ProgressBar::new(per_run * policies.len() as u64);
        bar.set_style(
            ProgressStyle::with_template("{bar:30} {pos}/{len} days  {msg}  [{elapsed_precise}]")
                .expect("the template is valid"),
        );
        let mut results = Vec::with_capacity(policies.len());
        for (i, policy) in policies.iter_mut().enumerate() {
            bar.set_message(policy.name().to_string());
            let offset = i as u64 * per_run;
            let result = backtest(data, policy.as_mut(), &settings, |done, _| {
                bar.set_position(offset + done as u64)
            })?;
            results.push(result);
        }
        bar.finish_and_clear();
        Ok(Report {
            args: args.clone(),
            skipped: loaded.skipped,
            notes,
            results,
        })
    }

    fn table(&self) -> String {
        let main = &self.results[0];
        let (first, last) = (main.days[0].date, main.days[main.days.len() - 1].date);
        let mut out = String::new();
        let _ = writeln!(
            out,
            "backtest of {} on {} stocks of {}, costs {} bps of turnover{}{}",
            main.name,
            main.tickers.len(),
            DataSource::from_option(self.args.data.clone()),
            self.args.cost_bps,
            super::rates_label(self.args.risk_free_rate, self.args.financing_rate),
            super::lag_label(self.args.lag)
        );
        let _ = writeln!(
            out,
            "scored {first} to {last} ({} days), after {LOOKBACK} trading days of lookback from {}",
            main.days.len(),
            main.lookback_start
        );
        for note in &self.notes {
            let _ = writeln!(out, "{note}");
        }
        for r in &self.results {
            if let Some(day) = r.ruined_on {
                let _ = writeln!(
                    out,
                    "ruin: {}'s portfolio lost all its value on {day}; its backtest stops there, without ratios",
                    r.name
                );
            }
        }
        if !self.skipped.is_empty() {
            let _ = writeln!(
                out,
                "{} file(s) skipped (see the warnings above)",
                self.skipped.len()
            );
        }
        let width = self
            .results
            .iter()
            .map(|r| r.name.len())
            .max()
            .unwrap_or(0)
            .max(12);
        let _ = write!(out, "\n{:<24}", "");
        for r in &self.results {
            let _ = write!(out, "  {:>width$}", r.name);
        }
        out.push('\n');
        for (label, value) in ROWS {
            let _ = write!(out, "{label:<24}");
            for r in &self.results {
                let _ = write!(out, "  {:>width$}", value(&r.metrics));
            }
            out.push('\n');
        }
        let activity: Vec<[String; ACTIVITY_FIGURES]> =
            self.results.iter().map(|r| r.activity().cells()).collect();
        for (column, label) in ACTIVITY_HEADERS.iter().enumerate() {
            let _ = write!(out, "{label:<24}");
            for cells in &activity {
                let _ = write!(out, "  {:>width$}", cells[column]);
            }
            out.push('\n');
        }
        let _ = writeln!(out, "\n{STATIC_NOTE}\n{ACTIVITY_NOTE}");
        out
    }

    fn json(&self) -> String {
        let results: Vec<serde_json::Value> = self
            .results
            .iter()
            .map(|r| {
                serde_json::json!({
                    "policy": r.name,
                    "stocks": r.tickers.len(),
                    "lookback_start": r.lookback_start.to_string(),
                    "first_day": r.days[0].date.to_string(),
                    "last_day": r.days[r.days.len() - 1].date.to_string(),
                    "ruined_on": r.ruined_on.map(|d| d.to_string()),
                    "metrics": r.metrics,
                    "activity": r.activity().to_json(&r.tickers),
                })
            })
            .collect();
        let skipped: Vec<serde_json::Value> = self
            .skipped
            .iter()
            .map(|s| serde_json::json!({"path": s.path, "reason": s.reason}))
            .collect();
        serde_json::json!({
            "data": DataSource::from_option(self.args.data.clone()).label(),
            "from": self.args.from.to_string(),
            "to": self.args.to.map(|d| d.to_string()),
            "cost_bps": self.args.cost_bps,
            "risk_free_rate": self.args.risk_free_rate,
            "financing_rate": self.args.financing_rate,
            "notes": self.notes,
            "skipped": skipped,
            "results": results,
        })
        .to_string()
    }
}

/// The rows of the table: a label and how to show the metric.
type Row = (&'static str, fn(&Metrics) -> String);

const ROWS: [Row; 10] = [
    ("days", |m| m.days.to_string()),
    ("total return", |m| percent(m.total_return)),
    ("annualised return", |m| percent(m.annualised_return)),
    ("annualised volatility", |m| {
        m.annualised_volatility.map_or("n/a".into(), percent)
    }),
    ("Sharpe (sqrt 252)", |m| ratio(m.sharpe)),
    ("Sortino", |m| ratio(m.sortino)),
    ("max drawdown", |m| percent(m.max_drawdown)),
    ("Calmar", |m| ratio(m.calmar)),
    ("avg daily turnover", |m| percent(m.average_turnover)),
    ("game reward sum", |m| format!("{:.2}", m.reward_sum)),
];

fn percent(x: f64) -> String {
    format!("{:.2}%", 100.0 * x)
}

fn ratio(x: Option<f64>) -> String {
    x.map_or("n/a".into(), |x| format!("{x:.3}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Command {
        #[command(flatten)]
        args: BacktestArgs,
    }

    fn args(line: &[&str]) -> BacktestArgs {
        Command::try_parse_from(std::iter::once("backtest").chain(line.iter().copied()))
            .unwrap()
            .args
    }

    #[test]
    fn a_lag_is_named_in_the_title_and_bounded() {
        use crate::cli::lag_days;
        assert_eq!(lag_days("1"), Ok(1));
        assert_eq!(lag_days("0"), Ok(0));
        for bad in ["-1", "253", "x", "1.5"] {
            assert!(
                lag_days(bad).unwrap_err().contains("from 0 to 252"),
                "{bad}"
            );
        }
        let report = Report::compute(&args(&[
            "equal-weight",
            "--from",
            "2020-01-01",
            "--lag",
            "1",
        ]))
        .unwrap();
        assert!(
            report.table().contains("decisions traded 1 day late"),
            "{}",
            report.table()
        );
        let now = Report::compute(&args(&["equal-weight", "--from", "2020-01-01"])).unwrap();
        // One day fewer in the market: the first scored day is held in cash.
        assert_eq!(report.results[0].days[0].portfolio_return, 0.0);
        assert_ne!(now.results[0].days[0].portfolio_return, 0.0);
    }

    #[test]
    fn the_bundled_data_is_the_default_and_the_baselines_come_along() {
        let report = Report::compute(&args(&["buy-and-hold", "--from", "2020-01-01"])).unwrap();
        let names: Vec<&str> = report.results.iter().map(|r| r.name.as_str()).collect();
        assert_eq!(
            names,
            ["buy-and-hold", "equal-weight", "volatility-managed", "cash"]
        );
        assert_eq!(report.results[0].tickers.len(), 20);
        let table = report.table();
        assert!(
            table.contains("backtest of buy-and-hold on 20 stocks"),
            "{table}"
        );
        assert!(
            table.contains("after 100 trading days of lookback from 2020-01-02"),
            "{table}"
        );
        let json: serde_json::Value = serde_json::from_str(&report.json()).unwrap();
        assert_eq!(json["results"][3]["policy"], "cash");
        assert!(json["results"][3]["metrics"]["sharpe"].is_null());
        // Equal weight is one fixed portfolio; buy and hold drifts from it; neither has an
        // action, and cash's return never varies, so it has no R².
        let equal = &json["results"][1]["activity"];
        assert_eq!(equal["static"], true);
        assert!((equal["static_r2"].as_f64().unwrap() - 1.0).abs() < 1e-12);
        assert!(equal["saturated_share"].is_null());
        assert_eq!(equal["weight_sd"].as_object().unwrap().len(), 20);
        let held = json["results"][0]["activity"]["static_r2"]
            .as_f64()
            .unwrap();
        assert!((0.0..1.0).contains(&held), "{held}");
        assert!(json["results"][3]["activity"]["static_r2"].is_null());
        assert!(table.contains("static R^2"), "{table}");
        assert!(table.contains(STATIC_NOTE), "{table}");
        assert_eq!(json["cost_bps"], 0.0);
    }

    #[test]
    fn cash_earns_the_risk_free_rate_and_the_ratios_are_in_excess_of_it() {
        let plain = Report::compute(&args(&["equal-weight", "--from", "2020-01-01"])).unwrap();
        let report = Report::compute(&args(&[
            "equal-weight",
            "--from",
            "2020-01-01",
            "--risk-free-rate",
            "0.0252",
        ]))
        .unwrap();
        let daily = 0.0252 / 252.0;
        // Cash earns 0.01% a day, which is no excess: no Sharpe ratio.
        let cash = &report.results[3];
        assert_eq!(cash.name, "cash");
        assert!(cash
            .days
            .iter()
            .all(|d| (d.portfolio_return - daily).abs() < 1e-18));
        assert_eq!(cash.metrics.sharpe, None);
        // Equal weight is fully invested: the same days, its Sharpe ratio lowered by the rate
        // over its volatility.
        let (with, without) = (&report.results[0], &plain.results[0]);
        for (a, b) in with.days.iter().zip(&without.days) {
            assert!((a.portfolio_return - b.portfolio_return).abs() < 1e-15);
        }
        let vol = without.metrics.annualised_volatility.unwrap();
        let lowered = without.metrics.sharpe.unwrap() - 0.0252 / vol;
        assert!((with.metrics.sharpe.unwrap() - lowered).abs() < 1e-9);
        assert!(
            report.table().contains("risk-free rate 2.52%"),
            "{}",
            report.table()
        );
        let json: serde_json::Value = serde_json::from_str(&report.json()).unwrap();
        assert_eq!(json["risk_free_rate"], 0.0252);
        let e = Report::compute(&args(&["cash", "--financing-rate", "2"]))
            .err()
            .expect("a financing rate of 200% is refused");
        assert!(e.to_string().contains("financing rate"), "{e}");
    }

    #[test]
    fn a_weights_file_is_compared_with_every_baseline() {
        let dir = tempfile::tempdir().unwrap();
        let prices = dir.path().join("prices");
        std::fs::create_dir(&prices).unwrap();
        let mut a = String::from("Date,Close\n");
        let mut b = a.clone();
        let start = NaiveDate::from_ymd_opt(2020, 1, 1).unwrap();
        let mut weights = String::from("date,B\n");
        for d in 0..110u64 {
            let date = start + chrono::Days::new(d);
            let _ = writeln!(a, "{date},{}", 10.0 + d as f64);
            let _ = writeln!(b, "{date},{}", 20.0 + (d % 3) as f64);
            let _ = writeln!(weights, "{date},0.5");
        }
        std::fs::write(prices.join("A.csv"), a).unwrap();
        std::fs::write(prices.join("B.csv"), b).unwrap();
        let file = dir.path().join("w.csv");
        std::fs::write(&file, weights).unwrap();
        let daily = dir.path().join("daily.csv");
        let plot = dir.path().join("equity.png");
        let line = [
            file.to_str().unwrap(),
            "--data",
            prices.to_str().unwrap(),
            "--from",
            "2019-01-01",
            "--daily",
            daily.to_str().unwrap(),
            "--plot",
            plot.to_str().unwrap(),
        ];
        run(args(&line)).unwrap();
        let csv = std::fs::read_to_string(&daily).unwrap();
        assert_eq!(csv.lines().count(), 1 + 10);
        assert!(std::fs::read(&plot).unwrap().starts_with(b"\x89PNG"));
        let report = Report::compute(&args(&line)).unwrap();
        assert_eq!(report.results.len(), 5);
        assert_eq!(report.results[0].tickers, ["B"]);
        assert_eq!(report.results[1].tickers, ["A", "B"]);
    }

    #[test]
    fn bad_arguments_are_explained() {
        let e = |line: &[&str]| Report::compute(&args(line)).err().unwrap().to_string();
        assert!(e(&["equal-weights"]).contains("did you mean `equal-weight`?"));
        assert!(e(&["momentum"]).contains("there is no file momentum"));
        let reversed = e(&["cash", "--from", "2010-01-01", "--to", "2009-01-01"]);
        assert!(reversed.contains("--to 2009-01-01 is before --from 2010-01-01"));
        assert!(e(&["cash", "--cost-bps=-1"]).contains("--cost-bps"));
        let short = e(&["cash", "--from", "2022-12-01"]);
        assert!(short.contains("a backtest needs at least 101"), "{short}");
        assert!(Command::try_parse_from(["backtest", "cash", "--from", "2010-1-1"]).is_err());
    }
}
