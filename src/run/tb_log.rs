//! What a run writes to TensorBoard ([`crate::report::tensorboard`]): each event of its
//! drivers as scalars, the update measurements at most every [`UPDATE_EVERY`] steps so that a
//! run of a million steps keeps a small file.

use super::drive::Event;
use crate::error::Result;
use crate::report::tensorboard::EventWriter;
use std::path::Path;
use std::time::Instant;

/// Environment steps between two logged updates, at least.
pub const UPDATE_EVERY: u64 = 1000;

/// A run's TensorBoard log.
#[derive(Debug)]
pub struct TensorBoardLog {
    writer: EventWriter,
    /// The step and the time of the last logged update.
    last_update: Option<(u64, Instant)>,
    /// The step of the last logged environment metrics.
    last_metrics: Option<u64>,
}

impl TensorBoardLog {
    /// A fresh event file in the run folder `dir`.
    pub fn create(dir: &Path) -> Result<Self> {
        Ok(Self {
            writer: EventWriter::create(dir)?,
            last_update: None,
            last_metrics: None,
        })
    }

    /// Writes `event` as scalars: `episode/score` and `episode/rolling_mean` at the step the
    /// episode ended; `eval/mean_return` and `eval/standard_error`; and for an update
    /// `loss/actor`, `loss/critic`, `policy/entropy`, `train/learning_rate`,
    /// `train/grad_norm` and `train/steps_per_second` (since the last logged update); and the
    /// environment's metrics ([`crate::env::Env::metrics`]: the trading game's
    /// `portfolio/value` and `portfolio/sharpe_20d`), as often as the updates.
    pub fn log(&mut self, event: &Event<'_>) -> Result<()> {
        let w = &mut self.writer;
        match event {
            Event::Episode(record) => {
                w.scalar("episode/score", record.steps, record.score)?;
                w.scalar("episode/rolling_mean", record.steps, record.rolling_mean)?;
            }
            Event::Evaluation(record) => {
                w.scalar("eval/mean_return", record.steps, record.mean_return)?;
                if let Some(se) = record.standard_error {
                    w.scalar("eval/standard_error", record.steps, se)?;
                }
            }
            Event::Update(report) => {
                let now = Instant::now();
                let due = self
                    .last_update
                    .is_none_or(|(step, _)| report.steps >= step + UPDATE_EVERY);
                if !due {
                    return Ok(());
                }
                let step = report.steps;
                let l = &report.losses;
                w.scalar("loss/actor", step, l.actor)?;
                w.scalar("loss/critic", step, l.critic)?;
                if let Some(entropy) = l.entropy {
                    w.scalar("policy/entropy", step, entropy)?;
                }
                w.scalar("train/learning_rate", step, report.learning_rate)?;
                if let Some(norm) = l.grad_norm {
                    w.scalar("train/grad_norm", step, norm)?;
                }
                if let Some((before, then)) = self.last_update {
                    let seconds = now.duration_since(then).as_secs_f64();
                    if seconds > 0.0 {
                        let rate = (step - before) as f64 / seconds;
                        w.scalar("train/steps_per_second", step, rate)?;
                    }
                }
                self.last_update = Some((step, now));
            }
            Event::Step(report) => {
                let due = self
                    .last_metrics
                    .is_none_or(|step| report.steps >= step + UPDATE_EVERY);
                if due && !report.metrics.is_empty() {
                    for (name, value) in &report.metrics {
                        w.scalar(name, report.steps, *value)?;
                    }
                    self.last_metrics = Some(report.steps);
                }
            }
        }
        Ok(())
    }

    /// Writes what is buffered, for TensorBoard to see while the run goes on.
    pub fn flush(&mut self) -> Result<()> {
        self.writer.flush()
    }
}
