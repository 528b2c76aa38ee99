//! The evaluations during training: the best-evaluated weights are kept (`best.safetensors`)
//! and score exactly what `evals.csv` says of them, and `--target` stops a run on the
//! evaluation that reaches it, whose weights are the run's final checkpoint.

use a2c::config::Config;
use a2c::rng::{derived_seed, RngPurpose};
use a2c::run::{self, checkpoint, pendulum, EnvSpec};
use std::path::Path;

/// A short a2c run with an evaluation every 4000 steps, and `extra` overrides.
fn train(dir: &Path, extra: &[&str]) -> run::RunFiles {
    let mut config = Config::preset("a2c").unwrap();
    for o in [
        "max_steps=20000",
        "eval_every_steps=4000",
        "eval_episodes=5",
    ]
    .iter()
    .chain(extra)
    {
        config = config.apply_override(o).unwrap();
    }
    run::train_pendulum(&config, dir, |_| {}, |_| {}).unwrap()
}

/// The mean return of the checkpoint `metadata` on the run's own evaluation start states.
fn reevaluate(metadata: &Path) -> f64 {
    let ckpt = pendulum::load(metadata).unwrap();
    let config = &ckpt.metadata.config;
    let mut env = EnvSpec::pendulum_from(config).unwrap().make();
    let seed = derived_seed(config.run.seed, RngPurpose::Evaluation);
    run::evaluate(&ckpt.model, &mut env, config.run.eval_episodes, true, seed)
        .unwrap()
        .mean_return
}

#[test]
fn the_best_checkpoint_scores_the_best_evaluation() {
    let dir = tempfile::tempdir().unwrap();
    let result = train(dir.path(), &[]);
    let board = &result.outcome.scoreboard;
    assert_eq!(board.evals.len(), 5);
    let best = board.best_evaluation().unwrap();
    let means: Vec<f64> = board.evals.iter().map(|e| e.mean_return).collect();
    assert!(means.iter().all(|m| *m <= best.mean_return));
    let best_json = dir.path().join(checkpoint::BEST.metadata);
    assert_eq!(reevaluate(&best_json), best.mean_return);
    let metadata = pendulum::load(&best_json).unwrap().metadata;
    assert_eq!(metadata.progress.steps, best.steps);
    assert_eq!(metadata.weights_file, checkpoint::BEST.weights);
    // `--best` finds it from the folder; the latest checkpoint is another file.
    assert_eq!(checkpoint::chosen(dir.path(), true).unwrap(), best_json);
    assert_eq!(
        checkpoint::chosen(dir.path(), false).unwrap(),
        dir.path().join(checkpoint::METADATA_FILE)
    );
}

#[test]
fn the_target_stops_on_the_evaluation_that_reaches_it() {
    let dir = tempfile::tempdir().unwrap();
    // Every policy scores above -2000, so the first evaluation (after 4096 steps: the
    // 16 x 8 rollouts reach 4000 there) reaches it.
    let result = train(dir.path(), &["target_eval_return=-2000"]);
    let board = &result.outcome.scoreboard;
    assert_eq!(board.evals.len(), 1);
    let eval = &board.evals[0];
    assert_eq!(board.target_reached_at_step, Some(eval.steps));
    assert_eq!(result.outcome.steps, eval.steps);
    // The final checkpoint holds the weights that evaluation scored.
    let latest = dir.path().join(checkpoint::METADATA_FILE);
    assert_eq!(reevaluate(&latest), eval.mean_return);
    assert!(eval.mean_return >= -2000.0);
}

#[test]
fn a_run_without_evaluations_has_no_best_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    train(dir.path(), &["eval_every_steps=0", "max_steps=2000"]);
    assert!(!dir.path().join(checkpoint::BEST.metadata).exists());
    let e = checkpoint::chosen(dir.path(), true).unwrap_err();
    assert!(
        e.is_bad_input() && e.to_string().contains("eval_every_steps"),
        "{e}"
    );
}
