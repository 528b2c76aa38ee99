//! The figures `a2c bench` prints: the cost of the hot operations and the training throughput
//! of each learner, measured in one run so that they can be compared with each other.
//!
//! Micro-benchmarks (one training step, one act call) report the median over batches of
//! calls; throughput figures run a short training (no evaluation) and report environment steps
//! per second, the median over repeats. `criterion` benchmarks (`cargo bench`) cover the
//! micro-benchmarks with confidence intervals; this module exists for the multi-second
//! throughput runs and for a single table a user can produce with the release binary.
//!
//! Beside each time the table gives the multiply-adds of the matrix products in one unit
//! ([`work`]), the multiply-adds achieved per nanosecond, and that as a fraction of what one
//! large matrix product achieves on this core in the same run (the `peak_matmul_256` row): how
//! far from the machine's limit each figure is. Rows ending in `_composed` or `_two_passes`
//! are the same work done the way it was before a speed-up (dense layers from candle's own
//! operations; V(s) and V(s') in two passes of the trunk), measured alternately with the
//! current way in the same process, so that the two are compared under the same conditions.

mod ppo;
pub mod work;

use crate::algo::{BookLearner, Gradients, NetworkOptimizers, Transition, TrunkUpdates};
use crate::config::{Algorithm, Config};
use crate::env::portfolio::LOOKBACK;
use crate::env::Env;
use crate::error::Result;
use crate::nn::matmul::{matmul, View, ViewMut};
use crate::policy::gaussian::{actor_loss_and_derivatives, critic_mse_gradient};
use crate::policy::ActorCritic;
use crate::policy::{actor_loss, critic_loss, Heads, LstmActorCritic, Tapes};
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
    /// Multiply-adds of the matrix products in one unit (see [`work`]).
    pub multiply_adds: f64,
}

impl BenchResult {
    /// A row for one call of `median_us` microseconds doing `multiply_adds`.
    fn call(name: &str, median_us: f64, multiply_adds: f64) -> Self {
        Self {
            name: name.into(),
            median_us,
            steps_per_second: None,
            multiply_adds,
        }
    }

    /// Multiply-adds achieved per nanosecond.
    pub fn multiply_adds_per_ns(&self) -> f64 {
        self.multiply_adds / (self.median_us * 1e3)
    }
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

/// Median over `batches` batches of `calls` calls of `f`, in microseconds per call.
fn time_calls(batches: usize, calls: usize, f: impl FnMut() -> Result<()>) -> Result<f64> {
    let [median] = time_alternately(batches, calls, [f])?;
    Ok(median)
}

/// One variant of a measured unit of work.
type Variant<'a> = Box<dyn FnMut() -> Result<()> + 'a>;

/// [`time_calls`] for several variants of the same work, whose batches alternate (variant 0,
/// 1, ..., then 0 again), so that the machine's drifts reach them all alike.
fn time_alternately<const N: usize>(
    batches: usize,
    calls: usize,
    mut variants: [impl FnMut() -> Result<()>; N],
) -> Result<[f64; N]> {
    for f in &mut variants {
        for _ in 0..calls {
            f()?;
        }
    }
    let mut per_call = [(); N].map(|_| Vec::with_capacity(batches));
    for _ in 0..batches {
        for (f, times) in variants.iter_mut().zip(&mut per_call) {
            let start = Instant::now();
            for _ in 0..calls {
                f()?;
            }
            times.push(start.elapsed().as_secs_f64() * 1e6 / calls as f64);
        }
    }
    Ok(per_call.map(median))
}

/// One large single-threaded f32 matrix product (256 x 256 by 256 x 256, through `gemm`): the
/// multiply-adds per nanosecond this core reaches, against which the other rows are read.
pub fn peak_matmul() -> Result<BenchResult> {
    let n = 256;
    let a: Vec<f32> = (0..n * n).map(|k| (k as f32 * 0.37).sin()).collect();
    let b: Vec<f32> = (0..n * n).map(|k| (k as f32 * 0.11).cos()).collect();
    let mut c = vec![0.0f32; n * n];
    let us = time_calls(10, 20, || {
        matmul(
            ViewMut::rows(&mut c, n, n, n),
            View::rows(&a, n, n, n),
            View::rows(&b, n, n, n),
            false,
        );
        Ok(())
    })?;
    Ok(BenchResult::call("peak_matmul_256", us, (n * n * n) as f64))
}

/// A book learner on Pendulum whose replay deque is full (of transitions of its untrained
/// policy), and the observation it would act on next: the state of a long book run.
pub fn filled_book_learner() -> Result<(BookLearner, Vec<f64>)> {
    let config = Config::preset("book")?;
    let mut env = EnvSpec::pendulum_from(&config)?.make();
    let mut learner = BookLearner::new(
        run::new_model(&env, &config)?,
        config.book_settings(),
        &config.optimization(),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut observation = env.reset(Some(0));
    for _ in 0..config.learner.replay_capacity {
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
            reward: step.reward * config.learner.reward_scale,
            next_observation: step.observation,
            done,
        });
        observation = next;
    }
    Ok((learner, observation))
}

/// The book learner's training step and act call on Pendulum, with a full replay deque, each
/// on the model's tape (the default), through candle's graph of fused layers, and through
/// candle's own composed operations, the three timed alternately.
pub fn book_step_and_act() -> Result<Vec<BenchResult>> {
    let (mut fused, observation) = filled_book_learner()?;
    let (mut graph, _) = filled_book_learner()?;
    graph.model.use_tape = false;
    let (mut composed, _) = filled_book_learner()?;
    composed.model.set_fused(false);
    let (train_work, act_work) = (work::book_step(&fused.model), work::act(&fused.model));
    let [mut rng_a, mut rng_b, mut rng_c] = [1, 1, 1].map(ChaCha8Rng::seed_from_u64);
    let sample = fused.replay.get(7).clone();
    let train = |learner: &mut BookLearner, rng: &mut ChaCha8Rng| -> Result<()> {
        learner.observe_and_train(sample.clone(), rng)?;
        Ok(())
    };
    let [train_tape, train_graph, train_composed] = time_alternately(
        20,
        200,
        [
            Box::new(|| train(&mut fused, &mut rng_a)) as Variant,
            Box::new(|| train(&mut graph, &mut rng_b)),
            Box::new(|| train(&mut composed, &mut rng_c)),
        ],
    )?;
    let act = |learner: &BookLearner, rng: &mut ChaCha8Rng| -> Result<()> {
        learner.model.sample(&observation, rng)?;
        Ok(())
    };
    let [mut rng_a, mut rng_b, mut rng_c] = [2, 2, 2].map(ChaCha8Rng::seed_from_u64);
    let [act_tape, act_graph, act_composed] = time_alternately(
        20,
        1000,
        [
            Box::new(|| act(&fused, &mut rng_a)) as Variant,
            Box::new(|| act(&graph, &mut rng_b)),
            Box::new(|| act(&composed, &mut rng_c)),
        ],
    )?;
    Ok(vec![
        BenchResult::call("book_train_step", train_tape, train_work),
        BenchResult::call("book_train_step_graph", train_graph, train_work),
        BenchResult::call("book_train_step_composed", train_composed, train_work),
        BenchResult::call("act", act_tape, act_work),
        BenchResult::call("act_graph", act_graph, act_work),
        BenchResult::call("act_composed", act_composed, act_work),
    ])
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
/// one backward pass of actor loss + critic loss, one Adam update of every weight. On the
/// model's tape, and alternately through candle's graph (the `_graph` row).
pub fn lstm_train_step(stocks: usize) -> Result<Vec<BenchResult>> {
    let (config, model, transition) = lstm_agent(stocks)?;
    let (_, graph_model, _) = lstm_agent(stocks)?;
    let new_optimizers = |model: &LstmActorCritic| {
        NetworkOptimizers::new(model, &config.optimization(), TrunkUpdates::ActorOnly)
    };
    let (mut tape_optimizers, mut graph_optimizers) =
        (new_optimizers(&model), new_optimizers(&graph_model));
    let input = graph_model.prepare(&transition.observation)?;
    let t = &transition;
    let [tape_us, graph_us] = time_alternately(
        10,
        20,
        [
            Box::new(|| {
                let tape = model
                    .lstm_tape(&t.observation, Heads::Both)?
                    .ok_or_else(|| candle_core::Error::Msg("the agent has no tape".into()))?;
                let f64s = |xs: &[f32]| -> Vec<f64> { xs.iter().map(|&x| f64::from(x)).collect() };
                let (_, d_mean, d_variance) = actor_loss_and_derivatives(
                    &f64s(tape.mean()),
                    &f64s(tape.variance()),
                    &t.action,
                    &[0.3],
                    config.learner.entropy_coef,
                    config.learner.log_density,
                );
                let d_values = critic_mse_gradient(&f64s(tape.values()), &[t.reward], 1.0);
                let step = tape.gradients(Some((&d_mean, &d_variance)), Some(&d_values))?;
                let some = |gs: Vec<candle_core::Tensor>| gs.into_iter().map(Some);
                let gradients = Gradients {
                    actor: some(step.trunk).chain(some(step.actor)).collect(),
                    critic: some(step.critic).collect(),
                };
                tape_optimizers.apply(&gradients)?;
                Ok(())
            }) as Variant,
            Box::new(|| {
                let (mean, variance, value) = graph_model.policy_and_value(&input)?;
                let actor = actor_loss(
                    &mean,
                    &variance,
                    &t.action,
                    &[0.3],
                    config.learner.entropy_coef,
                    config.learner.log_density,
                )?;
                let critic = critic_loss(&value, &[t.reward])?;
                let grads = (&actor + &critic)?.backward()?;
                graph_optimizers.apply(&graph_optimizers.gradients(&grads))?;
                Ok(())
            }),
        ],
    )?;
    let name = format!("lstm_train_step_n{stocks}_b1");
    let multiply_adds = work::lstm_step(&model);
    Ok(vec![
        BenchResult::call(&name, tape_us, multiply_adds),
        BenchResult::call(&format!("{name}_graph"), graph_us, multiply_adds),
    ])
}

/// The book learner's whole update of the trading agent on one replayed window (the critic's
/// targets, the actor's step, then the critic's step on the moved trunk): the cost of one
/// day of a book training episode, bar the game itself. On the model's tape, and alternately
/// through candle's graph (the `_graph` row).
pub fn lstm_book_update(stocks: usize) -> Result<Vec<BenchResult>> {
    let (config, model, transition) = lstm_agent(stocks)?;
    let (_, mut graph_model, _) = lstm_agent(stocks)?;
    graph_model.use_tape = false;
    let multiply_adds = work::lstm_book_update(&model);
    let new_learner =
        |model| BookLearner::new(model, config.book_settings(), &config.optimization());
    let (mut tape, mut graph) = (new_learner(model), new_learner(graph_model));
    let batch = [transition];
    let [tape_us, graph_us] = time_alternately(
        10,
        20,
        [
            Box::new(|| {
                tape.train_on(&batch)?;
                Ok(())
            }) as Variant,
            Box::new(|| {
                graph.train_on(&batch)?;
                Ok(())
            }),
        ],
    )?;
    let name = format!("lstm_book_update_n{stocks}");
    Ok(vec![
        BenchResult::call(&name, tape_us, multiply_adds),
        BenchResult::call(&format!("{name}_graph"), graph_us, multiply_adds),
    ])
}

/// Training throughput of `preset` (`a2c`, `a3c` or `ppo`) on Pendulum with the given overrides,
/// `steps` environment steps per repeat, median of `repeats`; with `composed`, a second row
/// with the dense layers composed of candle's operations, its repeats alternating with the
/// first row's.
pub fn throughput(
    name: &str,
    preset: &str,
    overrides: &[String],
    (steps, repeats): (u64, usize),
    composed: bool,
) -> Result<Vec<BenchResult>> {
    let mut config = Config::preset(preset)?.changed(&format!("{steps} steps"), |c| {
        c.run.eval_every_steps = 0;
        c.run.max_steps = steps;
    })?;
    for o in overrides {
        config = config.apply_override(o)?;
    }
    let spec = EnvSpec::pendulum_from(&config)?;
    let variants: &[bool] = if composed { &[true, false] } else { &[true] };
    let mut rates = vec![Vec::with_capacity(repeats); variants.len()];
    let mut multiply_adds = 0.0;
    for _ in 0..repeats {
        for (&fused, rates) in variants.iter().zip(&mut rates) {
            let mut model = run::new_model(&spec.make(), &config)?;
            model.set_fused(fused);
            multiply_adds = work::on_policy_step(&model, &config);
            let start = Instant::now();
            let make = || spec.make();
            let (_, outcome) = match config.run.algorithm {
                Algorithm::A3c => {
                    run::drive::train_a3c(make, model, &config, &mut |_| Ok(()), &mut |_| Ok(()))?
                }
                Algorithm::Ppo => run::drive::PpoRun::new(make, model, &config)
                    .run(&mut |_| Ok(()), &mut |_| Ok(()))?,
                _ => run::train_a2c(make, model, &config, &mut |_| Ok(()))?,
            };
            rates.push(outcome.steps as f64 / start.elapsed().as_secs_f64());
        }
    }
    Ok(variants
        .iter()
        .zip(rates)
        .map(|(&fused, rates)| {
            let rate = median(rates);
            BenchResult {
                name: if fused {
                    name.to_string()
                } else {
                    format!("{name}_composed")
                },
                median_us: 1e6 / rate,
                steps_per_second: Some(rate),
                multiply_adds,
            }
        })
        .collect())
}

/// Every figure of the table whose name starts with `only` (all for ""), after the
/// `peak_matmul_256` row they are read against. `quick` shortens the throughput runs (for
/// tests).
pub fn run_all(
    quick: bool,
    only: &str,
    mut progress: impl FnMut(&str),
) -> Result<Vec<BenchResult>> {
    let runs = if quick { (2_000, 1) } else { (100_000, 3) };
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
            rows.extend(lstm_train_step(stocks)?);
        }
    }
    if wanted("lstm_book_update_n20") {
        rows.extend(lstm_book_update(20)?);
    }
    // One measurement gives the four rows.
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
        rows.extend(throughput(&name, "a2c", &set, runs, envs == 32)?);
    }
    if wanted("ppo_4_envs") {
        rows.extend(throughput("ppo_4_envs", "ppo", &[], runs, false)?);
    }
    if wanted("ppo_update") {
        rows.push(ppo::ppo_update()?);
    }
    for workers in [1, 2] {
        let name = format!("a3c_{workers}_workers");
        if !wanted(&name) {
            continue;
        }
        let set = vec![format!("workers={workers}")];
        rows.extend(throughput(&name, "a3c", &set, runs, false)?);
    }
    if rows.is_empty() {
        return Err(crate::Error::Argument(format!(
            "--only {only}: no benchmark starts with it (they are lstm_*, book_train_step, act, a2c_*, ppo_*, a3c_*)"
        )));
    }
    progress("peak_matmul_256");
    rows.insert(0, peak_matmul()?);
    Ok(rows)
}

/// The rows as an aligned text table: each row's time, its multiply-adds, the multiply-adds
/// per nanosecond, and those as a fraction of the first row's (the peak).
pub fn table(rows: &[BenchResult]) -> String {
    let peak = rows
        .first()
        .map_or(f64::NAN, BenchResult::multiply_adds_per_ns);
    let mut out = format!(
        "{:<34}{:>12}{:>15}{:>14}{:>11}{:>9}\n",
        "benchmark", "median us", "env steps / s", "multiply-adds", "per ns", "of peak"
    );
    for r in rows {
        let rate = r
            .steps_per_second
            .map_or_else(String::new, |s| format!("{s:.0}"));
        let per_ns = r.multiply_adds_per_ns();
        out.push_str(&format!(
            "{:<34}{:>12.3}{:>15}{:>14.0}{:>11.3}{:>8.1}%\n",
            r.name,
            r.median_us,
            rate,
            r.multiply_adds,
            per_ns,
            100.0 * per_ns / peak
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_quick_throughput_run_reports_a_positive_rate_for_both_variants() {
        let rows = throughput("t", "a2c", &["n_envs=4".into()], (256, 1), true).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[1].name, "t_composed");
        for r in &rows {
            assert!(r.steps_per_second.unwrap() > 0.0);
            assert!((r.median_us * r.steps_per_second.unwrap() - 1e6).abs() < 1e-3);
            assert!(r.multiply_adds > 0.0);
        }
        let text = table(&rows);
        assert!(text.contains("env steps / s") && text.contains("of peak"));
        assert_eq!(text.lines().count(), 3);
    }
}
