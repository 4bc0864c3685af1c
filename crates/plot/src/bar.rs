//! Horizontal bar charts of labelled scores in [0, 1], best on top.

use std::path::Path;

use plotters::prelude::*;

use crate::font::{ensure_font, FONT};
use crate::style;
use crate::{draw_err, PlotError};

/// Draws a horizontal bar chart of labelled values in [0, 1] (scores, best first from the top)
/// into a PNG; bars above `highlight` are drawn in a second colour.
pub fn bar_chart(
    path: &Path,
    title: &str,
    labels: &[String],
    values: &[f64],
    highlight: f64,
) -> Result<(), PlotError> {
    ensure_font();
    if labels.is_empty() || labels.len() != values.len() {
        return Err(PlotError::Empty("bar chart needs one value per label"));
    }
    let n = labels.len();
    let root = BitMapBackend::new(path, (900, 120 + 32 * n as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| draw_err(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FONT, style::TITLE_SIZE))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(170)
        .build_cartesian_2d(0.0..1.05f64, (0..n).into_segmented())
        .map_err(|e| draw_err(path, e))?;
    // Row i of the chart (counted from the bottom) shows label n − 1 − i, so the best is on top.
    let row_label = |v: &SegmentValue<usize>| match v {
        SegmentValue::CenterOf(i) | SegmentValue::Exact(i) if *i < n => labels[n - 1 - *i].clone(),
        _ => String::new(),
    };
    chart
        .configure_mesh()
        .disable_y_mesh()
        .x_desc("score S")
        .x_label_formatter(&|v: &f64| style::linear_tick(*v, 1))
        .y_labels(n)
        .y_label_formatter(&row_label)
        .axis_desc_style((FONT, style::LABEL_SIZE))
        .label_style((FONT, style::TICK_SIZE))
        .draw()
        .map_err(|e| draw_err(path, e))?;
    chart
        .draw_series(values.iter().enumerate().map(|(i, &v)| {
            let row = n - 1 - i;
            let color = if v > highlight {
                style::color(1).mix(0.85)
            } else {
                style::color(0).mix(0.7)
            };
            let mut bar = Rectangle::new(
                [
                    (0.0, SegmentValue::Exact(row)),
                    (v.clamp(0.0, 1.05), SegmentValue::Exact(row + 1)),
                ],
                color.filled(),
            );
            bar.set_margin(3, 3, 0, 0);
            bar
        }))
        .map_err(|e| draw_err(path, e))?;
    root.present().map_err(|e| draw_err(path, e))
}
