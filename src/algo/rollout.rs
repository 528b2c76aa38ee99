//! Rollout storage: what A2C collects in one rollout, step-major over its environments, and
//! the advantage estimates computed from it.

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
