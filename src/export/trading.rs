//! The trading agent's day ([`LstmActorCritic`] under its allocation rule and exposure limit)
//! as an ONNX graph: a window of returns in, the day's target weights out.
//!
//! ```text
//! window (batch, lookback, stocks)
//!   -> Mul input_scale
//!   -> LSTM layers, unrolled over the lookback's days (see below)
//!   -> Gemm, Relu -> Gemm, Tanh                                   the Gaussian's mean
//!   -> [Clip +-1, Mul max_tilt, Add 1, Mul 1/stocks]               for the residual rule
//!   -> Clip +-1 -> [scaled down to the gross-exposure limit]       the trading rules' target
//!   -> weights (batch, stocks)
//! ```
//!
//! Each LSTM layer is unrolled step by step into standard operators (`Gather`, `Gemm`,
//! `MatMul`, `Slice`, `Sigmoid`, `Tanh`, `Mul`, `Add`) rather than written as ONNX's `LSTM`
//! operator: the unrolled graph is larger, but every runtime computes it the same way, where
//! the `LSTM` operator's gate order (`i, o, f, c`), its optional inputs and its activations
//! are each a chance for two runtimes to differ from Keras's layer (`i, f, c, o`) that the
//! agent uses. Every stock is taken to have a price: the graph has no availability input.

use super::graph::{f32_values, int_attribute, GraphBuilder};
use super::proto::ModelProto;
use crate::error::{Error, Result};
use crate::market::trading::{Allocation, EXPOSURE_TOLERANCE};
use crate::nn::Lstm;
use crate::policy::LstmActorCritic;

/// The name of the trading graph's input: windows of daily returns, oldest day first,
/// `(batch, lookback, stocks)`.
pub const WINDOW: &str = "window";
/// The name of the trading graph's output: the day's target weights, `(batch, stocks)`.
pub const WEIGHTS: &str = "weights";

/// The graph of the weights the agent `model` allocates for a window: its mean action turned
/// into an allocation by `allocation`, clipped to `[-1, 1]` and scaled down to
/// `max_gross_exposure` where there is one, as a backtest plays the agent.
pub fn trading_policy(
    model: &LstmActorCritic,
    allocation: Allocation,
    max_gross_exposure: Option<f64>,
) -> Result<ModelProto> {
    let shape = model.shape();
    if !shape.features.is_empty() || shape.exposure_action {
        return Err(Error::Argument(
            "this agent computes features of its window or has an exposure coordinate \
             (`features`, `exposure_action`), which the ONNX graph does not hold yet; export \
             an agent trained without them, or use `a2c act` and `a2c backtest`"
                .into(),
        ));
    }
    let (days, stocks) = (shape.lookback, shape.stocks);
    let mut graph = GraphBuilder::new();
    let scaled = graph.scale(WINDOW, shape.input_scale);
    let mut sequence: Vec<String> = (0..days)
        .map(|t| {
            let index = graph.int64_scalar("day", t as i64);
            graph.node("Gather", &[&scaled, &index], vec![int_attribute("axis", 1)])
        })
        .collect();
    for layer in model.trunk_layers() {
        sequence = unrolled(&mut graph, layer, &sequence)?;
    }
    let features = sequence.last().expect("a window of at least one day");
    let [hidden, mean, _variance] = model.actor_head();
    let h = graph.dense(hidden, features)?;
    let action = graph.dense(mean, &h)?;
    let allocated = match allocation {
        Allocation::ManagedResidual { .. } => {
            return Err(Error::Argument(
                "this agent tilts the volatility-managed portfolio \
                 (`allocation = { managed_residual = ... }`), whose exposure the ONNX graph \
                 does not compute yet; export an agent trained with a direct or residual \
                 allocation, or use `a2c act` and `a2c backtest`"
                    .into(),
            ))
        }
        Allocation::Direct => action,
        Allocation::Residual { max_tilt } => {
            // (1 + max_tilt * clip(a)) / k with all k stocks priced.
            let clipped = graph.clip(&action, -1.0, 1.0);
            let tilt = graph.scale(&clipped, max_tilt);
            let one = graph.scalar("one", 1.0);
            let tilted = graph.node("Add", &[&tilt, &one], vec![]);
            graph.scale(&tilted, 1.0 / stocks as f64)
        }
    };
    let mut weights = graph.clip(&allocated, -1.0, 1.0);
    if let Some(limit) = max_gross_exposure {
        weights = exposure_limited(&mut graph, &weights, limit);
    }
    let doc = format!(
        "a2c: the target weights of an LSTM trading agent ({} LSTM layers unrolled over {days} \
         days, {allocation:?} allocation, gross-exposure limit {max_gross_exposure:?})",
        model.trunk_layers().len()
    );
    Ok(graph.finish((WINDOW, &[days, stocks]), (&weights, WEIGHTS, stocks), &doc))
}

/// `weights` scaled by `limit / gross` where their gross exposure `gross = sum |w|` exceeds
/// the limit by more than [`EXPOSURE_TOLERANCE`], as `TradingRules::target` does.
fn exposure_limited(graph: &mut GraphBuilder, weights: &str, limit: f64) -> String {
    let magnitudes = graph.node("Abs", &[weights], vec![]);
    let axes = graph.int64_vector("axes", &[1]);
    let gross = graph.node(
        "ReduceSum",
        &[&magnitudes, &axes],
        vec![int_attribute("keepdims", 1)],
    );
    let threshold = graph.scalar("threshold", limit * (1.0 + EXPOSURE_TOLERANCE));
    let over = graph.node("Greater", &[&gross, &threshold], vec![]);
    let limit = graph.scalar("limit", limit);
    let factor = graph.node("Div", &[&limit, &gross], vec![]);
    let scaled = graph.node("Mul", &[weights, &factor], vec![]);
    graph.node("Where", &[&over, &scaled, weights], vec![])
}

/// The outputs `h_t` of the Keras LSTM `layer` over the inputs `x_t` (each `(batch, input)`),
/// from a zero state: with `z = x_t K + h_{t-1} R + b` split into the gate blocks
/// `[i | f | c | o]`, `c_t = sigmoid(f) c_{t-1} + sigmoid(i) tanh(c)` and
/// `h_t = sigmoid(o) tanh(c_t)`.
fn unrolled(graph: &mut GraphBuilder, layer: &Lstm, inputs: &[String]) -> Result<Vec<String>> {
    let (input, units) = (layer.input_size(), layer.units());
    let kernel = graph.constant(
        &format!("{}.kernel", layer.name),
        &[input, 4 * units],
        f32_values(layer.kernel.as_tensor())?,
    );
    let recurrent = graph.constant(
        &format!("{}.recurrent_kernel", layer.name),
        &[units, 4 * units],
        f32_values(layer.recurrent_kernel.as_tensor())?,
    );
    let bias = graph.constant(
        &format!("{}.bias", layer.name),
        &[4 * units],
        f32_values(layer.bias.as_tensor())?,
    );
    let axes = graph.int64_vector("axes", &[1]);
    let blocks: Vec<(String, String)> = (0..4)
        .map(|g| {
            let start = graph.int64_vector("start", &[(g * units) as i64]);
            let end = graph.int64_vector("end", &[((g + 1) * units) as i64]);
            (start, end)
        })
        .collect();
    let mut state: Option<(String, String)> = None;
    let mut outputs = Vec::with_capacity(inputs.len());
    for x in inputs {
        let mut z = graph.node("Gemm", &[x, &kernel, &bias], vec![]);
        if let Some((h, _)) = &state {
            let recurrence = graph.node("MatMul", &[h, &recurrent], vec![]);
            z = graph.node("Add", &[&z, &recurrence], vec![]);
        }
        let mut gate = |g: usize, activation: &str| {
            let (start, end) = &blocks[g];
            let block = graph.node("Slice", &[&z, start, end, &axes], vec![]);
            graph.node(activation, &[&block], vec![])
        };
        let (i, f, candidate, o) = (
            gate(0, "Sigmoid"),
            gate(1, "Sigmoid"),
            gate(2, "Tanh"),
            gate(3, "Sigmoid"),
        );
        let fresh = graph.node("Mul", &[&i, &candidate], vec![]);
        let c = match &state {
            Some((_, c_before)) => {
                let kept = graph.node("Mul", &[&f, c_before], vec![]);
                graph.node("Add", &[&kept, &fresh], vec![])
            }
            None => fresh,
        };
        let squashed = graph.node("Tanh", &[&c], vec![]);
        let h = graph.node("Mul", &[&o, &squashed], vec![]);
        outputs.push(h.clone());
        state = Some((h, c));
    }
    Ok(outputs)
}
