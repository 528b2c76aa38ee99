//! The market data and the portfolio game end to end: the game on the bundled data against an
//! independent reimplementation of docs/reference.md section 3, and the loader on the layouts and the
//! corrupt files of real dumps.

use a2c::env::portfolio::{Portfolio, PortfolioSettings};
use a2c::env::Env;
use a2c::market::{load_folder, DateRange, LoadOptions};
use chrono::NaiveDate;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn bundled() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data/sp500")
}

/// docs/reference.md section 3, written again from scratch with the standard library only: read every
/// `TICKER.csv` (`Date,Close`), keep the closes from 2005-01-01 on, outer-join on the sorted
/// dates, carry missing prices forward, take `p_t / p_{t-1} - 1` (0 where it does not exist).
/// Returns the sorted tickers and the return matrix, one row per day.
fn reference_returns(dir: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut stocks: BTreeMap<String, BTreeMap<String, f64>> = BTreeMap::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_str().unwrap().to_string();
        let Some(ticker) = name.strip_suffix(".csv") else {
            continue;
        };
        let text = std::fs::read_to_string(&path).unwrap();
        let mut closes = BTreeMap::new();
        for line in text.lines().skip(1) {
            let (date, close) = line.split_once(',').unwrap();
            // ISO dates compare correctly as text.
            if date >= "2005-01-01" {
                closes.insert(date.to_string(), close.parse::<f64>().unwrap());
            }
        }
        stocks.insert(ticker.to_string(), closes);
    }
    let dates: BTreeSet<&String> = stocks.values().flat_map(|c| c.keys()).collect();
    let tickers: Vec<String> = stocks.keys().cloned().collect();
    let mut last: Vec<Option<f64>> = vec![None; tickers.len()];
    let mut rows = Vec::new();
    for date in dates {
        let row = tickers
            .iter()
            .enumerate()
            .map(|(j, t)| {
                let previous = last[j];
                let today = stocks[t].get(date).copied().or(previous);
                last[j] = today;
                match (previous, today) {
                    (Some(p0), Some(p1)) => p1 / p0 - 1.0,
                    _ => 0.0,
                }
            })
            .collect();
        rows.push(row);
    }
    (tickers, rows)
}

/// The book's reward for the list of portfolio returns so far.
fn reference_reward(returns: &[f64]) -> f64 {
    if returns.len() < 20 {
        return 0.0;
    }
    let last = &returns[returns.len() - 20..];
    let mean = last.iter().sum::<f64>() / 20.0;
    let std = (last.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / 20.0).sqrt();
    mean / (std + 1e-4)
}

#[test]
fn the_game_matches_an_independent_reimplementation_of_the_spec() {
    let (tickers, rows) = reference_returns(&bundled());
    assert_eq!(tickers.len(), 20);
    let n_days = rows.len();

    // The reference episode: windows i in 0..n_days - 101, scored on row i + 100.
    let weight = 1.0 / 20.0;
    let mut portfolio_returns = Vec::new();
    let mut expected = Vec::new();
    for i in 0..n_days - 101 {
        let next = &rows[i + 100];
        portfolio_returns.push(next.iter().map(|r| weight * r).sum::<f64>());
        expected.push(reference_reward(&portfolio_returns));
    }

    let loaded = load_folder(&bundled(), &LoadOptions::default()).unwrap();
    assert!(loaded.skipped.is_empty());
    let mut game = Portfolio::new(loaded.market, PortfolioSettings::default()).unwrap();
    let first = game.reset(Some(0));
    assert_eq!(game.tickers(), tickers);
    let flat: Vec<f64> = rows[..100].iter().flatten().copied().collect();
    assert_eq!(first.len(), flat.len());
    for (a, b) in first.iter().zip(&flat) {
        assert!((a - b).abs() <= 1e-15, "{a} vs {b}");
    }
    let action = vec![weight; 20];
    let mut rewards = Vec::new();
    loop {
        let step = game.step(&action);
        rewards.push(step.reward);
        if step.done() {
            assert!(step.terminated && !step.truncated);
            break;
        }
    }
    assert_eq!(rewards.len(), expected.len());
    assert!(rewards.len() > 4000, "{} steps", rewards.len());
    let mut worst: f64 = 0.0;
    for (i, (got, want)) in rewards.iter().zip(&expected).enumerate() {
        let error = (got - want).abs();
        assert!(error <= 1e-12, "step {i}: {got} vs {want}");
        worst = worst.max(error);
    }
    // The rewards are not trivially zero.
    assert!(expected.iter().filter(|r| r.abs() > 0.1).count() > 1000);
    assert!(worst <= 1e-12);
}

fn write(dir: &Path, name: &str, contents: &[u8]) {
    std::fs::write(dir.join(name), contents).unwrap();
}

fn date(text: &str) -> NaiveDate {
    NaiveDate::parse_from_str(text, "%Y-%m-%d").unwrap()
}

fn small(min_stocks: usize) -> LoadOptions {
    LoadOptions {
        min_days: 1,
        min_stocks,
        ..LoadOptions::default()
    }
}

#[test]
fn the_kaggle_layout_is_read_with_tickers_from_file_names() {
    let dir = tempfile::tempdir().unwrap();
    let header = "Date,Open,High,Low,Close,Volume,OpenInt\n";
    let aapl = format!(
        "{header}2004-12-31,1,1,1,3.0,100,0\n2005-01-03,1,1,1,3.3,100,0\n2005-01-04,1,1,1,3.0,100,0\n"
    );
    let msft = format!("{header}2005-01-03,1,1,1,20,7,0\n2005-01-04,1,1,1,21,7,0\n");
    write(dir.path(), "aapl.us.txt", aapl.as_bytes());
    write(dir.path(), "msft.us.txt", msft.as_bytes());
    let loaded = load_folder(dir.path(), &small(2)).unwrap();
    let m = loaded.market;
    assert_eq!(m.tickers(), ["AAPL", "MSFT"]);
    assert_eq!(m.dates(), [date("2005-01-03"), date("2005-01-04")]);
    // Cut at 2005-01-01 before the returns: AAPL's first day in range has return 0, although
    // 2004-12-31 is in the file.
    assert_eq!(m.row(0), [0.0, 0.0]);
    assert_eq!(m.row(1), [3.0 / 3.3 - 1.0, 21.0 / 20.0 - 1.0]);
}

#[test]
fn yahoo_files_use_the_adjusted_close_unless_told_otherwise() {
    let dir = tempfile::tempdir().unwrap();
    let text = "Date,Open,High,Low,Close,Adj Close,Volume\n\
                2020-01-02,1,1,1,100,50,9\n2020-01-03,1,1,1,110,60,9\n";
    write(dir.path(), "SPY.csv", text.as_bytes());
    let mut options = small(1);
    options.range = DateRange {
        from: None,
        to: None,
    };
    let adjusted = load_folder(dir.path(), &options).unwrap().market;
    assert_eq!(adjusted.row(1), [60.0 / 50.0 - 1.0]);
    options.price_column = Some("Close".into());
    let close = load_folder(dir.path(), &options).unwrap().market;
    assert_eq!(close.row(1), [110.0 / 100.0 - 1.0]);
}

#[test]
fn each_corrupt_file_is_skipped_with_its_problem() {
    let dir = tempfile::tempdir().unwrap();
    let good = b"Date,Close\n2005-01-03,10\n2005-01-04,11\n";
    write(dir.path(), "GOOD.csv", good);
    write(dir.path(), "EMPTY.csv", b"");
    write(
        dir.path(),
        "GARBAGE.csv",
        b"Date,Close\n2005-01-03,10\n<html>oops</html>\n",
    );
    write(dir.path(), "NOCLOSE.csv", b"Date,Open\n2005-01-03,10\n");
    write(dir.path(), "WORD.csv", b"Date,Close\n2005-01-03,ten\n");
    write(
        dir.path(),
        "UNSORTED.csv",
        b"Date,Close\n2005-01-04,10\n2005-01-03,11\n",
    );
    write(
        dir.path(),
        "TWICE.csv",
        b"Date,Close\n2005-01-03,10\n2005-01-03,11\n",
    );
    write(dir.path(), "LATIN1.csv", b"Date,Close\n2005-01-03,10\xe9\n");
    write(dir.path(), "ZERO.csv", b"Date,Close\n2005-01-03,0\n");
    write(dir.path(), "notes.md", b"not a price file");
    let loaded = load_folder(dir.path(), &small(1)).unwrap();
    assert_eq!(loaded.market.tickers(), ["GOOD"]);
    let reasons: BTreeMap<String, String> = loaded
        .skipped
        .iter()
        .map(|s| {
            let name = s.path.file_name().unwrap().to_string_lossy().into_owned();
            (name, s.reason.clone())
        })
        .collect();
    let expect = [
        ("EMPTY.csv", "is empty"),
        ("GARBAGE.csv", "line 3: expected 2 comma-separated fields"),
        (
            "NOCLOSE.csv",
            "has neither an `Adj Close` nor a `Close` column",
        ),
        ("WORD.csv", "line 2: Close `ten` is not a number"),
        (
            "UNSORTED.csv",
            "line 3: date 2005-01-03 comes after 2005-01-04 on line 2",
        ),
        (
            "TWICE.csv",
            "line 3: duplicate date 2005-01-03 (also on line 2)",
        ),
        ("LATIN1.csv", "line 2: is not UTF-8 text"),
        (
            "ZERO.csv",
            "line 2: Close `0` is not a price from 1e-9 to 1e12",
        ),
    ];
    assert_eq!(reasons.len(), expect.len(), "{reasons:?}");
    for (file, reason) in expect {
        assert!(
            reasons[file].starts_with(reason),
            "{file}: {}",
            reasons[file]
        );
    }
    // Each skipped file is named with its path in the message a user sees.
    let shown = loaded.skipped[0].to_string();
    assert!(shown.contains(dir.path().to_str().unwrap()) && shown.contains(": "));
}

#[test]
fn too_few_usable_files_for_the_universe_is_an_error_naming_the_skipped_ones() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "A.csv", b"Date,Close\n2005-01-03,10\n");
    write(dir.path(), "B.csv", b"Date,Close\n2005-01-03,x\n");
    let e = load_folder(dir.path(), &small(2)).unwrap_err();
    assert!(e.is_bad_input());
    let message = e.to_string();
    assert!(message.contains("holds 1 usable price file"), "{message}");
    assert!(
        message.contains("B.csv: line 2: Close `x` is not a number"),
        "{message}"
    );
}

#[test]
fn a_gap_in_one_stock_is_carried_forward_and_counts_when_trading_resumes() {
    let dir = tempfile::tempdir().unwrap();
    write(
        dir.path(),
        "A.csv",
        b"Date,Close\n2005-01-03,10\n2005-01-04,11\n2005-01-05,12\n2005-01-06,13\n",
    );
    // B misses 01-04 and 01-05.
    write(
        dir.path(),
        "B.csv",
        b"Date,Close\n2005-01-03,50\n2005-01-06,40\n",
    );
    let m = load_folder(dir.path(), &small(2)).unwrap().market;
    assert_eq!(m.n_days(), 4);
    let b: Vec<f64> = (0..4).map(|t| m.row(t)[1]).collect();
    // Carried forward: 0 on the missing days; the whole move 40/50 - 1 on 01-06.
    assert_eq!(b, [0.0, 0.0, 0.0, 40.0 / 50.0 - 1.0]);
    let a: Vec<f64> = (0..4).map(|t| m.row(t)[0]).collect();
    assert_eq!(
        a,
        [0.0, 11.0 / 10.0 - 1.0, 12.0 / 11.0 - 1.0, 13.0 / 12.0 - 1.0]
    );
}

#[test]
fn a_stock_that_starts_late_has_zero_returns_until_its_second_day() {
    let dir = tempfile::tempdir().unwrap();
    write(
        dir.path(),
        "A.csv",
        b"Date,Close\n2005-01-03,10\n2005-01-04,11\n2005-01-05,12\n",
    );
    write(
        dir.path(),
        "B.csv",
        b"Date,Close\n2005-01-04,5\n2005-01-05,6\n",
    );
    let m = load_folder(dir.path(), &small(2)).unwrap().market;
    let b: Vec<f64> = (0..3).map(|t| m.row(t)[1]).collect();
    assert_eq!(b, [0.0, 0.0, 6.0 / 5.0 - 1.0]);
}

#[test]
fn an_end_date_cuts_every_stock() {
    let options = LoadOptions {
        range: DateRange {
            from: Some(date("2017-01-01")),
            to: Some(date("2017-12-31")),
        },
        ..LoadOptions::default()
    };
    let m = load_folder(&bundled(), &options).unwrap().market;
    assert_eq!(m.dates()[0], date("2017-01-03"));
    assert_eq!(*m.dates().last().unwrap(), date("2017-12-29"));
    assert_eq!(m.n_days(), 251);
    assert!(m.row(0).iter().all(|r| *r == 0.0));
}
