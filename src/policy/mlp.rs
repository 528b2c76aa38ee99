//! The Gaussian MLP actor-critic of docs/reference.md section 1 ([`MlpActorCritic`]): an actor of
//! hidden layers (relu, the reference's, or tanh) under a mean head and a spread (a variance head
//! or a learned log standard deviation, see [`Spread`]), a critic of its own hidden layers under
//! a value head, and optional running statistics that normalise the observations both see.

mod shape;
mod summary;

use shape::Role;
pub use shape::{HiddenActivation, MlpShape, Spread, WeightInit};

use super::layers::{named_vars_of, MIN_VARIANCE, SDE_MIN_VARIANCE};
use super::model::{ActorCritic, Basis};
use super::tape::{self, Tape, TapeLayers, Tapes};
use super::tensors::{rows_tensor, values_of};
use crate::nn::{Activation, Dense, RunningMeanStd};
use candle_core::{DType, Device, Result, Tensor, Var};
use rand::Rng;

/// The actor's spread parameters.
#[derive(Debug, Clone)]
enum SpreadParams {
    Head(Dense),
    LogStd(Var),
    /// gSDE's `(latent, action)` log standard deviations of the exploration matrix.
    StateDependent(Var),
}

/// Actor: `obs -> Dense(h, relu or tanh) x layers -> {mean: Dense(A, tanh) * bound,
/// variance: Dense(A, softplus) + 1e-4, or exp(2 log_std)}`.
#[derive(Debug, Clone)]
pub struct MlpActor {
    hidden: Vec<Dense>,
    mean: Dense,
    spread: SpreadParams,
    action_bound: f64,
}

/// Critic: `obs -> Dense(h, relu or tanh) x layers -> Dense(1, linear)`.
#[derive(Debug, Clone)]
pub struct MlpCritic {
    hidden: Vec<Dense>,
    value: Dense,
}

/// The actor and the critic of docs/reference.md section 1 (they share no weights), and optionally the
/// running statistics that normalise observations before either sees them.
#[derive(Debug, Clone)]
pub struct MlpActorCritic {
    /// The policy network.
    pub actor: MlpActor,
    /// The value network.
    pub critic: MlpCritic,
    /// Observation statistics; when present, every observation given to this model is
    /// normalised with them (and clipped to `observation_clip`). Learners update them.
    pub observation_normalizer: Option<RunningMeanStd>,
    /// Bound of normalised observations.
    pub observation_clip: f64,
    /// Whether the book's update and acting run on the [`Tape`]'s kernels outside candle's
    /// graph where the layers allow (the default); both ways give the same numbers, which
    /// tests and benchmarks compare.
    pub use_tape: bool,
    shape: MlpShape,
}

/// `x` through the `layers` in turn.
fn through(layers: &[Dense], x: &Tensor) -> Result<Tensor> {
    layers.iter().try_fold(x.clone(), |h, l| l.forward(&h))
}

impl MlpActor {
    /// Mean and variance, each `(batch, action_size)`, for a batch of (prepared) observations.
    pub fn forward(&self, observations: &Tensor) -> Result<(Tensor, Tensor)> {
        let (mean, variance, _) = self.forward_with_features(observations)?;
        Ok((mean, variance))
    }

    /// [`forward`](Self::forward), and the last hidden layer's features `(batch, latent)`.
    fn forward_with_features(&self, observations: &Tensor) -> Result<(Tensor, Tensor, Tensor)> {
        let h = through(&self.hidden, observations)?;
        let mean = self.mean.forward_scaled(&h, self.mean_scale(), 0.0)?;
        let variance = match &self.spread {
            SpreadParams::Head(head) => head.forward_scaled(&h, 1.0, MIN_VARIANCE)?,
            SpreadParams::LogStd(log_std) => log_std
                .as_tensor()
                .affine(2.0, 0.0)?
                .exp()?
                .broadcast_as(mean.shape())?,
            SpreadParams::StateDependent(log_std) => {
                let variances = log_std.as_tensor().affine(2.0, 0.0)?.exp()?;
                h.detach()
                    .sqr()?
                    .matmul(&variances)?
                    .affine(1.0, SDE_MIN_VARIANCE)?
            }
        };
        Ok((mean, variance, h))
    }

    /// The factor on the mean head's activation: the action bound where it is tanh.
    pub fn mean_scale(&self) -> f64 {
        match self.mean.activation {
            Activation::Tanh => self.action_bound,
            _ => 1.0,
        }
    }

    /// Mean, variance and, for [`Spread::StateDependent`], the exploration basis: the features
    /// `(batch, latent)` and the standard deviations `(latent, action_size)` of the
    /// exploration matrix's entries; one pass through the hidden layers.
    fn forward_with_basis(&self, observations: &Tensor) -> Result<(Tensor, Tensor, Basis)> {
        let (mean, variance, h) = self.forward_with_features(observations)?;
        let basis = match &self.spread {
            SpreadParams::StateDependent(log_std) => Some((h, log_std.as_tensor().exp()?)),
            _ => None,
        };
        Ok((mean, variance, basis))
    }

    /// The hidden layers, input first.
    pub fn hidden_layers(&self) -> &[Dense] {
        &self.hidden
    }

    /// The mean head: the Gaussian's mean is its output times [`mean_scale`](Self::mean_scale).
    pub fn mean_layer(&self) -> &Dense {
        &self.mean
    }

    /// The dense layers, input first.
    pub fn layers(&self) -> Vec<&Dense> {
        let mut layers: Vec<&Dense> = self.hidden.iter().collect();
        layers.push(&self.mean);
        if let SpreadParams::Head(head) = &self.spread {
            layers.push(head);
        }
        layers
    }

    /// Every variable with its checkpoint name.
    fn named_vars(&self) -> Vec<(String, Var)> {
        let mut vars = named_vars_of(&self.layers());
        match &self.spread {
            SpreadParams::LogStd(log_std) => vars.push(("actor.log_std".into(), log_std.clone())),
            SpreadParams::StateDependent(log_std) => {
                vars.push(("actor.sde_log_std".into(), log_std.clone()))
            }
            SpreadParams::Head(_) => {}
        }
        vars
    }
}

impl MlpCritic {
    /// State values `(batch, 1)` for a batch of (prepared) observations.
    pub fn forward(&self, observations: &Tensor) -> Result<Tensor> {
        self.value.forward(&through(&self.hidden, observations)?)
    }

    /// The layers, input first.
    pub fn layers(&self) -> Vec<&Dense> {
        self.hidden.iter().chain([&self.value]).collect()
    }
}

/// The hidden layers `{net}.hidden.{i}` of `shape` for its observations; returns them and
/// the width of the last one.
fn hidden_stack(
    net: &str,
    shape: &MlpShape,
    rng: &mut impl Rng,
    dtype: DType,
    device: &Device,
) -> Result<(Vec<Dense>, usize)> {
    let mut width = shape.observation_size;
    let mut layers = Vec::with_capacity(shape.hidden_layers.len());
    for (i, &u) in shape.hidden_layers.iter().enumerate() {
        let name = format!("{net}.hidden.{i}");
        layers.push(shape.weight_init.dense(
            &name,
            (width, u),
            Role::Hidden,
            shape.hidden_activation.activation(),
            rng,
            dtype,
            device,
        )?);
        width = u;
    }
    Ok((layers, width))
}

impl MlpActorCritic {
    /// A freshly initialised actor-critic (`shape.weight_init`), with weights drawn from `rng`.
    pub fn new(shape: MlpShape, rng: &mut impl Rng, dtype: DType, device: &Device) -> Result<Self> {
        let act = shape.action_size;
        let (actor_hidden, width) = hidden_stack("actor", &shape, rng, dtype, device)?;
        let init = shape.weight_init;
        let mut dense =
            |name: &str, i, o, a| init.dense(name, (i, o), Role::Head, a, rng, dtype, device);
        let mean_activation = if shape.squash_mean {
            Activation::Tanh
        } else {
            Activation::Linear
        };
        let mean = dense("actor.mean", width, act, mean_activation)?;
        if shape.mean_init_scale != 1.0 {
            let scaled = mean.weight.as_tensor().affine(shape.mean_init_scale, 0.0)?;
            mean.weight.set(&scaled)?;
        }
        let spread = match shape.spread {
            Spread::VarianceHead => {
                SpreadParams::Head(dense("actor.variance", width, act, Activation::Softplus)?)
            }
            Spread::LogStd => SpreadParams::LogStd(Var::from_tensor(
                &Tensor::full(shape.log_std_init, act, device)?.to_dtype(dtype)?,
            )?),
            Spread::StateDependent => SpreadParams::StateDependent(Var::from_tensor(
                &Tensor::full(shape.log_std_init, (width, act), device)?.to_dtype(dtype)?,
            )?),
        };
        let actor = MlpActor {
            hidden: actor_hidden,
            mean,
            spread,
            action_bound: shape.action_bound,
        };
        let (critic_hidden, width) = hidden_stack("critic", &shape, rng, dtype, device)?;
        let value = shape.weight_init.dense(
            "critic.value",
            (width, 1),
            Role::Head,
            Activation::Linear,
            rng,
            dtype,
            device,
        )?;
        let critic = MlpCritic {
            hidden: critic_hidden,
            value,
        };
        Ok(Self {
            actor,
            critic,
            observation_normalizer: None,
            observation_clip: 10.0,
            use_tape: true,
            shape,
        })
    }

    /// The layers a [`Tape`] runs through, where it is on and the spread is a variance head.
    pub(crate) fn tape_layers(&self) -> Option<TapeLayers<'_>> {
        let SpreadParams::Head(variance) = &self.actor.spread else {
            return None;
        };
        self.use_tape.then_some(TapeLayers {
            actor_hidden: &self.actor.hidden,
            mean: &self.actor.mean,
            mean_scale: self.actor.mean_scale(),
            variance,
            critic_hidden: &self.critic.hidden,
            value: &self.critic.value,
        })
    }

    /// The shape it was built with.
    pub fn shape(&self) -> &MlpShape {
        &self.shape
    }

    /// Runs every dense layer fused (the default) or composed of candle's own operations (the
    /// reference; see [`Dense::fused`]).
    pub fn set_fused(&mut self, fused: bool) {
        let actor = &mut self.actor;
        let spread_head = match &mut actor.spread {
            SpreadParams::Head(head) => Some(head),
            _ => None,
        };
        let layers = actor
            .hidden
            .iter_mut()
            .chain([&mut actor.mean])
            .chain(spread_head);
        let critic = &mut self.critic;
        for layer in layers
            .chain(critic.hidden.iter_mut())
            .chain([&mut critic.value])
        {
            layer.fused = fused;
        }
    }

    /// The actor's variables (for its optimiser).
    pub fn actor_vars(&self) -> Vec<Var> {
        self.actor_named_vars()
            .into_iter()
            .map(|(_, v)| v)
            .collect()
    }

    /// The critic's variables (for its optimiser).
    pub fn critic_vars(&self) -> Vec<Var> {
        self.critic_named_vars()
            .into_iter()
            .map(|(_, v)| v)
            .collect()
    }

    /// The dtype of the weights.
    pub fn dtype(&self) -> DType {
        self.actor.mean.weight.dtype()
    }

    /// The device of the weights.
    pub fn device(&self) -> &Device {
        self.actor.mean.weight.device()
    }
}

impl ActorCritic for MlpActorCritic {
    fn observation_size(&self) -> usize {
        self.shape.observation_size
    }

    fn action_size(&self) -> usize {
        self.shape.action_size
    }

    fn action_bound(&self) -> f64 {
        self.shape.action_bound
    }

    /// A `(rows, observation_size)` tensor.
    fn input_tensor(&self, normalized: &[f64]) -> Result<Tensor> {
        rows_tensor(
            normalized,
            self.shape.observation_size,
            self.dtype(),
            self.device(),
        )
    }

    fn policy(&self, input: &Tensor) -> Result<(Tensor, Tensor)> {
        self.actor.forward(input)
    }

    fn value(&self, input: &Tensor) -> Result<Tensor> {
        self.critic.forward(input)
    }

    fn policy_value_and_basis(&self, input: &Tensor) -> Result<(Tensor, Tensor, Tensor, Basis)> {
        let (mean, variance, basis) = self.actor.forward_with_basis(input)?;
        Ok((mean, variance, self.critic.forward(input)?, basis))
    }

    fn actor_named_vars(&self) -> Vec<(String, Var)> {
        self.actor.named_vars()
    }

    fn critic_named_vars(&self) -> Vec<(String, Var)> {
        named_vars_of(&self.critic.layers())
    }

    fn shares_weights(&self) -> bool {
        false
    }

    /// On the tape's kernels where it has them (see [`tape::policy`]).
    fn distribution(&self, observation: &[f64]) -> Result<(Vec<f64>, Vec<f64>)> {
        let rows = self.normalized(observation);
        if let Some(layers) = self.tape_layers() {
            if let Some(policy) = tape::policy(layers, &rows)? {
                return Ok(policy);
            }
        }
        let (mean, variance) = self.policy(&self.input_tensor(&rows)?)?;
        Ok((values_of(&mean)?, values_of(&variance)?))
    }

    fn observation_normalizer(&self) -> Option<&RunningMeanStd> {
        self.observation_normalizer.as_ref()
    }

    fn observation_normalizer_mut(&mut self) -> Option<&mut RunningMeanStd> {
        self.observation_normalizer.as_mut()
    }

    /// Normalised (and clipped to `observation_clip`) if this model normalises.
    fn normalized(&self, observations: &[f64]) -> Vec<f64> {
        let mut rows = observations.to_vec();
        if let Some(stats) = &self.observation_normalizer {
            for row in rows.chunks_mut(self.shape.observation_size) {
                stats.normalize(row, self.observation_clip);
            }
        }
        rows
    }

    fn prepare(&self, observations: &[f64]) -> Result<Tensor> {
        match self.observation_normalizer {
            None => self.input_tensor(observations),
            Some(_) => self.input_tensor(&self.normalized(observations)),
        }
    }

    fn deep_copy(&self) -> Result<Self> {
        // `clone` would share the variables' storage.
        let copy_all = |layers: &[Dense]| -> Result<Vec<Dense>> {
            layers.iter().map(Dense::deep_copy).collect()
        };
        let spread = match &self.actor.spread {
            SpreadParams::Head(head) => SpreadParams::Head(head.deep_copy()?),
            SpreadParams::LogStd(v) => {
                SpreadParams::LogStd(Var::from_tensor(&v.as_tensor().copy()?)?)
            }
            SpreadParams::StateDependent(v) => {
                SpreadParams::StateDependent(Var::from_tensor(&v.as_tensor().copy()?)?)
            }
        };
        Ok(Self {
            actor: MlpActor {
                hidden: copy_all(&self.actor.hidden)?,
                mean: self.actor.mean.deep_copy()?,
                spread,
                action_bound: self.actor.action_bound,
            },
            critic: MlpCritic {
                hidden: copy_all(&self.critic.hidden)?,
                value: self.critic.value.deep_copy()?,
            },
            observation_normalizer: self.observation_normalizer.clone(),
            observation_clip: self.observation_clip,
            use_tape: self.use_tape,
            shape: self.shape.clone(),
        })
    }

    fn summary(&self) -> String {
        summary::of(self)
    }
}

impl Tapes for MlpActorCritic {
    /// A tape for the book's networks: fused f32 layers on the CPU, a variance head.
    fn tape(&self, rows: &[f64], actor_rows: usize) -> Result<Option<Tape<'_>>> {
        match self.tape_layers() {
            Some(layers) => Tape::record(layers, rows, actor_rows),
            None => Ok(None),
        }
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
            hidden_layers: vec![30],
            hidden_activation: HiddenActivation::Relu,
            weight_init: WeightInit::HeUniform,
            action_bound: 2.0,
            spread: Spread::VarianceHead,
            log_std_init: 0.0,
            mean_init_scale: 1.0,
            squash_mean: true,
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
    fn torch_default_draws_weights_and_biases_within_one_over_the_root_of_the_inputs() {
        let shape = MlpShape {
            observation_size: 16,
            action_size: 2,
            hidden_layers: vec![64],
            hidden_activation: HiddenActivation::Tanh,
            weight_init: WeightInit::TorchDefault,
            action_bound: 1.0,
            spread: Spread::LogStd,
            log_std_init: 0.0,
            mean_init_scale: 1.0,
            squash_mean: false,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let m = MlpActorCritic::new(shape, &mut rng, DType::F64, &Device::Cpu).unwrap();
        let vars = m
            .actor_named_vars()
            .into_iter()
            .chain(m.critic_named_vars());
        for (name, var) in vars.filter(|(n, _)| !n.ends_with("log_std")) {
            let values: Vec<f64> = var.flatten_all().unwrap().to_vec1().unwrap();
            // Every layer's input count: 16 for the hidden layers, 64 for the heads.
            let inputs = if name.contains("hidden") { 16.0 } else { 64.0 };
            let bound = 1.0 / f64::sqrt(inputs);
            let largest = values.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            assert!(largest < bound, "{name}: {largest} against {bound}");
            // Uniform draws reach near the bound, and biases are drawn too (not zero).
            let near = if values.len() >= 64 { 0.9 } else { 0.3 };
            assert!(largest > near * bound, "{name}: {largest} against {bound}");
        }
    }

    #[test]
    fn orthogonal_layers_have_sb3s_gains_and_zero_biases() {
        let shape = MlpShape {
            observation_size: 17,
            action_size: 6,
            hidden_layers: vec![64, 64],
            hidden_activation: HiddenActivation::Tanh,
            weight_init: WeightInit::Orthogonal,
            action_bound: 1.0,
            spread: Spread::LogStd,
            log_std_init: 0.0,
            mean_init_scale: 0.01,
            squash_mean: false,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let m = MlpActorCritic::new(shape, &mut rng, DType::F64, &Device::Cpu).unwrap();
        let vars = m
            .actor_named_vars()
            .into_iter()
            .chain(m.critic_named_vars());
        let mut weights = 0;
        for (name, var) in vars.filter(|(n, _)| !n.ends_with("log_std")) {
            if var.rank() == 1 {
                let bias: Vec<f64> = var.to_vec1().unwrap();
                assert!(bias.iter().all(|&b| b == 0.0), "{name}");
                continue;
            }
            weights += 1;
            // SB3's gains: sqrt(2) hidden, 1 for the value head, 0.01 for the action head.
            let gain_squared = if name.contains("hidden") {
                2.0
            } else if name.contains("value") {
                1.0
            } else {
                1e-4
            };
            // The shorter side is orthonormal times the gain: its Gram matrix is gain^2 I.
            let w = var.as_tensor();
            let (rows, cols) = w.dims2().unwrap();
            let gram = if rows >= cols {
                w.t().unwrap().matmul(w).unwrap()
            } else {
                w.matmul(&w.t().unwrap()).unwrap()
            };
            let gram: Vec<Vec<f64>> = gram.to_vec2().unwrap();
            for (i, row) in gram.iter().enumerate() {
                for (j, &g) in row.iter().enumerate() {
                    let want = if i == j { gain_squared } else { 0.0 };
                    assert!(
                        (g - want).abs() < 1e-12,
                        "{name} ({i},{j}): {g}, want {want}"
                    );
                }
            }
        }
        // Two hidden layers per network, the mean head and the value head.
        assert_eq!(weights, 6);
    }

    #[test]
    fn tanh_hidden_layers_give_the_value_computed_by_hand() {
        // One tanh layer of 4 under the critic: value = b_v + sum_j w_v[j] tanh(b_j + x . w_j).
        let shape = MlpShape {
            observation_size: 3,
            action_size: 1,
            hidden_layers: vec![4],
            hidden_activation: HiddenActivation::Tanh,
            weight_init: WeightInit::HeUniform,
            action_bound: 1.0,
            spread: Spread::LogStd,
            log_std_init: 0.0,
            mean_init_scale: 1.0,
            squash_mean: false,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let m = MlpActorCritic::new(shape, &mut rng, DType::F64, &Device::Cpu).unwrap();
        let vars = m.critic_named_vars();
        let var = |name: &str| vars.iter().find(|(n, _)| n == name).unwrap().1.clone();
        let weight: Vec<Vec<f64>> = var("critic.hidden.0.weight").to_vec2().unwrap();
        let bias: Vec<f64> = var("critic.hidden.0.bias").to_vec1().unwrap();
        let out: Vec<Vec<f64>> = var("critic.value.weight").to_vec2().unwrap();
        let out_bias: Vec<f64> = var("critic.value.bias").to_vec1().unwrap();
        let obs = [0.5, -1.0, 2.0];
        let expected = out_bias[0]
            + (0..4)
                .map(|j| {
                    let z = bias[j] + (0..3).map(|i| obs[i] * weight[i][j]).sum::<f64>();
                    out[j][0] * z.tanh()
                })
                .sum::<f64>();
        let input = m.prepare(&obs).unwrap();
        let value: Vec<Vec<f64>> = m.value(&input).unwrap().to_vec2().unwrap();
        assert!(
            (value[0][0] - expected).abs() < 1e-12,
            "{value:?} {expected}"
        );
        assert!(m.summary().contains("Dense, tanh"), "{}", m.summary());
    }

    #[test]
    fn log_std_spread_is_state_independent_and_two_layers_stack() {
        let shape = MlpShape {
            observation_size: 3,
            action_size: 2,
            hidden_layers: vec![16, 8],
            hidden_activation: HiddenActivation::Relu,
            weight_init: WeightInit::HeUniform,
            action_bound: 1.0,
            spread: Spread::LogStd,
            log_std_init: -0.5,
            mean_init_scale: 0.01,
            squash_mean: true,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let m = MlpActorCritic::new(shape, &mut rng, DType::F64, &Device::Cpu).unwrap();
        let (_, v1) = m.distribution(&[1.0, 0.0, 2.0]).unwrap();
        let (_, v2) = m.distribution(&[0.0, 1.0, -5.0]).unwrap();
        assert_eq!(v1, v2);
        assert!((v1[0] - (-1.0f64).exp()).abs() < 1e-12);
        let names: Vec<String> = m.named_vars().into_iter().map(|(n, _)| n).collect();
        assert!(names.contains(&"actor.hidden.1.weight".to_string()));
        assert!(names.contains(&"actor.log_std".to_string()));
        // actor: 3*16+16 + 16*8+8 + 8*2+2 + 2
        let count: usize = m.actor_vars().iter().map(|v| v.elem_count()).sum();
        assert_eq!(count, 64 + 136 + 18 + 2);
    }

    #[test]
    fn state_dependent_variance_is_the_squared_features_times_the_matrix_variances() {
        let shape = MlpShape {
            observation_size: 3,
            action_size: 2,
            hidden_layers: vec![4],
            hidden_activation: HiddenActivation::Relu,
            weight_init: WeightInit::HeUniform,
            action_bound: 2.0,
            spread: Spread::StateDependent,
            log_std_init: -1.0,
            mean_init_scale: 1.0,
            squash_mean: true,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let m = MlpActorCritic::new(shape, &mut rng, DType::F64, &Device::Cpu).unwrap();
        let var = |name: &str| {
            let vars = m.named_vars();
            vars.into_iter().find(|(n, _)| n == name).unwrap().1
        };
        let log_std: [[f64; 2]; 4] = [[-1.0, 0.0], [0.5, -2.0], [0.0, 0.25], [-0.5, 1.0]];
        let matrix = Tensor::new(&log_std, &Device::Cpu).unwrap();
        var("actor.sde_log_std").set(&matrix).unwrap();
        let weight: Vec<Vec<f64>> = var("actor.hidden.0.weight").to_vec2().unwrap();
        let bias: Vec<f64> = var("actor.hidden.0.bias").to_vec1().unwrap();
        let mut variances = vec![];
        for obs in [[0.5, -1.0, 2.0], [-0.3, 0.8, -1.5]] {
            // The relu features by hand, then sum_j h_j^2 exp(2 log_std[j][a]) + 1e-6.
            let h: Vec<f64> = (0..4)
                .map(|j| (bias[j] + (0..3).map(|i| obs[i] * weight[i][j]).sum::<f64>()).max(0.0))
                .collect();
            let (_, variance) = m.distribution(&obs).unwrap();
            for a in 0..2 {
                let expected: f64 = (0..4)
                    .map(|j| h[j] * h[j] * (2.0 * log_std[j][a]).exp())
                    .sum::<f64>()
                    + SDE_MIN_VARIANCE;
                assert!((variance[a] - expected).abs() < 1e-12, "{variance:?}");
            }
            variances.push(variance);
        }
        assert_ne!(variances[0], variances[1]);
        // The features enter the variance without gradient: only the matrix gets one.
        let input = m.prepare(&[0.5, -1.0, 2.0]).unwrap();
        let (_, variance) = m.policy(&input).unwrap();
        let grads = variance.sum_all().unwrap().backward().unwrap();
        assert!(grads.get(&var("actor.sde_log_std")).is_some());
        assert!(grads.get(&var("actor.hidden.0.weight")).is_none());
    }

    #[test]
    fn normalised_observations_are_centred_and_clipped() {
        let mut m = model(0);
        let mut stats = RunningMeanStd::new(3);
        stats.update(&[0.0, 0.0, 1.0, 2.0, 2.0, 3.0]);
        m.observation_normalizer = Some(stats);
        let t = m.prepare(&[1.0, 1.0, 2.0, 1e6, 1.0, 2.0]).unwrap();
        let rows: Vec<Vec<f32>> = t.to_vec2().unwrap();
        assert!(rows[0].iter().all(|x| x.abs() < 1e-3));
        assert_eq!(rows[1][0], 10.0);
    }

    #[test]
    fn a_deep_copy_is_independent_and_copy_from_brings_it_back() {
        let original = model(0);
        let mut copy = original.deep_copy().unwrap();
        let first = |m: &MlpActorCritic| {
            m.actor_vars()[0]
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap()
        };
        let before = first(&original);
        copy.actor_vars()[0]
            .set(&copy.actor_vars()[0].as_tensor().affine(0.0, 1.0).unwrap())
            .unwrap();
        assert_eq!(first(&original), before);
        assert!(first(&copy).iter().all(|x| *x == 1.0));
        copy.copy_from(&original).unwrap();
        assert_eq!(first(&copy), before);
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
