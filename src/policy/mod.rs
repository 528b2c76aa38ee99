//! The Gaussian actor-critic: an actor that maps an observation to a normal distribution over
//! each action coordinate, and a critic that maps it to a state value.
//!
//! Following the reference, the actor's second head outputs a *variance* (the reference calls
//! it sigma), and everything below (sampling, log-density, entropy) uses it as a variance.

pub mod gaussian;

pub use gaussian::{actor_loss, critic_loss, entropy, log_density, LogDensity};

use crate::nn::{summary, Activation, Dense, SummaryRow};
use candle_core::{DType, Device, Result, Tensor, Var};
use rand::Rng;
use rand_distr::StandardNormal;

/// Added to the softplus output so the variance never reaches zero.
pub const MIN_VARIANCE: f64 = 1e-4;

/// The shape of an [`MlpActorCritic`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MlpShape {
    /// Length of an observation.
    pub observation_size: usize,
    /// Number of action coordinates.
    pub action_size: usize,
    /// Units of the single hidden layer of the actor and of the critic.
    pub hidden_units: usize,
    /// Actions lie in `[-action_bound, action_bound]`; the mean is `tanh(...) * action_bound`.
    pub action_bound: f64,
}

/// Actor: `obs -> Dense(hidden, relu) -> {mean: Dense(A, tanh) * bound,
/// variance: Dense(A, softplus) + 1e-4}`.
#[derive(Debug, Clone)]
pub struct MlpActor {
    hidden: Dense,
    mean: Dense,
    variance: Dense,
    action_bound: f64,
}

/// Critic: `obs -> Dense(hidden, relu) -> Dense(1, linear)`.
#[derive(Debug, Clone)]
pub struct MlpCritic {
    hidden: Dense,
    value: Dense,
}

/// The actor and the critic of SPEC.md section 1; they share no weights.
#[derive(Debug, Clone)]
pub struct MlpActorCritic {
    /// The policy network.
    pub actor: MlpActor,
    /// The value network.
    pub critic: MlpCritic,
    shape: MlpShape,
}

impl MlpActor {
    /// Mean and variance, each `(batch, action_size)`, for a batch of observations.
    pub fn forward(&self, observations: &Tensor) -> Result<(Tensor, Tensor)> {
        let h = self.hidden.forward(observations)?;
        let mean = self.mean.forward(&h)?.affine(self.action_bound, 0.0)?;
        let variance = self.variance.forward(&h)?.affine(1.0, MIN_VARIANCE)?;
        Ok((mean, variance))
    }

    /// The layers, input first.
    pub fn layers(&self) -> [&Dense; 3] {
        [&self.hidden, &self.mean, &self.variance]
    }
}

impl MlpCritic {
    /// State values `(batch, 1)` for a batch of observations.
    pub fn forward(&self, observations: &Tensor) -> Result<Tensor> {
        self.value.forward(&self.hidden.forward(observations)?)
    }

    /// The layers, input first.
    pub fn layers(&self) -> [&Dense; 2] {
        [&self.hidden, &self.value]
    }
}

fn vars_of(layers: &[&Dense]) -> Vec<Var> {
    layers
        .iter()
        .flat_map(|l| l.vars().map(Var::clone))
        .collect()
}

impl MlpActorCritic {
    /// A freshly initialised (he_uniform) actor-critic, with weights drawn from `rng`.
    pub fn new(shape: MlpShape, rng: &mut impl Rng, dtype: DType, device: &Device) -> Result<Self> {
        let MlpShape {
            observation_size: obs,
            action_size: act,
            hidden_units: hid,
            action_bound,
        } = shape;
        let mut dense = |name: &str, i, o, a| Dense::he_uniform(name, i, o, a, rng, dtype, device);
        let actor = MlpActor {
            hidden: dense("actor.hidden", obs, hid, Activation::Relu)?,
            mean: dense("actor.mean", hid, act, Activation::Tanh)?,
            variance: dense("actor.variance", hid, act, Activation::Softplus)?,
            action_bound,
        };
        let critic = MlpCritic {
            hidden: dense("critic.hidden", obs, hid, Activation::Relu)?,
            value: dense("critic.value", hid, 1, Activation::Linear)?,
        };
        Ok(Self {
            actor,
            critic,
            shape,
        })
    }

    /// The shape it was built with.
    pub fn shape(&self) -> MlpShape {
        self.shape
    }

    /// The actor's variables (for its optimiser).
    pub fn actor_vars(&self) -> Vec<Var> {
        vars_of(&self.actor.layers())
    }

    /// The critic's variables (for its optimiser).
    pub fn critic_vars(&self) -> Vec<Var> {
        vars_of(&self.critic.layers())
    }

    /// Every variable with its checkpoint name, e.g. `actor.hidden.weight`.
    pub fn named_vars(&self) -> Vec<(String, Var)> {
        let layers = self.actor.layers().into_iter().chain(self.critic.layers());
        layers
            .flat_map(|l| {
                [
                    (format!("{}.weight", l.name), l.weight.clone()),
                    (format!("{}.bias", l.name), l.bias.clone()),
                ]
            })
            .collect()
    }

    /// The dtype of the weights.
    pub fn dtype(&self) -> DType {
        self.actor.hidden.weight.dtype()
    }

    /// The device of the weights.
    pub fn device(&self) -> &Device {
        self.actor.hidden.weight.device()
    }

    /// A batch-of-one tensor holding `observation`.
    pub fn observation_tensor(&self, observation: &[f64]) -> Result<Tensor> {
        Tensor::from_slice(observation, (1, observation.len()), self.device())?
            .to_dtype(self.dtype())
    }

    /// Mean and variance of the policy at one observation.
    pub fn distribution(&self, observation: &[f64]) -> Result<(Vec<f64>, Vec<f64>)> {
        let (mean, variance) = self.actor.forward(&self.observation_tensor(observation)?)?;
        let to_vec = |t: Tensor| -> Result<Vec<f64>> {
            t.to_dtype(DType::F64)?.flatten_all()?.to_vec1::<f64>()
        };
        Ok((to_vec(mean)?, to_vec(variance)?))
    }

    /// A stochastic action for one observation: the raw sample
    /// `mean + sqrt(variance) * eps` with `eps ~ N(0, 1)` drawn from `rng`, and the same sample
    /// clipped to `[-bound, bound]`.
    pub fn sample(&self, observation: &[f64], rng: &mut impl Rng) -> Result<(Vec<f64>, Vec<f64>)> {
        let (mean, variance) = self.distribution(observation)?;
        let raw: Vec<f64> = mean
            .iter()
            .zip(&variance)
            .map(|(m, v)| m + v.sqrt() * rng.sample::<f64, _>(StandardNormal))
            .collect();
        let clipped = self.clip(&raw);
        Ok((raw, clipped))
    }

    /// An action for one observation: the mean (clipped) when `deterministic`, otherwise a
    /// clipped sample drawn with `rng`.
    pub fn act(
        &self,
        observation: &[f64],
        deterministic: bool,
        rng: &mut impl Rng,
    ) -> Result<Vec<f64>> {
        if deterministic {
            let (mean, _) = self.distribution(observation)?;
            Ok(self.clip(&mean))
        } else {
            Ok(self.sample(observation, rng)?.1)
        }
    }

    fn clip(&self, action: &[f64]) -> Vec<f64> {
        let bound = self.shape.action_bound;
        action.iter().map(|a| a.clamp(-bound, bound)).collect()
    }

    /// Keras-style summaries of the actor and the critic.
    pub fn summary(&self) -> String {
        let row = |d: &Dense, note: &str| SummaryRow {
            layer: format!("{} (Dense, {}{note})", d.name, d.activation.name()),
            output_shape: format!("(batch, {})", d.outputs()),
            parameters: d.parameter_count(),
        };
        let input = SummaryRow {
            layer: "input".into(),
            output_shape: format!("(batch, {})", self.shape.observation_size),
            parameters: 0,
        };
        let actor = [
            input.clone(),
            row(&self.actor.hidden, ""),
            row(
                &self.actor.mean,
                &format!(", x {}", self.shape.action_bound),
            ),
            row(&self.actor.variance, &format!(", + {MIN_VARIANCE:e}")),
        ];
        let critic = [
            input,
            row(&self.critic.hidden, ""),
            row(&self.critic.value, ""),
        ];
        format!(
            "{}\n{}",
            summary("actor", &actor),
            summary("critic", &critic)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn model(seed: u64) -> MlpActorCritic {
        let shape = MlpShape {
            observation_size: 3,
            action_size: 1,
            hidden_units: 30,
            action_bound: 2.0,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        MlpActorCritic::new(shape, &mut rng, DType::F32, &Device::Cpu).unwrap()
    }

    #[test]
    fn parameter_counts_match_the_reference_architecture() {
        let m = model(0);
        let count = |vars: Vec<Var>| vars.iter().map(|v| v.elem_count()).sum::<usize>();
        // actor: 3*30+30 + 30+1 + 30+1; critic: 3*30+30 + 30+1
        assert_eq!(count(m.actor_vars()), 182);
        assert_eq!(count(m.critic_vars()), 151);
        let text = m.summary();
        assert!(text.contains("Total params: 182") && text.contains("Total params: 151"));
    }

    #[test]
    fn mean_is_bounded_and_variance_is_above_the_floor() {
        let m = model(3);
        for obs in [[1.0, 0.0, 8.0], [-1.0, 0.0, -8.0], [0.0, 1.0, 100.0]] {
            let (mean, var) = m.distribution(&obs).unwrap();
            assert!(mean[0].abs() <= 2.0);
            assert!(var[0] >= MIN_VARIANCE * 0.999);
        }
    }

    #[test]
    fn acting_is_seeded_clipped_and_deterministic_on_request() {
        let m = model(5);
        let obs = [0.3, -0.9, 1.5];
        let mut a = ChaCha8Rng::seed_from_u64(9);
        let mut b = ChaCha8Rng::seed_from_u64(9);
        for _ in 0..20 {
            let x = m.act(&obs, false, &mut a).unwrap();
            assert_eq!(x, m.act(&obs, false, &mut b).unwrap());
            assert!(x[0].abs() <= 2.0);
        }
        let (mean, _) = m.distribution(&obs).unwrap();
        assert_eq!(m.act(&obs, true, &mut a).unwrap(), mean);
        let (raw, clipped) = m.sample(&obs, &mut a).unwrap();
        assert_eq!(clipped[0], raw[0].clamp(-2.0, 2.0));
        let weights = |seed| model(seed).actor_vars()[0].to_vec2::<f32>().unwrap();
        assert_eq!(weights(1), weights(1));
        assert_ne!(weights(1), weights(2));
    }
}
