//! The report of a walk-forward evaluation: the stitched out-of-sample table (Markdown,
//! printed and written, and CSV) with each row's p-values against equal weight and deflated
//! Sharpe ratio and the probability of backtest overfitting over the variants
//! ([`super::significance`]), every fold's periods, selections and scores (Markdown and
//! CSV), and the stitched equity curves against the baselines (PNG). Every row of a policy,
//! stitched, per fold and per seed, shows its [activity](crate::backtest::activity): whether
//! its returns are, to R² > 0.99, those of one fixed portfolio.

use super::jobs::Outcome;
use super::null::null_note;
use super::rows::{
    agent_or_equal_weight, judged_in_fold, seed_records, stitched_rows, StitchedRow, SELECTED,
    SELECTED_OR_EQUAL_WEIGHT,
};
use super::significance::{significance_notes, tests_against, trials, Trials};
use super::{stitch, Fold};
use crate::backtest::activity::{
    activity_csv_header, ACTIVITY_HEADERS, ACTIVITY_NOTE, STATIC_NOTE,
};
use crate::backtest::baselines::REPORTED_BASELINES;
use crate::backtest::plot::equity_and_drawdowns;
use crate::backtest::{BacktestResult, Baseline, Metrics};
use crate::error::Result;
use crate::files::write_atomic;
use crate::stats::Sample;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The figures of a stitched table, in its column order: name, value.
fn figures(m: &Metrics) -> [(&'static str, Option<f64>); 6] {
    [
        ("Sharpe", m.sharpe),
        ("annualised return", Some(m.annualised_return)),
        ("annualised volatility", m.annualised_volatility),
        ("max drawdown", Some(m.max_drawdown)),
        ("avg daily turnover", Some(m.average_turnover)),
        ("total return", Some(m.total_return)),
    ]
}

/// A figure as the tables show it: the Sharpe ratio with three decimals, the others as
/// percentages.
fn show(name: &str, value: Option<f64>) -> String {
    match (name, value) {
        (_, None) => "n/a".into(),
        ("Sharpe", Some(x)) => format!("{x:.3}"),
        (_, Some(x)) => format!("{:.2}%", 100.0 * x),
    }
}

/// A probability as the tables show it, with three decimals.
fn probability(value: Option<f64>) -> String {
    value.map_or("n/a".into(), |p| format!("{p:.3}"))
}

/// The strategies of the stitched table (every row but the baselines') against the
/// volatility-managed baseline with the same two tests as against equal weight: the rule a
/// `managed_residual` agent starts from, which its learner must beat to have added anything.
/// Empty where the table has no volatility-managed row.
fn against_volatility_managed(rows: &[StitchedRow], trials: &Trials) -> String {
    let Some(managed) = rows
        .iter()
        .find(|r| r.name == Baseline::VolatilityManaged.name())
    else {
        return String::new();
    };
    let mut out = String::from(
        "\nAgainst the volatility-managed baseline (the zero action of a `managed_residual` \
         agent), by the same two tests on the same days:\n\n\
         | | Sharpe, less volatility-managed's | p vs volatility-managed | p vs \
         volatility-managed, bootstrap |\n|---|---:|---:|---:|\n",
    );
    let strategies: Vec<StitchedRow> = rows
        .iter()
        .filter(|r| Baseline::from_name(&r.name).is_none())
        .cloned()
        .collect();
    let tests = tests_against(&strategies, rows, Baseline::VolatilityManaged, trials);
    for (row, tests) in strategies.iter().zip(tests) {
        let difference = match (row.record.metrics.sharpe, managed.record.metrics.sharpe) {
            (Some(a), Some(b)) => format!("{:+.3}", a - b),
            _ => "-".into(),
        };
        let _ = writeln!(
            out,
            "| {} | {difference} | {} | {} |",
            row.name,
            probability(tests.p_closed_form),
            probability(tests.p_bootstrap)
        );
    }
    out
}

/// The Markdown report: the folds, the stitched table, the seeds' spread and every fold's
/// test Sharpe ratios.
pub fn markdown(outcome: &Outcome, title: &str) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "{title}\n");
    let _ = writeln!(
        out,
        "| fold | training | validation | test | chosen on validation | traded by \"{SELECTED_OR_EQUAL_WEIGHT}\" |\n|---|---|---|---|---|---|"
    );
    for (k, fold) in outcome.folds.iter().enumerate() {
        let chosen = &outcome.variants[outcome.selected[k]];
        let sharpe = outcome.ensembles[k][outcome.selected[k]]
            .validation
            .metrics
            .sharpe;
        let traded = match agent_or_equal_weight(outcome, k) {
            (_, true) => format!("{chosen} ensemble"),
            (equal, false) => format!(
                "equal weight (validation Sharpe {})",
                show("Sharpe", equal.validation.metrics.sharpe)
            ),
        };
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {chosen} ensemble (validation Sharpe {}) | {traded} |",
            k + 1,
            fold.train.label(),
            fold.validation.label(),
            fold.test.label(),
            show("Sharpe", sharpe)
        );
    }
    let _ = writeln!(
        out,
        "\n{SELECTED_OR_EQUAL_WEIGHT}: the variant chosen on validation in the folds where its \
         validation Sharpe ratio beat equal weight's, equal weight in the others (the agent is \
         traded only where it beat 1/N on validation)."
    );
    let rows = stitched_rows(outcome);
    let first = rows[0].record.days.first().map(|d| d.date);
    let last = rows[0].record.days.last().map(|d| d.date);
    let day = |d: Option<chrono::NaiveDate>| d.map_or("-".into(), |d| d.to_string());
    let _ = writeln!(
        out,
        "\nStitched out of sample ({} to {}, {} trading days, each test period traded from \
         cash):\n",
        day(first),
        day(last),
        rows[0].record.days.len()
    );
    let header: Vec<&str> = figures(&rows[0].record.metrics)
        .iter()
        .map(|f| f.0)
        .collect();
    let activity = ACTIVITY_HEADERS.join(" | ");
    let _ = writeln!(
        out,
        "| | {} | p vs 1/N | p vs 1/N, bootstrap | deflated Sharpe | static null | {activity} |",
        header.join(" | ")
    );
    let _ = writeln!(
        out,
        "|---|{}",
        "---:|".repeat(header.len() + 4 + ACTIVITY_HEADERS.len())
    );
    let trials = trials(outcome);
    let equal_weight = Baseline::EqualWeight;
    for (row, tests) in rows
        .iter()
        .zip(tests_against(&rows, &rows, equal_weight, &trials))
    {
        let mut cells: Vec<String> = figures(&row.record.metrics)
            .iter()
            .map(|(name, value)| show(name, *value))
            .collect();
        let reference = row.name == Baseline::EqualWeight.name();
        for p in [tests.p_closed_form, tests.p_bootstrap] {
            cells.push(if reference {
                "-".into()
            } else {
                probability(p)
            });
        }
        cells.push(probability(tests.deflated_sharpe));
        cells.push(probability(null_percentile(outcome, &row.record)));
        cells.extend(row.record.activity().cells());
        let _ = writeln!(out, "| {} | {} |", row.name, cells.join(" | "));
    }
    let _ = writeln!(out, "\n{STATIC_NOTE} {ACTIVITY_NOTE}");
    out.push_str(&null_note(&outcome.null));
    out.push_str(&cost_sweep_markdown(outcome));
    out.push_str(&significance_notes(
        outcome,
        rows[0].record.days.len(),
        &trials,
    ));
    out.push_str(&against_volatility_managed(&rows, &trials));
    let _ = writeln!(
        out,
        "\nEach seed alone (its checkpoint chosen on validation in every fold), stitched; mean \
         +- standard error across the {} seeds:\n",
        outcome.seeds.len()
    );
    let seeds: Vec<String> = outcome.seeds.iter().map(|s| format!("seed {s}")).collect();
    let _ = writeln!(out, "| Sharpe | {} | mean +- s.e. |", seeds.join(" | "));
    let _ = writeln!(out, "|---|{}---:|", "---:|".repeat(seeds.len()));
    for (j, variant) in outcome.variants.iter().enumerate() {
        let sharpes: Vec<Option<f64>> = seed_records(outcome, j)
            .iter()
            .map(|r| r.metrics.sharpe)
            .collect();
        let cells: Vec<String> = sharpes.iter().map(|s| show("Sharpe", *s)).collect();
        let _ = writeln!(
            out,
            "| {variant} | {} | {} |",
            cells.join(" | "),
            mean_and_error(&sharpes)
        );
    }
    let _ = writeln!(
        out,
        "\nEach seed alone, stitched: the static-portfolio R^2 (static: above 0.99):\n"
    );
    let _ = writeln!(out, "| static R^2 | {} |", seeds.join(" | "));
    let _ = writeln!(out, "|---|{}", "---:|".repeat(seeds.len()));
    for (j, variant) in outcome.variants.iter().enumerate() {
        let cells: Vec<String> = seed_records(outcome, j)
            .iter()
            .map(|r| {
                let [r2, marker, ..] = r.activity().cells();
                format!("{r2} {marker}").trim_end().to_string()
            })
            .collect();
        let _ = writeln!(out, "| {variant} | {} |", cells.join(" | "));
    }
    for (k, fold) in outcome.folds.iter().enumerate() {
        let _ = writeln!(
            out,
            "\nFold {}: test {} (validation {}), net of costs:\n",
            k + 1,
            fold.test.label(),
            fold.validation.label()
        );
        let _ = writeln!(
            out,
            "| | validation Sharpe | {} | {activity} |",
            header.join(" | ")
        );
        let _ = writeln!(
            out,
            "|---|---:|{}",
            "---:|".repeat(header.len() + ACTIVITY_HEADERS.len())
        );
        for (name, judged) in judged_in_fold(outcome, k) {
            let mut cells: Vec<String> = figures(&judged.test.metrics)
                .iter()
                .map(|(name, value)| show(name, *value))
                .collect();
            cells.extend(judged.test.activity().cells());
            let _ = writeln!(
                out,
                "| {name} | {} | {} |",
                show("Sharpe", judged.validation.metrics.sharpe),
                cells.join(" | ")
            );
        }
    }
    let names: Vec<String> = outcome.folds.iter().map(Fold::name).collect();
    let _ = writeln!(
        out,
        "\nThe checkpoint each run chose (its step; validation Sharpe -> test Sharpe; every \
         run's metrics are in folds.csv):\n"
    );
    let _ = writeln!(out, "| run | {} |", names.join(" | "));
    let _ = writeln!(out, "|---|{}", "---:|".repeat(names.len()));
    for (j, variant) in outcome.variants.iter().enumerate() {
        for (i, seed) in outcome.seeds.iter().enumerate() {
            let cells: Vec<String> = (0..outcome.folds.len())
                .map(|k| {
                    let job = outcome.job(k, j, i);
                    format!(
                        "{} ({} -> {})",
                        job.candidates[job.chosen].steps,
                        show("Sharpe", job.validation.metrics.sharpe),
                        show("Sharpe", job.test.metrics.sharpe)
                    )
                })
                .collect();
            let _ = writeln!(out, "| {variant} seed {seed} | {} |", cells.join(" | "));
        }
    }
    out
}

/// `mean +- s.e.` of the Sharpe ratios that exist, or `n/a`.
fn mean_and_error(values: &[Option<f64>]) -> String {
    let known: Vec<f64> = values.iter().flatten().copied().collect();
    if known.is_empty() {
        return "n/a".into();
    }
    let sample = Sample::of(&known);
    let missing = values.len() - known.len();
    let note = match missing {
        0 => String::new(),
        m => format!(" ({m} without a ratio)"),
    };
    match sample.standard_error() {
        Some(se) => format!("{:.3} +- {se:.3}{note}", sample.mean),
        None => format!("{:.3}{note}", sample.mean),
    }
}

/// The stitched table as CSV: `row,days,sharpe,annualised_return,annualised_volatility,
/// max_drawdown,average_turnover,total_return,p_vs_equal_weight,
/// p_vs_equal_weight_bootstrap,deflated_sharpe,p_vs_volatility_managed,
/// p_vs_volatility_managed_bootstrap,static_null_percentile` and the activity's columns
/// (empty where a ratio, a test or a figure does not exist), with the table's rows then each
/// seed alone.
pub fn stitched_csv(outcome: &Outcome) -> String {
    let mut out = format!(
        "row,days,sharpe,annualised_return,annualised_volatility,max_drawdown,average_turnover,\
         total_return,p_vs_equal_weight,p_vs_equal_weight_bootstrap,deflated_sharpe,\
         p_vs_volatility_managed,p_vs_volatility_managed_bootstrap,static_null_percentile,{}\n",
        activity_csv_header("")
    );
    let opt = |x: Option<f64>| x.map_or(String::new(), |x| x.to_string());
    let table = stitched_rows(outcome);
    let mut rows = table.clone();
    for j in 0..outcome.variants.len() {
        rows.extend(
            seed_records(outcome, j)
                .into_iter()
                .map(|record| StitchedRow {
                    name: record.name.clone(),
                    record,
                }),
        );
    }
    let trials = trials(outcome);
    let tests = tests_against(&rows, &table, Baseline::EqualWeight, &trials);
    let managed = tests_against(&rows, &table, Baseline::VolatilityManaged, &trials);
    for ((row, tests), managed) in rows.iter().zip(tests).zip(managed) {
        let m = &row.record.metrics;
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            row.name,
            m.days,
            opt(m.sharpe),
            m.annualised_return,
            opt(m.annualised_volatility),
            m.max_drawdown,
            m.average_turnover,
            m.total_return,
            opt(tests.p_closed_form),
            opt(tests.p_bootstrap),
            opt(tests.deflated_sharpe),
            opt(managed.p_closed_form),
            opt(managed.p_bootstrap),
            opt(null_percentile(outcome, &row.record)),
            row.record.activity().csv_fields()
        );
    }
    out
}

/// The cost sweep's table (nothing without one): each row's stitched Sharpe ratio at each
/// cost of the sweep, the policies chosen as at the report's own costs.
fn cost_sweep_markdown(outcome: &Outcome) -> String {
    let Some((_, first)) = outcome.cost_sweep.first() else {
        return String::new();
    };
    let v = outcome.variants.len();
    let mut names: Vec<String> = outcome
        .variants
        .iter()
        .map(|n| format!("{n} ensemble"))
        .collect();
    names.extend(REPORTED_BASELINES.iter().map(|b| b.name().to_string()));
    let columns: Vec<String> = outcome
        .cost_sweep
        .iter()
        .map(|(cost, _)| format!("{cost} bps"))
        .collect();
    let mut out = format!(
        "\nSharpe ratio of the stitched test periods at other costs (each fold's policy chosen as \
         above):\n\n| | {} |\n|---|{}\n",
        columns.join(" | "),
        "---:|".repeat(columns.len())
    );
    let stitched_sharpe = |pick: &dyn Fn(usize) -> usize, c: usize| {
        let folds = &outcome.cost_sweep[c].1;
        let parts: Vec<&BacktestResult> = (0..folds.len()).map(|k| &folds[k][pick(k)]).collect();
        show("Sharpe", stitch("", &parts).metrics.sharpe)
    };
    let mut row = |name: &str, pick: &dyn Fn(usize) -> usize| {
        let cells: Vec<String> = (0..outcome.cost_sweep.len())
            .map(|c| stitched_sharpe(pick, c))
            .collect();
        let _ = writeln!(out, "| {name} | {} |", cells.join(" | "));
    };
    if v > 1 {
        row(SELECTED, &|k| outcome.selected[k]);
    }
    for (i, name) in names.iter().enumerate().take(first[0].len()) {
        row(name, &|_| i);
    }
    out
}

/// Where `record`'s Sharpe ratio falls among the random static portfolios' of `outcome`.
fn null_percentile(outcome: &Outcome, record: &BacktestResult) -> Option<f64> {
    outcome.null.percentile(record.metrics.sharpe?)
}

/// Every run's selection and scores as CSV, one line per fold, variant and seed: the
/// periods, the chosen checkpoint's step among the kept ones, its validation and test
/// metrics, and its activity on the test period (`test_static_r2`, ...).
pub fn folds_csv(outcome: &Outcome) -> String {
    let mut out = format!(
        "fold,train,validation,test,variant,seed,candidates,chosen_step,validation_sharpe,\
         test_sharpe,test_annualised_return,test_annualised_volatility,test_max_drawdown,\
         test_average_turnover,{},run\n",
        activity_csv_header("test_")
    );
    let opt = |x: Option<f64>| x.map_or(String::new(), |x| x.to_string());
    for job in &outcome.jobs {
        let fold = &outcome.folds[job.fold];
        let t = &job.test.metrics;
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            job.fold + 1,
            fold.train.label(),
            fold.validation.label(),
            fold.test.label(),
            outcome.variants[job.variant],
            job.seed,
            job.candidates.len(),
            job.candidates[job.chosen].steps,
            opt(job.validation.metrics.sharpe),
            opt(t.sharpe),
            t.annualised_return,
            opt(t.annualised_volatility),
            t.max_drawdown,
            t.average_turnover,
            job.test.activity().csv_fields(),
            job.dir.display()
        );
    }
    out
}

/// Writes `walk_forward.md`, `walk_forward.csv`, `folds.csv` and `walk_forward.png` into
/// `dir` (atomically), and returns their paths.
pub fn write(outcome: &Outcome, title: &str, dir: &Path) -> Result<Vec<PathBuf>> {
    let files = [
        ("walk_forward.md", markdown(outcome, &format!("## {title}"))),
        ("walk_forward.csv", stitched_csv(outcome)),
        ("folds.csv", folds_csv(outcome)),
    ];
    let mut written = Vec::new();
    for (name, text) in files {
        let path = dir.join(name);
        write_atomic(&path, text.as_bytes())?;
        written.push(path);
    }
    let path = dir.join("walk_forward.png");
    let curves: Vec<BacktestResult> = stitched_rows(outcome)
        .into_iter()
        .map(|row| row.record)
        .collect();
    equity_and_drawdowns(&curves, title, &path)?;
    written.push(path);
    Ok(written)
}
