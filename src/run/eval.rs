//! Evaluation of a trained policy: returns over a number of episodes on a fresh environment.

use crate::env::Env;
use crate::error::Result;
use crate::policy::{values_of, ActorCritic};
use crate::stats::Sample;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// Returns of an evaluation, in the environment's raw (unscaled) reward, and how precisely
/// their mean estimates the policy's expected return.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct EvalSummary {
    /// Episodes run.
    pub episodes: usize,
    /// Mean return.
    pub mean_return: f64,
    /// Standard deviation of the returns (population, ddof 0: the spread of the episodes).
    pub std_return: f64,
    /// Standard error of the mean: the sample standard deviation (ddof 1) over the square root
    /// of the episodes; none for a single episode.
    pub standard_error: Option<f64>,
    /// The 95% confidence interval of the expected return, `mean +- t * standard_error` with
    /// Student's t for `episodes - 1` degrees of freedom; none for a single episode.
    pub ci95: Option<(f64, f64)>,
    /// Every episode's return.
    #[serde(skip)]
    pub returns: Vec<f64>,
    /// Every episode's first observation, where the evaluation recorded them (for replaying
    /// the same episodes elsewhere).
    #[serde(skip)]
    pub first_observations: Vec<Vec<f64>>,
}

impl EvalSummary {
    /// Summarises the given returns (at least one).
    pub fn from_returns(returns: Vec<f64>) -> Self {
        let sample = Sample::of(&returns);
        let (mean, standard_error) = (sample.mean, sample.standard_error());
        let ci95 = standard_error.map(|se| {
            let half = t_quantile_975(sample.n as f64 - 1.0) * se;
            (mean - half, mean + half)
        });
        Self {
            episodes: returns.len(),
            mean_return: mean,
            std_return: sample.population_std(),
            standard_error,
            ci95,
            returns,
            first_observations: Vec::new(),
        }
    }

    /// `mean +- standard error [95% interval]`, for people.
    pub fn describe(&self) -> String {
        match (self.standard_error, self.ci95) {
            (Some(se), Some((low, high))) => format!(
                "{:.1} +- {se:.1} (standard error; 95% interval {low:.1} to {high:.1})",
                self.mean_return
            ),
            _ => format!("{:.1} (one episode: no standard error)", self.mean_return),
        }
    }
}

/// The 0.975 quantile of Student's t distribution with `degrees` degrees of freedom.
fn t_quantile_975(degrees: f64) -> f64 {
    use statrs::distribution::{ContinuousCDF, StudentsT};
    StudentsT::new(0.0, 1.0, degrees)
        .expect("one or more degrees of freedom")
        .inverse_cdf(0.975)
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
    let mut first_observations = Vec::with_capacity(episodes);
    for episode in 0..episodes {
        let mut observation = env.reset((episode == 0).then_some(seed));
        first_observations.push(observation.clone());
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
    Ok(EvalSummary {
        first_observations,
        ..EvalSummary::from_returns(returns)
    })
}

/// The environments of repeated deterministic evaluations: one whose consecutive resets give
/// the start states, and one per episode, so that the episodes are played side by side with
/// one batched forward pass per step instead of one pass per episode and step.
///
/// The result is exactly [`evaluate`]'s with `deterministic` (the same start states and
/// returns: a batch row is computed as a single row is) for an environment whose steps draw
/// nothing from the generator its resets use, as Pendulum's; an environment that cannot
/// [`snapshot`](Env::snapshot) its state is evaluated one episode after another.
#[derive(Debug)]
pub struct EvalEnvs<E> {
    starts: E,
    episodes: Vec<E>,
}

impl<E: Env> EvalEnvs<E> {
    /// Environments from `make_env` for evaluations of `episodes` episodes.
    pub fn new(make_env: impl Fn() -> E, episodes: usize) -> Self {
        let starts = make_env();
        let episodes = if starts.snapshot().is_some() {
            (0..episodes).map(|_| make_env()).collect()
        } else {
            Vec::new()
        };
        Self { starts, episodes }
    }

    /// Evaluates `model` deterministically over the episodes these environments were made
    /// for (see [`EvalEnvs`]), the first reset seeded with `seed`.
    pub fn evaluate(
        &mut self,
        model: &impl ActorCritic,
        episodes: usize,
        seed: u64,
    ) -> Result<EvalSummary> {
        if self.episodes.len() != episodes {
            return evaluate(model, &mut self.starts, episodes, true, seed);
        }
        let mut observations = Vec::with_capacity(episodes);
        for (i, env) in self.episodes.iter_mut().enumerate() {
            let observation = self.starts.reset((i == 0).then_some(seed));
            let snapshot = self.starts.snapshot();
            match snapshot.map(|s| env.restore(&s)) {
                Some(Ok(())) => observations.push(observation),
                _ => return evaluate(model, &mut self.starts, episodes, true, seed),
            }
        }
        let first_observations = observations.clone();
        let mut returns = vec![0.0; episodes];
        let mut playing: Vec<usize> = (0..episodes).collect();
        while !playing.is_empty() {
            // Batches of at most 64 rows: within that size the matrix products compute every
            // row exactly as a single-row product does (larger ones may block differently).
            let mut means = Vec::with_capacity(playing.len() * model.action_size());
            for chunk in playing.chunks(64) {
                let rows: Vec<f64> = chunk
                    .iter()
                    .flat_map(|&i| observations[i].iter().copied())
                    .collect();
                let (mean, _) = model.policy(&model.prepare(&rows)?)?;
                means.extend(values_of(&mean)?);
            }
            let width = model.action_size();
            let mut still = Vec::with_capacity(playing.len());
            for (row, &i) in playing.iter().enumerate() {
                let action = model.clip(&means[row * width..(row + 1) * width]);
                let step = self.episodes[i].step(&action);
                returns[i] += step.reward;
                if !step.done() {
                    observations[i] = step.observation;
                    still.push(i);
                }
            }
            playing = still;
        }
        Ok(EvalSummary {
            first_observations,
            ..EvalSummary::from_returns(returns)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn side_by_side_episodes_score_exactly_what_one_after_another_do() {
        use crate::config::Config;
        use crate::env::EnvSpec;
        let config = Config::preset("a2c").unwrap();
        let spec = EnvSpec::pendulum_from(&config).unwrap();
        let model = crate::run::pendulum::new_model(&spec.make(), &config).unwrap();
        let one_by_one = evaluate(&model, &mut spec.make(), 7, true, 42).unwrap();
        let mut envs = EvalEnvs::new(|| spec.make(), 7);
        let side_by_side = envs.evaluate(&model, 7, 42).unwrap();
        assert_eq!(side_by_side.returns, one_by_one.returns);
        assert_eq!(
            side_by_side.first_observations,
            one_by_one.first_observations
        );
        // Again, and with another episode count (one after another then).
        assert_eq!(
            envs.evaluate(&model, 7, 42).unwrap().returns,
            one_by_one.returns
        );
        let three = envs.evaluate(&model, 3, 42).unwrap();
        assert_eq!(three.returns, one_by_one.returns[..3]);
        // More episodes than one batch holds.
        let many = evaluate(&model, &mut spec.make(), 150, true, 7).unwrap();
        let batched = EvalEnvs::new(|| spec.make(), 150)
            .evaluate(&model, 150, 7)
            .unwrap();
        assert_eq!(batched.returns, many.returns);
    }

    #[test]
    fn summary_uses_the_population_standard_deviation() {
        let s = EvalSummary::from_returns(vec![-100.0, -200.0, -300.0, -400.0]);
        assert_eq!(s.mean_return, -250.0);
        assert_abs_diff_eq!(s.std_return, 12500.0f64.sqrt(), epsilon = 1e-9);
    }

    #[test]
    fn the_standard_error_and_interval_match_a_hand_computed_sample() {
        // Deviations -150, -50, 50, 150 from the mean -250: sum of squares 50000, sample
        // variance 50000 / 3, standard error sqrt(50000 / 3 / 4) = 64.5497...; Student's t for
        // 3 degrees of freedom at 0.975 is 3.182446305284263 (tables).
        let s = EvalSummary::from_returns(vec![-100.0, -200.0, -300.0, -400.0]);
        let se = (50000.0f64 / 3.0 / 4.0).sqrt();
        assert_abs_diff_eq!(s.standard_error.unwrap(), se, epsilon = 1e-12);
        let (low, high) = s.ci95.unwrap();
        assert_abs_diff_eq!(low, -250.0 - 3.182446305284263 * se, epsilon = 1e-9);
        assert_abs_diff_eq!(high, -250.0 + 3.182446305284263 * se, epsilon = 1e-9);
        assert!(s.describe().starts_with("-250.0 +- 64.5 (standard error"));
    }

    #[test]
    fn a_large_sample_uses_nearly_the_normal_quantile() {
        // 1000 returns alternating -100 and -300: mean -200, sample std 100.05..., and t for
        // 999 degrees of freedom is 1.962341 (tables), close to the normal 1.959964.
        let returns: Vec<f64> = (0..1000)
            .map(|i| if i % 2 == 0 { -100.0 } else { -300.0 })
            .collect();
        let s = EvalSummary::from_returns(returns);
        let se = (1000.0f64 * 100.0 * 100.0 / 999.0 / 1000.0).sqrt();
        assert_abs_diff_eq!(s.standard_error.unwrap(), se, epsilon = 1e-12);
        let (_, high) = s.ci95.unwrap();
        assert_abs_diff_eq!((high + 200.0) / se, 1.962341, epsilon = 1e-5);
    }

    #[test]
    fn one_episode_has_no_standard_error() {
        let s = EvalSummary::from_returns(vec![-123.0]);
        assert_eq!((s.standard_error, s.ci95), (None, None));
        assert_eq!(s.std_return, 0.0);
        assert!(s.describe().contains("one episode"));
    }
}
