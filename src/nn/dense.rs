//! Dense (fully connected) layers with Keras-style initialisation ([`Dense`]), and the
//! activations the reference uses after them ([`Activation`]). On the CPU a layer's forward pass
//! is one fused candle operation with its own backward pass (the `fused` module); elsewhere,
//! and as the reference the fused operation is tested against, it is composed of candle's own
//! operations, softplus among them as one operation with its own derivative.
//!
//! Weights are drawn from the run's own seeded generator (candle's CPU generator cannot be
//! seeded), so the same seed gives the same initial network on every machine.

mod fused;

use crate::nn::cpu::storage_slice;
use crate::nn::orthogonal::orthogonal;
use candle_core::{
    backend::BackendStorage, CpuStorage, CustomOp1, DType, Device, Error, Layout, Result, Shape,
    Tensor, Var,
};
use fused::{DenseOp, Dims};
use rand::Rng;

/// The activation applied after a dense layer's affine map.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Activation {
    /// The identity.
    Linear,
    /// `max(x, 0)`.
    Relu,
    /// `tanh(x)`.
    Tanh,
    /// `log(1 + exp(x))`, computed stably.
    Softplus,
}

impl Activation {
    /// The name Keras uses for it.
    pub fn name(self) -> &'static str {
        match self {
            Activation::Linear => "linear",
            Activation::Relu => "relu",
            Activation::Tanh => "tanh",
            Activation::Softplus => "softplus",
        }
    }

    /// Applies the activation to `x`.
    pub fn apply(self, x: &Tensor) -> Result<Tensor> {
        match self {
            Activation::Linear => Ok(x.clone()),
            Activation::Relu => x.relu(),
            Activation::Tanh => x.tanh(),
            Activation::Softplus => x.apply_op1(Softplus),
        }
    }
}

/// `softplus(x) = max(x, 0) + log(1 + exp(-|x|))` as one candle operation.
///
/// candle has no softplus; composing it from `relu`, `abs`, `exp` and `log` costs seven graph
/// nodes per call, which dominates a batch-of-one training step. Its derivative is the
/// logistic sigmoid.
#[derive(Debug, Clone, Copy)]
struct Softplus;

fn softplus_f64(x: f64) -> f64 {
    x.max(0.0) + (-x.abs()).exp().ln_1p()
}

impl CustomOp1 for Softplus {
    fn name(&self) -> &'static str {
        "softplus"
    }

    fn cpu_fwd(&self, storage: &CpuStorage, layout: &Layout) -> Result<(CpuStorage, Shape)> {
        let (start, end) = layout
            .contiguous_offsets()
            .ok_or_else(|| candle_core::Error::Msg("softplus needs a contiguous input".into()))?;
        let out = match storage {
            CpuStorage::F32(xs) => CpuStorage::F32(
                xs[start..end]
                    .iter()
                    .map(|&x| softplus_f64(x as f64) as f32)
                    .collect(),
            ),
            CpuStorage::F64(xs) => {
                CpuStorage::F64(xs[start..end].iter().map(|&x| softplus_f64(x)).collect())
            }
            other => {
                return Err(candle_core::Error::UnsupportedDTypeForOp(
                    other.dtype(),
                    "softplus",
                ))
            }
        };
        Ok((out, layout.shape().clone()))
    }

    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad_res: &Tensor) -> Result<Option<Tensor>> {
        let sigmoid = candle_nn::ops::sigmoid(&arg.detach())?;
        Ok(Some(grad_res.mul(&sigmoid)?))
    }
}

/// A layer's forward pass outside candle's graph ([`Dense::forward_recorded`]): its outputs,
/// and what its backward pass needs.
#[derive(Debug, Clone)]
pub struct DensePass {
    /// The outputs, `rows x outputs` values row after row.
    pub outputs: Vec<f32>,
    rows: usize,
    scale: f64,
    /// The activation's slopes at the pre-activations (none for a linear layer).
    slopes: Option<Vec<f32>>,
}

/// The gradients of a layer's backward pass outside candle's graph
/// ([`Dense::backward_recorded`]), each laid out as the values it is the gradient of.
#[derive(Debug, Clone)]
pub struct DenseGradients {
    /// Of the input rows, where asked for.
    pub input: Option<Vec<f32>>,
    /// Of the weight matrix.
    pub weight: Vec<f32>,
    /// Of the bias vector.
    pub bias: Vec<f32>,
}

/// A fully connected layer `activation(x W + b)`, with `W` of shape `(inputs, outputs)` as in
/// Keras.
#[derive(Debug, Clone)]
pub struct Dense {
    /// The layer's name, used in summaries and checkpoints.
    pub name: String,
    /// The weight matrix, `(inputs, outputs)`.
    pub weight: Var,
    /// The bias vector, `(outputs,)`.
    pub bias: Var,
    /// The activation after the affine map.
    pub activation: Activation,
    /// Whether [`forward`](Self::forward) runs as one fused operation (on the CPU; the
    /// default) or as candle's own operations (the reference the fused one is tested and
    /// timed against; other devices always take it).
    pub fused: bool,
}

impl Dense {
    /// A layer initialised as Keras's `he_uniform`: weights uniform in
    /// `[-sqrt(6 / inputs), sqrt(6 / inputs)]`, biases zero.
    pub fn he_uniform(
        name: &str,
        inputs: usize,
        outputs: usize,
        activation: Activation,
        rng: &mut impl Rng,
        dtype: DType,
        device: &Device,
    ) -> Result<Self> {
        let limit = (6.0 / inputs as f64).sqrt();
        Self::uniform(
            name,
            (inputs, outputs),
            (limit, 0.0),
            activation,
            rng,
            dtype,
            device,
        )
    }

    /// A layer initialised as PyTorch's `nn.Linear` is by default (and Stable-Baselines3's
    /// policies with `ortho_init=False`): weights, then biases, uniform in
    /// `[-1 / sqrt(inputs), 1 / sqrt(inputs)]`.
    pub fn torch_default(
        name: &str,
        inputs: usize,
        outputs: usize,
        activation: Activation,
        rng: &mut impl Rng,
        dtype: DType,
        device: &Device,
    ) -> Result<Self> {
        let limit = 1.0 / (inputs as f64).sqrt();
        Self::uniform(
            name,
            (inputs, outputs),
            (limit, limit),
            activation,
            rng,
            dtype,
            device,
        )
    }

    /// A layer initialised as Keras's default `glorot_uniform`: weights uniform in
    /// `[-sqrt(6 / (inputs + outputs)), sqrt(6 / (inputs + outputs))]`, biases zero.
    pub fn glorot_uniform(
        name: &str,
        inputs: usize,
        outputs: usize,
        activation: Activation,
        rng: &mut impl Rng,
        dtype: DType,
        device: &Device,
    ) -> Result<Self> {
        let limit = (6.0 / (inputs + outputs) as f64).sqrt();
        Self::uniform(
            name,
            (inputs, outputs),
            (limit, 0.0),
            activation,
            rng,
            dtype,
            device,
        )
    }

    /// A layer initialised as PyTorch's `nn.init.orthogonal_` with `gain`, biases zero, as
    /// Stable-Baselines3's policies are by default (`ortho_init=True`; gain `sqrt(2)` for
    /// hidden layers, 1 for the value head, 0.01 for the action head): the weight matrix has
    /// orthonormal rows or columns (whichever side is shorter) times `gain`, so each entry has
    /// variance `gain^2 / max(inputs, outputs)`.
    #[allow(clippy::too_many_arguments)]
    pub fn orthogonal(
        name: &str,
        inputs: usize,
        outputs: usize,
        gain: f64,
        activation: Activation,
        rng: &mut impl Rng,
        dtype: DType,
        device: &Device,
    ) -> Result<Self> {
        let weights = orthogonal(rng, inputs, outputs)?
            .into_iter()
            .map(|w| gain * w)
            .collect();
        Self::from_draws(
            name,
            (inputs, outputs),
            weights,
            None,
            activation,
            dtype,
            device,
        )
    }

    /// Weights uniform in `[-limit, limit)`, then biases uniform in `[-bias_limit,
    /// bias_limit)`; a `bias_limit` of 0 gives zero biases and draws nothing for them.
    fn uniform(
        name: &str,
        (inputs, outputs): (usize, usize),
        (limit, bias_limit): (f64, f64),
        activation: Activation,
        rng: &mut impl Rng,
        dtype: DType,
        device: &Device,
    ) -> Result<Self> {
        let weights: Vec<f64> = (0..inputs * outputs)
            .map(|_| rng.random_range(-limit..limit))
            .collect();
        let biases = (bias_limit > 0.0).then(|| {
            (0..outputs)
                .map(|_| rng.random_range(-bias_limit..bias_limit))
                .collect()
        });
        Self::from_draws(
            name,
            (inputs, outputs),
            weights,
            biases,
            activation,
            dtype,
            device,
        )
    }

    /// A layer of the drawn `weights` (row-major, `inputs x outputs`) and `biases` (`None`:
    /// zeros).
    fn from_draws(
        name: &str,
        (inputs, outputs): (usize, usize),
        weights: Vec<f64>,
        biases: Option<Vec<f64>>,
        activation: Activation,
        dtype: DType,
        device: &Device,
    ) -> Result<Self> {
        let weight = Tensor::from_vec(weights, (inputs, outputs), device)?.to_dtype(dtype)?;
        let bias = match biases {
            Some(b) => Var::from_tensor(&Tensor::from_vec(b, outputs, device)?.to_dtype(dtype)?)?,
            None => Var::zeros(outputs, dtype, device)?,
        };
        Ok(Self {
            name: name.to_string(),
            weight: Var::from_tensor(&weight)?,
            bias,
            activation,
            fused: true,
        })
    }

    /// Number of inputs.
    pub fn inputs(&self) -> usize {
        self.weight.dims()[0]
    }

    /// Number of outputs.
    pub fn outputs(&self) -> usize {
        self.weight.dims()[1]
    }

    /// Number of trainable numbers.
    pub fn parameter_count(&self) -> usize {
        self.weight.elem_count() + self.bias.elem_count()
    }

    /// `activation(x W + b)` for a batch `x` of shape `(batch, inputs)`.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        self.forward_scaled(x, 1.0, 0.0)
    }

    /// `scale * activation(x W + b) + shift` for a batch `x` of shape `(batch, inputs)`: one
    /// fused operation on the CPU (f32 or f64) unless [`fused`](Self::fused) is off, candle's
    /// own operations otherwise.
    pub fn forward_scaled(&self, x: &Tensor, scale: f64, shift: f64) -> Result<Tensor> {
        if !self.fused || !x.device().is_cpu() {
            return self.forward_composed(x, scale, shift);
        }
        let (rows, inputs) = x.dims2()?;
        if inputs != self.inputs() {
            return Err(Error::Msg(format!(
                "dense {}: input {:?} does not fit (batch, {})",
                self.name,
                x.dims(),
                self.inputs()
            )));
        }
        let dims = Dims {
            rows,
            inputs,
            outputs: self.outputs(),
        };
        // The operation reads plain rows (a free check when `x` is already contiguous).
        let x = x.contiguous()?;
        let (weight, bias) = (self.weight.as_tensor(), self.bias.as_tensor());
        match x.dtype() {
            DType::F32 => x.apply_op3(
                weight,
                bias,
                DenseOp::<f32>::new(dims, self.activation, scale, shift),
            ),
            DType::F64 => x.apply_op3(
                weight,
                bias,
                DenseOp::<f64>::new(dims, self.activation, scale, shift),
            ),
            _ => self.forward_composed(&x, scale, shift),
        }
    }

    /// [`forward_scaled`](Self::forward_scaled) composed of candle's own operations.
    pub fn forward_composed(&self, x: &Tensor, scale: f64, shift: f64) -> Result<Tensor> {
        let product = x.matmul(self.weight.as_tensor())?;
        let rows = x.dim(0)?;
        let z = if rows == 1 {
            product.broadcast_add(self.bias.as_tensor())?
        } else {
            // For a batch the bias enters as `ones (batch, 1) . b (1, outputs)`: the same
            // values, but its gradient is then one matrix product, where candle sums a
            // broadcast's gradient over the batch with a slow strided reduction.
            let ones = Tensor::ones((rows, 1), x.dtype(), x.device())?;
            let bias = self.bias.as_tensor().reshape((1, self.outputs()))?;
            (product + ones.matmul(&bias)?)?
        };
        let y = self.activation.apply(&z)?;
        if scale == 1.0 && shift == 0.0 {
            Ok(y)
        } else {
            y.affine(scale, shift)
        }
    }

    /// [`forward_scaled`](Self::forward_scaled) of `rows` rows of plain f32 values, outside
    /// candle's graph, keeping what [`backward_recorded`](Self::backward_recorded) needs. The
    /// kernels are the fused operation's, so the outputs are its outputs to the bit.
    pub fn forward_recorded(
        &self,
        x: &[f32],
        rows: usize,
        scale: f64,
        shift: f64,
    ) -> Result<DensePass> {
        let dims = self.recorded_dims(x, rows)?;
        let (bias, bias_layout) = self.bias.as_tensor().storage_and_layout();
        let bias = storage_slice::<f32>(&bias, bias_layout, dims.outputs, &self.name, "bias")?;
        let (outputs, slopes) = self.with_weight(dims, |weight| {
            fused::forward(dims, (self.activation, scale, shift), x, weight, bias)
        })?;
        Ok(DensePass {
            outputs,
            rows,
            scale,
            slopes,
        })
    }

    /// The gradients of a pass of [`forward_recorded`](Self::forward_recorded) on `x`, given
    /// `grad`, the gradient of its outputs; the input's gradient only when `want_input`. The
    /// fused operation's backward kernels, so its gradients to the bit, for weights that have
    /// not moved since the pass.
    pub fn backward_recorded(
        &self,
        pass: &DensePass,
        x: &[f32],
        grad: &[f32],
        want_input: bool,
    ) -> Result<DenseGradients> {
        let dims = self.recorded_dims(x, pass.rows)?;
        if grad.len() != dims.rows * dims.outputs {
            return Err(Error::Msg(format!(
                "dense {}: {} output gradients for {} rows of {}",
                self.name,
                grad.len(),
                dims.rows,
                dims.outputs
            )));
        }
        let (input, weight, bias) = self.with_weight(dims, |weight| {
            fused::backward(
                dims,
                pass.slopes.as_deref(),
                pass.scale,
                x,
                weight,
                grad,
                want_input,
            )
        })?;
        Ok(DenseGradients {
            input,
            weight,
            bias,
        })
    }

    /// `f` of the weight matrix's f32 values (`dims.inputs x dims.outputs`), read in place.
    fn with_weight<R>(&self, dims: Dims, f: impl FnOnce(&[f32]) -> R) -> Result<R> {
        let (weight, layout) = self.weight.as_tensor().storage_and_layout();
        let count = dims.inputs * dims.outputs;
        Ok(f(storage_slice::<f32>(
            &weight, layout, count, &self.name, "weight",
        )?))
    }

    /// The sizes of a recorded pass over `rows` rows `x`, checked against the layer.
    fn recorded_dims(&self, x: &[f32], rows: usize) -> Result<Dims> {
        let (inputs, outputs) = (self.inputs(), self.outputs());
        if x.len() != rows * inputs {
            return Err(Error::Msg(format!(
                "dense {}: {} input values for {rows} rows of {inputs}",
                self.name,
                x.len()
            )));
        }
        Ok(Dims {
            rows,
            inputs,
            outputs,
        })
    }

    /// A copy with variables of its own.
    pub fn deep_copy(&self) -> Result<Self> {
        Ok(Self {
            name: self.name.clone(),
            weight: Var::from_tensor(&self.weight.as_tensor().copy()?)?,
            bias: Var::from_tensor(&self.bias.as_tensor().copy()?)?,
            activation: self.activation,
            fused: self.fused,
        })
    }

    /// The layer's variables, weight first.
    pub fn vars(&self) -> [&Var; 2] {
        [&self.weight, &self.bias]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn he_uniform_respects_the_keras_limit_and_zero_bias() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let layer = Dense::he_uniform(
            "h",
            3,
            400,
            Activation::Relu,
            &mut rng,
            DType::F64,
            &Device::Cpu,
        )
        .unwrap();
        let w: Vec<f64> = layer.weight.flatten_all().unwrap().to_vec1().unwrap();
        let limit = 2.0f64.sqrt();
        assert!(w.iter().all(|x| x.abs() <= limit));
        // Uniform on [-l, l] has variance l^2 / 3 = 2 / 3.
        let var = w.iter().map(|x| x * x).sum::<f64>() / w.len() as f64;
        assert!((var - 2.0 / 3.0).abs() < 0.06, "variance {var}");
        let b: Vec<f64> = layer.bias.to_vec1().unwrap();
        assert!(b.iter().all(|&x| x == 0.0));
        assert_eq!(layer.parameter_count(), 1600);
    }

    #[test]
    fn softplus_matches_its_definition_and_its_derivative_is_the_sigmoid() {
        let xs = [-50.0, -3.0, -0.5, 0.0, 0.7, 4.0, 60.0];
        let x = Var::new(&xs, &Device::Cpu).unwrap();
        let y = Activation::Softplus.apply(x.as_tensor()).unwrap();
        let ys: Vec<f64> = y.to_vec1().unwrap();
        for (&x, &y) in xs.iter().zip(&ys) {
            let naive = (1.0 + f64::exp(x)).ln();
            assert_abs_diff_eq!(y, naive, epsilon = 1e-12);
        }
        let grads = y.sum_all().unwrap().backward().unwrap();
        let g: Vec<f64> = grads.get(x.as_tensor()).unwrap().to_vec1().unwrap();
        for (&x, &g) in xs.iter().zip(&g) {
            assert_abs_diff_eq!(g, 1.0 / (1.0 + f64::exp(-x)), epsilon = 1e-12);
        }
    }

    #[test]
    fn dense_forward_is_x_times_w_plus_b() {
        let w = Tensor::new(&[[1.0f64, -1.0], [2.0, 0.5]], &Device::Cpu).unwrap();
        let layer = Dense {
            name: "d".into(),
            weight: Var::from_tensor(&w).unwrap(),
            bias: Var::new(&[0.5f64, -4.0], &Device::Cpu).unwrap(),
            activation: Activation::Relu,
            fused: true,
        };
        let x = Tensor::new(&[[1.0f64, 1.0]], &Device::Cpu).unwrap();
        let y: Vec<Vec<f64>> = layer.forward(&x).unwrap().to_vec2().unwrap();
        // [1 + 2 + 0.5, -1 + 0.5 - 4] -> relu -> [3.5, 0]
        assert_eq!(y, vec![vec![3.5, 0.0]]);
    }
}
