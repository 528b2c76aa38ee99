//! Running estimates of mean and variance, for observation and reward normalisation.

use crate::cluster::Cluster;
use serde::{Deserialize, Serialize};

/// Mean and (population) variance of every coordinate of a stream of vectors, merged batch by
/// batch with the parallel algorithm of Chan et al. The count starts at a tiny positive value
/// (as Stable-Baselines3 does) so that the first batch defines the estimate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunningMeanStd {
    /// Mean of each coordinate.
    pub mean: Vec<f64>,
    /// Variance of each coordinate.
    pub var: Vec<f64>,
    /// Number of vectors seen (plus the starting epsilon).
    pub count: f64,
}

impl RunningMeanStd {
    /// An estimate for vectors of `dim` coordinates: mean 0, variance 1.
    pub fn new(dim: usize) -> Self {
        Self {
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: 1e-4,
        }
    }

    /// Number of coordinates.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Merges a batch of vectors, given row after row in `rows` (`rows.len()` a multiple of
    /// the dimension).
    pub fn update(&mut self, rows: &[f64]) {
        self.update_across(rows, &Cluster::single());
    }

    /// Merges the batch that every rank's `rows` make together, so that every rank ends with
    /// the same statistics: the batch's count and sums first, then its squared deviations
    /// from its mean (the two passes of one process).
    pub fn update_across(&mut self, rows: &[f64], cluster: &Cluster) {
        let dim = self.dim();
        let mut sums = vec![(rows.len() / dim) as f64];
        sums.extend((0..dim).map(|j| rows.iter().skip(j).step_by(dim).sum::<f64>()));
        cluster.sum_f64(&mut sums);
        let n = sums[0];
        if n == 0.0 {
            return;
        }
        let means: Vec<f64> = sums[1..].iter().map(|sum| sum / n).collect();
        let mut squares: Vec<f64> = (0..dim)
            .map(|j| {
                let column = rows.iter().skip(j).step_by(dim);
                column.map(|x| (x - means[j]).powi(2)).sum::<f64>()
            })
            .collect();
        cluster.sum_f64(&mut squares);
        for j in 0..dim {
            let batch_mean = means[j];
            let batch_var = squares[j] / n;
            let delta = batch_mean - self.mean[j];
            let total = self.count + n;
            let m2 =
                self.var[j] * self.count + batch_var * n + delta * delta * self.count * n / total;
            self.mean[j] += delta * n / total;
            self.var[j] = m2 / total;
        }
        self.count += n;
    }

    /// `(x - mean) / sqrt(var + 1e-8)`, clipped to `[-clip, clip]`, coordinate by coordinate.
    pub fn normalize(&self, x: &mut [f64], clip: f64) {
        for ((x, m), v) in x.iter_mut().zip(&self.mean).zip(&self.var) {
            *x = ((*x - m) / (v + 1e-8).sqrt()).clamp(-clip, clip);
        }
    }
}

/// Scales rewards by the running standard deviation of the discounted return, as
/// Stable-Baselines3's `VecNormalize` does, one running return per environment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RewardScaler {
    /// Statistics of the discounted return.
    pub returns: RunningMeanStd,
    /// The discounted return of each environment's current episode.
    pub running: Vec<f64>,
    /// The discount of the return.
    pub gamma: f64,
}

impl RewardScaler {
    /// A scaler for `n_envs` environments.
    pub fn new(n_envs: usize, gamma: f64) -> Self {
        Self {
            returns: RunningMeanStd::new(1),
            running: vec![0.0; n_envs],
            gamma,
        }
    }

    /// Updates the statistics with one reward per environment and scales them in place
    /// (clipped to [-10, 10]); `dones` ends each environment's running return.
    pub fn scale(&mut self, rewards: &mut [f64], dones: &[bool]) {
        self.scale_across(rewards, dones, &Cluster::single());
    }

    /// The same, with the statistics of every rank's environments together (see
    /// [`RunningMeanStd::update_across`]).
    pub fn scale_across(&mut self, rewards: &mut [f64], dones: &[bool], cluster: &Cluster) {
        for (ret, r) in self.running.iter_mut().zip(rewards.iter()) {
            *ret = *ret * self.gamma + r;
        }
        self.returns.update_across(&self.running, cluster);
        let std = (self.returns.var[0] + 1e-8).sqrt();
        for r in rewards.iter_mut() {
            *r = (*r / std).clamp(-10.0, 10.0);
        }
        for (ret, done) in self.running.iter_mut().zip(dones) {
            if *done {
                *ret = 0.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn batches_merge_to_the_statistics_of_the_whole() {
        let data: Vec<f64> = (0..40)
            .map(|i| ((i * 37) % 11) as f64 - 3.0 * (i % 2) as f64)
            .collect();
        let mut rms = RunningMeanStd::new(2);
        rms.update(&data[..10]);
        rms.update(&data[10..26]);
        rms.update(&data[26..]);
        for j in 0..2 {
            let col: Vec<f64> = data.iter().skip(j).step_by(2).copied().collect();
            let mean = col.iter().sum::<f64>() / 20.0;
            let var = col.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 20.0;
            // The starting count of 1e-4 biases the estimate by about 1e-5 relative.
            assert_abs_diff_eq!(rms.mean[j], mean, epsilon = 1e-4);
            assert_abs_diff_eq!(rms.var[j], var, epsilon = 1e-3);
        }
        let mut x = [rms.mean[0], 1e9];
        rms.normalize(&mut x, 5.0);
        assert_abs_diff_eq!(x[0], 0.0, epsilon = 1e-12);
        assert_eq!(x[1], 5.0);
    }

    #[test]
    fn reward_scaler_divides_by_the_return_std_and_resets_on_done() {
        let mut s = RewardScaler::new(2, 0.5);
        let mut r = [2.0, 4.0];
        s.scale(&mut r, &[false, true]);
        // Returns [2, 4]: var 1 (from count ~2), so rewards are divided by ~1.
        assert_abs_diff_eq!(r[0], 2.0, epsilon = 1e-3);
        assert_eq!(s.running, vec![2.0, 0.0]);
    }
}
