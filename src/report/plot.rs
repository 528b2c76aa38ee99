//! Learning-curve plots.

use crate::error::{Error, Result};
use crate::report::register_font;
use crate::run::files::write_atomic_with;
use crate::run::EpisodeRecord;
use plotters::prelude::*;
use std::path::Path;

/// Draws each episode's score (thin), the rolling mean (thick) and the solve threshold
/// (dashed) against the episode number, as a PNG at `path`.
pub fn learning_curve(
    records: &[EpisodeRecord],
    threshold: f64,
    title: &str,
    path: &Path,
) -> Result<()> {
    register_font();
    let drawing_error = |e: String| Error::Drawing {
        path: path.to_path_buf(),
        message: e,
    };
    let scores = records.iter().map(|r| r.score);
    let lowest = scores.clone().fold(threshold, f64::min);
    let highest = scores.fold(threshold, f64::max);
    let margin = ((highest - lowest) * 0.05).max(1.0);
    let last_episode = records.last().map_or(1, |r| r.episode).max(2);
    let mut failure = None;
    write_atomic_with(path, |tmp| {
        let result = (|| -> std::result::Result<(), Box<dyn std::error::Error>> {
            let root = BitMapBackend::new(tmp, (900, 540)).into_drawing_area();
            root.fill(&WHITE)?;
            let mut chart = ChartBuilder::on(&root)
                .caption(title, ("sans-serif", 22))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d(
                    1f64..last_episode as f64,
                    // Extra room at the bottom for the legend.
                    (lowest - 4.0 * margin)..(highest + margin),
                )?;
            chart
                .configure_mesh()
                .x_desc("episode")
                .x_label_formatter(&|x| format!("{x:.0}"))
                .y_desc("score (sum of scaled rewards)")
                .light_line_style(WHITE.mix(0.0))
                .draw()?;
            let light = RGBColor(120, 160, 220);
            chart
                .draw_series(LineSeries::new(
                    records.iter().map(|r| (r.episode as f64, r.score)),
                    light.stroke_width(1),
                ))?
                .label("episode score")
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], light));
            chart
                .draw_series(LineSeries::new(
                    records.iter().map(|r| (r.episode as f64, r.rolling_mean)),
                    BLUE.stroke_width(3),
                ))?
                .label("rolling mean")
                .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLUE.stroke_width(3)));
            chart
                .draw_series(DashedLineSeries::new(
                    [(1.0, threshold), (last_episode as f64, threshold)],
                    8,
                    6,
                    RED.stroke_width(2),
                ))?
                .label(format!("solved above {threshold}"))
                .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RED.stroke_width(2)));
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .draw()?;
            root.present()?;
            Ok(())
        })();
        result.map_err(|e| {
            failure = Some(e.to_string());
            std::io::Error::other("drawing failed")
        })
    })
    .map_err(|e| match failure.take() {
        Some(message) => drawing_error(message),
        None => e,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_a_png_for_a_short_run() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("curve.png");
        let records: Vec<EpisodeRecord> = (1..=30)
            .map(|i| EpisodeRecord {
                episode: i,
                steps: 200 * i as u64,
                score: -150.0 + i as f64,
                rolling_mean: -150.0 + i as f64 * 0.8,
                wall_seconds: i as f64,
            })
            .collect();
        learning_curve(&records, -20.0, "test", &path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
