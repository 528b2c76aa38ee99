//! What a run records: one row per episode (`scores.csv`) and one per evaluation during
//! training (`evals.csv`). A low module, so that the training drivers that write the records
//! and the reports that draw them both depend on it, not on each other.

use serde::{Serialize, Serializer};

/// What the run records after each episode.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeRecord {
    /// The episode's number, from 1.
    pub episode: usize,
    /// Environment steps since the start of the run (over all environments) when it ended.
    pub steps: u64,
    /// Sum of the episode's rewards times `reward_scale`.
    pub score: f64,
    /// Mean score of the last `solve_window` episodes (fewer at the start).
    pub rolling_mean: f64,
    /// Seconds since the start of the run.
    pub wall_seconds: f64,
}

/// A deterministic evaluation made during training.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EvalRecord {
    /// Environment steps of training before it.
    pub steps: u64,
    /// Mean raw return.
    pub mean_return: f64,
    /// Standard deviation of the raw returns.
    pub std_return: f64,
    /// Episodes it ran (0 in records of runs from before it was recorded).
    #[serde(default)]
    pub episodes: usize,
    /// Standard error of the mean return (none for one episode, or for records of runs from
    /// before it was recorded).
    #[serde(default)]
    pub standard_error: Option<f64>,
    /// Seconds since the start of the run.
    pub wall_seconds: f64,
}

/// A number in a CSV field as Rust's `{}` writes it: the shortest text that reads back as the
/// same number, never in exponent form (serde's own float form, `ryu`'s, writes `1e-7` and
/// `1.0`, where these files have always held `0.0000001` and `1`).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Plain(pub f64);

impl Serialize for Plain {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(&self.0)
    }
}

/// Seconds in a CSV field, to the millisecond.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Seconds(pub f64);

impl Serialize for Seconds {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(&format_args!("{:.3}", self.0))
    }
}

/// The CSV text of `rows`: a header of the row type's field names (written for no rows too),
/// then one line per row, each field as its `Serialize` writes it (empty for `None`).
pub fn csv_text<R: Serialize + Default>(rows: impl IntoIterator<Item = R>) -> String {
    let text = |writer: csv::Writer<Vec<u8>>| {
        let bytes = writer
            .into_inner()
            .expect("a CSV writer into memory cannot fail");
        String::from_utf8(bytes).expect("CSV of Rust strings is UTF-8")
    };
    // The header is what the writer puts before its first row: that of a default row.
    let mut header = csv::Writer::from_writer(Vec::new());
    header.serialize(R::default()).expect("a row serialises");
    let header = text(header);
    let header_line = header.lines().next().unwrap_or_default();
    let mut out = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(format!("{header_line}\n").into_bytes());
    for row in rows {
        out.serialize(row).expect("a row serialises");
    }
    text(out)
}

/// One row of `scores.csv`.
#[derive(Serialize, Default)]
struct ScoresRow {
    episode: usize,
    steps: u64,
    score: Plain,
    rolling_mean: Plain,
    wall_seconds: Seconds,
}

/// One row of `evals.csv`.
#[derive(Serialize, Default)]
struct EvalsRow {
    steps: u64,
    episodes: usize,
    mean_return: Plain,
    std_return: Plain,
    standard_error: Option<Plain>,
    wall_seconds: Seconds,
}

/// `scores.csv` for `records`, numbers in full precision.
pub fn scores_csv(records: &[EpisodeRecord]) -> String {
    csv_text(records.iter().map(|r| ScoresRow {
        episode: r.episode,
        steps: r.steps,
        score: Plain(r.score),
        rolling_mean: Plain(r.rolling_mean),
        wall_seconds: Seconds(r.wall_seconds),
    }))
}

/// `evals.csv` for `evals`.
pub fn evals_csv(evals: &[EvalRecord]) -> String {
    csv_text(evals.iter().map(|e| EvalsRow {
        steps: e.steps,
        episodes: e.episodes,
        mean_return: Plain(e.mean_return),
        std_return: Plain(e.std_return),
        standard_error: e.standard_error.map(Plain),
        wall_seconds: Seconds(e.wall_seconds),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_files_hold_plain_numbers_under_their_headers() {
        let episode = EpisodeRecord {
            episode: 1,
            steps: 200,
            score: -1234.5,
            rolling_mean: 1e-7,
            wall_seconds: 0.12345,
        };
        assert_eq!(
            scores_csv(&[episode]),
            "episode,steps,score,rolling_mean,wall_seconds\n1,200,-1234.5,0.0000001,0.123\n"
        );
        assert_eq!(
            scores_csv(&[]),
            "episode,steps,score,rolling_mean,wall_seconds\n"
        );
        let evaluation = |standard_error| EvalRecord {
            steps: 1000,
            mean_return: -150.0,
            std_return: 2.5,
            episodes: 10,
            standard_error,
            wall_seconds: 3.0,
        };
        assert_eq!(
            evals_csv(&[evaluation(None), evaluation(Some(0.79))]),
            "steps,episodes,mean_return,std_return,standard_error,wall_seconds\n\
             1000,10,-150,2.5,,3.000\n1000,10,-150,2.5,0.79,3.000\n"
        );
    }
}
