//! Gradient-descent optimisers: Adam, as the reference framework (Keras) computes it, and
//! RMSprop, as PyTorch (and so Stable-Baselines3's A2C) computes it.
//!
//! Written here rather than taken from `candle_nn` for two reasons: Keras puts Adam's epsilon
//! outside the bias correction (`theta -= alpha * m / (sqrt(v) + eps)` with
//! `alpha = lr * sqrt(1 - beta2^t) / (1 - beta1^t)`), where candle and PyTorch divide by
//! `sqrt(v_hat) + eps`, and the `book` preset must match the reference; and a batch-of-one
//! training step is dominated by per-operation overhead, so updating each variable in one pass
//! over plain memory is several times faster than a dozen tensor operations per variable.
//!
//! The optimiser can also apply gradients that were computed on *another* copy of the model
//! (A3C's workers), given in the order of its variables, scaled by a factor (gradient-norm
//! clipping).

use super::cpu::storage_slice;
use candle_core::{
    backprop::GradStore, CpuStorage, DType, InplaceOp1, Layout, Result, Tensor, Var, WithDType,
};
use serde::{Deserialize, Serialize};
use std::cell::RefCell;

/// Which update rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OptimizerKind {
    /// Adam with Keras's epsilon placement.
    Adam,
    /// RMSprop as PyTorch computes it (no momentum, no centring).
    Rmsprop,
}

/// An update rule with its decay rates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum UpdateRule {
    /// Adam with Keras's epsilon placement.
    Adam {
        /// Decay of the first-moment estimate.
        beta1: f64,
        /// Decay of the second-moment estimate.
        beta2: f64,
    },
    /// RMSprop as PyTorch computes it (no momentum, no centring).
    Rmsprop {
        /// Decay of the squared-gradient average (PyTorch's `alpha`).
        alpha: f64,
    },
}

/// An optimiser's hyperparameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OptimizerSettings {
    /// The update rule and its decay rates.
    pub rule: UpdateRule,
    /// Learning rate.
    pub lr: f64,
    /// Added to the root of the second moment in the denominator.
    pub eps: f64,
}

/// A gradient or a parameter that became NaN or infinite. A non-finite gradient is found before
/// the update changes anything; a non-finite new value (only an absurd learning rate makes
/// one) is found once written, after the variables before it were updated, so the optimiser
/// and its model are then to be thrown away (the training loops stop, and the run's last
/// checkpoint is intact). Carried inside [`candle_core::Error::WrappedContext`], so that callers can tell it
/// from other failures and name the step.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("non-finite {quantity}")]
pub struct NonFinite {
    /// What became non-finite, e.g. "gradient of actor.hidden.0.weight" or "critic loss".
    pub quantity: String,
}

impl NonFinite {
    /// The error for `quantity`.
    pub fn error(quantity: impl Into<String>) -> candle_core::Error {
        candle_core::Error::WrappedContext {
            wrapped: Box::new(NonFinite {
                quantity: quantity.into(),
            }),
            context: String::new(),
        }
    }

    /// The [`NonFinite`] inside `error`, if that is what it is.
    pub fn find(error: &candle_core::Error) -> Option<&NonFinite> {
        crate::error::find_wrapped(error)
    }
}

/// The state of an optimiser that a resumed run needs: step count, learning rate and the
/// moment estimates of every variable, in order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OptimizerState {
    /// Updates applied so far.
    pub steps: u64,
    /// The current learning rate.
    pub lr: f64,
    /// First-moment estimates (Adam), one vector per variable.
    pub first_moments: Vec<Vec<f64>>,
    /// Second-moment estimates, one vector per variable.
    pub second_moments: Vec<Vec<f64>>,
}

/// An optimiser over a fixed list of variables.
#[derive(Debug)]
pub struct Optimizer {
    vars: Vec<Var>,
    names: Vec<String>,
    first_moments: Vec<Vec<f64>>,
    second_moments: Vec<Vec<f64>>,
    settings: OptimizerSettings,
    steps: u64,
}

impl Optimizer {
    /// An optimiser for `vars` with zero moment estimates.
    pub fn new(vars: Vec<Var>, settings: OptimizerSettings) -> Self {
        let zeros = || vars.iter().map(|v| vec![0.0; v.elem_count()]).collect();
        Self {
            first_moments: zeros(),
            second_moments: zeros(),
            names: (0..vars.len()).map(|i| format!("variable {i}")).collect(),
            vars,
            settings,
            steps: 0,
        }
    }

    /// An optimiser for named variables (the names appear in error messages).
    pub fn named(vars: Vec<(String, Var)>, settings: OptimizerSettings) -> Self {
        let (names, vars): (Vec<String>, Vec<Var>) = vars.into_iter().unzip();
        Self::new(vars, settings).with_names(names)
    }

    /// Names the variables (in order) for error messages.
    pub fn with_names(mut self, names: Vec<String>) -> Self {
        if names.len() == self.vars.len() {
            self.names = names;
        }
        self
    }

    /// The state a resumed run needs.
    pub fn state(&self) -> OptimizerState {
        OptimizerState {
            steps: self.steps,
            lr: self.settings.lr,
            first_moments: self.first_moments.clone(),
            second_moments: self.second_moments.clone(),
        }
    }

    /// Restores a state saved by [`Optimizer::state`] for the same variables.
    pub fn restore(&mut self, state: OptimizerState) -> std::result::Result<(), String> {
        let sizes: Vec<usize> = self.vars.iter().map(|v| v.elem_count()).collect();
        let fits = |moments: &[Vec<f64>]| {
            moments.len() == sizes.len() && moments.iter().zip(&sizes).all(|(m, n)| m.len() == *n)
        };
        if !fits(&state.first_moments) || !fits(&state.second_moments) {
            return Err("optimizer state does not match the network's variables".into());
        }
        self.steps = state.steps;
        self.settings.lr = state.lr;
        self.first_moments = state.first_moments;
        self.second_moments = state.second_moments;
        Ok(())
    }

    /// The hyperparameters.
    pub fn settings(&self) -> OptimizerSettings {
        self.settings
    }

    /// Changes the learning rate (for schedules).
    pub fn set_learning_rate(&mut self, lr: f64) {
        self.settings.lr = lr;
    }

    /// Number of updates applied so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The variables, in the order [`Optimizer::apply`] expects gradients.
    pub fn vars(&self) -> &[Var] {
        &self.vars
    }

    /// The gradients of this optimiser's variables in `grads`, in variable order.
    pub fn gradients(&self, grads: &GradStore) -> Vec<Option<Tensor>> {
        self.vars
            .iter()
            .map(|v| grads.get(v.as_tensor()).cloned())
            .collect()
    }

    /// Applies one update from the gradients in `grads`.
    pub fn step(&mut self, grads: &GradStore) -> Result<()> {
        let gradients = self.gradients(grads);
        self.apply(&gradients, 1.0)
    }

    /// Applies one update from `gradients` (one per variable, in order), each multiplied by
    /// `scale`. A variable without a gradient (it did not take part in the loss) is left
    /// unchanged, and so are its moments. If a gradient is not finite, nothing is changed and
    /// the error is a [`NonFinite`]; a new value that is not finite is a [`NonFinite`] too,
    /// found after it was written (see there).
    ///
    /// The new values are written in place, into each variable's own storage, which must be on
    /// the CPU (as every kernel of this crate's own operations is).
    pub fn apply(&mut self, gradients: &[Option<Tensor>], scale: f64) -> Result<()> {
        if gradients.len() != self.vars.len() {
            return Err(candle_core::Error::Msg(format!(
                "optimizer: {} gradients for {} variables",
                gradients.len(),
                self.vars.len()
            )));
        }
        let t = (self.steps + 1) as i32;
        let OptimizerSettings { rule, lr, eps } = self.settings;
        let rule = match rule {
            UpdateRule::Adam { beta1, beta2 } => Rule::Adam {
                alpha: lr * (1.0 - beta2.powi(t)).sqrt() / (1.0 - beta1.powi(t)),
                beta1,
                beta2,
                eps,
            },
            UpdateRule::Rmsprop { alpha } => Rule::Rmsprop { lr, alpha, eps },
        };
        // Every gradient is read and checked before anything changes, so a non-finite one (or
        // one of the wrong size) leaves the weights and moments as they were. The values are
        // read where the gradient keeps them, not copied out.
        let mut checked = Vec::with_capacity(self.vars.len());
        for (k, (var, grad)) in self.vars.iter().zip(gradients).enumerate() {
            let Some(grad) = grad else {
                continue;
            };
            let name = &self.names[k];
            if grad.dtype() != var.dtype() || !matches!(var.dtype(), DType::F32 | DType::F64) {
                return Err(candle_core::Error::Msg(format!(
                    "optimizer: {name} is {:?} but its gradient {:?}",
                    var.dtype(),
                    grad.dtype()
                )));
            }
            if grad.elem_count() != var.elem_count() {
                return Err(candle_core::Error::Msg(format!(
                    "optimizer: {name} has {} values but its gradient {}",
                    var.elem_count(),
                    grad.elem_count()
                )));
            }
            if !var.is_contiguous() {
                return Err(candle_core::Error::Msg(format!(
                    "optimizer: {name} is not contiguous"
                )));
            }
            // A gradient can be a broadcast view; the update reads plain values.
            let grad = grad.contiguous()?;
            if !with_values(&grad, |values| values.all_finite(scale))? {
                return Err(NonFinite::error(format!("gradient of {name}")));
            }
            checked.push((k, grad));
        }
        for (k, grad) in checked {
            let update = InPlace {
                name: &self.names[k],
                grad: &grad,
                rule: &rule,
                scale,
                moments: RefCell::new((&mut self.first_moments[k], &mut self.second_moments[k])),
            };
            self.vars[k].inplace_op1(&update)?;
        }
        self.steps += 1;
        Ok(())
    }
}

/// One variable's update as a candle in-place operation, which computes the new values where
/// the variable keeps them: no copy of the values out, no new tensor, no copy back (what
/// reading them and `Var::set` cost; the trading agent's trunk has 156k values, updated by
/// both of the book's optimisers every step).
struct InPlace<'a> {
    /// The variable's name, for errors.
    name: &'a str,
    /// Its gradient, contiguous and checked.
    grad: &'a Tensor,
    rule: &'a Rule,
    /// The factor on the gradient.
    scale: f64,
    /// Its first and second moments (`cpu_fwd` only gets `&self`).
    moments: RefCell<(&'a mut Vec<f64>, &'a mut Vec<f64>)>,
}

impl InplaceOp1 for InPlace<'_> {
    fn name(&self) -> &'static str {
        "optimizer-update"
    }

    fn cpu_fwd(&self, storage: &mut CpuStorage, layout: &Layout) -> Result<()> {
        // `apply` checked the layout, the size and the type; these errors cannot happen.
        let (start, end) = layout.contiguous_offsets().ok_or_else(|| {
            candle_core::Error::Msg(format!("optimizer: {} is not contiguous", self.name))
        })?;
        let mut moments = self.moments.borrow_mut();
        let (m, v) = &mut *moments;
        let finite = with_values(self.grad, |grad| match (storage, grad) {
            (CpuStorage::F32(theta), Grad::F32(g)) => Ok(update(
                self.rule,
                &mut theta[start..end],
                g,
                self.scale,
                m,
                v,
            )),
            (CpuStorage::F64(theta), Grad::F64(g)) => Ok(update(
                self.rule,
                &mut theta[start..end],
                g,
                self.scale,
                m,
                v,
            )),
            _ => Err(candle_core::Error::Msg(format!(
                "optimizer: {} and its gradient differ in type",
                self.name
            ))),
        })??;
        if !finite {
            return Err(NonFinite::error(format!("value of {}", self.name)));
        }
        Ok(())
    }
}

/// The Euclidean norm of all `gradients` together (for gradient-norm clipping).
pub fn global_norm(gradients: &[Option<Tensor>]) -> Result<f64> {
    let mut total = 0.0;
    for g in gradients.iter().flatten() {
        total += with_values(g, |values| values.sum_of_squares())?;
    }
    Ok(total.sqrt())
}

/// A gradient's values, where its tensor keeps them.
enum Grad<'a> {
    F32(&'a [f32]),
    F64(&'a [f64]),
}

impl Grad<'_> {
    /// The sum of the squares in f64, added in order from 0: what candle's f64 `sum_all` of
    /// `to_dtype(F64)?.sqr()` gives, without the three tensors.
    fn sum_of_squares(&self) -> f64 {
        let add = |sum: f64, x: f64| sum + x * x;
        match self {
            Grad::F32(g) => g.iter().fold(0.0, |sum, &x| add(sum, f64::from(x))),
            Grad::F64(g) => g.iter().fold(0.0, |sum, &x| add(sum, x)),
        }
    }

    /// Whether every entry, times `scale`, is finite. Every entry is read (no early exit),
    /// which lets the compiler vectorise the loop: gradients are almost always finite.
    fn all_finite(&self, scale: f64) -> bool {
        let finite = |ok: bool, x: f64| ok & (x * scale).is_finite();
        match self {
            Grad::F32(g) => g.iter().fold(true, |ok, &x| finite(ok, f64::from(x))),
            Grad::F64(g) => g.iter().fold(true, |ok, &x| finite(ok, x)),
        }
    }
}

/// `f` of the values of `grad`, a contiguous f32 or f64 tensor on the CPU, read in place.
fn with_values<R>(grad: &Tensor, f: impl FnOnce(Grad<'_>) -> R) -> Result<R> {
    let (storage, layout) = grad.storage_and_layout();
    let count = grad.elem_count();
    let (op, what) = ("optimizer", "gradient");
    Ok(match grad.dtype() {
        DType::F32 => f(Grad::F32(storage_slice(&storage, layout, count, op, what)?)),
        DType::F64 => f(Grad::F64(storage_slice(&storage, layout, count, op, what)?)),
        other => {
            return Err(candle_core::Error::UnsupportedDTypeForOp(
                other,
                "optimizer",
            ))
        }
    })
}

/// Applies `rule` to every element, with AVX2 and FMA where the processor has them (the
/// loop is the same; only the instructions the compiler may use differ, and the default
/// x86-64 target allows neither). The moments are kept in f64. Returns whether every new
/// value is finite.
fn update<T: WithDType>(
    rule: &Rule,
    theta: &mut [T],
    grad: &[T],
    scale: f64,
    m: &mut [f64],
    v: &mut [f64],
) -> bool {
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
        // SAFETY: the processor supports the features the function is compiled for.
        return unsafe { update_avx2(rule, theta, grad, scale, m, v) };
    }
    update_portable(rule, theta, grad, scale, m, v)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn update_avx2<T: WithDType>(
    rule: &Rule,
    theta: &mut [T],
    grad: &[T],
    scale: f64,
    m: &mut [f64],
    v: &mut [f64],
) -> bool {
    update_portable(rule, theta, grad, scale, m, v)
}

/// One loop per rule, with no early exit, so that the compiler vectorises it; returns
/// whether every new value is finite (checked in the same pass).
#[inline(always)]
fn update_portable<T: WithDType>(
    rule: &Rule,
    theta: &mut [T],
    grad: &[T],
    scale: f64,
    m: &mut [f64],
    v: &mut [f64],
) -> bool {
    let elements = theta.iter_mut().zip(grad).zip(m).zip(v);
    let mut finite = true;
    let mut set = |theta: &mut T, new: f64| {
        let new = T::from_f64(new);
        finite &= new.to_f64().is_finite();
        *theta = new;
    };
    match *rule {
        Rule::Adam {
            alpha,
            beta1,
            beta2,
            eps,
        } => {
            for (((theta, g), m), v) in elements {
                let g = g.to_f64() * scale;
                *m += (g - *m) * (1.0 - beta1);
                *v += (g * g - *v) * (1.0 - beta2);
                set(theta, theta.to_f64() - alpha * *m / (v.sqrt() + eps));
            }
        }
        Rule::Rmsprop { lr, alpha, eps } => {
            for (((theta, g), _), v) in elements {
                let g = g.to_f64() * scale;
                *v = alpha * *v + (1.0 - alpha) * g * g;
                set(theta, theta.to_f64() - lr * g / (v.sqrt() + eps));
            }
        }
    }
    finite
}

/// The constants of one update.
enum Rule {
    Adam {
        alpha: f64,
        beta1: f64,
        beta2: f64,
        eps: f64,
    },
    Rmsprop {
        lr: f64,
        alpha: f64,
        eps: f64,
    },
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use candle_core::Device;

    fn settings() -> OptimizerSettings {
        OptimizerSettings {
            rule: UpdateRule::Adam {
                beta1: 0.9,
                beta2: 0.999,
            },
            lr: 0.1,
            eps: 1e-7,
        }
    }

    #[test]
    fn two_steps_match_the_keras_formula_computed_by_hand() {
        let x = Var::new(&[1.0f64, -2.0], &Device::Cpu).unwrap();
        let mut adam = Optimizer::new(vec![x.clone()], settings());
        // loss = sum(x^2) -> grad = 2x.
        let mut expected = [1.0f64, -2.0];
        let (mut m, mut v) = ([0.0f64; 2], [0.0f64; 2]);
        for t in 1..=2 {
            let loss = x.as_tensor().sqr().unwrap().sum_all().unwrap();
            adam.step(&loss.backward().unwrap()).unwrap();
            let alpha = 0.1 * (1.0 - 0.999f64.powi(t)).sqrt() / (1.0 - 0.9f64.powi(t));
            for i in 0..2 {
                let g = 2.0 * expected[i];
                m[i] = 0.9 * m[i] + 0.1 * g;
                v[i] = 0.999 * v[i] + 0.001 * g * g;
                expected[i] -= alpha * m[i] / (v[i].sqrt() + 1e-7);
            }
        }
        let got: Vec<f64> = x.to_vec1().unwrap();
        assert_abs_diff_eq!(got[0], expected[0], epsilon = 1e-14);
        assert_abs_diff_eq!(got[1], expected[1], epsilon = 1e-14);
        assert_eq!(adam.steps(), 2);
    }

    #[test]
    fn first_step_moves_each_coordinate_by_about_the_learning_rate() {
        // With zero moments, step one is lr * g / (|g| + eps / sqrt(1 - beta2)).
        let x = Var::new(&[3.0f32, -5.0], &Device::Cpu).unwrap();
        let mut adam = Optimizer::new(vec![x.clone()], settings());
        let loss = x.as_tensor().sqr().unwrap().sum_all().unwrap();
        adam.step(&loss.backward().unwrap()).unwrap();
        let got: Vec<f32> = x.to_vec1().unwrap();
        assert_abs_diff_eq!(got[0], 2.9, epsilon = 1e-5);
        assert_abs_diff_eq!(got[1], -4.9, epsilon = 1e-5);
    }

    #[test]
    fn rmsprop_matches_the_pytorch_formula_and_scale_multiplies_the_gradient() {
        let x = Var::new(&[2.0f64], &Device::Cpu).unwrap();
        let rms = OptimizerSettings {
            rule: UpdateRule::Rmsprop { alpha: 0.99 },
            lr: 0.01,
            eps: 1e-5,
        };
        let mut opt = Optimizer::new(vec![x.clone()], rms);
        let (mut expected, mut sq) = (2.0f64, 0.0f64);
        for _ in 0..3 {
            let loss = x.as_tensor().sqr().unwrap().sum_all().unwrap();
            let grads = opt.gradients(&loss.backward().unwrap());
            opt.apply(&grads, 0.5).unwrap();
            let g = 0.5 * 2.0 * expected;
            sq = 0.99 * sq + 0.01 * g * g;
            expected -= 0.01 * g / (sq.sqrt() + 1e-5);
        }
        assert_abs_diff_eq!(x.to_vec1::<f64>().unwrap()[0], expected, epsilon = 1e-14);
    }

    #[test]
    fn a_value_that_overflows_is_named() {
        let a = Var::new(&[f64::MAX / 2.0, 2.0], &Device::Cpu).unwrap();
        let huge = OptimizerSettings {
            lr: f64::MAX,
            ..settings()
        };
        let mut opt = Optimizer::new(vec![a.clone()], huge).with_names(vec!["a".into()]);
        let grads = [Some(Tensor::new(&[-1.0f64, -1.0], &Device::Cpu).unwrap())];
        let err = opt.apply(&grads, 1.0).unwrap_err();
        assert_eq!(NonFinite::find(&err).unwrap().quantity, "value of a");
        assert_eq!(opt.steps(), 0);
        // Found once written (see `NonFinite`): the variable holds the overflowed value.
        let values: Vec<f64> = a.to_vec1().unwrap();
        assert!(values[0].is_infinite() && values[1].is_finite());
    }

    #[test]
    fn a_non_finite_gradient_changes_nothing_and_is_named() {
        let a = Var::new(&[1.0f64], &Device::Cpu).unwrap();
        let b = Var::new(&[2.0f64], &Device::Cpu).unwrap();
        let mut opt = Optimizer::new(vec![a.clone(), b.clone()], settings())
            .with_names(vec!["a".into(), "b".into()]);
        let grads = [
            Some(Tensor::new(&[1.0f64], &Device::Cpu).unwrap()),
            Some(Tensor::new(&[f64::NAN], &Device::Cpu).unwrap()),
        ];
        let err = opt.apply(&grads, 1.0).unwrap_err();
        assert_eq!(NonFinite::find(&err).unwrap().quantity, "gradient of b");
        assert_eq!(a.to_vec1::<f64>().unwrap(), vec![1.0]);
        assert_eq!(opt.steps(), 0);
        assert_eq!(opt.state().first_moments, vec![vec![0.0], vec![0.0]]);
    }

    #[test]
    fn state_round_trips_and_a_restored_optimizer_continues_identically() {
        let run = |x: &Var, opt: &mut Optimizer| {
            let loss = x.as_tensor().sqr().unwrap().sum_all().unwrap();
            opt.step(&loss.backward().unwrap()).unwrap();
        };
        let x = Var::new(&[1.0f64, -2.0], &Device::Cpu).unwrap();
        let mut opt = Optimizer::new(vec![x.clone()], settings());
        run(&x, &mut opt);
        let saved = opt.state();
        let y = Var::new(x.to_vec1::<f64>().unwrap().as_slice(), &Device::Cpu).unwrap();
        let mut restored = Optimizer::new(vec![y.clone()], settings());
        restored.restore(saved).unwrap();
        run(&x, &mut opt);
        run(&y, &mut restored);
        assert_eq!(x.to_vec1::<f64>().unwrap(), y.to_vec1::<f64>().unwrap());
        let mut wrong =
            Optimizer::new(vec![Var::new(&[0.0f64], &Device::Cpu).unwrap()], settings());
        assert!(wrong.restore(opt.state()).is_err());
    }

    #[test]
    fn global_norm_spans_every_gradient() {
        let a = Tensor::new(&[3.0f64], &Device::Cpu).unwrap();
        let b = Tensor::new(&[[4.0f32, 12.0]], &Device::Cpu).unwrap();
        assert_abs_diff_eq!(
            global_norm(&[Some(a), None, Some(b)]).unwrap(),
            13.0,
            epsilon = 1e-12
        );
    }

    #[test]
    fn global_norm_adds_the_squares_as_candle_sums_them() {
        // candle's own f64 reduction of the squares, tensor by tensor, is the reference: the
        // norm read in place must equal it to the bit (clipped runs stay as they were).
        let device = Device::Cpu;
        let a = Tensor::randn(0f32, 3.0, (37, 64), &device).unwrap();
        let b = Tensor::randn(0f64, 1e-3, 1001, &device).unwrap();
        let c = Tensor::randn(0f32, 1e4, 5, &device).unwrap();
        let gradients = [Some(a), Some(b), None, Some(c)];
        let mut total = 0.0;
        for g in gradients.iter().flatten() {
            let squares = g.to_dtype(DType::F64).unwrap().sqr().unwrap();
            total += squares.sum_all().unwrap().to_scalar::<f64>().unwrap();
        }
        assert_eq!(global_norm(&gradients).unwrap(), total.sqrt());
    }

    #[test]
    fn a_variable_outside_the_loss_is_left_alone() {
        let used = Var::new(&[1.0f64], &Device::Cpu).unwrap();
        let unused = Var::new(&[7.0f64], &Device::Cpu).unwrap();
        let mut adam = Optimizer::new(vec![used.clone(), unused.clone()], settings());
        let loss = used.as_tensor().sqr().unwrap().sum_all().unwrap();
        adam.step(&loss.backward().unwrap()).unwrap();
        assert_eq!(unused.to_vec1::<f64>().unwrap(), vec![7.0]);
    }
}
