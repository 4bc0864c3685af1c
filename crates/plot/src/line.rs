//! Line charts: curves on one set of axes, the legend in a panel beside the data (never on it),
//! tick labels to the data's precision, one colour per case and one line style per scheme.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::font::{ensure_font, FONT};
use crate::style::{self, Dash};
use crate::{draw_err, PlotError};

/// One named curve of (x, y) points. Its colour is the palette's colour of its position in the
/// chart unless [`Series::color`] sets one; [`Series::dash`] sets its line style.
#[derive(Debug, Clone, Copy)]
pub struct Series<'a> {
    pub name: &'a str,
    pub points: &'a [(f64, f64)],
    pub color: Option<RGBColor>,
    pub dash: Dash,
}

impl<'a> Series<'a> {
    pub fn new(name: &'a str, points: &'a [(f64, f64)]) -> Self {
        Self {
            name,
            points,
            color: None,
            dash: Dash::Solid,
        }
    }

    pub fn color(self, color: RGBColor) -> Self {
        Self {
            color: Some(color),
            ..self
        }
    }

    pub fn dash(self, dash: Dash) -> Self {
        Self { dash, ..self }
    }
}

/// What a line chart shows: the title says what is compared, the subtitle on what (seeds,
/// episodes); `log_y` draws y on a log scale (values ≤ 0 are left out), `integer_x` ticks x at
/// integers only.
#[derive(Debug, Clone, Copy)]
pub struct Chart<'a> {
    pub title: &'a str,
    pub subtitle: Option<&'a str>,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub log_y: bool,
    pub integer_x: bool,
}

const HEIGHT: u32 = 600;
const PLOT_WIDTH: u32 = 900;
/// The legend's sample line and the gap before its text, in pixels.
const SAMPLE: i32 = 34;
const ROW: i32 = 24;

impl<'a> Chart<'a> {
    pub fn new(title: &'a str, x_label: &'a str, y_label: &'a str) -> Self {
        Self {
            title,
            subtitle: None,
            x_label,
            y_label,
            log_y: false,
            integer_x: false,
        }
    }

    pub fn subtitle(self, subtitle: &'a str) -> Self {
        Self {
            subtitle: Some(subtitle),
            ..self
        }
    }

    pub fn log_y(self) -> Self {
        Self {
            log_y: true,
            ..self
        }
    }

    pub fn integer_x(self) -> Self {
        Self {
            integer_x: true,
            ..self
        }
    }

    fn keeps(&self, p: (f64, f64)) -> bool {
        p.0.is_finite() && p.1.is_finite() && (!self.log_y || p.1 > 0.0)
    }

    /// The drawn ranges: the data's, with a margin on linear y so no line lies on the frame.
    fn ranges(&self, series: &[Series<'_>]) -> Result<([f64; 2], [f64; 2]), PlotError> {
        let (mut x, mut y) = ([f64::MAX, f64::MIN], [f64::MAX, f64::MIN]);
        for &p in series.iter().flat_map(|s| s.points) {
            if self.keeps(p) {
                x = [x[0].min(p.0), x[1].max(p.0)];
                y = [y[0].min(p.1), y[1].max(p.1)];
            }
        }
        if x[0] > x[1] {
            return Err(PlotError::Empty("no finite points"));
        }
        if x[1] - x[0] < 1e-12 {
            x = [x[0] - 0.5, x[0] + 0.5];
        }
        if self.log_y {
            if y[1] / y[0] < 1.0 + 1e-9 {
                y = [y[0] / 2.0, y[1] * 2.0];
            }
        } else {
            let pad = if y[1] - y[0] < 1e-12 {
                y[0].abs().max(1.0) * 0.1
            } else {
                (y[1] - y[0]) * 0.04
            };
            y = [y[0] - pad, y[1] + pad];
        }
        Ok((x, y))
    }

    /// Draws the curves into a PNG at `path`.
    pub fn draw(&self, path: &Path, series: &[Series<'_>]) -> Result<(), PlotError> {
        ensure_font();
        let (x, y) = self.ranges(series)?;
        let tick: TextStyle = (FONT, style::TICK_SIZE).into();
        let legend_width = {
            let probe = BitMapBackend::new(path, (1, 1)).into_drawing_area();
            let widest = series
                .iter()
                .map(|s| {
                    probe
                        .estimate_text_size(s.name, &tick)
                        .map_or(0, |(w, _)| w)
                })
                .max()
                .unwrap_or(0);
            widest + SAMPLE as u32 + 40
        };
        let root =
            BitMapBackend::new(path, (PLOT_WIDTH + legend_width, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| draw_err(path, e))?;
        let mut area = root
            .titled(self.title, (FONT, style::TITLE_SIZE))
            .map_err(|e| draw_err(path, e))?;
        if let Some(subtitle) = self.subtitle {
            area = area
                .titled(
                    subtitle,
                    (FONT, style::SUBTITLE_SIZE).into_font().color(&style::GREY),
                )
                .map_err(|e| draw_err(path, e))?;
        }
        let (plot, legend) = area.split_horizontally(PLOT_WIDTH);
        let colors: Vec<RGBColor> = series
            .iter()
            .enumerate()
            .map(|(i, s)| s.color.unwrap_or_else(|| style::color(i)))
            .collect();
        let mut builder = ChartBuilder::on(&plot);
        builder
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(78);
        let x_decimals = style::decimals(x[1] - x[0]);
        let y_decimals = style::decimals(y[1] - y[0]);
        let x_tick = |v: &f64| {
            if self.integer_x {
                style::integer_tick(*v)
            } else {
                style::linear_tick(*v, x_decimals)
            }
        };
        let y_tick = |v: &f64| {
            if self.log_y {
                style::log_tick(*v)
            } else {
                style::linear_tick(*v, y_decimals)
            }
        };
        let x_ticks = if self.integer_x {
            ((x[1] - x[0]).round() as usize + 1).clamp(2, 12)
        } else {
            10
        };
        macro_rules! draw_on {
            ($chart:expr) => {{
                let mut chart = $chart.map_err(|e| draw_err(path, e))?;
                chart
                    .configure_mesh()
                    .x_desc(self.x_label)
                    .y_desc(self.y_label)
                    .x_labels(x_ticks)
                    .x_label_formatter(&x_tick)
                    .y_label_formatter(&y_tick)
                    .light_line_style(WHITE.mix(0.0))
                    .bold_line_style(BLACK.mix(0.12))
                    .axis_desc_style((FONT, style::LABEL_SIZE))
                    .label_style(tick.clone())
                    .draw()
                    .map_err(|e| draw_err(path, e))?;
                for (s, &color) in series.iter().zip(&colors) {
                    let points = s.points.iter().copied().filter(|&p| self.keeps(p));
                    let line = color.stroke_width(2);
                    match s.dash {
                        Dash::Solid => chart.draw_series(LineSeries::new(points, line)).map(drop),
                        Dash::Dashed => chart
                            .draw_series(DashedLineSeries::new(points, 10, 6, line))
                            .map(drop),
                        Dash::Dotted => chart
                            .draw_series(DashedLineSeries::new(points, 3, 5, line))
                            .map(drop),
                    }
                    .map_err(|e| draw_err(path, e))?;
                }
            }};
        }
        if self.log_y {
            draw_on!(builder.build_cartesian_2d(x[0]..x[1], (y[0]..y[1]).log_scale()));
        } else {
            draw_on!(builder.build_cartesian_2d(x[0]..x[1], y[0]..y[1]));
        }
        draw_legend(&legend, series, &colors).map_err(|e| draw_err(path, e))?;
        root.present().map_err(|e| draw_err(path, e))
    }
}

/// The legend panel: one row per series, its line sample (colour and style) and its name.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    series: &[Series<'_>],
    colors: &[RGBColor],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let font = (FONT, style::TICK_SIZE).into_font();
    for (i, (s, &color)) in series.iter().zip(colors).enumerate() {
        let y = 30 + i as i32 * ROW;
        let line = color.stroke_width(2);
        let pieces: Vec<(i32, i32)> = match s.dash {
            Dash::Solid => vec![(8, 8 + SAMPLE - 6)],
            Dash::Dashed => vec![(8, 18), (22, 32)],
            Dash::Dotted => vec![(8, 11), (15, 18), (22, 25), (29, 32)],
        };
        for (a, b) in pieces {
            area.draw(&PathElement::new(vec![(a, y), (b, y)], line))?;
        }
        area.draw(&Text::new(
            s.name.to_string(),
            (8 + SAMPLE, y - style::TICK_SIZE as i32 / 2),
            font.clone(),
        ))?;
    }
    Ok(())
}
