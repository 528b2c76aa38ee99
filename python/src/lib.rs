//! The native part of the Python package `a2c`: the [`agent::Agent`] that `a2c.A2C` and
//! `a2c.PPO` hold, and the [`bridge`] through which the library's learners step Gymnasium
//! environments. The Python part (`python/a2c/`) checks the spaces, builds the vector
//! environments and gives the Stable-Baselines3-style interface.

mod agent;
mod bridge;

use pyo3::prelude::*;

/// The allocator the `a2c` command line uses (see its `main.rs`): candle's many small tensors
/// are cheaper to allocate with mimalloc than with the system's malloc.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// The names of every config key of continuous control (the keyword arguments of `a2c.A2C`
/// and `a2c.PPO` beyond Stable-Baselines3's), for the Python side's suggestions of a mistyped
/// one; `game` is none of them (the package's agents are continuous control's).
#[pyfunction]
fn setting_names() -> Vec<String> {
    let mut names = a2c::config::Config::key_names(a2c::config::GameKind::Control);
    names.retain(|name| name != "game");
    names
}

/// The module `a2c._native`.
#[pymodule]
fn _native(module: &Bound<'_, PyModule>) -> PyResult<()> {
    module.add_class::<agent::Agent>()?;
    module.add_class::<bridge::Bridge>()?;
    module.add_function(wrap_pyfunction!(setting_names, module)?)?;
    module.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
