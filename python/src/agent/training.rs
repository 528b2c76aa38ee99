//! How `learn` trains: the on-policy run it drives, fresh or continuing the last one, and
//! what it does at each event of training.

use crate::bridge::Failure;
use a2c::algo::{A2cLearner, PpoLearner};
use a2c::config::{Algorithm, Config};
use a2c::env::{Env, VectorEnv};
use a2c::policy::{ActorCritic, MlpActorCritic};
use a2c::run::checkpoint::TrainingProgress;
use a2c::run::drive::{
    Event, OnPolicyRun, ResumeState, RolloutLearner, Snapshot, SnapshotKind, TrainingOutcome,
};
use a2c::run::tb_log::TensorBoardLog;
use a2c::Error;
use indicatif::{ProgressBar, ProgressStyle};
use pyo3::prelude::*;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The best-evaluated weights of a run, and its progress when they were evaluated.
pub(super) type Best = (MlpActorCritic, TrainingProgress);

/// How often, at most, training on the built-in Pendulum (which runs no Python) asks Python
/// whether a signal arrived: Ctrl-C stops it within this and one update.
const SIGNAL_CHECK_INTERVAL: Duration = Duration::from_millis(50);

/// What `learn` does at every event of training: asks Python whether Ctrl-C was pressed,
/// logs to TensorBoard, moves the progress bar and asks `should_stop`.
pub(super) struct Watch {
    /// The progress bar over this `learn`'s steps.
    pub(super) bar: ProgressBar,
    /// The run's steps before this `learn`.
    pub(super) start: u64,
    /// The steps this `learn` takes.
    pub(super) total: u64,
    /// The TensorBoard log and its folder, where `learn` writes one.
    pub(super) tb_log: Option<(PathBuf, TensorBoardLog)>,
    /// Called after every update; true stops training after it.
    pub(super) should_stop: Option<Py<PyAny>>,
    /// Set when `should_stop` asked to stop.
    pub(super) stop: Arc<AtomicBool>,
    /// Where a Python call that failed during training is kept.
    pub(super) failure: Failure,
    /// When Python was last asked for signals.
    pub(super) signals_checked: Instant,
}

impl Watch {
    /// The observer of the run: an error ends training.
    pub(super) fn observe(&mut self, event: Event<'_>) -> a2c::Result<()> {
        // Python's handler of Ctrl-C (KeyboardInterrupt) runs only when asked; the
        // Gymnasium bridge asks at every step, the built-in Pendulum's loop asks here.
        if self.signals_checked.elapsed() >= SIGNAL_CHECK_INTERVAL {
            self.signals_checked = Instant::now();
            if let Err(raised) = Python::attach(|py| py.check_signals()) {
                self.failure.record(raised);
                return Err(Error::Interrupted);
            }
        }
        if let Some((_, log)) = self.tb_log.as_mut() {
            log.log(&event)?;
        }
        match event {
            Event::Step(report) => {
                self.bar
                    .set_position(report.steps.saturating_sub(self.start).min(self.total));
                if let Some(check) = &self.should_stop {
                    let asked = Python::attach(|py| check.bind(py).call0()?.is_truthy());
                    match asked {
                        Ok(true) => self.stop.store(true, Ordering::SeqCst),
                        Ok(false) => {}
                        Err(raised) => {
                            self.failure.record(raised);
                        }
                    }
                }
            }
            Event::Episode(record) => self
                .bar
                .set_message(format!("mean score {:.1}", record.rolling_mean)),
            _ => {}
        }
        match self.failure.happened() {
            true => Err(Error::Environment {
                step: self.bar.position(),
                message: "a Python call during training failed".into(),
            }),
            false => Ok(()),
        }
    }
}

/// A progress bar over `total` steps (hidden unless `show`).
pub(super) fn new_progress_bar(total: u64, show: bool) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total);
    let style = ProgressStyle::with_template(
        "{bar:30} {human_pos}/{human_len} steps, {per_sec}, eta {eta} {msg}",
    )
    .expect("the template is valid");
    bar.set_style(style);
    bar
}

/// What one `learn` gives back: the trained model, the outcome, the best-evaluated weights
/// and the state a later `learn` continues from.
pub(super) type Trained = (MlpActorCritic, TrainingOutcome, Option<Best>, ResumeState);

/// How a `learn` runs besides its config: where it starts and what it tells Python.
pub(super) struct Course<'a> {
    /// The state of the run it continues, if it continues one.
    pub(super) carry: Option<ResumeState>,
    /// Set to stop the run after the update in progress.
    pub(super) stop: Arc<AtomicBool>,
    /// Called with every regular checkpoint's model, steps and records (the live agent).
    pub(super) live: &'a mut (dyn FnMut(&Snapshot<'_, MlpActorCritic>) -> a2c::Result<()> + Send),
}

/// Trains `model` with `config`'s on-policy learner on `envs`, evaluating (where the config
/// asks) on environments from `make_eval_env`, continuing `course.carry` where given.
pub(super) fn train_on<E: Env, V: VectorEnv>(
    envs: V,
    make_eval_env: impl Fn() -> E,
    model: MlpActorCritic,
    config: &Config,
    observer: &mut dyn FnMut(Event<'_>) -> a2c::Result<()>,
    course: Course<'_>,
) -> a2c::Result<Trained> {
    let mut best = None;
    let live = course.live;
    let mut saver = |snapshot: &Snapshot<'_, MlpActorCritic>| -> a2c::Result<()> {
        match snapshot.kind {
            SnapshotKind::BestEvaluation => {
                let progress = TrainingProgress::of(snapshot.board, snapshot.steps);
                best = Some((snapshot.model.deep_copy()?, progress));
                Ok(())
            }
            SnapshotKind::Checkpoint => live(snapshot),
        }
    };
    let start = Start {
        envs,
        make_eval_env,
        model,
        carry: course.carry,
        stop: course.stop,
    };
    let (model, outcome, carried) = match config.run.algorithm {
        Algorithm::Ppo => start
            .run::<E, PpoLearner<_>>(config)?
            .run_carrying(observer, &mut saver)?,
        _ => start
            .run::<E, A2cLearner<_>>(config)?
            .run_carrying(observer, &mut saver)?,
    };
    Ok((model, outcome, best, carried))
}

/// Where a `learn`'s on-policy run starts: its environments, the maker of its evaluation
/// environment, the weights, and the state of the run it continues, if it continues one.
struct Start<V, F> {
    envs: V,
    make_eval_env: F,
    model: MlpActorCritic,
    carry: Option<ResumeState>,
    /// Set to stop the run after the update in progress.
    stop: Arc<AtomicBool>,
}

impl<V: VectorEnv, F> Start<V, F> {
    /// The run of learner `L`: fresh, or continuing `carry`; stopped by `stop`.
    fn run<E: Env, L: RolloutLearner<MlpActorCritic>>(
        self,
        config: &Config,
    ) -> a2c::Result<OnPolicyRun<E, MlpActorCritic, L, V>>
    where
        F: Fn() -> E,
    {
        let Start {
            envs,
            make_eval_env,
            model,
            carry,
            stop,
        } = self;
        let run = match carry {
            None => OnPolicyRun::with_envs(envs, make_eval_env, model, config),
            Some(state) => OnPolicyRun::continuing(envs, make_eval_env, model, config, state)
                .map_err(|message| {
                    Error::Argument(format!("cannot continue the run: {message}"))
                })?,
        };
        Ok(run.stopping_when(stop))
    }
}
