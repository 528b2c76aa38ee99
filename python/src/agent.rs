//! The agent the Python classes `a2c.A2C` and `a2c.PPO` hold: a config, the Gaussian MLP
//! actor-critic, and what its last `learn` recorded; trained by the library's on-policy driver
//! on the built-in Pendulum or on a bridged Gymnasium environment, saved as the command line's
//! run folders.

use crate::bridge::{check_action_bounds, Failure, GymEnv, GymVectorEnv};
use a2c::algo::{A2cLearner, PpoLearner};
use a2c::config::{Algorithm, Config};
use a2c::env::{Env, EnvSpec, VecEnv, VectorEnv};
use a2c::export::{encode, mlp_policy, ActionBox};
use a2c::files::write_atomic;
use a2c::policy::{ActorCritic, MlpActorCritic};
use a2c::records::{evals_csv, scores_csv};
use a2c::run::checkpoint::{self, GameDetails, Metadata, TrainingProgress, GYMNASIUM_FORMAT};
use a2c::run::drive::{
    Event, LearnerState, OnPolicyRun, ResumeState, RolloutLearner, Snapshot, SnapshotKind,
    TrainingOutcome,
};
use a2c::run::folder::{create_run_folder, write_run_config};
use a2c::run::pendulum::{PendulumCheckpoint, PendulumDetails};
use a2c::run::resume::{self, RESUME_FILE};
use a2c::run::tb_log::TensorBoardLog;
use a2c::run::{evaluate, new_mlp_model, Scoreboard};
use a2c::Error;
use candle_core::Tensor;
use indicatif::{ProgressBar, ProgressStyle};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray2, PyReadonlyArrayDyn};
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The part of a checkpoint's metadata that describes a Gymnasium environment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GymnasiumDetails {
    /// The environment's id (`env.spec.id`), or its class name.
    pub env_id: String,
    /// Length of an observation.
    pub observation_size: usize,
    /// Lower bound of each action coordinate (the policy acts in `[-1, 1]`, mapped to these).
    pub action_low: Vec<f64>,
    /// Upper bound of each action coordinate.
    pub action_high: Vec<f64>,
}

impl GameDetails for GymnasiumDetails {
    type Model = MlpActorCritic;
    const FORMAT: &'static str = GYMNASIUM_FORMAT;

    fn check(&self, _config: &Config) -> Result<(), String> {
        if self.action_low.len() != self.action_high.len() || self.action_low.is_empty() {
            return Err("action_low and action_high must have the same, non-zero length".into());
        }
        if self.observation_size == 0 {
            return Err("observation_size must be at least 1".into());
        }
        check_action_bounds(&self.action_low, &self.action_high)
    }

    fn empty_model(&self, config: &Config) -> a2c::Result<MlpActorCritic> {
        new_mlp_model(self.observation_size, self.action_low.len(), 1.0, config)
    }
}

/// The best-evaluated weights of a run, and its progress when they were evaluated.
type Best = (MlpActorCritic, TrainingProgress);

/// How often, at most, training on the built-in Pendulum (which runs no Python) asks Python
/// whether a signal arrived: Ctrl-C stops it within this and one update.
const SIGNAL_CHECK_INTERVAL: Duration = Duration::from_millis(50);

/// Which environment an agent learns on.
#[derive(Debug, Clone)]
enum Environment {
    /// The built-in Pendulum (`"pendulum"`), stepped in Rust without Python.
    Pendulum,
    /// A Gymnasium environment, stepped through the bridge.
    Gymnasium(GymnasiumDetails),
}

/// A trained or untrained agent (`a2c._native.Agent`).
#[pyclass(module = "a2c._native")]
pub struct Agent {
    config: Config,
    environment: Environment,
    model: MlpActorCritic,
    /// The best-evaluated weights of the last `learn` and its progress then, if it evaluated.
    best: Option<Best>,
    /// The episodes and evaluations of the last `learn`, and its steps.
    board: Scoreboard,
    steps: u64,
    /// The generator of stochastic `predict` calls, seeded by the config's seed.
    rng: ChaCha8Rng,
    /// What a `learn` that continues the last one starts from: its step count, optimiser
    /// moments, reward statistics, generators and records (`None` before any `learn`).
    carry: Option<ResumeState>,
    /// The TensorBoard log of the last `learn` that wrote one, and its folder: a continuing
    /// `learn` into the same folder appends to it.
    tensorboard: Option<(PathBuf, TensorBoardLog)>,
}

/// The Python exception for `error`: the environment's own exception where it raised one.
fn to_python(error: Error, failure: &Failure) -> PyErr {
    if let Some(raised) = failure.take() {
        return raised;
    }
    match error {
        Error::Config { message, .. } => PyValueError::new_err(message),
        Error::Environment { .. } | Error::Argument(_) | Error::BadFile { .. } => {
            PyValueError::new_err(error.to_string())
        }
        other => PyRuntimeError::new_err(other.to_string()),
    }
}

/// A message of the run folder's rules, worded for `save`: its `dir` and `overwrite=True`
/// where the command line's says `--out DIR` and `--overwrite`.
fn python_wording(message: &str) -> String {
    let message = message.strip_prefix("--out ").unwrap_or(message);
    message
        .replace("add --overwrite", "pass overwrite=True")
        .replace("--overwrite", "overwrite=True")
}

/// A config error for `assignment` as the Python keyword argument it came from.
fn setting_error(assignment: &str, error: Error) -> PyErr {
    match error {
        Error::Config { message, .. } => {
            PyValueError::new_err(format!("setting {assignment}: {message}"))
        }
        other => PyValueError::new_err(other.to_string()),
    }
}

/// `preset` with the `key=value` `settings` applied in order, each checked as `--set` is.
fn config_of(preset: &str, settings: &[String]) -> PyResult<Config> {
    let mut config =
        Config::preset(preset).map_err(|e| PyValueError::new_err(format!("preset: {e}")))?;
    for assignment in settings {
        config = config
            .apply_override(assignment)
            .map_err(|e| setting_error(assignment, e))?;
    }
    match config.algorithm {
        Algorithm::A2c | Algorithm::Ppo => Ok(config),
        other => Err(PyValueError::new_err(format!(
            "algorithm \"{}\": the Python package trains with \"a2c\" or \"ppo\" (the book \
             learner and A3C run from the command line, `a2c train pendulum --preset {}`)",
            key_value(other),
            key_value(other)
        ))),
    }
}

/// `algorithm` as the config's `algorithm` key and the preset names spell it (`"a3c"`).
fn key_value(algorithm: Algorithm) -> String {
    algorithm.name().to_lowercase()
}

/// A progress bar over `total` steps (hidden unless `show`).
fn new_progress_bar(total: u64, show: bool) -> ProgressBar {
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
type Trained = (MlpActorCritic, TrainingOutcome, Option<Best>, ResumeState);

/// How a `learn` runs besides its config: where it starts and what it tells Python.
struct Course<'a> {
    /// The state of the run it continues, if it continues one.
    carry: Option<ResumeState>,
    /// Set to stop the run after the update in progress.
    stop: Arc<AtomicBool>,
    /// Called with every regular checkpoint's model, steps and records (the live agent).
    live: &'a mut (dyn FnMut(&Snapshot<'_, MlpActorCritic>) -> a2c::Result<()> + Send),
}

/// Trains `model` with `config`'s on-policy learner on `envs`, evaluating (where the config
/// asks) on environments from `make_eval_env`, continuing `course.carry` where given.
fn train_on<E: Env, V: VectorEnv>(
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
    let (model, outcome, carried) = match config.algorithm {
        Algorithm::Ppo => run_with::<E, PpoLearner<_>, V>(
            envs,
            make_eval_env,
            model,
            config,
            course.carry,
            course.stop,
        )?
        .run_carrying(observer, &mut saver)?,
        _ => run_with::<E, A2cLearner<_>, V>(
            envs,
            make_eval_env,
            model,
            config,
            course.carry,
            course.stop,
        )?
        .run_carrying(observer, &mut saver)?,
    };
    Ok((model, outcome, best, carried))
}

/// The on-policy run of learner `L`: fresh, or continuing `carry`; stopped by `stop`.
fn run_with<E: Env, L: RolloutLearner<MlpActorCritic>, V: VectorEnv>(
    envs: V,
    make_eval_env: impl Fn() -> E,
    model: MlpActorCritic,
    config: &Config,
    carry: Option<ResumeState>,
    stop: Arc<AtomicBool>,
) -> a2c::Result<OnPolicyRun<E, MlpActorCritic, L, V>> {
    let run = match carry {
        None => OnPolicyRun::with_envs(envs, make_eval_env, model, config),
        Some(state) => OnPolicyRun::continuing(envs, make_eval_env, model, config, state)
            .map_err(|message| Error::Argument(format!("cannot continue the run: {message}")))?,
    };
    Ok(run.stopping_when(stop))
}

#[pymethods]
impl Agent {
    /// A fresh agent of `preset` with `settings` (`key=value`, TOML values) for the built-in
    /// Pendulum (`env_id == "pendulum"`, no spaces) or a Gymnasium environment with
    /// observations of `observation_size` numbers and actions in `[action_low, action_high]`.
    #[new]
    #[pyo3(signature = (preset, settings, env_id, observation_size=None, action_low=None, action_high=None))]
    fn new(
        preset: &str,
        settings: Vec<String>,
        env_id: &str,
        observation_size: Option<usize>,
        action_low: Option<Vec<f64>>,
        action_high: Option<Vec<f64>>,
    ) -> PyResult<Self> {
        let config = config_of(preset, &settings)?;
        let environment = match (observation_size, action_low, action_high) {
            (Some(observation_size), Some(action_low), Some(action_high)) => {
                let details = GymnasiumDetails {
                    env_id: env_id.to_string(),
                    observation_size,
                    action_low,
                    action_high,
                };
                details.check(&config).map_err(PyValueError::new_err)?;
                Environment::Gymnasium(details)
            }
            _ => Environment::Pendulum,
        };
        let model = match &environment {
            Environment::Pendulum => {
                a2c::run::new_model(&EnvSpec::pendulum_from(&config).make(), &config)
            }
            Environment::Gymnasium(details) => details.empty_model(&config),
        }
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok(Self::with_model(config, environment, model))
    }

    /// Trains for `total_timesteps` more steps: on the built-in Pendulum when `envs` is
    /// `None`, otherwise on the `gymnasium.vector` environment `envs` (SAME_STEP autoreset),
    /// evaluating on environments from `make_eval_env` where the config asks for evaluations.
    /// With `continue_run` (and an earlier `learn` or a loaded run with its resume file) the
    /// run goes on from the last one's steps, optimiser moments, learning-rate schedule,
    /// reward statistics and records, the schedule now running to `total_timesteps` more
    /// steps; otherwise it starts afresh from the current weights. `should_stop` (called
    /// after every update) returning true stops training after that update, keeping what it
    /// learned. With `live`, the agent's weights, steps and records are brought up to date
    /// after every update, for Python code called during training. The GIL is released
    /// while the learner computes.
    /// With `tensorboard`, the run's scalars (episode scores, losses, entropy, learning rate,
    /// ...) are written as TensorBoard events into that folder's `tb/`.
    #[pyo3(signature = (total_timesteps, envs=None, make_eval_env=None, progress_bar=true, continue_run=false, should_stop=None, live=false, tensorboard=None))]
    #[allow(clippy::too_many_arguments)]
    fn learn(
        slf: Py<Self>,
        py: Python<'_>,
        total_timesteps: u64,
        envs: Option<Bound<'_, PyAny>>,
        make_eval_env: Option<Py<PyAny>>,
        progress_bar: bool,
        continue_run: bool,
        should_stop: Option<Py<PyAny>>,
        live: bool,
        tensorboard: Option<PathBuf>,
    ) -> PyResult<()> {
        let failure = Failure::default();
        let (mut config, environment, model, carry, before) = {
            let this = slf.borrow(py);
            if !matches!(this.config.algorithm, Algorithm::A2c | Algorithm::Ppo) {
                return Err(PyValueError::new_err(format!(
                    "this agent's config trains with \"{}\"; the Python package trains with \
                     \"a2c\" or \"ppo\" (continue it from the command line, `a2c resume`)",
                    key_value(this.config.algorithm)
                )));
            }
            let model = this
                .model
                .deep_copy()
                .map_err(|e| to_python(e.into(), &failure))?;
            let backup = this
                .model
                .deep_copy()
                .map_err(|e| to_python(e.into(), &failure))?;
            let before = (this.steps, this.board.clone(), backup);
            let carry = if continue_run {
                this.carry.clone()
            } else {
                None
            };
            (
                this.config.clone(),
                this.environment.clone(),
                model,
                carry,
                before,
            )
        };
        let start = carry.as_ref().map_or(0, |state| state.steps);
        let mut settings = vec![format!("max_steps={}", start + total_timesteps)];
        if let Some(envs) = &envs {
            let n: usize = envs.getattr("num_envs")?.extract()?;
            settings.push(format!("n_envs={n}"));
        }
        for assignment in &settings {
            config = config
                .apply_override(assignment)
                .map_err(|e| setting_error(assignment, e))?;
        }
        if live {
            // A regular checkpoint after every rollout: the snapshot the live agent takes.
            config.checkpoint_every_steps = (config.n_envs * config.n_steps) as u64;
        }
        let mut tb_log = match tensorboard {
            None => None,
            Some(dir) => {
                let kept = slf.borrow_mut(py).tensorboard.take();
                match kept {
                    Some((kept_dir, log)) if continue_run && kept_dir == dir => Some((dir, log)),
                    _ => {
                        let log = TensorBoardLog::create(&dir)
                            .map_err(|e| PyValueError::new_err(e.to_string()))?;
                        Some((dir, log))
                    }
                }
            }
        };
        let bar = new_progress_bar(total_timesteps, progress_bar);
        let watch = failure.clone();
        let stop = Arc::new(AtomicBool::new(false));
        let stop_flag = stop.clone();
        let mut signals_checked = Instant::now();
        let mut observer = |event: Event<'_>| -> a2c::Result<()> {
            // Python's handler of Ctrl-C (KeyboardInterrupt) runs only when asked; the
            // Gymnasium bridge asks at every step, the built-in Pendulum's loop asks here.
            if signals_checked.elapsed() >= SIGNAL_CHECK_INTERVAL {
                signals_checked = Instant::now();
                if let Err(raised) = Python::attach(|py| py.check_signals()) {
                    watch.record(raised);
                    return Err(Error::Interrupted);
                }
            }
            if let Some((_, log)) = tb_log.as_mut() {
                log.log(&event)?;
            }
            match event {
                Event::Step(report) => {
                    bar.set_position(report.steps.saturating_sub(start).min(total_timesteps));
                    if let Some(check) = &should_stop {
                        let asked = Python::attach(|py| check.bind(py).call0()?.is_truthy());
                        match asked {
                            Ok(true) => stop_flag.store(true, Ordering::SeqCst),
                            Ok(false) => {}
                            Err(raised) => {
                                watch.record(raised);
                            }
                        }
                    }
                }
                Event::Episode(record) => {
                    bar.set_message(format!("mean score {:.1}", record.rolling_mean))
                }
                _ => {}
            }
            match watch.happened() {
                true => Err(Error::Environment {
                    step: bar.position(),
                    message: "a Python call during training failed".into(),
                }),
                false => Ok(()),
            }
        };
        let agent = slf.clone_ref(py);
        let mut update_live = |snapshot: &Snapshot<'_, MlpActorCritic>| -> a2c::Result<()> {
            if !live {
                return Ok(());
            }
            let model = snapshot.model.deep_copy()?;
            Python::attach(|py| {
                if let Ok(mut this) = agent.bind(py).try_borrow_mut() {
                    this.model = model;
                    this.steps = snapshot.steps;
                    this.board = snapshot.board.clone();
                }
            });
            Ok(())
        };
        let course = Course {
            carry,
            stop: stop.clone(),
            live: &mut update_live,
        };
        let trained = match (&environment, envs) {
            (Environment::Pendulum, _) => {
                let spec = EnvSpec::pendulum_from(&config);
                let envs = VecEnv::new((0..config.n_envs).map(|_| spec.make()).collect());
                py.detach(|| train_on(envs, || spec.make(), model, &config, &mut observer, course))
            }
            (Environment::Gymnasium(details), Some(envs)) => {
                let envs = GymVectorEnv::new(&envs, failure.clone())?;
                // The ledger makes its one evaluation environment only where the config
                // evaluates; it is made here, holding the GIL.
                let eval_env = match (config.eval_every_steps > 0, &make_eval_env) {
                    (false, _) => None,
                    (true, Some(factory)) => {
                        let env = factory.bind(py).call0()?;
                        Some(GymEnv::new(&env, &details.env_id, failure.clone())?)
                    }
                    (true, None) => {
                        return Err(PyValueError::new_err(
                            "evaluations during training (eval_every_steps > 0) need an \
                             eval_env",
                        ))
                    }
                };
                let eval_env = std::sync::Mutex::new(eval_env);
                let make = || {
                    let mut env = eval_env.lock().unwrap_or_else(|e| e.into_inner());
                    env.take()
                        .expect("the ledger makes one evaluation environment")
                };
                py.detach(|| train_on(envs, make, model, &config, &mut observer, course))
            }
            (Environment::Gymnasium(_), None) => {
                return Err(PyValueError::new_err(
                    "a Gymnasium agent learns on a vector environment",
                ))
            }
        };
        bar.finish_and_clear();
        let mut this = slf.borrow_mut(py);
        if let Some((dir, mut log)) = tb_log {
            log.flush()
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            this.tensorboard = Some((dir, log));
        }
        // A failed or interrupted learn leaves the agent as it was before it.
        let restore = |this: &mut Self| (this.steps, this.board, this.model) = before;
        let (model, outcome, best, carried) = match trained {
            Ok(trained) => trained,
            Err(e) => {
                restore(&mut this);
                return Err(to_python(e, &failure));
            }
        };
        if let Some(raised) = failure.take() {
            restore(&mut this);
            return Err(raised);
        }
        if outcome.interrupted && !stop.load(Ordering::SeqCst) {
            restore(&mut this);
            return Err(PyKeyboardInterrupt::new_err("training was interrupted"));
        }
        this.model = model;
        this.best = best;
        this.steps = outcome.steps;
        this.board = outcome.scoreboard;
        this.carry = Some(carried);
        Ok(())
    }

    /// The actions for `observations` (one row each), in `[-1, 1]`: the mean action with
    /// `deterministic`, otherwise a draw from the policy.
    fn predict<'py>(
        &mut self,
        py: Python<'py>,
        observations: PyReadonlyArray2<'py, f64>,
        deterministic: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let size = self.model.observation_size();
        let rows = observations.as_array();
        if rows.ncols() != size {
            return Err(PyValueError::new_err(format!(
                "observations of {} numbers given; the agent observes {size}",
                rows.ncols()
            )));
        }
        let mut actions = Vec::with_capacity(rows.nrows() * self.model.action_size());
        for row in rows.rows() {
            let row: Vec<f64> = row.iter().copied().collect();
            if let Some(bad) = row.iter().find(|v| !v.is_finite()) {
                return Err(PyValueError::new_err(format!(
                    "non-finite observation ({bad})"
                )));
            }
            let action = self
                .model
                .act(&row, deterministic, &mut self.rng)
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
            actions.extend(action);
        }
        let bound = self.model.action_bound();
        let unit: Vec<f64> = actions.iter().map(|a| a / bound).collect();
        let array =
            PyArray1::from_vec(py, unit).reshape([rows.nrows(), self.model.action_size()])?;
        Ok(array.into_any())
    }

    /// Returns of `episodes` deterministic episodes on the built-in Pendulum, the first
    /// reset with `seed` (as `a2c eval` plays them).
    fn evaluate_builtin(&self, py: Python<'_>, episodes: usize, seed: u64) -> PyResult<Vec<f64>> {
        let spec = EnvSpec::pendulum_from(&self.config);
        let summary = py
            .detach(|| evaluate(&self.model, &mut spec.make(), episodes, true, seed))
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok(summary.returns)
    }

    /// Writes the run folder `dir` as `a2c train` does: `config.toml`, `checkpoint.*` (and
    /// `best.*` when the last `learn` evaluated), `scores.csv`, `evals.csv` and
    /// `learning_curve.png`, each file atomically, holding the folder's lock. The folder rules
    /// are the command line's `--out`: `dir` is made if missing and must be empty, or hold an
    /// earlier a2c run, which `overwrite` replaces (its files removed, other files kept).
    #[pyo3(signature = (dir, overwrite=false))]
    fn save(&self, dir: PathBuf, overwrite: bool) -> PyResult<()> {
        self.write_folder(&dir, overwrite).map_err(|e| match e {
            Error::Argument(message) => PyValueError::new_err(python_wording(&message)),
            Error::Io { .. } | Error::BadFile { .. } => PyValueError::new_err(e.to_string()),
            other => PyRuntimeError::new_err(other.to_string()),
        })
    }

    /// The agent saved in the run folder `dir` (written by `save` or by `a2c train pendulum`),
    /// with its step count and, where the folder has the resume file `save` writes, what a
    /// continuing `learn` starts from.
    #[staticmethod]
    fn load(dir: PathBuf) -> PyResult<Self> {
        let bad = |e: Error| PyValueError::new_err(e.to_string());
        let (mut agent, steps) = if checkpoint::format(&dir).as_deref() == Some(GYMNASIUM_FORMAT) {
            let saved: checkpoint::Checkpoint<GymnasiumDetails> =
                checkpoint::load(&dir).map_err(bad)?;
            let config = saved.metadata.config.clone();
            let environment = Environment::Gymnasium(saved.metadata.details.clone());
            let steps = saved.metadata.progress.steps;
            (Self::with_model(config, environment, saved.model), steps)
        } else {
            let saved: PendulumCheckpoint = a2c::run::pendulum::load(&dir).map_err(bad)?;
            let config = saved.metadata.config.clone();
            let steps = saved.metadata.progress.steps;
            (
                Self::with_model(config, Environment::Pendulum, saved.model),
                steps,
            )
        };
        agent.steps = steps;
        let resume_file = dir.join(RESUME_FILE);
        if resume_file.exists() {
            let (_, state) = resume::load(&resume_file).map_err(bad)?;
            // The resume file of a run continued by `a2c resume` holds its environments; only
            // the one `save` writes (environments left out) is continued here.
            let carried = matches!(
                &state.learner,
                LearnerState::OnPolicy { collector, .. } if collector.envs.is_empty()
            );
            if carried && state.steps == steps {
                agent.carry = Some(state);
            }
        }
        Ok(agent)
    }

    /// The network's weights, by their checkpoint names, as float64 arrays.
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let dict = PyDict::new(py);
        for (name, var) in self.model.named_vars() {
            let shape = var.dims().to_vec();
            let values: Vec<f64> = var
                .as_tensor()
                .flatten_all()
                .and_then(|t| t.to_dtype(candle_core::DType::F64))
                .and_then(|t| t.to_vec1())
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
            let array = PyArray1::from_vec(py, values).reshape(shape)?;
            dict.set_item(name, array)?;
        }
        Ok(dict)
    }

    /// Sets the network's weights from `parameters` (name to array, as `parameters` gives):
    /// every name must be one of the network's and every array of its shape; with `exact`,
    /// every weight must be given.
    fn set_parameters(&mut self, parameters: Bound<'_, PyDict>, exact: bool) -> PyResult<()> {
        let vars = self.model.named_vars();
        let mut updates = Vec::new();
        for (key, value) in parameters.iter() {
            let name: String = key.extract()?;
            let Some((_, var)) = vars.iter().find(|(n, _)| *n == name) else {
                let names: Vec<&str> = vars.iter().map(|(n, _)| n.as_str()).collect();
                return Err(PyValueError::new_err(format!(
                    "no weight {name:?} in the network (it has {})",
                    names.join(", ")
                )));
            };
            let numpy = py_numpy(&value)?;
            let array: PyReadonlyArrayDyn<'_, f64> = numpy.extract()?;
            let array = array.as_array();
            if array.shape() != var.dims() {
                return Err(PyValueError::new_err(format!(
                    "weight {name:?} has shape {:?}, given {:?}",
                    var.dims(),
                    array.shape()
                )));
            }
            let values: Vec<f64> = array.iter().copied().collect();
            if let Some(bad) = values.iter().find(|v| !v.is_finite()) {
                return Err(PyValueError::new_err(format!(
                    "weight {name:?} holds {bad}, not a finite number"
                )));
            }
            updates.push((var.clone(), values));
        }
        if exact && updates.len() != vars.len() {
            let missing: Vec<&str> = vars
                .iter()
                .map(|(n, _)| n.as_str())
                .filter(|n| !parameters.contains(*n).unwrap_or(false))
                .collect();
            return Err(PyValueError::new_err(format!(
                "weights missing: {} (pass exact_match=False to set some)",
                missing.join(", ")
            )));
        }
        for (var, values) in updates {
            Tensor::from_vec(values, var.dims(), var.device())
                .and_then(|t| t.to_dtype(var.dtype()))
                .and_then(|t| var.set(&t))
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        }
        Ok(())
    }

    /// The config as TOML (every setting).
    #[getter]
    fn config_toml(&self) -> String {
        self.config.to_toml()
    }

    /// The learner, as the config's `algorithm` key says: `"a2c"` or `"ppo"`.
    #[getter]
    fn algorithm(&self) -> String {
        key_value(self.config.algorithm)
    }

    /// Environments stepped together.
    #[getter]
    fn n_envs(&self) -> usize {
        self.config.n_envs
    }

    /// Steps of each environment per rollout.
    #[getter]
    fn n_steps(&self) -> usize {
        self.config.n_steps
    }

    /// Steps between evaluations during training (0: none).
    #[getter]
    fn eval_every_steps(&self) -> u64 {
        self.config.eval_every_steps
    }

    /// The environment id: `"pendulum"` for the built-in one.
    #[getter]
    fn env_id(&self) -> String {
        match &self.environment {
            Environment::Pendulum => "pendulum".into(),
            Environment::Gymnasium(details) => details.env_id.clone(),
        }
    }

    /// Writes the agent's deterministic policy to the ONNX file `path`, atomically: input
    /// `observation` (batch, observation size), output `action` (batch, action size), both
    /// float32, with the observation normalisation, the network, the clip and, for a
    /// Gymnasium environment, the mapping of `[-1, 1]` onto the Box bounds inside the graph
    /// (what `predict` returns with `deterministic`).
    fn export_onnx(&self, path: PathBuf) -> PyResult<()> {
        let action_box = match &self.environment {
            Environment::Pendulum => None,
            Environment::Gymnasium(details) => Some(ActionBox {
                low: details.action_low.clone(),
                high: details.action_high.clone(),
            }),
        };
        let model = mlp_policy(&self.model, action_box.as_ref())
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        write_atomic(&path, &encode(&model)).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// The lower and upper bounds of every action coordinate.
    #[getter]
    fn action_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        match &self.environment {
            Environment::Pendulum => {
                let bound = self.model.action_bound();
                let n = self.model.action_size();
                (vec![-bound; n], vec![bound; n])
            }
            Environment::Gymnasium(details) => {
                (details.action_low.clone(), details.action_high.clone())
            }
        }
    }

    /// Steps the last `learn` took.
    #[getter]
    fn num_timesteps(&self) -> u64 {
        self.steps
    }

    /// `(steps, score)` of every episode of the last `learn`.
    #[getter]
    fn episodes(&self) -> Vec<(u64, f64)> {
        self.board
            .records
            .iter()
            .map(|r| (r.steps, r.score))
            .collect()
    }

    /// `(steps, mean, standard error)` of every evaluation during the last `learn`.
    #[getter]
    fn evaluations(&self) -> Vec<(u64, f64, Option<f64>)> {
        self.board
            .evals
            .iter()
            .map(|e| (e.steps, e.mean_return, e.standard_error))
            .collect()
    }
}

impl Agent {
    fn with_model(config: Config, environment: Environment, model: MlpActorCritic) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            board: Scoreboard::new(&config),
            steps: 0,
            best: None,
            carry: None,
            tensorboard: None,
            config,
            environment,
            model,
        }
    }

    /// Writes the run folder `dir` (see `save`), holding its lock throughout.
    fn write_folder(&self, dir: &Path, overwrite: bool) -> a2c::Result<()> {
        let folder = create_run_folder(Some(dir), "", overwrite)?;
        let dir = folder.dir.as_path();
        let progress = TrainingProgress::of(&self.board, self.steps);
        match &self.environment {
            Environment::Pendulum => {
                write_run_config(dir, &self.config, "pendulum")?;
                let details = PendulumDetails::of(&EnvSpec::pendulum_from(&self.config));
                self.write_checkpoints(dir, details, progress)?;
            }
            Environment::Gymnasium(details) => {
                let header = format!(
                    "# The full config of an agent trained in Python on {}; `a2c.load` reads \
                     the folder back.\n",
                    details.env_id
                );
                let text = format!("{header}{}", self.config.to_toml());
                write_atomic(&dir.join("config.toml"), text.as_bytes())?;
                self.write_checkpoints(dir, details.clone(), progress)?;
            }
        }
        write_atomic(
            &dir.join("scores.csv"),
            scores_csv(&self.board.records).as_bytes(),
        )?;
        write_atomic(
            &dir.join("evals.csv"),
            evals_csv(&self.board.evals).as_bytes(),
        )?;
        let title = format!(
            "{}, {}, seed {}",
            self.env_id(),
            self.config.algorithm.name(),
            self.config.seed
        );
        a2c::report::plot::learning_curve(
            &self.board.records,
            &self.board.evals,
            None,
            None,
            self.config.reward_scale,
            &title,
            &dir.join("learning_curve.png"),
        )
    }

    fn write_checkpoints<D: GameDetails<Model = MlpActorCritic>>(
        &self,
        dir: &Path,
        details: D,
        progress: TrainingProgress,
    ) -> a2c::Result<()> {
        // One id for the folder's files, so that readers refuse weights copied from another.
        let run_id = Some(a2c::run::resume::new_run_id());
        let metadata = Metadata {
            run_id: run_id.clone(),
            ..Metadata::new(details.clone(), &self.config, progress)
        };
        checkpoint::save(dir, checkpoint::LATEST, &self.model, &metadata)?;
        if let Some(carry) = &self.carry {
            let state = ResumeState {
                run_id: run_id.clone(),
                ..carry.clone()
            };
            resume::save(&dir.join(RESUME_FILE), &self.model, &state)?;
        }
        if let Some((model, progress)) = &self.best {
            let metadata = Metadata {
                run_id,
                ..Metadata::new(details, &self.config, progress.clone())
            };
            checkpoint::save(dir, checkpoint::BEST, model, &metadata)?;
        }
        Ok(())
    }
}

/// `value` as a contiguous float64 numpy array.
fn py_numpy<'py>(value: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let numpy = value.py().import("numpy")?;
    numpy.call_method1("ascontiguousarray", (value, "float64"))
}
