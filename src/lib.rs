//! # a2c: advantage actor-critic for continuous actions
//!
//! The data path of every run goes one way: an **environment** ([`mod@env`]) produces
//! observations, a **policy** ([`policy`]) turns them into Gaussian action distributions, a
//! **training driver** ([`run::drive`]) gathers the experience, a **learner** ([`algo`]) turns
//! it into gradients, the **optimisers** ([`algo::NetworkOptimizers`] over [`nn::Optimizer`])
//! update the parameters, and the **run** ([`run`]) records what happened: scores
//! ([`records`]), checkpoints and plots ([`report`]). Settings come from presets and TOML files
//! ([`config`]), which hands each component its own settings. `docs/architecture.md` says
//! which module may use which.
//!
//! Train the reference agent for a few episodes and evaluate it:
//!
//! ```
//! use a2c::{config::Config, run};
//!
//! let config = Config::preset("a2c")?.apply_override("max_steps=2000")?;
//! let spec = run::EnvSpec::pendulum_from(&config)?;
//! let model = run::new_model(&spec.make(), &config)?;
//! let (model, outcome) = run::train_a2c(|| spec.make(), model, &config, &mut |_| Ok(()))?;
//! assert!(outcome.steps >= 2000);
//!
//! let summary = run::evaluate(&model, &mut spec.make(), 3, true, 7)?;
//! assert!(summary.mean_return < 0.0);
//! # Ok::<(), a2c::Error>(())
//! ```
//!
//! Your own environment only has to implement [`env::Env`].

pub mod algo;
pub mod backtest;
pub mod bench;
pub mod cli;
pub mod cluster;
pub mod config;
pub mod env;
pub mod error;
pub mod export;
pub mod files;
pub mod market;
pub mod nn;
pub mod output;
pub mod policy;
pub mod records;
pub mod report;
pub mod rng;
pub mod run;
pub mod stats;
pub mod text;

pub use error::{Error, Result};
