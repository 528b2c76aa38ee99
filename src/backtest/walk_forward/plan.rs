//! What a walk-forward evaluation is asked to do: its folds, its variants (presets with
//! their settings, and their residual twins), its seeds, its data and where it writes.

use super::Fold;
use crate::backtest::BacktestSettings;
use crate::config::Config;
use crate::env::portfolio::Reward;
use crate::error::Result;
use crate::market::trading::Allocation;
use crate::market::DataSource;
use std::path::PathBuf;

/// One way of training the agent: a preset with its settings.
#[derive(Debug, Clone)]
pub struct Variant {
    /// Its name in tables: the preset's, with `+residual` for a residual twin.
    pub name: String,
    /// The settings (the seed and the dates are set per run).
    pub config: Config,
}

impl Variant {
    /// The residual twin of this variant, named `NAME+residual`: its actions are tilts away
    /// from equal weight (`allocation = { residual = { max_tilt } }`), and its reward is the
    /// day's log growth in excess of equal weight's (`reward = "excess_log_return"`, net of
    /// the variant's costs). Equal weight's day does not depend on the action, so the
    /// excess reward has the same best policy as the log return, with the market's common
    /// swings taken out of the reward the critic has to predict.
    pub fn residual_twin(&self, max_tilt: f64) -> Result<Variant> {
        let config = self
            .config
            .changed_trading(&format!("--max-tilt {max_tilt}"), |t| {
                t.allocation = Allocation::Residual { max_tilt };
                t.reward = Reward::ExcessLogReturn;
            })?;
        Ok(Variant {
            name: format!("{}+residual", self.name),
            config,
        })
    }
}

/// Everything a walk-forward evaluation is asked to do.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The folds, checked by [`super::check_folds`].
    pub folds: Vec<Fold>,
    /// The variants, each trained in every fold with every seed.
    pub variants: Vec<Variant>,
    /// The seeds.
    pub seeds: Vec<u64>,
    /// The prices.
    pub data: DataSource,
    /// The folder of the runs and the reports.
    pub out: PathBuf,
    /// About how many checkpoints each run keeps for the selection (the last is always one).
    pub candidates: usize,
    /// Runs trained at once.
    pub threads: usize,
    /// How validation and test periods are traded and scored (the costs).
    pub settings: BacktestSettings,
    /// Other costs, in basis points, at which the chosen policies' test periods are scored
    /// again for the report's cost sweep (empty: none). The choices stay those made at the
    /// costs of `settings`.
    pub cost_sweep: Vec<f64>,
}
