//! The figures `a2c bench` prints: the cost of the hot operations and the training throughput
//! of each learner, measured in one run so that they can be compared with each other.
//!
//! Micro-benchmarks (one training step, one act call) report the median over batches of
//! calls; throughput figures run a short training (no evaluation) and report environment steps
//! per second, the median over repeats. `criterion` benchmarks (`cargo bench`) cover the
//! micro-benchmarks with confidence intervals; this module exists for the multi-second
//! throughput runs and for a single table a user can produce with the release binary.

use crate::algo::{BookLearner, NetworkOptimizers, Transition, TrunkUpdates};
use crate::config::Config;
use crate::env::portfolio::LOOKBACK;
use crate::env::Env;
use crate::error::Result;
use crate::policy::ActorCritic;
use crate::policy::{actor_loss, critic_loss, LstmActorCritic};
use crate::run::{self, EnvSpec};
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::Serialize;
use std::time::Instant;

/// One row of the table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchResult {
    /// What was measured, e.g. `a2c_32_envs`.
    pub name: String,
    /// Median time of one unit (a call, or one environment step of training), microseconds.
    pub median_us: f64,
    /// Environment steps per second of training, for throughput rows.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub steps_per_second: Option<f64>,
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

/// Median over `batches` batches of `calls` calls of `f`, in microseconds per call.
fn time_calls(batches: usize, calls: usize, mut f: impl FnMut() -> Result<()>) -> Result<f64> {
    for _ in 0..calls {
        f()?;
    }
    let mut per_call = Vec::with_capacity(batches);
    for _ in 0..batches {
        let start = Instant::now();
        for _ in 0..calls {
            f()?;
        }
        per_call.push(start.elapsed().as_secs_f64() * 1e6 / calls as f64);
    }
    Ok(median(per_call))
}

/// A book learner on Pendulum whose replay deque is full (of transitions of its untrained
/// policy), and the observation it would act on next: the state of a long book run.
pub fn filled_book_learner() -> Result<(BookLearner, Vec<f64>)> {
    let config = Config::preset("book")?;
    let mut env = EnvSpec::pendulum_from(&config).make();
    let mut learner = BookLearner::new(
        run::new_model(&env, &config)?,
        config.book_settings(),
        &config.optimization(),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut observation = env.reset(Some(0));
    for _ in 0..config.replay_capacity {
        let (_, action) = learner.model.sample(&observation, &mut rng)?;
        let step = env.step(&action);
        let done = step.done();
        let next = if done {
            env.reset(None)
        } else {
            step.observation.clone()
        };
        learner.replay.push(Transition {
            observation,
            action,
            reward: step.reward * config.reward_scale,
            next_observation: step.observation,
            done,
        });
        observation = next;
    }
    Ok((learner, observation))
}

/// The book learner's training step and act call on Pendulum, with a full replay deque.
pub fn book_step_and_act() -> Result<Vec<BenchResult>> {
    let (mut learner, observation) = filled_book_learner()?;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let sample = learner.replay.get(7).clone();
    let train = time_calls(20, 200, || {
        learner.observe_and_train(sample.clone(), &mut rng)?;
        Ok(())
    })?;
    let act = time_calls(20, 1000, || {
        learner.model.sample(&observation, &mut rng)?;
        Ok(())
    })?;
    let row = |name: &str, us| BenchResult {
        name: name.into(),
        median_us: us,
        steps_per_second: None,
    };
    Ok(vec![row("book_train_step", train), row("act", act)])
}

/// A trading agent of the book's shape for `stocks` stocks, a window of returns for it, and a
/// transition of the game from that window.
fn lstm_agent(stocks: usize) -> Result<(Config, LstmActorCritic, Transition)> {
    let config = Config::preset("trade-book")?;
    let model = run::trading::new_model(&config, stocks)?;
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut window = || -> Vec<f64> {
        (0..LOOKBACK * stocks)
            .map(|_| 0.02 * rng.sample::<f64, _>(StandardNormal))
            .collect()
    };
    let transition = Transition {
        observation: window(),
        action: vec![0.1; stocks],
        reward: 0.5,
        next_observation: window(),
        done: false,
    };
    Ok((config, model, transition))
}

/// One training step of the trading agent as PyTorch's reference step does it (batch of one
/// window, `LOOKBACK` days x `stocks` stocks): the forward pass of the trunk and both heads,
/// one backward pass of actor loss + critic loss, one Adam update of every weight.
pub fn lstm_train_step(stocks: usize) -> Result<BenchResult> {
    let (config, model, transition) = lstm_agent(stocks)?;
    let mut optimizers =
        NetworkOptimizers::new(&model, &config.optimization(), TrunkUpdates::ActorOnly);
    let input = model.prepare(&transition.observation)?;
    let us = time_calls(10, 20, || {
        let (mean, variance, value) = model.policy_and_value(&input)?;
        let actor = actor_loss(
            &mean,
            &variance,
            &transition.action,
            &[0.3],
            config.entropy_coef,
            config.log_density,
        )?;
        let critic = critic_loss(&value, &[transition.reward])?;
        let grads = (&actor + &critic)?.backward()?;
        optimizers.apply(&optimizers.gradients(&grads))?;
        Ok(())
    })?;
    Ok(BenchResult {
        name: format!("lstm_train_step_n{stocks}_b1"),
        median_us: us,
        steps_per_second: None,
    })
}

/// The book learner's whole update of the trading agent on one replayed window (the critic's
/// targets, the actor's step, then the critic's step on the moved trunk): the cost of one
/// day of a book training episode, bar the game itself.
pub fn lstm_book_update(stocks: usize) -> Result<BenchResult> {
    let (config, model, transition) = lstm_agent(stocks)?;
    let mut learner = BookLearner::new(model, config.book_settings(), &config.optimization());
    let batch = [transition];
    let us = time_calls(10, 20, || {
        learner.train_on(&batch)?;
        Ok(())
    })?;
    Ok(BenchResult {
        name: format!("lstm_book_update_n{stocks}"),
        median_us: us,
        steps_per_second: None,
    })
}

/// Training throughput of `preset` (`a2c` or `a3c`) on Pendulum with the given overrides,
/// `steps` environment steps per repeat, median of `repeats`.
pub fn throughput(
    name: &str,
    preset: &str,
    overrides: &[String],
    steps: u64,
    repeats: usize,
) -> Result<BenchResult> {
    let mut config = Config::preset(preset)?
        .apply_override("eval_every_steps=0")?
        .apply_override(&format!("max_steps={steps}"))?;
    for o in overrides {
        config = config.apply_override(o)?;
    }
    let spec = EnvSpec::pendulum_from(&config);
    let mut rates = Vec::with_capacity(repeats);
    for _ in 0..repeats {
        let model = run::new_model(&spec.make(), &config)?;
        let start = Instant::now();
        let (_, outcome) = match config.algorithm {
            crate::config::Algorithm::A3c => {
                run::drive::train_a3c(|| spec.make(), model, &config, &mut |_| Ok(()), &mut |_| {
                    Ok(())
                })?
            }
            _ => run::train_a2c(|| spec.make(), model, &config, &mut |_| Ok(()))?,
        };
        rates.push(outcome.steps as f64 / start.elapsed().as_secs_f64());
    }
    let rate = median(rates);
    Ok(BenchResult {
        name: name.into(),
        median_us: 1e6 / rate,
        steps_per_second: Some(rate),
    })
}

/// Every figure of the table whose name starts with `only` (all for ""). `quick` shortens the
/// throughput runs (for tests).
pub fn run_all(
    quick: bool,
    only: &str,
    mut progress: impl FnMut(&str),
) -> Result<Vec<BenchResult>> {
    let (steps, repeats) = if quick { (2_000, 1) } else { (100_000, 3) };
    let mut rows = Vec::new();
    let mut wanted = |name: &str| {
        let yes = name.starts_with(only);
        if yes {
            progress(name);
        }
        yes
    };
    for stocks in [100, 20] {
        if wanted(&format!("lstm_train_step_n{stocks}_b1")) {
            rows.push(lstm_train_step(stocks)?);
        }
    }
    if wanted("lstm_book_update_n20") {
        rows.push(lstm_book_update(20)?);
    }
    // One measurement gives both rows.
    let (step, act) = (wanted("book_train_step"), wanted("act"));
    if step || act {
        rows.extend(
            book_step_and_act()?
                .into_iter()
                .filter(|r| r.name.starts_with(only)),
        );
    }
    for envs in [1, 8, 32, 128] {
        let name = format!("a2c_{envs}_envs");
        if !wanted(&name) {
            continue;
        }
        let set = vec![format!("n_envs={envs}")];
        rows.push(throughput(&name, "a2c", &set, steps, repeats)?);
    }
    for workers in [1, 2] {
        let name = format!("a3c_{workers}_workers");
        if !wanted(&name) {
            continue;
        }
        let set = vec![format!("workers={workers}")];
        rows.push(throughput(&name, "a3c", &set, steps, repeats)?);
    }
    if rows.is_empty() {
        return Err(crate::Error::Argument(format!(
            "--only {only}: no benchmark starts with it (they are lstm_*, book_train_step, act, a2c_*, a3c_*)"
        )));
    }
    Ok(rows)
}

/// The rows as an aligned text table.
pub fn table(rows: &[BenchResult]) -> String {
    let mut out = format!(
        "{:<22}{:>14}{:>18}\n",
        "benchmark", "median us", "env steps / s"
    );
    for r in rows {
        let rate = r
            .steps_per_second
            .map_or_else(String::new, |s| format!("{s:.0}"));
        out.push_str(&format!(
            "{:<22}{:>14.3}{:>18}\n",
            r.name, r.median_us, rate
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_quick_throughput_run_reports_a_positive_rate() {
        let r = throughput("t", "a2c", &["n_envs=4".into()], 256, 1).unwrap();
        assert!(r.steps_per_second.unwrap() > 0.0);
        assert!((r.median_us * r.steps_per_second.unwrap() - 1e6).abs() < 1e-3);
        let text = table(&[r]);
        assert!(text.contains("env steps / s") && text.lines().count() == 2);
    }
}
