//! Finite-difference checks of the actor and critic gradients, against an independent
//! plain-Rust implementation of the reference networks and losses (docs/reference.md section 1), and an
//! end-to-end check that one book update moves every weight by Keras-Adam's first step.

use a2c::algo::{BookLearner, Transition};
use a2c::config::Config;
use a2c::policy::{
    actor_loss, critic_loss, ActorCritic, HiddenActivation, LogDensity, MlpActorCritic, MlpShape,
    Spread, WeightInit,
};
use candle_core::{DType, Device, Tensor, Var};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

fn shape() -> MlpShape {
    MlpShape {
        observation_size: 3,
        action_size: 1,
        hidden_layers: vec![30],
        hidden_activation: HiddenActivation::Relu,
        weight_init: WeightInit::HeUniform,
        action_bound: 2.0,
        spread: Spread::VarianceHead,
        log_std_init: 0.0,
        mean_init_scale: 1.0,
        squash_mean: true,
    }
}

/// The weights of one network, read out of the model: (name, shape, values).
type Weights = Vec<(String, Vec<usize>, Vec<f64>)>;

fn read(vars: &[(String, Var)], prefix: &str) -> Weights {
    vars.iter()
        .filter(|(n, _)| n.starts_with(prefix))
        .map(|(n, v)| {
            let values = v.flatten_all().unwrap().to_vec1::<f64>().unwrap();
            (n.clone(), v.dims().to_vec(), values)
        })
        .collect()
}

fn get<'a>(w: &'a Weights, name: &str) -> &'a [f64] {
    &w.iter().find(|(n, _, _)| n == name).unwrap().2
}

/// `activation(x W + b)` for one input row, W stored (inputs, outputs) row-major.
fn dense(x: &[f64], w: &[f64], b: &[f64], act: fn(f64) -> f64) -> Vec<f64> {
    let outputs = b.len();
    (0..outputs)
        .map(|j| {
            act(b[j]
                + x.iter()
                    .enumerate()
                    .map(|(i, xi)| xi * w[i * outputs + j])
                    .sum::<f64>())
        })
        .collect()
}

fn relu(x: f64) -> f64 {
    x.max(0.0)
}
fn linear(x: f64) -> f64 {
    x
}
fn softplus(x: f64) -> f64 {
    (1.0 + x.exp()).ln()
}

fn critic_value(w: &Weights, s: &[f64]) -> f64 {
    let h = dense(
        s,
        get(w, "critic.hidden.0.weight"),
        get(w, "critic.hidden.0.bias"),
        relu,
    );
    dense(
        &h,
        get(w, "critic.value.weight"),
        get(w, "critic.value.bias"),
        linear,
    )[0]
}

fn actor_distribution(w: &Weights, s: &[f64]) -> (f64, f64) {
    let h = dense(
        s,
        get(w, "actor.hidden.0.weight"),
        get(w, "actor.hidden.0.bias"),
        relu,
    );
    let m = dense(
        &h,
        get(w, "actor.mean.weight"),
        get(w, "actor.mean.bias"),
        f64::tanh,
    )[0] * 2.0;
    let v = dense(
        &h,
        get(w, "actor.variance.weight"),
        get(w, "actor.variance.bias"),
        softplus,
    )[0] + 1e-4;
    (m, v)
}

/// The book's actor loss for one transition, written from docs/reference.md section 1 without the library.
fn reference_actor_loss(w: &Weights, s: &[f64], a: f64, adv: f64, kind: LogDensity) -> f64 {
    let (m, v) = actor_distribution(w, s);
    let pdf = (-(a - m).powi(2) / (2.0 * v)).exp() / (2.0 * PI * v).sqrt();
    let log_prob = match kind {
        LogDensity::PdfPlusEpsilon => (pdf + 1e-7).ln(),
        LogDensity::Exact => -0.5 * (2.0 * PI * v).ln() - (a - m).powi(2) / (2.0 * v),
    };
    let entropy = 0.5 * ((2.0 * PI * v).ln() + 1.0);
    -(log_prob * adv + 0.01 * entropy)
}

fn model(seed: u64) -> MlpActorCritic {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    MlpActorCritic::new(shape(), &mut rng, DType::F64, &Device::Cpu).unwrap()
}

/// Central finite difference of `loss` with respect to every weight of `w` whose name starts
/// with `prefix`.
fn finite_differences(w: &Weights, loss: impl Fn(&Weights) -> f64) -> Vec<Vec<f64>> {
    let h = 1e-6;
    (0..w.len())
        .map(|layer| {
            (0..w[layer].2.len())
                .map(|k| {
                    let mut plus = w.clone();
                    plus[layer].2[k] += h;
                    let mut minus = w.clone();
                    minus[layer].2[k] -= h;
                    (loss(&plus) - loss(&minus)) / (2.0 * h)
                })
                .collect()
        })
        .collect()
}

fn assert_close(analytic: &[f64], numeric: &[f64], what: &str) {
    for (i, (a, n)) in analytic.iter().zip(numeric).enumerate() {
        let tol = 1e-6 * (1.0 + n.abs());
        assert!(
            (a - n).abs() < tol,
            "{what}[{i}]: autodiff {a} vs finite difference {n}"
        );
    }
}

fn state(rng: &mut impl Rng) -> Vec<f64> {
    let th: f64 = rng.random_range(-PI..PI);
    vec![th.cos(), th.sin(), rng.random_range(-8.0..8.0)]
}

#[test]
fn actor_gradient_matches_finite_differences_of_the_reference_loss() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for kind in [LogDensity::PdfPlusEpsilon, LogDensity::Exact] {
        for seed in 0..3 {
            let m = model(seed);
            let s = state(&mut rng);
            let (mean, _) = m.distribution(&s).unwrap();
            let a = (mean[0] + rng.random_range(-0.5..0.5)).clamp(-2.0, 2.0);
            let adv: f64 = rng.random_range(-3.0..3.0);

            let obs = Tensor::new(s.as_slice(), &Device::Cpu)
                .unwrap()
                .unsqueeze(0)
                .unwrap();
            let (mu, var) = m.actor.forward(&obs).unwrap();
            let loss = actor_loss(&mu, &var, &[a], &[adv], 0.01, kind).unwrap();
            let grads = loss.backward().unwrap();

            let named = m.named_vars();
            let w = read(&named, "actor.");
            let reference = reference_actor_loss(&w, &s, a, adv, kind);
            assert!((loss.to_scalar::<f64>().unwrap() - reference).abs() < 1e-10);
            let numeric = finite_differences(&w, |w| reference_actor_loss(w, &s, a, adv, kind));
            for ((name, _, _), fd) in w.iter().zip(&numeric) {
                let var = &named.iter().find(|(n, _)| n == name).unwrap().1;
                let g = grads.get(var.as_tensor()).unwrap();
                let g: Vec<f64> = g.flatten_all().unwrap().to_vec1().unwrap();
                assert_close(&g, fd, name);
            }
        }
    }
}

#[test]
fn critic_gradient_matches_finite_differences_of_the_reference_loss() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    for seed in 0..3 {
        let m = model(seed);
        let states: Vec<Vec<f64>> = (0..4).map(|_| state(&mut rng)).collect();
        let targets: Vec<f64> = (0..4).map(|_| rng.random_range(-2.0..0.0)).collect();
        let flat: Vec<f64> = states.concat();
        let batch = Tensor::from_vec(flat, (4, 3), &Device::Cpu).unwrap();
        let loss = critic_loss(&m.critic.forward(&batch).unwrap(), &targets).unwrap();
        let grads = loss.backward().unwrap();

        let named = m.named_vars();
        let w = read(&named, "critic.");
        let reference = |w: &Weights| {
            states
                .iter()
                .zip(&targets)
                .map(|(s, t)| (critic_value(w, s) - t).powi(2))
                .sum::<f64>()
                / 4.0
        };
        assert!((loss.to_scalar::<f64>().unwrap() - reference(&w)).abs() < 1e-10);
        let numeric = finite_differences(&w, reference);
        for ((name, _, _), fd) in w.iter().zip(&numeric) {
            let var = &named.iter().find(|(n, _)| n == name).unwrap().1;
            let g: Vec<f64> = grads
                .get(var.as_tensor())
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1()
                .unwrap();
            assert_close(&g, fd, name);
        }
    }
}

#[test]
fn one_book_update_moves_every_weight_by_the_first_adam_step() {
    let config = Config::preset("book").unwrap();
    let m = model(4);
    let named = m.named_vars();
    let before_actor = read(&named, "actor.");
    let before_critic = read(&named, "critic.");
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for done in [false, true] {
        let s = state(&mut rng);
        let s2 = state(&mut rng);
        let a = 0.7;
        let r = -0.8;
        // Target and advantage computed here from the reference networks.
        let target = if done {
            r
        } else {
            r + 0.9 * critic_value(&before_critic, &s2)
        };
        let adv = target - critic_value(&before_critic, &s);
        let actor_fd = finite_differences(&before_actor, |w| {
            reference_actor_loss(w, &s, a, adv, LogDensity::PdfPlusEpsilon)
        });
        let critic_fd =
            finite_differences(&before_critic, |w| (critic_value(w, &s) - target).powi(2));

        let fresh = model(4);
        let mut learner = BookLearner::new(fresh, config.book_settings(), &config.optimization());
        let transition = Transition {
            observation: s.clone(),
            action: vec![a],
            reward: r,
            next_observation: s2.clone(),
            done,
        };
        learner.train_on(&[transition]).unwrap();
        let after = learner.model.named_vars();
        let check = |before: &Weights, fd: &[Vec<f64>], prefix: &str, lr: f64| {
            for ((name, _, old), g) in before.iter().zip(fd) {
                let new: Vec<f64> = after
                    .iter()
                    .find(|(n, _)| n == name)
                    .unwrap()
                    .1
                    .flatten_all()
                    .unwrap()
                    .to_vec1()
                    .unwrap();
                for k in 0..old.len() {
                    // Keras Adam, step 1: -lr * sqrt(1 - b2) g / (sqrt(1 - b2) |g| + eps).
                    let c = (1.0f64 - 0.999).sqrt();
                    let expected = old[k] - lr * c * g[k] / (c * g[k].abs() + 1e-7);
                    let tol = 1e-3 * lr;
                    assert!(
                        (new[k] - expected).abs() < tol,
                        "{prefix} {name}[{k}] done={done}: {} vs {expected} (g = {})",
                        new[k],
                        g[k]
                    );
                }
            }
        };
        check(&before_actor, &actor_fd, "actor", 1e-4);
        check(&before_critic, &critic_fd, "critic", 1e-3);
    }
}
