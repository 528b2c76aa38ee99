//! `a2c render`: an animated GIF of the pendulum under a trained or an untrained policy.

use crate::config::{Algorithm, Config};
use crate::env::{Pendulum, PendulumSettings};
use crate::error::Result;
use crate::report::render::{render_gif, RenderSettings};
use crate::run::{self, checkpoint, pendulum};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

/// The arguments of `a2c render`.
#[derive(Debug, clap::Args)]
#[command(allow_negative_numbers = true)]
#[command(after_help = "Examples:\n  \
    a2c render runs/pendulum-book-seed0 --out pendulum.gif\n  \
    a2c render --random --out untrained.gif --steps 100")]
pub struct RenderArgs {
    /// A run folder or checkpoint (omit with --random).
    #[arg(required_unless_present = "random", conflicts_with = "random")]
    pub checkpoint: Option<PathBuf>,
    /// Play the run's best-evaluated weights (best.json) instead of its latest.
    #[arg(long, conflicts_with = "random")]
    pub best: bool,
    /// Use a freshly initialised, untrained policy (the book network, seeded by --seed).
    #[arg(long)]
    pub random: bool,
    /// The GIF to write.
    #[arg(long, default_value = "pendulum.gif")]
    pub out: PathBuf,
    /// Steps to simulate (1 to 100000); one frame each, at real time (0.05 s).
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub steps: u32,
    /// Seed of the initial state.
    #[arg(long, default_value_t = 1000, value_parser = super::toml_integer)]
    pub seed: u64,
    /// Sample actions instead of playing the mean action.
    #[arg(long)]
    pub stochastic: bool,
}

/// Runs `a2c render`.
pub fn run(args: RenderArgs) -> Result<()> {
    let RenderArgs {
        checkpoint,
        best,
        random,
        out,
        steps,
        seed,
        stochastic,
    } = args;
    super::check_output(&out, "--out", "gif")?;
    let (model, env, label) = if random {
        let cfg = Config::preset("book")?;
        let env = Pendulum::new(PendulumSettings::default());
        let cfg = cfg.changed(&format!("--seed {seed}"), |c| c.run.seed = seed)?;
        let model = run::new_model(&env, &cfg)?;
        (model, env, "untrained policy".to_string())
    } else {
        let path = checkpoint.expect("clap requires a checkpoint without --random");
        let ckpt = pendulum::load(&checkpoint::chosen(&path, best)?)?;
        let run::EnvSpec::Pendulum { settings, .. } = ckpt.metadata.details.env;
        let progress = &ckpt.metadata.progress;
        let name = ckpt.path.parent().and_then(|d| d.file_name()).map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into(),
        );
        let label = run_label(&name, ckpt.metadata.config.run.algorithm, progress.steps);
        (ckpt.model, Pendulum::new(settings), label)
    };
    let settings = RenderSettings {
        steps: steps as usize,
        seed,
        stochastic,
        label,
    };
    let bar = ProgressBar::new(steps as u64 + 1);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} frames  [{elapsed_precise}]")
            .expect("a valid template"),
    );
    let total = render_gif(&model, env, &settings, &out, |done, _| {
        bar.set_position(done as u64)
    });
    bar.finish_and_clear();
    let total = total?;
    crate::say!("wrote {} ({steps} steps, return {total:.1})", out.display());
    Ok(())
}

/// The GIF's title for the run folder `name` trained by `algorithm` for `steps` steps, the
/// learner named as people write it: `pendulum-ppo-seed0: PPO, 102400 training steps`.
fn run_label(name: &str, algorithm: Algorithm, steps: u64) -> String {
    format!("{name}: {}, {steps} training steps", algorithm.name())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_title_names_the_learner_as_people_write_it() {
        assert_eq!(
            run_label("pendulum-ppo-seed0", Algorithm::Ppo, 102400),
            "pendulum-ppo-seed0: PPO, 102400 training steps"
        );
        assert_eq!(
            run_label("runs/x", Algorithm::A2c, 5),
            "runs/x: A2C, 5 training steps"
        );
    }
}
