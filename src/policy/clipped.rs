//! PPO's losses: the clipped surrogate objective of the actor and the clipped value loss of
//! the critic, each one candle operation with hand-written derivatives (as the losses of
//! [`super::gaussian`] are; `tests/gradients.rs` checks them against finite differences).
//!
//! For row `i` of a minibatch, with `log_prob_i` the sum of the log-densities of its action
//! coordinates and `old_i` the same under the policy that collected it:
//! `ratio_i = exp(log_prob_i - old_i)`, and the actor's loss is
//! `-sum_i min(ratio_i A_i, clip(ratio_i, 1 - eps, 1 + eps) A_i) - entropy_coef sum_ij H_ij`,
//! whose gradient through row `i` vanishes where the clipped term is the smaller and the ratio
//! is outside the clip range. The critic's clipped loss (OpenAI baselines, CleanRL) is
//! `mean_i max((V_i - R_i)^2, (old_V_i + clip(V_i - old_V_i, -eps_v, eps_v) - R_i)^2)`.

use super::gaussian::{
    entropy, log_density, scalar_of, storage, tensor_like, values, LogDensity, MeanVarianceLoss,
    MeanVarianceOp,
};
use super::tensors::values_of;
use candle_core::{
    backend::BackendStorage, CpuStorage, CustomOp1, Error, Layout, Result, Shape, Tensor,
};

/// The clipped surrogate loss as an operation on the `(batch, action_size)` mean and variance.
#[derive(Debug, Clone)]
struct ClippedSurrogate {
    actions: Vec<f64>,
    old_log_probs: Vec<f64>,
    /// Advantages, already weighted (divided by the batch size for a mean).
    advantages: Vec<f64>,
    clip_range: f64,
    entropy_coef: f64,
    kind: LogDensity,
}

impl MeanVarianceLoss for ClippedSurrogate {
    const NAME: &'static str = "ppo-clipped-surrogate";

    fn evaluate(&self, mean: &[f64], variance: &[f64]) -> (f64, Vec<f64>, Vec<f64>) {
        let per_row = mean.len() / self.advantages.len();
        let mut loss = 0.0;
        let mut d_mean = vec![0.0; mean.len()];
        let mut d_variance = vec![0.0; mean.len()];
        for (i, (&adv, &old)) in self.advantages.iter().zip(&self.old_log_probs).enumerate() {
            let row = i * per_row..(i + 1) * per_row;
            let densities: Vec<(f64, f64, f64)> = row
                .clone()
                .map(|k| log_density(self.actions[k], mean[k], variance[k], self.kind))
                .collect();
            let log_prob: f64 = densities.iter().map(|d| d.0).sum();
            let ratio = (log_prob - old).exp();
            let clipped_ratio = ratio.clamp(1.0 - self.clip_range, 1.0 + self.clip_range);
            let (unclipped, clipped) = (ratio * adv, clipped_ratio * adv);
            loss -= unclipped.min(clipped);
            // d(-min)/d log_prob: the unclipped term's (ratio * A) where it is the one taken
            // or where clipping changes nothing; zero where the clip holds the ratio.
            let flows = unclipped <= clipped || ratio == clipped_ratio;
            let d_log_prob = if flows { -unclipped } else { 0.0 };
            for (k, (_, lp_m, lp_v)) in row.zip(densities) {
                let (ent, ent_v) = entropy(variance[k]);
                loss -= self.entropy_coef * ent;
                d_mean[k] = d_log_prob * lp_m;
                d_variance[k] = d_log_prob * lp_v - self.entropy_coef * ent_v;
            }
        }
        (loss, d_mean, d_variance)
    }
}

/// The constants of one clipped surrogate loss.
#[derive(Debug, Clone, Copy)]
pub struct Surrogate<'a> {
    /// One row of actions per batch row.
    pub actions: &'a [f64],
    /// The collecting policy's log-probability of each row's action.
    pub old_log_probs: &'a [f64],
    /// One advantage per row, weighted as the loss should sum them (divided by the batch
    /// size for a mean).
    pub advantages: &'a [f64],
    /// How far the probability ratio may move from 1.
    pub clip_range: f64,
    /// Weight of each coordinate's entropy.
    pub entropy_coef: f64,
    /// How log-densities are computed.
    pub kind: LogDensity,
}

/// The clipped surrogate loss (see the module documentation) as a scalar tensor whose
/// gradient flows into `mean` and `variance` (both `(batch, action_size)`).
pub fn clipped_surrogate_loss(
    mean: &Tensor,
    variance: &Tensor,
    terms: &Surrogate<'_>,
) -> Result<Tensor> {
    let Surrogate {
        actions,
        old_log_probs,
        advantages,
        clip_range,
        entropy_coef,
        kind,
    } = *terms;
    let (rows, cols) = mean.dims2()?;
    if actions.len() != rows * cols
        || advantages.len() != rows
        || old_log_probs.len() != rows
        || variance.dims2()? != (rows, cols)
    {
        return Err(Error::Msg(format!(
            "clipped surrogate: mean {rows}x{cols}, variance {:?}, {} actions, {} old log-probs, \
             {} advantages do not fit",
            variance.dims(),
            actions.len(),
            old_log_probs.len(),
            advantages.len()
        )));
    }
    let op = ClippedSurrogate {
        actions: actions.to_vec(),
        old_log_probs: old_log_probs.to_vec(),
        advantages: advantages.to_vec(),
        clip_range,
        entropy_coef,
        kind,
    };
    mean.contiguous()?
        .apply_op2(&variance.contiguous()?, MeanVarianceOp(op))
}

/// The log-probability of each row's action (the sum over its coordinates) under the
/// Gaussians of `mean` and `variance`, as `kind` computes it.
pub fn log_probs(
    mean: &[f64],
    variance: &[f64],
    actions: &[f64],
    rows: usize,
    kind: LogDensity,
) -> Vec<f64> {
    let per_row = mean.len() / rows.max(1);
    (0..rows)
        .map(|i| {
            (i * per_row..(i + 1) * per_row)
                .map(|k| log_density(actions[k], mean[k], variance[k], kind).0)
                .sum()
        })
        .collect()
}

/// The clipped value loss as an operation on the `(batch, 1)` values.
#[derive(Debug, Clone)]
struct ClippedValueLoss {
    returns: Vec<f64>,
    old_values: Vec<f64>,
    clip_range: f64,
}

impl ClippedValueLoss {
    fn evaluate(&self, values: &[f64]) -> (f64, Vec<f64>) {
        let n = self.returns.len() as f64;
        let mut loss = 0.0;
        let mut grad = Vec::with_capacity(values.len());
        for ((&v, &r), &old) in values.iter().zip(&self.returns).zip(&self.old_values) {
            let moved = (v - old).clamp(-self.clip_range, self.clip_range);
            let clipped = old + moved;
            let (plain, held) = ((v - r).powi(2), (clipped - r).powi(2));
            if plain >= held {
                loss += plain / n;
                grad.push(2.0 * (v - r) / n);
            } else {
                loss += held / n;
                // The clipped value moves with v only inside the clip range.
                let inside = moved == v - old;
                grad.push(if inside { 2.0 * (clipped - r) / n } else { 0.0 });
            }
        }
        (loss, grad)
    }
}

impl CustomOp1 for ClippedValueLoss {
    fn name(&self) -> &'static str {
        "ppo-clipped-value-loss"
    }

    fn cpu_fwd(&self, storage_in: &CpuStorage, layout: &Layout) -> Result<(CpuStorage, Shape)> {
        let v = values(storage_in, layout, self.name())?;
        let (loss, _) = self.evaluate(&v);
        Ok((storage(storage_in.dtype(), vec![loss])?, Shape::from(())))
    }

    fn bwd(&self, values: &Tensor, _loss: &Tensor, grad_loss: &Tensor) -> Result<Option<Tensor>> {
        let g = scalar_of(grad_loss)?;
        let v = values_of(values)?;
        let (_, grad) = self.evaluate(&v);
        Ok(Some(tensor_like(
            values,
            grad.into_iter().map(|x| x * g).collect(),
        )?))
    }
}

/// The clipped value loss (see the module documentation) over `values` (`(batch, 1)` or
/// `(batch,)`), with the returns and the values at collection time as constants.
pub fn clipped_value_loss(
    values: &Tensor,
    returns: &[f64],
    old_values: &[f64],
    clip_range: f64,
) -> Result<Tensor> {
    if returns.is_empty()
        || values.elem_count() != returns.len()
        || old_values.len() != returns.len()
    {
        return Err(Error::Msg(format!(
            "clipped value loss: {} values, {} returns, {} old values",
            values.elem_count(),
            returns.len(),
            old_values.len()
        )));
    }
    values.contiguous()?.apply_op1(ClippedValueLoss {
        returns: returns.to_vec(),
        old_values: old_values.to_vec(),
        clip_range,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    fn surrogate(advantages: Vec<f64>, old: Vec<f64>) -> ClippedSurrogate {
        ClippedSurrogate {
            actions: vec![0.5, -0.2],
            old_log_probs: old,
            advantages,
            clip_range: 0.2,
            entropy_coef: 0.01,
            kind: LogDensity::Exact,
        }
    }

    #[test]
    fn the_surrogate_matches_a_hand_computation() {
        // One row, one coordinate: log N(0.5; 0, 1) = -0.5 ln(2 pi) - 0.125.
        let lp = -0.5 * (2.0 * std::f64::consts::PI).ln() - 0.125;
        let op = ClippedSurrogate {
            actions: vec![0.5],
            old_log_probs: vec![lp - 0.1],
            advantages: vec![2.0],
            clip_range: 0.2,
            entropy_coef: 0.0,
            kind: LogDensity::Exact,
        };
        // ratio = e^0.1 = 1.105 inside [0.8, 1.2]: loss = -ratio * A.
        let (loss, dm, _) = op.evaluate(&[0.0], &[1.0]);
        assert_abs_diff_eq!(loss, -(0.1f64).exp() * 2.0, epsilon = 1e-12);
        // d loss / d mean = -ratio * A * d log_prob / d mean = -ratio * A * (a - m) / v.
        assert_abs_diff_eq!(dm[0], -(0.1f64).exp() * 2.0 * 0.5, epsilon = 1e-12);
        // ratio = e^0.5 = 1.65 above 1 + 0.2 with A > 0: the clip holds, no gradient.
        let held = ClippedSurrogate {
            old_log_probs: vec![lp - 0.5],
            ..op.clone()
        };
        let (loss, dm, dv) = held.evaluate(&[0.0], &[1.0]);
        assert_abs_diff_eq!(loss, -1.2 * 2.0, epsilon = 1e-12);
        assert_eq!((dm[0], dv[0]), (0.0, 0.0));
        // The same ratio with A < 0: the unclipped term is the smaller and keeps its gradient.
        let negative = ClippedSurrogate {
            advantages: vec![-2.0],
            ..held
        };
        let (loss, dm, _) = negative.evaluate(&[0.0], &[1.0]);
        assert_abs_diff_eq!(loss, (0.5f64).exp() * 2.0, epsilon = 1e-12);
        assert!(dm[0] > 0.0);
    }

    #[test]
    fn surrogate_derivatives_match_finite_differences() {
        let h = 1e-6;
        // Two rows of one coordinate, ratios inside and outside the clip range.
        for (adv, old) in [
            (vec![1.5, -0.7], vec![-1.0, -1.3]),
            (vec![0.4, 2.0], vec![-0.2, -3.0]),
        ] {
            let op = surrogate(adv, old);
            let (mean, var) = ([0.1, 0.3], [0.5, 0.8]);
            let (_, dm, dv) = op.evaluate(&mean, &var);
            for k in 0..2 {
                let at = |dmk: f64, dvk: f64| {
                    let (mut m, mut v) = (mean, var);
                    m[k] += dmk;
                    v[k] += dvk;
                    op.evaluate(&m, &v).0
                };
                let fd_m = (at(h, 0.0) - at(-h, 0.0)) / (2.0 * h);
                let fd_v = (at(0.0, h) - at(0.0, -h)) / (2.0 * h);
                assert_abs_diff_eq!(dm[k], fd_m, epsilon = 1e-6);
                assert_abs_diff_eq!(dv[k], fd_v, epsilon = 1e-6);
            }
        }
    }

    #[test]
    fn the_value_loss_takes_the_larger_error_and_its_derivative() {
        let op = ClippedValueLoss {
            returns: vec![1.0, 1.0, 0.0],
            old_values: vec![0.0, 0.0, 0.0],
            clip_range: 0.2,
        };
        // v = 0.5: plain (0.5)^2 = 0.25, clipped (0.2 - 1)^2 = 0.64, held: no gradient.
        // v = 0.1: inside the clip, both 0.81: the plain one, gradient 2 (0.1 - 1) / 3.
        // v = -0.5 with return 0: plain 0.25 >= clipped 0.04, gradient 2 (-0.5) / 3.
        let (loss, grad) = op.evaluate(&[0.5, 0.1, -0.5]);
        assert_abs_diff_eq!(loss, (0.64 + 0.81 + 0.25) / 3.0, epsilon = 1e-12);
        assert_abs_diff_eq!(grad[0], 0.0, epsilon = 1e-12);
        assert_abs_diff_eq!(grad[1], 2.0 * -0.9 / 3.0, epsilon = 1e-12);
        assert_abs_diff_eq!(grad[2], 2.0 * -0.5 / 3.0, epsilon = 1e-12);
        let h = 1e-7;
        for (k, x) in [0.5, 0.1, -0.5].into_iter().enumerate() {
            let mut up = [0.5, 0.1, -0.5];
            let mut down = up;
            up[k] = x + h;
            down[k] = x - h;
            let fd = (op.evaluate(&up).0 - op.evaluate(&down).0) / (2.0 * h);
            assert_abs_diff_eq!(grad[k], fd, epsilon = 1e-6);
        }
    }

    #[test]
    fn the_ops_gradients_through_candle_match_finite_differences_of_their_values() {
        use candle_core::{Device, Var};
        let dev = Device::Cpu;
        let (m0, v0) = ([[0.1f64], [0.3]], [[0.5f64], [0.8]]);
        let terms = Surrogate {
            actions: &[0.5, -0.2],
            old_log_probs: &[-1.0, -1.3],
            advantages: &[1.5, -0.7],
            clip_range: 0.2,
            entropy_coef: 0.01,
            kind: LogDensity::Exact,
        };
        let loss_at = |m: [[f64; 1]; 2], v: [[f64; 1]; 2]| {
            let m = Tensor::new(&m, &dev).unwrap();
            let v = Tensor::new(&v, &dev).unwrap();
            let loss = clipped_surrogate_loss(&m, &v, &terms).unwrap();
            loss.to_scalar::<f64>().unwrap()
        };
        let mean = Var::new(&m0, &dev).unwrap();
        let variance = Var::new(&v0, &dev).unwrap();
        let loss = clipped_surrogate_loss(mean.as_tensor(), variance.as_tensor(), &terms).unwrap();
        let grads = loss.backward().unwrap();
        let gm: Vec<f64> = grads
            .get(&mean)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        let gv: Vec<f64> = grads
            .get(&variance)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        let h = 1e-6;
        for k in 0..2 {
            let (mut up, mut down) = (m0, m0);
            up[k][0] += h;
            down[k][0] -= h;
            let fd = (loss_at(up, v0) - loss_at(down, v0)) / (2.0 * h);
            assert_abs_diff_eq!(gm[k], fd, epsilon = 1e-6);
            let (mut up, mut down) = (v0, v0);
            up[k][0] += h;
            down[k][0] -= h;
            let fd = (loss_at(m0, up) - loss_at(m0, down)) / (2.0 * h);
            assert_abs_diff_eq!(gv[k], fd, epsilon = 1e-6);
        }
        // The value loss the same way.
        let values = Var::new(&[[0.5f64], [0.1]], &dev).unwrap();
        let (returns, old) = ([1.0, 1.0], [0.0, 0.0]);
        let loss = clipped_value_loss(values.as_tensor(), &returns, &old, 0.2).unwrap();
        let g: Vec<f64> = loss
            .backward()
            .unwrap()
            .get(&values)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        let at = |a: f64, b: f64| {
            let t = Tensor::new(&[[a], [b]], &dev).unwrap();
            clipped_value_loss(&t, &returns, &old, 0.2)
                .unwrap()
                .to_scalar::<f64>()
                .unwrap()
        };
        assert_abs_diff_eq!(
            g[0],
            (at(0.5 + h, 0.1) - at(0.5 - h, 0.1)) / (2.0 * h),
            epsilon = 1e-6
        );
        assert_abs_diff_eq!(
            g[1],
            (at(0.5, 0.1 + h) - at(0.5, 0.1 - h)) / (2.0 * h),
            epsilon = 1e-6
        );
    }

    #[test]
    fn log_probs_sum_each_rows_coordinates() {
        let lp = |a: f64, m: f64, v: f64| log_density(a, m, v, LogDensity::Exact).0;
        let got = log_probs(
            &[0.0, 1.0, 2.0, 3.0],
            &[1.0, 2.0, 1.0, 0.5],
            &[0.5, 0.5, 1.0, 1.0],
            2,
            LogDensity::Exact,
        );
        assert_abs_diff_eq!(
            got[0],
            lp(0.5, 0.0, 1.0) + lp(0.5, 1.0, 2.0),
            epsilon = 1e-12
        );
        assert_abs_diff_eq!(
            got[1],
            lp(1.0, 2.0, 1.0) + lp(1.0, 3.0, 0.5),
            epsilon = 1e-12
        );
    }
}
