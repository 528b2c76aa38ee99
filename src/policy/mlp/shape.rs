//! The shape of an [`MlpActorCritic`](super::MlpActorCritic): its sizes, and the choices of
//! its hidden activation, initial weights and spread.

use crate::nn::{Activation, Dense};
use candle_core::{DType, Device, Result};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// The activation of the hidden layers of the actor and of the critic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HiddenActivation {
    /// `max(x, 0)`: the reference's.
    #[default]
    Relu,
    /// `tanh(x)`: Stable-Baselines3's and CleanRL's default.
    Tanh,
}

impl HiddenActivation {
    /// The dense layer's activation.
    pub fn activation(self) -> Activation {
        match self {
            HiddenActivation::Relu => Activation::Relu,
            HiddenActivation::Tanh => Activation::Tanh,
        }
    }
}

/// How the dense layers of the actor and of the critic draw their initial weights.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WeightInit {
    /// The reference's: weights uniform in `[-sqrt(6 / inputs), sqrt(6 / inputs)]`, biases
    /// zero ([`Dense::he_uniform`]).
    #[default]
    HeUniform,
    /// PyTorch's `nn.Linear` default, Stable-Baselines3's with `ortho_init=False`: weights
    /// and biases uniform in `[-1 / sqrt(inputs), 1 / sqrt(inputs)]` ([`Dense::torch_default`]).
    TorchDefault,
    /// Stable-Baselines3's default (`ortho_init=True`): orthogonal weights
    /// ([`Dense::orthogonal`]) of gain `sqrt(2)` in the hidden layers and 1 in the heads (the
    /// mean head's then times `mean_init_scale`, SB3's 0.01), biases zero.
    Orthogonal,
}

/// Where a dense layer sits, which sets its gain under [`WeightInit::Orthogonal`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Role {
    /// A hidden layer of the actor or of the critic.
    Hidden,
    /// An output layer: the mean, variance or value head.
    Head,
}

impl WeightInit {
    /// A dense layer `name` of `inputs -> outputs` in the place `role`, drawn from `rng` this
    /// way.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn dense(
        self,
        name: &str,
        (inputs, outputs): (usize, usize),
        role: Role,
        activation: Activation,
        rng: &mut impl Rng,
        dtype: DType,
        device: &Device,
    ) -> Result<Dense> {
        match self {
            WeightInit::HeUniform => {
                Dense::he_uniform(name, inputs, outputs, activation, rng, dtype, device)
            }
            WeightInit::TorchDefault => {
                Dense::torch_default(name, inputs, outputs, activation, rng, dtype, device)
            }
            WeightInit::Orthogonal => {
                let gain = match role {
                    Role::Hidden => std::f64::consts::SQRT_2,
                    Role::Head => 1.0,
                };
                Dense::orthogonal(name, inputs, outputs, gain, activation, rng, dtype, device)
            }
        }
    }
}

/// How the actor expresses the spread of its Gaussian.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Spread {
    /// The reference: a second head `Dense(A, softplus) + 1e-4` outputs the variance, so the
    /// spread depends on the state.
    VarianceHead,
    /// A learned, state-independent log standard deviation per action coordinate (variance
    /// `exp(2 log_std)`), as Stable-Baselines3 and CleanRL use.
    LogStd,
    /// Generalised state-dependent exploration (gSDE, Raffin et al. 2021, as
    /// Stable-Baselines3's `use_sde`): the action noise is `latent . theta`, a linear function
    /// of the actor's last hidden features `latent`, with the exploration matrix `theta`
    /// (`latent x action`, entries `N(0, exp(log_std)^2)` for a learned `log_std` matrix)
    /// drawn afresh every `sde_sample_freq` steps. Given the state, the action is Gaussian
    /// with variance `sum_j latent_j^2 exp(2 log_std_j)` per coordinate (plus
    /// [`SDE_MIN_VARIANCE`]); the features enter it without gradient, as Stable-Baselines3's
    /// default (`learn_features = False`). Outside the rollout collector (a stochastic `eval`
    /// or `render`), actions are drawn from that Gaussian directly.
    StateDependent,
}

/// The shape of an [`MlpActorCritic`](super::MlpActorCritic).
#[derive(Debug, Clone, PartialEq)]
pub struct MlpShape {
    /// Length of an observation.
    pub observation_size: usize,
    /// Number of action coordinates.
    pub action_size: usize,
    /// Units of each hidden layer, input side first, for the actor and for the critic.
    pub hidden_layers: Vec<usize>,
    /// The hidden layers' activation.
    pub hidden_activation: HiddenActivation,
    /// How every dense layer draws its initial weights.
    pub weight_init: WeightInit,
    /// Actions lie in `[-action_bound, action_bound]`; the mean is `tanh(...) * action_bound`.
    pub action_bound: f64,
    /// How the spread is expressed.
    pub spread: Spread,
    /// Initial log standard deviation, for [`Spread::LogStd`] and [`Spread::StateDependent`].
    pub log_std_init: f64,
    /// Factor on the initial weights of the mean head (1: the reference; a small
    /// value starts the policy near a zero mean, away from tanh's saturation).
    pub mean_init_scale: f64,
    /// The reference's `tanh(...) * action_bound` mean; `false` leaves the mean unbounded
    /// (actions are clipped to the bounds either way), so it never saturates.
    pub squash_mean: bool,
}
