//! The PPO rows of `a2c bench`: one update of the `ppo` preset's shape (its 10 epochs of 16
//! minibatches of 256 over a rollout of 4 environments x 1024 steps, on Pendulum's MLP), timed
//! on a rollout of random observations, actions and rewards (an update does the same arithmetic
//! whatever the numbers).

use super::{time_calls, work, BenchResult};
use crate::algo::{PpoLearner, Rollout};
use crate::config::Config;
use crate::env::Env;
use crate::error::Result;
use crate::run::{self, EnvSpec};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// One PPO update of the `ppo` preset's shape: `ppo_update_4x1024`, its time the median of a
/// few updates, its multiply-adds those of [`work::ppo_update`].
pub fn ppo_update() -> Result<BenchResult> {
    let config = Config::preset("ppo")?;
    let spec = EnvSpec::pendulum_from(&config)?;
    let env = spec.make();
    let model = run::new_model(&env, &config)?;
    let (envs, steps) = (config.learner.n_envs, config.learner.n_steps);
    let rows = envs * steps;
    let (obs_size, act_size) = (env.observation_space().dim(), env.action_space().dim());
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut normal = |n: usize| -> Vec<f64> {
        (0..n)
            .map(|_| rng.sample::<f64, _>(StandardNormal))
            .collect()
    };
    let observations = normal(rows * obs_size);
    let rollout = Rollout {
        raw_observations: observations.clone(),
        observations,
        actions: normal(rows * act_size),
        rewards: normal(rows),
        episode_ends: (0..rows).map(|i| i % 200 == 199).collect(),
        values: normal(rows),
        last_values: normal(envs),
        n_envs: envs,
    };
    let multiply_adds = work::ppo_update(&model, &config);
    let mut learner = PpoLearner::new(model, config.ppo_settings(), &config.optimization());
    let mut order = ChaCha8Rng::seed_from_u64(1);
    let mut update = || -> Result<()> {
        learner.update(&rollout, &mut order)?;
        Ok(())
    };
    let us = time_calls(3, 1, &mut update)?;
    let name = format!("ppo_update_{envs}x{steps}");
    Ok(BenchResult::call(&name, us, multiply_adds))
}
