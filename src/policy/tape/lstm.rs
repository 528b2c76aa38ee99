//! The trading agent's forward and backward passes outside candle's graph ([`LstmTape`]).
//!
//! The LSTM layers' arithmetic dominates a training step, but candle's graph adds to it a
//! zero tensor and an addition for every gradient it stores, a copy of each layer's kernel
//! stacked on its bias, and the narrowing and padding of the book's stacked pass. The tape
//! runs the fused layers' own kernels ([`Lstm::forward_recorded`],
//! [`Dense::forward_recorded`]) on plain vectors instead, so its outputs and gradients are the
//! graph's to the bit (each gradient added onto a zero, as candle's gradient store does).

use super::{onto_zero, variable_gradients};
use crate::nn::{Dense, DensePass, Lstm, LstmOutput, LstmPass};
use crate::policy::layers::MIN_VARIANCE;
use crate::policy::LstmShape;
use candle_core::{DType, Result, Tensor};

/// The layers of the trading agent (docs/reference.md section 3) that an [`LstmTape`] runs
/// through.
#[derive(Debug, Clone, Copy)]
pub struct LstmTapeLayers<'m> {
    /// The trunk's LSTM layers, input side first; the last passes on its final output only.
    pub trunk: &'m [Lstm],
    /// The actor head's relu layer.
    pub actor_hidden: &'m Dense,
    /// The tanh mean head.
    pub mean: &'m Dense,
    /// The softplus variance head (its output plus [`MIN_VARIANCE`]).
    pub variance: &'m Dense,
    /// The critic head's relu layer.
    pub critic_hidden: &'m Dense,
    /// The value head.
    pub value: &'m Dense,
    /// The model's shape: what one observation holds and what the trunk reads of it.
    pub shape: &'m LstmShape,
}

impl LstmTapeLayers<'_> {
    /// Whether a tape runs these layers: the dense ones fused, every weight f32 on the CPU.
    fn usable(&self) -> bool {
        let dense = [
            self.actor_hidden,
            self.mean,
            self.variance,
            self.critic_hidden,
            self.value,
        ];
        let f32_on_cpu = |v: &candle_core::Var| v.dtype() == DType::F32 && v.device().is_cpu();
        dense
            .iter()
            .all(|l| l.fused && f32_on_cpu(&l.weight) && f32_on_cpu(&l.bias))
            && self
                .trunk
                .iter()
                .all(|l| l.vars().into_iter().all(f32_on_cpu))
    }
}

/// Which heads an [`LstmTape`] runs over the trunk's features.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Heads {
    /// The actor's: the policy.
    Actor,
    /// The critic's: the values.
    Critic,
    /// Both.
    Both,
}

/// The forward passes of the trading agent over a batch of observations, recorded outside
/// candle's graph: the trunk, then the heads asked for.
#[derive(Debug)]
pub struct LstmTape<'m> {
    layers: LstmTapeLayers<'m>,
    /// The trunk's input, `(batch, lookback, stocks)` in f32.
    input: Vec<f32>,
    /// The LSTM layers' passes, input side first.
    trunk: Vec<LstmPass>,
    /// The actor head's passes: the relu layer, the mean, the variance.
    actor: Option<[DensePass; 3]>,
    /// The critic head's passes: the relu layer, the value.
    critic: Option<[DensePass; 2]>,
}

/// The gradients of an [`LstmTape`]'s backward pass, each as a tensor shaped like its
/// variable, in the orders of `trunk_named_vars`, `actor_named_vars` and
/// `critic_named_vars`; a head that the loss does not read has none.
#[derive(Debug, Clone)]
pub struct LstmTapeGradients {
    /// The trunk's variables' gradients.
    pub trunk: Vec<Tensor>,
    /// The actor head's.
    pub actor: Vec<Tensor>,
    /// The critic head's.
    pub critic: Vec<Tensor>,
}

impl<'m> LstmTape<'m> {
    /// The passes of the trunk and of `heads` over `rows` (observations as the model's
    /// `input_tensor` takes them, row after row), or `None` where a dense layer is not fused
    /// or a weight is not f32 on the CPU.
    pub fn record(layers: LstmTapeLayers<'m>, rows: &[f64], heads: Heads) -> Result<Option<Self>> {
        if !layers.usable() {
            return Ok(None);
        }
        let row = layers.shape.lookback * layers.shape.stocks;
        if rows.is_empty() || row == 0 || !rows.len().is_multiple_of(row) {
            return Err(candle_core::Error::Msg(format!(
                "lstm tape: {} values are not whole observations of {row}",
                rows.len()
            )));
        }
        let batch = rows.len() / row;
        // As `input_tensor` computes it: the trunk's input in f64, then rounded.
        let input: Vec<f32> = layers
            .shape
            .trunk_input(rows)
            .into_iter()
            .map(|x| x as f32)
            .collect();
        let last = layers.trunk.len() - 1;
        let mut trunk: Vec<LstmPass> = Vec::with_capacity(layers.trunk.len());
        for (i, layer) in layers.trunk.iter().enumerate() {
            let output = match i == last {
                true => LstmOutput::Last,
                false => LstmOutput::Sequence,
            };
            let x = trunk.last().map_or(&input[..], |p| &p.outputs[..]);
            let pass = layer.forward_recorded(x, batch, output)?;
            trunk.push(pass);
        }
        let features = &trunk[last].outputs;
        let actor = match heads {
            Heads::Critic => None,
            _ => {
                let hidden = layers
                    .actor_hidden
                    .forward_recorded(features, batch, 1.0, 0.0)?;
                let h = &hidden.outputs;
                let mean = layers.mean.forward_recorded(h, batch, 1.0, 0.0)?;
                let variance = layers
                    .variance
                    .forward_recorded(h, batch, 1.0, MIN_VARIANCE)?;
                Some([hidden, mean, variance])
            }
        };
        let critic = match heads {
            Heads::Actor => None,
            _ => {
                let hidden = layers
                    .critic_hidden
                    .forward_recorded(features, batch, 1.0, 0.0)?;
                let value = layers
                    .value
                    .forward_recorded(&hidden.outputs, batch, 1.0, 0.0)?;
                Some([hidden, value])
            }
        };
        Ok(Some(Self {
            layers,
            input,
            trunk,
            actor,
            critic,
        }))
    }

    /// The policy's means, `batch x stocks` row after row (empty without the actor head).
    pub fn mean(&self) -> &[f32] {
        self.actor
            .as_ref()
            .map_or(&[], |[_, mean, _]| &mean.outputs)
    }

    /// The policy's variances, laid out as the means.
    pub fn variance(&self) -> &[f32] {
        self.actor.as_ref().map_or(&[], |[_, _, v]| &v.outputs)
    }

    /// The state values, one per row (empty without the critic head).
    pub fn values(&self) -> &[f32] {
        self.critic
            .as_ref()
            .map_or(&[], |[_, value]| &value.outputs)
    }

    /// The gradients of a loss whose derivatives with respect to the means and the variances
    /// (`policy`, laid out as those) and to the values are given, rounded to f32 as candle
    /// rounds a loss operation's gradients. A head given no derivatives gets no gradients
    /// (and must have been recorded where it is given some).
    pub fn gradients(
        &self,
        policy: Option<(&[f64], &[f64])>,
        values: Option<&[f64]>,
    ) -> Result<LstmTapeGradients> {
        let f32s = |xs: &[f64]| -> Vec<f32> { xs.iter().map(|&x| x as f32).collect() };
        let layers = self.layers;
        let features = &self.trunk[self.trunk.len() - 1].outputs;
        let missing = |head: &str| {
            candle_core::Error::Msg(format!("lstm tape: the {head} head was not recorded"))
        };
        // Each head's gradients, and what it sends back to the features.
        let mut actor = Vec::new();
        let mut from_actor = None;
        if let Some((d_mean, d_variance)) = policy {
            let [hidden, mean, variance] = self.actor.as_ref().ok_or_else(|| missing("actor"))?;
            let h = &hidden.outputs;
            let m = layers
                .mean
                .backward_recorded(mean, h, &onto_zero(f32s(d_mean)), true)?;
            let v = layers.variance.backward_recorded(
                variance,
                h,
                &onto_zero(f32s(d_variance)),
                true,
            )?;
            // Both heads read h: a zero, plus one head's gradient, plus the other's.
            let mut grad_h = onto_zero(m.input.unwrap_or_default());
            grad_h
                .iter_mut()
                .zip(v.input.unwrap_or_default())
                .for_each(|(s, v)| *s += v);
            let g = layers
                .actor_hidden
                .backward_recorded(hidden, features, &grad_h, true)?;
            from_actor = g.input;
            actor.extend(variable_gradients(layers.actor_hidden, g.weight, g.bias)?);
            actor.extend(variable_gradients(layers.mean, m.weight, m.bias)?);
            actor.extend(variable_gradients(layers.variance, v.weight, v.bias)?);
        }
        let mut critic = Vec::new();
        let mut from_critic = None;
        if let Some(d_values) = values {
            let [hidden, value] = self.critic.as_ref().ok_or_else(|| missing("critic"))?;
            let h = &hidden.outputs;
            let out = layers
                .value
                .backward_recorded(value, h, &onto_zero(f32s(d_values)), true)?;
            let grad_h = onto_zero(out.input.unwrap_or_default());
            let g = layers
                .critic_hidden
                .backward_recorded(hidden, features, &grad_h, true)?;
            from_critic = g.input;
            critic.extend(variable_gradients(layers.critic_hidden, g.weight, g.bias)?);
            critic.extend(variable_gradients(layers.value, out.weight, out.bias)?);
        }
        // The features' gradient: a zero plus each head's (two terms add the same in either
        // order).
        let mut grad = match (from_actor, from_critic) {
            (Some(a), Some(c)) => {
                let mut sum = onto_zero(a);
                sum.iter_mut().zip(&c).for_each(|(s, c)| *s += c);
                sum
            }
            (Some(g), None) | (None, Some(g)) => onto_zero(g),
            (None, None) => return Err(candle_core::Error::Msg("lstm tape: no loss".into())),
        };
        // Back through the trunk, last layer first.
        let mut trunk = Vec::with_capacity(3 * layers.trunk.len());
        for (i, layer) in layers.trunk.iter().enumerate().rev() {
            let x = match i {
                0 => &self.input[..],
                _ => &self.trunk[i - 1].outputs[..],
            };
            let g = layer.backward_recorded(&self.trunk[i], x, &grad, i > 0)?;
            let device = layer.kernel.device();
            let tensor = |values: Vec<f32>, like: &Tensor| {
                Tensor::from_vec(onto_zero(values), like.shape(), device)
            };
            trunk.push([
                tensor(g.kernel, layer.kernel.as_tensor())?,
                tensor(g.recurrent_kernel, layer.recurrent_kernel.as_tensor())?,
                tensor(g.bias, layer.bias.as_tensor())?,
            ]);
            grad = onto_zero(g.input.unwrap_or_default());
        }
        Ok(LstmTapeGradients {
            trunk: trunk.into_iter().rev().flatten().collect(),
            actor,
            critic,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::market::features::Feature;
    use crate::policy::{ActorCritic, LstmActorCritic, Tapes};
    use candle_core::Device;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A small trading agent: 3 stocks, 4 days, two LSTM layers.
    fn model(dtype: DType) -> LstmActorCritic {
        model_reading(dtype, Vec::new(), false)
    }

    /// The small agent reading `features` beside the returns, with an exposure action or not.
    fn model_reading(
        dtype: DType,
        features: Vec<Feature>,
        exposure_action: bool,
    ) -> LstmActorCritic {
        let shape = LstmShape {
            stocks: 3,
            lookback: 4,
            lstm_units: vec![6, 5],
            actor_hidden: 7,
            critic_hidden: 4,
            mean_init_scale: 1.0,
            initial_variance: None,
            input_scale: 10.0,
            features,
            exposure_action,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        LstmActorCritic::new(shape, &mut rng, dtype, &Device::Cpu).unwrap()
    }

    fn bits(t: &Tensor) -> Vec<u32> {
        let values: Vec<f32> = t.flatten_all().unwrap().to_vec1().unwrap();
        values.iter().map(|x| x.to_bits()).collect()
    }

    fn f32_bits(xs: &[f32]) -> Vec<u32> {
        xs.iter().map(|x| x.to_bits()).collect()
    }

    /// `sum(c * t)`, whose derivative with respect to `t` is `c`.
    fn weigh(t: &Tensor, c: &[f64]) -> Tensor {
        let c = Tensor::from_vec(c.to_vec(), t.shape(), &Device::Cpu).unwrap();
        (t * c.to_dtype(DType::F32).unwrap())
            .unwrap()
            .sum_all()
            .unwrap()
    }

    #[test]
    fn the_tape_gives_the_graphs_outputs_and_gradients_to_the_bit() {
        tape_matches_graph(model(DType::F32));
    }

    #[test]
    fn with_features_and_an_exposure_action_the_tape_still_matches_the_graph() {
        let features = vec![Feature::Volatility, Feature::Market];
        tape_matches_graph(model_reading(DType::F32, features, true));
    }

    /// The tape's outputs and gradients are the graph's, bit for bit, for three observations.
    fn tape_matches_graph(m: LstmActorCritic) {
        let actions = m.shape().actions();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut draws =
            |n: usize| -> Vec<f64> { (0..n).map(|_| rng.random_range(-0.1..0.1)).collect() };
        let rows = draws(3 * 12);
        let input = m.input_tensor(&rows).unwrap();
        let (mean, variance, values) = m.policy_and_value(&input).unwrap();
        let tape = m.lstm_tape(&rows, Heads::Both).unwrap().expect("a tape");
        assert_eq!(f32_bits(tape.mean()), bits(&mean));
        assert_eq!(f32_bits(tape.variance()), bits(&variance));
        assert_eq!(f32_bits(tape.values()), bits(&values));

        // Both heads' losses (the summed loss of an A2C-style step), then the actor's alone
        // with the last row's gradient zero (the book's stacked pass), then the critic's.
        let (d_mean, d_variance, d_values) = (draws(3 * actions), draws(3 * actions), draws(3));
        let mut padded = (d_mean.clone(), d_variance.clone());
        padded.0[2 * actions..].iter_mut().for_each(|d| *d = 0.0);
        padded.1[2 * actions..].iter_mut().for_each(|d| *d = 0.0);
        // The derivatives on the policy (means, variances) and on the values.
        type Derivatives<'a> = (Option<(&'a [f64], &'a [f64])>, Option<&'a [f64]>);
        let cases: [Derivatives; 3] = [
            (Some((&d_mean, &d_variance)), Some(&d_values)),
            (Some((&padded.0, &padded.1)), None),
            (None, Some(&d_values)),
        ];
        for (policy, critic) in cases {
            let mut loss = Tensor::zeros((), DType::F32, &Device::Cpu).unwrap();
            if let Some((dm, dv)) = policy {
                loss = (loss + weigh(&mean, dm) + weigh(&variance, dv)).unwrap();
            }
            if let Some(dv) = critic {
                loss = (loss + weigh(&values, dv)).unwrap();
            }
            let grads = loss.backward().unwrap();
            let taped = tape.gradients(policy, critic).unwrap();
            let sides = [
                (m.trunk_named_vars(), taped.trunk),
                (m.actor_named_vars(), taped.actor),
                (m.critic_named_vars(), taped.critic),
            ];
            for (vars, gradients) in sides {
                let reached: Vec<_> = vars
                    .iter()
                    .filter_map(|(name, v)| grads.get(v.as_tensor()).map(|g| (name, g)))
                    .collect();
                assert_eq!(reached.len(), gradients.len());
                for ((name, graph), gradient) in reached.into_iter().zip(&gradients) {
                    assert_eq!(bits(gradient), bits(graph), "{name}");
                }
            }
        }
    }

    #[test]
    fn acting_on_the_tape_gives_the_graphs_distribution_to_the_bit() {
        let mut m = model(DType::F32);
        let observation: Vec<f64> = (0..12).map(|k| 0.01 * (k as f64 - 5.0)).collect();
        let taped = m.distribution(&observation).unwrap();
        m.use_tape = false;
        let graph = m.distribution(&observation).unwrap();
        let bits = |(mean, variance): &(Vec<f64>, Vec<f64>)| -> Vec<u64> {
            mean.iter().chain(variance).map(|x| x.to_bits()).collect()
        };
        assert_eq!(bits(&taped), bits(&graph));
    }

    #[test]
    fn only_fused_f32_models_have_a_tape_and_it_takes_whole_observations() {
        let rows = vec![0.01; 12];
        let mut m = model(DType::F32);
        assert!(m.lstm_tape(&rows, Heads::Actor).unwrap().is_some());
        let e = m.lstm_tape(&rows[..7], Heads::Actor).unwrap_err();
        assert!(e.to_string().contains("7 values"), "{e}");
        let actor_only = m.lstm_tape(&rows, Heads::Actor).unwrap().unwrap();
        assert!(actor_only.values().is_empty());
        assert!(actor_only.gradients(None, Some(&[1.0])).is_err());
        m.set_fused(false);
        assert!(m.lstm_tape(&rows, Heads::Both).unwrap().is_none());
        m.set_fused(true);
        m.use_tape = false;
        assert!(m.lstm_tape(&rows, Heads::Both).unwrap().is_none());
        assert!(model(DType::F64)
            .lstm_tape(&rows, Heads::Both)
            .unwrap()
            .is_none());
    }
}
