//! The Gymnasium bridge: a `gymnasium.vector` environment as the [`VectorEnv`] the rollout
//! collector steps, and one `gymnasium.Env` as the [`Env`] of the evaluations during training.
//!
//! The learners act in `[-1, 1]` on every action coordinate; the bridge maps each action to
//! the Box space's bounds (`low + (a + 1) (high - low) / 2`). Observations, rewards and the
//! `terminated` / `truncated` flags pass through unchanged, so truncation bootstraps from the
//! true final observation (`info["final_obs"]` of the vector environment's `SAME_STEP`
//! autoreset) as in the built-in environments. Every Python call holds the GIL only while it
//! runs; the learners compute without it. A Python exception, a non-finite number or an array
//! of the wrong shape stops training: the first such failure is kept in a [`Failure`], which
//! the caller raises in Python once training has returned.

use a2c::env::{environment_seeds, BoxSpace, Env, Step, VecStep, VectorEnv};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::sync::{Arc, Mutex};

/// The first exception a bridged environment met, shared by every environment of a run.
#[derive(Debug, Clone, Default)]
pub struct Failure(Arc<Mutex<Option<PyErr>>>);

impl Failure {
    /// Keeps `error` unless an earlier one is kept, and returns its message.
    pub fn record(&self, error: PyErr) -> String {
        let message = Python::attach(|py| error.value(py).to_string());
        let mut slot = self.0.lock().unwrap_or_else(|e| e.into_inner());
        slot.get_or_insert(error);
        message
    }

    /// Whether a failure was recorded.
    pub fn happened(&self) -> bool {
        self.0.lock().map(|s| s.is_some()).unwrap_or(true)
    }

    /// The recorded exception, leaving the slot empty.
    pub fn take(&self) -> Option<PyErr> {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).take()
    }
}

/// A Box space's bounds and the numpy dtype of its actions.
#[derive(Debug)]
pub struct Bounds {
    /// Lower bound of each action coordinate.
    pub low: Vec<f64>,
    /// Upper bound of each action coordinate.
    pub high: Vec<f64>,
    dtype: Py<PyAny>,
}

impl Bounds {
    /// The bounds of the action space `space` (a `gymnasium.spaces.Box` whose bounds pass
    /// [`check_action_bounds`]; the Python side checks the type).
    pub fn of(space: &Bound<'_, PyAny>) -> PyResult<Self> {
        let (low, high) = box_bounds(space)?;
        if let Err(message) = check_action_bounds(&low, &high) {
            return Err(PyValueError::new_err(format!(
                "{message} (the space is {})",
                space.repr()?
            )));
        }
        Ok(Self {
            low,
            high,
            dtype: space.getattr("dtype")?.unbind(),
        })
    }

    /// Number of action coordinates.
    pub fn dim(&self) -> usize {
        self.low.len()
    }

    /// `actions` in `[-1, 1]` (rows of `dim` coordinates) mapped to the bounds.
    pub fn map(&self, actions: &[f64]) -> Vec<f64> {
        let d = self.dim();
        actions
            .iter()
            .enumerate()
            .map(|(k, a)| {
                let (lo, hi) = (self.low[k % d], self.high[k % d]);
                lo + (a.clamp(-1.0, 1.0) + 1.0) * 0.5 * (hi - lo)
            })
            .collect()
    }

    /// `actions` mapped to the bounds as a numpy array of `rows` rows in the space's dtype.
    fn array<'py>(
        &self,
        py: Python<'py>,
        actions: &[f64],
        rows: usize,
    ) -> PyResult<Bound<'py, PyAny>> {
        let mapped = PyArray1::from_vec(py, self.map(actions));
        let shaped = mapped.reshape([rows, self.dim()])?;
        shaped.call_method1("astype", (self.dtype.bind(py),))
    }
}

/// The largest bound magnitude accepted: float32's largest number (and beyond) is what
/// environments write for "unbounded", and the width of such a Box overflows float32.
const MAX_ACTION_BOUND: f64 = f32::MAX as f64;

/// Checks that the action bounds `low` and `high` (one pair per coordinate) are finite, of
/// magnitude below float32's largest number, and ordered; the learners act in `[-1, 1]`,
/// mapped onto them.
pub fn check_action_bounds(low: &[f64], high: &[f64]) -> Result<(), String> {
    let usable = |v: f64| v.is_finite() && v.abs() < MAX_ACTION_BOUND;
    for (i, (&lo, &hi)) in low.iter().zip(high).enumerate() {
        if !(usable(lo) && usable(hi)) {
            let (lo, hi) = (number(lo), number(hi));
            return Err(format!(
                "the action space must be bounded: coordinate {i} is [{lo}, {hi}], expected \
                 finite bounds of magnitude below {MAX_ACTION_BOUND:e} (float32's largest \
                 number means unbounded); wrap the environment so that its Box has the bounds \
                 its actions really take"
            ));
        }
        if lo > hi {
            return Err(format!(
                "the action space's coordinate {i} is [{lo}, {hi}]: expected low <= high"
            ));
        }
    }
    Ok(())
}

/// `v` as a message shows it: huge magnitudes in exponent notation (`3.4028234663852886e38`).
fn number(v: f64) -> String {
    match v.is_finite() && v.abs() >= 1e16 {
        true => format!("{v:e}"),
        false => v.to_string(),
    }
}

/// The low and high bounds of a Box space, flattened.
pub fn box_bounds(space: &Bound<'_, PyAny>) -> PyResult<(Vec<f64>, Vec<f64>)> {
    let numpy = space.py().import("numpy")?;
    let flat = |name: &str| -> PyResult<Vec<f64>> {
        let array = numpy.call_method1("ravel", (space.getattr(name)?,))?;
        floats(&numpy, &array, name)
    };
    Ok((flat("low")?, flat("high")?))
}

/// The numbers of `array` (any shape) as 64-bit floats, in C order (`numpy`: the module,
/// imported once per step by the caller).
fn floats(numpy: &Bound<'_, PyModule>, array: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    let contiguous = numpy.call_method1("ascontiguousarray", (array, "float64"))?;
    let view: PyReadonlyArrayDyn<'_, f64> = contiguous.extract().map_err(|_| {
        PyValueError::new_err(format!(
            "the environment's {what} is not an array of numbers"
        ))
    })?;
    Ok(view
        .as_slice()
        .map_err(|e| PyValueError::new_err(format!("{what}: {e}")))?
        .to_vec())
}

/// `array` as `len` booleans.
fn flags(
    numpy: &Bound<'_, PyModule>,
    array: &Bound<'_, PyAny>,
    len: usize,
    what: &str,
) -> PyResult<Vec<bool>> {
    let as_bool = numpy.call_method1("asarray", (array, "bool"))?;
    let view: PyReadonlyArrayDyn<'_, bool> = as_bool.extract()?;
    if view.len() != len {
        return Err(PyValueError::new_err(format!(
            "the environment returned {} {what} flags for {len} environments",
            view.len()
        )));
    }
    Ok(view.as_array().iter().copied().collect())
}

/// Checks that `values` holds `len` finite numbers; the error names `what`, the environment
/// and the coordinate.
fn check(values: &[f64], len: usize, per_env: usize, what: &str) -> PyResult<()> {
    if values.len() != len {
        return Err(PyValueError::new_err(format!(
            "the environment's {what} has {} numbers where {len} were expected",
            values.len()
        )));
    }
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(k) => Err(PyValueError::new_err(format!(
            "the environment returned a non-finite {what} ({} in coordinate {} of environment {})",
            values[k],
            k % per_env,
            k / per_env
        ))),
    }
}

/// A `gymnasium.vector` environment whose autoreset mode is `SAME_STEP`.
#[derive(Debug)]
pub struct GymVectorEnv {
    env: Py<PyAny>,
    n: usize,
    observation_size: usize,
    actions: Bounds,
    failure: Failure,
    /// A failure of a reset, reported by the next step.
    pending: Option<String>,
}

impl GymVectorEnv {
    /// Bridges the vector environment `env` (its single action space a Box), recording
    /// failures in `failure`.
    pub fn new(env: &Bound<'_, PyAny>, failure: Failure) -> PyResult<Self> {
        let n: usize = env.getattr("num_envs")?.extract()?;
        let (low, _) = box_bounds(&env.getattr("single_observation_space")?)?;
        Ok(Self {
            env: env.clone().unbind(),
            n,
            observation_size: low.len(),
            actions: Bounds::of(&env.getattr("single_action_space")?)?,
            failure,
            pending: None,
        })
    }

    fn step_in_python(&self, py: Python<'_>, actions: &[f64]) -> PyResult<VecStep> {
        py.check_signals()?;
        let numpy = py.import("numpy")?;
        let (n, size) = (self.n, self.observation_size);
        let actions = self.actions.array(py, actions, n)?;
        let result = self.env.bind(py).call_method1("step", (actions,))?;
        let item = |i: usize| result.get_item(i);
        let (observations, rewards, terminated, truncated, info) =
            (item(0)?, item(1)?, item(2)?, item(3)?, item(4)?);
        let observations = floats(&numpy, &observations, "observation")?;
        check(&observations, n * size, size, "observation")?;
        let rewards = floats(&numpy, &rewards, "reward")?;
        check(&rewards, n, 1, "reward")?;
        let terminated = flags(&numpy, &terminated, n, "terminated")?;
        let truncated = flags(&numpy, &truncated, n, "truncated")?;
        let mut final_observations = vec![None; n];
        let mask = info.call_method1("get", ("_final_obs",))?;
        if !mask.is_none() {
            let mask = flags(&numpy, &mask, n, "_final_obs")?;
            let finals = info.get_item("final_obs")?;
            for i in (0..n).filter(|&i| mask[i]) {
                let row = floats(&numpy, &finals.get_item(i)?, "final observation")?;
                check(&row, size, size, "final observation")?;
                final_observations[i] = Some(row);
            }
        }
        if let Some(i) =
            (0..n).find(|&i| (terminated[i] || truncated[i]) && final_observations[i].is_none())
        {
            return Err(PyValueError::new_err(format!(
                "environment {i}'s episode ended without info[\"final_obs\"]: the vector \
                 environment must reset with autoreset_mode=gymnasium.vector.AutoresetMode.SAME_STEP"
            )));
        }
        Ok(VecStep {
            observations,
            rewards,
            terminated,
            truncated,
            final_observations,
        })
    }
}

impl VectorEnv for GymVectorEnv {
    fn len(&self) -> usize {
        self.n
    }

    fn observation_size(&self) -> usize {
        self.observation_size
    }

    fn reset_with(&mut self, seeds: &[u64]) -> Vec<f64> {
        let (n, size) = (self.n, self.observation_size);
        let reset = Python::attach(|py| -> PyResult<Vec<f64>> {
            let kwargs = pyo3::types::PyDict::new(py);
            kwargs.set_item("seed", seeds.to_vec())?;
            let result = self.env.bind(py).call_method("reset", (), Some(&kwargs))?;
            let numpy = py.import("numpy")?;
            let observations = floats(&numpy, &result.get_item(0)?, "observation")?;
            check(&observations, n * size, size, "observation")?;
            Ok(observations)
        });
        reset.unwrap_or_else(|e| {
            self.pending = Some(self.failure.record(e));
            vec![0.0; n * size]
        })
    }

    fn step(&mut self, actions: &[f64]) -> Result<VecStep, String> {
        if let Some(message) = self.pending.take() {
            return Err(message);
        }
        Python::attach(|py| self.step_in_python(py, actions)).map_err(|e| self.failure.record(e))
    }
}

/// One `gymnasium.Env` (for the evaluations during training). A failure is recorded and ends
/// the episode; the training loop's observer then stops the run.
#[derive(Debug)]
pub struct GymEnv {
    env: Py<PyAny>,
    id: String,
    observations: BoxSpace,
    actions: Bounds,
    failure: Failure,
}

impl GymEnv {
    /// Bridges `env`, recording failures in `failure`.
    pub fn new(env: &Bound<'_, PyAny>, id: &str, failure: Failure) -> PyResult<Self> {
        let (low, high) = box_bounds(&env.getattr("observation_space")?)?;
        Ok(Self {
            env: env.clone().unbind(),
            id: id.to_string(),
            observations: BoxSpace { low, high },
            actions: Bounds::of(&env.getattr("action_space")?)?,
            failure,
        })
    }

    /// A zero observation, returned after a failure.
    fn blank(&self) -> Vec<f64> {
        vec![0.0; self.observations.dim()]
    }

    fn step_in_python(&self, py: Python<'_>, action: &[f64]) -> PyResult<Step> {
        py.check_signals()?;
        let action = self.actions.array(py, action, 1)?.get_item(0)?;
        let result = self.env.bind(py).call_method1("step", (action,))?;
        let (observation, reward, terminated, truncated, _info): (
            Bound<'_, PyAny>,
            f64,
            bool,
            bool,
            Bound<'_, PyAny>,
        ) = result.extract()?;
        let size = self.observations.dim();
        let observation = floats(&py.import("numpy")?, &observation, "observation")?;
        check(&observation, size, size, "observation")?;
        check(&[reward], 1, 1, "reward")?;
        Ok(Step {
            observation,
            reward,
            terminated,
            truncated,
        })
    }
}

impl Env for GymEnv {
    fn id(&self) -> &str {
        &self.id
    }

    fn observation_space(&self) -> BoxSpace {
        self.observations.clone()
    }

    fn action_space(&self) -> BoxSpace {
        BoxSpace::symmetric(self.actions.dim(), 1.0)
    }

    fn reset(&mut self, seed: Option<u64>) -> Vec<f64> {
        let size = self.observations.dim();
        let reset = Python::attach(|py| -> PyResult<Vec<f64>> {
            let kwargs = pyo3::types::PyDict::new(py);
            kwargs.set_item("seed", seed)?;
            let result = self.env.bind(py).call_method("reset", (), Some(&kwargs))?;
            let numpy = py.import("numpy")?;
            let observation = floats(&numpy, &result.get_item(0)?, "observation")?;
            check(&observation, size, size, "observation")?;
            Ok(observation)
        });
        reset.unwrap_or_else(|e| {
            self.failure.record(e);
            self.blank()
        })
    }

    fn step(&mut self, action: &[f64]) -> Step {
        Python::attach(|py| self.step_in_python(py, action)).unwrap_or_else(|e| {
            self.failure.record(e);
            Step {
                observation: self.blank(),
                reward: 0.0,
                terminated: true,
                truncated: false,
            }
        })
    }
}

/// The bridge as the learners see a vector environment (`a2c._native.Bridge`): resets with
/// the seeds the learners give, actions in `[-1, 1]`, and steps as `VecStep`s; for tests and
/// for checking an environment before a long run.
#[pyclass(module = "a2c._native")]
pub struct Bridge(GymVectorEnv, Failure);

#[pymethods]
impl Bridge {
    /// Bridges the `gymnasium.vector` environment `envs`.
    #[new]
    fn new(envs: &Bound<'_, PyAny>) -> PyResult<Self> {
        let failure = Failure::default();
        Ok(Self(GymVectorEnv::new(envs, failure.clone())?, failure))
    }

    /// Resets as the learners do with `seed`; returns the observations, row after row.
    fn reset(&mut self, py: Python<'_>, seed: u64) -> PyResult<Vec<f64>> {
        let seeds = environment_seeds(seed, 0, self.0.len());
        let observations = py.detach(|| self.0.reset_with(&seeds));
        self.raise()?;
        Ok(observations)
    }

    /// One step with `actions` in `[-1, 1]` (row after row): the observations, rewards,
    /// terminated and truncated flags, and the final observations of the episodes that ended.
    #[allow(clippy::type_complexity)]
    fn step(
        &mut self,
        py: Python<'_>,
        actions: Vec<f64>,
    ) -> PyResult<(
        Vec<f64>,
        Vec<f64>,
        Vec<bool>,
        Vec<bool>,
        Vec<Option<Vec<f64>>>,
    )> {
        let step = py.detach(|| self.0.step(&actions));
        self.raise()?;
        let step = step.map_err(PyValueError::new_err)?;
        Ok((
            step.observations,
            step.rewards,
            step.terminated,
            step.truncated,
            step.final_observations,
        ))
    }
}

impl Bridge {
    fn raise(&self) -> PyResult<()> {
        match self.1.take() {
            Some(error) => Err(error),
            None => Ok(()),
        }
    }
}
