//! PNG charts (plotters bitmap backend, embedded DejaVu font), the one plotting module of
//! `flystand reproduce` (the paper's figures, [`Look::FIGURE`]) and the experiment report
//! (measured points with their spread as error bars, model lines, [`Look::REPORT`]).

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::chart::SeriesAnno;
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

/// A chart that could not be drawn or written.
#[derive(Debug, thiserror::Error)]
#[error("plot {}: {message}", path.display())]
pub struct PlotError {
    /// The PNG file being written.
    pub path: PathBuf,
    /// What plotters said.
    pub message: String,
}

/// Size and spacing of a chart, and how far its axes reach past the data.
#[derive(Debug, Clone)]
pub struct Look {
    /// Pixels (width, height).
    pub size: (u32, u32),
    /// Margin around the chart, pixels.
    pub margin: u32,
    /// Height of the x label area, pixels.
    pub x_label_area: u32,
    /// Width of the y label area, pixels.
    pub y_label_area: u32,
    /// Axis label and legend font size.
    pub label_font: u32,
    /// Legend sample line: length and stroke width, pixels.
    pub legend_line: (i32, u32),
    /// Opacity of the legend's white background.
    pub legend_background: f64,
    /// Where the legend sits.
    pub legend_position: SeriesLabelPosition,
    /// Axis padding as a fraction of the data range: (x, y).
    pub pad: (f64, f64),
}

impl Look {
    /// The paper's figures (`flystand reproduce`).
    pub const FIGURE: Look = Look {
        size: (800, 520),
        margin: 12,
        x_label_area: 40,
        y_label_area: 60,
        label_font: 14,
        legend_line: (20, 2),
        legend_background: 0.8,
        legend_position: SeriesLabelPosition::MiddleRight,
        pad: (0.0, 0.05),
    };
    /// The experiment report.
    pub const REPORT: Look = Look {
        size: (900, 560),
        margin: 14,
        x_label_area: 42,
        y_label_area: 70,
        label_font: 13,
        legend_line: (18, 3),
        legend_background: 0.85,
        legend_position: SeriesLabelPosition::UpperRight,
        pad: (0.04, 0.08),
    };
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// Dots with +-spread error bars (measured).
    Points,
    /// A line (model, setpoint, trace), broken where y is missing.
    Line,
}

/// One series: label, style and (x, y, spread) points (spread 0 for lines; a non-finite y is a
/// gap).
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points or line.
    pub style: Style,
    /// (x, y, spread).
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
    /// A line with gaps (`None`: the model has no value there; the line is broken, not bridged).
    pub fn gapped_line(label: impl Into<String>, points: Vec<(f64, Option<f64>)>) -> Series {
        Series {
            label: label.into(),
            style: Style::Line,
            points: points
                .into_iter()
                .map(|(x, y)| (x, y.unwrap_or(f64::NAN), 0.0))
                .collect(),
        }
    }
}

/// Data range padded by `look.pad`: x over every finite x of a line (its gaps included) and
/// every drawn point, y over every drawn point and its error bar.
fn bounds(series: &[Series], look: &Look) -> ((f64, f64), (f64, f64)) {
    let (mut x, mut y) = (
        (f64::INFINITY, f64::NEG_INFINITY),
        (f64::INFINITY, f64::NEG_INFINITY),
    );
    for s in series {
        for &(px, py, e) in s.points.iter().filter(|p| p.0.is_finite()) {
            if s.style == Style::Line || py.is_finite() {
                x = (x.0.min(px), x.1.max(px));
            }
            if py.is_finite() {
                let e = if e.is_finite() { e } else { 0.0 };
                y = (y.0.min(py - e), y.1.max(py + e));
            }
        }
    }
    if !x.0.is_finite() {
        x = (0.0, 1.0);
    }
    if !y.0.is_finite() {
        y = (0.0, 1.0);
    }
    let px = look.pad.0 * (x.1 - x.0).max(1e-12);
    let py = look.pad.1 * (y.1 - y.0).max(1e-12 * y.1.abs().max(1e-12));
    ((x.0 - px, x.1 + px), (y.0 - py, y.1 + py))
}

/// Writes one chart of `series` to `path`.
pub fn chart(
    path: &Path,
    look: &Look,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<(), PlotError> {
    let err = |e: &dyn std::fmt::Display| PlotError {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    font();
    let root = BitMapBackend::new(path, look.size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let ((x0, x1), (y0, y1)) = bounds(series, look);
    let mut c = ChartBuilder::on(&root)
        .caption(title, (FONT, 20))
        .margin(look.margin)
        .x_label_area_size(look.x_label_area)
        .y_label_area_size(look.y_label_area)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(&e))?;
    c.configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style((FONT, look.label_font))
        .draw()
        .map_err(|e| err(&e))?;
    for (k, s) in series.iter().enumerate() {
        let color = Palette99::pick(k).to_rgba();
        let pts = s.points.iter().copied().filter(|p| p.0.is_finite());
        match s.style {
            Style::Line => {
                // Split at gaps so that missing points are not bridged; the legend names the
                // first run.
                let mut runs: Vec<Vec<(f64, f64)>> = vec![vec![]];
                for (x, y, _) in pts {
                    match runs.last_mut() {
                        Some(run) if y.is_finite() => run.push((x, y)),
                        _ => runs.push(vec![]),
                    }
                }
                let mut runs = runs.into_iter().filter(|r| !r.is_empty());
                if let Some(run) = runs.next() {
                    let anno = c
                        .draw_series(LineSeries::new(run, color.stroke_width(2)))
                        .map_err(|e| err(&e))?;
                    legend(anno, &s.label, color, look.legend_line);
                }
                for run in runs {
                    c.draw_series(LineSeries::new(run, color.stroke_width(2)))
                        .map_err(|e| err(&e))?;
                }
            }
            Style::Points => {
                let pts: Vec<(f64, f64, f64)> = pts.filter(|p| p.1.is_finite()).collect();
                c.draw_series(pts.iter().map(|&(x, y, e)| {
                    let e = if e.is_finite() { e } else { 0.0 };
                    PathElement::new(vec![(x, y - e), (x, y + e)], color.stroke_width(1))
                }))
                .map_err(|e| err(&e))?;
                let anno = c
                    .draw_series(
                        pts.iter()
                            .map(|&(x, y, _)| Circle::new((x, y), 4, color.filled())),
                    )
                    .map_err(|e| err(&e))?;
                legend(anno, &s.label, color, look.legend_line);
            }
        }
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(look.legend_background))
        .border_style(BLACK)
        .label_font((FONT, look.label_font))
        .position(look.legend_position.clone())
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// Names a drawn series in the legend with a sample line (length, width) of its colour.
fn legend(
    anno: &mut SeriesAnno<'_, BitMapBackend<'_>>,
    label: &str,
    color: RGBAColor,
    (len, width): (i32, u32),
) {
    anno.label(label).legend(move |(x, y)| {
        PathElement::new(vec![(x, y), (x + len, y)], color.stroke_width(width))
    });
}

/// A heat map of `values[row][col]` over `ys` (rows) and `xs` (columns); `None` cells grey.
#[allow(clippy::too_many_arguments)]
pub fn heat_map(
    path: &Path,
    look: &Look,
    title: &str,
    x_label: &str,
    y_label: &str,
    xs: &[f64],
    ys: &[f64],
    values: &[Vec<Option<f64>>],
) -> Result<(), PlotError> {
    let err = |e: &dyn std::fmt::Display| PlotError {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let (Some(&x_first), Some(&x_last), Some(&y_first), Some(&y_last)) =
        (xs.first(), xs.last(), ys.first(), ys.last())
    else {
        return Err(err(&"a heat map needs at least one row and one column"));
    };
    font();
    let root = BitMapBackend::new(path, look.size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let step = |v: &[f64]| if v.len() > 1 { v[1] - v[0] } else { 1.0 };
    let (dx, dy) = (step(xs), step(ys));
    let (x0, x1) = (x_first - dx / 2.0, x_last + dx / 2.0);
    let (y0, y1) = (y_first - dy / 2.0, y_last + dy / 2.0);
    let all: Vec<f64> = values.iter().flatten().flatten().map(|v| v.abs()).collect();
    let vmax = all.iter().cloned().fold(1e-12, f64::max);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FONT, 20))
        .margin(look.margin)
        .x_label_area_size(look.x_label_area)
        .y_label_area_size(look.y_label_area)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style((FONT, look.label_font))
        .draw()
        .map_err(|e| err(&e))?;
    let cells = ys.iter().zip(values).flat_map(|(&y, row)| {
        xs.iter().zip(row).map(move |(&x, v)| {
            let color = match v {
                Some(v) => HSLColor(0.7 * (1.0 - v.abs() / vmax), 0.9, 0.5).filled(),
                None => RGBColor(200, 200, 200).filled(),
            };
            Rectangle::new(
                [(x - dx / 2.0, y - dy / 2.0), (x + dx / 2.0, y + dy / 2.0)],
                color,
            )
        })
    });
    chart.draw_series(cells).map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_gap_widens_x_but_not_y_and_points_need_both() {
        let s = [
            Series::gapped_line("l", vec![(0.0, Some(1.0)), (10.0, None), (5.0, Some(3.0))]),
            Series::points("p", vec![(20.0, f64::NAN, 0.0), (2.0, 2.0, 5.0)]),
        ];
        let look = Look {
            pad: (0.0, 0.0),
            ..Look::FIGURE
        };
        assert_eq!(bounds(&s, &look), ((0.0, 10.0), (-3.0, 7.0)));
    }

    #[test]
    fn nothing_to_draw_spans_the_unit_square() {
        let look = Look {
            pad: (0.0, 0.0),
            ..Look::REPORT
        };
        assert_eq!(bounds(&[], &look), ((0.0, 1.0), (0.0, 1.0)));
    }

    #[test]
    fn an_empty_heat_map_is_an_error_naming_the_file() {
        let e = heat_map(
            Path::new("x.png"),
            &Look::FIGURE,
            "t",
            "x",
            "y",
            &[],
            &[],
            &[],
        )
        .unwrap_err();
        assert!(e.to_string().contains("x.png"), "{e}");
    }
}
