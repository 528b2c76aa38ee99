//! Cost of the market data and of the portfolio game: loading the bundled data, loading 100
//! files of 20 years (Kaggle layout), and one step of the game at N = 20 and N = 100 stocks.
//!
//! Run with `cargo bench --bench market`.

use a2c::env::portfolio::{Portfolio, PortfolioSettings};
use a2c::env::Env;
use a2c::market::{load_folder, DateRange, LoadOptions, Market};
use chrono::{Datelike, NaiveDate};
use criterion::{criterion_group, criterion_main, Criterion};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn bundled() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data/sp500")
}

/// Writes `files` Kaggle-layout files of `days` weekdays each from 2000-01-03 into `dir`.
fn write_kaggle_folder(dir: &Path, files: usize, days: usize) {
    let start = NaiveDate::from_ymd_opt(2000, 1, 3).unwrap();
    let weekdays: Vec<NaiveDate> = start
        .iter_days()
        .filter(|d| d.weekday().number_from_monday() <= 5)
        .take(days)
        .collect();
    for f in 0..files {
        let mut text = String::from("Date,Open,High,Low,Close,Volume,OpenInt\n");
        let mut price = 10.0 + f as f64;
        for (i, d) in weekdays.iter().enumerate() {
            price *= 1.0 + 0.01 * (((i * 31 + f * 17) % 21) as f64 - 10.0) / 10.0;
            writeln!(
                text,
                "{d},{price:.4},{price:.4},{price:.4},{price:.4},1000,0"
            )
            .unwrap();
        }
        std::fs::write(dir.join(format!("s{f:03}.us.txt")), text).unwrap();
    }
}

/// 100 stocks made from the 20 bundled ones: stock `k` has the returns of bundled stock
/// `k % 20`, shifted by `37 * (k / 20)` days (cyclically), so that no two columns are equal.
fn synthetic_100(market: &Market) -> Market {
    let (days, n) = (market.n_days(), market.n_stocks());
    let returns = (0..days)
        .flat_map(|t| (0..100).map(move |k| (t, k)))
        .map(|(t, k)| market.returns()[((t + 37 * (k / n)) % days) * n + k % n])
        .collect();
    let tickers = (0..100).map(|k| format!("S{k:03}")).collect();
    Market::from_returns(tickers, market.dates().to_vec(), returns).unwrap()
}

/// Steps `game` with equal weights, starting a new episode when one ends.
fn step_forever(c: &mut Criterion, name: &str, mut game: Portfolio) {
    let n = game.tickers().len();
    let action = vec![1.0 / n as f64; n];
    game.reset(Some(0));
    c.bench_function(name, |b| {
        b.iter(|| {
            let step = game.step(&action);
            if step.done() {
                game.reset(None);
            }
            step.reward
        })
    });
}

fn market(c: &mut Criterion) {
    let options = LoadOptions::default();
    c.bench_function("load_bundled_20_stocks", |b| {
        b.iter(|| load_folder(&bundled(), &options).unwrap())
    });

    let dir = tempfile::tempdir().unwrap();
    write_kaggle_folder(dir.path(), 100, 20 * 252);
    let all_dates = LoadOptions {
        range: DateRange {
            from: None,
            to: None,
        },
        ..LoadOptions::default()
    };
    c.bench_function("load_100_files_of_20_years", |b| {
        b.iter(|| load_folder(dir.path(), &all_dates).unwrap())
    });

    let loaded = load_folder(&bundled(), &options).unwrap().market;
    let settings = PortfolioSettings::default();
    step_forever(
        c,
        "portfolio_step_n20",
        Portfolio::new(loaded.clone(), settings).unwrap(),
    );
    step_forever(
        c,
        "portfolio_step_n100",
        Portfolio::new(synthetic_100(&loaded), settings).unwrap(),
    );
}

criterion_group!(benches, market);
criterion_main!(benches);
