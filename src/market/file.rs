//! Reading one file of daily prices.
//!
//! A price file is comma-separated text with a header line. It needs a `Date` column, whose
//! values are strict ISO dates (`YYYY-MM-DD`), and a price column: the one the user names, or
//! else `Adj Close` when the file has one (Yahoo), or else `Close` (the minimal `Date,Close`
//! layout and Kaggle's `Date,Open,High,Low,Close,Volume,OpenInt`). Column names are matched
//! without regard to case or surrounding spaces; other columns are ignored.
//!
//! Everything that can be wrong with a file is reported as a [`FileProblem`] naming the line,
//! so that a loader can skip the file and say why.

use crate::text::quote;
use chrono::NaiveDate;
use std::path::Path;

/// The daily prices of one stock, in the order of its file, dates strictly increasing.
#[derive(Debug, Clone, PartialEq)]
pub struct PriceSeries {
    /// The stock's ticker, e.g. `AAPL`.
    pub ticker: String,
    /// The trading days, strictly increasing.
    pub dates: Vec<NaiveDate>,
    /// The price on each of `dates`: finite and positive.
    pub prices: Vec<f64>,
}

impl PriceSeries {
    /// The part of the series dated from `from` to `to`, both inclusive (`None`: unbounded).
    pub fn between(&self, from: Option<NaiveDate>, to: Option<NaiveDate>) -> PriceSeries {
        let start = from.map_or(0, |d| self.dates.partition_point(|x| *x < d));
        let end = to.map_or(self.dates.len(), |d| {
            self.dates.partition_point(|x| *x <= d)
        });
        let end = end.max(start);
        PriceSeries {
            ticker: self.ticker.clone(),
            dates: self.dates[start..end].to_vec(),
            prices: self.prices[start..end].to_vec(),
        }
    }
}

/// Why a price file cannot be used: a sentence such as `line 7: price `abc` is not a number`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileProblem(pub String);

impl std::fmt::Display for FileProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// The ticker a file name stands for: the name without its `.csv` or `.txt` extension and
/// without Kaggle's `.us` market suffix, in upper case (`aapl.us.txt` and `AAPL.csv` are both
/// `AAPL`; `brk.b.csv` is `BRK.B`). `None` for files that are not price files by their
/// extension or are hidden.
pub fn ticker_of(path: &Path) -> Option<String> {
    let name = path.file_name()?.to_str()?;
    if name.starts_with('.') {
        return None;
    }
    let lower = name.to_ascii_lowercase();
    let stem_len = [".csv", ".txt"]
        .iter()
        .find(|ext| lower.ends_with(*ext))
        .map(|ext| name.len() - ext.len())?;
    let mut stem = &name[..stem_len];
    if stem.to_ascii_lowercase().ends_with(".us") {
        stem = &stem[..stem.len() - 3];
    }
    (!stem.is_empty()).then(|| stem.to_ascii_uppercase())
}

/// Reads and checks the price file at `path` for the stock `ticker`, taking prices from
/// `price_column` if given (see the [module documentation](self) for the default).
pub fn read_price_file(
    path: &Path,
    ticker: &str,
    price_column: Option<&str>,
) -> Result<PriceSeries, FileProblem> {
    let size = std::fs::metadata(path)
        .map_err(|e| FileProblem(format!("cannot be read: {e}")))?
        .len();
    if size > MAX_FILE_BYTES {
        return Err(FileProblem(format!(
            "is {size} bytes; price files above {MAX_FILE_BYTES} bytes are not read (a century \
             of daily prices is about 3 MB)"
        )));
    }
    let bytes = std::fs::read(path).map_err(|e| FileProblem(format!("cannot be read: {e}")))?;
    parse_prices(&bytes, ticker, price_column)
}

/// The largest price file read: far above any real daily series, and small enough that reading
/// one whole file into memory is harmless.
pub const MAX_FILE_BYTES: u64 = 256 * 1024 * 1024;

/// Parses the bytes of a price file (see [`read_price_file`]).
pub fn parse_prices(
    bytes: &[u8],
    ticker: &str,
    price_column: Option<&str>,
) -> Result<PriceSeries, FileProblem> {
    let problem = |message: String| Err(FileProblem(message));
    let text = match std::str::from_utf8(bytes) {
        Ok(text) => text,
        Err(e) => {
            let at = e.valid_up_to();
            let line = 1 + bytes[..at].iter().filter(|b| **b == b'\n').count();
            return problem(format!("line {line}: is not UTF-8 text (byte {at})"));
        }
    };
    let mut lines = content_lines(text);
    let Some((_, header)) = lines.next() else {
        return problem("is empty".into());
    };
    let columns: Vec<&str> = header.split(',').map(unquote).collect();
    let find = |name: &str| columns.iter().position(|c| c.eq_ignore_ascii_case(name));
    let Some(date_index) = find("Date") else {
        return problem(format!("has no `Date` column (header: {})", quote(header)));
    };
    let price_index = match price_column {
        Some(name) => find(name).ok_or_else(|| {
            FileProblem(format!(
                "has no `{name}` column, the chosen price column (header: {})",
                quote(header)
            ))
        })?,
        None => match find("Adj Close").or_else(|| find("Close")) {
            Some(i) => i,
            None => {
                return problem(format!(
                    "has neither an `Adj Close` nor a `Close` column (header: {})",
                    quote(header)
                ))
            }
        },
    };
    let price_name = columns[price_index];
    let mut series = PriceSeries {
        ticker: ticker.to_string(),
        dates: Vec::new(),
        prices: Vec::new(),
    };
    let mut previous_line = 0;
    for (number, line) in lines {
        let fields: Vec<&str> = line.split(',').map(unquote).collect();
        if fields.len() != columns.len() {
            return problem(format!(
                "line {number}: expected {} comma-separated fields as in the header, found {} (`{}`)",
                columns.len(),
                fields.len(),
                quote(line)
            ));
        }
        let date_text = fields[date_index];
        let Some(date) = parse_iso_date(date_text) else {
            return problem(format!(
                "line {number}: date `{}` is not a valid date in the form YYYY-MM-DD",
                quote(date_text)
            ));
        };
        let price_text = fields[price_index];
        let price = match price_text.parse::<f64>() {
            Ok(p) if (MIN_PRICE..=MAX_PRICE).contains(&p) => p,
            Ok(_) => {
                return problem(format!(
                    "line {number}: {price_name} `{}` is not a price from {MIN_PRICE:e} to {MAX_PRICE:e}",
                    quote(price_text)
                ))
            }
            Err(_) => {
                return problem(format!(
                    "line {number}: {price_name} `{}` is not a number",
                    quote(price_text)
                ))
            }
        };
        if let Some(last) = series.dates.last() {
            if date == *last {
                return problem(format!(
                    "line {number}: duplicate date {date} (also on line {previous_line})"
                ));
            }
            if date < *last {
                return problem(format!(
                    "line {number}: date {date} comes after {last} on line {previous_line}; rows must be sorted by date"
                ));
            }
        }
        series.dates.push(date);
        series.prices.push(price);
        previous_line = number;
    }
    if series.dates.is_empty() {
        return problem("has a header but no prices".into());
    }
    Ok(series)
}

/// A field without surrounding spaces and double quotes.
fn unquote(field: &str) -> &str {
    let field = field.trim();
    field
        .strip_prefix('"')
        .and_then(|f| f.strip_suffix('"'))
        .unwrap_or(field)
}

/// Parses exactly `YYYY-MM-DD` (four, two and two digits); anything else is `None`.
pub fn parse_iso_date(text: &str) -> Option<NaiveDate> {
    let b = text.as_bytes();
    let digits = |range: std::ops::Range<usize>| {
        b[range].iter().try_fold(0u32, |n, c| {
            c.is_ascii_digit().then(|| n * 10 + u32::from(c - b'0'))
        })
    };
    if b.len() != 10 || b[4] != b'-' || b[7] != b'-' {
        return None;
    }
    let year = i32::try_from(digits(0..4)?).ok()?;
    NaiveDate::from_ymd_opt(year, digits(5..7)?, digits(8..10)?)
}

/// The non-blank lines of a CSV text with their 1-based line numbers, trimmed, after a UTF-8
/// byte-order mark if there is one.
pub(crate) fn content_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.strip_prefix('\u{feff}')
        .unwrap_or(text)
        .lines()
        .enumerate()
        .map(|(i, line)| (i + 1, line.trim()))
        .filter(|(_, line)| !line.is_empty())
}

/// The smallest price accepted: below it (or above [`MAX_PRICE`]) a price is a data error, and
/// the ratio of two prices could overflow into an infinite return.
pub const MIN_PRICE: f64 = 1e-9;
/// The largest price accepted.
pub const MAX_PRICE: f64 = 1e12;

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<PriceSeries, FileProblem> {
        parse_prices(text.as_bytes(), "X", None)
    }

    fn problem(text: &str) -> String {
        parse(text).unwrap_err().0
    }

    fn date(y: i32, m: u32, d: u32) -> NaiveDate {
        NaiveDate::from_ymd_opt(y, m, d).unwrap()
    }

    #[test]
    fn a_2_gb_file_is_refused_without_being_read() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("HUGE.csv");
        // A sparse file: 2 GB long, no disk used, and never read.
        let file = std::fs::File::create(&path).unwrap();
        file.set_len(2 * 1024 * 1024 * 1024).unwrap();
        let problem = read_price_file(&path, "HUGE", None).unwrap_err().0;
        assert!(
            problem.contains("2147483648 bytes") && problem.contains("not read"),
            "{problem}"
        );
    }

    #[test]
    fn reads_the_minimal_layout() {
        let s = parse("Date,Close\n2005-01-03,10.5\n2005-01-04,11\n").unwrap();
        assert_eq!(s.dates, vec![date(2005, 1, 3), date(2005, 1, 4)]);
        assert_eq!(s.prices, vec![10.5, 11.0]);
        assert_eq!(s.ticker, "X");
    }

    #[test]
    fn reads_the_kaggle_layout_with_crlf_line_ends() {
        let text = "Date,Open,High,Low,Close,Volume,OpenInt\r\n\
                    1984-09-07,0.42388,0.42902,0.41874,0.42388,23220030,0\r\n\
                    1984-09-10,0.42388,0.42516,0.41366,0.42134,18022532,0\r\n";
        let s = parse(text).unwrap();
        assert_eq!(s.prices, vec![0.42388, 0.42134]);
    }

    #[test]
    fn prefers_adjusted_close_and_honours_a_chosen_column() {
        let text = "Date,Open,Close,Adj Close\n2020-01-02,1,2,3\n";
        assert_eq!(parse(text).unwrap().prices, vec![3.0]);
        let open = parse_prices(text.as_bytes(), "X", Some("open")).unwrap();
        assert_eq!(open.prices, vec![1.0]);
        let e = parse_prices(text.as_bytes(), "X", Some("Last")).unwrap_err();
        assert!(e.0.contains("no `Last` column"), "{e}");
    }

    #[test]
    fn every_kind_of_corruption_names_its_line() {
        assert_eq!(problem(""), "is empty");
        assert_eq!(problem("\n \n"), "is empty");
        assert_eq!(problem("Date,Close\n"), "has a header but no prices");
        assert!(problem("Day,Close\n2005-01-03,1\n").contains("no `Date` column"));
        assert!(problem("Date,Open\n2005-01-03,1\n").contains("neither an `Adj Close` nor"));
        let garbage = problem("Date,Close\n2005-01-03,1\n%%garbage%%\n");
        assert!(garbage.starts_with("line 3: expected 2"), "{garbage}");
        let nan = problem("Date,Close\n2005-01-03,abc\n");
        assert_eq!(nan, "line 2: Close `abc` is not a number");
        assert!(problem("Date,Close\n2005-01-03,0\n").contains("is not a price from"));
        assert!(problem("Date,Close\n2005-01-03,-2\n").contains("is not a price from"));
        assert!(problem("Date,Close\n2005-01-03,inf\n").contains("is not a price from"));
        assert!(problem("Date,Close\n2005-01-03,NaN\n").contains("is not a price from"));
        let sorted = problem("Date,Close\n2005-01-04,1\n2005-01-03,1\n");
        assert!(sorted.starts_with("line 3: date 2005-01-03 comes after 2005-01-04 on line 2"));
        let dup = problem("Date,Close\n2005-01-03,1\n2005-01-03,2\n");
        assert_eq!(dup, "line 3: duplicate date 2005-01-03 (also on line 2)");
        let bytes = b"Date,Close\n2005-01-03,1\n2005-01-04,\xff\n";
        let e = parse_prices(bytes, "X", None).unwrap_err();
        assert_eq!(e.0, "line 3: is not UTF-8 text (byte 35)");
    }

    #[test]
    fn dates_are_parsed_strictly() {
        assert_eq!(parse_iso_date("2005-01-03"), Some(date(2005, 1, 3)));
        for bad in [
            "2005-1-3",
            "05-01-03",
            "2005/01/03",
            "2005-02-30",
            "2005-01-03 ",
            "+005-01-03",
        ] {
            assert_eq!(parse_iso_date(bad), None, "{bad}");
        }
        let e = problem("Date,Close\n3/1/2005,1\n");
        assert_eq!(
            e,
            "line 2: date `3/1/2005` is not a valid date in the form YYYY-MM-DD"
        );
    }

    #[test]
    fn tickers_come_from_file_names() {
        let t = |name: &str| ticker_of(Path::new(name));
        assert_eq!(t("data/aapl.us.txt").as_deref(), Some("AAPL"));
        assert_eq!(t("AAPL.csv").as_deref(), Some("AAPL"));
        assert_eq!(t("brk.b.CSV").as_deref(), Some("BRK.B"));
        assert_eq!(t("SOURCE.md"), None);
        assert_eq!(t(".hidden.csv"), None);
        assert_eq!(t(".csv"), None);
    }

    #[test]
    fn a_series_is_cut_to_a_date_range_inclusively() {
        let s = parse("Date,Close\n2005-01-03,1\n2005-01-04,2\n2005-01-05,3\n").unwrap();
        let cut = s.between(Some(date(2005, 1, 4)), Some(date(2005, 1, 5)));
        assert_eq!(cut.prices, vec![2.0, 3.0]);
        assert_eq!(
            s.between(Some(date(2006, 1, 1)), None).prices,
            Vec::<f64>::new()
        );
        assert_eq!(s.between(None, Some(date(2005, 1, 3))).prices, vec![1.0]);
    }
}
