//! Evaluation of a trained policy: returns over a number of episodes on a fresh environment.

use crate::env::Env;
use crate::error::Result;
use crate::policy::ActorCritic;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// Returns of an evaluation, in the environment's raw (unscaled) reward.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalSummary {
    /// Episodes run.
    pub episodes: usize,
    /// Mean return.
    pub mean_return: f64,
    /// Standard deviation of the returns (population, ddof 0).
    pub std_return: f64,
    /// Every episode's return.
    #[serde(skip)]
    pub returns: Vec<f64>,
}

impl EvalSummary {
    /// Summarises the given returns.
    pub fn from_returns(returns: Vec<f64>) -> Self {
        let n = returns.len() as f64;
        let mean = returns.iter().sum::<f64>() / n;
        let var = returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n;
        Self {
            episodes: returns.len(),
            mean_return: mean,
            std_return: var.sqrt(),
            returns,
        }
    }
}

/// Runs `episodes` episodes of `model` on `env` and sums each one's raw rewards. The first
/// reset uses `seed`, later ones continue the environment's generator; with `deterministic`
/// the policy plays its mean action, otherwise it samples with a generator seeded by `seed`.
pub fn evaluate(
    model: &impl ActorCritic,
    env: &mut impl Env,
    episodes: usize,
    deterministic: bool,
    seed: u64,
) -> Result<EvalSummary> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut returns = Vec::with_capacity(episodes);
    for episode in 0..episodes {
        let mut observation = env.reset((episode == 0).then_some(seed));
        let mut total = 0.0;
        loop {
            let action = model.act(&observation, deterministic, &mut rng)?;
            let step = env.step(&action);
            total += step.reward;
            if step.done() {
                break;
            }
            observation = step.observation;
        }
        returns.push(total);
    }
    Ok(EvalSummary::from_returns(returns))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn summary_uses_the_population_standard_deviation() {
        let s = EvalSummary::from_returns(vec![-100.0, -200.0, -300.0, -400.0]);
        assert_eq!(s.mean_return, -250.0);
        assert_abs_diff_eq!(s.std_return, 12500.0f64.sqrt(), epsilon = 1e-9);
    }
}
