//! Backtests on the bundled data: they agree with the game they claim to replay, a weights file
//! reproduces the baseline it spells out, and the daily record adds up to the metrics.

use a2c::backtest::{
    backtest, AgentPolicy, AllocationPolicy, BacktestSettings, BuyAndHold, Decision,
    EnsemblePolicy, EqualWeight, Metrics, WeightsFile,
};
use a2c::config::Config;
use a2c::env::portfolio::{Portfolio, PortfolioSettings, Reward, LOOKBACK};
use a2c::env::Env;
use a2c::market::trading::{Allocation, TradingRules};
use a2c::market::{load_folder, DateRange, LoadOptions, Market};
use a2c::policy::ActorCritic;
use a2c::run::trading::{self, TradingDetails};
use a2c::run::{Checkpoint, Metadata, TrainingProgress};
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
    assert_eq!(
        *m,
        Metrics::compute(&column(0), 0.0, &column(2), &column(3))
    );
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

/// A residual game (or agent) and the equal-weight baseline, traded by the same rules.
fn relative_rules() -> TradingRules {
    TradingRules {
        cost_bps: 10.0,
        max_gross_exposure: Some(1.0),
        ..TradingRules::default()
    }
}

#[test]
fn the_residual_game_at_zero_tilt_is_the_equal_weight_baseline_day_for_day() {
    let market = bundled("2015-01-01", Some("2017-12-31"));
    let trading = relative_rules();
    let settings = BacktestSettings {
        trading,
        reward: Reward::ExcessLogReturn,
        ..BacktestSettings::default()
    };
    let baseline = backtest(&market, &mut EqualWeight, &settings, |_, _| {}).unwrap();
    let game_settings = PortfolioSettings {
        trading,
        allocation: Allocation::Residual { max_tilt: 1.0 },
        reward: Reward::ExcessLogReturn,
        ..PortfolioSettings::default()
    };
    let mut game = Portfolio::new(market.clone(), game_settings).unwrap();
    game.reset(Some(0));
    let mut steps = 0;
    loop {
        let step = game.step(&[0.0; 20]);
        let day = &baseline.days[steps];
        let trade = game.last_trade().unwrap();
        assert_eq!(trade.net_return, day.portfolio_return, "day {}", day.date);
        assert_eq!(trade.turnover, day.turnover, "day {}", day.date);
        // Equal weight against itself: no excess, in the game and in the backtest.
        assert_eq!(step.reward, 0.0);
        assert_eq!(day.reward, 0.0);
        steps += 1;
        if step.done() {
            break;
        }
    }
    assert_eq!(steps + 1, baseline.days.len());
    // A tilt changes the days, and the excess reward sees it.
    game.reset(Some(0));
    let mut tilt = vec![0.0; 20];
    tilt[0] = 1.0;
    tilt[1] = -1.0;
    let step = game.step(&tilt);
    assert_ne!(
        game.last_trade().unwrap().net_return,
        baseline.days[0].portfolio_return
    );
    assert_ne!(step.reward, 0.0);
}

/// A fresh trading agent for the 20 bundled stocks with a small trunk, its weights drawn from
/// `seed`, allocating by `allocation`, under the preset's gross-exposure limit of 1 or
/// `limit`; with `zero_mean` its mean head is all zeros (a mean action of exactly 0).
fn agent(seed: u64, allocation: &str, limit: Option<f64>, zero_mean: bool) -> AgentPolicy {
    let limit = format!("max_gross_exposure={:?}", limit.unwrap_or(1.0));
    let allocation = format!("allocation={allocation}");
    agent_with(seed, &[&allocation, &limit], zero_mean)
}

/// [`agent`] with the settings `overrides` (`KEY=VALUE`) over the a2c trade preset.
fn agent_with(seed: u64, overrides: &[&str], zero_mean: bool) -> AgentPolicy {
    let (_, mut config) = Config::load_trade(Some("a2c"), None).unwrap();
    let seed = format!("seed={seed}");
    for assignment in [seed.as_str(), "lstm_units=[8]"].iter().chain(overrides) {
        config = config.apply_override(assignment).unwrap();
    }
    let model = trading::new_model(&config, 20).unwrap();
    if zero_mean {
        for (name, var) in model.named_vars() {
            if name.contains("mean") {
                var.set(&var.as_tensor().zeros_like().unwrap()).unwrap();
            }
        }
    }
    let tickers = bundled("2015-01-01", Some("2015-12-31")).tickers().to_vec();
    let details = TradingDetails {
        data_dir: "bundled:sp500".into(),
        tickers,
        market_stocks: 20,
        lookback: LOOKBACK,
    };
    let progress = TrainingProgress {
        episodes: 0,
        steps: 0,
        solved_at_episode: None,
        last_rolling_mean: None,
    };
    let checkpoint = Checkpoint {
        model,
        metadata: Metadata::new(details, &config, progress),
        path: "agent.json".into(),
    };
    AgentPolicy::new(checkpoint, &format!("agent {seed}"))
}

#[test]
fn a_residual_agent_with_a_zero_tilt_is_the_equal_weight_baseline_exactly() {
    let market = bundled("2016-01-01", Some("2016-12-31"));
    let settings = BacktestSettings {
        trading: relative_rules(),
        reward: Reward::ExcessLogReturn,
        ..BacktestSettings::default()
    };
    let residual = "{ residual = { max_tilt = 1.0 } }";
    let mut zero = agent(0, residual, None, true);
    let played = backtest(&market, &mut zero, &settings, |_, _| {}).unwrap();
    let baseline = backtest(&market, &mut EqualWeight, &settings, |_, _| {}).unwrap();
    assert_eq!(played.days, baseline.days);
    assert_eq!(played.metrics, baseline.metrics);
    // An untrained agent's small mean is a small tilt: near equal weight, not equal to it.
    let mut fresh = agent(0, residual, None, false);
    let near = backtest(&market, &mut fresh, &settings, |_, _| {}).unwrap();
    assert_ne!(near.days, baseline.days);
    let gap = (near.metrics.total_return - baseline.metrics.total_return).abs();
    assert!(gap < 0.05, "{gap}");
}

#[test]
fn an_ensemble_of_one_agent_is_that_agent_and_of_several_their_average() {
    let market = bundled("2016-01-01", Some("2016-12-31"));
    let settings = BacktestSettings {
        trading: relative_rules(),
        ..BacktestSettings::default()
    };
    let alone = backtest(
        &market,
        &mut agent(3, "\"direct\"", None, false),
        &settings,
        |_, _| {},
    )
    .unwrap();
    let labels = vec!["run3".to_string()];
    let mut one = EnsemblePolicy::new(
        "ensemble",
        vec![agent(3, "\"direct\"", None, false)],
        &labels,
    )
    .unwrap();
    let ensemble = backtest(&market, &mut one, &settings, |_, _| {}).unwrap();
    assert_eq!(ensemble.days, alone.days);
    // Two agents whose exposure limit of 0.5 binds on their near-equal weights: each day's
    // target is the limited allocation of their average action, which is not the average of
    // their limited weights.
    let wide = "{ residual = { max_tilt = 50.0 } }";
    let (a, b) = (
        agent(1, wide, Some(0.5), false),
        agent(2, wide, Some(0.5), false),
    );
    let labels = vec!["run1".to_string(), "run2".to_string()];
    let mut two = EnsemblePolicy::new("ensemble", vec![a, b], &labels).unwrap();
    let (a, b) = (
        agent(1, wide, Some(0.5), false),
        agent(2, wide, Some(0.5), false),
    );
    let tickers = market.tickers().to_vec();
    let decision = Decision {
        date: market.dates()[LOOKBACK],
        tickers: &tickers,
        observation: market.rows(0..LOOKBACK),
        holdings: &[0.0; 20],
        available: &[true; 20],
    };
    let (ma, mb) = (
        a.mean_action(&decision).unwrap(),
        b.mean_action(&decision).unwrap(),
    );
    let average: Vec<f64> = ma.iter().zip(&mb).map(|(x, y)| (x + y) / 2.0).collect();
    let weights = two.weights(&decision).unwrap();
    assert_eq!(
        weights,
        a.allocate(&average, &[true; 20], decision.observation)
    );
    let (wa, wb) = (
        a.allocate(&ma, &[true; 20], decision.observation),
        b.allocate(&mb, &[true; 20], decision.observation),
    );
    let naive: Vec<f64> = wa.iter().zip(&wb).map(|(x, y)| (x + y) / 2.0).collect();
    let gap: f64 = naive.iter().zip(&weights).map(|(x, y)| (x - y).abs()).sum();
    assert!(
        gap > 1e-6,
        "the limit binds, so the two averages differ: {gap}"
    );
    // Agents with an exposure coordinate average it too: 21 coordinates for 20 stocks.
    let exposure = ["exposure_action=true", "features=[\"market\"]"];
    let (a, b) = (
        agent_with(4, &exposure, false),
        agent_with(5, &exposure, false),
    );
    let (ma, mb) = (
        a.mean_action(&decision).unwrap(),
        b.mean_action(&decision).unwrap(),
    );
    assert_eq!(ma.len(), 21);
    let average: Vec<f64> = ma.iter().zip(&mb).map(|(x, y)| (x + y) / 2.0).collect();
    let labels = vec!["run4".to_string(), "run5".to_string()];
    let mut pair = EnsemblePolicy::new("ensemble", vec![a, b], &labels).unwrap();
    let weights = pair.weights(&decision).unwrap();
    let a = agent_with(4, &exposure, false);
    assert_eq!(
        weights,
        a.allocate(&average, &[true; 20], decision.observation)
    );
    assert_eq!(pair.last_action(), Some(average.as_slice()));
    // Members that allocate differently are refused, naming the member.
    let labels = vec!["run1".to_string(), "runs/residual".to_string()];
    let mixed = vec![
        agent(1, "\"direct\"", None, false),
        agent(2, "{ residual = { max_tilt = 1.0 } }", None, false),
    ];
    let e = EnsemblePolicy::new("ensemble", mixed, &labels)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("runs/residual")
            && e.contains(
                "allocates by allocation = { residual = { max_tilt = 1.0 } }, the first by \"direct\""
            ),
        "{e}"
    );
}
