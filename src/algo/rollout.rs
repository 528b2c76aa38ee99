//! Rollout storage: what A2C collects in one rollout, step-major over its environments, and
//! the advantage estimates computed from it.

use crate::cluster::Cluster;

/// One rollout of `n_steps` steps of `n_envs` environments. Entries are step-major: entry
/// `t * n_envs + i` is step `t` of environment `i`.
#[derive(Debug, Clone, PartialEq)]
pub struct Rollout {
    /// Observations as the networks saw them (normalised if the model normalises).
    pub observations: Vec<f64>,
    /// Observations as the environments gave them.
    pub raw_observations: Vec<f64>,
    /// Actions as stored for training.
    pub actions: Vec<f64>,
    /// Training rewards (scaled, normalised, with the truncation bootstrap added).
    pub rewards: Vec<f64>,
    /// Whether the episode ended at this step (terminated or truncated).
    pub episode_ends: Vec<bool>,
    /// `V(s_t)` at collection time.
    pub values: Vec<f64>,
    /// `V` of each environment's observation after the last step.
    pub last_values: Vec<f64>,
    /// Number of environments.
    pub n_envs: usize,
}

impl Rollout {
    /// The part of the rollout that environments `envs` collected (as if they had been a
    /// vector of their own; one rank's share of a data-parallel run's environments).
    pub fn environments(&self, envs: std::ops::Range<usize>) -> Rollout {
        let rows = self.rewards.len();
        let (n, k) = (self.n_envs, envs.len());
        let pick = |xs: &[f64]| -> Vec<f64> {
            let width = xs.len() / rows;
            (0..rows)
                .filter(|row| envs.contains(&(row % n)))
                .flat_map(|row| xs[row * width..(row + 1) * width].iter().copied())
                .collect()
        };
        let ends = (0..rows).filter(|row| envs.contains(&(row % n)));
        Rollout {
            observations: pick(&self.observations),
            raw_observations: pick(&self.raw_observations),
            actions: pick(&self.actions),
            rewards: pick(&self.rewards),
            episode_ends: ends.map(|row| self.episode_ends[row]).collect(),
            values: pick(&self.values),
            last_values: self.last_values[envs.clone()].to_vec(),
            n_envs: k,
        }
    }
}

/// Generalised advantage estimates and returns (advantage + value) for a rollout:
/// `delta_t = r_t + gamma V(s_{t+1}) (1 - end_t) - V(s_t)`,
/// `A_t = delta_t + gamma lambda (1 - end_t) A_{t+1}`.
pub fn gae(rollout: &Rollout, gamma: f64, lambda: f64) -> (Vec<f64>, Vec<f64>) {
    let n = rollout.n_envs;
    let len = rollout.rewards.len();
    let mut advantages = vec![0.0; len];
    let mut running = vec![0.0; n];
    for k in (0..len).rev() {
        let i = k % n;
        let next_value = if k + n < len {
            rollout.values[k + n]
        } else {
            rollout.last_values[i]
        };
        let continues = if rollout.episode_ends[k] { 0.0 } else { 1.0 };
        let delta = rollout.rewards[k] + gamma * next_value * continues - rollout.values[k];
        running[i] = delta + gamma * lambda * continues * running[i];
        advantages[k] = running[i];
    }
    let returns = advantages
        .iter()
        .zip(&rollout.values)
        .map(|(a, v)| a + v)
        .collect();
    (advantages, returns)
}

/// Subtracts from each advantage (step-major over `n_envs` environments of this rank, as
/// [`gae`] returns them) the mean of the other environments' advantages at the same step,
/// over the environments of every rank in `cluster`: with `K` environments and a step's sum
/// `S`, `A_i` becomes `A_i - (S - A_i) / (K - 1)`. Nothing changes with fewer than two
/// environments.
///
/// This is the leave-one-out baseline of Kool, van Hoof and Welling ("Buy 4 REINFORCE
/// samples, get a baseline for free!", 2019). The other environments' advantages do not
/// depend on this environment's action, so the policy gradient stays unbiased; where the
/// environments were started alike (the collector's `group_baseline`) and share a state,
/// what the step's rewards have in common, such as the market's move on a day all the games
/// play, leaves the update, and what is left is what each environment's own action changed.
pub fn subtract_group_baseline(advantages: &mut [f64], n_envs: usize, cluster: &Cluster) {
    let steps = advantages.len() / n_envs;
    // The count of environments, then each step's sum, over every rank.
    let mut sums = vec![n_envs as f64];
    sums.extend(
        advantages
            .chunks_exact(n_envs)
            .map(|step| step.iter().sum::<f64>()),
    );
    cluster.sum_f64(&mut sums);
    let envs = sums[0];
    if envs < 2.0 {
        return;
    }
    for (step, total) in advantages.chunks_exact_mut(n_envs).zip(&sums[1..=steps]) {
        for a in step {
            *a -= (total - *a) / (envs - 1.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    fn rollout(rewards: Vec<f64>, ends: Vec<bool>, values: Vec<f64>, last: Vec<f64>) -> Rollout {
        let n = last.len();
        Rollout {
            observations: vec![],
            raw_observations: vec![],
            actions: vec![],
            rewards,
            episode_ends: ends,
            values,
            last_values: last,
            n_envs: n,
        }
    }

    #[test]
    fn the_group_baseline_by_hand() {
        // Three environments, two steps: step 0 sums to 9, step 1 to 3.
        let mut advantages = vec![1.0, 2.0, 6.0, 0.0, 0.0, 3.0];
        subtract_group_baseline(&mut advantages, 3, &Cluster::single());
        let expected = [1.0 - 4.0, 2.0 - 3.5, 6.0 - 1.5, -1.5, -1.5, 3.0];
        for (got, want) in advantages.iter().zip(expected) {
            assert_abs_diff_eq!(*got, want, epsilon = 1e-15);
        }
        // One environment has no others to compare with.
        let mut alone = vec![1.0, -2.0];
        subtract_group_baseline(&mut alone, 1, &Cluster::single());
        assert_eq!(alone, vec![1.0, -2.0]);
    }

    #[test]
    fn the_group_baseline_keeps_the_gradient_and_removes_the_shared_noise() {
        use rand::{Rng, SeedableRng};
        use rand_distr::StandardNormal;
        // A bandit of 8 environments: at each step a noise shared by all (s.d. 10) plus each
        // environment's own exploration `e_i` times 0.5. The score-function estimate of the
        // gradient, the mean of `e_i * A_i`, is 0.5 with or without the baseline; the
        // baseline takes the shared noise out of its variance.
        let (envs, steps, slope) = (8, 20_000, 0.5);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut noise = Vec::with_capacity(envs * steps);
        let mut rewards = Vec::with_capacity(envs * steps);
        for _ in 0..steps {
            let shared: f64 = 10.0 * rng.sample::<f64, _>(StandardNormal);
            for _ in 0..envs {
                let e: f64 = rng.sample(StandardNormal);
                noise.push(e);
                rewards.push(shared + slope * e);
            }
        }
        let estimate = |advantages: &[f64]| {
            let terms: Vec<f64> = noise.iter().zip(advantages).map(|(e, a)| e * a).collect();
            let n = terms.len() as f64;
            let mean = terms.iter().sum::<f64>() / n;
            let variance = terms.iter().map(|t| (t - mean).powi(2)).sum::<f64>() / n;
            (mean, variance)
        };
        let (plain, plain_variance) = estimate(&rewards);
        let mut centred = rewards.clone();
        subtract_group_baseline(&mut centred, envs, &Cluster::single());
        let (grouped, grouped_variance) = estimate(&centred);
        // Standard errors: about 10 / 400 = 0.025 without, 0.0015 with the baseline.
        assert_abs_diff_eq!(plain, slope, epsilon = 0.1);
        assert_abs_diff_eq!(grouped, slope, epsilon = 0.006);
        assert!(grouped_variance < 0.01 * plain_variance);
    }

    #[test]
    fn gae_with_lambda_one_is_the_discounted_n_step_return() {
        // One environment, three steps, no episode end: returns are discounted sums
        // bootstrapped from the last value.
        let r = rollout(
            vec![1.0, 2.0, 3.0],
            vec![false; 3],
            vec![0.5, 0.25, 0.125],
            vec![10.0],
        );
        let (adv, ret) = gae(&r, 0.9, 1.0);
        let g2 = 3.0 + 0.9 * 10.0;
        let g1 = 2.0 + 0.9 * g2;
        let g0 = 1.0 + 0.9 * g1;
        for (got, want) in ret.iter().zip([g0, g1, g2]) {
            assert_abs_diff_eq!(*got, want, epsilon = 1e-12);
        }
        assert_abs_diff_eq!(adv[0], g0 - 0.5, epsilon = 1e-12);
    }

    #[test]
    fn gae_with_lambda_zero_is_the_one_step_td_error_and_stops_at_episode_ends() {
        let r = rollout(
            vec![1.0, 2.0],
            vec![true, false],
            vec![0.5, 0.25],
            vec![4.0],
        );
        let (adv, _) = gae(&r, 0.9, 0.0);
        assert_abs_diff_eq!(adv[0], 1.0 - 0.5, epsilon = 1e-12);
        assert_abs_diff_eq!(adv[1], 2.0 + 0.9 * 4.0 - 0.25, epsilon = 1e-12);
        // With lambda 0.5 the first advantage still does not see past the episode end.
        let (adv, _) = gae(&r, 0.9, 0.5);
        assert_abs_diff_eq!(adv[0], 0.5, epsilon = 1e-12);
    }

    #[test]
    fn a_part_of_a_rollout_is_what_its_environments_collected() {
        // Three environments, two steps; each row's reward names its step and environment.
        let mut r = rollout(
            vec![0.0, 1.0, 2.0, 10.0, 11.0, 12.0],
            vec![false, true, false, false, false, true],
            vec![0.5; 6],
            vec![7.0, 8.0, 9.0],
        );
        r.actions = r.rewards.iter().flat_map(|x| [*x, -x]).collect();
        let part = r.environments(1..3);
        assert_eq!(part.n_envs, 2);
        assert_eq!(part.rewards, vec![1.0, 2.0, 11.0, 12.0]);
        assert_eq!(
            part.actions,
            vec![1.0, -1.0, 2.0, -2.0, 11.0, -11.0, 12.0, -12.0]
        );
        assert_eq!(part.episode_ends, vec![true, false, false, true]);
        assert_eq!(part.last_values, vec![8.0, 9.0]);
        // GAE of the part equals GAE of the whole at those environments.
        let (whole, _) = gae(&r, 0.9, 0.95);
        let (mine, _) = gae(&part, 0.9, 0.95);
        assert_eq!(mine, vec![whole[1], whole[2], whole[4], whole[5]]);
    }

    #[test]
    fn gae_keeps_environments_apart() {
        // Two environments interleaved step-major: env 0 gets rewards 1, 1; env 1 gets 0, 0.
        let r = rollout(
            vec![1.0, 0.0, 1.0, 0.0],
            vec![false; 4],
            vec![0.0; 4],
            vec![0.0, 0.0],
        );
        let (_, ret) = gae(&r, 0.5, 1.0);
        assert_eq!(ret, vec![1.5, 0.0, 1.0, 0.0]);
    }
}
