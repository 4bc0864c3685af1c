//! PNG charts in one plotting style (`style`): line charts with the legend beside the data
//! (`line`), bar charts of scores (`bar`), categorical maps of 2-D slices (`map`), all with an
//! embedded font (`font`), so plots work in slim containers without system fonts. The swarm
//! pictures of the simulator use the same font and palette.

mod bar;
mod font;
mod line;
mod map;
pub mod style;

use std::path::Path;

pub use bar::bar_chart;
pub use font::{ensure_font, FONT};
pub use line::{Chart, Series};
pub use map::{map_chart, Panel, Tile};
pub use style::Dash;

#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("cannot draw {path}: {message}")]
    Draw { path: String, message: String },
    #[error("nothing to plot: {0}")]
    Empty(&'static str),
}

fn draw_err(path: &Path, err: impl std::fmt::Display) -> PlotError {
    PlotError::Draw {
        path: path.display().to_string(),
        message: err.to_string(),
    }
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
        Chart::new("loss", "step", "loss")
            .log_y()
            .draw(&path, &[Series::new("total", &pts)])
            .unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
    }

    #[test]
    fn a_chart_without_finite_points_is_refused() {
        let path = std::env::temp_dir().join("sgplot-never.png");
        let nan = [(f64::NAN, 1.0)];
        assert!(matches!(
            Chart::new("t", "x", "y").draw(&path, &[Series::new("s", &nan)]),
            Err(PlotError::Empty(_))
        ));
    }

    #[test]
    fn bar_chart_rejects_mismatched_lengths() {
        let path = std::env::temp_dir().join("sgplot-never.png");
        assert!(bar_chart(&path, "t", &["a".into()], &[0.1, 0.2], 0.9).is_err());
    }
}
