//! An animated GIF of the pendulum driven by a policy, so a person can see whether it swings
//! up and balances: rod, bob, an arrow for the applied torque, and the step and reward.

use crate::env::{Env, Pendulum};
use crate::error::{Error, Result};
use crate::files::write_atomic_with;
use crate::policy::{ActorCritic, MlpActorCritic};
use crate::report::register_font;
use plotters::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use std::path::Path;

/// Width and height of a frame, in pixels.
const SIZE: (u32, u32) = (360, 400);
/// Centre of rotation.
const PIVOT: (i32, i32) = (180, 200);
/// Rod length in pixels.
const ROD: f64 = 120.0;

/// What to animate.
#[derive(Debug, Clone)]
pub struct RenderSettings {
    /// Steps to simulate (one frame each, plus the initial state).
    pub steps: usize,
    /// Seed of the initial state (and of the action noise when stochastic).
    pub seed: u64,
    /// Sample actions instead of playing the mean.
    pub stochastic: bool,
    /// A line of text naming the policy.
    pub label: String,
}

/// One state to draw.
struct Frame {
    theta: f64,
    torque: f64,
    step: usize,
    reward: Option<f64>,
    total: f64,
}

/// Runs `model` on `env` from a seeded reset for `settings.steps` steps (no time limit) and
/// writes the animation to `path` at real time (one frame per 0.05 s step), calling
/// `progress(done, total)` after each frame is encoded. Returns the sum of raw rewards.
pub fn render_gif(
    model: &MlpActorCritic,
    mut env: Pendulum,
    settings: &RenderSettings,
    path: &Path,
    progress: impl FnMut(usize, usize),
) -> Result<f64> {
    register_font();
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
    let mut observation = env.reset(Some(settings.seed));
    let mut frames = vec![Frame {
        theta: env.state().0,
        torque: 0.0,
        step: 0,
        reward: None,
        total: 0.0,
    }];
    let mut total = 0.0;
    for step in 1..=settings.steps {
        let action = model.act(&observation, !settings.stochastic, &mut rng)?;
        let result = env.step(&action);
        total += result.reward;
        frames.push(Frame {
            theta: env.state().0,
            torque: env.last_torque(),
            step,
            reward: Some(result.reward),
            total,
        });
        observation = result.observation;
    }
    let mut failure = None;
    write_atomic_with(path, |tmp| {
        encode(&frames, settings, tmp, progress).map_err(|e| {
            failure = Some(e.clone());
            std::io::Error::other(e)
        })
    })
    .map_err(|e| match failure.take() {
        Some(message) => Error::Drawing {
            path: path.to_path_buf(),
            message,
        },
        None => e,
    })?;
    Ok(total)
}

fn encode(
    frames: &[Frame],
    settings: &RenderSettings,
    path: &Path,
    mut progress: impl FnMut(usize, usize),
) -> Result<(), String> {
    let (w, h) = SIZE;
    let file = std::fs::File::create(path).map_err(|e| e.to_string())?;
    let mut encoder = gif::Encoder::new(std::io::BufWriter::new(file), w as u16, h as u16, &[])
        .map_err(|e| e.to_string())?;
    encoder
        .set_repeat(gif::Repeat::Infinite)
        .map_err(|e| e.to_string())?;
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    for (i, frame) in frames.iter().enumerate() {
        draw_frame(frame, settings, &mut rgb).map_err(|e| e.to_string())?;
        let mut gif_frame = gif::Frame::from_rgb_speed(w as u16, h as u16, &rgb, 20);
        gif_frame.delay = 5; // hundredths of a second: the environment's dt
        encoder.write_frame(&gif_frame).map_err(|e| e.to_string())?;
        progress(i + 1, frames.len());
    }
    let mut writer = encoder.into_inner().map_err(|e| e.to_string())?;
    std::io::Write::flush(&mut writer).map_err(|e| e.to_string())?;
    writer
        .into_inner()
        .map_err(|e| e.to_string())?
        .sync_all()
        .map_err(|e| e.to_string())
}

fn draw_frame(
    frame: &Frame,
    settings: &RenderSettings,
    rgb: &mut [u8],
) -> std::result::Result<(), Box<dyn std::error::Error>> {
    let root = BitMapBackend::with_buffer(rgb, SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let (px, py) = PIVOT;
    // theta = 0 is upright; positive theta turns counter-clockwise.
    let bob = (
        px + (-ROD * frame.theta.sin()).round() as i32,
        py + (-ROD * frame.theta.cos()).round() as i32,
    );
    root.draw(&Circle::new(
        PIVOT,
        ROD as i32 + 14,
        RGBColor(235, 235, 235).filled(),
    ))?;
    // The torque: an arc around the pivot, longer for larger torque, pointing the way it turns.
    if frame.torque.abs() > 1e-6 {
        let sweep = frame.torque / 2.0 * (2.0 * PI / 3.0);
        let radius = 40.0;
        let points: Vec<(i32, i32)> = (0..=24)
            .map(|i| {
                let a = PI / 2.0 + sweep * i as f64 / 24.0;
                (
                    px + (radius * a.cos()).round() as i32,
                    py - (radius * a.sin()).round() as i32,
                )
            })
            .collect();
        let arrow = RGBColor(40, 40, 40);
        root.draw(&PathElement::new(points.clone(), arrow.stroke_width(3)))?;
        let end = PI / 2.0 + sweep;
        let tip = points[points.len() - 1];
        let back = end - sweep.signum() * 0.35;
        let wing = |r: f64| {
            (
                px + (r * back.cos()).round() as i32,
                py - (r * back.sin()).round() as i32,
            )
        };
        root.draw(&Polygon::new(
            vec![tip, wing(radius - 9.0), wing(radius + 9.0)],
            arrow.filled(),
        ))?;
    }
    root.draw(&PathElement::new(
        vec![PIVOT, bob],
        RGBColor(204, 77, 77).stroke_width(14),
    ))?;
    root.draw(&Circle::new(bob, 12, RGBColor(204, 77, 77).filled()))?;
    root.draw(&Circle::new(PIVOT, 5, BLACK.filled()))?;
    let text = ("sans-serif", 16).into_font().color(&BLACK);
    root.draw(&Text::new(settings.label.clone(), (10, 10), text.clone()))?;
    let reward = frame
        .reward
        .map_or_else(|| "-".to_string(), |r| format!("{r:.2}"));
    root.draw(&Text::new(
        format!(
            "step {:>3}/{}   reward {reward}",
            frame.step, settings.steps
        ),
        (10, 350),
        text.clone(),
    ))?;
    root.draw(&Text::new(
        format!("torque {:+.2}   return {:.1}", frame.torque, frame.total),
        (10, 372),
        text,
    ))?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::PendulumSettings;
    use crate::policy::{HiddenActivation, MlpShape, Spread, WeightInit};
    use candle_core::{DType, Device};

    #[test]
    fn writes_an_animated_gif_with_one_frame_per_step() {
        let shape = MlpShape {
            observation_size: 3,
            action_size: 1,
            hidden_layers: vec![8],
            hidden_activation: HiddenActivation::Relu,
            weight_init: WeightInit::HeUniform,
            action_bound: 2.0,
            spread: Spread::VarianceHead,
            log_std_init: 0.0,
            mean_init_scale: 1.0,
            squash_mean: true,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let model = MlpActorCritic::new(shape, &mut rng, DType::F32, &Device::Cpu).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.gif");
        let settings = RenderSettings {
            steps: 4,
            seed: 1,
            stochastic: false,
            label: "test".into(),
        };
        render_gif(
            &model,
            Pendulum::new(PendulumSettings::default()),
            &settings,
            &path,
            |_, _| {},
        )
        .unwrap();
        let mut decoder = gif::DecodeOptions::new()
            .read_info(std::fs::File::open(&path).unwrap())
            .unwrap();
        let mut frames = 0;
        while decoder.read_next_frame().unwrap().is_some() {
            frames += 1;
        }
        assert_eq!(frames, 5);
        assert_eq!((decoder.width(), decoder.height()), (360, 400));
    }
}
