//! The normal distribution's log-density and entropy, and the actor and critic losses built
//! from them. Everything takes the *variance*, not the standard deviation.
//!
//! Both losses are single candle operations with hand-written derivatives. Composed from
//! candle's elementwise operations, the actor loss is about twenty graph nodes, and candle's
//! backward pass costs over a microsecond per node, which made it the largest part of a
//! batch-of-one training step. The derivatives are the closed forms below; the tests and
//! `tests/gradients.rs` check them against finite differences.

use super::tensors::values_of;
use candle_core::{
    backend::BackendStorage, CpuStorage, CustomOp1, CustomOp2, DType, Error, Layout, Result, Shape,
    Tensor,
};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// How the log-density of an action is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LogDensity {
    /// The reference's `log(pdf + 1e-7)`: it saturates near `log(1e-7)` for unlikely actions,
    /// which flattens their gradient.
    PdfPlusEpsilon,
    /// `-0.5 * log(2 pi var) - (a - mean)^2 / (2 var)`, exact and stable.
    Exact,
}

/// The epsilon the reference adds to the density before taking its log.
pub const BOOK_PDF_EPSILON: f64 = 1e-7;

/// `log N(a; mean, variance)` computed as `kind` says, with its derivatives with respect to
/// the mean and the variance.
pub fn log_density(a: f64, mean: f64, variance: f64, kind: LogDensity) -> (f64, f64, f64) {
    let diff = a - mean;
    let exact = -0.5 * (2.0 * PI * variance).ln() - diff * diff / (2.0 * variance);
    let d_mean = diff / variance;
    let d_variance = -0.5 / variance + diff * diff / (2.0 * variance * variance);
    match kind {
        LogDensity::Exact => (exact, d_mean, d_variance),
        LogDensity::PdfPlusEpsilon => {
            // d log(pdf + eps) = pdf / (pdf + eps) * d log(pdf)
            let pdf = exact.exp();
            let shrink = pdf / (pdf + BOOK_PDF_EPSILON);
            (
                (pdf + BOOK_PDF_EPSILON).ln(),
                shrink * d_mean,
                shrink * d_variance,
            )
        }
    }
}

/// Entropy of `N(mean, variance)`, `0.5 * (log(2 pi var) + 1)`, and its derivative with respect
/// to the variance.
pub fn entropy(variance: f64) -> (f64, f64) {
    (0.5 * ((2.0 * PI * variance).ln() + 1.0), 0.5 / variance)
}

/// Reads a contiguous f32 or f64 tensor's storage as f64 values.
pub(super) fn values(storage: &CpuStorage, layout: &Layout, op: &str) -> Result<Vec<f64>> {
    let (start, end) = layout
        .contiguous_offsets()
        .ok_or_else(|| Error::Msg(format!("{op} needs contiguous inputs")))?;
    match storage {
        CpuStorage::F32(xs) => Ok(xs[start..end].iter().map(|&x| x as f64).collect()),
        CpuStorage::F64(xs) => Ok(xs[start..end].to_vec()),
        other => Err(Error::UnsupportedDTypeForOp(other.dtype(), "gaussian loss")),
    }
}

/// The value of a one-element tensor (a loss's gradient) as f64.
pub(super) fn scalar_of(t: &Tensor) -> Result<f64> {
    match values_of(t)?[..] {
        [g] => Ok(g),
        _ => Err(Error::Msg(format!(
            "expected one value, got shape {:?}",
            t.dims()
        ))),
    }
}

/// Builds a storage of `dtype` from f64 values.
pub(super) fn storage(dtype: DType, xs: Vec<f64>) -> Result<CpuStorage> {
    match dtype {
        DType::F32 => Ok(CpuStorage::F32(xs.into_iter().map(|x| x as f32).collect())),
        DType::F64 => Ok(CpuStorage::F64(xs)),
        other => Err(Error::UnsupportedDTypeForOp(other, "gaussian loss")),
    }
}

/// A tensor shaped like `like` holding `xs`.
pub(super) fn tensor_like(like: &Tensor, xs: Vec<f64>) -> Result<Tensor> {
    match like.dtype() {
        // One tensor instead of two (a conversion): losses' backward passes are hot paths.
        DType::F32 => {
            let xs: Vec<f32> = xs.into_iter().map(|x| x as f32).collect();
            Tensor::from_vec(xs, like.shape(), like.device())
        }
        _ => Tensor::from_vec(xs, like.shape(), like.device())?.to_dtype(like.dtype()),
    }
}

/// The actor's loss `-sum_i sum_j (log_prob_ij * advantage_i + entropy_coef * entropy_ij)`,
/// as an operation on the `(batch, action_size)` mean and variance tensors. Actions and
/// advantages are constants of the operation.
#[derive(Debug, Clone)]
struct ActorLoss {
    actions: Vec<f64>,
    advantages: Vec<f64>,
    entropy_coef: f64,
    kind: LogDensity,
}

impl MeanVarianceLoss for ActorLoss {
    const NAME: &'static str = "gaussian-actor-loss";

    fn evaluate(&self, mean: &[f64], variance: &[f64]) -> (f64, Vec<f64>, Vec<f64>) {
        actor_loss_and_derivatives(
            mean,
            variance,
            &self.actions,
            &self.advantages,
            self.entropy_coef,
            self.kind,
        )
    }
}

/// The loss of [`actor_loss`] on plain values (`mean`, `variance` and `actions` row after row,
/// one advantage per row), and its derivatives with respect to each mean and each variance.
pub(crate) fn actor_loss_and_derivatives(
    mean: &[f64],
    variance: &[f64],
    actions: &[f64],
    advantages: &[f64],
    entropy_coef: f64,
    kind: LogDensity,
) -> (f64, Vec<f64>, Vec<f64>) {
    let per_row = mean.len() / advantages.len();
    let mut loss = 0.0;
    let mut d_mean = Vec::with_capacity(mean.len());
    let mut d_variance = Vec::with_capacity(mean.len());
    for (k, ((a, m), v)) in actions.iter().zip(mean).zip(variance).enumerate() {
        let adv = advantages[k / per_row];
        let (lp, lp_m, lp_v) = log_density(*a, *m, *v, kind);
        let (ent, ent_v) = entropy(*v);
        loss -= lp * adv + entropy_coef * ent;
        d_mean.push(-adv * lp_m);
        d_variance.push(-(adv * lp_v + entropy_coef * ent_v));
    }
    (loss, d_mean, d_variance)
}

/// A scalar loss of the policy's mean and variance with closed-form derivatives, which
/// [`MeanVarianceOp`] turns into one candle operation.
pub(super) trait MeanVarianceLoss: Send + Sync {
    /// The operation's name.
    const NAME: &'static str;
    /// The loss and its derivatives with respect to each mean and each variance.
    fn evaluate(&self, mean: &[f64], variance: &[f64]) -> (f64, Vec<f64>, Vec<f64>);
}

/// A [`MeanVarianceLoss`] as a candle operation on the mean and variance tensors.
pub(super) struct MeanVarianceOp<L>(pub(super) L);

impl<L: MeanVarianceLoss> CustomOp2 for MeanVarianceOp<L> {
    fn name(&self) -> &'static str {
        L::NAME
    }

    fn cpu_fwd(
        &self,
        mean: &CpuStorage,
        mean_layout: &Layout,
        variance: &CpuStorage,
        variance_layout: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let m = values(mean, mean_layout, L::NAME)?;
        let v = values(variance, variance_layout, L::NAME)?;
        let (loss, _, _) = self.0.evaluate(&m, &v);
        Ok((storage(mean.dtype(), vec![loss])?, Shape::from(())))
    }

    fn bwd(
        &self,
        mean: &Tensor,
        variance: &Tensor,
        _loss: &Tensor,
        grad_loss: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let g = scalar_of(grad_loss)?;
        let (_, d_mean, d_variance) = self.0.evaluate(&values_of(mean)?, &values_of(variance)?);
        let scale = |xs: Vec<f64>| xs.into_iter().map(|x| x * g).collect();
        Ok((
            Some(tensor_like(mean, scale(d_mean))?),
            Some(tensor_like(variance, scale(d_variance))?),
        ))
    }
}

/// The actor's loss `-sum(log_prob * advantage + entropy_coef * entropy)` over the batch and
/// the action coordinates, as a scalar tensor whose gradient flows into `mean` and `variance`
/// (both `(batch, action_size)`). `actions` has one row per batch row, `advantages` one value
/// per row; both are constants.
pub fn actor_loss(
    mean: &Tensor,
    variance: &Tensor,
    actions: &[f64],
    advantages: &[f64],
    entropy_coef: f64,
    kind: LogDensity,
) -> Result<Tensor> {
    let (rows, cols) = mean.dims2()?;
    if actions.len() != rows * cols || advantages.len() != rows || variance.dims2()? != (rows, cols)
    {
        return Err(Error::Msg(format!(
            "actor loss: mean {rows}x{cols}, variance {:?}, {} actions, {} advantages do not fit",
            variance.dims(),
            actions.len(),
            advantages.len()
        )));
    }
    let op = ActorLoss {
        actions: actions.to_vec(),
        advantages: advantages.to_vec(),
        entropy_coef,
        kind,
    };
    // A broadcast (state-independent) variance is a strided view; the op reads plain rows.
    mean.contiguous()?
        .apply_op2(&variance.contiguous()?, MeanVarianceOp(op))
}

/// The critic's loss: mean squared error between the first `targets.len()` values and the
/// constant targets. Further values (the `V(s')` rows of a stacked forward pass) are not part
/// of the loss and get a zero gradient.
#[derive(Debug, Clone)]
struct CriticLoss {
    targets: Vec<f64>,
}

impl CustomOp1 for CriticLoss {
    fn name(&self) -> &'static str {
        "critic-mse"
    }

    fn cpu_fwd(&self, storage_in: &CpuStorage, layout: &Layout) -> Result<(CpuStorage, Shape)> {
        let v = values(storage_in, layout, self.name())?;
        let loss = critic_mse(&v, &self.targets);
        Ok((storage(storage_in.dtype(), vec![loss])?, Shape::from(())))
    }

    fn bwd(&self, values: &Tensor, _loss: &Tensor, grad_loss: &Tensor) -> Result<Option<Tensor>> {
        let g = scalar_of(grad_loss)?;
        let grad = critic_mse_gradient(&values_of(values)?, &self.targets, g);
        Ok(Some(tensor_like(values, grad)?))
    }
}

/// The loss of [`critic_loss`] on plain values: `mean_i (values_i - targets_i)^2` over the
/// first `targets.len()` values.
pub(crate) fn critic_mse(values: &[f64], targets: &[f64]) -> f64 {
    let n = targets.len() as f64;
    values
        .iter()
        .zip(targets)
        .map(|(v, t)| (v - t) * (v - t))
        .sum::<f64>()
        / n
}

/// `g` times the gradient of [`critic_mse`] with respect to every value (zero past the
/// targets).
pub(crate) fn critic_mse_gradient(values: &[f64], targets: &[f64], g: f64) -> Vec<f64> {
    let n = targets.len() as f64;
    let mut grad = vec![0.0; values.len()];
    for (i, t) in targets.iter().enumerate() {
        grad[i] = g * 2.0 * (values[i] - t) / n;
    }
    grad
}

/// The critic's loss `mean_i (V_i - target_i)^2` over the first `targets.len()` entries of
/// `values` (shape `(rows, 1)` or `(rows,)`, rows >= targets); the targets are constants.
pub fn critic_loss(values: &Tensor, targets: &[f64]) -> Result<Tensor> {
    if targets.is_empty() || values.elem_count() < targets.len() {
        return Err(Error::Msg(format!(
            "critic loss: {} values for {} targets",
            values.elem_count(),
            targets.len()
        )));
    }
    values.apply_op1(CriticLoss {
        targets: targets.to_vec(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use candle_core::{Device, Var};

    fn normal_pdf(a: f64, m: f64, v: f64) -> f64 {
        (-(a - m) * (a - m) / (2.0 * v)).exp() / (2.0 * PI * v).sqrt()
    }

    #[test]
    fn log_density_matches_the_closed_form() {
        for (a, m, v) in [(0.3, 0.1, 0.25), (-1.0, 0.5, 2.0), (2.0, -2.0, 0.01)] {
            let pdf = normal_pdf(a, m, v);
            let (exact, _, _) = log_density(a, m, v, LogDensity::Exact);
            let (book, _, _) = log_density(a, m, v, LogDensity::PdfPlusEpsilon);
            if pdf > 1e-300 {
                assert_abs_diff_eq!(exact, pdf.ln(), epsilon = 1e-12);
            }
            assert_abs_diff_eq!(book, (pdf + 1e-7).ln(), epsilon = 1e-12);
        }
        // Far out in the tail the book's value is floored at log(1e-7), the exact one is not.
        let (book, dm, _) = log_density(2.0, -2.0, 0.01, LogDensity::PdfPlusEpsilon);
        assert_abs_diff_eq!(book, (1e-7f64).ln(), epsilon = 1e-9);
        assert_abs_diff_eq!(dm, 0.0, epsilon = 1e-9);
        assert!(log_density(2.0, -2.0, 0.01, LogDensity::Exact).0 < -700.0);
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let h = 1e-6;
        for kind in [LogDensity::Exact, LogDensity::PdfPlusEpsilon] {
            for (a, m, v) in [(0.3, 0.1, 0.25), (-1.0, 0.5, 2.0), (1.9, 1.7, 0.04)] {
                let (_, dm, dv) = log_density(a, m, v, kind);
                let f = |m, v| log_density(a, m, v, kind).0;
                let fd_m = (f(m + h, v) - f(m - h, v)) / (2.0 * h);
                let fd_v = (f(m, v + h) - f(m, v - h)) / (2.0 * h);
                assert_abs_diff_eq!(dm, fd_m, epsilon = 1e-6 * (1.0 + dm.abs()));
                assert_abs_diff_eq!(dv, fd_v, epsilon = 1e-6 * (1.0 + dv.abs()));
            }
        }
        let (_, de) = entropy(0.3);
        let fd = (entropy(0.3 + h).0 - entropy(0.3 - h).0) / (2.0 * h);
        assert_abs_diff_eq!(de, fd, epsilon = 1e-8);
    }

    #[test]
    fn entropy_matches_the_closed_form() {
        assert_abs_diff_eq!(
            entropy(1.0).0,
            0.5 * ((2.0 * PI).ln() + 1.0),
            epsilon = 1e-14
        );
        assert_abs_diff_eq!(entropy(0.5).0, 0.5 * (PI.ln() + 1.0), epsilon = 1e-14);
    }

    #[test]
    fn actor_loss_matches_hand_computation_and_its_gradient() {
        let dev = Device::Cpu;
        let mean = Var::new(&[[0.0f64], [1.0]], &dev).unwrap();
        let var = Var::new(&[[1.0f64], [0.5]], &dev).unwrap();
        let (actions, adv) = ([0.5, 0.0], [2.0, -1.0]);
        let loss = actor_loss(
            mean.as_tensor(),
            var.as_tensor(),
            &actions,
            &adv,
            0.01,
            LogDensity::Exact,
        )
        .unwrap();
        let lp0 = normal_pdf(0.5, 0.0, 1.0).ln();
        let lp1 = normal_pdf(0.0, 1.0, 0.5).ln();
        let e0 = 0.5 * ((2.0 * PI).ln() + 1.0);
        let e1 = 0.5 * (PI.ln() + 1.0);
        let (adv0, adv1) = (adv[0], adv[1]);
        let expected = -((lp0 * adv0 + 0.01 * e0) + (lp1 * adv1 + 0.01 * e1));
        assert_abs_diff_eq!(loss.to_scalar::<f64>().unwrap(), expected, epsilon = 1e-12);
        // d loss / d mean_0 = -adv_0 * (a_0 - m_0) / v_0 = -2 * 0.5
        let grads = loss.affine(3.0, 0.0).unwrap().backward().unwrap();
        let gm: Vec<Vec<f64>> = grads.get(mean.as_tensor()).unwrap().to_vec2().unwrap();
        assert_abs_diff_eq!(gm[0][0], 3.0 * -adv0 * 0.5, epsilon = 1e-12);
        // d loss / d var_1 = -(adv_1 * (-1/(2v) + d^2/(2v^2)) + 0.01/(2v)), d = -1, v = 0.5
        let gv: Vec<Vec<f64>> = grads.get(var.as_tensor()).unwrap().to_vec2().unwrap();
        let expected_v1 = -(adv1 * (-1.0 + 2.0) + 0.01);
        assert_abs_diff_eq!(gv[1][0], 3.0 * expected_v1, epsilon = 1e-12);
    }

    #[test]
    fn critic_loss_uses_only_the_first_rows() {
        let values = Var::new(&[[1.0f64], [3.0], [100.0]], &Device::Cpu).unwrap();
        let loss = critic_loss(values.as_tensor(), &[0.0, 1.0]).unwrap();
        assert_abs_diff_eq!(loss.to_scalar::<f64>().unwrap(), 2.5, epsilon = 1e-14);
        let grads = loss.backward().unwrap();
        let g: Vec<Vec<f64>> = grads.get(values.as_tensor()).unwrap().to_vec2().unwrap();
        assert_eq!(g, vec![vec![1.0], vec![2.0], vec![0.0]]);
    }

    #[test]
    fn mismatched_shapes_are_errors() {
        let m = Tensor::zeros((2, 1), DType::F64, &Device::Cpu).unwrap();
        assert!(actor_loss(&m, &m, &[0.0], &[1.0, 1.0], 0.0, LogDensity::Exact).is_err());
        assert!(critic_loss(&m, &[0.0, 0.0, 0.0]).is_err());
    }
}
