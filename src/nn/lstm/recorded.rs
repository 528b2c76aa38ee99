//! The layer's passes outside candle's graph ([`Lstm::forward_recorded`],
//! [`Lstm::backward_recorded`]): the fused operation's own kernels on plain f32 values, for
//! the trading agent's tape (`crate::policy::lstm::tape`).

use super::op::{self, Dims, Trajectory};
use super::{check_weights, Lstm, LstmOutput};
use crate::nn::cpu::storage_slice;
use candle_core::{Error, Result};

/// A pass of [`Lstm::forward_recorded`]: the layer's outputs, and what
/// [`Lstm::backward_recorded`] needs of the pass.
#[derive(Debug)]
pub struct LstmPass {
    /// The outputs, laid out as [`LstmOutput`] says: `(batch, time, units)` or `(batch, units)`.
    pub outputs: Vec<f32>,
    dims: Dims,
    output: LstmOutput,
    trajectory: Trajectory<f32>,
}

/// The gradients of a layer's backward pass outside candle's graph
/// ([`Lstm::backward_recorded`]), each laid out as the values it is the gradient of.
#[derive(Debug, Clone)]
pub struct LstmGradients {
    /// Of the input, where asked for.
    pub input: Option<Vec<f32>>,
    /// Of the kernel.
    pub kernel: Vec<f32>,
    /// Of the recurrent kernel.
    pub recurrent_kernel: Vec<f32>,
    /// Of the bias.
    pub bias: Vec<f32>,
}

impl Lstm {
    /// [`forward`](Self::forward) of `batch` sequences `x` (plain f32 values laid out as
    /// `(batch, time, input)`), outside candle's graph, keeping what
    /// [`backward_recorded`](Self::backward_recorded) needs. The kernels are the fused
    /// operation's, so the outputs are its outputs to the bit. The weights must be f32 on the
    /// CPU.
    pub fn forward_recorded(
        &self,
        x: &[f32],
        batch: usize,
        output: LstmOutput,
    ) -> Result<LstmPass> {
        let dims = self.recorded_dims(x, batch)?;
        let trajectory = self.with_weights(dims, |kernel, recurrent, bias| {
            op::forward(dims, x, kernel, bias, recurrent)
        })?;
        let (outputs, _) = op::output_of(dims, output, &trajectory);
        Ok(LstmPass {
            outputs,
            dims,
            output,
            trajectory,
        })
    }

    /// The gradients of a loss whose gradient on the outputs of `pass` (over the input `x`)
    /// is `grad`, by the fused operation's backward kernels: the graph's gradients to the
    /// bit. The input's gradient only when `want_input`.
    pub fn backward_recorded(
        &self,
        pass: &LstmPass,
        x: &[f32],
        grad: &[f32],
        want_input: bool,
    ) -> Result<LstmGradients> {
        let dims = self.recorded_dims(x, pass.dims.batch)?;
        if dims != pass.dims || grad.len() != pass.outputs.len() {
            return Err(Error::Msg(format!(
                "lstm {}: {} output gradients for a pass of {} outputs over {:?}",
                self.name,
                grad.len(),
                pass.outputs.len(),
                pass.dims
            )));
        }
        let (input, mut kernel, recurrent_kernel) =
            self.with_weights(dims, |kernel, recurrent, _| {
                op::backward(
                    dims,
                    pass.output,
                    &pass.trajectory,
                    x,
                    kernel,
                    recurrent,
                    grad,
                    want_input,
                )
            })?;
        // The kernel's gradient and the bias's come stacked, as `[dW; db]`.
        let bias = kernel.split_off(dims.input * dims.gates());
        Ok(LstmGradients {
            input,
            kernel,
            recurrent_kernel,
            bias,
        })
    }

    /// The sizes of a recorded pass over `batch` sequences `x`, checked against the layer.
    fn recorded_dims(&self, x: &[f32], batch: usize) -> Result<Dims> {
        let (input, units) =
            check_weights(&self.name, &self.kernel, &self.recurrent_kernel, &self.bias)?;
        let per_step = batch * input;
        if per_step == 0 || x.is_empty() || !x.len().is_multiple_of(per_step) {
            return Err(Error::Msg(format!(
                "lstm {}: {} input values for {batch} sequences of steps of {input}",
                self.name,
                x.len()
            )));
        }
        Ok(Dims {
            batch,
            time: x.len() / per_step,
            input,
            units,
        })
    }

    /// `f` of the kernel, the recurrent kernel and the bias, read in place as f32.
    fn with_weights<R>(
        &self,
        dims: Dims,
        f: impl FnOnce(&[f32], &[f32], &[f32]) -> R,
    ) -> Result<R> {
        let gates = dims.gates();
        let (kernel, kernel_layout) = self.kernel.as_tensor().storage_and_layout();
        let (recurrent, recurrent_layout) = self.recurrent_kernel.as_tensor().storage_and_layout();
        let (bias, bias_layout) = self.bias.as_tensor().storage_and_layout();
        let name = &self.name;
        let kernel = storage_slice(&kernel, kernel_layout, dims.input * gates, name, "kernel")?;
        let recurrent = storage_slice(
            &recurrent,
            recurrent_layout,
            dims.units * gates,
            name,
            "recurrent kernel",
        )?;
        let bias = storage_slice(&bias, bias_layout, gates, name, "bias")?;
        Ok(f(kernel, recurrent, bias))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{DType, Device, Tensor, Var};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn bits(values: &[f32]) -> Vec<u32> {
        values.iter().map(|x| x.to_bits()).collect()
    }

    fn tensor_bits(t: &Tensor) -> Vec<u32> {
        bits(&t.flatten_all().unwrap().to_vec1::<f32>().unwrap())
    }

    #[test]
    fn recorded_passes_give_the_graphs_outputs_and_gradients_to_the_bit() {
        let (batch, time, input, units) = (2, 6, 3, 5);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let layer =
            Lstm::keras_init("lstm", input, units, &mut rng, DType::F32, &Device::Cpu).unwrap();
        let mut draws =
            |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-1.0..1.0)).collect() };
        let x = draws(batch * time * input);
        for output in [LstmOutput::Sequence, LstmOutput::Last] {
            let outputs = batch
                * units
                * if output == LstmOutput::Sequence {
                    time
                } else {
                    1
                };
            // A gradient on both rows, then on the first alone (the book's stacked pass).
            let mut weights = draws(outputs);
            for second_row in [true, false] {
                if !second_row {
                    weights[outputs / 2..].iter_mut().for_each(|w| *w = 0.0);
                }
                let x_var = Var::from_vec(x.clone(), (batch, time, input), &Device::Cpu).unwrap();
                let y = layer.forward(x_var.as_tensor(), output).unwrap();
                let w = Tensor::from_vec(weights.clone(), y.shape(), &Device::Cpu).unwrap();
                let grads = (&y * &w).unwrap().sum_all().unwrap().backward().unwrap();
                let graph = |t: &Tensor| tensor_bits(grads.get(t).expect("a gradient"));

                let pass = layer.forward_recorded(&x, batch, output).unwrap();
                assert_eq!(bits(&pass.outputs), tensor_bits(&y), "{output:?}");
                for want_input in [true, false] {
                    let g = layer
                        .backward_recorded(&pass, &x, &weights, want_input)
                        .unwrap();
                    assert_eq!(g.input.is_some(), want_input);
                    if let Some(input) = &g.input {
                        assert_eq!(bits(input), graph(x_var.as_tensor()), "{output:?} dx");
                    }
                    assert_eq!(bits(&g.kernel), graph(layer.kernel.as_tensor()));
                    assert_eq!(
                        bits(&g.recurrent_kernel),
                        graph(layer.recurrent_kernel.as_tensor())
                    );
                    assert_eq!(bits(&g.bias), graph(layer.bias.as_tensor()));
                }
            }
        }
    }

    #[test]
    fn recorded_passes_refuse_inputs_and_gradients_that_do_not_fit() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let layer = Lstm::keras_init("lstm.0", 3, 2, &mut rng, DType::F32, &Device::Cpu).unwrap();
        let e = layer
            .forward_recorded(&[0.0; 7], 1, LstmOutput::Last)
            .unwrap_err();
        assert!(e.to_string().contains("lstm.0: 7 input values"), "{e}");
        let pass = layer
            .forward_recorded(&[0.0; 12], 2, LstmOutput::Last)
            .unwrap();
        assert_eq!(pass.outputs.len(), 4);
        let e = layer
            .backward_recorded(&pass, &[0.0; 12], &[1.0; 3], false)
            .unwrap_err();
        assert!(e.to_string().contains("3 output gradients"), "{e}");
        let f64_layer =
            Lstm::keras_init("lstm.1", 3, 2, &mut rng, DType::F64, &Device::Cpu).unwrap();
        assert!(f64_layer
            .forward_recorded(&[0.0; 6], 1, LstmOutput::Last)
            .is_err());
    }
}
