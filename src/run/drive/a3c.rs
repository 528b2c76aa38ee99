//! Asynchronous advantage actor-critic (A3C).
//!
//! `workers` threads each own `n_envs` environments, a generator of their own and a local copy
//! of the model. In a loop, a worker copies the shared weights into its local model, collects
//! an A2C rollout with it, computes the gradients of the A2C loss on that rollout (see
//! [`crate::algo::a2c`]), and applies them to the shared weights through the shared optimiser
//! state, holding the lock only for that update. Workers never wait for each other otherwise.
//! The main thread records episodes, runs the evaluations on a snapshot of the shared model,
//! and tells the workers to stop.
//!
//! What is deterministic: each worker's environments, action noise and seeds are fixed by the
//! run's seed. What is not: the order in which the workers' updates reach the shared weights
//! depends on thread scheduling, so two runs with the same seed differ (use the `a2c` preset
//! for bit-identical runs).

use super::{stop_requested, Event, Ledger, Observer, RolloutCollector, Saver, TrainingOutcome};
use crate::algo::{compute_gradients, A2cSettings, NetworkOptimizers, TrunkUpdates};
use crate::config::Config;
use crate::env::{Env, VecEnv};
use crate::error::{Error, Result};
use crate::policy::ActorCritic;
use crate::rng::{derived_seed, worker_rng, RngPurpose};
use std::sync::mpsc;
use std::sync::{Mutex, MutexGuard, PoisonError};

/// The parameters and optimiser state all workers update.
struct Shared<M> {
    model: M,
    optimizers: NetworkOptimizers,
    steps: u64,
    stop: bool,
}

fn lock<M>(shared: &Mutex<Shared<M>>) -> MutexGuard<'_, Shared<M>> {
    // A worker that panicked cannot leave the state half-updated in a way that matters more
    // than the panic itself, which is reported through the thread's result.
    shared.lock().unwrap_or_else(PoisonError::into_inner)
}

/// What a worker tells the main thread.
enum Message {
    /// An episode ended with this score; the shared step count after the update that
    /// followed it.
    Episode { score: f64, steps: u64 },
    /// The worker applied an update; the shared step count after it.
    Updated { steps: u64 },
    /// The worker failed.
    Failed(Error),
}

/// Trains with A3C until a stopping rule of the config holds, and returns the shared model;
/// `saver` sees the best-evaluated weights (the caller writes the final checkpoint).
pub fn train_a3c<E: Env + Send, M: ActorCritic>(
    make_env: impl Fn() -> E + Sync,
    model: M,
    config: &Config,
    observer: &mut Observer<'_>,
    saver: &mut Saver<'_, M>,
) -> Result<(M, TrainingOutcome)> {
    // A3C writes no checkpoints of its own: the ledger's schedule goes unused.
    let mut ledger = Ledger::new(&make_env, config);
    let mut interrupted = false;
    let settings = config.a2c_settings();
    let shared = Mutex::new(Shared {
        optimizers: NetworkOptimizers::new(&model, &config.optimization(), TrunkUpdates::ActorOnly),
        model,
        steps: 0,
        stop: false,
    });
    let mut failure: Option<Error> = None;
    std::thread::scope(|scope| {
        let (tx, rx) = mpsc::channel();
        for worker in 0..config.learner.workers {
            let tx = tx.clone();
            let (shared, make_env) = (&shared, &make_env);
            scope.spawn(move || {
                if let Err(e) = run_worker(worker, make_env, shared, config, settings, &tx) {
                    lock(shared).stop = true;
                    let _ = tx.send(Message::Failed(e));
                }
            });
        }
        drop(tx);
        for message in rx {
            let result = match message {
                Message::Episode { score, steps } => {
                    observer(Event::Episode(ledger.board.episode(score, steps)))
                }
                Message::Updated { steps } if ledger.evaluator.due(steps) => {
                    let snapshot = lock(&shared).model.deep_copy();
                    snapshot
                        .map_err(Error::from)
                        .and_then(|m| ledger.evaluate_if_due(&m, steps, observer, saver))
                }
                Message::Updated { .. } => Ok(()),
                Message::Failed(e) => Err(e),
            };
            let steps = lock(&shared).steps;
            if let Err(e) = result {
                failure.get_or_insert(e);
            }
            if stop_requested() {
                interrupted = true;
            }
            if failure.is_some() || interrupted || ledger.board.should_stop(steps) {
                lock(&shared).stop = true;
            }
        }
    });
    if let Some(e) = failure {
        return Err(e);
    }
    let shared = shared.into_inner().unwrap_or_else(PoisonError::into_inner);
    Ok((shared.model, ledger.outcome(shared.steps, interrupted)))
}

/// One worker's loop: sync, collect, compute gradients, apply them to the shared model.
fn run_worker<E: Env, M: ActorCritic>(
    worker: usize,
    make_env: &(impl Fn() -> E + Sync),
    shared: &Mutex<Shared<M>>,
    config: &Config,
    settings: A2cSettings,
    tx: &mpsc::Sender<Message>,
) -> Result<()> {
    let mut local = lock(shared).model.deep_copy()?;
    let envs = VecEnv::new((0..config.learner.n_envs).map(|_| make_env()).collect());
    let env_seed =
        derived_seed(config.run.seed, RngPurpose::Environments).wrapping_add(worker as u64);
    let rng = worker_rng(config.run.seed, worker);
    let mut collector = RolloutCollector::new(envs, env_seed, rng, settings);
    loop {
        {
            let state = lock(shared);
            if state.stop {
                return Ok(());
            }
            local.copy_from(&state.model)?;
        }
        let (rollout, finished) = collector.collect(&mut local)?;
        let (gradients, _) = compute_gradients(&local, &rollout, &settings)?;
        let steps = {
            let mut state = lock(shared);
            if state.stop || (config.run.max_steps > 0 && state.steps >= config.run.max_steps) {
                return Ok(());
            }
            if let Some(stats) = state.model.observation_normalizer_mut() {
                stats.update(&rollout.raw_observations);
            }
            if config.run.max_steps > 0 {
                let progress = state.steps as f64 / config.run.max_steps as f64;
                state.optimizers.set_progress(progress);
            }
            state.optimizers.apply(&gradients)?;
            state.steps += rollout.rewards.len() as u64;
            state.steps
        };
        for episode in finished {
            let _ = tx.send(Message::Episode {
                score: episode.score,
                steps,
            });
        }
        let _ = tx.send(Message::Updated { steps });
    }
}
