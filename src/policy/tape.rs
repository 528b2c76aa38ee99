//! The forward and backward passes of an MLP actor-critic outside candle's graph ([`Tape`]),
//! and of the trading agent ([`LstmTape`], in `tape/lstm.rs`).
//!
//! For the book's networks (30 units, a batch of one) the arithmetic of a training step is a
//! few thousand multiply-adds, while candle's graph (a node per layer, a hash map of
//! gradients, a zero tensor for each gradient to be added to, the topological sort) cost
//! several times that. The tape keeps what the backward pass needs in plain vectors instead,
//! and runs the fused dense layer's own kernels ([`Dense::forward_recorded`]), so its outputs
//! and gradients are the graph's to the bit: it adds the gradients of a value read twice in
//! the order candle does, each onto a zero as candle's gradient store does (which turns a
//! negative zero into a positive one).

mod lstm;

pub use lstm::{Heads, LstmTape, LstmTapeGradients, LstmTapeLayers};

use super::layers::MIN_VARIANCE;
use crate::nn::{Dense, DensePass};
use candle_core::{DType, Result, Tensor};

/// The forward passes of one update that a model can record outside candle's graph, for the
/// book learner ([`crate::algo::BookLearner`]), which takes a tape where the model gives one
/// and goes through candle's graph where it gives `None` (the defaults): the tape gives the
/// same numbers to the bit, for a fraction of the bookkeeping on small batches. A model of
/// one's own implements it with no methods (`impl Tapes for MyModel {}`).
pub trait Tapes {
    /// A [`Tape`] of the actor's passes over the first `actor_rows` of `rows` (inputs as
    /// [`ActorCritic::input_tensor`](super::ActorCritic::input_tensor) takes them, row after
    /// row) and the critic's over all of them, where this model is an MLP actor-critic that
    /// has one.
    fn tape(&self, _rows: &[f64], _actor_rows: usize) -> Result<Option<Tape<'_>>> {
        Ok(None)
    }

    /// An [`LstmTape`] of the trunk's and `heads`' passes over `rows` (as for
    /// [`tape`](Self::tape)), where this model is the trading agent and has one.
    fn lstm_tape(&self, _rows: &[f64], _heads: Heads) -> Result<Option<LstmTape<'_>>> {
        Ok(None)
    }
}

/// The layers of an MLP actor-critic (the Gaussian MLP of docs/reference.md section 1, its
/// spread a variance head) that a [`Tape`] runs through.
#[derive(Debug, Clone, Copy)]
pub struct TapeLayers<'m> {
    /// The actor's relu hidden layers, input side first.
    pub actor_hidden: &'m [Dense],
    /// The mean head.
    pub mean: &'m Dense,
    /// The factor on the mean head's activation (the action bound where it is tanh).
    pub mean_scale: f64,
    /// The softplus variance head (its output plus [`MIN_VARIANCE`]).
    pub variance: &'m Dense,
    /// The critic's relu hidden layers, input side first.
    pub critic_hidden: &'m [Dense],
    /// The value head.
    pub value: &'m Dense,
}

impl TapeLayers<'_> {
    /// Whether a tape runs these layers: every one fused, with f32 weights on the CPU.
    fn usable(&self) -> bool {
        self.all()
            .all(|l| l.fused && l.weight.dtype() == DType::F32 && l.weight.device().is_cpu())
    }

    /// The actor's passes over `rows` rows of `input`: its hidden layers, then the mean head,
    /// then the variance head.
    fn actor_passes(&self, input: &[f32], rows: usize) -> Result<Vec<DensePass>> {
        let mut passes = through(self.actor_hidden, input, rows)?;
        let features = passes.last().map_or(input, |p| &p.outputs[..]);
        let mean = self
            .mean
            .forward_recorded(features, rows, self.mean_scale, 0.0)?;
        let variance = self
            .variance
            .forward_recorded(features, rows, 1.0, MIN_VARIANCE)?;
        passes.extend([mean, variance]);
        Ok(passes)
    }

    /// Every layer.
    fn all(&self) -> impl Iterator<Item = &Dense> {
        let heads = [self.mean, self.variance, self.value];
        self.actor_hidden
            .iter()
            .chain(self.critic_hidden)
            .chain(heads)
    }

    /// Inputs per row.
    fn observation_size(&self) -> usize {
        self.critic_hidden.first().unwrap_or(self.value).inputs()
    }
}

/// The forward passes of an MLP actor-critic recorded outside candle's graph: the actor's over
/// the first rows of an input, the critic's over all of them (see [`Tapes::tape`]).
#[derive(Debug)]
pub struct Tape<'m> {
    layers: TapeLayers<'m>,
    /// The input rows in f32, row after row.
    input: Vec<f32>,
    actor_rows: usize,
    /// The actor's hidden layers, input side first, then the mean head, then the variance head.
    actor: Vec<DensePass>,
    /// The critic's hidden layers, input side first, then the value head.
    critic: Vec<DensePass>,
}

/// The gradients a [`Tape`]'s backward pass gives, each as a tensor shaped like its variable:
/// the actor's in the order of `actor_named_vars`, the critic's in that of
/// `critic_named_vars`.
#[derive(Debug, Clone)]
pub struct TapeGradients {
    /// The actor's variables' gradients.
    pub actor: Vec<Tensor>,
    /// The critic's variables' gradients.
    pub critic: Vec<Tensor>,
}

/// The policy's means and variances (row after row) at `rows` (prepared observations row
/// after row) from the actor's forward pass on the tape's kernels, the graph's numbers to the
/// bit without its bookkeeping (acting needs no backward pass); `None` where a layer is not
/// fused or its weights are not f32 on the CPU.
pub fn policy(layers: TapeLayers<'_>, rows: &[f64]) -> Result<Option<(Vec<f64>, Vec<f64>)>> {
    if !layers.usable() {
        return Ok(None);
    }
    let input: Vec<f32> = rows.iter().map(|&x| x as f32).collect();
    let count = rows.len() / layers.observation_size();
    let passes = layers.actor_passes(&input, count)?;
    let f64s = |pass: &DensePass| pass.outputs.iter().map(|&x| f64::from(x)).collect();
    let (mean, variance) = (&passes[passes.len() - 2], &passes[passes.len() - 1]);
    Ok(Some((f64s(mean), f64s(variance))))
}

/// `rows` rows through `layers` (hidden layers: `activation(x W + b)`), each pass recorded.
fn through(layers: &[Dense], input: &[f32], rows: usize) -> Result<Vec<DensePass>> {
    let mut passes: Vec<DensePass> = Vec::with_capacity(layers.len() + 2);
    for layer in layers {
        let x = passes.last().map_or(input, |p| &p.outputs[..]);
        let pass = layer.forward_recorded(x, rows, 1.0, 0.0)?;
        passes.push(pass);
    }
    Ok(passes)
}

/// What candle's gradient store holds for a value whose gradient is `gradient`: a zero plus
/// the gradient (a negative zero becomes a positive one).
pub(crate) fn onto_zero(mut gradient: Vec<f32>) -> Vec<f32> {
    gradient.iter_mut().for_each(|g| *g += 0.0);
    gradient
}

impl<'m> Tape<'m> {
    /// The passes of `layers` for `rows` (prepared observations row after row), or `None`
    /// where a layer is not fused or its weights are not f32 on the CPU.
    pub fn record(layers: TapeLayers<'m>, rows: &[f64], actor_rows: usize) -> Result<Option<Self>> {
        if !layers.usable() {
            return Ok(None);
        }
        let input: Vec<f32> = rows.iter().map(|&x| x as f32).collect();
        let observation_size = layers.observation_size();
        let critic_rows = rows.len() / observation_size;
        if actor_rows > critic_rows {
            return Err(candle_core::Error::Msg(format!(
                "tape: {actor_rows} actor rows of {critic_rows}"
            )));
        }
        let actor = layers.actor_passes(&input[..actor_rows * observation_size], actor_rows)?;
        let mut critic = through(layers.critic_hidden, &input, critic_rows)?;
        let features = critic.last().map_or(&input[..], |p| &p.outputs[..]);
        let value = layers
            .value
            .forward_recorded(features, critic_rows, 1.0, 0.0)?;
        critic.push(value);
        Ok(Some(Self {
            layers,
            input,
            actor_rows,
            actor,
            critic,
        }))
    }

    /// The policy's means, `actor_rows x action_size` row after row.
    pub fn mean(&self) -> &[f32] {
        &self.actor[self.actor.len() - 2].outputs
    }

    /// The policy's variances, laid out as the means.
    pub fn variance(&self) -> &[f32] {
        &self.actor[self.actor.len() - 1].outputs
    }

    /// The state values, one per input row.
    pub fn values(&self) -> &[f32] {
        &self.critic[self.critic.len() - 1].outputs
    }

    /// The gradients of a loss whose derivatives with respect to the means, the variances and
    /// the values are `d_mean`, `d_variance` and `d_values` (laid out as those), rounded to
    /// f32 as candle rounds a loss operation's gradients.
    pub fn gradients(
        &self,
        d_mean: &[f64],
        d_variance: &[f64],
        d_values: &[f64],
    ) -> Result<TapeGradients> {
        let f32s = |xs: &[f64]| -> Vec<f32> { xs.iter().map(|&x| x as f32).collect() };
        let layers = self.layers;

        // The actor: both heads read the last hidden features, whose gradient is the sum of
        // what each head sends back.
        let hidden = layers.actor_hidden;
        let actor_input = &self.input[..self.actor_rows * layers.observation_size()];
        let features = self.actor[..hidden.len()]
            .last()
            .map_or(actor_input, |p| &p.outputs[..]);
        let want = !hidden.is_empty();
        let (mean_pass, variance_pass) = (&self.actor[hidden.len()], &self.actor[hidden.len() + 1]);
        let (mean_head, variance_head) = (layers.mean, layers.variance);
        let mean =
            mean_head.backward_recorded(mean_pass, features, &onto_zero(f32s(d_mean)), want)?;
        let variance = variance_head.backward_recorded(
            variance_pass,
            features,
            &onto_zero(f32s(d_variance)),
            want,
        )?;
        let heads = [
            (mean_head, mean.weight, mean.bias),
            (variance_head, variance.weight, variance.bias),
        ];
        // Two heads read the features: a zero, plus one head's gradient, plus the other's.
        let grad_features = match (mean.input, variance.input) {
            (Some(m), Some(v)) => {
                let mut sum = onto_zero(m);
                sum.iter_mut().zip(&v).for_each(|(s, v)| *s += v);
                Some(sum)
            }
            _ => None,
        };
        let mut actor = hidden_gradients(hidden, &self.actor, actor_input, grad_features)?;
        for (layer, weight, bias) in heads {
            actor.extend(variable_gradients(layer, weight, bias)?);
        }

        // The critic: one head.
        let hidden = layers.critic_hidden;
        let features = self.critic[..hidden.len()]
            .last()
            .map_or(&self.input[..], |p| &p.outputs[..]);
        let value_head = layers.value;
        let value = value_head.backward_recorded(
            &self.critic[hidden.len()],
            features,
            &onto_zero(f32s(d_values)),
            !hidden.is_empty(),
        )?;
        let grad_features = value.input.map(onto_zero);
        let mut critic = hidden_gradients(hidden, &self.critic, &self.input, grad_features)?;
        critic.extend(variable_gradients(value_head, value.weight, value.bias)?);
        Ok(TapeGradients { actor, critic })
    }
}

/// The gradients of the variables of the hidden layers `layers` (recorded in `passes`, on
/// `input`), input side first, given the gradient of their last layer's outputs.
fn hidden_gradients(
    layers: &[Dense],
    passes: &[DensePass],
    input: &[f32],
    mut grad: Option<Vec<f32>>,
) -> Result<Vec<Tensor>> {
    let mut gradients = Vec::with_capacity(2 * layers.len());
    for (i, layer) in layers.iter().enumerate().rev() {
        let x = if i == 0 {
            input
        } else {
            &passes[i - 1].outputs[..]
        };
        let output_grad = grad.take().ok_or_else(|| {
            candle_core::Error::Msg(format!("tape: no gradient reaches {}", layer.name))
        })?;
        let g = layer.backward_recorded(&passes[i], x, &output_grad, i > 0)?;
        grad = g.input.map(onto_zero);
        gradients.push(variable_gradients(layer, g.weight, g.bias)?);
    }
    Ok(gradients.into_iter().rev().flatten().collect())
}

/// A layer's weight and bias gradients as tensors shaped like them, each as candle's gradient
/// store holds it (added onto a zero).
pub(crate) fn variable_gradients(
    layer: &Dense,
    weight: Vec<f32>,
    bias: Vec<f32>,
) -> Result<[Tensor; 2]> {
    let device = layer.weight.device();
    Ok([
        Tensor::from_vec(onto_zero(weight), layer.weight.shape(), device)?,
        Tensor::from_vec(onto_zero(bias), layer.bias.shape(), device)?,
    ])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::{
        ActorCritic, HiddenActivation, MlpActorCritic, MlpShape, Spread, WeightInit,
    };
    use candle_core::Device;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn model(spread: Spread, hidden_layers: Vec<usize>, dtype: DType) -> MlpActorCritic {
        model_with(spread, hidden_layers, HiddenActivation::Relu, dtype)
    }

    fn model_with(
        spread: Spread,
        hidden_layers: Vec<usize>,
        hidden_activation: HiddenActivation,
        dtype: DType,
    ) -> MlpActorCritic {
        let shape = MlpShape {
            observation_size: 3,
            action_size: 2,
            hidden_layers,
            hidden_activation,
            weight_init: WeightInit::HeUniform,
            action_bound: 2.0,
            spread,
            log_std_init: 0.0,
            mean_init_scale: 1.0,
            squash_mean: true,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        MlpActorCritic::new(shape, &mut rng, dtype, &Device::Cpu).unwrap()
    }

    fn bits(t: &Tensor) -> Vec<u32> {
        let values: Vec<f32> = t.flatten_all().unwrap().to_vec1().unwrap();
        values.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn the_tape_gives_the_graphs_outputs_and_gradients_to_the_bit() {
        // Two hidden layers, three actor rows of six; the loss sum(c_m * mean) +
        // sum(c_v * variance) + sum(c_v' * values) has the derivatives c, which both get.
        let cases = [
            (vec![16, 8], HiddenActivation::Relu),
            (vec![16, 8], HiddenActivation::Tanh),
            (vec![], HiddenActivation::Relu),
        ];
        for (hidden, activation) in cases {
            let m = model_with(Spread::VarianceHead, hidden, activation, DType::F32);
            let mut rng = ChaCha8Rng::seed_from_u64(9);
            let mut draws =
                |n: usize| -> Vec<f64> { (0..n).map(|_| rng.random_range(-2.0..2.0)).collect() };
            let rows = draws(18);
            let (d_mean, d_variance, d_values) = (draws(6), draws(6), draws(6));
            let tape = m.tape(&rows, 3).unwrap().expect("a tape");

            let input = m.input_tensor(&rows).unwrap();
            let (mean, variance) = m.policy(&input.narrow(0, 0, 3).unwrap()).unwrap();
            let values = m.value(&input).unwrap();
            let as_bits = |xs: &[f32]| xs.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(as_bits(tape.mean()), bits(&mean));
            assert_eq!(as_bits(tape.variance()), bits(&variance));
            assert_eq!(as_bits(tape.values()), bits(&values));

            let weigh = |t: &Tensor, c: &[f64]| {
                let c = Tensor::from_vec(c.to_vec(), t.shape(), &Device::Cpu).unwrap();
                (t * c.to_dtype(DType::F32).unwrap())
                    .unwrap()
                    .sum_all()
                    .unwrap()
            };
            let loss = (weigh(&mean, &d_mean) + weigh(&variance, &d_variance)).unwrap();
            let grads = (loss + weigh(&values, &d_values))
                .unwrap()
                .backward()
                .unwrap();
            let taped = tape.gradients(&d_mean, &d_variance, &d_values).unwrap();
            let sides = [
                (m.actor_named_vars(), taped.actor),
                (m.critic_named_vars(), taped.critic),
            ];
            for (vars, gradients) in sides {
                assert_eq!(vars.len(), gradients.len());
                for ((name, var), gradient) in vars.iter().zip(&gradients) {
                    let graph = grads.get(var.as_tensor()).expect("a gradient");
                    assert_eq!(gradient.dims(), var.dims(), "{name}");
                    assert_eq!(bits(gradient), bits(graph), "{name}");
                }
            }
        }
    }

    #[test]
    fn acting_on_the_tape_gives_the_graphs_distribution_to_the_bit() {
        let mut m = model(Spread::VarianceHead, vec![16, 8], DType::F32);
        let mut stats = crate::nn::RunningMeanStd::new(3);
        stats.update(&[0.5, -1.0, 3.0, 1.5, 0.0, -2.0]);
        for normalizer in [None, Some(stats)] {
            m.observation_normalizer = normalizer;
            for observation in [[0.3, -0.9, 1.5], [8.0, 0.0, -20.0]] {
                m.use_tape = true;
                let taped = m.distribution(&observation).unwrap();
                m.use_tape = false;
                let graph = m.distribution(&observation).unwrap();
                let bits = |(mean, variance): &(Vec<f64>, Vec<f64>)| -> Vec<u64> {
                    mean.iter().chain(variance).map(|x| x.to_bits()).collect()
                };
                assert_eq!(bits(&taped), bits(&graph), "{observation:?}");
            }
        }
        let rows = [0.1, -0.2, 0.3, 0.0, 0.5, 1.0];
        let layers = m.tape_layers();
        assert!(layers.is_none(), "the tape is off");
        m.use_tape = true;
        let (mean, variance) = policy(m.tape_layers().unwrap(), &rows).unwrap().unwrap();
        assert_eq!(
            (mean.len(), variance.len()),
            (4, 4),
            "two rows of two actions"
        );
    }

    #[test]
    fn only_fused_f32_models_with_a_variance_head_have_a_tape() {
        let rows = [0.1, -0.2, 0.3];
        let book = model(Spread::VarianceHead, vec![4], DType::F32);
        assert!(book.tape(&rows, 1).unwrap().is_some());
        assert!(book.tape(&rows, 2).is_err(), "more actor rows than rows");
        for spread in [Spread::LogStd, Spread::StateDependent] {
            let m = model(spread, vec![4], DType::F32);
            assert!(m.tape(&rows, 1).unwrap().is_none(), "{spread:?}");
        }
        let f64_model = model(Spread::VarianceHead, vec![4], DType::F64);
        assert!(f64_model.tape(&rows, 1).unwrap().is_none());
        let mut composed = model(Spread::VarianceHead, vec![4], DType::F32);
        composed.set_fused(false);
        assert!(composed.tape(&rows, 1).unwrap().is_none());
    }
}
