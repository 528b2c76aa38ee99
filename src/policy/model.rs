//! What the learners need of an actor-critic, whatever its networks: the [`ActorCritic`] trait.

use super::tensors::values_of;
use crate::nn::RunningMeanStd;
use candle_core::{Result, Tensor, Var};
use rand::Rng;
use rand_distr::StandardNormal;

/// A Gaussian actor-critic as the learners see it: observations in, a mean and a variance per
/// action coordinate and a state value out, and the variables each optimiser updates.
///
/// The variables fall into three groups. The actor's and the critic's are their own; the
/// *trunk* (empty for the MLP, the two LSTM layers for the trading agent) feeds both. The book
/// learner gives the trunk to both optimisers, each with the gradient of its own loss; A2C's
/// single combined loss updates it once, through the actor's optimiser.
pub trait ActorCritic: Send {
    /// Values in one observation.
    fn observation_size(&self) -> usize;

    /// Number of action coordinates.
    fn action_size(&self) -> usize;

    /// Actions lie in `[-action_bound, action_bound]`.
    fn action_bound(&self) -> f64;

    /// An input tensor (batch first) of already [`normalized`](Self::normalized)
    /// observations given row after row.
    fn input_tensor(&self, normalized: &[f64]) -> Result<Tensor>;

    /// Mean and variance, each `(batch, action_size)`, for an input tensor.
    fn policy(&self, input: &Tensor) -> Result<(Tensor, Tensor)>;

    /// State values `(batch, 1)` for an input tensor.
    fn value(&self, input: &Tensor) -> Result<Tensor>;

    /// Mean, variance and value for an input tensor, with the trunk computed once.
    fn policy_and_value(&self, input: &Tensor) -> Result<(Tensor, Tensor, Tensor)> {
        let (mean, variance) = self.policy(input)?;
        Ok((mean, variance, self.value(input)?))
    }

    /// What the rollout collector needs at an input tensor, from one forward pass: the mean,
    /// the variance and the value of [`policy_and_value`](Self::policy_and_value), and for
    /// state-dependent exploration (gSDE, see [`crate::policy::Spread::StateDependent`]) its
    /// basis: the features `(batch, latent)` the action noise is a linear function of, and
    /// the standard deviations `(latent, action_size)` of the exploration matrix's entries.
    /// The basis is `None` (the default) where each step's noise is drawn on its own
    /// ([`sample_gaussian`]).
    fn policy_value_and_basis(&self, input: &Tensor) -> Result<(Tensor, Tensor, Tensor, Basis)> {
        let (mean, variance, value) = self.policy_and_value(input)?;
        Ok((mean, variance, value, None))
    }

    /// The variables that feed both the actor and the critic, with their checkpoint names.
    fn trunk_named_vars(&self) -> Vec<(String, Var)> {
        Vec::new()
    }

    /// The actor's own variables, with their checkpoint names.
    fn actor_named_vars(&self) -> Vec<(String, Var)>;

    /// The critic's own variables, with their checkpoint names.
    fn critic_named_vars(&self) -> Vec<(String, Var)>;

    /// Every variable with its checkpoint name: trunk, actor, critic.
    fn named_vars(&self) -> Vec<(String, Var)> {
        let mut vars = self.trunk_named_vars();
        vars.extend(self.actor_named_vars());
        vars.extend(self.critic_named_vars());
        vars
    }

    /// Whether the actor and the critic share variables (a trunk).
    fn shares_weights(&self) -> bool {
        !self.trunk_named_vars().is_empty()
    }

    /// The running statistics that normalise observations, if this model normalises.
    fn observation_normalizer(&self) -> Option<&RunningMeanStd> {
        None
    }

    /// The same statistics, for a learner to update.
    fn observation_normalizer_mut(&mut self) -> Option<&mut RunningMeanStd> {
        None
    }

    /// The observations given row after row, normalised if this model normalises, as the
    /// networks see them.
    fn normalized(&self, observations: &[f64]) -> Vec<f64> {
        observations.to_vec()
    }

    /// An input tensor of raw observations given row after row.
    fn prepare(&self, observations: &[f64]) -> Result<Tensor> {
        self.input_tensor(&self.normalized(observations))
    }

    /// Mean and variance of the policy at one observation.
    fn distribution(&self, observation: &[f64]) -> Result<(Vec<f64>, Vec<f64>)> {
        let (mean, variance) = self.policy(&self.prepare(observation)?)?;
        Ok((values_of(&mean)?, values_of(&variance)?))
    }

    /// A stochastic action for one observation: the raw sample
    /// `mean + sqrt(variance) * eps` with `eps ~ N(0, 1)` drawn from `rng`, and the same sample
    /// clipped to `[-bound, bound]`.
    fn sample<R: Rng + ?Sized>(
        &self,
        observation: &[f64],
        rng: &mut R,
    ) -> Result<(Vec<f64>, Vec<f64>)> {
        let (mean, variance) = self.distribution(observation)?;
        let raw = sample_gaussian(&mean, &variance, rng);
        let clipped = self.clip(&raw);
        Ok((raw, clipped))
    }

    /// An action for one observation: the mean (clipped) when `deterministic`, otherwise a
    /// clipped sample drawn with `rng`.
    fn act<R: Rng + ?Sized>(
        &self,
        observation: &[f64],
        deterministic: bool,
        rng: &mut R,
    ) -> Result<Vec<f64>> {
        if deterministic {
            let (mean, _) = self.distribution(observation)?;
            Ok(self.clip(&mean))
        } else {
            Ok(self.sample(observation, rng)?.1)
        }
    }

    /// `action` clipped into the action bounds.
    fn clip(&self, action: &[f64]) -> Vec<f64> {
        let bound = self.action_bound();
        action.iter().map(|a| a.clamp(-bound, bound)).collect()
    }

    /// Keras-style summaries of the networks.
    fn summary(&self) -> String;

    /// An independent copy: the same weights and statistics in memory of its own (A3C's
    /// workers each hold one; `clone` would share the variables' storage).
    fn deep_copy(&self) -> Result<Self>
    where
        Self: Sized;

    /// Overwrites this model's weights and observation statistics with `other`'s, which has
    /// the same shape.
    fn copy_from(&mut self, other: &Self) -> Result<()>
    where
        Self: Sized,
    {
        for ((_, mine), (_, theirs)) in self.named_vars().iter().zip(other.named_vars()) {
            mine.set(theirs.as_tensor())?;
        }
        if let (Some(mine), Some(theirs)) = (
            self.observation_normalizer_mut(),
            other.observation_normalizer(),
        ) {
            mine.clone_from(theirs);
        }
        Ok(())
    }
}

/// gSDE's exploration basis (see [`ActorCritic::policy_value_and_basis`]): the features
/// `(batch, latent)` and the standard deviations `(latent, action_size)`, or `None`.
pub type Basis = Option<(Tensor, Tensor)>;

/// One draw of the Gaussian with `mean` and `variance` per coordinate:
/// `mean + sqrt(variance) * eps`, with one `eps ~ N(0, 1)` drawn from `rng` per coordinate, in
/// order.
pub fn sample_gaussian<R: Rng + ?Sized>(mean: &[f64], variance: &[f64], rng: &mut R) -> Vec<f64> {
    mean.iter()
        .zip(variance)
        .map(|(m, v)| m + v.sqrt() * rng.sample::<f64, _>(StandardNormal))
        .collect()
}

/// gSDE's actions for a batch of rows: row `i`'s coordinate `a` is
/// `mean[i][a] + sum_j latent[i][j] * std[j][a] * draws[i][j][a]`, where `draws` holds one
/// `latent x action_size` matrix of standard normal draws per row, so that row's exploration
/// matrix is `std * draws` (elementwise). Everything is given row after row.
pub fn state_dependent_sample(
    mean: &[f64],
    latent: &[f64],
    std: &[f64],
    draws: &[f64],
    action_size: usize,
) -> Vec<f64> {
    let rows = mean.len() / action_size;
    let width = latent.len() / rows;
    let mut actions = mean.to_vec();
    // Each coordinate sums its terms in the order of j, in a register; four rows at a time, so
    // that their independent sums overlap instead of each waiting on its last addition.
    let term = |row: usize, j: usize, a: usize| {
        let k = j * action_size + a;
        latent[row * width + j] * std[k] * draws[row * width * action_size + k]
    };
    let blocks = rows / 4 * 4;
    for a in 0..action_size {
        for first in (0..blocks).step_by(4) {
            let mut sums: [f64; 4] =
                std::array::from_fn(|r| actions[(first + r) * action_size + a]);
            for j in 0..width {
                for (r, sum) in sums.iter_mut().enumerate() {
                    *sum += term(first + r, j, a);
                }
            }
            for (r, sum) in sums.into_iter().enumerate() {
                actions[(first + r) * action_size + a] = sum;
            }
        }
        for row in blocks..rows {
            let sum = &mut actions[row * action_size + a];
            for j in 0..width {
                *sum += term(row, j, a);
            }
        }
    }
    actions
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn state_dependent_samples_are_the_features_times_the_exploration_matrix() {
        // Two rows, two features, one action: row 0 is 1 + 1 * 0.5 * 1 + 2 * 2 * (-1) = -2.5,
        // row 1 is -1 + 3 * 0.5 * 2 + 0 * 2 * 5 = 2.
        let actions = state_dependent_sample(
            &[1.0, -1.0],
            &[1.0, 2.0, 3.0, 0.0],
            &[0.5, 2.0],
            &[1.0, -1.0, 2.0, 5.0],
            1,
        );
        assert_eq!(actions, vec![-2.5, 2.0]);
    }

    #[test]
    fn rows_summed_four_at_a_time_get_the_bits_of_one_row_at_a_time() {
        // Nine rows (two blocks of four and one left over), five features, two actions: each
        // coordinate must add its terms in the order of the features, as row by row does.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut normal = |n: usize| -> Vec<f64> {
            (0..n)
                .map(|_| rng.sample::<f64, _>(StandardNormal))
                .collect()
        };
        let (rows, width, actions) = (9, 5, 2);
        let (mean, latent) = (normal(rows * actions), normal(rows * width));
        let (std, draws) = (normal(width * actions), normal(rows * width * actions));
        let mut expected = mean.clone();
        for i in 0..rows {
            for j in 0..width {
                for a in 0..actions {
                    let k = j * actions + a;
                    expected[i * actions + a] +=
                        latent[i * width + j] * std[k] * draws[i * width * actions + k];
                }
            }
        }
        assert_eq!(
            state_dependent_sample(&mean, &latent, &std, &draws, actions),
            expected
        );
    }

    #[test]
    fn over_fresh_matrices_state_dependent_noise_has_the_policy_variance() {
        // Features (1, -2, 0.5) and standard deviations (0.3, 0.2, 1.0): the variance the
        // actor reports is 0.09 + 0.16 + 0.25 = 0.5.
        let (latent, std) = ([1.0, -2.0, 0.5], [0.3, 0.2, 1.0]);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = 40_000;
        let noise: Vec<f64> = (0..n)
            .map(|_| {
                let draws: Vec<f64> = (0..3).map(|_| rng.sample(StandardNormal)).collect();
                state_dependent_sample(&[0.0], &latent, &std, &draws, 1)[0]
            })
            .collect();
        let mean = noise.iter().sum::<f64>() / n as f64;
        let variance = noise.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        // The sample variance's standard error is 0.5 * sqrt(2 / n), about 0.0035.
        assert!(mean.abs() < 0.02, "{mean}");
        assert!((variance - 0.5).abs() < 0.015, "{variance}");
    }
}
