//! The Pendulum swing-up, exactly as Gymnasium's `Pendulum-v1`.
//!
//! A rod hangs from a motorised joint; the agent applies a torque in `[-2, 2]` and is rewarded
//! for keeping the rod upright (`theta = 0`), still, and with little effort. The state is kept in
//! `f64` and the angle is never wrapped in the state (only inside the cost), exactly as the
//! Python implementation does, so that trajectories can be compared number for number with
//! `a2c replay pendulum`.

use super::{BoxSpace, Env, Step};
use crate::rng::RngState;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Largest angular speed, in rad/s; faster speeds are clipped.
pub const MAX_SPEED: f64 = 8.0;
/// Largest torque; actions are clipped to `[-MAX_TORQUE, MAX_TORQUE]`.
pub const MAX_TORQUE: f64 = 2.0;
/// Integration time step, in seconds.
pub const DT: f64 = 0.05;
/// Mass of the bob.
pub const MASS: f64 = 1.0;
/// Length of the rod.
pub const LENGTH: f64 = 1.0;
/// Steps after which Gymnasium's registration truncates an episode.
pub const MAX_EPISODE_STEPS: usize = 200;

/// Which version of the dynamics to integrate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum PendulumVersion {
    /// Gymnasium `Pendulum-v1`: the speed is clipped, then the angle is advanced with it.
    #[default]
    V1,
    /// Gym `Pendulum-v0`: the angle is advanced with the unclipped speed, which is clipped
    /// afterwards (and gravity is written as `-sin(theta + pi)`, as v0 did).
    V0,
}

/// The physical settings of a [`Pendulum`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PendulumSettings {
    /// Gravitational acceleration (Gymnasium's default is 10).
    pub g: f64,
    /// Version of the dynamics.
    pub version: PendulumVersion,
}

impl Default for PendulumSettings {
    fn default() -> Self {
        Self {
            g: 10.0,
            version: PendulumVersion::V1,
        }
    }
}

/// `((x + pi) mod 2 pi) - pi` with a floor modulo, as Python's `%` computes it.
pub fn angle_normalize(x: f64) -> f64 {
    (x + PI).rem_euclid(2.0 * PI) - PI
}

/// The Pendulum environment. It never terminates; wrap it in
/// [`TimeLimit`](super::TimeLimit) for Gymnasium's 200-step episodes.
#[derive(Debug, Clone)]
pub struct Pendulum {
    settings: PendulumSettings,
    theta: f64,
    theta_dot: f64,
    rng: ChaCha8Rng,
    last_torque: f64,
}

impl Pendulum {
    /// A pendulum with the given settings, its generator seeded with 0 until the first
    /// seeded [`reset`](Env::reset).
    pub fn new(settings: PendulumSettings) -> Self {
        Self {
            settings,
            theta: 0.0,
            theta_dot: 0.0,
            rng: ChaCha8Rng::seed_from_u64(0),
            last_torque: 0.0,
        }
    }

    /// The physical settings.
    pub fn settings(&self) -> PendulumSettings {
        self.settings
    }

    /// The state `(theta, theta_dot)`; `theta = 0` is upright.
    pub fn state(&self) -> (f64, f64) {
        (self.theta, self.theta_dot)
    }

    /// Puts the pendulum in the given state (for tests and `a2c replay`).
    pub fn set_state(&mut self, theta: f64, theta_dot: f64) {
        self.theta = theta;
        self.theta_dot = theta_dot;
    }

    /// The torque applied by the last step, after clipping (for rendering).
    pub fn last_torque(&self) -> f64 {
        self.last_torque
    }

    /// The observation `[cos theta, sin theta, theta_dot]` of the current state.
    pub fn observation(&self) -> Vec<f64> {
        vec![self.theta.cos(), self.theta.sin(), self.theta_dot]
    }
}

impl Env for Pendulum {
    fn id(&self) -> &str {
        match self.settings.version {
            PendulumVersion::V1 => "Pendulum-v1",
            PendulumVersion::V0 => "Pendulum-v0",
        }
    }

    fn observation_space(&self) -> BoxSpace {
        BoxSpace::from_bounds(&[1.0, 1.0, MAX_SPEED])
    }

    fn action_space(&self) -> BoxSpace {
        BoxSpace::symmetric(1, MAX_TORQUE)
    }

    fn reset(&mut self, seed: Option<u64>) -> Vec<f64> {
        if let Some(seed) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(seed);
        }
        self.theta = self.rng.random_range(-PI..PI);
        self.theta_dot = self.rng.random_range(-1.0..1.0);
        self.last_torque = 0.0;
        self.observation()
    }

    fn step(&mut self, action: &[f64]) -> Step {
        let g = self.settings.g;
        let (th, thdot) = (self.theta, self.theta_dot);
        // `clamp` would pass NaN through; Python's np.clip does too, so keep the same.
        let u = action[0].clamp(-MAX_TORQUE, MAX_TORQUE);
        let cost = angle_normalize(th).powi(2) + 0.1 * thdot * thdot + 0.001 * (u * u);
        let control = 3.0 / (MASS * LENGTH * LENGTH) * u;
        match self.settings.version {
            PendulumVersion::V1 => {
                let new_thdot = thdot + (3.0 * g / (2.0 * LENGTH) * th.sin() + control) * DT;
                let new_thdot = new_thdot.clamp(-MAX_SPEED, MAX_SPEED);
                self.theta = th + new_thdot * DT;
                self.theta_dot = new_thdot;
            }
            PendulumVersion::V0 => {
                let new_thdot =
                    thdot + (-3.0 * g / (2.0 * LENGTH) * (th + PI).sin() + control) * DT;
                self.theta = th + new_thdot * DT;
                self.theta_dot = new_thdot.clamp(-MAX_SPEED, MAX_SPEED);
            }
        }
        self.last_torque = u;
        Step {
            observation: self.observation(),
            reward: -cost,
            terminated: false,
            truncated: false,
        }
    }

    fn snapshot(&self) -> Option<serde_json::Value> {
        let state = PendulumState {
            theta: self.theta,
            theta_dot: self.theta_dot,
            last_torque: self.last_torque,
            rng: RngState::of(&self.rng),
        };
        serde_json::to_value(state).ok()
    }

    fn restore(&mut self, snapshot: &serde_json::Value) -> Result<(), String> {
        let state: PendulumState = serde_json::from_value(snapshot.clone())
            .map_err(|e| format!("not a Pendulum state: {e}"))?;
        self.rng = state.rng.restore()?;
        self.theta = state.theta;
        self.theta_dot = state.theta_dot;
        self.last_torque = state.last_torque;
        Ok(())
    }
}

/// What [`Env::snapshot`] saves of a [`Pendulum`].
#[derive(Debug, Serialize, Deserialize)]
struct PendulumState {
    theta: f64,
    theta_dot: f64,
    last_torque: f64,
    rng: RngState,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::TimeLimit;
    use approx::assert_abs_diff_eq;

    fn pendulum_at(theta: f64, theta_dot: f64, version: PendulumVersion) -> Pendulum {
        let mut env = Pendulum::new(PendulumSettings { g: 10.0, version });
        env.set_state(theta, theta_dot);
        env
    }

    #[test]
    fn angle_normalize_uses_floor_modulo() {
        // Values worked out by hand: -4 + pi = -0.858..., floor-mod 2 pi gives 5.424..., minus pi.
        assert_abs_diff_eq!(angle_normalize(-4.0), -4.0 + 2.0 * PI, epsilon = 1e-15);
        assert_abs_diff_eq!(angle_normalize(4.0), 4.0 - 2.0 * PI, epsilon = 1e-15);
        assert_abs_diff_eq!(angle_normalize(0.5), 0.5, epsilon = 1e-15);
        assert_abs_diff_eq!(angle_normalize(7.0), 7.0 - 2.0 * PI, epsilon = 1e-15);
        // Truncating `%` would give -4 here instead.
        assert!(angle_normalize(-4.0) > 0.0);
    }

    #[test]
    fn one_step_from_a_hand_computed_state() {
        let mut env = pendulum_at(1.0, 0.5, PendulumVersion::V1);
        let step = env.step(&[1.5]);
        // cost = 1^2 + 0.1 * 0.25 + 0.001 * 2.25
        assert_abs_diff_eq!(step.reward, -(1.0 + 0.025 + 0.00225), epsilon = 1e-15);
        let thdot = 0.5 + (15.0 * 1.0f64.sin() + 3.0 * 1.5) * 0.05;
        let theta = 1.0 + thdot * 0.05;
        assert_eq!(env.state(), (theta, thdot));
        assert_eq!(step.observation, vec![theta.cos(), theta.sin(), thdot]);
        assert!(!step.terminated && !step.truncated);
    }

    #[test]
    fn angle_below_minus_pi_is_normalised_in_the_cost_only() {
        let mut env = pendulum_at(-4.0, 0.0, PendulumVersion::V1);
        let step = env.step(&[0.0]);
        let wrapped = -4.0 + 2.0 * PI;
        assert_abs_diff_eq!(step.reward, -(wrapped * wrapped), epsilon = 1e-12);
        let thdot = 15.0 * (-4.0f64).sin() * 0.05;
        // The state keeps the unwrapped angle.
        assert_eq!(env.state(), (-4.0 + thdot * 0.05, thdot));
    }

    #[test]
    fn out_of_bound_actions_are_clipped_in_dynamics_and_cost() {
        let mut big = pendulum_at(0.3, -0.2, PendulumVersion::V1);
        let mut max = pendulum_at(0.3, -0.2, PendulumVersion::V1);
        let a = big.step(&[7.5]);
        let b = max.step(&[2.0]);
        assert_eq!(a, b);
        assert_eq!(big.last_torque(), 2.0);
        // Cost uses the clipped torque: 0.001 * 4.
        assert_abs_diff_eq!(a.reward, -(0.09 + 0.1 * 0.04 + 0.004), epsilon = 1e-15);
        let mut low = pendulum_at(0.3, -0.2, PendulumVersion::V1);
        let c = low.step(&[-100.0]);
        assert_abs_diff_eq!(c.reward, -(0.09 + 0.1 * 0.04 + 0.004), epsilon = 1e-15);
        assert_eq!(low.last_torque(), -2.0);
    }

    #[test]
    fn speed_saturates_before_the_angle_moves_in_v1() {
        let mut env = pendulum_at(PI / 2.0, 7.9, PendulumVersion::V1);
        let step = env.step(&[2.0]);
        // Unclipped: 7.9 + (15 + 6) * 0.05 = 8.95, clipped to 8.
        assert_eq!(env.state(), (PI / 2.0 + 8.0 * 0.05, 8.0));
        assert_eq!(step.observation[2], 8.0);
        let mut negative = pendulum_at(-PI / 2.0, -7.9, PendulumVersion::V1);
        negative.step(&[-2.0]);
        assert_eq!(negative.state(), (-PI / 2.0 - 8.0 * 0.05, -8.0));
    }

    #[test]
    fn v0_moves_the_angle_with_the_unclipped_speed() {
        let mut env = pendulum_at(PI / 2.0, 7.9, PendulumVersion::V0);
        env.step(&[2.0]);
        let unclipped = 7.9 + (-15.0 * (PI / 2.0 + PI).sin() + 6.0) * 0.05;
        assert!(unclipped > MAX_SPEED);
        assert_eq!(env.state(), (PI / 2.0 + unclipped * 0.05, 8.0));
        assert_eq!(env.id(), "Pendulum-v0");
    }

    #[test]
    fn gravity_is_configurable() {
        let mut env = Pendulum::new(PendulumSettings {
            g: 9.81,
            version: PendulumVersion::V1,
        });
        env.set_state(0.5, 0.0);
        env.step(&[0.0]);
        let thdot = 3.0 * 9.81 / 2.0 * 0.5f64.sin() * 0.05;
        assert_eq!(env.state(), (0.5 + thdot * 0.05, thdot));
    }

    #[test]
    fn seeded_reset_is_reproducible_and_in_range() {
        let mut a = Pendulum::new(PendulumSettings::default());
        let mut b = Pendulum::new(PendulumSettings::default());
        for seed in 0..50 {
            assert_eq!(a.reset(Some(seed)), b.reset(Some(seed)));
            let (th, thdot) = a.state();
            assert!((-PI..PI).contains(&th) && (-1.0..1.0).contains(&thdot));
        }
        let first = a.reset(Some(3));
        let next = a.reset(None);
        assert_ne!(first, next);
    }

    #[test]
    fn a_restored_snapshot_continues_identically() {
        let mut env = TimeLimit::new(Pendulum::new(PendulumSettings::default()), 5);
        env.reset(Some(4));
        env.step(&[1.0]);
        let saved = env.snapshot().unwrap();
        let mut twin = TimeLimit::new(Pendulum::new(PendulumSettings::default()), 5);
        twin.restore(&saved).unwrap();
        for a in [0.5, -1.0, 2.0, 0.0] {
            assert_eq!(env.step(&[a]), twin.step(&[a]));
        }
        assert_eq!(env.reset(None), twin.reset(None));
        assert!(twin.restore(&serde_json::json!({"elapsed": 1})).is_err());
    }

    #[test]
    fn episodes_are_truncated_after_200_steps_never_terminated() {
        let mut env = TimeLimit::new(
            Pendulum::new(PendulumSettings::default()),
            MAX_EPISODE_STEPS,
        );
        env.reset(Some(1));
        for t in 1..=MAX_EPISODE_STEPS {
            let step = env.step(&[0.0]);
            assert!(!step.terminated);
            assert_eq!(step.truncated, t == MAX_EPISODE_STEPS);
        }
    }
}
