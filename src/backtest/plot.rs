//! The picture of a backtest: equity curves (top) and drawdowns (bottom) of several policies.

use super::metrics::drawdowns;
use super::{BacktestResult, Baseline};
use crate::error::Result;
use crate::report::plot::draw_png;
use crate::report::register_font;
use chrono::{Datelike, NaiveDate};
use plotters::prelude::*;
use std::path::Path;

/// The colours of the policies that are not baselines, in order (matplotlib's, less the
/// baselines' orange, green and grey): the first, blue, is an agent's in every plot.
const OTHER_COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// The line colour of each result: each baseline its own, the same in every plot; the other
/// policies (agents, weights files) the colours of [`OTHER_COLOURS`] in turn.
fn colours(results: &[BacktestResult]) -> Vec<RGBColor> {
    let mut others = OTHER_COLOURS.iter().cycle();
    results
        .iter()
        .map(|r| match Baseline::from_name(&r.name) {
            Some(Baseline::EqualWeight) => RGBColor(255, 127, 14),
            Some(Baseline::BuyAndHold) => RGBColor(44, 160, 44),
            Some(Baseline::VolatilityManaged) => RGBColor(148, 103, 189),
            Some(Baseline::Cash) => RGBColor(100, 100, 100),
            None => *others.next().expect("the colours cycle"),
        })
        .collect()
}

/// Draws the equity curve and the drawdown of each result as a PNG at `path`, one colour per
/// result (thin lines: plotters draws thick ones with spikes at sharp turns).
pub fn equity_and_drawdowns(results: &[BacktestResult], title: &str, path: &Path) -> Result<()> {
    register_font();
    let points = |r: &BacktestResult| -> Vec<(f64, f64, f64)> {
        let equity: Vec<f64> = r.days.iter().map(|d| d.equity).collect();
        r.days
            .iter()
            .zip(drawdowns(&equity))
            .map(|(d, dd)| (day_number(d.date), d.equity, -100.0 * dd))
            .collect()
    };
    let series: Vec<Vec<(f64, f64, f64)>> = results.iter().map(points).collect();
    let all = || series.iter().flatten();
    let x0 = all().map(|p| p.0).fold(f64::INFINITY, f64::min);
    let x1 = all()
        .map(|p| p.0)
        .fold(f64::NEG_INFINITY, f64::max)
        .max(x0 + 1.0);
    let low = all().map(|p| p.1).fold(1.0, f64::min);
    let high = all().map(|p| p.1).fold(1.0, f64::max);
    let margin = ((high - low) * 0.05).max(0.01);
    let deepest = all().map(|p| p.2).fold(0.0, f64::min).min(-1.0);
    draw_png(path, (1000, 700), |root| {
        root.fill(&WHITE)?;
        // The largest size up to 22 at which the title fits the width (a walk-forward's title
        // names its costs, limit and rates).
        let width = root.dim_in_pixel().0;
        let size = (10..=22)
            .rev()
            .find(|&size| {
                root.estimate_text_size(title, &TextStyle::from(("sans-serif", size).into_font()))
                    .is_ok_and(|(w, _)| w + 20 <= width)
            })
            .unwrap_or(10);
        let root = root.titled(title, ("sans-serif", size))?;
        let (top, bottom) = root.split_vertically(430);
        let mut equity = ChartBuilder::on(&top)
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, (low - margin)..(high + margin))?;
        equity
            .configure_mesh()
            .x_label_formatter(&|x| year_month(*x))
            .y_desc("equity (start = 1)")
            .light_line_style(WHITE.mix(0.0))
            .draw()?;
        let colours = colours(results);
        for ((r, s), &colour) in results.iter().zip(&series).zip(&colours) {
            equity
                .draw_series(LineSeries::new(
                    s.iter().map(|p| (p.0, p.1)),
                    colour.stroke_width(1),
                ))?
                .label(&r.name)
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(3))
                });
        }
        equity
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
        let mut dd = ChartBuilder::on(&bottom)
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, (deepest * 1.05)..(-deepest * 0.02))?;
        dd.configure_mesh()
            .x_label_formatter(&|x| year_month(*x))
            .y_desc("drawdown (%)")
            .light_line_style(WHITE.mix(0.0))
            .draw()?;
        for (s, &colour) in series.iter().zip(&colours) {
            dd.draw_series(LineSeries::new(
                s.iter().map(|p| (p.0, p.2)),
                colour.stroke_width(1),
            ))?;
        }
        Ok(())
    })
}

/// The date as a number of days, for the x axis.
fn day_number(date: NaiveDate) -> f64 {
    f64::from(date.num_days_from_ce())
}

/// An x-axis label: the date of day number `x` as `YYYY-MM`.
fn year_month(x: f64) -> String {
    NaiveDate::from_num_days_from_ce_opt(x.round() as i32)
        .map(|d| format!("{:04}-{:02}", d.year(), d.month()))
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::super::{backtest, BacktestSettings, Baseline};
    use super::*;
    use crate::market::Market;

    #[test]
    fn draws_a_png_of_the_baselines() {
        let start = NaiveDate::from_ymd_opt(2020, 1, 1).unwrap();
        let dates = (0..160).map(|d| start + chrono::Days::new(d)).collect();
        let returns = (0..320)
            .map(|i| ((i * 7919) % 13) as f64 * 0.002 - 0.012)
            .collect();
        let market = Market::from_returns(vec!["A".into(), "B".into()], dates, returns).unwrap();
        let results: Vec<BacktestResult> = Baseline::ALL
            .iter()
            .map(|b| {
                backtest(
                    &market,
                    b.policy().as_mut(),
                    &BacktestSettings::default(),
                    |_, _| {},
                )
                .unwrap()
            })
            .collect();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("equity.png");
        equity_and_drawdowns(&results, "test", &path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        assert_eq!(year_month(day_number(start)), "2020-01");
    }
}
