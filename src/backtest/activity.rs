//! How much a policy does with what it observes: its *activity* over a backtest.
//!
//! A policy that ignores its observations holds one fixed portfolio, and its returns are that
//! portfolio's. Three figures show how far a policy is from that:
//!
//! - the **static-portfolio R²**: the coefficient of determination of the ordinary least-squares
//!   fit, with an intercept, of the policy's daily return before costs (its *gross* return,
//!   `sum_i w_i r_i`: the net return plus that day's turnover times the cost rate) on the `N`
//!   stocks' returns of the same days. A portfolio of constant weights, rebalanced daily, earns
//!   exactly a linear combination of the stocks' returns, so its R² is 1; a policy whose weights
//!   follow what it observes earns returns no fixed portfolio earns, and its R² is below 1. A
//!   policy whose R² exceeds [`STATIC_R2`] is labelled *static*;
//! - the **weights' variation over time**: for each stock, the standard deviation over the days
//!   of the weight the policy held in it;
//! - the **exposure**: the mean and the standard deviation over the days of the gross exposure
//!   `sum_i |w_i|` (a policy that times the market moves it, however it splits it);
//! - the **saturated days**: the share of days on which the policy's action (for an agent, its
//!   squashed mean action, each coordinate in `[-1, 1]`) had a coordinate within
//!   [`SATURATION_MARGIN`] of its bound. A saturated coordinate no longer moves with the
//!   observation. A policy without an action (a baseline, a weights file) has no such share.
//!
//! The figures are computed from [`ActivitySums`]: the days' counts, means and centred sums of
//! products, which two records merge into those of both records' days (Chan, Golub and LeVeque
//! 1979), so that records played one after the other (a walk-forward's test years) have the
//! activity of all their days.

use crate::market::trading::gross_exposure;
use serde::{Deserialize, Serialize};

/// The R² above which a policy is labelled static.
pub const STATIC_R2: f64 = 0.99;

/// How close to its bound (1 in absolute value) an action's coordinate must be to count as
/// saturated.
pub const SATURATION_MARGIN: f64 = 1e-3;

/// What the label *static* means, in one sentence for under a table.
pub const STATIC_NOTE: &str = "static: holds what is, to R^2 > 0.99, one fixed portfolio \
     rebalanced daily; its returns are those of that portfolio (R^2: of the least-squares fit, \
     with an intercept, of its daily return before costs on the stocks' daily returns).";

/// What the other activity figures mean, in one sentence for under a table.
pub const ACTIVITY_NOTE: &str = "weight s.d.: each stock's weight's standard deviation over the \
     days, the mean over the stocks and the largest; exposure: the mean and the standard \
     deviation over the days of the gross exposure sum |w|; saturated days: the share of days \
     on which a coordinate of the agent's squashed mean action was within 0.001 of its bound \
     (-1 or 1: all or none of a direct weight, the whole tilt of a residual one), - for a \
     policy without an action.";

/// A regressor whose part outside the span of the earlier ones has a squared length below this
/// fraction of its own squared length counts as a combination of them and is left out of the
/// fit (see [`ActivitySums::static_r2`]).
pub const COLLINEARITY_TOLERANCE: f64 = 1e-12;

/// Whether an action (coordinates in `[-1, 1]`) has a coordinate within [`SATURATION_MARGIN`]
/// of its bound.
pub fn is_saturated(action: &[f64]) -> bool {
    action.iter().any(|a| a.abs() >= 1.0 - SATURATION_MARGIN)
}

/// The sums over a record's days from which its [`Activity`] is computed.
///
/// Each day contributes the vector `z = (r_1, ..., r_N, g)` of the stocks' returns and the
/// policy's gross return, the policy's `N` weights, and, if it has one, whether its action was
/// saturated. The sums are kept as means and centred sums of products (updated by Welford's
/// method), which lose no precision to large means.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ActivitySums {
    /// The days summed.
    days: usize,
    /// The mean of `z` over the days.
    mean: Vec<f64>,
    /// `sum_t (z_t - mean)(z_t - mean)'`, row-major, `(N + 1) x (N + 1)`.
    comoments: Vec<f64>,
    /// Each stock's mean weight.
    weight_mean: Vec<f64>,
    /// Each stock's `sum_t (w_t - mean)^2`.
    weight_squares: Vec<f64>,
    /// The days on which the policy had an action.
    action_days: usize,
    /// The days on which its action was saturated.
    saturated_days: usize,
    /// The days whose gross exposure is summed: every day, but none in a record written
    /// before the exposure was kept.
    #[serde(default)]
    exposure_days: usize,
    /// The mean gross exposure `sum_i |w_i|` over those days.
    #[serde(default)]
    exposure_mean: f64,
    /// Their `sum_t (e_t - mean)^2`.
    #[serde(default)]
    exposure_squares: f64,
}

/// The difference `mb - ma` of two parts' means, and the mean of their union, in which the
/// part of `mb` has the share `share` of the days.
fn merge_means(ma: &[f64], mb: &[f64], share: f64) -> (Vec<f64>, Vec<f64>) {
    let delta: Vec<f64> = mb.iter().zip(ma).map(|(y, x)| y - x).collect();
    let mean = ma.iter().zip(&delta).map(|(x, d)| x + d * share).collect();
    (delta, mean)
}

impl ActivitySums {
    /// No day yet, over `n` stocks.
    pub fn new(n: usize) -> Self {
        Self {
            days: 0,
            mean: vec![0.0; n + 1],
            comoments: vec![0.0; (n + 1) * (n + 1)],
            weight_mean: vec![0.0; n],
            weight_squares: vec![0.0; n],
            action_days: 0,
            saturated_days: 0,
            exposure_days: 0,
            exposure_mean: 0.0,
            exposure_squares: 0.0,
        }
    }

    /// The number of stocks.
    pub fn stocks(&self) -> usize {
        self.weight_mean.len()
    }

    /// The days summed.
    pub fn days(&self) -> usize {
        self.days
    }

    /// Adds a day on which the policy held `weights` over the stocks' `returns` and earned
    /// `gross_return` before costs; `action` is the action behind the weights, if the policy
    /// has one.
    ///
    /// # Panics
    /// If `returns` or `weights` do not have one entry per stock.
    pub fn push(
        &mut self,
        returns: &[f64],
        weights: &[f64],
        gross_return: f64,
        action: Option<&[f64]>,
    ) {
        let n = self.stocks();
        assert!(
            returns.len() == n && weights.len() == n,
            "activity over {n} stocks was given {} returns and {} weights",
            returns.len(),
            weights.len()
        );
        self.days += 1;
        let days = self.days as f64;
        // Welford: with d = z - old mean, the mean moves by d / n and the centred sums of
        // products grow by d d' (n - 1) / n.
        let delta: Vec<f64> = returns
            .iter()
            .chain([&gross_return])
            .zip(&self.mean)
            .map(|(z, m)| z - m)
            .collect();
        for (m, d) in self.mean.iter_mut().zip(&delta) {
            *m += d / days;
        }
        let factor = (days - 1.0) / days;
        for (i, di) in delta.iter().enumerate() {
            for (j, dj) in delta.iter().enumerate() {
                self.comoments[i * (n + 1) + j] += di * dj * factor;
            }
        }
        for ((m, s), w) in self
            .weight_mean
            .iter_mut()
            .zip(&mut self.weight_squares)
            .zip(weights)
        {
            let d = w - *m;
            *m += d / days;
            *s += d * d * factor;
        }
        self.exposure_days += 1;
        let exposure = gross_exposure(weights);
        let d = exposure - self.exposure_mean;
        self.exposure_mean += d / self.exposure_days as f64;
        self.exposure_squares +=
            d * d * (self.exposure_days - 1) as f64 / self.exposure_days as f64;
        if let Some(action) = action {
            self.action_days += 1;
            self.saturated_days += usize::from(is_saturated(action));
        }
    }

    /// The sums over the days of `self` and of `other` together.
    ///
    /// # Panics
    /// If both have days and they differ in their number of stocks.
    pub fn merge(&self, other: &ActivitySums) -> ActivitySums {
        if other.days == 0 {
            return self.clone();
        }
        if self.days == 0 {
            return other.clone();
        }
        let n = self.stocks();
        assert_eq!(n, other.stocks(), "merging activity over different stocks");
        let (a, b) = (self.days as f64, other.days as f64);
        let total = a + b;
        // Chan, Golub and LeVeque: with d the difference of the means, the centred sums of
        // products of the union are the parts' plus d d' a b / (a + b).
        let (delta, mean) = merge_means(&self.mean, &other.mean, b / total);
        let mut comoments: Vec<f64> = self
            .comoments
            .iter()
            .zip(&other.comoments)
            .map(|(x, y)| x + y)
            .collect();
        for (i, di) in delta.iter().enumerate() {
            for (j, dj) in delta.iter().enumerate() {
                comoments[i * (n + 1) + j] += di * dj * a * b / total;
            }
        }
        let (weight_delta, weight_mean) =
            merge_means(&self.weight_mean, &other.weight_mean, b / total);
        let weight_squares = self
            .weight_squares
            .iter()
            .zip(&other.weight_squares)
            .zip(&weight_delta)
            .map(|((x, y), d)| x + y + d * d * a * b / total)
            .collect();
        let (exposure_days, exposure_mean, exposure_squares) =
            match (self.exposure_days, other.exposure_days) {
                (_, 0) => (
                    self.exposure_days,
                    self.exposure_mean,
                    self.exposure_squares,
                ),
                (0, _) => (
                    other.exposure_days,
                    other.exposure_mean,
                    other.exposure_squares,
                ),
                (x, y) => {
                    let (x, y) = (x as f64, y as f64);
                    let d = other.exposure_mean - self.exposure_mean;
                    (
                        self.exposure_days + other.exposure_days,
                        self.exposure_mean + d * y / (x + y),
                        self.exposure_squares + other.exposure_squares + d * d * x * y / (x + y),
                    )
                }
            };
        ActivitySums {
            days: self.days + other.days,
            mean,
            comoments,
            weight_mean,
            weight_squares,
            action_days: self.action_days + other.action_days,
            saturated_days: self.saturated_days + other.saturated_days,
            exposure_days,
            exposure_mean,
            exposure_squares,
        }
    }

    /// The static-portfolio R²: `1 - SSR / SST`, where `SST = sum_t (g_t - mean g)^2` and `SSR`
    /// is the sum of squared residuals of the least-squares fit of the gross returns `g` on
    /// the stocks' returns with an intercept.
    ///
    /// The fit is solved through the Cholesky factor `L` of the centred cross-product matrix
    /// of `(r_1, ..., r_N, g)` (the normal equations; centring takes the intercept out). That
    /// factor is the `R'` of the QR decomposition of the centred data, so its last diagonal
    /// entry squared is `SSR`, and no coefficient needs to be solved for. A stock whose centred
    /// returns lie, to [`COLLINEARITY_TOLERANCE`], in the span of the earlier ones (one that
    /// did not move, or one too many when there are fewer days than stocks) adds nothing to
    /// the fit and is left out.
    ///
    /// `None` when it means nothing: when the days are not more than the fit's coefficients
    /// (the stocks left in, plus the intercept), so that any returns fit exactly, or when the
    /// gross return did not vary.
    pub fn static_r2(&self) -> Option<f64> {
        if self.days == 0 {
            return None;
        }
        let m = self.stocks() + 1;
        let a = |i: usize, j: usize| self.comoments[i * m + j];
        let total = a(m - 1, m - 1);
        if total <= 0.0 {
            return None;
        }
        // Column by column (Cholesky-Crout), each from the diagonal down; a column left out
        // stays zero.
        let mut l = vec![0.0; m * m];
        let dot = |l: &[f64], i: usize, j: usize| {
            (0..j).map(|k| l[i * m + k] * l[j * m + k]).sum::<f64>()
        };
        let mut kept = 0;
        for j in 0..m - 1 {
            let pivot = a(j, j) - dot(&l, j, j);
            if pivot <= COLLINEARITY_TOLERANCE * a(j, j) {
                continue;
            }
            kept += 1;
            let diagonal = pivot.sqrt();
            l[j * m + j] = diagonal;
            for i in j + 1..m {
                l[i * m + j] = (a(i, j) - dot(&l, i, j)) / diagonal;
            }
        }
        if self.days <= kept + 1 {
            return None;
        }
        // The gross return's own pivot: what is left of its centred sum of squares once its
        // projection on the stocks' returns is taken out.
        let residual = (total - dot(&l, m - 1, m - 1)).max(0.0);
        Some((1.0 - residual / total).clamp(0.0, 1.0))
    }

    /// Each stock's weight's standard deviation over the days (dividing by the number of
    /// days); empty without days.
    pub fn weight_sd(&self) -> Vec<f64> {
        match self.days {
            0 => Vec::new(),
            days => self
                .weight_squares
                .iter()
                .map(|s| (s.max(0.0) / days as f64).sqrt())
                .collect(),
        }
    }

    /// The share of the days with an action on which it was saturated; `None` if no day had
    /// one.
    pub fn saturated_share(&self) -> Option<f64> {
        (self.action_days > 0).then(|| self.saturated_days as f64 / self.action_days as f64)
    }

    /// The mean and the standard deviation (dividing by the number of days) of the gross
    /// exposure over the days; `None` without days that kept it.
    pub fn exposure(&self) -> Option<(f64, f64)> {
        (self.exposure_days > 0).then(|| {
            let variance = self.exposure_squares.max(0.0) / self.exposure_days as f64;
            (self.exposure_mean, variance.sqrt())
        })
    }

    /// The activity these sums describe.
    pub fn summary(&self) -> Activity {
        let weight_sd = self.weight_sd();
        let static_r2 = self.static_r2();
        let (exposure_mean, exposure_sd) = self.exposure().unzip();
        Activity {
            days: self.days,
            static_r2,
            is_static: static_r2.is_some_and(|r2| r2 > STATIC_R2),
            mean_weight_sd: (!weight_sd.is_empty())
                .then(|| weight_sd.iter().sum::<f64>() / weight_sd.len() as f64),
            max_weight_sd: weight_sd.iter().copied().reduce(f64::max),
            weight_sd,
            exposure_mean,
            exposure_sd,
            saturated_share: self.saturated_share(),
        }
    }
}

/// A policy's activity over a record (see the [module](self)).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Activity {
    /// The days it covers.
    pub days: usize,
    /// The static-portfolio R² ([`ActivitySums::static_r2`]).
    pub static_r2: Option<f64>,
    /// Whether the R² exceeds [`STATIC_R2`]: the policy holds, to that fit, one fixed
    /// portfolio rebalanced daily.
    #[serde(rename = "static")]
    pub is_static: bool,
    /// The mean over the stocks of each stock's weight's standard deviation over the days.
    pub mean_weight_sd: Option<f64>,
    /// The largest over the stocks of each stock's weight's standard deviation over the days.
    pub max_weight_sd: Option<f64>,
    /// Each stock's weight's standard deviation over the days (dividing by the number of
    /// days), in the order of the record's stocks.
    pub weight_sd: Vec<f64>,
    /// The mean gross exposure `sum_i |w_i|` over the days (`None` in a record written before
    /// it was kept).
    pub exposure_mean: Option<f64>,
    /// The standard deviation of the gross exposure over the days (dividing by their number).
    pub exposure_sd: Option<f64>,
    /// The share of days on which the action was saturated ([`is_saturated`]); `None` for a
    /// policy without an action.
    pub saturated_share: Option<f64>,
}

/// The number of figures of an [`Activity`] in a table or a CSV line.
pub const ACTIVITY_FIGURES: usize = 7;

/// The headers of the columns [`Activity::cells`] fills.
pub const ACTIVITY_HEADERS: [&str; ACTIVITY_FIGURES] = [
    "static R^2",
    "static",
    "weight s.d., mean",
    "weight s.d., largest",
    "exposure, mean",
    "exposure, s.d.",
    "saturated days",
];

/// The CSV columns [`Activity::csv_fields`] fills.
pub const ACTIVITY_CSV_COLUMNS: [&str; ACTIVITY_FIGURES] = [
    "static_r2",
    "static",
    "mean_weight_sd",
    "max_weight_sd",
    "exposure_mean",
    "exposure_sd",
    "saturated_share",
];

/// The CSV header of [`Activity::csv_fields`], each column's name after `prefix`.
pub fn activity_csv_header(prefix: &str) -> String {
    ACTIVITY_CSV_COLUMNS
        .map(|c| format!("{prefix}{c}"))
        .join(",")
}

impl Activity {
    /// The figures as a table shows them, in the order of [`ACTIVITY_HEADERS`]: the R² with
    /// five decimals (`n/a` if none), `static` or nothing, the weights' standard deviations,
    /// the exposure's mean and standard deviation and the saturated share as percentages (`-`
    /// where they do not apply).
    pub fn cells(&self) -> [String; ACTIVITY_FIGURES] {
        let percent = |x: Option<f64>| x.map_or("-".into(), |x| format!("{:.2}%", 100.0 * x));
        [
            self.static_r2.map_or("n/a".into(), |r2| format!("{r2:.5}")),
            if self.is_static { "static" } else { "" }.into(),
            percent(self.mean_weight_sd),
            percent(self.max_weight_sd),
            percent(self.exposure_mean),
            percent(self.exposure_sd),
            percent(self.saturated_share),
        ]
    }

    /// The figures as CSV fields, in the order of [`ACTIVITY_CSV_COLUMNS`], at full precision;
    /// empty where one does not exist, `static` as `true` or `false`.
    pub fn csv_fields(&self) -> String {
        let opt = |x: Option<f64>| x.map_or(String::new(), |x| x.to_string());
        format!(
            "{},{},{},{},{},{},{}",
            opt(self.static_r2),
            self.is_static,
            opt(self.mean_weight_sd),
            opt(self.max_weight_sd),
            opt(self.exposure_mean),
            opt(self.exposure_sd),
            opt(self.saturated_share)
        )
    }

    /// The figures as JSON, each stock's weight's standard deviation under its ticker (of
    /// `tickers`, in the order of the weights).
    pub fn to_json(&self, tickers: &[String]) -> serde_json::Value {
        let by_stock: serde_json::Map<String, serde_json::Value> = tickers
            .iter()
            .zip(&self.weight_sd)
            .map(|(ticker, sd)| (ticker.clone(), serde_json::json!(sd)))
            .collect();
        serde_json::json!({
            "static_r2": self.static_r2,
            "static": self.is_static,
            "mean_weight_sd": self.mean_weight_sd,
            "max_weight_sd": self.max_weight_sd,
            "weight_sd": by_stock,
            "exposure_mean": self.exposure_mean,
            "exposure_sd": self.exposure_sd,
            "saturated_share": self.saturated_share,
        })
    }
}

#[cfg(test)]
mod tests;
