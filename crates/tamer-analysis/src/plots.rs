//! The report's figures, each as PNG and SVG: a normal Q-Q plot of a model's residuals,
//! the paper's Fig. 2 (per-condition means with 95% confidence intervals over each
//! participant's points, with the significant pairwise differences marked) and the
//! learning curves (mean episode return per episode and condition with a 95% band).
//!
//! PNG text is drawn with DejaVu Sans (shipped in `assets/fonts/`, Bitstream Vera
//! licence beside it), so figures look the same on machines without fonts.
use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use statrs::distribution::{ContinuousCDF, Normal, StudentsT};

use crate::curves::LearningCurve;
use crate::error::{AnalysisError, Result};

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");
        // The font is compiled in; a failure here is a broken build, not bad input.
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .unwrap_or_else(|_| panic!("assets/fonts/DejaVuSans.ttf is not a valid font"));
    });
}

/// One condition's observations for Fig. 2.
#[derive(Clone, Debug)]
pub struct ConditionPoints {
    /// The condition's name (x-axis label).
    pub condition: String,
    /// `(participant index, value)`; the index spreads the points a little sideways so
    /// that equal values of different participants stay visible.
    pub points: Vec<(usize, f64)>,
}

/// Mean and t-based confidence interval of a sample (`(mean, lower, upper)`).
pub fn mean_ci(values: &[f64], level: f64) -> Option<(f64, f64, f64)> {
    let n = values.len();
    if n == 0 {
        return None;
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    if n == 1 {
        return Some((mean, mean, mean));
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let t = StudentsT::new(0.0, 1.0, (n - 1) as f64)
        .map(|d| d.inverse_cdf(0.5 + level / 2.0))
        .unwrap_or(f64::NAN);
    let half = t * (var / n as f64).sqrt();
    Some((mean, mean - half, mean + half))
}

/// Theoretical normal quantiles at R's `ppoints(n)`: `(i - a) / (n + 1 - 2a)`,
/// `a = 3/8` for `n <= 10`, else `1/2`.
pub fn normal_scores(n: usize) -> Vec<f64> {
    let a = if n <= 10 { 0.375 } else { 0.5 };
    let normal = Normal::standard();
    (1..=n)
        .map(|i| normal.inverse_cdf((i as f64 - a) / (n as f64 + 1.0 - 2.0 * a)))
        .collect()
}

fn plot_error(path: &Path, error: impl std::fmt::Display) -> AnalysisError {
    AnalysisError::Plot {
        path: path.to_path_buf(),
        message: error.to_string(),
    }
}

/// A figure that can draw itself on any plotters backend.
trait Figure {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult;
}

/// Drawing errors as text (they differ in type per backend).
type DrawResult = std::result::Result<(), String>;

fn text_error(error: impl std::fmt::Display) -> String {
    error.to_string()
}

/// Draws `figure` into `<stem>.png` and `<stem>.svg` and returns both paths.
fn both_formats(stem: &Path, size: (u32, u32), figure: &impl Figure) -> Result<(PathBuf, PathBuf)> {
    register_font();
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    {
        let area = BitMapBackend::new(&png, size).into_drawing_area();
        figure.draw(&area).map_err(|e| plot_error(&png, e))?;
        area.present().map_err(|e| plot_error(&png, e))?;
    }
    {
        let area = SVGBackend::new(&svg, size).into_drawing_area();
        figure.draw(&area).map_err(|e| plot_error(&svg, e))?;
        area.present().map_err(|e| plot_error(&svg, e))?;
    }
    Ok((png, svg))
}

struct QqFigure<'a> {
    title: &'a str,
    points: Vec<(f64, f64)>,
    lim: f64,
}

impl Figure for QqFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult {
        let lim = self.lim;
        area.fill(&WHITE).map_err(text_error)?;
        let mut chart = ChartBuilder::on(area)
            .caption(self.title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(-lim..lim, -lim..lim)
            .map_err(text_error)?;
        chart
            .configure_mesh()
            .x_desc("Theoretical normal quantile")
            .y_desc("Residual / sigma")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(text_error)?;
        chart
            .draw_series(LineSeries::new(
                [(-lim, -lim), (lim, lim)],
                RED.stroke_width(1),
            ))
            .map_err(text_error)?;
        chart
            .draw_series(
                self.points
                    .iter()
                    .map(|&p| Circle::new(p, 3, BLUE.filled())),
            )
            .map_err(text_error)?;
        Ok(())
    }
}

/// A normal Q-Q plot of residuals scaled by `sigma`, with the line `y = x` that they
/// follow if they are normal with that scale. Writes `<stem>.png` and `<stem>.svg`.
pub fn qq_plot(
    stem: &Path,
    title: &str,
    residuals: &[f64],
    sigma: f64,
) -> Result<(PathBuf, PathBuf)> {
    let mut sample: Vec<f64> = residuals.iter().map(|r| r / sigma).collect();
    sample.sort_by(f64::total_cmp);
    let theory = normal_scores(sample.len());
    let points: Vec<(f64, f64)> = theory.into_iter().zip(sample).collect();
    let lim = points
        .iter()
        .flat_map(|&(x, y)| [x.abs(), y.abs()])
        .fold(1.0f64, f64::max)
        * 1.1;
    both_formats(stem, (520, 480), &QqFigure { title, points, lim })
}

/// A marked difference between two conditions (indices into the conditions) and its
/// adjusted p-value; drawn as a bracket with `*` (p < 0.05) or `**` (p < 0.01).
#[derive(Clone, Debug)]
pub struct Significance {
    /// First condition's index.
    pub a: usize,
    /// Second condition's index.
    pub b: usize,
    /// The adjusted p-value.
    pub p: f64,
}

struct ConditionFigure<'a> {
    title: &'a str,
    y_label: &'a str,
    conditions: &'a [ConditionPoints],
    marked: Vec<&'a Significance>,
}

impl Figure for ConditionFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult {
        let k = self.conditions.len();
        // Each condition's mean and interval, once: they are drawn, and the axis holds every
        // point and every interval, so no whisker is cut at the frame.
        let intervals: Vec<Option<(f64, f64, f64)>> = self
            .conditions
            .iter()
            .map(|c| mean_ci(&c.points.iter().map(|p| p.1).collect::<Vec<_>>(), 0.95))
            .collect();
        let all = || {
            self.conditions
                .iter()
                .flat_map(|c| c.points.iter().map(|p| p.1))
                .chain(
                    intervals
                        .iter()
                        .flatten()
                        .flat_map(|&(_, lower, upper)| [lower, upper]),
                )
        };
        let lo = all().fold(f64::INFINITY, f64::min);
        let hi = all().fold(f64::NEG_INFINITY, f64::max);
        let span = (hi - lo).max(1e-9);
        let y_min = lo - 0.08 * span;
        let y_max = hi + 0.08 * span + 0.09 * span * self.marked.len() as f64;
        let n_participants = self
            .conditions
            .iter()
            .flat_map(|c| c.points.iter().map(|p| p.0 + 1))
            .max()
            .unwrap_or(1);
        let jitter = |i: usize| -0.18 + 0.36 * (i as f64 + 0.5) / n_participants as f64;
        let label = |x: &f64| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < k {
                self.conditions[i as usize].condition.clone()
            } else {
                String::new()
            }
        };

        area.fill(&WHITE).map_err(text_error)?;
        let mut chart = ChartBuilder::on(area)
            .caption(self.title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(-0.5..(k as f64 - 0.5), y_min..y_max)
            .map_err(text_error)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(k.max(1))
            .x_label_formatter(&label)
            .y_desc(self.y_label)
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(text_error)?;
        let grey = RGBColor(150, 150, 150);
        for (ci, (cond, interval)) in self.conditions.iter().zip(&intervals).enumerate() {
            let x = ci as f64;
            chart
                .draw_series(
                    cond.points
                        .iter()
                        .map(|&(p, v)| Circle::new((x + jitter(p), v), 3, grey.filled())),
                )
                .map_err(text_error)?;
            if let Some((mean, lower, upper)) = *interval {
                let line =
                    |points: Vec<(f64, f64)>| PathElement::new(points, BLACK.stroke_width(2));
                chart
                    .draw_series([
                        line(vec![(x, lower), (x, upper)]),
                        line(vec![(x - 0.1, lower), (x + 0.1, lower)]),
                        line(vec![(x - 0.1, upper), (x + 0.1, upper)]),
                        line(vec![(x - 0.15, mean), (x + 0.15, mean)]),
                    ])
                    .map_err(text_error)?;
            }
        }
        for (level, s) in self.marked.iter().enumerate() {
            let y = hi + 0.08 * span * (level as f64 + 1.0);
            let (a, b) = (s.a as f64, s.b as f64);
            let tick = 0.025 * span;
            chart
                .draw_series([PathElement::new(
                    vec![(a, y - tick), (a, y), (b, y), (b, y - tick)],
                    BLACK.stroke_width(1),
                )])
                .map_err(text_error)?;
            let stars = if s.p < 0.01 { "**" } else { "*" };
            chart
                .draw_series([Text::new(
                    stars.to_owned(),
                    ((a + b) / 2.0, y + 0.005 * span),
                    ("sans-serif", 16).into_font().color(&BLACK),
                )])
                .map_err(text_error)?;
        }
        Ok(())
    }
}

/// Fig. 2 of the paper for one outcome: each participant's value per condition (grey),
/// the condition means (black bar) with 95% t confidence intervals of the raw means, and
/// brackets for the pairwise differences with adjusted p < 0.05. Writes `<stem>.png`
/// and `<stem>.svg`.
pub fn condition_plot(
    stem: &Path,
    title: &str,
    y_label: &str,
    conditions: &[ConditionPoints],
    significant: &[Significance],
) -> Result<(PathBuf, PathBuf)> {
    let figure = ConditionFigure {
        title,
        y_label,
        conditions,
        marked: significant.iter().filter(|s| s.p < 0.05).collect(),
    };
    both_formats(stem, (640, 480), &figure)
}

/// Line colours of the learning curves, one per condition (then repeated).
const CURVE_COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

struct CurveFigure<'a> {
    title: &'a str,
    curves: &'a [LearningCurve],
}

impl Figure for CurveFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult {
        let points = || self.curves.iter().flat_map(|c| c.points.iter());
        let x_min = points().map(|p| p.episode).fold(f64::INFINITY, f64::min);
        let x_max = points()
            .map(|p| p.episode)
            .fold(f64::NEG_INFINITY, f64::max);
        let lo = points().map(|p| p.lower).fold(f64::INFINITY, f64::min);
        let hi = points().map(|p| p.upper).fold(f64::NEG_INFINITY, f64::max);
        let (x_min, x_max) = if x_min.is_finite() {
            (x_min, x_max.max(x_min + 1.0))
        } else {
            (0.0, 1.0)
        };
        let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) };
        let span = (hi - lo).max(1e-9);

        area.fill(&WHITE).map_err(text_error)?;
        let mut chart = ChartBuilder::on(area)
            .caption(self.title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x_min..x_max, (lo - 0.05 * span)..(hi + 0.05 * span))
            .map_err(text_error)?;
        chart
            .configure_mesh()
            .x_desc("Training episode")
            .y_desc("Episode return")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(text_error)?;
        for (k, curve) in self.curves.iter().enumerate() {
            let colour = CURVE_COLOURS[k % CURVE_COLOURS.len()];
            let band: Vec<(f64, f64)> = curve
                .points
                .iter()
                .map(|p| (p.episode, p.upper))
                .chain(curve.points.iter().rev().map(|p| (p.episode, p.lower)))
                .collect();
            chart
                .draw_series([Polygon::new(band, colour.mix(0.18).filled())])
                .map_err(text_error)?;
            chart
                .draw_series(LineSeries::new(
                    curve.points.iter().map(|p| (p.episode, p.mean)),
                    colour.stroke_width(2),
                ))
                .map_err(text_error)?
                .label(curve.condition.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(text_error)?;
        Ok(())
    }
}

/// The learning curves of one domain: per condition the mean episode return over
/// participants per training episode (line) and its 95% t confidence interval (band).
/// Writes `<stem>.png` and `<stem>.svg`.
pub fn learning_curve_plot(
    stem: &Path,
    title: &str,
    curves: &[LearningCurve],
) -> Result<(PathBuf, PathBuf)> {
    both_formats(stem, (720, 480), &CurveFigure { title, curves })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_scores_are_rs_ppoints_quantiles() {
        // qnorm(ppoints(5)) = -1.1797611 -0.4972006 0 0.4972006 1.1797611
        let s = normal_scores(5);
        for (got, want) in s
            .iter()
            .zip([-1.1797611, -0.4972006, 0.0, 0.4972006, 1.1797611])
        {
            assert!((got - want).abs() < 1e-6, "{s:?}");
        }
    }

    #[test]
    fn mean_ci_uses_the_t_quantile() {
        // values 1..5: mean 3, sd 1.5811, se 0.7071, qt(0.975, 4) = 2.776445
        let (mean, lower, upper) = mean_ci(&[1.0, 2.0, 3.0, 4.0, 5.0], 0.95).unwrap();
        assert_eq!(mean, 3.0);
        assert!((upper - 3.0 - 2.776445 * (0.5f64).sqrt()).abs() < 1e-5);
        assert!((3.0 - lower - (upper - 3.0)).abs() < 1e-12);
    }
}
