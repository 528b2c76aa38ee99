//! Cost of the book agent's hot path: one training step (one update of actor and critic on one
//! replayed transition) and one act call (actor forward pass and sampling).
//!
//! Run with `cargo bench --bench book`. candle's CPU kernels run single-threaded, as the
//! `a2c` binary runs them (see `src/main.rs`).

use a2c::config::Config;
use a2c::env::Env;
use a2c::policy::ActorCritic;
use a2c::run::EnvSpec;
use criterion::{criterion_group, criterion_main, Criterion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn book(c: &mut Criterion) {
    std::env::set_var("RAYON_NUM_THREADS", "1");
    let (mut learner, obs) = a2c::bench::filled_book_learner().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let sample = learner.replay.get(7).clone();
    c.bench_function("book_train_step", |b| {
        b.iter(|| learner.observe_and_train(sample.clone(), &mut rng).unwrap())
    });
    c.bench_function("act", |b| {
        b.iter(|| learner.model.sample(&obs, &mut rng).unwrap())
    });
    let config = Config::preset("book").unwrap();
    let mut env = EnvSpec::pendulum_from(&config).unwrap().make();
    env.reset(Some(0));
    c.bench_function("pendulum_env_step", |b| b.iter(|| env.step(&[0.5])));
}

criterion_group!(benches, book);
criterion_main!(benches);
