//! The statistics that say how far the stitched out-of-sample table can be trusted, on the
//! daily returns of the stitched test periods:
//!
//! - for each row, whether its Sharpe ratio differs from equal weight's on the same days
//!   ([`jobson_korkie_memmel`], and [`ledoit_wolf`]'s bootstrap, which allows fat tails and
//!   volatility clusters);
//! - for each row, its deflated Sharpe ratio ([`deflated_sharpe`]): the trials are every run
//!   the walk-forward trained, each variant with each seed, and the spread of their Sharpe
//!   ratios is that of each seed alone, stitched (the report's seed records);
//! - over the variants, the probability that choosing the best of them in sample overfits
//!   ([`probability_of_backtest_overfitting`]), on their ensembles' stitched returns.
//!
//! A ruined record has no ratio and no test; for the probability of overfitting its returns
//! after the ruin are 0 (the account holds nothing).

use super::jobs::Outcome;
use super::rows::{seed_records, StitchedRow};
use super::stitch;
use crate::backtest::{BacktestResult, Baseline};
use crate::market::trading::TRADING_DAYS_PER_YEAR;
use crate::stats::bootstrap::{ledoit_wolf, BootstrapSettings};
use crate::stats::overfitting::{
    blocks_for, chance_level, probability_of_backtest_overfitting, Overfitting, MIN_BLOCK_DAYS,
};
use crate::stats::sharpe::{deflated_sharpe, jobson_korkie_memmel, Moments};
use crate::stats::Sample;
use std::fmt::Write as _;

/// The trials a walk-forward made: the runs it trained, each variant with each seed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trials {
    /// Variants times seeds, `N`.
    pub count: usize,
    /// The sample variance (ddof 1) of the daily Sharpe ratios of each run's seed alone,
    /// stitched; none with fewer than two that have a ratio.
    pub variance: Option<f64>,
}

impl Trials {
    /// The trials of the runs whose stitched records (each seed alone) are `runs`.
    pub fn of(runs: &[BacktestResult]) -> Trials {
        let sharpes: Vec<f64> = runs
            .iter()
            .filter_map(|record| daily_moments(record).map(|m| m.sharpe()))
            .collect();
        let variance = match sharpes.len() {
            0 | 1 => None,
            _ => Sample::of(&sharpes).sample_std().map(|s| s * s),
        };
        Trials {
            count: runs.len(),
            variance,
        }
    }
}

/// The statistics of one row of the stitched table.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RowSignificance {
    /// The Jobson-Korkie-Memmel p-value of a Sharpe ratio equal to equal weight's.
    pub p_closed_form: Option<f64>,
    /// Ledoit and Wolf's bootstrap p-value of the same.
    pub p_bootstrap: Option<f64>,
    /// The deflated Sharpe ratio, a probability.
    pub deflated_sharpe: Option<f64>,
}

/// The daily returns of a record in excess of its risk-free rate, whose Sharpe ratios the
/// statistics compare.
pub fn daily_returns(record: &BacktestResult) -> Vec<f64> {
    record.excess_returns()
}

/// The moments of a record's daily returns; none for a ruined record.
fn daily_moments(record: &BacktestResult) -> Option<Moments> {
    if record.ruined_on.is_some() {
        return None;
    }
    Moments::of(&daily_returns(record))
}

/// The statistics of `record` against `reference` (none for the reference's own row), with
/// the walk-forward's `trials`.
pub fn row_significance(
    record: &BacktestResult,
    reference: Option<&BacktestResult>,
    trials: &Trials,
    bootstrap: &BootstrapSettings,
) -> RowSignificance {
    let returns = daily_returns(record);
    let paired = reference.filter(|r| {
        record.ruined_on.is_none()
            && r.ruined_on.is_none()
            && r.days.len() == record.days.len()
            && r.days
                .iter()
                .zip(&record.days)
                .all(|(a, b)| a.date == b.date)
    });
    let (p_closed_form, p_bootstrap) = match paired {
        Some(reference) => {
            let other = daily_returns(reference);
            (
                jobson_korkie_memmel(&returns, &other).map(|t| t.p_value),
                ledoit_wolf(&returns, &other, bootstrap),
            )
        }
        None => (None, None),
    };
    let deflated = match (record.ruined_on, trials.variance) {
        (None, Some(variance)) => deflated_sharpe(&returns, trials.count, variance),
        _ => None,
    };
    RowSignificance {
        p_closed_form,
        p_bootstrap,
        deflated_sharpe: deflated,
    }
}

/// The trials of `outcome`: every run, each seed alone stitched.
pub fn trials(outcome: &Outcome) -> Trials {
    let runs: Vec<BacktestResult> = (0..outcome.variants.len())
        .flat_map(|j| seed_records(outcome, j))
        .collect();
    Trials::of(&runs)
}

/// The tests of each of `rows` (the stitched table's and, for the CSV, the seeds' records)
/// against the row of `reference_rows` that is the baseline `reference`: none for that row
/// itself, and none where the table has no such row.
pub fn tests_against(
    rows: &[StitchedRow],
    reference_rows: &[StitchedRow],
    reference: Baseline,
    trials: &Trials,
) -> Vec<RowSignificance> {
    let name = reference.name();
    let record = reference_rows
        .iter()
        .find(|r| r.name == name)
        .map(|r| &r.record);
    rows.iter()
        .map(|row| {
            let against = record.filter(|_| row.name != name);
            row_significance(&row.record, against, trials, &BootstrapSettings::default())
        })
        .collect()
}

/// The probability of backtest overfitting over the variants of `outcome`, on their
/// ensembles' stitched daily returns (a ruined one's padded with 0), with the blocks of
/// [`blocks_for`]; none for a single variant or too few days.
pub fn variants_overfitting(outcome: &Outcome) -> Option<Overfitting> {
    let columns: Vec<Vec<f64>> = (0..outcome.variants.len())
        .map(|j| {
            let parts: Vec<&BacktestResult> =
                outcome.ensembles.iter().map(|fold| &fold[j].test).collect();
            daily_returns(&stitch(&outcome.variants[j], &parts))
        })
        .collect();
    let days = columns.iter().map(Vec::len).max()?;
    let padded: Vec<Vec<f64>> = columns
        .into_iter()
        .map(|mut c| {
            c.resize(days, 0.0);
            c
        })
        .collect();
    let refs: Vec<&[f64]> = padded.iter().map(Vec::as_slice).collect();
    probability_of_backtest_overfitting(&refs, blocks_for(days)?)
}

/// The lines under the stitched table that say what its statistics mean and what they count.
pub fn significance_notes(outcome: &Outcome, days: usize, trials: &Trials) -> String {
    let bootstrap = BootstrapSettings::default();
    let mut out = String::new();
    let _ = writeln!(
        out,
        "\np vs 1/N: the two-sided p-value of the hypothesis that the row's Sharpe ratio equals \
         equal weight's, from the {days} paired daily returns: by Jobson and Korkie's test with \
         Memmel's (2003) correction, which takes the days as independent and normal, and by \
         Ledoit and Wolf's (2008) studentised circular block bootstrap (blocks of {} days, {} \
         resamples, seed {}), which allows fat tails and volatility clusters.",
        bootstrap.block, bootstrap.resamples, bootstrap.seed
    );
    let spread = trials.variance.map_or("n/a".into(), |v| {
        format!("{:.3}", (v * TRADING_DAYS_PER_YEAR).sqrt())
    });
    let _ = writeln!(
        out,
        "\ndeflated Sharpe: the probability that the row's true Sharpe ratio exceeds the highest \
         that N = {} trials of no skill are expected to show (Bailey and López de Prado 2014), \
         given the skewness and kurtosis of its {days} daily returns; the trials are the {} \
         variants x {} seeds, whose Sharpe ratios (each seed alone, stitched) spread with a \
         standard deviation of {spread} annualised. The checkpoints each run chose among on \
         validation are not counted, so N is the fewest trials there were.",
        trials.count,
        outcome.variants.len(),
        outcome.seeds.len()
    );
    let _ = match variants_overfitting(outcome) {
        Some(o) => writeln!(
            out,
            "\nProbability of backtest overfitting over the {} variants' ensembles: {:.3}. In \
             each of the {} ways of taking half of S = {} blocks of {} stitched days as the \
             in-sample half, the variant with the best in-sample Sharpe ratio is ranked on the \
             other half; this is the share of splits in which it ranks at or below the median \
             (Bailey, Borwein, López de Prado and Zhu 2017; {:.3} is what choosing among \
             equals gives, 0 a choice that always holds).",
            outcome.variants.len(),
            o.probability,
            o.splits,
            o.blocks,
            o.block_days,
            chance_level(outcome.variants.len())
        ),
        None => writeln!(
            out,
            "\nProbability of backtest overfitting: n/a (it needs at least two variants and {} \
             days).",
            2 * MIN_BLOCK_DAYS
        ),
    };
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backtest::{record_metrics, DailyRecord};
    use crate::stats::sharpe::expected_maximum_sharpe;
    use approx::assert_abs_diff_eq;
    use chrono::NaiveDate;

    /// A record of 100 days from 2022-01-03 (one a calendar day) earning `drift` a day plus
    /// +-1% in turn.
    fn record(name: &str, drift: f64, first: NaiveDate) -> BacktestResult {
        let days: Vec<DailyRecord> = (0..100)
            .map(|i| DailyRecord {
                date: first + chrono::Days::new(i),
                portfolio_return: drift + if i % 2 == 0 { 0.01 } else { -0.01 },
                equity: 1.0,
                turnover: 0.0,
                reward: 0.0,
                gross_exposure: 1.0,
            })
            .collect();
        BacktestResult {
            name: name.into(),
            tickers: vec!["A".into()],
            lookback_start: first,
            metrics: record_metrics(&days, 0.0, false),
            days,
            activity_sums: Default::default(),
            ruined_on: None,
            risk_free_rate: 0.0,
        }
    }

    fn start() -> NaiveDate {
        NaiveDate::from_ymd_opt(2022, 1, 3).unwrap()
    }

    #[test]
    fn the_trials_spread_is_that_of_the_runs_daily_sharpe_ratios() {
        // Drifts 0.001, 0.002, 0.003 on +-1%: 100 days have the sample standard deviation
        // 0.01 sqrt(100/99), so the Sharpe ratios are k, 2k, 3k with k = 0.1 sqrt(0.99),
        // whose sample variance is k^2 = 0.0099.
        let runs: Vec<BacktestResult> = [0.001, 0.002, 0.003]
            .iter()
            .map(|d| record("run", *d, start()))
            .collect();
        let trials = Trials::of(&runs);
        assert_eq!(trials.count, 3);
        assert_abs_diff_eq!(trials.variance.unwrap(), 0.0099, epsilon = 1e-12);
        // A ruined run is a trial without a ratio: counted, not spread.
        let mut ruined = record("ruined", 0.0, start());
        ruined.ruined_on = Some(start());
        let with_ruin = Trials::of(&[runs[0].clone(), runs[1].clone(), ruined]);
        assert_eq!(with_ruin.count, 3);
        assert_abs_diff_eq!(with_ruin.variance.unwrap(), 0.0099 / 2.0, epsilon = 1e-12);
        assert_eq!(Trials::of(&runs[..1]).variance, None);
    }

    #[test]
    fn a_row_is_tested_on_the_days_it_shares_with_the_reference() {
        let runs: Vec<BacktestResult> = [0.001, 0.002, 0.003]
            .iter()
            .map(|d| record("run", *d, start()))
            .collect();
        let trials = Trials::of(&runs);
        let settings = BootstrapSettings {
            resamples: 99,
            ..BootstrapSettings::default()
        };
        let row = record("row", 0.003, start());
        // The reference wiggles with a period of 3 days too, so that blocks of days differ.
        let mut reference = record("1/N", 0.0005, start());
        for (i, day) in reference.days.iter_mut().enumerate() {
            day.portfolio_return += [0.004, -0.002, -0.002][i % 3];
        }
        let found = row_significance(&row, Some(&reference), &trials, &settings);
        let returns = daily_returns(&row);
        let expected = jobson_korkie_memmel(&returns, &daily_returns(&reference)).unwrap();
        assert_eq!(found.p_closed_form, Some(expected.p_value));
        assert!(found.p_bootstrap.is_some_and(|p| p > 0.0 && p <= 1.0));
        // The deflated Sharpe ratio: PSR of the row (SR = 0.3 sqrt(0.99), skewness 0,
        // kurtosis 1) against SR_0 of 3 trials: Phi((SR - SR_0) sqrt(99)).
        let sr = 0.3 * 0.99f64.sqrt();
        let sr0 = expected_maximum_sharpe(3, 0.0099);
        let z = (sr - sr0) * 99f64.sqrt();
        let phi =
            statrs::distribution::ContinuousCDF::cdf(&statrs::distribution::Normal::standard(), z);
        assert_abs_diff_eq!(found.deflated_sharpe.unwrap(), phi, epsilon = 1e-9);
        // The reference's own row, other days, or a ruin: nothing to test.
        let alone = row_significance(&row, None, &trials, &settings);
        assert_eq!((alone.p_closed_form, alone.p_bootstrap), (None, None));
        assert_eq!(alone.deflated_sharpe, found.deflated_sharpe);
        let later = record("1/N", 0.0005, start() + chrono::Days::new(1));
        let shifted = row_significance(&row, Some(&later), &trials, &settings);
        assert_eq!((shifted.p_closed_form, shifted.p_bootstrap), (None, None));
        let mut ruined = row.clone();
        ruined.ruined_on = Some(start());
        assert_eq!(
            row_significance(&ruined, Some(&reference), &trials, &settings),
            RowSignificance::default()
        );
    }
}
