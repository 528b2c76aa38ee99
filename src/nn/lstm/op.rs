//! The fused LSTM: the forward and backward passes through time of a whole sequence as one
//! candle operation.
//!
//! # Notation
//!
//! `B` batch rows, `T` time steps, `I` inputs, `n` units, `G = 4n` gate columns. Every
//! per-step buffer is stored "batch-major": row `b * T + t` holds batch row `b` at step `t`,
//! which is also the layout of the `(B, T, I)` input and of the `(B, T, n)` output, so all
//! time steps of the input form one `(B*T, I)` matrix `X`.
//!
//! # Forward
//!
//! With the gate blocks in Keras order `[i | f | g | o]` along the `G` columns:
//!
//! ```text
//! Z      = X W + 1 b                      one (B*T, I) @ (I, G) product for all steps
//! Z_t   += h_{t-1} R                      one (B, n) @ (n, G) product per step (h_{-1} = 0)
//! i, f, o = sigmoid(Z_t[i, f, o blocks]),  g = tanh(Z_t[g block])
//! c_t    = f * c_{t-1} + i * g            (c_{-1} = 0)
//! h_t    = o * tanh(c_t)
//! ```
//!
//! The activated gates overwrite `Z` in place, and the op keeps them, with `c_t`, `tanh(c_t)`
//! and `h_t`, for the backward pass (see [`Trajectory`]).
//!
//! # Backward
//!
//! Going back in time with `dh` (the loss's gradient on `h_t`: from the output, plus
//! `dZ_{t+1} R^T` from the next step) and `dc` (the gradient on `c_t` that arrives through
//! `c_{t+1} = f_{t+1} * c_t + ...`, i.e. `dc_{t+1} * f_{t+1}`):
//!
//! ```text
//! dc_t  = dc + dh * o * (1 - tanh(c_t)^2)      h_t = o tanh(c_t)
//! dZ_o  = dh * tanh(c_t) * o (1 - o)            sigmoid' = s (1 - s)
//! dZ_i  = dc_t * g * i (1 - i)                  c_t = f c_{t-1} + i g
//! dZ_f  = dc_t * c_{t-1} * f (1 - f)
//! dZ_g  = dc_t * i * (1 - g^2)                  tanh' = 1 - tanh^2
//! dc    = dc_t * f                               carried to step t - 1
//! dh    = dZ_t R^T                               carried to step t - 1 (plus its output)
//! ```
//!
//! Once every `dZ_t` is known, the weight gradients of all steps are single products:
//! `dW = X^T dZ`, `db = 1^T dZ` (column sums), `dR = sum_t h_{t-1}^T dZ_t` (one product per
//! batch row over its steps `1..T`), and the input gradient is `dX = dZ W^T`.
//!
//! # Arguments
//!
//! A candle `CustomOp3` takes three tensors, so the bias travels as the last row of the input
//! weights: the op's arguments are `x (B, T, I)`, `[W; b] (I + 1, G)` and `R (n, G)`. That is
//! the affine input projection `[X 1] [W; b]`, whose gradient `[X 1]^T dZ` is `dW` stacked on
//! `db`. The layer builds `[W; b]` with one `cat` (a copy of the weights, a few microseconds);
//! candle's backward of `cat` hands each part its rows of the gradient.

use super::cell::{cell_backward, cell_forward};
use super::element::{Element, Recurrent};
use super::output::LstmOutput;
use crate::nn::cpu::{cpu_slice, storage_slice};
use crate::nn::matmul::{matmul, View, ViewMut};
use candle_core::{CpuStorage, CustomOp3, Error, Layout, Result, Shape, Tensor};
use std::sync::Mutex;

/// The sizes of one application of the layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Dims {
    /// Batch rows `B`.
    pub batch: usize,
    /// Time steps `T`.
    pub time: usize,
    /// Inputs per step `I`.
    pub input: usize,
    /// Units `n`.
    pub units: usize,
}

impl Dims {
    /// Gate columns `G = 4n`.
    pub(super) fn gates(self) -> usize {
        4 * self.units
    }

    /// Rows of the per-step buffers, `B * T`.
    pub(super) fn rows(self) -> usize {
        self.batch * self.time
    }
}

/// What the forward pass keeps for the backward pass; row `b * T + t` of each buffer belongs
/// to batch row `b` at step `t`.
#[derive(Debug)]
pub(super) struct Trajectory<T> {
    /// `(B*T, G)`: the activated gates `[i | f | g | o]`.
    gates: Vec<T>,
    /// `(B*T, n)`: the cell states `c_t`.
    cells: Vec<T>,
    /// `(B*T, n)`: `tanh(c_t)`.
    cell_tanh: Vec<T>,
    /// `(B*T, n)`: the outputs `h_t`.
    hidden: Vec<T>,
}

/// The fused LSTM over one sequence batch, as a candle operation on
/// `(x, [kernel; bias], recurrent_kernel)`.
///
/// candle keeps the operation in the result's graph node until the backward pass, so the
/// forward pass's intermediates are stored here, behind a mutex because `cpu_fwd` only gets
/// `&self`.
#[derive(Debug)]
pub(super) struct LstmOp<T> {
    dims: Dims,
    output: LstmOutput,
    saved: Mutex<Option<Trajectory<T>>>,
}

impl<T> LstmOp<T> {
    /// An operation for inputs of `dims` that returns `output`.
    pub(super) fn new(dims: Dims, output: LstmOutput) -> Self {
        Self {
            dims,
            output,
            saved: Mutex::new(None),
        }
    }
}

/// The forward pass over all steps (see the module documentation).
pub(super) fn forward<T: Element>(
    d: Dims,
    x: &[T],
    kernel: &[T],
    bias: &[T],
    recurrent: &[T],
) -> Trajectory<T> {
    let packed = Recurrent::new(recurrent, d.units, d.gates(), d.batch <= 2);
    let (n, g4, rows) = (d.units, d.gates(), d.rows());

    // Z = X W + 1 b: start every row at the bias, then add the product of all steps at once.
    let mut gates = Vec::with_capacity(rows * g4);
    for _ in 0..rows {
        gates.extend_from_slice(bias);
    }
    matmul(
        ViewMut::rows(&mut gates, rows, g4, g4),
        View::rows(x, rows, d.input, d.input),
        View::rows(kernel, d.input, g4, g4),
        true,
    );

    let mut cells = vec![T::zero(); rows * n];
    let mut cell_tanh = vec![T::zero(); rows * n];
    let mut hidden = vec![T::zero(); rows * n];
    let zero_state = vec![T::zero(); n];
    for t in 0..d.time {
        if t > 0 && d.batch == 1 {
            // Z_t += h_{t-1} R.
            T::add_vec_mat(
                &mut gates[t * g4..(t + 1) * g4],
                &hidden[(t - 1) * n..t * n],
                &packed,
            );
        } else if t > 0 && d.batch == 2 {
            // The same for both rows, reading R once (batch row 1 starts T rows on).
            let (first, second) = gates.split_at_mut(d.time * g4);
            T::add_two_vecs_mat(
                [
                    &mut first[t * g4..(t + 1) * g4],
                    &mut second[t * g4..(t + 1) * g4],
                ],
                [
                    &hidden[(t - 1) * n..t * n],
                    &hidden[(d.time + t - 1) * n..(d.time + t) * n],
                ],
                &packed,
            );
        } else if t > 0 {
            // The same for every batch row at once; step t of batch row b is row b * T + t,
            // so consecutive batch rows are T rows apart.
            matmul(
                ViewMut::rows(&mut gates[t * g4..], d.batch, g4, d.time * g4),
                View::rows(&hidden[(t - 1) * n..], d.batch, n, d.time * n),
                View::rows(recurrent, n, g4, g4),
                true,
            );
        }
        for b in 0..d.batch {
            let r = b * d.time + t;
            let (earlier_cells, cell) = cells.split_at_mut(r * n);
            let c_prev = if t == 0 {
                &zero_state[..]
            } else {
                &earlier_cells[(r - 1) * n..]
            };
            cell_forward(
                &mut gates[r * g4..(r + 1) * g4],
                &c_prev[..n],
                &mut cell[..n],
                &mut cell_tanh[r * n..(r + 1) * n],
                &mut hidden[r * n..(r + 1) * n],
            );
        }
    }
    Trajectory {
        gates,
        cells,
        cell_tanh,
        hidden,
    }
}

/// Which batch rows the output's gradient reaches: a row whose gradient is zero at every step
/// (the `V(s')` row of the book's stacked pass, which no loss reads) has a zero gradient all
/// the way back, and the backward pass skips it.
fn rows_with_gradient<T: Element>(d: Dims, output: LstmOutput, grad_out: &[T]) -> Vec<bool> {
    let per_row = match output {
        LstmOutput::Sequence => d.time * d.units,
        LstmOutput::Last => d.units,
    };
    grad_out
        .chunks_exact(per_row)
        .map(|row| row.iter().any(|&g| g != T::zero()))
        .collect()
}

/// The gradients `(dX, d[W; b], dR)` of the loss, given its gradient `grad_out` on the
/// op's output; `dX` only when `want_x`.
#[allow(clippy::too_many_arguments)]
pub(super) fn backward<T: Element>(
    d: Dims,
    output: LstmOutput,
    saved: &Trajectory<T>,
    x: &[T],
    kernel: &[T],
    recurrent: &[T],
    grad_out: &[T],
    want_x: bool,
) -> (Option<Vec<T>>, Vec<T>, Vec<T>) {
    let (n, g4, rows, steps) = (d.units, d.gates(), d.rows(), d.time);
    let active = rows_with_gradient(d, output, grad_out);
    let active_rows: Vec<usize> = (0..d.batch).filter(|&b| active[b]).collect();
    let all_active = active_rows.len() == d.batch;
    let mut dz = vec![T::zero(); rows * g4];
    // dh: the gradient on h_t of every batch row; dc: the gradient on c_t carried back from
    // step t + 1. Both are zero past the last step.
    let mut dh = vec![T::zero(); d.batch * n];
    let mut dc = vec![T::zero(); d.batch * n];
    let zero_state = vec![T::zero(); n];
    for t in (0..steps).rev() {
        for &b in &active_rows {
            let r = b * steps + t;
            let dh = &mut dh[b * n..(b + 1) * n];
            // The output's own gradient on h_t joins the one from step t + 1.
            let from_output = match output {
                LstmOutput::Sequence => Some(&grad_out[r * n..(r + 1) * n]),
                LstmOutput::Last if t + 1 == steps => Some(&grad_out[b * n..(b + 1) * n]),
                LstmOutput::Last => None,
            };
            if let Some(from_output) = from_output {
                for (dh, &g) in dh.iter_mut().zip(from_output) {
                    *dh += g;
                }
            }
            let c_prev = if t == 0 {
                &zero_state[..]
            } else {
                &saved.cells[(r - 1) * n..r * n]
            };
            cell_backward(
                &saved.gates[r * g4..(r + 1) * g4],
                c_prev,
                &saved.cell_tanh[r * n..(r + 1) * n],
                dh,
                &mut dc[b * n..(b + 1) * n],
                &mut dz[r * g4..(r + 1) * g4],
            );
        }
        if t == 0 {
            continue;
        }
        if let [b] = active_rows[..] {
            // dh_{t-1} = dZ_t R^T (it replaces dh_t), for the one row that has a gradient.
            let r = b * steps + t;
            T::vec_mat_t(
                &mut dh[b * n..(b + 1) * n],
                &dz[r * g4..(r + 1) * g4],
                recurrent,
            );
        } else if !active_rows.is_empty() {
            // The same for every batch row at once (a row without gradient stays zero).
            matmul(
                ViewMut::rows(&mut dh, d.batch, n, n),
                View::rows(&dz[t * g4..], d.batch, g4, steps * g4),
                View::transposed(recurrent, g4, n, g4),
                false,
            );
        }
    }

    // The products over all steps: for every batch row at once, or, where some rows have no
    // gradient, for the steps of each row that has one (row b's steps are rows b T .. b T + T
    // of every buffer).
    let blocks: Vec<(usize, usize)> = if all_active {
        vec![(0, rows)]
    } else {
        active_rows.iter().map(|&b| (b * steps, steps)).collect()
    };

    // [dW; db] = [X 1]^T dZ: one product per block, then the column sums of dZ.
    let mut d_kernel_and_bias = vec![T::zero(); (d.input + 1) * g4];
    let (d_kernel, d_bias) = d_kernel_and_bias.split_at_mut(d.input * g4);
    for (i, &(first, count)) in blocks.iter().enumerate() {
        matmul(
            ViewMut::rows(d_kernel, d.input, g4, g4),
            View::transposed(&x[first * d.input..], d.input, count, d.input),
            View::rows(&dz[first * g4..], count, g4, g4),
            i > 0,
        );
        for dz_row in dz[first * g4..(first + count) * g4].chunks_exact(g4) {
            for (db, &dz) in d_bias.iter_mut().zip(dz_row) {
                *db += dz;
            }
        }
    }

    // dR = sum_t h_{t-1}^T dZ_t: per batch row, its outputs at steps 0..T-1 against its gate
    // gradients at steps 1..T (h_{-1} = 0 contributes nothing).
    let mut d_recurrent = vec![T::zero(); n * g4];
    for (i, &b) in active_rows.iter().enumerate() {
        let first = b * steps;
        matmul(
            ViewMut::rows(&mut d_recurrent, n, g4, g4),
            View::transposed(&saved.hidden[first * n..], n, steps - 1, n),
            View::rows(&dz[(first + 1) * g4..], steps - 1, g4, g4),
            i > 0,
        );
    }

    // dX = dZ W^T, only for an input that needs it (the first layer's is data).
    let dx = want_x.then(|| {
        let mut dx = vec![T::zero(); rows * d.input];
        for &(first, count) in &blocks {
            matmul(
                ViewMut::rows(&mut dx[first * d.input..], count, d.input, d.input),
                View::rows(&dz[first * g4..], count, g4, g4),
                View::transposed(kernel, g4, d.input, g4),
                false,
            );
        }
        dx
    });
    (dx, d_kernel_and_bias, d_recurrent)
}

/// The op's output from the trajectory: every `h_t`, or each batch row's last one.
pub(super) fn output_of<T: Element>(
    d: Dims,
    output: LstmOutput,
    saved: &Trajectory<T>,
) -> (Vec<T>, Shape) {
    let n = d.units;
    match output {
        LstmOutput::Sequence => (saved.hidden.clone(), Shape::from((d.batch, d.time, n))),
        LstmOutput::Last => {
            let mut last = Vec::with_capacity(d.batch * n);
            for b in 0..d.batch {
                let r = b * d.time + d.time - 1;
                last.extend_from_slice(&saved.hidden[r * n..(r + 1) * n]);
            }
            (last, Shape::from((d.batch, n)))
        }
    }
}

/// The operation's name, in errors.
const OP: &str = "fused lstm";

impl<T: Element> CustomOp3 for LstmOp<T> {
    fn name(&self) -> &'static str {
        "fused-lstm"
    }

    fn cpu_fwd(
        &self,
        x: &CpuStorage,
        x_layout: &Layout,
        kernel_and_bias: &CpuStorage,
        kernel_and_bias_layout: &Layout,
        recurrent: &CpuStorage,
        recurrent_layout: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let d = self.dims;
        let g4 = d.gates();
        let x = cpu_slice::<T>(x, x_layout, d.rows() * d.input, OP, "input")?;
        let kernel_and_bias = cpu_slice::<T>(
            kernel_and_bias,
            kernel_and_bias_layout,
            (d.input + 1) * g4,
            OP,
            "kernel",
        )?;
        let recurrent = cpu_slice::<T>(recurrent, recurrent_layout, d.units * g4, OP, "recurrent")?;
        let (kernel, bias) = kernel_and_bias.split_at(d.input * g4);
        let saved = forward(d, x, kernel, bias, recurrent);
        let (out, shape) = output_of(d, self.output, &saved);
        *self
            .saved
            .lock()
            .map_err(|_| Error::Msg("fused lstm: poisoned cache".into()))? = Some(saved);
        Ok((T::to_cpu_storage_owned(out), shape))
    }

    fn bwd(
        &self,
        x: &Tensor,
        kernel_and_bias: &Tensor,
        recurrent: &Tensor,
        _output: &Tensor,
        grad_output: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let d = self.dims;
        let g4 = d.gates();
        // A gradient can be a broadcast view (e.g. from a sum); the kernels read plain rows.
        let grad_output = grad_output.contiguous()?;
        let out_len = match self.output {
            LstmOutput::Sequence => d.rows() * d.units,
            LstmOutput::Last => d.batch * d.units,
        };
        let (grad_storage, grad_layout) = grad_output.storage_and_layout();
        let grad = storage_slice::<T>(&grad_storage, grad_layout, out_len, OP, "output gradient")?;
        let (x_storage, x_layout) = x.storage_and_layout();
        let xs = storage_slice::<T>(&x_storage, x_layout, d.rows() * d.input, OP, "input")?;
        let (kb_storage, kb_layout) = kernel_and_bias.storage_and_layout();
        let kb = storage_slice::<T>(&kb_storage, kb_layout, (d.input + 1) * g4, OP, "kernel")?;
        let (r_storage, r_layout) = recurrent.storage_and_layout();
        let rs = storage_slice::<T>(&r_storage, r_layout, d.units * g4, OP, "recurrent")?;
        let cache = self
            .saved
            .lock()
            .map_err(|_| Error::Msg("fused lstm: poisoned cache".into()))?;
        let saved = cache
            .as_ref()
            .ok_or_else(|| Error::Msg("fused lstm: backward before forward".into()))?;
        let kernel = &kb[..d.input * g4];
        let (dx, d_kernel_and_bias, d_recurrent) =
            backward(d, self.output, saved, xs, kernel, rs, grad, x.track_op());
        let device = x.device();
        let dx = dx
            .map(|dx| Tensor::from_vec(dx, x.shape(), device))
            .transpose()?;
        Ok((
            dx,
            Some(Tensor::from_vec(
                d_kernel_and_bias,
                kernel_and_bias.shape(),
                device,
            )?),
            Some(Tensor::from_vec(d_recurrent, recurrent.shape(), device)?),
        ))
    }
}
