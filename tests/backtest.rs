//! Backtests on the bundled data: they agree with the game they claim to replay, a weights file
//! reproduces the baseline it spells out, and the daily record adds up to the metrics.

use a2c::backtest::{backtest, BacktestSettings, BuyAndHold, EqualWeight, Metrics, WeightsFile};
use a2c::env::portfolio::{Portfolio, PortfolioSettings, LOOKBACK};
use a2c::env::Env;
use a2c::market::trading::TradingRules;
use a2c::market::{load_folder, DateRange, LoadOptions, Market};
use chrono::NaiveDate;
use std::fmt::Write as _;
use std::path::Path;

fn date(text: &str) -> NaiveDate {
    NaiveDate::parse_from_str(text, "%Y-%m-%d").unwrap()
}

fn bundled(from: &str, to: Option<&str>) -> Market {
    let options = LoadOptions {
        range: DateRange {
            from: Some(date(from)),
            to: to.map(date),
        },
        ..LoadOptions::default()
    };
    load_folder(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("data/sp500"),
        &options,
    )
    .unwrap()
    .market
}

fn with_costs(bps: f64) -> TradingRules {
    TradingRules {
        cost_bps: bps,
        ..TradingRules::default()
    }
}

#[test]
fn a_backtest_pays_exactly_what_the_game_pays() {
    let market = bundled("2015-01-01", Some("2018-12-31"));
    let trading = with_costs(10.0);
    let settings = BacktestSettings {
        trading,
        ..BacktestSettings::default()
    };
    let result = backtest(&market, &mut EqualWeight, &settings, |_, _| {}).unwrap();
    let game_settings = PortfolioSettings {
        trading,
        ..PortfolioSettings::default()
    };
    let mut game = Portfolio::new(market.clone(), game_settings).unwrap();
    game.reset(Some(0));
    let action = vec![1.0 / 20.0; 20];
    let mut steps = 0;
    loop {
        let step = game.step(&action);
        let day = &result.days[steps];
        let trade = game.last_trade().unwrap();
        assert_eq!(step.reward, day.reward, "day {}", day.date);
        assert_eq!(trade.net_return, day.portfolio_return);
        assert_eq!(trade.turnover, day.turnover);
        steps += 1;
        if step.done() {
            break;
        }
    }
    // The game drops the last window; the backtest scores the last day too.
    assert_eq!(steps + 1, result.days.len());
    assert_eq!(result.days.len(), market.n_days() - LOOKBACK);
    // Daily rebalancing against the drift costs something every day.
    assert!(result.days[1..].iter().all(|d| d.turnover > 0.0));
}

#[test]
fn the_first_scored_day_is_the_101st_trading_day() {
    let market = bundled("2017-01-01", Some("2022-12-28"));
    let result = backtest(
        &market,
        &mut EqualWeight,
        &BacktestSettings::default(),
        |_, _| {},
    )
    .unwrap();
    // The trading days of 2017 from the file itself, with no help from the loader.
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("data/sp500/AAPL.csv"))
            .unwrap();
    let days: Vec<&str> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .filter(|d| *d >= "2017-01-01")
        .collect();
    assert_eq!(result.lookback_start.to_string(), days[0]);
    assert_eq!(result.days[0].date.to_string(), days[100]);
    assert_eq!(result.days.last().unwrap().date.to_string(), "2022-12-28");
    assert_eq!(result.days.len(), days.len() - 100);
}

#[test]
fn a_weights_file_of_equal_weights_is_the_equal_weight_baseline() {
    let market = bundled("2019-01-01", Some("2020-12-31"));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("equal.csv");
    // The columns in reverse order, to show that order does not matter.
    let tickers: Vec<&String> = market.tickers().iter().rev().collect();
    let mut text = String::from("date");
    for t in &tickers {
        write!(text, ",{t}").unwrap();
    }
    text.push('\n');
    for d in &market.dates()[LOOKBACK..] {
        write!(text, "{d}").unwrap();
        for _ in &tickers {
            text.push_str(",0.05");
        }
        text.push('\n');
    }
    std::fs::write(&path, text).unwrap();
    let settings = BacktestSettings {
        trading: with_costs(25.0),
        ..BacktestSettings::default()
    };
    let mut file = WeightsFile::read(&path, &market).unwrap();
    let from_file = backtest(&market, &mut file, &settings, |_, _| {}).unwrap();
    let baseline = backtest(&market, &mut EqualWeight, &settings, |_, _| {}).unwrap();
    assert_eq!(from_file.days, baseline.days);
    assert_eq!(from_file.name, "equal.csv");

    // A file with a ticker the data lacks, or a missing day, is refused with its line.
    std::fs::write(&path, "date,AAPL,TSLA\n2020-01-02,0,0\n").unwrap();
    let e = WeightsFile::read(&path, &market).unwrap_err().to_string();
    assert!(e.contains("line 1: ticker TSLA is not in the data"), "{e}");
    std::fs::write(&path, "date,AAPL\n2020-01-02,0\n").unwrap();
    let e = WeightsFile::read(&path, &market).unwrap_err().to_string();
    let first_scored = market.dates()[LOOKBACK];
    assert!(
        e.contains(&format!("has no line for {first_scored}")),
        "{e}"
    );
}

#[test]
fn the_daily_record_adds_up_to_the_metrics() {
    let market = bundled("2017-01-01", None);
    let settings = BacktestSettings {
        trading: with_costs(10.0),
        ..BacktestSettings::default()
    };
    let result = backtest(&market, &mut BuyAndHold::default(), &settings, |_, _| {}).unwrap();
    let csv = result.daily_csv();
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').skip(1).map(|x| x.parse().unwrap()).collect())
        .collect();
    let mut equity = 1.0;
    for row in &rows {
        equity *= 1.0 + row[0];
        assert_eq!(equity, row[1]);
    }
    let m = &result.metrics;
    assert_eq!(m.total_return, equity - 1.0);
    let column = |k: usize| rows.iter().map(|r| r[k]).collect::<Vec<f64>>();
    assert_eq!(*m, Metrics::compute(&column(0), &column(2), &column(3)));
    // Buy and hold trades once: 100% turnover on the first day, then none.
    assert!((rows[0][2] - 1.0).abs() < 1e-15);
    assert!(rows[1..].iter().all(|r| r[2].abs() < 1e-12));
    // The first day pays 10 bps on the whole purchase.
    let gross: f64 = market.row(LOOKBACK).iter().sum::<f64>() / 20.0;
    assert!((rows[0][0] - (gross - 0.001)).abs() < 1e-15);
}

#[test]
fn a_bankrupt_portfolio_stops_at_its_ruin_without_ratios() {
    // +1 in every stock (gross exposure 20, allowed without a limit) through 2008: the
    // portfolio loses everything in the autumn.
    let market = bundled("2007-06-01", Some("2009-12-31"));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("leverage.csv");
    let mut text = String::from("date");
    for t in market.tickers() {
        write!(text, ",{t}").unwrap();
    }
    text.push('\n');
    for d in &market.dates()[LOOKBACK..] {
        write!(text, "{d}").unwrap();
        for _ in market.tickers() {
            text.push_str(",1");
        }
        text.push('\n');
    }
    std::fs::write(&path, text).unwrap();
    let mut file = WeightsFile::read(&path, &market).unwrap();
    let result = backtest(&market, &mut file, &BacktestSettings::default(), |_, _| {}).unwrap();
    let ruin = result.ruined_on.expect("the account is ruined");
    let last = result.days.last().unwrap();
    assert_eq!(last.date, ruin);
    assert_eq!(last.equity, 0.0);
    assert!(result.days.iter().all(|d| d.portfolio_return >= -1.0));
    assert!(result.days.len() < market.n_days() - LOOKBACK);
    let m = &result.metrics;
    assert_eq!((m.total_return, m.max_drawdown), (-1.0, 1.0));
    assert_eq!((m.sharpe, m.sortino, m.calmar), (None, None, None));
    // Equal weight over the same days is never ruined.
    let baseline = backtest(
        &market,
        &mut EqualWeight,
        &BacktestSettings::default(),
        |_, _| {},
    );
    assert_eq!(baseline.unwrap().ruined_on, None);
}
