//! Categorical maps: panels of a 2-D slice, each rectangle coloured by the label it carries
//! (which skill, which blend, refine), side by side with one legend.

use std::path::Path;

use plotters::prelude::*;

use crate::font::{ensure_font, FONT};
use crate::style;
use crate::{draw_err, PlotError};

/// One rectangle of a map: `[x0, x1] × [y0, y1]` and the index of its label.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tile {
    pub x: (f64, f64),
    pub y: (f64, f64),
    pub label: usize,
}

/// One panel: its title and tiles.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    pub title: String,
    pub tiles: Vec<Tile>,
}

/// Kelly's colours of maximum contrast (white and grey left out): a map tells up to 20 labels
/// apart, more than the line charts' palette holds.
const COLORS: [RGBColor; 20] = [
    RGBColor(0, 103, 165),
    RGBColor(243, 132, 0),
    RGBColor(0, 136, 86),
    RGBColor(190, 0, 50),
    RGBColor(135, 86, 146),
    RGBColor(243, 195, 0),
    RGBColor(161, 202, 241),
    RGBColor(194, 178, 128),
    RGBColor(230, 143, 172),
    RGBColor(249, 147, 121),
    RGBColor(96, 78, 151),
    RGBColor(246, 166, 0),
    RGBColor(179, 68, 108),
    RGBColor(220, 211, 0),
    RGBColor(136, 45, 23),
    RGBColor(141, 182, 0),
    RGBColor(101, 69, 34),
    RGBColor(226, 88, 34),
    RGBColor(43, 61, 38),
    RGBColor(34, 34, 34),
];

/// The colour of label `i`: [`COLORS`] in turn; a label named `refine` is light grey.
fn label_color(i: usize, name: &str) -> RGBColor {
    if name == "refine" {
        RGBColor(205, 205, 205)
    } else {
        COLORS[i % COLORS.len()]
    }
}

/// Draws `panels` side by side over the same axes into a PNG, with a legend of `labels`
/// (those some tile uses) below.
pub fn map_chart(
    path: &Path,
    title: &str,
    (x_label, y_label): (&str, &str),
    panels: &[Panel],
    labels: &[String],
) -> Result<(), PlotError> {
    ensure_font();
    let tiles = || panels.iter().flat_map(|p| &p.tiles);
    if panels.is_empty() || tiles().next().is_none() {
        return Err(PlotError::Empty("a map needs tiles"));
    }
    if tiles().any(|t| t.label >= labels.len()) {
        return Err(PlotError::Empty("every tile needs a label"));
    }
    let x0 = tiles().map(|t| t.x.0).fold(f64::INFINITY, f64::min);
    let x1 = tiles().map(|t| t.x.1).fold(f64::NEG_INFINITY, f64::max);
    let y0 = tiles().map(|t| t.y.0).fold(f64::INFINITY, f64::min);
    let y1 = tiles().map(|t| t.y.1).fold(f64::NEG_INFINITY, f64::max);
    let used: Vec<usize> = (0..labels.len())
        .filter(|&i| tiles().any(|t| t.label == i))
        .collect();
    let legend_rows = used.len().div_ceil(3) as u32;
    let (w, h) = (460 * panels.len() as u32, 470 + 24 * legend_rows);
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| draw_err(path, e))?;
    let root = root
        .titled(title, (FONT, style::TITLE_SIZE))
        .map_err(|e| draw_err(path, e))?;
    let (top, legend) = root.split_vertically(430);
    for (area, panel) in top.split_evenly((1, panels.len())).iter().zip(panels) {
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, (FONT, style::SUBTITLE_SIZE))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| draw_err(path, e))?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .x_label_formatter(&|v: &f64| style::linear_tick(*v, style::decimals(x1 - x0)))
            .y_label_formatter(&|v: &f64| style::linear_tick(*v, style::decimals(y1 - y0)))
            .axis_desc_style((FONT, style::LABEL_SIZE))
            .label_style((FONT, style::TICK_SIZE))
            .draw()
            .map_err(|e| draw_err(path, e))?;
        chart
            .draw_series(panel.tiles.iter().map(|t| {
                Rectangle::new(
                    [(t.x.0, t.y.0), (t.x.1, t.y.1)],
                    label_color(t.label, &labels[t.label]).filled(),
                )
            }))
            .map_err(|e| draw_err(path, e))?;
    }
    for (k, &i) in used.iter().enumerate() {
        let (col, row) = ((k % 3) as i32, (k / 3) as i32);
        let (x, y) = (20 + col * (w as i32 / 3), 8 + row * 24);
        let color = label_color(i, &labels[i]);
        legend
            .draw(&Rectangle::new([(x, y), (x + 16, y + 16)], color.filled()))
            .map_err(|e| draw_err(path, e))?;
        legend
            .draw(&Text::new(
                labels[i].clone(),
                (x + 22, y),
                (FONT, style::TICK_SIZE),
            ))
            .map_err(|e| draw_err(path, e))?;
    }
    root.present().map_err(|e| draw_err(path, e))
}
