//! A policy read from a CSV file of dated weights.
//!
//! The file's header is `date,TICKER1,TICKER2,...`; its tickers are the policy's universe.
//! Each further line holds a date (`YYYY-MM-DD`) and one weight in `[-1, 1]` per ticker. The
//! line dated `D` holds the weights that earn day `D`'s return, that is, the weights decided at
//! the close of the trading day before `D`. Every scored day of the backtest needs a line;
//! lines outside the scored days are ignored.

use super::{AllocationPolicy, Decision};
use crate::env::portfolio::LOOKBACK;
use crate::error::{Error, Result};
use crate::market::file::parse_iso_date;
use crate::market::Market;
use chrono::NaiveDate;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Dated weights from a CSV file; see the [module documentation](self).
#[derive(Debug, Clone, PartialEq)]
pub struct WeightsFile {
    path: PathBuf,
    name: String,
    /// The universe, sorted.
    tickers: Vec<String>,
    /// For each date, its weights in the order of `tickers`, and its line.
    rows: BTreeMap<NaiveDate, (usize, Vec<f64>)>,
}

impl WeightsFile {
    /// Reads the weights at `path` and checks them against `data`: every ticker must be in the
    /// data, and every day that a backtest of the file's universe over `data` scores must have
    /// a line. Every problem is a [`Error::BadFile`] naming the line and column.
    pub fn read(path: &Path, data: &Market) -> Result<WeightsFile> {
        let bytes = std::fs::read(path)
            .map_err(|e| Error::bad_file(path, format!("cannot be read: {e}")))?;
        let text = std::str::from_utf8(&bytes).map_err(|e| {
            let at = e.valid_up_to();
            let line = 1 + bytes[..at].iter().filter(|b| **b == b'\n').count();
            Error::bad_file(path, format!("line {line}: is not UTF-8 text (byte {at})"))
        })?;
        let file = Self::parse(path, text)?;
        file.check_against(data)?;
        Ok(file)
    }

    /// Parses the text of a weights file, without looking at any data.
    fn parse(path: &Path, text: &str) -> Result<WeightsFile> {
        let bad = |message: String| Error::bad_file(path, message);
        let mut lines = crate::market::file::content_lines(text);
        let (header_line, header) = lines
            .next()
            .ok_or_else(|| bad("is empty; expected a header `date,TICKER1,TICKER2,...`".into()))?;
        let columns: Vec<&str> = header.split(',').map(str::trim).collect();
        if !columns[0].eq_ignore_ascii_case("date") {
            return Err(bad(format!(
                "line {header_line}: the first column must be `date`, not `{}` (header `date,TICKER1,TICKER2,...`)",
                columns[0]
            )));
        }
        let header_tickers: Vec<String> = columns[1..]
            .iter()
            .map(|t| t.to_ascii_uppercase())
            .collect();
        if header_tickers.is_empty() || header_tickers.iter().any(String::is_empty) {
            return Err(bad(format!(
                "line {header_line}: expected one ticker per column after `date`, found `{header}`"
            )));
        }
        let mut tickers = header_tickers.clone();
        tickers.sort();
        if let Some(w) = tickers.windows(2).find(|w| w[0] == w[1]) {
            return Err(bad(format!(
                "line {header_line}: the ticker {} appears twice",
                w[0]
            )));
        }
        // Where each header column goes in the sorted order.
        let slot: Vec<usize> = header_tickers
            .iter()
            .map(|t| {
                tickers
                    .binary_search(t)
                    .expect("a header ticker is in the sorted list")
            })
            .collect();
        let mut rows = BTreeMap::new();
        for (number, line) in lines {
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            if fields.len() != columns.len() {
                return Err(bad(format!(
                    "line {number}: expected {} fields as in the header, found {}",
                    columns.len(),
                    fields.len()
                )));
            }
            let date = parse_iso_date(fields[0]).ok_or_else(|| {
                bad(format!(
                    "line {number}: date `{}` is not a valid date in the form YYYY-MM-DD",
                    fields[0]
                ))
            })?;
            let mut weights = vec![0.0; tickers.len()];
            for ((text, ticker), slot) in fields[1..].iter().zip(&header_tickers).zip(&slot) {
                weights[*slot] = match text.parse::<f64>() {
                    Ok(w) if (-1.0..=1.0).contains(&w) => w,
                    Ok(w) => {
                        return Err(bad(format!(
                            "line {number}, column {ticker}: weight {w} is outside [-1, 1]"
                        )))
                    }
                    Err(_) => {
                        return Err(bad(format!(
                            "line {number}, column {ticker}: `{text}` is not a number"
                        )))
                    }
                };
            }
            if let Some((earlier, _)) = rows.insert(date, (number, weights)) {
                return Err(bad(format!(
                    "line {number}: duplicate date {date} (also on line {earlier})"
                )));
            }
        }
        Ok(WeightsFile {
            path: path.to_path_buf(),
            name: path.file_name().map_or_else(
                || path.display().to_string(),
                |n| n.to_string_lossy().into(),
            ),
            tickers,
            rows,
        })
    }

    /// Checks the tickers and the dates against the data.
    fn check_against(&self, data: &Market) -> Result<()> {
        let bad = |message: String| Error::bad_file(&self.path, message);
        let columns = data.columns_of(&self.tickers).map_err(|t| {
            let known = data.tickers();
            let mut list = known[..known.len().min(12)].join(", ");
            if known.len() > 12 {
                list.push_str(", ...");
            }
            bad(format!(
                "line 1: ticker {t} is not in the data (which has {} stocks: {list})",
                known.len()
            ))
        })?;
        let universe = data.select(&columns);
        let Some(scored) = universe.dates().get(LOOKBACK..).filter(|s| !s.is_empty()) else {
            // Too short to backtest; the backtest itself says so.
            return Ok(());
        };
        let (first, last) = (scored[0], scored[scored.len() - 1]);
        for (date, (line, _)) in self.rows.range(first..=last) {
            if scored.binary_search(date).is_err() {
                return Err(bad(format!(
                    "line {line}: {date} is not a trading day of the data"
                )));
            }
        }
        let missing: Vec<&NaiveDate> = scored
            .iter()
            .filter(|d| !self.rows.contains_key(d))
            .collect();
        if let Some(first_missing) = missing.first() {
            return Err(bad(format!(
                "has no line for {first_missing}, one of {} scored days without weights (the backtest scores {first} to {last}, after {LOOKBACK} days of lookback)",
                missing.len()
            )));
        }
        Ok(())
    }
}

impl AllocationPolicy for WeightsFile {
    fn name(&self) -> &str {
        &self.name
    }

    fn universe(&self) -> Option<&[String]> {
        Some(&self.tickers)
    }

    fn weights(&mut self, decision: &Decision<'_>) -> Result<Vec<f64>> {
        if decision.tickers != self.tickers {
            return Err(Error::Argument(format!(
                "{}: asked for weights of {} instead of its own tickers",
                self.path.display(),
                decision.tickers.join(",")
            )));
        }
        self.rows
            .get(&decision.date)
            .map(|(_, w)| w.clone())
            .ok_or_else(|| {
                Error::bad_file(
                    &self.path,
                    format!("has no line for {}, a scored day", decision.date),
                )
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two stocks, B and A, over 102 days from 2020-01-01: days 100 and 101 are scored.
    fn data() -> Market {
        let start = NaiveDate::from_ymd_opt(2020, 1, 1).unwrap();
        let dates = (0..102).map(|d| start + chrono::Days::new(d)).collect();
        Market::from_returns(vec!["B".into(), "A".into()], dates, vec![0.0; 204]).unwrap()
    }

    fn read(text: &str) -> Result<WeightsFile> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("w.csv");
        std::fs::write(&path, text).unwrap();
        WeightsFile::read(&path, &data())
    }

    fn problem(text: &str) -> String {
        let e = read(text).unwrap_err();
        assert!(e.is_bad_input());
        e.to_string()
    }

    #[test]
    fn reads_weights_in_any_column_order() {
        let mut file =
            read("date,b,A\n2020-04-10,0.25,-0.5\n2020-04-11,1,0\n1999-01-01,0,0\n").unwrap();
        assert_eq!(file.name(), "w.csv");
        assert_eq!(file.universe().unwrap(), ["A", "B"]);
        let tickers = ["A".to_string(), "B".into()];
        let decision = Decision {
            date: NaiveDate::from_ymd_opt(2020, 4, 10).unwrap(),
            tickers: &tickers,
            observation: &[],
            holdings: &[0.0; 2],
            available: &[true; 2],
        };
        assert_eq!(file.weights(&decision).unwrap(), [-0.5, 0.25]);
    }

    #[test]
    fn every_problem_names_its_line() {
        assert!(problem("").contains("is empty"));
        assert!(problem("day,A\n").contains("line 1: the first column must be `date`"));
        assert!(problem("date\n").contains("line 1: expected one ticker"));
        assert!(problem("date,A,a\n").contains("line 1: the ticker A appears twice"));
        let unknown = problem("date,A,ZZZ\n2020-04-10,0,0\n2020-04-11,0,0\n");
        assert!(
            unknown.contains("line 1: ticker ZZZ is not in the data (which has 2 stocks: A, B)")
        );
        let text = problem("date,A,B\n2020-04-10,0,abc\n");
        assert!(
            text.ends_with("line 2, column B: `abc` is not a number"),
            "{text}"
        );
        assert!(problem("date,A,B\n2020-04-10,0,NaN\n").contains("weight NaN is outside"));
        assert!(problem("date,A,B\n2020-04-10,1.5,0\n")
            .contains("column A: weight 1.5 is outside [-1, 1]"));
        assert!(problem("date,A,B\n2020-04-10,0\n").contains("line 2: expected 3 fields"));
        assert!(problem("date,A,B\n10/04/2020,0,0\n").contains("line 2: date `10/04/2020`"));
        let dup = problem("date,A,B\n2020-04-10,0,0\n2020-04-10,0,0\n");
        assert!(dup.contains("line 3: duplicate date 2020-04-10 (also on line 2)"));
        let missing = problem("date,A,B\n2020-04-10,0,0\n");
        assert!(
            missing.contains("has no line for 2020-04-11, one of 1 scored days without weights"),
            "{missing}"
        );
        let e = problem("date,A,B\n2020-04-10,0,0\n2020-04-11,0,0\n2020-04-10,1,1\n");
        assert!(e.contains("line 4: duplicate date"));
    }

    #[test]
    fn a_line_on_a_day_without_trading_is_refused() {
        // Drop day 100 of the data: the scored days are then days 101 and 102 of the calendar.
        let full = data();
        let dates: Vec<NaiveDate> = full
            .dates()
            .iter()
            .copied()
            .filter(|d| *d != full.dates()[100])
            .collect();
        let gap = Market::from_returns(vec!["A".into()], dates, vec![0.0; 101]).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("w.csv");
        std::fs::write(&path, "date,A\n2020-04-10,0\n2020-04-11,0\n").unwrap();
        // 2020-04-10 (day 100) is no longer a trading day, but it is before the first scored
        // day 2020-04-11, so it is ignored; the file covers the one scored day.
        assert!(WeightsFile::read(&path, &gap).is_ok());
        let start = NaiveDate::from_ymd_opt(2020, 1, 1).unwrap();
        let dates = (0..103)
            .filter(|d| *d != 101)
            .map(|d| start + chrono::Days::new(d))
            .collect();
        let holed = Market::from_returns(vec!["A".into()], dates, vec![0.0; 102]).unwrap();
        std::fs::write(&path, "date,A\n2020-04-10,0\n2020-04-11,0\n2020-04-12,0\n").unwrap();
        let e = WeightsFile::read(&path, &holed).unwrap_err().to_string();
        assert!(
            e.contains("line 3: 2020-04-11 is not a trading day of the data"),
            "{e}"
        );
    }
}
