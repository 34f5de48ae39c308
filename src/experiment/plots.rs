//! PNG plots of an experiment (plotters bitmap backend, embedded DejaVu font): measured points
//! with their spread over strokes as error bars, model predictions as lines.

use std::path::Path;
use std::sync::Once;

use anyhow::{anyhow, Result};
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

const FONT: &str = "sans-serif";
static FONT_ONCE: Once = Once::new();

fn font() {
    FONT_ONCE.call_once(|| {
        // No system fonts on the machines: register the embedded one (fails only on a bad TTF).
        let _ = register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    });
}

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("plot: {e}")
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// Dots with +-spread error bars (measured).
    Points,
    /// A line (model, setpoint, trace).
    Line,
}

/// One series: label, style and (x, y, spread) points (spread 0 for lines).
#[derive(Debug, Clone)]
pub struct Series {
    pub label: String,
    pub style: Style,
    pub points: Vec<(f64, f64, f64)>,
}

impl Series {
    /// Measured points with spread.
    pub fn points(label: impl Into<String>, points: Vec<(f64, f64, f64)>) -> Series {
        Series {
            label: label.into(),
            style: Style::Points,
            points,
        }
    }
    /// A line.
    pub fn line(label: impl Into<String>, points: Vec<(f64, f64)>) -> Series {
        Series {
            label: label.into(),
            style: Style::Line,
            points: points.into_iter().map(|(x, y)| (x, y, 0.0)).collect(),
        }
    }
}

fn bounds(series: &[Series]) -> ((f64, f64), (f64, f64)) {
    let (mut x, mut y) = (
        (f64::INFINITY, f64::NEG_INFINITY),
        (f64::INFINITY, f64::NEG_INFINITY),
    );
    for s in series {
        for &(px, py, e) in s
            .points
            .iter()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
        {
            let e = if e.is_finite() { e } else { 0.0 };
            x = (x.0.min(px), x.1.max(px));
            y = (y.0.min(py - e), y.1.max(py + e));
        }
    }
    if !x.0.is_finite() {
        x = (0.0, 1.0);
    }
    if !y.0.is_finite() {
        y = (0.0, 1.0);
    }
    let px = 0.04 * (x.1 - x.0).max(1e-12);
    let py = 0.08 * (y.1 - y.0).max(1e-12 * y.1.abs().max(1e-12));
    ((x.0 - px, x.1 + px), (y.0 - py, y.1 + py))
}

/// Writes one chart of `series` to `path`.
pub fn chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<()> {
    font();
    let root = BitMapBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let ((x0, x1), (y0, y1)) = bounds(series);
    let mut c = ChartBuilder::on(&root)
        .caption(title, (FONT, 20))
        .margin(14)
        .x_label_area_size(42)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    c.configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style((FONT, 13))
        .draw()
        .map_err(err)?;
    for (k, s) in series.iter().enumerate() {
        let color = Palette99::pick(k).to_rgba();
        let pts: Vec<(f64, f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        let anno = match s.style {
            Style::Line => c
                .draw_series(LineSeries::new(
                    pts.iter().map(|p| (p.0, p.1)),
                    color.stroke_width(2),
                ))
                .map_err(err)?,
            Style::Points => {
                c.draw_series(pts.iter().map(|&(x, y, e)| {
                    let e = if e.is_finite() { e } else { 0.0 };
                    PathElement::new(vec![(x, y - e), (x, y + e)], color.stroke_width(1))
                }))
                .map_err(err)?;
                c.draw_series(
                    pts.iter()
                        .map(|&(x, y, _)| Circle::new((x, y), 4, color.filled())),
                )
                .map_err(err)?
            }
        };
        anno.label(s.label.clone()).legend(move |(x, y)| {
            PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(3))
        });
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT, 13))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}
