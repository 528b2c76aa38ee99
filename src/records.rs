//! What a run records: one row per episode (`scores.csv`) and one per evaluation during
//! training (`evals.csv`). A low module, so that the training drivers that write the records
//! and the reports that draw them both depend on it, not on each other.

/// Header of `scores.csv`.
pub const SCORES_HEADER: &str = "episode,steps,score,rolling_mean,wall_seconds";
/// Header of `evals.csv`.
pub const EVALS_HEADER: &str = "steps,episodes,mean_return,std_return,standard_error,wall_seconds";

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

impl EpisodeRecord {
    /// The record as a `scores.csv` row, numbers in full precision.
    pub fn csv_row(&self) -> String {
        format!(
            "{},{},{},{},{:.3}",
            self.episode, self.steps, self.score, self.rolling_mean, self.wall_seconds
        )
    }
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

impl EvalRecord {
    /// The record as an `evals.csv` row.
    pub fn csv_row(&self) -> String {
        let standard_error = self
            .standard_error
            .map_or(String::new(), |se| se.to_string());
        format!(
            "{},{},{},{},{standard_error},{:.3}",
            self.steps, self.episodes, self.mean_return, self.std_return, self.wall_seconds
        )
    }
}

/// `scores.csv` for `records`.
pub fn scores_csv(records: &[EpisodeRecord]) -> String {
    csv_text(SCORES_HEADER, records.iter().map(EpisodeRecord::csv_row))
}

/// `evals.csv` for `evals`.
pub fn evals_csv(evals: &[EvalRecord]) -> String {
    csv_text(EVALS_HEADER, evals.iter().map(EvalRecord::csv_row))
}

fn csv_text(header: &str, rows: impl Iterator<Item = String>) -> String {
    let mut out = format!("{header}\n");
    for row in rows {
        out.push_str(&row);
        out.push('\n');
    }
    out
}
