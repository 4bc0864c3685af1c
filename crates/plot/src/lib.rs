//! PNG charts (line curves, bar charts) drawn with plotters and an embedded DejaVu Sans font, so
//! plots work in slim containers without system fonts. Other crates call [`ensure_font`] first.

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::FontStyle;

/// The font family name under which the embedded font is registered.
pub const FONT: &str = "sans-serif";

static FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("cannot draw {path}: {message}")]
    Draw { path: String, message: String },
    #[error("nothing to plot: {0}")]
    Empty(&'static str),
}

/// Registers the embedded font with plotters (idempotent, cheap after the first call).
pub fn ensure_font() {
    REGISTER.call_once(|| {
        for style in [FontStyle::Normal, FontStyle::Bold] {
            // The bytes are a valid TrueType file compiled into the binary.
            if plotters::style::register_font(FONT, style, FONT_BYTES).is_err() {
                panic!("the embedded font does not parse");
            }
        }
    });
}

/// One named curve of (x, y) points.
pub struct Series<'a> {
    pub name: &'a str,
    pub points: &'a [(f64, f64)],
}

fn draw_err(path: &Path, err: impl std::fmt::Display) -> PlotError {
    PlotError::Draw {
        path: path.display().to_string(),
        message: err.to_string(),
    }
}

/// Draws curves on one set of axes into a PNG; `log_y` uses a log scale (values ≤ 0 are skipped).
pub fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
    log_y: bool,
) -> Result<(), PlotError> {
    ensure_font();
    let keep = |y: f64| y.is_finite() && (!log_y || y > 0.0);
    let points = series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|p| p.0.is_finite() && keep(p.1));
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in points {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x0 > x1 {
        return Err(PlotError::Empty("no finite points"));
    }
    if x1 - x0 < 1e-12 {
        x1 = x0 + 1.0;
    }
    if y1 - y0 < 1e-12 {
        y1 = y0 + y0.abs().max(1.0) * 0.1;
        if !log_y {
            y0 -= y0.abs().max(1.0) * 0.1;
        }
    }
    let root = BitMapBackend::new(path, (960, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| draw_err(path, e))?;
    let colors = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];
    let mut builder = ChartBuilder::on(&root);
    builder
        .caption(title, (FONT, 24))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70);
    macro_rules! draw_series {
        ($chart:expr) => {{
            let mut chart = $chart;
            let log_label = |v: &f64| format!("{v:.0e}");
            let plain_label = |v: &f64| format!("{v}");
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(y_label)
                .y_label_formatter(if log_y { &log_label } else { &plain_label })
                .label_style((FONT, 14))
                .draw()
                .map_err(|e| draw_err(path, e))?;
            for (i, s) in series.iter().enumerate() {
                let color = colors[i % colors.len()];
                let pts: Vec<(f64, f64)> = s
                    .points
                    .iter()
                    .copied()
                    .filter(|p| p.0.is_finite() && keep(p.1))
                    .collect();
                chart
                    .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                    .map_err(|e| draw_err(path, e))?
                    .label(s.name)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
            }
            chart
                .configure_series_labels()
                .label_font((FONT, 14))
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(|e| draw_err(path, e))?;
        }};
    }
    if log_y {
        draw_series!(builder
            .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
            .map_err(|e| draw_err(path, e))?);
    } else {
        draw_series!(builder
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| draw_err(path, e))?);
    }
    root.present().map_err(|e| draw_err(path, e))
}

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
        .caption(title, (FONT, 22))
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
        .y_labels(n)
        .y_label_formatter(&row_label)
        .label_style((FONT, 14))
        .draw()
        .map_err(|e| draw_err(path, e))?;
    chart
        .draw_series(values.iter().enumerate().map(|(i, &v)| {
            let row = n - 1 - i;
            let color = if v > highlight {
                RED.mix(0.8)
            } else {
                BLUE.mix(0.6)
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_chart_writes_a_png() {
        let dir = std::env::temp_dir().join(format!("sgplot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("curve.png");
        let pts: Vec<(f64, f64)> = (1..50).map(|i| (i as f64, 1.0 / i as f64)).collect();
        line_chart(
            &path,
            "loss",
            "step",
            "loss",
            &[Series {
                name: "total",
                points: &pts,
            }],
            true,
        )
        .unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
    }

    #[test]
    fn bar_chart_rejects_mismatched_lengths() {
        let path = std::env::temp_dir().join("sgplot-never.png");
        assert!(bar_chart(&path, "t", &["a".into()], &[0.1, 0.2], 0.9).is_err());
    }
}
