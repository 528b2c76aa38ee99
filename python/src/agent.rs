//! The agent the Python classes `a2c.A2C` and `a2c.PPO` hold: a config, the Gaussian MLP
//! actor-critic, and what its last `learn` recorded; trained by the library's on-policy driver
//! on the built-in Pendulum or on a bridged Gymnasium environment, saved as the command line's
//! run folders.

mod details;
mod errors;
mod folder;
mod training;
mod weights;

pub use details::GymnasiumDetails;

use crate::bridge::{Failure, GymEnv, GymVectorEnv};
use a2c::config::{Algorithm, Config};
use a2c::env::{EnvSpec, VecEnv};
use a2c::export::{encode, mlp_policy, ActionBox};
use a2c::files::write_atomic;
use a2c::policy::{ActorCritic, MlpActorCritic};
use a2c::run::checkpoint::GameDetails;
use a2c::run::drive::{Event, ResumeState, Snapshot};
use a2c::run::tb_log::TensorBoardLog;
use a2c::run::{evaluate, Scoreboard};
use a2c::Error;
use errors::{config_of, key_value, python_wording, setting_error, to_python};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray2};
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;
use training::{new_progress_bar, train_on, Best, Course, Watch};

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

#[pymethods]
impl Agent {
    /// A fresh agent of `preset` with `settings` (`(key, value)` pairs of Python values) for the built-in
    /// Pendulum (`env_id == "pendulum"`, no spaces) or a Gymnasium environment with
    /// observations of `observation_size` numbers and actions in `[action_low, action_high]`.
    #[new]
    #[pyo3(signature = (preset, settings, env_id, observation_size=None, action_low=None, action_high=None))]
    fn new(
        preset: &str,
        settings: Vec<(String, Bound<'_, PyAny>)>,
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
            Environment::Pendulum => EnvSpec::pendulum_from(&config)
                .and_then(|spec| a2c::run::new_model(&spec.make(), &config)),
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
            if !matches!(this.config.run.algorithm, Algorithm::A2c | Algorithm::Ppo) {
                return Err(PyValueError::new_err(format!(
                    "this agent's config trains with \"{}\"; the Python package trains with \
                     \"a2c\" or \"ppo\" (continue it from the command line, `a2c resume`)",
                    key_value(this.config.run.algorithm)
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
            let before = (this.steps, this.board.clone(), backup, this.carry.clone());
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
        let steps = start + total_timesteps;
        let origin = format!("max_steps={steps}");
        config = config
            .changed(&origin, |c| c.run.max_steps = steps)
            .map_err(|e| setting_error(&origin, e))?;
        if let Some(envs) = &envs {
            let n: usize = envs.getattr("num_envs")?.extract()?;
            let origin = format!("n_envs={n}");
            config = config
                .changed(&origin, |c| c.learner.n_envs = n)
                .map_err(|e| setting_error(&origin, e))?;
        }
        if live {
            // A regular checkpoint after every rollout: the snapshot the live agent takes.
            config.run.checkpoint_every_steps =
                (config.learner.n_envs * config.learner.n_steps) as u64;
        }
        let tb_log = match tensorboard {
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
        let stop = Arc::new(AtomicBool::new(false));
        let mut watch = Watch {
            bar: new_progress_bar(total_timesteps, progress_bar),
            start,
            total: total_timesteps,
            tb_log,
            should_stop,
            stop: stop.clone(),
            failure: failure.clone(),
            signals_checked: Instant::now(),
        };
        let mut observer = |event: Event<'_>| watch.observe(event);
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
                    // What a `save` during training writes for a later `learn` to continue.
                    if let Some(carried) = &snapshot.carried {
                        this.carry = Some(carried.clone());
                    }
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
                let spec = EnvSpec::pendulum_from(&config).map_err(|e| to_python(e, &failure))?;
                let envs = VecEnv::new((0..config.learner.n_envs).map(|_| spec.make()).collect());
                py.detach(|| train_on(envs, || spec.make(), model, &config, &mut observer, course))
            }
            (Environment::Gymnasium(details), Some(envs)) => {
                let envs = GymVectorEnv::new(&envs, failure.clone())?;
                // The ledger makes its one evaluation environment only where the config
                // evaluates; it is made here, holding the GIL.
                let eval_env = match (config.run.eval_every_steps > 0, &make_eval_env) {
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
        watch.bar.finish_and_clear();
        let mut this = slf.borrow_mut(py);
        if let Some((dir, mut log)) = watch.tb_log {
            log.flush()
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            this.tensorboard = Some((dir, log));
        }
        // A failed or interrupted learn leaves the agent as it was before it.
        let restore = |this: &mut Self| (this.steps, this.board, this.model, this.carry) = before;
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
        let spec = EnvSpec::pendulum_from(&self.config)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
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
        Self::read_folder(&dir).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// The network's weights, by their checkpoint names, as float64 arrays.
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        weights::arrays(&self.model, py)
    }

    /// Sets the network's weights from `parameters` (name to array, as `parameters` gives):
    /// every name must be one of the network's and every array of its shape; with `exact`,
    /// every weight must be given.
    fn set_parameters(&mut self, parameters: Bound<'_, PyDict>, exact: bool) -> PyResult<()> {
        weights::set(&self.model, &parameters, exact)
    }

    /// The config as TOML (every setting).
    #[getter]
    fn config_toml(&self) -> String {
        self.config.to_toml()
    }

    /// The learner, as the config's `algorithm` key says: `"a2c"` or `"ppo"`.
    #[getter]
    fn algorithm(&self) -> String {
        key_value(self.config.run.algorithm)
    }

    /// Environments stepped together.
    #[getter]
    fn n_envs(&self) -> usize {
        self.config.learner.n_envs
    }

    /// Steps of each environment per rollout.
    #[getter]
    fn n_steps(&self) -> usize {
        self.config.learner.n_steps
    }

    /// Steps between evaluations during training (0: none).
    #[getter]
    fn eval_every_steps(&self) -> u64 {
        self.config.run.eval_every_steps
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
            rng: ChaCha8Rng::seed_from_u64(config.run.seed),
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
}
