//! # a2c: advantage actor-critic for continuous actions
//!
//! The data path of every run goes one way: an **environment** ([`env`]) produces
//! observations, a **policy** ([`policy`]) turns them into Gaussian action distributions, a
//! **learner** ([`algo`]) turns the experience into losses, the **optimiser** ([`nn::Adam`])
//! updates the parameters, and the **run** ([`run`]) records what happened: scores, checkpoints
//! and plots ([`report`]). Settings come from presets and TOML files ([`config`]).
//!
//! Train the reference agent for a few episodes and evaluate it:
//!
//! ```
//! use a2c::{config::Config, run};
//!
//! let config = Config::preset("a2c")?.apply_override("max_steps=2000")?;
//! let spec = run::EnvSpec::pendulum_from(&config);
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
pub mod config;
pub mod env;
pub mod error;
pub mod files;
pub mod market;
pub mod nn;
pub mod policy;
pub mod records;
pub mod report;
pub mod rng;
pub mod run;

pub use error::{Error, Result};
