//! Your own environment: a cart-pole pushed by a continuous force (Barto, Sutton and Anderson,
//! 1983, with Gymnasium's CartPole-v1 constants), trained by the library's A2C and evaluated.
//! `cargo run --release --example cartpole` (about a minute). The `Env` trait is all it needs.
use a2c::config::Config;
use a2c::env::{BoxSpace, Env, Step, TimeLimit};
use a2c::run::{evaluate, new_model, train_a2c};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Cart position and velocity, pole angle (radians from upright) and angular velocity; and
/// the generator of the start states.
struct CartPole([f64; 4], ChaCha8Rng);

impl Env for CartPole {
    fn id(&self) -> &str {
        "CartPoleContinuous"
    }
    fn observation_space(&self) -> BoxSpace {
        BoxSpace::from_bounds(&[4.8, 1e6, 0.42, 1e6])
    }
    fn action_space(&self) -> BoxSpace {
        BoxSpace::symmetric(1, 1.0) // times 10 N
    }
    fn reset(&mut self, seed: Option<u64>) -> Vec<f64> {
        self.1 = seed.map_or(self.1.clone(), ChaCha8Rng::seed_from_u64);
        self.0 = std::array::from_fn(|_| self.1.random_range(-0.05..0.05));
        self.0.to_vec()
    }
    fn step(&mut self, action: &[f64]) -> Step {
        // Cart 1 kg, pole 0.1 kg with half-length 0.5 m, g = 9.8, Euler steps of 0.02 s.
        let (force, dt) = (10.0 * action[0].clamp(-1.0, 1.0), 0.02);
        let [x, v, theta, w] = self.0;
        let (sin, cos) = theta.sin_cos();
        let temp = (force + 0.05 * w * w * sin) / 1.1;
        let w_dot = (9.8 * sin - cos * temp) / (0.5 * (4.0 / 3.0 - 0.1 * cos * cos / 1.1));
        let v_dot = temp - 0.05 * w_dot * cos / 1.1;
        self.0 = [x + dt * v, v + dt * v_dot, theta + dt * w, w + dt * w_dot];
        Step {
            observation: self.0.to_vec(),
            reward: 1.0,
            terminated: self.0[0].abs() > 2.4 || self.0[2].abs() > 12f64.to_radians(),
            truncated: false,
        }
    }
}

fn main() -> a2c::Result<()> {
    let make_env = || TimeLimit::new(CartPole([0.0; 4], ChaCha8Rng::seed_from_u64(0)), 500);
    // The a2c preset (every key: docs/config.md), longer and without evaluations.
    let config = Config::preset("a2c")?.apply_override("max_steps=300000")?;
    let config = config.apply_override("eval_every_steps=0")?;
    let untrained = new_model(&make_env(), &config)?;
    let before = evaluate(&untrained, &mut make_env(), 20, true, 7)?.mean_return;
    let (model, outcome) = train_a2c(make_env, untrained, &config, &mut |_| Ok(()))?;
    let after = evaluate(&model, &mut make_env(), 20, true, 7)?.mean_return;
    let steps = outcome.steps;
    println!("{steps} steps; balanced (of 500 steps): untrained {before:.1}, trained {after:.1}");
    Ok(())
}
