//! The dense layer `scale * activation(x W + b) + shift` as one candle operation with its own
//! backward pass.
//!
//! Composed from candle's operations, a layer is a matrix product, a bias addition, an
//! activation and, for the policy's heads, an affine map: four graph nodes, each with its own
//! output buffer forward and several more buffers backward. On the book's networks (30 units,
//! batch of one) that bookkeeping, not the arithmetic, was most of a training step. Fused, a
//! layer is one node:
//!
//! ```text
//! forward   z = x W + 1 b                          (rows, outputs)
//!           y = scale * activation(z) + shift
//!           s = scale * activation'(z)            kept for the backward pass
//! backward  dz = dy * s                            elementwise
//!           dW = x^T dz,  db = 1^T dz (column sums),  dx = dz W^T (when x needs it)
//! ```
//!
//! The slopes follow candle's conventions, so that the fused and the composed layers agree
//! everywhere: relu's is 1 at `z = 0`, tanh's is `1 - t^2` of the rounded output `t`.
//! Softplus is evaluated in f64 and rounded to the layer's dtype, as the composed one is.

use super::Activation;
use crate::nn::cpu::{cpu_slice, storage_slice};
use crate::nn::matmul::{product, Scalar, View};
use candle_core::{CpuStorage, CustomOp3, Error, Layout, Result, Shape, Tensor};
use std::sync::Mutex;

/// The operation's name, in errors.
const OP: &str = "fused dense";

/// The sizes of one application of a layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Dims {
    /// Rows of the input batch.
    pub rows: usize,
    /// Inputs per row.
    pub inputs: usize,
    /// Outputs per row.
    pub outputs: usize,
}

/// One application of a dense layer, as a candle operation on `(x, W, b)`.
///
/// candle keeps the operation in the result's graph node until the backward pass, so the
/// slopes the forward pass computes are stored here, behind a mutex because `cpu_fwd` only
/// gets `&self`.
#[derive(Debug)]
pub(super) struct DenseOp<T> {
    dims: Dims,
    activation: Activation,
    scale: f64,
    shift: f64,
    /// The slopes of the last forward pass (`Some(None)` for a linear layer).
    slopes: Mutex<Option<Option<Vec<T>>>>,
}

impl<T> DenseOp<T> {
    /// `scale * activation(x W + b) + shift` for inputs of `dims`.
    pub(super) fn new(dims: Dims, activation: Activation, scale: f64, shift: f64) -> Self {
        Self {
            dims,
            activation,
            scale,
            shift,
            slopes: Mutex::new(None),
        }
    }
}

/// The element types of the fused layer: f32 and f64, with the standard library's `tanh` and
/// `exp` (the ones candle's `tanh` and sigmoid use, so that fused and composed layers agree to
/// the bit).
pub(super) trait Element: Scalar {
    /// `tanh(self)`.
    fn tanh(self) -> Self;
    /// `exp(self)`.
    fn exp(self) -> Self;
    /// candle's relu and its slope: `(self, 1)` where `self >= 0`, else `(0, 0)` (NaN too).
    ///
    /// Written with a bit mask rather than a branch or a select, which the compiler turns into
    /// a branch per element: on a layer's pre-activations that branch mispredicts about every
    /// other time, and it was a fifth of an A2C update; the mask vectorises.
    fn relu(self) -> (Self, Self);
}

impl Element for f32 {
    fn tanh(self) -> Self {
        f32::tanh(self)
    }

    fn exp(self) -> Self {
        f32::exp(self)
    }

    fn relu(self) -> (Self, Self) {
        let mask = u32::from(self >= 0.0).wrapping_neg();
        (
            f32::from_bits(self.to_bits() & mask),
            f32::from_bits(1f32.to_bits() & mask),
        )
    }
}

impl Element for f64 {
    fn tanh(self) -> Self {
        f64::tanh(self)
    }

    fn exp(self) -> Self {
        f64::exp(self)
    }

    fn relu(self) -> (Self, Self) {
        let mask = u64::from(self >= 0.0).wrapping_neg();
        (
            f64::from_bits(self.to_bits() & mask),
            f64::from_bits(1f64.to_bits() & mask),
        )
    }
}

/// The forward pass: the outputs `y` and the slopes `activation'(z)` (see the module
/// documentation), or no slopes for a linear layer, whose slope is 1 everywhere.
pub(super) fn forward<T: Element>(
    d: Dims,
    (activation, scale, shift): (Activation, f64, f64),
    x: &[T],
    weight: &[T],
    bias: &[T],
) -> (Vec<T>, Option<Vec<T>>) {
    // z = x W + 1 b: the product, then the bias, as the composed layer adds them.
    let mut y = product(
        View::rows(x, d.rows, d.inputs, d.inputs),
        View::rows(weight, d.inputs, d.outputs, d.outputs),
    );
    for row in y.chunks_exact_mut(d.outputs) {
        for (z, &b) in row.iter_mut().zip(bias) {
            *z += b;
        }
    }
    // Each activation and its slope as candle computes them, in the layer's dtype, except
    // softplus, which the composed layer's own operation evaluates in f64.
    let slopes = match activation {
        Activation::Linear => None,
        // candle's relu passes the gradient where z >= 0.
        Activation::Relu => Some(
            y.iter_mut()
                .map(|z| {
                    let (output, slope) = z.relu();
                    *z = output;
                    slope
                })
                .collect(),
        ),
        // The slope from the output `t`: `1 - t^2`.
        Activation::Tanh => Some(
            y.iter_mut()
                .map(|z| {
                    *z = z.tanh();
                    T::one() - *z * *z
                })
                .collect(),
        ),
        // The slope is the logistic sigmoid of z.
        Activation::Softplus => Some(
            y.iter_mut()
                .map(|z| {
                    let sigmoid = T::one() / ((T::zero() - *z).exp() + T::one());
                    *z = T::from_f64(super::softplus_f64(z.to_f64()));
                    sigmoid
                })
                .collect(),
        ),
    };
    if scale != 1.0 || shift != 0.0 {
        let (scale, shift) = (T::from_f64(scale), T::from_f64(shift));
        y.iter_mut().for_each(|y| *y = *y * scale + shift);
    }
    (y, slopes)
}

/// The gradients `(dx, dW, db)` from the output's gradient `grad`, given the forward pass's
/// slopes (`None`: 1 everywhere); `dx` only when `want_x`. Every product and sum is the one
/// candle's backward pass of the composed layer computes, in the same order.
#[allow(clippy::too_many_arguments)]
pub(super) fn backward<T: Element>(
    d: Dims,
    slopes: Option<&[T]>,
    scale: f64,
    x: &[T],
    weight: &[T],
    grad: &[T],
    want_x: bool,
) -> (Option<Vec<T>>, Vec<T>, Vec<T>) {
    // Through the affine map first (the gradient times the scale), then the activation.
    let scale = T::from_f64(scale);
    let dz: Vec<T> = match slopes {
        Some(slopes) if scale != T::one() => grad
            .iter()
            .zip(slopes)
            .map(|(&g, &s)| (g * scale) * s)
            .collect(),
        Some(slopes) => grad.iter().zip(slopes).map(|(&g, &s)| g * s).collect(),
        None if scale != T::one() => grad.iter().map(|&g| g * scale).collect(),
        None => grad.to_vec(),
    };
    let d_weight = product(
        View::transposed(x, d.inputs, d.rows, d.inputs),
        View::rows(&dz, d.rows, d.outputs, d.outputs),
    );
    // One row: the bias's gradient is dz itself. More: the composed layer adds the bias as
    // `ones (rows, 1) . b`, whose gradient is the product `ones^T dz`.
    let d_bias = if d.rows == 1 {
        dz.clone()
    } else {
        let ones = vec![T::one(); d.rows];
        product(
            View::transposed(&ones, 1, d.rows, 1),
            View::rows(&dz, d.rows, d.outputs, d.outputs),
        )
    };
    let dx = want_x.then(|| {
        product(
            View::rows(&dz, d.rows, d.outputs, d.outputs),
            View::transposed(weight, d.outputs, d.inputs, d.outputs),
        )
    });
    (dx, d_weight, d_bias)
}

impl<T: Element> CustomOp3 for DenseOp<T> {
    fn name(&self) -> &'static str {
        OP
    }

    fn cpu_fwd(
        &self,
        x: &CpuStorage,
        x_layout: &Layout,
        weight: &CpuStorage,
        weight_layout: &Layout,
        bias: &CpuStorage,
        bias_layout: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let d = self.dims;
        let x = cpu_slice::<T>(x, x_layout, d.rows * d.inputs, OP, "input")?;
        let weight = cpu_slice::<T>(weight, weight_layout, d.inputs * d.outputs, OP, "weight")?;
        let bias = cpu_slice::<T>(bias, bias_layout, d.outputs, OP, "bias")?;
        let affine = (self.activation, self.scale, self.shift);
        let (y, slopes) = forward(d, affine, x, weight, bias);
        *self
            .slopes
            .lock()
            .map_err(|_| Error::Msg(format!("{OP}: poisoned cache")))? = Some(slopes);
        Ok((T::to_cpu_storage_owned(y), Shape::from((d.rows, d.outputs))))
    }

    fn bwd(
        &self,
        x: &Tensor,
        weight: &Tensor,
        bias: &Tensor,
        _output: &Tensor,
        grad_output: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let d = self.dims;
        // A gradient can be a broadcast view (e.g. from a sum); the kernels read plain rows.
        let grad_output = grad_output.contiguous()?;
        let (grad_storage, grad_layout) = grad_output.storage_and_layout();
        let grad = storage_slice::<T>(
            &grad_storage,
            grad_layout,
            d.rows * d.outputs,
            OP,
            "output gradient",
        )?;
        let (x_storage, x_layout) = x.storage_and_layout();
        let xs = storage_slice::<T>(&x_storage, x_layout, d.rows * d.inputs, OP, "input")?;
        let (w_storage, w_layout) = weight.storage_and_layout();
        let ws = storage_slice::<T>(&w_storage, w_layout, d.inputs * d.outputs, OP, "weight")?;
        let cache = self
            .slopes
            .lock()
            .map_err(|_| Error::Msg(format!("{OP}: poisoned cache")))?;
        let slopes = cache
            .as_ref()
            .ok_or_else(|| Error::Msg(format!("{OP}: backward before forward")))?;
        let (dx, d_weight, d_bias) =
            backward(d, slopes.as_deref(), self.scale, xs, ws, grad, x.track_op());
        let device = x.device();
        let dx = dx
            .map(|dx| Tensor::from_vec(dx, x.shape(), device))
            .transpose()?;
        Ok((
            dx,
            Some(Tensor::from_vec(d_weight, weight.shape(), device)?),
            Some(Tensor::from_vec(d_bias, bias.shape(), device)?),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::super::Dense;
    use super::*;
    use candle_core::{DType, Device, Var};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const ACTIVATIONS: [Activation; 4] = [
        Activation::Linear,
        Activation::Relu,
        Activation::Tanh,
        Activation::Softplus,
    ];

    #[test]
    fn relu_masks_give_candles_outputs_and_slopes() {
        // candle's relu is max(z, 0) (so NaN gives 0), its gradient passes where z >= 0.
        for (z, expected) in [(2.5, (2.5, 1.0)), (-3.0, (0.0, 0.0)), (0.0, (0.0, 1.0))] {
            assert_eq!(Element::relu(z), expected);
            assert_eq!(
                Element::relu(z as f32),
                (expected.0 as f32, expected.1 as f32)
            );
        }
        assert_eq!(Element::relu(f64::NAN), (0.0, 0.0));
        assert_eq!(Element::relu(f32::NAN), (0.0, 0.0));
    }

    /// A layer of `dtype` with random weights and biases, and a random input `x` that is a
    /// variable (so that its gradient is computed too); one input row is all zeros.
    fn layer_and_input(
        activation: Activation,
        rows: usize,
        dtype: DType,
        seed: u64,
    ) -> (Dense, Var) {
        let (inputs, outputs) = (5, 7);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut layer = Dense::he_uniform(
            "d",
            inputs,
            outputs,
            activation,
            &mut rng,
            dtype,
            &Device::Cpu,
        )
        .unwrap();
        let biases: Vec<f64> = (0..outputs).map(|_| rng.random_range(-1.0..1.0)).collect();
        // One bias of zero meets the zero row: z = 0 exactly, where relu's slope is decided.
        let biases: Vec<f64> = biases
            .into_iter()
            .enumerate()
            .map(|(j, b)| if j == 2 { 0.0 } else { b })
            .collect();
        layer
            .bias
            .set(
                &Tensor::new(biases, &Device::Cpu)
                    .unwrap()
                    .to_dtype(dtype)
                    .unwrap(),
            )
            .unwrap();
        let xs: Vec<f64> = (0..rows * inputs)
            .map(|k| {
                if k < inputs {
                    0.0
                } else {
                    rng.random_range(-2.0..2.0)
                }
            })
            .collect();
        let x = Tensor::from_vec(xs, (rows, inputs), &Device::Cpu)
            .unwrap()
            .to_dtype(dtype)
            .unwrap();
        layer.fused = true;
        (layer, Var::from_tensor(&x).unwrap())
    }

    /// The output and the gradients of `sum(y * c)` (a loss with distinct weights `c` per
    /// output) on x, W and b, as f64 vectors.
    fn output_and_gradients(layer: &Dense, x: &Var, scale: f64, shift: f64) -> Vec<Vec<f64>> {
        let y = layer.forward_scaled(x.as_tensor(), scale, shift).unwrap();
        let count = y.elem_count();
        let c: Vec<f64> = (0..count).map(|k| 0.5 + k as f64 * 0.25).collect();
        let c = Tensor::from_vec(c, y.shape(), &Device::Cpu)
            .unwrap()
            .to_dtype(y.dtype())
            .unwrap();
        let grads = (&y * &c).unwrap().sum_all().unwrap().backward().unwrap();
        let flat = |t: &Tensor| -> Vec<f64> {
            t.to_dtype(DType::F64)
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1()
                .unwrap()
        };
        let grad = |t: &Tensor| flat(grads.get(t).expect("a gradient"));
        vec![
            flat(&y),
            grad(x.as_tensor()),
            grad(layer.weight.as_tensor()),
            grad(layer.bias.as_tensor()),
        ]
    }

    /// Checks that the fused and the composed layer give the same output and gradients, bit
    /// for bit.
    fn fused_and_composed_agree(dtype: DType) {
        for activation in ACTIVATIONS {
            for rows in [1, 4] {
                for (scale, shift) in [(1.0, 0.0), (2.0, 1e-4)] {
                    let (mut layer, x) = layer_and_input(activation, rows, dtype, 7);
                    let fused = output_and_gradients(&layer, &x, scale, shift);
                    layer.fused = false;
                    let composed = output_and_gradients(&layer, &x, scale, shift);
                    let parts = ["y", "dx", "dW", "db"];
                    for (what, (f, c)) in parts.iter().zip(fused.iter().zip(&composed)) {
                        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                        assert_eq!(
                            bits(f),
                            bits(c),
                            "{activation:?}, {dtype:?}, {rows} rows, {what}: fused {f:?} vs composed {c:?}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn the_fused_layer_is_the_composed_one_to_the_bit_in_f32_and_f64() {
        fused_and_composed_agree(DType::F32);
        fused_and_composed_agree(DType::F64);
    }

    #[test]
    fn the_fused_gradients_match_finite_differences_in_f64() {
        let (scale, shift) = (1.5, 0.25);
        for activation in ACTIVATIONS {
            let (layer, x) = layer_and_input(activation, 3, DType::F64, 11);
            let analytic = output_and_gradients(&layer, &x, scale, shift);
            let loss = || -> f64 {
                let y = layer.forward_scaled(x.as_tensor(), scale, shift).unwrap();
                let ys: Vec<f64> = y.flatten_all().unwrap().to_vec1().unwrap();
                ys.iter()
                    .enumerate()
                    .map(|(k, y)| y * (0.5 + k as f64 * 0.25))
                    .sum()
            };
            let vars = [&x, &layer.weight, &layer.bias];
            for (v, want) in vars.iter().zip(&analytic[1..]) {
                let values: Vec<f64> = v.flatten_all().unwrap().to_vec1().unwrap();
                for k in 0..values.len() {
                    let h = 1e-6;
                    let nudged = |delta: f64| {
                        let mut moved = values.clone();
                        moved[k] += delta;
                        v.set(&Tensor::from_vec(moved, v.shape(), &Device::Cpu).unwrap())
                            .unwrap();
                        let l = loss();
                        v.set(&Tensor::from_vec(values.clone(), v.shape(), &Device::Cpu).unwrap())
                            .unwrap();
                        l
                    };
                    let numeric = (nudged(h) - nudged(-h)) / (2.0 * h);
                    // Relu's kink: a nudge across z = 0 has no derivative to match.
                    if activation == Activation::Relu && (want[k] - numeric).abs() > 1e-3 {
                        continue;
                    }
                    assert!(
                        (want[k] - numeric).abs() < 1e-6 * numeric.abs().max(1.0),
                        "{activation:?}: analytic {} vs numeric {numeric}",
                        want[k]
                    );
                }
            }
        }
    }

    #[test]
    fn a_strided_input_is_taken_as_the_composed_layer_takes_it() {
        let (mut layer, _) = layer_and_input(Activation::Tanh, 1, DType::F32, 3);
        let columns = Tensor::new(
            &[
                [0.5f32, -1.0, 2.0],
                [0.1, 0.2, 0.3],
                [1.0, 0.0, -0.5],
                [2.0, 1.0, 0.0],
                [-1.0, 0.5, 0.25],
            ],
            &Device::Cpu,
        )
        .unwrap();
        let x = columns.t().unwrap(); // (3, 5), not contiguous
        let fused: Vec<Vec<f32>> = layer.forward(&x).unwrap().to_vec2().unwrap();
        layer.fused = false;
        let composed: Vec<Vec<f32>> = layer.forward(&x).unwrap().to_vec2().unwrap();
        assert_eq!(fused, composed);
    }

    #[test]
    fn an_input_of_the_wrong_width_is_refused() {
        let (layer, _) = layer_and_input(Activation::Relu, 2, DType::F32, 1);
        let x = Tensor::zeros((2, 4), DType::F32, &Device::Cpu).unwrap();
        let err = layer.forward(&x).unwrap_err().to_string();
        assert!(err.contains("dense d") && err.contains("[2, 4]"), "{err}");
    }
}
