//! Reproducibility on the trading game: the book learner (replay of one transition per step,
//! one-step TD) trained on the portfolio game over the bundled prices gives identical records
//! and weights for the same seed, and different ones for another seed.
//!
//! The network here is the book's MLP over the flattened 100-day window, so that the learner and
//! the game are checked together on a small, fast model; the LSTM agent of docs/reference.md section 3
//! has its own same-seed test in `tests/trade.rs` (`the_same_seed_gives_the_same_a2c_run`).

use a2c::config::Config;
use a2c::env::portfolio::{Portfolio, PortfolioSettings};
use a2c::env::TimeLimit;
use a2c::market::{load_folder, LoadOptions};
use a2c::policy::ActorCritic;
use a2c::run::{self, drive};
use std::path::Path;

/// Short runs: 3 episodes of 60 steps on a random 5-stock universe of the bundled data.
fn train(seed: u64) -> (Vec<(u64, f64)>, Vec<Vec<f32>>) {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/sp500");
    let market = load_folder(&data, &LoadOptions::default()).unwrap().market;
    let settings = PortfolioSettings {
        universe_size: Some(5),
        random_start: true,
        ..PortfolioSettings::default()
    };
    let game = Portfolio::new(market, settings).unwrap();
    let config = Config::preset("book")
        .unwrap()
        .changed("a test", |c| {
            c.run.seed = seed;
            c.run.max_episodes = 3;
            c.learner.reward_scale = 1.0;
            c.run.solve_threshold = Some(1e9);
        })
        .unwrap();
    let make_env = || TimeLimit::new(game.clone(), 60);
    let model = run::new_model(&make_env(), &config).unwrap();
    let (model, outcome) = drive::BookRun::new(make_env, model, &config)
        .run(&mut |_| Ok(()), &mut |_| Ok(()))
        .unwrap();
    let records = outcome
        .scoreboard
        .records
        .iter()
        .map(|r| (r.steps, r.score))
        .collect();
    let weights = model
        .named_vars()
        .iter()
        .map(|(_, v)| v.flatten_all().unwrap().to_vec1::<f32>().unwrap())
        .collect();
    (records, weights)
}

#[test]
fn the_book_learner_on_the_trading_game_is_reproducible() {
    let (records, weights) = train(3);
    assert_eq!(records.len(), 3);
    assert_eq!(records.last().unwrap().0, 180);
    assert!(records.iter().all(|(_, score)| score.is_finite()));
    let (again, again_weights) = train(3);
    assert_eq!(records, again);
    assert_eq!(weights, again_weights);
    let (other, other_weights) = train(4);
    assert_ne!(records, other);
    assert_ne!(weights, other_weights);
}
