//! ONNX export: the exported graph, run by a second runtime (tract), computes the actions
//! that `a2c act` prints, for runs of every preset's kind of policy; and bad input is refused
//! in one line.

use crate::common::{a2c, text};
use a2c::config::Config;
use a2c::export::{encode, mlp_policy, ActionBox};
use a2c::nn::RunningMeanStd;
use a2c::policy::{ActorCritic, HiddenActivation};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use tract_onnx::prelude::*;

/// `rows` random observations of `width` numbers, uniform in `[-spread, spread]` and exactly
/// representable as f32 (so that the f32 graph and the f64 reference read the same numbers).
fn observations(rows: usize, width: usize, spread: f64, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..rows)
        .map(|_| {
            (0..width)
                .map(|_| rng.random_range(-spread..spread) as f32 as f64)
                .collect()
        })
        .collect()
}

/// The outputs of the ONNX model `bytes` for a batch of `rows`, by tract.
fn tract_actions(bytes: &[u8], rows: &[Vec<f64>]) -> Vec<Vec<f64>> {
    tract_outputs(bytes, rows, &[rows[0].len()])
}

/// The outputs of the ONNX model `bytes` for a batch of `rows`, each of shape `dims`, by
/// tract.
fn tract_outputs(bytes: &[u8], rows: &[Vec<f64>], dims: &[usize]) -> Vec<Vec<f64>> {
    let shape: Vec<usize> = std::iter::once(rows.len())
        .chain(dims.iter().copied())
        .collect();
    let model = tract_onnx::onnx()
        .model_for_read(&mut &bytes[..])
        .unwrap()
        .with_input_fact(0, f32::fact(&shape).into())
        .unwrap()
        .into_optimized()
        .unwrap()
        .into_runnable()
        .unwrap();
    let data: Vec<f32> = rows.iter().flatten().map(|&v| v as f32).collect();
    let input = tract_ndarray::ArrayD::from_shape_vec(shape, data).unwrap();
    let outputs = model.run(tvec!(Tensor::from(input).into())).unwrap();
    let view = outputs[0].to_array_view::<f32>().unwrap();
    let view = view.into_dimensionality::<tract_ndarray::Ix2>().unwrap();
    view.rows()
        .into_iter()
        .map(|row| row.iter().map(|&v| v as f64).collect())
        .collect()
}

/// The largest absolute difference between two tables of the same shape.
fn largest_difference(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| {
            assert_eq!(x.len(), y.len());
            x.iter().zip(y).map(|(p, q)| (p - q).abs())
        })
        .fold(0.0, f64::max)
}

/// A one-episode Pendulum run of `preset` in `dir`.
fn train(preset: &str, dir: &Path) {
    let out = a2c(&[
        "train",
        "pendulum",
        "--preset",
        preset,
        "--episodes",
        "1",
        "--seed",
        "3",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
}

/// What `a2c act` prints for `rows` with the run `dir`, read back (the observation file is
/// written into `scratch`).
fn act(dir: &Path, scratch: &Path, rows: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let file = scratch.join("observations.txt");
    let lines: Vec<String> = rows
        .iter()
        .map(|r| r.iter().map(f64::to_string).collect::<Vec<_>>().join(" "))
        .collect();
    std::fs::write(&file, lines.join("\n") + "\n").unwrap();
    let out = a2c(&[
        "act",
        dir.to_str().unwrap(),
        "--observations",
        file.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    text(&out.stdout)
        .lines()
        .map(|l| l.split(' ').map(|v| v.parse().unwrap()).collect())
        .collect()
}

/// Trains a run of `preset`, exports it with `a2c export` and compares tract's actions with
/// `a2c act`'s on 1000 random observations; returns the largest difference.
fn exported_run_matches_act(preset: &str) -> f64 {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    train(preset, &dir);
    let onnx = tmp.path().join("policy.onnx");
    let out = a2c(&[
        "export",
        dir.to_str().unwrap(),
        "--onnx",
        onnx.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let rows = observations(1000, 3, 4.0, 11);
    let expected = act(&dir, tmp.path(), &rows);
    let actual = tract_actions(&std::fs::read(&onnx).unwrap(), &rows);
    let difference = largest_difference(&actual, &expected);
    println!("{preset}: largest difference tract - a2c act {difference:e}");
    assert!(difference < 1e-5, "{preset}: {difference}");
    difference
}

#[test]
fn an_exported_a2c_run_computes_what_act_prints() {
    // gSDE, normalised observations, a squashed mean.
    exported_run_matches_act("a2c");
}

#[test]
fn an_exported_ppo_run_computes_what_act_prints() {
    exported_run_matches_act("ppo");
}

#[test]
fn exported_book_and_a3c_runs_compute_what_act_prints() {
    // A variance head; a learned log standard deviation.
    exported_run_matches_act("book");
    exported_run_matches_act("a3c");
}

#[test]
fn an_exported_policy_of_tanh_layers_computes_what_the_model_does() {
    // ppo-walker2d's hidden layers are tanh (Stable-Baselines3's default).
    let config = Config::preset("ppo-walker2d").unwrap();
    let model = a2c::run::new_mlp_model(3, 2, 2.0, &config).unwrap();
    assert_eq!(model.shape().hidden_activation, HiddenActivation::Tanh);
    let (_, difference) = exported_and_model_actions(&model, &observations(1000, 3, 4.0, 13));
    println!("ppo-walker2d (tanh layers): largest difference {difference:e}");
    assert!(difference < 1e-5, "{difference}");
}

/// The deterministic actions `model` takes on `rows`, and their largest difference from the
/// actions of its exported ONNX policy (run by tract).
fn exported_and_model_actions(
    model: &a2c::policy::MlpActorCritic,
    rows: &[Vec<f64>],
) -> (Vec<Vec<f64>>, f64) {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let expected: Vec<Vec<f64>> = rows
        .iter()
        .map(|r| model.act(r, true, &mut rng).unwrap())
        .collect();
    let actual = tract_actions(&encode(&mlp_policy(model, None).unwrap()), rows);
    let difference = largest_difference(&actual, &expected);
    (expected, difference)
}

#[test]
fn an_exported_unsquashed_normalised_policy_clips_like_the_model() {
    // ppo-mujoco's policy has an unbounded mean, so the final clip does the bounding; the
    // observation statistics are set far from the identity, so the normaliser's clip acts.
    let config = Config::preset("ppo-mujoco").unwrap();
    let mut model = a2c::run::new_mlp_model(3, 2, 2.0, &config).unwrap();
    assert!(!model.shape().squash_mean);
    // The preset starts the mean near zero; larger weights take it past the bounds.
    let mean = model.actor.mean_layer();
    mean.weight
        .set(&mean.weight.as_tensor().affine(100.0, 0.0).unwrap())
        .unwrap();
    model.observation_normalizer = Some(RunningMeanStd {
        mean: vec![0.5, -1.0, 2.0],
        var: vec![0.01, 4.0, 0.25],
        count: 100.0,
    });
    model.observation_clip = 5.0;
    let rows = observations(1000, 3, 4.0, 12);
    let (expected, difference) = exported_and_model_actions(&model, &rows);
    assert!(
        expected.iter().flatten().any(|a| a.abs() == 2.0),
        "no action clipped"
    );
    println!("ppo-mujoco (normalised, unsquashed): largest difference {difference:e}");
    assert!(difference < 1e-5, "{difference}");
    // Mapped onto a Box [low, high] as the Python package maps [-1, 1] actions.
    let action_box = ActionBox {
        low: vec![-1.0, 0.0],
        high: vec![3.0, 0.5],
    };
    let mapped: Vec<Vec<f64>> = expected
        .iter()
        .map(|a| {
            (0..2)
                .map(|k| {
                    let (lo, hi) = (action_box.low[k], action_box.high[k]);
                    lo + (a[k] / 2.0 + 1.0) * 0.5 * (hi - lo)
                })
                .collect()
        })
        .collect();
    let graph = mlp_policy(&model, Some(&action_box)).unwrap();
    let difference = largest_difference(&tract_actions(&encode(&graph), &rows), &mapped);
    assert!(difference < 1e-5, "{difference}");
}

#[test]
fn a_folder_that_is_not_a_run_is_refused_in_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    let onnx = tmp.path().join("policy.onnx");
    let out = a2c(&[
        "export",
        tmp.path().to_str().unwrap(),
        "--onnx",
        onnx.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let message = text(&out.stderr);
    assert_eq!(message.trim().lines().count(), 1, "{message}");
    assert!(message.contains("checkpoint.json"), "{message}");
    assert!(!onnx.exists());
}

#[test]
fn a_bad_observation_line_is_refused_in_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    train("book", &dir);
    let file = tmp.path().join("obs.txt");
    std::fs::write(&file, "1 0 0\n1 0.5 oops\n").unwrap();
    let out = a2c(&[
        "act",
        dir.to_str().unwrap(),
        "--observations",
        file.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let message = text(&out.stderr);
    assert_eq!(message.trim().lines().count(), 1, "{message}");
    assert!(
        message.contains("obs.txt") && message.contains("line 2, field 3: `oops`"),
        "{message}"
    );
}

/// A small trading run in `dir`, trained for a few steps with `settings`.
fn train_trading(dir: &Path, settings: &[&str]) {
    let mut args = vec![
        "train",
        "trade",
        "--preset",
        "a2c",
        "--universe",
        "3",
        "--max-steps",
        "64",
        "--set",
        "max_episode_steps=16",
        "--set",
        "lstm_units=[6, 5]",
        "--set",
        "actor_hidden_units=7",
        "--set",
        "critic_hidden_units=4",
        "--to",
        "2006-06-30",
        "--out",
        dir.to_str().unwrap(),
    ];
    for setting in settings {
        args.extend(["--set", setting]);
    }
    let out = a2c(&args);
    assert!(out.status.success(), "{}", text(&out.stderr));
}

/// Trains a trading run with `settings` (its mean head's weights at full scale, so that the
/// weights are far from zero), exports it and compares tract's weights with `a2c act`'s on
/// 1000 random windows of 100 days of 3 returns; returns `a2c act`'s weights.
fn exported_trading_run_matches_act(settings: &[&str]) -> Vec<Vec<f64>> {
    let settings: Vec<&str> = settings
        .iter()
        .copied()
        .chain(["mean_init_scale=1.0"])
        .collect();
    let settings = settings.as_slice();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    train_trading(&dir, settings);
    let onnx = tmp.path().join("trade.onnx");
    let out = a2c(&[
        "export",
        dir.to_str().unwrap(),
        "--onnx",
        onnx.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    // Daily returns of a few percent, some days far larger.
    let rows = observations(1000, 300, 0.08, 13);
    let expected = act(&dir, tmp.path(), &rows);
    let actual = tract_outputs(&std::fs::read(&onnx).unwrap(), &rows, &[100, 3]);
    let difference = largest_difference(&actual, &expected);
    println!("trading {settings:?}: largest difference tract - a2c act {difference:e}");
    assert!(difference < 1e-5, "{settings:?}: {difference}");
    expected
}

/// Whether the gross exposure of some of `weights` is at `limit` and none is above it.
fn limit_binds(weights: &[Vec<f64>], limit: f64) -> bool {
    let gross = |w: &Vec<f64>| w.iter().map(|x| x.abs()).sum::<f64>();
    weights.iter().all(|w| gross(w) <= limit + 1e-9)
        && weights.iter().any(|w| (gross(w) - limit).abs() < 1e-9)
}

#[test]
fn an_exported_trading_run_computes_the_weights_act_prints() {
    // The book's direct allocation, without and with an exposure limit that binds.
    exported_trading_run_matches_act(&[]);
    let weights = exported_trading_run_matches_act(&["max_gross_exposure=0.5"]);
    assert!(limit_binds(&weights, 0.5));
}

#[test]
fn an_exported_residual_trading_run_computes_the_weights_act_prints() {
    let weights = exported_trading_run_matches_act(&[
        "allocation={ residual = { max_tilt = 2.0 } }",
        "max_gross_exposure=0.9",
    ]);
    assert!(limit_binds(&weights, 0.9));
}
