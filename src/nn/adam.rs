//! Adam, as the reference framework (Keras) computes it.
//!
//! Written here rather than taken from `candle_nn::AdamW` for two reasons: Keras puts epsilon
//! outside the bias correction (`theta -= alpha * m / (sqrt(v) + eps)` with
//! `alpha = lr * sqrt(1 - beta2^t) / (1 - beta1^t)`), where candle and PyTorch divide by
//! `sqrt(v_hat) + eps`, and the `book` preset must match the reference; and a batch-of-one
//! training step is dominated by per-operation overhead, so updating each variable in one pass
//! over plain memory is several times faster than a dozen tensor operations per variable.

use candle_core::{backprop::GradStore, DType, Result, Tensor, Var, WithDType};
use serde::{Deserialize, Serialize};

/// Adam's hyperparameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdamSettings {
    /// Learning rate.
    pub lr: f64,
    /// Decay of the first-moment estimate.
    pub beta1: f64,
    /// Decay of the second-moment estimate.
    pub beta2: f64,
    /// Added to `sqrt(v)` in the denominator.
    pub eps: f64,
}

/// The Adam optimiser over a fixed list of variables.
#[derive(Debug)]
pub struct Adam {
    vars: Vec<Var>,
    first_moments: Vec<Vec<f64>>,
    second_moments: Vec<Vec<f64>>,
    settings: AdamSettings,
    steps: u64,
}

impl Adam {
    /// An optimiser for `vars` with zero moment estimates.
    pub fn new(vars: Vec<Var>, settings: AdamSettings) -> Self {
        let zeros = || vars.iter().map(|v| vec![0.0; v.elem_count()]).collect();
        Self {
            first_moments: zeros(),
            second_moments: zeros(),
            vars,
            settings,
            steps: 0,
        }
    }

    /// The hyperparameters.
    pub fn settings(&self) -> AdamSettings {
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

    /// Applies one update from the gradients in `grads`. A variable without a gradient (it did
    /// not take part in the loss) is left unchanged, and so are its moments.
    pub fn step(&mut self, grads: &GradStore) -> Result<()> {
        self.steps += 1;
        let AdamSettings {
            lr,
            beta1,
            beta2,
            eps,
        } = self.settings;
        let t = self.steps as i32;
        let alpha = lr * (1.0 - beta2.powi(t)).sqrt() / (1.0 - beta1.powi(t));
        let moments = self.first_moments.iter_mut().zip(&mut self.second_moments);
        for (var, (m, v)) in self.vars.iter().zip(moments) {
            let Some(grad) = grads.get(var.as_tensor()) else {
                continue;
            };
            let update = Update {
                alpha,
                beta1,
                beta2,
                eps,
            };
            let new_value = match var.dtype() {
                DType::F32 => update.apply::<f32>(var, grad, m, v)?,
                DType::F64 => update.apply::<f64>(var, grad, m, v)?,
                other => {
                    return Err(candle_core::Error::UnsupportedDTypeForOp(other, "adam"));
                }
            };
            var.set(&new_value)?;
        }
        Ok(())
    }
}

/// The constants of one Adam update.
struct Update {
    alpha: f64,
    beta1: f64,
    beta2: f64,
    eps: f64,
}

impl Update {
    fn apply<T: WithDType>(
        &self,
        var: &Var,
        grad: &Tensor,
        m: &mut [f64],
        v: &mut [f64],
    ) -> Result<Tensor> {
        let mut theta: Vec<T> = var.flatten_all()?.to_vec1()?;
        let grad: Vec<T> = grad.flatten_all()?.to_vec1()?;
        for (((theta, g), m), v) in theta.iter_mut().zip(&grad).zip(m).zip(v) {
            let g = g.to_f64();
            *m += (g - *m) * (1.0 - self.beta1);
            *v += (g * g - *v) * (1.0 - self.beta2);
            let step = self.alpha * *m / (v.sqrt() + self.eps);
            *theta = T::from_f64(theta.to_f64() - step);
        }
        Tensor::from_vec(theta, var.shape(), var.device())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use candle_core::Device;

    fn settings() -> AdamSettings {
        AdamSettings {
            lr: 0.1,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-7,
        }
    }

    #[test]
    fn two_steps_match_the_keras_formula_computed_by_hand() {
        let x = Var::new(&[1.0f64, -2.0], &Device::Cpu).unwrap();
        let mut adam = Adam::new(vec![x.clone()], settings());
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
        let mut adam = Adam::new(vec![x.clone()], settings());
        let loss = x.as_tensor().sqr().unwrap().sum_all().unwrap();
        adam.step(&loss.backward().unwrap()).unwrap();
        let got: Vec<f32> = x.to_vec1().unwrap();
        assert_abs_diff_eq!(got[0], 2.9, epsilon = 1e-5);
        assert_abs_diff_eq!(got[1], -4.9, epsilon = 1e-5);
    }

    #[test]
    fn a_variable_outside_the_loss_is_left_alone() {
        let used = Var::new(&[1.0f64], &Device::Cpu).unwrap();
        let unused = Var::new(&[7.0f64], &Device::Cpu).unwrap();
        let mut adam = Adam::new(vec![used.clone(), unused.clone()], settings());
        let loss = used.as_tensor().sqr().unwrap().sum_all().unwrap();
        adam.step(&loss.backward().unwrap()).unwrap();
        assert_eq!(unused.to_vec1::<f64>().unwrap(), vec![7.0]);
    }
}
