//! The reference ("book") learner of docs/reference.md section 1.
//!
//! After every environment step the transition is appended to a replay deque (the oldest is
//! dropped when it is full); then `batch_size` transitions (one in the book) are drawn uniformly
//! from the deque, and the actor and the critic each take one Adam step on them:
//!
//! - the critic regresses `V(s)` on the one-step TD target `r + gamma * V(s')`, or `r` when the
//!   transition is marked done (the book marks the time limit as done);
//! - the actor follows `advantage * grad log pi(a | s)` with `advantage = target - V(s)`, plus
//!   `entropy_coef` times the gradient of the policy's entropy.
//!
//! `V(s)` and `V(s')` come from one forward pass of the critic over the stacked states.
//!
//! When the actor and the critic share a trunk (the trading agent's LSTM layers), the book has
//! two Keras models over the same layers, each fitted with its own optimiser: the targets come
//! from the critic first; then the actor takes its step (moving the trunk), and then the
//! critic takes its step on the moved trunk. Without a shared trunk the two steps touch
//! disjoint weights, and one backward pass of the summed losses gives exactly the same
//! update.

use crate::algo::shared::{
    finite_number, finite_value, Gradients, Losses, NetworkOptimizers, OptimizationSettings,
    TrunkUpdates,
};
use crate::policy::gaussian::{actor_loss_and_derivatives, critic_mse, critic_mse_gradient};
use crate::policy::{
    actor_loss, critic_loss, values_of, ActorCritic, Heads, LogDensity, MlpActorCritic, Tape, Tapes,
};
use candle_core::{Result, Tensor};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;

/// One stored step of experience.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Transition {
    /// The observation the action was taken in.
    pub observation: Vec<f64>,
    /// The action stored for training (the book stores the clipped one).
    pub action: Vec<f64>,
    /// The scaled reward.
    pub reward: f64,
    /// The observation after the step.
    pub next_observation: Vec<f64>,
    /// Whether the learner treats the step as the end of the task (no bootstrap).
    pub done: bool,
}

/// A first-in first-out deque of transitions with a fixed capacity.
#[derive(Debug, Clone)]
pub struct ReplayBuffer {
    items: VecDeque<Transition>,
    capacity: usize,
}

impl ReplayBuffer {
    /// An empty buffer holding at most `capacity` transitions.
    pub fn new(capacity: usize) -> Self {
        Self {
            // Grows as it fills: a large capacity costs nothing until it is used.
            items: VecDeque::with_capacity(capacity.min(4096)),
            capacity,
        }
    }

    /// Appends `t`, dropping the oldest transition when the buffer is full.
    pub fn push(&mut self, t: Transition) {
        if self.items.len() == self.capacity {
            self.items.pop_front();
        }
        self.items.push_back(t);
    }

    /// Number of stored transitions.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// True when nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// The stored transitions, oldest first.
    pub fn transitions(&self) -> impl Iterator<Item = &Transition> {
        self.items.iter()
    }

    /// The transition at `index`, oldest first.
    pub fn get(&self, index: usize) -> &Transition {
        &self.items[index]
    }

    /// `count` transitions drawn uniformly with replacement.
    pub fn sample<'a>(&'a self, count: usize, rng: &mut impl Rng) -> Vec<&'a Transition> {
        (0..count)
            .map(|_| &self.items[rng.random_range(0..self.items.len())])
            .collect()
    }
}

/// The settings of the book learner (see [`crate::config::Config`] for each key).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BookSettings {
    /// Discount factor.
    pub gamma: f64,
    /// Weight of the entropy bonus.
    pub entropy_coef: f64,
    /// Transitions per update.
    pub batch_size: usize,
    /// Transitions the replay deque keeps.
    pub replay_capacity: usize,
    /// How the log-density is computed.
    pub log_density: LogDensity,
}

/// One-step TD targets and advantages: `target = r + gamma * V(s')` (just `r` when done) and
/// `advantage = target - V(s)`.
pub fn one_step_targets(
    rewards: &[f64],
    dones: &[bool],
    values: &[f64],
    next_values: &[f64],
    gamma: f64,
) -> (Vec<f64>, Vec<f64>) {
    let targets: Vec<f64> = rewards
        .iter()
        .zip(dones)
        .zip(next_values)
        .map(|((r, &done), v_next)| if done { *r } else { r + gamma * v_next })
        .collect();
    let advantages = targets.iter().zip(values).map(|(t, v)| t - v).collect();
    (targets, advantages)
}

/// The book learner: model, its two optimisers and the replay deque.
#[derive(Debug)]
pub struct BookLearner<M = MlpActorCritic> {
    /// The actor-critic being trained.
    pub model: M,
    /// The optimisers of the actor and of the critic.
    pub optimizers: NetworkOptimizers,
    /// The replay deque.
    pub replay: ReplayBuffer,
    settings: BookSettings,
}

impl<M: ActorCritic + Tapes> BookLearner<M> {
    /// A learner for `model` with `settings` and optimisers with `optimization`.
    pub fn new(model: M, settings: BookSettings, optimization: &OptimizationSettings) -> Self {
        Self {
            optimizers: NetworkOptimizers::new(&model, optimization, TrunkUpdates::Both),
            replay: ReplayBuffer::new(settings.replay_capacity),
            settings,
            model,
        }
    }

    /// Stores `transition`, then trains once on a batch drawn from the deque.
    pub fn observe_and_train(
        &mut self,
        transition: Transition,
        rng: &mut ChaCha8Rng,
    ) -> Result<Losses> {
        self.replay.push(transition);
        let batch = self.replay.sample(self.settings.batch_size, rng);
        let batch: Vec<Transition> = batch.into_iter().cloned().collect();
        self.train_on(&batch)
    }

    /// One Adam step of the actor and of the critic on `batch`.
    pub fn train_on(&mut self, batch: &[Transition]) -> Result<Losses> {
        if self.model.shares_weights() {
            return self.train_shared_on(batch);
        }
        let model = &self.model;
        let n = batch.len();
        // States s and s' stacked, so the critic sees both in one forward pass.
        let states = batch.iter().map(|t| &t.observation);
        let next_states = batch.iter().map(|t| &t.next_observation);
        let rows = stacked(states.chain(next_states));
        // On the model's tape where it has one, through candle's graph otherwise.
        if let Some(tape) = model.tape(&rows, n)? {
            let (gradients, actor, critic) = self.tape_gradients(batch, &tape)?;
            let grad_norm = self.optimizers.apply(&gradients)?;
            return Ok(Losses {
                actor,
                critic,
                entropy: None,
                grad_norm,
            });
        }
        let states = model.input_tensor(&rows)?;
        let values = model.value(&states)?;
        let v = values_of(&values)?;
        let (targets, advantages) = self.targets(batch, &v[..n], &v[n..]);
        let critic_loss = critic_loss(&values, &targets)?;
        let critic_value = finite_value(&critic_loss, "critic loss")?;
        let (mean, variance) = model.policy(&states.narrow(0, 0, n)?)?;
        let actor_loss = self.actor_loss(batch, &mean, &variance, &advantages)?;
        let actor_value = finite_value(&actor_loss, "actor loss")?;
        // The networks share no weights, so one backward pass of the sum gives each exactly
        // the gradient of its own loss, for half the graph bookkeeping of two passes.
        let grads = (&critic_loss + &actor_loss)?.backward()?;
        let gradients = self.optimizers.gradients(&grads);
        let grad_norm = self.optimizers.apply(&gradients)?;
        Ok(Losses {
            actor: actor_value,
            critic: critic_value,
            entropy: None,
            grad_norm,
        })
    }

    /// The gradients of [`train_on`](Self::train_on)'s losses from the model's `tape` of the
    /// policy at the batch's states and the values at its states and next states, and the
    /// actor's and the critic's losses, as the graph computes them (in the model's f32).
    fn tape_gradients(&self, batch: &[Transition], tape: &Tape) -> Result<(Gradients, f64, f64)> {
        let n = batch.len();
        let v = f64s(tape.values());
        let (targets, advantages) = self.targets(batch, &v[..n], &v[n..]);
        let critic = finite_number(rounded(critic_mse(&v, &targets)), "critic loss")?;
        let (actor, d_mean, d_variance) =
            self.actor_derivatives(batch, tape.mean(), tape.variance(), &advantages)?;
        // The loss is the sum of the two: each part's gradient is 1.
        let d_values = critic_mse_gradient(&v, &targets, 1.0);
        let gradients = tape.gradients(&d_mean, &d_variance, &d_values)?;
        let some = |gs: Vec<Tensor>| gs.into_iter().map(Some).collect();
        let gradients = Gradients {
            actor: some(gradients.actor),
            critic: some(gradients.critic),
        };
        Ok((gradients, actor, critic))
    }

    /// [`train_on`](Self::train_on) for a model whose actor and critic share a trunk: the
    /// targets, the actor's step, then the critic's step on the trunk the actor has moved.
    fn train_shared_on(&mut self, batch: &[Transition]) -> Result<Losses> {
        let n = batch.len();
        // States s and s' stacked: one pass of the trunk, which reads its weights once per
        // step for both, gives the policy at s, V(s) and V(s'). No loss reads the s' rows of
        // the policy, so their gradient is zero and the trunk's backward pass skips them.
        let states = batch.iter().map(|t| &t.observation);
        let next_states = batch.iter().map(|t| &t.next_observation);
        let rows = stacked(states.chain(next_states));
        // On the model's tape where it has one, through candle's graph otherwise.
        if let Some(losses) = self.train_shared_on_tape(batch, &rows)? {
            return Ok(losses);
        }
        let model = &self.model;
        let stacked_states = model.input_tensor(&rows)?;
        let (mean, variance, values) = model.policy_and_value(&stacked_states)?;
        let v = values_of(&values)?;
        let (targets, advantages) = self.targets(batch, &v[..n], &v[n..]);
        let (mean, variance) = (mean.narrow(0, 0, n)?, variance.narrow(0, 0, n)?);
        let actor_loss = self.actor_loss(batch, &mean, &variance, &advantages)?;
        let actor_value = finite_value(&actor_loss, "actor loss")?;
        self.optimizers.apply_actor(&actor_loss.backward()?)?;
        let observations = stacked_states.narrow(0, 0, n)?;
        let critic_loss = critic_loss(&self.model.value(&observations)?, &targets)?;
        let critic_value = finite_value(&critic_loss, "critic loss")?;
        self.optimizers.apply_critic(&critic_loss.backward()?)?;
        Ok(Losses {
            actor: actor_value,
            critic: critic_value,
            ..Losses::default()
        })
    }

    /// [`train_shared_on`](Self::train_shared_on) on the model's tape of the trunk and both
    /// heads over `rows` (the batch's states, then its next states): the same steps, the
    /// graph's numbers to the bit; `None` where the model has no tape.
    fn train_shared_on_tape(
        &mut self,
        batch: &[Transition],
        rows: &[f64],
    ) -> Result<Option<Losses>> {
        let Some(tape) = self.model.lstm_tape(rows, Heads::Both)? else {
            return Ok(None);
        };
        let n = batch.len();
        let v = f64s(tape.values());
        let (targets, advantages) = self.targets(batch, &v[..n], &v[n..]);
        let per_row = tape.mean().len() / (2 * n);
        let (mean, variance) = (&tape.mean()[..n * per_row], &tape.variance()[..n * per_row]);
        let (actor, mut d_mean, mut d_variance) =
            self.actor_derivatives(batch, mean, variance, &advantages)?;
        // The s' rows' policy is read by no loss: a zero gradient, as the graph's padding.
        d_mean.resize(2 * n * per_row, 0.0);
        d_variance.resize(2 * n * per_row, 0.0);
        let step = tape.gradients(Some((&d_mean, &d_variance)), None)?;
        drop(tape);
        let some = |gs: Vec<Tensor>| -> Vec<Option<Tensor>> { gs.into_iter().map(Some).collect() };
        let mut gradients = some(step.trunk);
        gradients.extend(some(step.actor));
        self.optimizers.apply_actor_gradients(&gradients)?;

        // The critic's step, on the trunk the actor has moved.
        let observations = &rows[..rows.len() / 2];
        let tape = self
            .model
            .lstm_tape(observations, Heads::Critic)?
            .ok_or_else(|| {
                candle_core::Error::Msg("lstm tape: none after the actor's step".into())
            })?;
        let values = f64s(tape.values());
        let critic = finite_number(rounded(critic_mse(&values, &targets)), "critic loss")?;
        let d_values = critic_mse_gradient(&values, &targets, 1.0);
        let step = tape.gradients(None, Some(&d_values))?;
        let mut gradients = some(step.trunk);
        gradients.extend(some(step.critic));
        self.optimizers.apply_critic_gradients(&gradients)?;
        Ok(Some(Losses {
            actor,
            critic,
            ..Losses::default()
        }))
    }

    /// The actor's loss on `batch` for the policy's `mean` and `variance` at its states (row
    /// after row, in the model's f32) as the graph computes it, and its derivatives with
    /// respect to both.
    fn actor_derivatives(
        &self,
        batch: &[Transition],
        mean: &[f32],
        variance: &[f32],
        advantages: &[f64],
    ) -> Result<(f64, Vec<f64>, Vec<f64>)> {
        let actions = stacked(batch.iter().map(|t| &t.action));
        if actions.len() != mean.len() {
            return Err(candle_core::Error::Msg(format!(
                "actor loss: {} actions for {} means",
                actions.len(),
                mean.len()
            )));
        }
        let (loss, d_mean, d_variance) = actor_loss_and_derivatives(
            &f64s(mean),
            &f64s(variance),
            &actions,
            advantages,
            self.settings.entropy_coef,
            self.settings.log_density,
        );
        Ok((
            finite_number(rounded(loss), "actor loss")?,
            d_mean,
            d_variance,
        ))
    }

    /// One-step targets and advantages of `batch` from the values of its states.
    fn targets(&self, batch: &[Transition], values: &[f64], next: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let rewards: Vec<f64> = batch.iter().map(|t| t.reward).collect();
        let dones: Vec<bool> = batch.iter().map(|t| t.done).collect();
        one_step_targets(&rewards, &dones, values, next, self.settings.gamma)
    }

    /// The actor's loss on `batch` for the policy's `mean` and `variance` at its states.
    fn actor_loss(
        &self,
        batch: &[Transition],
        mean: &Tensor,
        variance: &Tensor,
        advantages: &[f64],
    ) -> Result<Tensor> {
        let actions = stacked(batch.iter().map(|t| &t.action));
        actor_loss(
            mean,
            variance,
            &actions,
            advantages,
            self.settings.entropy_coef,
            self.settings.log_density,
        )
    }
}

/// The values of a tape, in f64.
fn f64s(xs: &[f32]) -> Vec<f64> {
    xs.iter().map(|&x| f64::from(x)).collect()
}

/// A loss computed in f64 as the graph rounds it: to the model's f32.
fn rounded(loss: f64) -> f64 {
    f64::from(loss as f32)
}

/// The given rows (observations or actions), one after the other.
fn stacked<'a>(rows: impl Iterator<Item = &'a Vec<f64>>) -> Vec<f64> {
    rows.flatten().copied().collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use rand::SeedableRng;

    fn transition(tag: f64) -> Transition {
        Transition {
            observation: vec![tag],
            action: vec![0.0],
            reward: 0.0,
            next_observation: vec![tag],
            done: false,
        }
    }

    /// A tiny trading agent (2 stocks, 3 days) with weights of `dtype`, and a transition for
    /// it.
    fn tiny_shared_model_of(
        dtype: candle_core::DType,
    ) -> (crate::policy::LstmActorCritic, Transition) {
        use crate::policy::{LstmActorCritic, LstmShape};
        let shape = LstmShape {
            stocks: 2,
            lookback: 3,
            lstm_units: vec![4, 3],
            actor_hidden: 5,
            critic_hidden: 4,
            mean_init_scale: 1.0,
            initial_variance: None,
            input_scale: 10.0,
            features: Vec::new(),
            exposure_action: false,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let model =
            LstmActorCritic::new(shape, &mut rng, dtype, &candle_core::Device::Cpu).unwrap();
        let t = Transition {
            observation: vec![0.01, -0.02, 0.03, 0.0, -0.01, 0.02],
            action: vec![0.3, -0.5],
            reward: 0.7,
            next_observation: vec![-0.02, 0.03, 0.0, -0.01, 0.02, 0.01],
            done: false,
        };
        (model, t)
    }

    /// [`tiny_shared_model_of`] in f64.
    fn tiny_shared_model() -> (crate::policy::LstmActorCritic, Transition) {
        tiny_shared_model_of(candle_core::DType::F64)
    }

    fn snapshot(vars: &[(String, candle_core::Var)]) -> Vec<Vec<f64>> {
        vars.iter()
            .map(|(_, v)| values_of(v.as_tensor()).unwrap())
            .collect()
    }

    #[test]
    fn a_shared_trunk_takes_the_actor_step_then_the_critic_step_on_the_moved_trunk() {
        use crate::nn::Optimizer;
        let config = Config::preset("trade-book").unwrap();
        let (model, t) = tiny_shared_model();
        let (reference, _) = tiny_shared_model();
        let mut learner = BookLearner::new(model, config.book_settings(), &config.optimization());
        learner.train_on(std::slice::from_ref(&t)).unwrap();

        // The same update written out step by step with two plain optimisers, one over trunk +
        // actor head, one over trunk + critic head.
        let m = &reference;
        let s = m.prepare(&t.observation).unwrap();
        let v_s = values_of(&m.value(&s).unwrap()).unwrap()[0];
        let v_next =
            values_of(&m.value(&m.prepare(&t.next_observation).unwrap()).unwrap()).unwrap()[0];
        let target = t.reward + config.learner.gamma * v_next;
        actor_step(m, &config, &t, target - v_s);
        let moved = values_of(&m.value(&s).unwrap()).unwrap()[0];
        assert_ne!(
            moved, v_s,
            "the actor's step moves the trunk under the critic"
        );
        let mut critic_vars = m.trunk_named_vars();
        critic_vars.extend(m.critic_named_vars());
        let mut critic_opt = Optimizer::named(critic_vars, config.optimization().critic);
        let loss = critic_loss(&m.value(&s).unwrap(), &[target]).unwrap();
        critic_opt.step(&loss.backward().unwrap()).unwrap();

        let got = snapshot(&learner.model.named_vars());
        let want = snapshot(&m.named_vars());
        for (g, w) in got.iter().flatten().zip(want.iter().flatten()) {
            assert!((g - w).abs() < 1e-12, "{g} vs {w}");
        }
        // Both optimisers moved the trunk: its change is not the actor's step alone.
        let (alone, _) = tiny_shared_model();
        actor_step(&alone, &config, &t, target - v_s);
        assert_ne!(
            snapshot(&alone.trunk_named_vars()),
            snapshot(&m.trunk_named_vars())
        );
    }

    /// One Adam step of a fresh optimiser over `m`'s trunk and actor head on the actor's loss
    /// for `t` with `advantage`.
    fn actor_step(
        m: &crate::policy::LstmActorCritic,
        config: &Config,
        t: &Transition,
        advantage: f64,
    ) {
        let mut vars = m.trunk_named_vars();
        vars.extend(m.actor_named_vars());
        let mut opt = crate::nn::Optimizer::named(vars, config.optimization().actor);
        let (mean, variance) = m.policy(&m.prepare(&t.observation).unwrap()).unwrap();
        let loss = actor_loss(
            &mean,
            &variance,
            &t.action,
            &[advantage],
            config.learner.entropy_coef,
            config.learner.log_density,
        )
        .unwrap();
        opt.step(&loss.backward().unwrap()).unwrap();
    }

    #[test]
    fn the_tape_and_the_fused_and_composed_graphs_train_the_book_agent_identically() {
        use crate::env::Env;
        // The same learner three times, fed the same Pendulum transitions for 200 updates: on
        // the model's tape, through candle's graph of fused layers, and through candle's own
        // composed operations. The losses and the weights stay the same to the bit.
        let config = Config::preset("book").unwrap();
        let spec = crate::run::EnvSpec::pendulum_from(&config).unwrap();
        let learner = |tape: bool, fused: bool| {
            let mut model = crate::run::new_model(&spec.make(), &config).unwrap();
            model.set_fused(fused);
            model.use_tape = tape;
            BookLearner::new(model, config.book_settings(), &config.optimization())
        };
        let mut learners = [
            learner(true, true),
            learner(false, true),
            learner(false, false),
        ];
        let rows = learners[0]
            .model
            .tape(&[0.0; 6], 1)
            .unwrap()
            .map(|t| t.values().len());
        assert_eq!(rows, Some(2), "the book's model has a tape");
        assert!(learners[2].model.tape(&[0.0; 6], 1).unwrap().is_none());
        let mut env = spec.make();
        let mut observation = env.reset(Some(3));
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut rngs = [2, 2, 2].map(ChaCha8Rng::seed_from_u64);
        for _ in 0..200 {
            let (_, action) = learners[0].model.sample(&observation, &mut rng).unwrap();
            let step = env.step(&action);
            let t = Transition {
                observation,
                action,
                reward: step.reward * config.learner.reward_scale,
                next_observation: step.observation.clone(),
                done: step.done(),
            };
            let losses: Vec<Losses> = learners
                .iter_mut()
                .zip(&mut rngs)
                .map(|(learner, rng)| learner.observe_and_train(t.clone(), rng).unwrap())
                .collect();
            assert_eq!(losses[0], losses[1], "tape and graph losses");
            assert_eq!(losses[0], losses[2], "tape and composed losses");
            observation = if step.done() {
                env.reset(None)
            } else {
                step.observation
            };
        }
        let bits = |learner: &BookLearner| -> Vec<Vec<u64>> {
            snapshot(&learner.model.named_vars())
                .iter()
                .map(|v| v.iter().map(|x| x.to_bits()).collect())
                .collect()
        };
        let [tape, graph, composed] = learners.each_ref().map(bits);
        assert_eq!(tape, graph, "tape and graph weights after 200 updates");
        assert_eq!(
            tape, composed,
            "tape and composed weights after 200 updates"
        );
        let moments = |learner: &BookLearner| learner.optimizers.states();
        assert_eq!(moments(&learners[0]), moments(&learners[1]));
        assert_ne!(tape, bits(&learner(true, true)), "the weights moved");
    }

    #[test]
    fn the_tape_and_the_graph_train_the_trading_agent_identically() {
        use crate::policy::LstmActorCritic;
        // A small trading agent twice, on its tape and through candle's graph, fed the same
        // transitions for 40 updates from the replay deque: the losses at every step, the
        // weights and the optimisers' moments stay the same to the bit.
        let config = Config::preset("trade-book").unwrap();
        let learner = |tape: bool| {
            let (mut model, _) = tiny_shared_model_of(candle_core::DType::F32);
            model.use_tape = tape;
            BookLearner::new(model, config.book_settings(), &config.optimization())
        };
        let mut learners = [learner(true), learner(false)];
        assert!(learners[0]
            .model
            .lstm_tape(&[0.0; 6], Heads::Both)
            .unwrap()
            .is_some());
        assert!(learners[1]
            .model
            .lstm_tape(&[0.0; 6], Heads::Both)
            .unwrap()
            .is_none());
        let mut draws = ChaCha8Rng::seed_from_u64(5);
        let mut window =
            || -> Vec<f64> { (0..6).map(|_| draws.random_range(-0.05..0.05)).collect() };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut rngs = [2, 2].map(ChaCha8Rng::seed_from_u64);
        for day in 0..40 {
            let observation = window();
            let (_, action) = learners[0].model.sample(&observation, &mut rng).unwrap();
            let t = Transition {
                observation,
                action,
                reward: 0.01 * (day % 7) as f64 - 0.03,
                next_observation: window(),
                done: day % 13 == 12,
            };
            let [tape, graph] = [0, 1].map(|i| {
                learners[i]
                    .observe_and_train(t.clone(), &mut rngs[i])
                    .unwrap()
            });
            assert_eq!(tape, graph, "day {day}");
        }
        let bits = |learner: &BookLearner<LstmActorCritic>| -> Vec<Vec<u64>> {
            snapshot(&learner.model.named_vars())
                .iter()
                .map(|v| v.iter().map(|x| x.to_bits()).collect())
                .collect()
        };
        assert_eq!(bits(&learners[0]), bits(&learners[1]));
        assert_ne!(
            bits(&learners[0]),
            bits(&learner(true)),
            "the weights moved"
        );
        let moments = |l: &BookLearner<LstmActorCritic>| l.optimizers.states();
        assert_eq!(moments(&learners[0]), moments(&learners[1]));
    }

    #[test]
    fn targets_bootstrap_only_when_not_done() {
        let (targets, advantages) = one_step_targets(
            &[1.0, -2.0],
            &[false, true],
            &[0.5, 0.25],
            &[3.0, 100.0],
            0.9,
        );
        assert_eq!(targets, vec![1.0 + 0.9 * 3.0, -2.0]);
        assert_eq!(advantages, vec![1.0 + 0.9 * 3.0 - 0.5, -2.25]);
    }

    #[test]
    fn replay_drops_the_oldest_when_full() {
        let mut buffer = ReplayBuffer::new(3);
        for i in 0..5 {
            buffer.push(transition(i as f64));
        }
        assert_eq!(buffer.len(), 3);
        assert_eq!(buffer.get(0).observation, vec![2.0]);
        assert_eq!(buffer.get(2).observation, vec![4.0]);
    }

    #[test]
    fn replay_samples_uniformly() {
        let mut buffer = ReplayBuffer::new(4);
        for i in 0..4 {
            buffer.push(transition(i as f64));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut counts = [0usize; 4];
        for t in buffer.sample(40_000, &mut rng) {
            counts[t.observation[0] as usize] += 1;
        }
        for c in counts {
            // Each count is binomial(40000, 1/4): sd ~ 87.
            assert!((c as i64 - 10_000).abs() < 500, "{counts:?}");
        }
    }
}
