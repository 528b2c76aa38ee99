//! The trading agent of docs/reference.md section 3: a shared LSTM trunk under a Gaussian actor head and
//! a critic head.
//!
//! ```text
//! returns (batch, lookback, N) -> [with day features: (batch, lookback, F)]
//!   -> LSTM(120, every step) -> LSTM(100, last step) -> features
//! features -> Dense(100, relu) -> { mean: Dense(A, tanh), variance: Dense(A, softplus) + 1e-4 }
//! features -> Dense(30, relu) -> value: Dense(1, linear)
//! ```
//!
//! The book's agent reads each day's `N` returns and has `A = N` action coordinates; an agent
//! may also compute features of each day from its window ([`crate::market::features`]: the
//! trunk then reads wider rows) and have one action coordinate more, the share it invests
//! ([`crate::market::trading::exposure_share`]). The mean is not scaled (the action bound is
//! 1). The relu layers are he_uniform, as docs/reference.md says; the output layers, for which
//! it names no initialiser, take Keras's default, glorot_uniform. Both heads read the trunk's
//! features, so both losses shape the LSTM layers (see [`ActorCritic`] for which optimiser
//! updates them).

use super::layers::{named_vars_of, MIN_VARIANCE};
use super::model::ActorCritic;
use super::tape::{Heads, LstmTape, LstmTapeLayers, Tapes};
use super::tensors::{rows_tensor, values_of};
use crate::market::features::{self, Feature};
use crate::nn::{summary, Activation, Dense, Lstm, LstmOutput, SummaryRow};
use candle_core::{DType, Device, Result, Tensor, Var};
use rand::Rng;

/// The shape of an [`LstmActorCritic`].
#[derive(Debug, Clone, PartialEq)]
pub struct LstmShape {
    /// Stocks: the returns of each observed day, and the allocation's action coordinates.
    pub stocks: usize,
    /// Days in one observation.
    pub lookback: usize,
    /// Units of each LSTM layer of the trunk, input side first; every layer but the last
    /// passes on its whole output sequence, the last only its final output (the book:
    /// `[120, 100]`).
    pub lstm_units: Vec<usize>,
    /// Units of the actor's relu layer (the book: 100).
    pub actor_hidden: usize,
    /// Units of the critic's relu layer (the book: 30).
    pub critic_hidden: usize,
    /// Factor on the he_uniform initial weights of the mean head (1: the book).
    pub mean_init_scale: f64,
    /// The variance the policy starts with: the variance head's biases are set so that
    /// `softplus(bias) + 1e-4` is this (none: zero biases, the book's, a variance of about
    /// 0.69).
    pub initial_variance: Option<f64>,
    /// Factor on the returns before the trunk sees them (1: the book, whose daily returns of
    /// about 0.01 barely move the LSTM's gates); it multiplies the features too.
    pub input_scale: f64,
    /// Features of each day computed from the window, beside its returns (none: the book).
    pub features: Vec<Feature>,
    /// Whether the action has one coordinate more than the stocks: the share invested.
    pub exposure_action: bool,
}

impl LstmShape {
    /// The numbers of each day the trunk reads: the returns, then the features.
    pub fn inputs_per_day(&self) -> usize {
        features::row_width(self.stocks, &self.features)
    }

    /// The action's coordinates: one per stock, and one for the exposure if there is one.
    pub fn actions(&self) -> usize {
        self.stocks + usize::from(self.exposure_action)
    }

    /// What the trunk reads for `observations` (whole windows of returns, one after the
    /// other): each day's row of [`inputs_per_day`](Self::inputs_per_day) numbers, times
    /// `input_scale`. Without features these are the observations themselves, scaled.
    pub fn trunk_input(&self, observations: &[f64]) -> Vec<f64> {
        let scale = self.input_scale;
        let mut rows = if self.features.is_empty() {
            observations.to_vec()
        } else {
            let window = self.lookback * self.stocks;
            let mut rows =
                Vec::with_capacity(observations.len() / self.stocks * self.inputs_per_day());
            for observation in observations.chunks(window) {
                features::append_rows(observation, self.stocks, &self.features, &mut rows);
            }
            rows
        };
        if scale != 1.0 {
            rows.iter_mut().for_each(|x| *x *= scale);
        }
        rows
    }
}

/// The LSTM actor-critic; see the [module documentation](self).
#[derive(Debug, Clone)]
pub struct LstmActorCritic {
    trunk: Vec<Lstm>,
    actor_hidden: Dense,
    mean: Dense,
    variance: Dense,
    critic_hidden: Dense,
    value: Dense,
    shape: LstmShape,
    /// Whether the book's update and acting run on the [`LstmTape`]'s kernels outside
    /// candle's graph where the layers allow (the default); both ways give the same numbers,
    /// which tests and benchmarks compare.
    pub use_tape: bool,
}

impl LstmActorCritic {
    /// A freshly initialised model: the LSTM layers as Keras initialises them, the relu layers
    /// he_uniform and the output layers glorot_uniform, all drawn from `rng` in the order of
    /// the layers.
    pub fn new(
        shape: LstmShape,
        rng: &mut impl Rng,
        dtype: DType,
        device: &Device,
    ) -> Result<Self> {
        if shape.stocks == 0 || shape.lookback == 0 || shape.lstm_units.is_empty() {
            return Err(candle_core::Error::Msg(format!(
                "lstm actor-critic: needs stocks, days and at least one LSTM layer, got {} stocks, {} days and lstm_units = {:?}",
                shape.stocks, shape.lookback, shape.lstm_units
            )));
        }
        let mut trunk = Vec::with_capacity(shape.lstm_units.len());
        let mut width = shape.inputs_per_day();
        for (i, &units) in shape.lstm_units.iter().enumerate() {
            let name = format!("trunk.lstm.{i}");
            trunk.push(Lstm::keras_init(&name, width, units, rng, dtype, device)?);
            width = units;
        }
        // The relu layers he_uniform, the output layers glorot_uniform.
        let mut dense = |name: &str, i, o, a| match a {
            Activation::Relu => Dense::he_uniform(name, i, o, a, rng, dtype, device),
            _ => Dense::glorot_uniform(name, i, o, a, rng, dtype, device),
        };
        let actor_hidden = dense(
            "actor.hidden.0",
            width,
            shape.actor_hidden,
            Activation::Relu,
        )?;
        let mean = dense(
            "actor.mean",
            shape.actor_hidden,
            shape.actions(),
            Activation::Tanh,
        )?;
        if shape.mean_init_scale != 1.0 {
            let scaled = mean.weight.as_tensor().affine(shape.mean_init_scale, 0.0)?;
            mean.weight.set(&scaled)?;
        }
        let variance = dense(
            "actor.variance",
            shape.actor_hidden,
            shape.actions(),
            Activation::Softplus,
        )?;
        if let Some(v) = shape.initial_variance {
            // The inverse of softplus: softplus(b) = v - 1e-4 for b = ln(exp(v - 1e-4) - 1).
            let bias = (v - MIN_VARIANCE).exp_m1().ln();
            let biases = Tensor::full(bias, shape.actions(), device)?.to_dtype(dtype)?;
            variance.bias.set(&biases)?;
        }
        let critic_hidden = dense(
            "critic.hidden.0",
            width,
            shape.critic_hidden,
            Activation::Relu,
        )?;
        let value = dense("critic.value", shape.critic_hidden, 1, Activation::Linear)?;
        Ok(Self {
            trunk,
            actor_hidden,
            mean,
            variance,
            critic_hidden,
            value,
            shape,
            use_tape: true,
        })
    }

    /// The shape it was built with.
    pub fn shape(&self) -> &LstmShape {
        &self.shape
    }

    /// The trunk's LSTM layers, input side first.
    pub fn trunk_layers(&self) -> &[Lstm] {
        &self.trunk
    }

    /// The actor head's dense layers: the relu layer, then the mean and the variance layers
    /// (both of which read it).
    pub fn actor_head(&self) -> [&Dense; 3] {
        [&self.actor_hidden, &self.mean, &self.variance]
    }

    /// The critic head's dense layers: the relu layer, then the value layer.
    pub fn critic_head(&self) -> [&Dense; 2] {
        [&self.critic_hidden, &self.value]
    }

    /// Runs the heads' dense layers fused (the default) or composed of candle's own operations
    /// (the reference; see [`Dense::fused`]). The LSTM layers are always fused.
    pub fn set_fused(&mut self, fused: bool) {
        for layer in [
            &mut self.actor_hidden,
            &mut self.mean,
            &mut self.variance,
            &mut self.critic_hidden,
            &mut self.value,
        ] {
            layer.fused = fused;
        }
    }

    /// The layers for an [`LstmTape`], unless [`use_tape`](Self::use_tape) is off.
    pub fn tape_layers(&self) -> Option<LstmTapeLayers<'_>> {
        self.use_tape.then_some(LstmTapeLayers {
            trunk: &self.trunk,
            actor_hidden: &self.actor_hidden,
            mean: &self.mean,
            variance: &self.variance,
            critic_hidden: &self.critic_hidden,
            value: &self.value,
            shape: &self.shape,
        })
    }

    /// The trunk's features `(batch, last units)` for an input `(batch, lookback, inputs per
    /// day)`.
    fn features(&self, input: &Tensor) -> Result<Tensor> {
        let last = self.trunk.len() - 1;
        let mut h = input.clone();
        for (i, layer) in self.trunk.iter().enumerate() {
            let output = if i == last {
                LstmOutput::Last
            } else {
                LstmOutput::Sequence
            };
            h = layer.forward(&h, output)?;
        }
        Ok(h)
    }

    fn heads_policy(&self, features: &Tensor) -> Result<(Tensor, Tensor)> {
        let h = self.actor_hidden.forward(features)?;
        let mean = self.mean.forward(&h)?;
        let variance = self.variance.forward_scaled(&h, 1.0, MIN_VARIANCE)?;
        Ok((mean, variance))
    }

    fn head_value(&self, features: &Tensor) -> Result<Tensor> {
        self.value.forward(&self.critic_hidden.forward(features)?)
    }

    fn dtype(&self) -> DType {
        self.mean.weight.dtype()
    }
}

impl ActorCritic for LstmActorCritic {
    fn observation_size(&self) -> usize {
        self.shape.lookback * self.shape.stocks
    }

    fn action_size(&self) -> usize {
        self.shape.actions()
    }

    fn action_bound(&self) -> f64 {
        1.0
    }

    /// A `(batch, lookback, inputs per day)` tensor of what the trunk reads for the
    /// observations (each `lookback` days of returns, row-major, oldest first): see
    /// [`LstmShape::trunk_input`].
    fn input_tensor(&self, normalized: &[f64]) -> Result<Tensor> {
        let (days, width) = (self.shape.lookback, self.shape.inputs_per_day());
        let window = days * self.shape.stocks;
        if normalized.is_empty() || !normalized.len().is_multiple_of(window) {
            return Err(candle_core::Error::Msg(format!(
                "lstm actor-critic: {} values are not whole observations of {window}",
                normalized.len()
            )));
        }
        let values = self.shape.trunk_input(normalized);
        let device = self.mean.weight.device();
        let rows = rows_tensor(&values, days * width, self.dtype(), device)?;
        rows.reshape((rows.dim(0)?, days, width))
    }

    fn policy(&self, input: &Tensor) -> Result<(Tensor, Tensor)> {
        self.heads_policy(&self.features(input)?)
    }

    fn value(&self, input: &Tensor) -> Result<Tensor> {
        self.head_value(&self.features(input)?)
    }

    fn policy_and_value(&self, input: &Tensor) -> Result<(Tensor, Tensor, Tensor)> {
        let features = self.features(input)?;
        let (mean, variance) = self.heads_policy(&features)?;
        Ok((mean, variance, self.head_value(&features)?))
    }

    /// On the tape's kernels where the model has a tape (the graph's numbers to the bit).
    fn distribution(&self, observation: &[f64]) -> Result<(Vec<f64>, Vec<f64>)> {
        let Some(tape) = self.lstm_tape(observation, Heads::Actor)? else {
            let (mean, variance) = self.policy(&self.prepare(observation)?)?;
            return Ok((values_of(&mean)?, values_of(&variance)?));
        };
        let f64s = |xs: &[f32]| xs.iter().map(|&x| f64::from(x)).collect();
        Ok((f64s(tape.mean()), f64s(tape.variance())))
    }

    fn trunk_named_vars(&self) -> Vec<(String, Var)> {
        self.trunk.iter().flat_map(Lstm::named_vars).collect()
    }

    fn actor_named_vars(&self) -> Vec<(String, Var)> {
        named_vars_of(&[&self.actor_hidden, &self.mean, &self.variance])
    }

    fn critic_named_vars(&self) -> Vec<(String, Var)> {
        named_vars_of(&[&self.critic_hidden, &self.value])
    }

    fn deep_copy(&self) -> Result<Self> {
        Ok(Self {
            trunk: self
                .trunk
                .iter()
                .map(Lstm::deep_copy)
                .collect::<Result<_>>()?,
            actor_hidden: self.actor_hidden.deep_copy()?,
            mean: self.mean.deep_copy()?,
            variance: self.variance.deep_copy()?,
            critic_hidden: self.critic_hidden.deep_copy()?,
            value: self.value.deep_copy()?,
            shape: self.shape.clone(),
            use_tape: self.use_tape,
        })
    }

    fn summary(&self) -> String {
        let names: Vec<&str> = self.shape.features.iter().map(|f| f.name()).collect();
        let read = match names.is_empty() {
            true => "returns".to_string(),
            false => format!("returns, {}", names.join(", ")),
        };
        let mut trunk = vec![SummaryRow {
            layer: format!("input ({read} x {})", self.shape.input_scale),
            output_shape: format!(
                "(batch, {}, {})",
                self.shape.lookback,
                self.shape.inputs_per_day()
            ),
            parameters: 0,
        }];
        let last = self.trunk.len() - 1;
        for (i, layer) in self.trunk.iter().enumerate() {
            trunk.push(SummaryRow {
                layer: format!("{} (LSTM)", layer.name),
                output_shape: if i == last {
                    format!("(batch, {})", layer.units())
                } else {
                    format!("(batch, {}, {})", self.shape.lookback, layer.units())
                },
                parameters: layer.parameter_count(),
            });
        }
        let row = |d: &Dense, note: &str| SummaryRow {
            layer: format!("{} (Dense, {}{note})", d.name, d.activation.name()),
            output_shape: format!("(batch, {})", d.outputs()),
            parameters: d.parameter_count(),
        };
        let actor = [
            row(&self.actor_hidden, ""),
            row(&self.mean, ""),
            row(&self.variance, &format!(", + {MIN_VARIANCE:e}")),
        ];
        let critic = [row(&self.critic_hidden, ""), row(&self.value, "")];
        format!(
            "{}\n{}\n{}",
            summary("shared trunk", &trunk),
            summary("actor head", &actor),
            summary("critic head", &critic)
        )
    }
}

impl Tapes for LstmActorCritic {
    fn lstm_tape(&self, rows: &[f64], heads: Heads) -> Result<Option<LstmTape<'_>>> {
        match self.tape_layers() {
            Some(layers) => LstmTape::record(layers, rows, heads),
            None => Ok(None),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn book(stocks: usize) -> LstmShape {
        LstmShape {
            stocks,
            lookback: 100,
            lstm_units: vec![120, 100],
            actor_hidden: 100,
            critic_hidden: 30,
            mean_init_scale: 1.0,
            initial_variance: None,
            input_scale: 1.0,
            features: Vec::new(),
            exposure_action: false,
        }
    }

    fn model(shape: LstmShape, seed: u64) -> LstmActorCritic {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        LstmActorCritic::new(shape, &mut rng, DType::F32, &Device::Cpu).unwrap()
    }

    fn count(vars: Vec<(String, Var)>) -> usize {
        vars.iter().map(|(_, v)| v.elem_count()).sum()
    }

    #[test]
    fn parameter_counts_match_the_reference_architecture() {
        let m = model(book(20), 0);
        // LSTM(120) on 20 inputs: 4*120*(20+120+1); LSTM(100) on 120: 4*100*(120+100+1).
        assert_eq!(count(m.trunk_named_vars()), 67_680 + 88_400);
        // Dense(100) on 100, mean and variance Dense(20) on 100.
        assert_eq!(count(m.actor_named_vars()), 10_100 + 2 * 2_020);
        // Dense(30) on 100, value Dense(1) on 30.
        assert_eq!(count(m.critic_named_vars()), 3_030 + 31);
        assert!(m.shares_weights());
        let text = m.summary();
        assert!(text.contains("trunk.lstm.1 (LSTM)"), "{text}");
        assert!(text.contains("Total params: 156080"), "{text}");
    }

    #[test]
    fn outputs_have_the_game_s_shapes_and_bounds() {
        let m = model(book(3), 1);
        let observations: Vec<f64> = (0..2 * 300)
            .map(|k| ((k % 7) as f64 - 3.0) * 0.01)
            .collect();
        let input = m.prepare(&observations).unwrap();
        assert_eq!(input.dims(), &[2, 100, 3]);
        let (mean, variance, value) = m.policy_and_value(&input).unwrap();
        assert_eq!(mean.dims(), &[2, 3]);
        assert_eq!(value.dims(), &[2, 1]);
        let mean: Vec<Vec<f32>> = mean.to_vec2().unwrap();
        let variance: Vec<Vec<f32>> = variance.to_vec2().unwrap();
        assert!(mean.iter().flatten().all(|m| m.abs() < 1.0));
        assert!(variance.iter().flatten().all(|v| *v >= 1e-4 * 0.999));
        // The shared computation agrees with the separate ones.
        let (m2, _) = m.policy(&input).unwrap();
        assert_eq!(m2.to_vec2::<f32>().unwrap(), mean);
    }

    #[test]
    fn the_initial_variance_is_the_one_asked_for() {
        let mut shape = book(3);
        shape.initial_variance = Some(0.01);
        let m = model(shape, 2);
        // With zero-mean inputs the head's weights still act; set them to zero to see the bias.
        m.variance
            .weight
            .set(&m.variance.weight.as_tensor().zeros_like().unwrap())
            .unwrap();
        let (_, variance) = m.distribution(&vec![0.01; 300]).unwrap();
        assert!(
            variance.iter().all(|v| (v - 0.01).abs() < 1e-6),
            "{variance:?}"
        );
    }

    #[test]
    fn input_scale_multiplies_the_returns() {
        let mut shape = book(2);
        shape.input_scale = 50.0;
        let m = model(shape, 0);
        let t = m.input_tensor(&vec![0.01; 200]).unwrap();
        let values: Vec<f32> = t.flatten_all().unwrap().to_vec1().unwrap();
        assert!(values.iter().all(|v| (*v - 0.5).abs() < 1e-6));
    }

    #[test]
    fn features_widen_the_trunk_and_the_exposure_adds_an_action() {
        let mut shape = book(2);
        shape.features = vec![Feature::Volatility, Feature::Market];
        shape.exposure_action = true;
        shape.input_scale = 10.0;
        assert_eq!((shape.inputs_per_day(), shape.actions()), (6, 3));
        let m = model(shape.clone(), 0);
        // LSTM(120) on 6 inputs; mean and variance Dense(3) on 100.
        assert_eq!(
            count(m.trunk_named_vars()),
            4 * 120 * (6 + 120 + 1) + 88_400
        );
        assert_eq!(count(m.actor_named_vars()), 10_100 + 2 * 303);
        let observations: Vec<f64> = (0..2 * 200)
            .map(|k| ((k % 5) as f64 - 2.0) * 0.01)
            .collect();
        let input = m.prepare(&observations).unwrap();
        assert_eq!(input.dims(), &[2, 100, 6]);
        let (mean, _) = m.policy(&input).unwrap();
        assert_eq!(mean.dims(), &[2, 3]);
        // Each day's row: its two returns, their volatilities, the market's two numbers, all
        // scaled, as the features module computes them.
        let mut rows = Vec::new();
        features::append_rows(&observations[..200], 2, &shape.features, &mut rows);
        let first: Vec<f32> = input
            .get(0)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        for (x, r) in first.iter().zip(&rows) {
            assert!((*x as f64 - 10.0 * r).abs() < 1e-5, "{x} vs {}", 10.0 * r);
        }
        assert!(m.summary().contains("volatility"), "{}", m.summary());
    }

    #[test]
    fn a_deep_copy_owns_its_weights_and_copy_from_brings_them_back() {
        let original = model(book(2), 0);
        let mut copy = original.deep_copy().unwrap();
        let values = |m: &LstmActorCritic| -> Vec<Vec<f32>> {
            m.named_vars()
                .iter()
                .map(|(_, v)| v.as_tensor().flatten_all().unwrap().to_vec1().unwrap())
                .collect()
        };
        assert_eq!(values(&copy), values(&original));
        // Moving every weight of the copy leaves the original as it was.
        for (_, var) in copy.named_vars() {
            var.set(&(var.as_tensor() + 1.0).unwrap()).unwrap();
        }
        let (moved, kept) = (values(&copy), values(&original));
        for (m, k) in moved.iter().flatten().zip(kept.iter().flatten()) {
            assert_eq!(*m, *k + 1.0);
        }
        copy.copy_from(&original).unwrap();
        assert_eq!(values(&copy), values(&original));
    }
}
