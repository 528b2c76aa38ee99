//! A Keras-compatible LSTM layer whose pass over a whole sequence is one fused candle
//! operation, with a hand-written backward pass through time.
//!
//! candle's own `lstm` builds about a dozen graph nodes per time step; over the trading
//! agent's 100-day windows that is thousands of nodes, and candle's per-node overhead made a
//! training step ten times slower than PyTorch's. Here the input projection of all steps is one
//! matrix product, each step is one small product plus one fused pass over the gates, and the
//! backward pass mirrors it (the equations are in the `op` module's documentation).
//!
//! Semantics follow Keras's `LSTM`: gate order `i, f, c, o` along the columns of the kernels,
//! sigmoid on the input, forget and output gates, tanh on the candidate and on the cell state,
//! and a zero initial state.

mod activation;
mod cell;
mod element;
mod gemv;
mod op;
mod output;
mod recorded;

pub use output::LstmOutput;
pub use recorded::{LstmGradients, LstmPass};

use crate::nn::orthogonal::orthogonal;
use candle_core::{DType, Device, Error, Result, Tensor, Var};
use op::{Dims, LstmOp};
use rand::Rng;

/// An LSTM layer with Keras's weight layout.
#[derive(Debug, Clone)]
pub struct Lstm {
    /// The layer's name, used in summaries and checkpoints.
    pub name: String,
    /// The input weights, `(input, 4 * units)`, gate blocks `[i | f | c | o]`.
    pub kernel: Var,
    /// The recurrent weights, `(units, 4 * units)`, gate blocks as in the kernel.
    pub recurrent_kernel: Var,
    /// The gate biases, `(4 * units,)`.
    pub bias: Var,
    units: usize,
}

/// `count` draws uniform in `[-limit, limit)`.
fn uniform(rng: &mut impl Rng, limit: f64, count: usize) -> Vec<f64> {
    (0..count)
        .map(|_| rng.random_range(-limit..limit))
        .collect()
}

/// Checks that the weights have the shapes `(input, 4 units)`, `(units, 4 units)` and
/// `(4 units,)`, with at least one input and one unit, and one dtype; returns
/// `(input, units)`.
fn check_weights(name: &str, kernel: &Var, recurrent: &Var, bias: &Var) -> Result<(usize, usize)> {
    let mismatch = || {
        Error::Msg(format!(
            "lstm {name}: kernel {:?}, recurrent kernel {:?} and bias {:?} do not fit \
             (input, 4u), (u, 4u) and (4u,)",
            kernel.dims(),
            recurrent.dims(),
            bias.dims()
        ))
    };
    let (units, gates) = recurrent.dims2().map_err(|_| mismatch())?;
    let (input, kernel_gates) = kernel.dims2().map_err(|_| mismatch())?;
    let bias_gates = bias.dims1().map_err(|_| mismatch())?;
    if input == 0
        || units == 0
        || gates != 4 * units
        || kernel_gates != gates
        || bias_gates != gates
    {
        return Err(mismatch());
    }
    let dtype = kernel.dtype();
    if recurrent.dtype() != dtype || bias.dtype() != dtype {
        return Err(Error::Msg(format!("lstm {name}: the weights mix dtypes")));
    }
    Ok((input, units))
}

impl Lstm {
    /// A layer initialised as Keras initialises `LSTM(units)`, drawing from `rng` (first the
    /// kernel, then the recurrent kernel):
    ///
    /// - kernel: `glorot_uniform`, uniform in `[-l, l]` with `l = sqrt(6 / (input + 4 units))`;
    /// - recurrent kernel: `orthogonal`, a `(units, 4 units)` matrix with orthonormal rows;
    /// - bias: zeros, except ones on the forget gate's block (`unit_forget_bias`).
    pub fn keras_init(
        name: &str,
        input: usize,
        units: usize,
        rng: &mut impl Rng,
        dtype: DType,
        device: &Device,
    ) -> Result<Self> {
        if input == 0 || units == 0 {
            return Err(Error::Msg(format!(
                "lstm {name}: needs at least one input and one unit, got {input} and {units}"
            )));
        }
        let gates = 4 * units;
        let limit = (6.0 / (input + gates) as f64).sqrt();
        let kernel = uniform(rng, limit, input * gates);
        let recurrent = orthogonal(rng, units, gates)?;
        let bias: Vec<f64> = (0..gates)
            .map(|k| {
                if (units..2 * units).contains(&k) {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        let var = |values: Vec<f64>, shape: (usize, usize)| -> Result<Var> {
            Var::from_tensor(&Tensor::from_vec(values, shape, device)?.to_dtype(dtype)?)
        };
        Self::from_vars(
            name,
            var(kernel, (input, gates))?,
            var(recurrent, (units, gates))?,
            Var::from_tensor(&Tensor::from_vec(bias, gates, device)?.to_dtype(dtype)?)?,
        )
    }

    /// A layer over existing variables (a checkpoint's, or a test's), checked to have the
    /// shapes `(input, 4 units)`, `(units, 4 units)` and `(4 units,)` and one dtype.
    pub fn from_vars(name: &str, kernel: Var, recurrent_kernel: Var, bias: Var) -> Result<Self> {
        let (_, units) = check_weights(name, &kernel, &recurrent_kernel, &bias)?;
        Ok(Self {
            name: name.to_string(),
            kernel,
            recurrent_kernel,
            bias,
            units,
        })
    }

    /// Number of inputs per time step.
    pub fn input_size(&self) -> usize {
        self.kernel.dims().first().copied().unwrap_or(0)
    }

    /// Number of units (the size of each output).
    pub fn units(&self) -> usize {
        self.units
    }

    /// Number of trainable numbers: `4 units (input + units + 1)`.
    pub fn parameter_count(&self) -> usize {
        self.vars().iter().map(|v| v.elem_count()).sum()
    }

    /// The layer's variables: kernel, recurrent kernel, bias.
    pub fn vars(&self) -> [&Var; 3] {
        [&self.kernel, &self.recurrent_kernel, &self.bias]
    }

    /// The variables with their checkpoint names `{name}.kernel`, `{name}.recurrent_kernel`
    /// and `{name}.bias`.
    pub fn named_vars(&self) -> Vec<(String, Var)> {
        vec![
            (format!("{}.kernel", self.name), self.kernel.clone()),
            (
                format!("{}.recurrent_kernel", self.name),
                self.recurrent_kernel.clone(),
            ),
            (format!("{}.bias", self.name), self.bias.clone()),
        ]
    }

    /// A copy with variables of its own.
    pub fn deep_copy(&self) -> Result<Self> {
        let copy = |v: &Var| Var::from_tensor(&v.as_tensor().copy()?);
        Self::from_vars(
            &self.name,
            copy(&self.kernel)?,
            copy(&self.recurrent_kernel)?,
            copy(&self.bias)?,
        )
    }

    /// Runs the layer over `x`, `(batch, time, input)`, from a zero state, and returns every
    /// step's output `(batch, time, units)` or the last one `(batch, units)`.
    ///
    /// The whole pass is one graph node (plus the `cat` that stacks the bias under the
    /// kernel), whose backward pass gives the gradients of `x` (when it needs one), the
    /// kernel, the recurrent kernel and the bias. CPU only; f32 or f64, the dtype of the
    /// weights.
    pub fn forward(&self, x: &Tensor, output: LstmOutput) -> Result<Tensor> {
        // The fields are public, so they are checked again here.
        let (input, units) =
            check_weights(&self.name, &self.kernel, &self.recurrent_kernel, &self.bias)?;
        let (batch, time, x_input) = x.dims3()?;
        if x_input != input || units != self.units || batch == 0 || time == 0 {
            return Err(Error::Msg(format!(
                "lstm {}: input {:?} does not fit (batch >= 1, time >= 1, {input})",
                self.name,
                x.dims(),
            )));
        }
        let dtype = self.kernel.dtype();
        if x.dtype() != dtype {
            return Err(Error::DTypeMismatchBinaryOp {
                lhs: x.dtype(),
                rhs: dtype,
                op: "lstm",
            }
            .bt());
        }
        let dims = Dims {
            batch,
            time,
            input,
            units: self.units,
        };
        let bias_row = self.bias.as_tensor().unsqueeze(0)?;
        let kernel_and_bias = Tensor::cat(&[self.kernel.as_tensor(), &bias_row], 0)?;
        let recurrent = self.recurrent_kernel.as_tensor().contiguous()?;
        let x = x.contiguous()?;
        match dtype {
            DType::F32 => x.apply_op3(
                &kernel_and_bias,
                &recurrent,
                LstmOp::<f32>::new(dims, output),
            ),
            DType::F64 => x.apply_op3(
                &kernel_and_bias,
                &recurrent,
                LstmOp::<f64>::new(dims, output),
            ),
            other => Err(Error::UnsupportedDTypeForOp(other, "lstm")),
        }
    }
}

#[cfg(test)]
mod tests;
