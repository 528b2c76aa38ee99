//! Cost of the trading agent's network with the fused LSTM: one training step (forward,
//! backward of actor + critic loss, one Adam update of every weight) and one forward pass, on
//! a batch of one 100-day window of N = 100 and N = 20 stocks, on one thread. For comparison,
//! the same training step with candle's built-in `lstm` in place of the fused layer.
//!
//! Network (SPEC.md section 3): LSTM(120, full sequence) -> LSTM(100, last output); actor
//! Dense(100, relu) -> mean Dense(N, tanh) and variance Dense(N, softplus) + 1e-4; critic
//! Dense(30, relu) -> Dense(1).
//!
//! Run with `cargo bench --bench lstm`.

use a2c::nn::{Activation, Dense, Lstm, LstmOutput, Optimizer, OptimizerSettings, UpdateRule};
use a2c::policy::{actor_loss, critic_loss, LogDensity, MIN_VARIANCE};
use candle_core::{DType, Device, Result, Tensor, Var};
use candle_nn::rnn::{LSTMConfig, LSTM, RNN};
use candle_nn::{VarBuilder, VarMap};
use criterion::{criterion_group, criterion_main, Criterion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

const DAYS: usize = 100;
const DTYPE: DType = DType::F32;
const DEVICE: Device = Device::Cpu;

/// The two recurrent layers of the trunk.
enum Trunk {
    /// The fused layer of this crate.
    Fused(Lstm, Lstm),
    /// candle's built-in LSTM, composed step by step; its variables live in the map.
    Candle(Box<[LSTM; 2]>, VarMap),
}

impl Trunk {
    fn fused(stocks: usize, rng: &mut impl Rng) -> Result<Self> {
        Ok(Trunk::Fused(
            Lstm::keras_init("trunk.0", stocks, 120, rng, DTYPE, &DEVICE)?,
            Lstm::keras_init("trunk.1", 120, 100, rng, DTYPE, &DEVICE)?,
        ))
    }

    fn candle(stocks: usize) -> Result<Self> {
        let map = VarMap::new();
        let vb = VarBuilder::from_varmap(&map, DTYPE, &DEVICE);
        let first = candle_nn::rnn::lstm(stocks, 120, LSTMConfig::default(), vb.pp("trunk.0"))?;
        let second = candle_nn::rnn::lstm(120, 100, LSTMConfig::default(), vb.pp("trunk.1"))?;
        Ok(Trunk::Candle(Box::new([first, second]), map))
    }

    /// The last output of the second layer, `(batch, 100)`.
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        match self {
            Trunk::Fused(first, second) => {
                second.forward(&first.forward(x, LstmOutput::Sequence)?, LstmOutput::Last)
            }
            Trunk::Candle(layers, _) => {
                let [first, second] = layers.as_ref();
                let sequence = first.states_to_tensor(&first.seq(x)?)?;
                let states = second.seq(&sequence)?;
                let last = states
                    .last()
                    .ok_or_else(|| candle_core::Error::Msg("empty sequence".into()))?;
                Ok(last.h().clone())
            }
        }
    }

    fn vars(&self) -> Vec<Var> {
        match self {
            Trunk::Fused(first, second) => first
                .vars()
                .into_iter()
                .chain(second.vars())
                .cloned()
                .collect(),
            Trunk::Candle(_, map) => map.all_vars(),
        }
    }
}

/// The trading agent's actor-critic.
struct Network {
    trunk: Trunk,
    actor_hidden: Dense,
    mean: Dense,
    variance: Dense,
    critic_hidden: Dense,
    value: Dense,
}

impl Network {
    fn new(trunk: Trunk, stocks: usize, rng: &mut impl Rng) -> Result<Self> {
        let mut dense = |name: &str, inputs, outputs, activation| {
            Dense::he_uniform(name, inputs, outputs, activation, rng, DTYPE, &DEVICE)
        };
        Ok(Self {
            trunk,
            actor_hidden: dense("actor.hidden", 100, 100, Activation::Relu)?,
            mean: dense("actor.mean", 100, stocks, Activation::Tanh)?,
            variance: dense("actor.variance", 100, stocks, Activation::Softplus)?,
            critic_hidden: dense("critic.hidden", 100, 30, Activation::Relu)?,
            value: dense("critic.value", 30, 1, Activation::Linear)?,
        })
    }

    /// `(mean, variance, value)` for a batch of windows `(batch, days, stocks)`.
    fn forward(&self, x: &Tensor) -> Result<(Tensor, Tensor, Tensor)> {
        let features = self.trunk.forward(x)?;
        let actor = self.actor_hidden.forward(&features)?;
        let mean = self.mean.forward(&actor)?;
        let variance = (self.variance.forward(&actor)? + MIN_VARIANCE)?;
        let value = self
            .value
            .forward(&self.critic_hidden.forward(&features)?)?;
        Ok((mean, variance, value))
    }

    fn vars(&self) -> Vec<Var> {
        let heads = [
            &self.actor_hidden,
            &self.mean,
            &self.variance,
            &self.critic_hidden,
            &self.value,
        ];
        let mut vars = self.trunk.vars();
        vars.extend(heads.iter().flat_map(|d| d.vars()).cloned());
        vars
    }
}

/// A network, its optimiser and one fixed batch of data.
struct Setup {
    network: Network,
    optimizer: Optimizer,
    window: Tensor,
    actions: Vec<f64>,
    advantages: Vec<f64>,
    targets: Vec<f64>,
}

impl Setup {
    fn new(stocks: usize, candle_trunk: bool) -> Result<Self> {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let trunk = if candle_trunk {
            Trunk::candle(stocks)?
        } else {
            Trunk::fused(stocks, &mut rng)?
        };
        let network = Network::new(trunk, stocks, &mut rng)?;
        let optimizer = Optimizer::new(
            network.vars(),
            OptimizerSettings {
                rule: UpdateRule::Adam {
                    beta1: 0.9,
                    beta2: 0.999,
                },
                lr: 1e-4,
                eps: 1e-7,
            },
        );
        // Daily returns of about 2%.
        let returns: Vec<f32> = (0..DAYS * stocks)
            .map(|_| 0.02 * rng.sample::<f32, _>(StandardNormal))
            .collect();
        Ok(Self {
            network,
            optimizer,
            window: Tensor::from_vec(returns, (1, DAYS, stocks), &DEVICE)?,
            actions: (0..stocks).map(|_| rng.random_range(-1.0..1.0)).collect(),
            advantages: vec![0.5],
            targets: vec![0.1],
        })
    }

    /// One training step: forward, backward of actor + critic loss, Adam update.
    fn train_step(&mut self) -> Result<()> {
        let (mean, variance, value) = self.network.forward(&self.window)?;
        let actor = actor_loss(
            &mean,
            &variance,
            &self.actions,
            &self.advantages,
            0.01,
            LogDensity::Exact,
        )?;
        let loss = (actor + critic_loss(&value, &self.targets)?)?;
        self.optimizer.step(&loss.backward()?)
    }
}

fn fused(c: &mut Criterion) {
    // One thread for everything candle runs (its own products and element-wise kernels).
    std::env::set_var("RAYON_NUM_THREADS", "1");
    for stocks in [100, 20] {
        let mut setup = Setup::new(stocks, false).expect("network");
        c.bench_function(&format!("lstm_train_step_n{stocks}_b1"), |b| {
            b.iter(|| setup.train_step().expect("training step"))
        });
        c.bench_function(&format!("lstm_forward_n{stocks}_b1"), |b| {
            b.iter(|| setup.network.forward(&setup.window).expect("forward"))
        });
    }
}

fn candle_builtin(c: &mut Criterion) {
    std::env::set_var("RAYON_NUM_THREADS", "1");
    let mut group = c.benchmark_group("candle_builtin");
    group.sample_size(10);
    for stocks in [100, 20] {
        let mut setup = Setup::new(stocks, true).expect("network");
        group.bench_function(format!("candle_lstm_train_step_n{stocks}_b1"), |b| {
            b.iter(|| setup.train_step().expect("training step"))
        });
    }
    group.finish();
}

criterion_group!(benches, fused, candle_builtin);
criterion_main!(benches);
