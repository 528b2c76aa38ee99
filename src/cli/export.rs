//! `a2c export`: a trained agent's deterministic policy as an ONNX model.

use crate::error::{Error, Result};
use crate::export::{encode, mlp_policy, trading_policy};
use crate::files::write_atomic;
use crate::run::{checkpoint, pendulum, trading};
use std::path::PathBuf;

/// The arguments of `a2c export`.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    a2c export runs/pendulum-a2c-seed0 --onnx pendulum.onnx\n  \
    a2c export runs/pendulum-ppo-seed0 --best --onnx pendulum-best.onnx\n  \
    a2c export runs/trade-a2c-seed0 --onnx trade.onnx\n\n\
    A Pendulum agent's model has one input, `observation` (batch, observation size), and one \
    output, `action` (batch, action size); a trading agent's reads `window` (batch, 100 days, \
    stocks) of daily returns and writes `weights` (batch, stocks). Both are float32 and compute \
    what `a2c act` prints.")]
pub struct ExportArgs {
    /// A run folder, or its checkpoint.json or checkpoint.safetensors (or best.json).
    pub checkpoint: PathBuf,
    /// Export the run's best-evaluated weights (best.json) instead of its latest.
    #[arg(long)]
    pub best: bool,
    /// The ONNX file to write.
    #[arg(long, value_name = "FILE")]
    pub onnx: PathBuf,
}

/// Runs `a2c export`.
pub fn run(args: ExportArgs) -> Result<()> {
    super::check_output(&args.onnx, "--onnx", "onnx")?;
    let path = checkpoint::chosen(&args.checkpoint, args.best)?;
    refuse_python_agent(&path, "export it there: `a2c.load(DIR).export_onnx(FILE)`")?;
    let (model, source) = if trading::is_trading_checkpoint(&path) {
        let saved = trading::load(&path)?;
        let config = saved.trading();
        let model = trading_policy(&saved.model, config.allocation, config.max_gross_exposure)?;
        (model, saved.path)
    } else {
        let saved = pendulum::load(&path)?;
        (mlp_policy(&saved.model, None)?, saved.path)
    };
    write_atomic(&args.onnx, &encode(&model))?;
    crate::say!(
        "{}: wrote its deterministic policy to {}",
        source.display(),
        args.onnx.display()
    );
    Ok(())
}

/// Refuses the metadata file `path` of an agent the Python package trained on a Gymnasium
/// environment (whose network and action bounds only the package knows), saying what to do
/// instead (`there`).
pub(super) fn refuse_python_agent(path: &std::path::Path, there: &str) -> Result<()> {
    if checkpoint::format(path).as_deref() == Some(checkpoint::GYMNASIUM_FORMAT) {
        return Err(Error::bad_file(
            path,
            format!("this agent was trained in Python on a Gymnasium environment; {there}"),
        ));
    }
    Ok(())
}
