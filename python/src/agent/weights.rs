//! The network's weights as numpy arrays, by their checkpoint names: what `parameters` gives
//! and `set_parameters` takes.

use a2c::policy::{ActorCritic, MlpActorCritic};
use candle_core::Tensor;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArrayDyn};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The weights of `model`, by their checkpoint names, as float64 arrays.
pub(super) fn arrays<'py>(model: &MlpActorCritic, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    for (name, var) in model.named_vars() {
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

/// Sets the weights of `model` from `parameters` (name to array, as [`arrays`] gives): every
/// name must be one of the network's and every array of its shape; with `exact`, every
/// weight must be given.
pub(super) fn set(
    model: &MlpActorCritic,
    parameters: &Bound<'_, PyDict>,
    exact: bool,
) -> PyResult<()> {
    let vars = model.named_vars();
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

/// `value` as a contiguous float64 numpy array.
fn py_numpy<'py>(value: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let numpy = value.py().import("numpy")?;
    numpy.call_method1("ascontiguousarray", (value, "float64"))
}
