//! SVG charts drawn on the server as markup (so every label is escaped like any other text):
//! line charts for loss and reward curves and request rates, and the horizontal score bars of a
//! query with the α_high / α_low lines. Every chart has a title, axis labels with units, ticks on
//! round numbers and a legend; colours come from the stylesheet (`.s0`…`.s5`).

use maud::{html, Markup};

const WIDTH: f64 = 720.0;
const LEFT: f64 = 70.0;
const RIGHT: f64 = 18.0;
const BOTTOM: f64 = 46.0;
/// Most points drawn per series (longer curves are thinned evenly, keeping the last point).
const MAX_POINTS: usize = 600;
/// Approximate width of one label character at the chart's font size.
const CHAR_WIDTH: f64 = 6.8;

/// One named line of points (x, y).
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
}

pub struct LineChart<'a> {
    /// Unique on the page (it names the title element).
    pub id: &'a str,
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub series: Vec<Series>,
}

/// About `target` round tick values covering [lo, hi] (steps of 1, 2 or 5 × 10^k).
pub fn ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    let (lo, hi) = if (hi - lo).abs() < 1e-12 {
        let pad = if lo.abs() > 1e-12 {
            lo.abs() * 0.1
        } else {
            1.0
        };
        (lo - pad, hi + pad)
    } else {
        (lo.min(hi), lo.max(hi))
    };
    let raw = (hi - lo) / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).floor();
    // Rounded to a few decimals past the step's, so 3 × 0.2 is 0.6 and not 0.6000000000000001.
    let scale = 10f64.powi((-step.log10().floor()).max(0.0) as i32 + 2);
    let mut out = Vec::new();
    let mut k = 0;
    loop {
        let t = ((first + k as f64) * step * scale).round() / scale;
        out.push(if t.abs() < step * 1e-9 { 0.0 } else { t });
        if t >= hi - step * 1e-9 {
            break;
        }
        k += 1;
    }
    out
}

/// A tick label with as many decimals as the step needs.
fn tick_label(value: f64, step: f64) -> String {
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10().floor()) as usize
    };
    let s = format!("{value:.decimals$}");
    if value.abs() >= 10_000.0 && decimals == 0 {
        // Thin spaces as thousands separators keep long episode numbers readable.
        let digits: Vec<char> = s.trim_start_matches('-').chars().collect();
        let mut grouped = String::new();
        for (i, c) in digits.iter().enumerate() {
            if i > 0 && (digits.len() - i) % 3 == 0 {
                grouped.push('\u{2009}');
            }
            grouped.push(*c);
        }
        if value < 0.0 {
            format!("-{grouped}")
        } else {
            grouped
        }
    } else {
        s
    }
}

fn thin(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    if points.len() <= MAX_POINTS {
        return points.to_vec();
    }
    let step = points.len().div_ceil(MAX_POINTS);
    let mut out: Vec<(f64, f64)> = points.iter().step_by(step).copied().collect();
    if let Some(last) = points.last() {
        if out.last() != Some(last) {
            out.push(*last);
        }
    }
    out
}

/// Legend entries laid out in rows across the chart; returns (x, row) per entry and the rows.
fn legend_layout(names: &[&str], width: f64) -> (Vec<(f64, usize)>, usize) {
    let (mut x, mut row) = (LEFT, 0);
    let mut out = Vec::new();
    for name in names {
        let w = 26.0 + name.chars().count() as f64 * CHAR_WIDTH + 18.0;
        if x + w > width - RIGHT && x > LEFT {
            x = LEFT;
            row += 1;
        }
        out.push((x, row));
        x += w;
    }
    (out, if names.is_empty() { 0 } else { row + 1 })
}

/// A line chart; an empty one says that there is nothing to draw yet.
pub fn line_chart(c: &LineChart) -> Markup {
    let series: Vec<(&Series, Vec<(f64, f64)>)> = c
        .series
        .iter()
        .map(|s| {
            let finite: Vec<(f64, f64)> = s
                .points
                .iter()
                .copied()
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .collect();
            (s, thin(&finite))
        })
        .collect();
    let all: Vec<(f64, f64)> = series.iter().flat_map(|(_, p)| p.iter().copied()).collect();
    if all.is_empty() {
        return html! {
            figure.chart-empty { figcaption { (c.title) } p.muted { "No points yet." } }
        };
    }
    let names: Vec<&str> = series.iter().map(|(s, _)| s.name.as_str()).collect();
    let (legend, legend_rows) = legend_layout(&names, WIDTH);
    let top = 30.0 + 18.0 * legend_rows as f64;
    let height = top + 220.0 + BOTTOM;
    let fold = |f: fn(f64, f64) -> f64, init: f64, pick: fn(&(f64, f64)) -> f64| {
        all.iter().map(pick).fold(init, f)
    };
    let (x_min, x_max) = (
        fold(f64::min, f64::INFINITY, |p| p.0),
        fold(f64::max, f64::NEG_INFINITY, |p| p.0),
    );
    let (y_min, y_max) = (
        fold(f64::min, f64::INFINITY, |p| p.1),
        fold(f64::max, f64::NEG_INFINITY, |p| p.1),
    );
    let xt = ticks(x_min, x_max, 6);
    let yt = ticks(y_min, y_max, 5);
    let (x0, x1) = (xt[0], *xt.last().expect("ticks are never empty"));
    let (y0, y1) = (yt[0], *yt.last().expect("ticks are never empty"));
    let plot_w = WIDTH - LEFT - RIGHT;
    let plot_h = height - top - BOTTOM;
    let sx = |x: f64| LEFT + (x - x0) / (x1 - x0).max(1e-12) * plot_w;
    let sy = |y: f64| top + plot_h - (y - y0) / (y1 - y0).max(1e-12) * plot_h;
    let x_step = xt.get(1).map(|t| t - xt[0]).unwrap_or(1.0);
    let y_step = yt.get(1).map(|t| t - yt[0]).unwrap_or(1.0);
    let title_id = format!("{}-title", c.id);
    let desc_id = format!("{}-desc", c.id);
    let summary = series
        .iter()
        .map(|(s, p)| match p.last() {
            Some((x, y)) => format!(
                "{}: {} points, last {} at {}",
                s.name,
                s.points.len(),
                tick_label(*y, y_step / 100.0),
                tick_label(*x, x_step)
            ),
            None => format!("{}: no points", s.name),
        })
        .collect::<Vec<_>>()
        .join("; ");
    html! {
        figure.chart {
            svg.chart-svg viewBox={"0 0 " (WIDTH) " " (height)} role="img"
                aria-labelledby=(title_id) aria-describedby=(desc_id) xmlns="http://www.w3.org/2000/svg" {
                title #(title_id) { (c.title) }
                desc #(desc_id) { (summary) }
                text.chart-title x=(LEFT) y="18" { (c.title) }
                @for ((x, row), (i, name)) in legend.iter().zip(names.iter().enumerate()) {
                    @let y = 34.0 + 18.0 * *row as f64;
                    line class={"legend-line s" (i % 6)} x1=(x) x2=(x + 22.0) y1=(y - 4.0) y2=(y - 4.0) {}
                    text.legend x=(x + 26.0) y=(y) { (name) }
                }
                @for t in &yt {
                    line.grid x1=(LEFT) x2=(WIDTH - RIGHT) y1=(sy(*t)) y2=(sy(*t)) {}
                    text.tick x=(LEFT - 6.0) y=(sy(*t) + 4.0) text-anchor="end" { (tick_label(*t, y_step)) }
                }
                @for t in &xt {
                    line.tick-mark x1=(sx(*t)) x2=(sx(*t)) y1=(top + plot_h) y2=(top + plot_h + 5.0) {}
                    text.tick x=(sx(*t)) y=(top + plot_h + 18.0) text-anchor="middle" { (tick_label(*t, x_step)) }
                }
                line.axis x1=(LEFT) x2=(WIDTH - RIGHT) y1=(top + plot_h) y2=(top + plot_h) {}
                line.axis x1=(LEFT) x2=(LEFT) y1=(top) y2=(top + plot_h) {}
                text.axis-label x=(LEFT + plot_w / 2.0) y=(height - 8.0) text-anchor="middle" { (c.x_label) }
                text.axis-label transform={"translate(16 " (top + plot_h / 2.0) ") rotate(-90)"} text-anchor="middle" { (c.y_label) }
                @for (i, (_, points)) in series.iter().enumerate() {
                    @let path = points.iter().map(|(x, y)| format!("{:.1},{:.1}", sx(*x), sy(*y))).collect::<Vec<_>>().join(" ");
                    @if points.len() == 1 {
                        circle class={"dot s" (i % 6)} cx=(sx(points[0].0)) cy=(sy(points[0].1)) r="3" {}
                    } @else {
                        polyline class={"line s" (i % 6)} fill="none" points=(path) {}
                    }
                }
            }
        }
    }
}

/// How a ranked skill figures in the decision.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum BarRole {
    /// Runs (selected, a blend member, or the base skill a refine uses meanwhile).
    Chosen,
    /// Left out of a blend.
    Excluded,
    Other,
}

pub struct Bar {
    pub label: String,
    pub value: f64,
    pub role: BarRole,
}

/// Horizontal bars of the top-k scores S on a fixed 0–1 axis, with the α_high and α_low lines.
pub fn score_bars(id: &str, title: &str, bars: &[Bar], alpha_high: f64, alpha_low: f64) -> Markup {
    const ROW: f64 = 22.0;
    let label_w = bars
        .iter()
        .map(|b| b.label.chars().count() as f64 * CHAR_WIDTH)
        .fold(60.0, f64::max)
        .min(220.0)
        + 12.0;
    let left = label_w + 8.0;
    let top = 52.0;
    let plot_h = ROW * bars.len().max(1) as f64;
    let height = top + plot_h + BOTTOM;
    let plot_w = WIDTH - left - 60.0;
    let sx = |x: f64| left + x.clamp(0.0, 1.0) * plot_w;
    let title_id = format!("{id}-title");
    let desc_id = format!("{id}-desc");
    let summary = bars
        .iter()
        .map(|b| format!("{} {:.3}", b.label, b.value))
        .collect::<Vec<_>>()
        .join(", ");
    let legend = [
        ("bar-chosen", "in the decision"),
        ("bar-excluded", "excluded from the blend"),
        ("bar-other", "other skills"),
    ];
    html! {
        figure.chart {
            svg.chart-svg viewBox={"0 0 " (WIDTH) " " (height)} role="img"
                aria-labelledby=(title_id) aria-describedby=(desc_id) xmlns="http://www.w3.org/2000/svg" {
                title #(title_id) { (title) }
                desc #(desc_id) { "Scores: " (summary) ". α_high " (alpha_high) ", α_low " (alpha_low) "." }
                text.chart-title x="8" y="18" { (title) }
                @for (i, (class, label)) in legend.iter().enumerate() {
                    @let x = 8.0 + i as f64 * 190.0;
                    rect class={"swatch " (class)} x=(x) y="28" width="14" height="10" {}
                    text.legend x=(x + 20.0) y="37" { (label) }
                }
                line.alpha-high x1="580" x2="602" y1="33" y2="33" {}
                text.legend x="606" y="37" { "α_high" }
                line.alpha-low x1="650" x2="672" y1="33" y2="33" {}
                text.legend x="676" y="37" { "α_low" }
                @for t in ticks(0.0, 1.0, 5) {
                    line.grid x1=(sx(t)) x2=(sx(t)) y1=(top) y2=(top + plot_h) {}
                    text.tick x=(sx(t)) y=(top + plot_h + 16.0) text-anchor="middle" { (tick_label(t, 0.2)) }
                }
                @for (i, b) in bars.iter().enumerate() {
                    @let y = top + i as f64 * ROW;
                    @let class = match b.role { BarRole::Chosen => "bar-chosen", BarRole::Excluded => "bar-excluded", BarRole::Other => "bar-other" };
                    text.bar-label x=(left - 8.0) y=(y + ROW * 0.68) text-anchor="end" { (b.label) }
                    rect class=(class) x=(left) y=(y + 3.0) width=(format!("{:.1}", sx(b.value) - left)) height=(ROW - 6.0) {
                        title { (b.label) ": S = " (format!("{:.4}", b.value)) }
                    }
                    text.bar-value x=(sx(b.value) + 4.0) y=(y + ROW * 0.68) { (format!("{:.3}", b.value)) }
                }
                line.axis x1=(left) x2=(left) y1=(top) y2=(top + plot_h) {}
                line.axis x1=(left) x2=(left + plot_w) y1=(top + plot_h) y2=(top + plot_h) {}
                line.alpha-high x1=(sx(alpha_high)) x2=(sx(alpha_high)) y1=(top - 6.0) y2=(top + plot_h) {}
                line.alpha-low x1=(sx(alpha_low)) x2=(sx(alpha_low)) y1=(top - 6.0) y2=(top + plot_h) {}
                text.axis-label x=(left + plot_w / 2.0) y=(height - 8.0) text-anchor="middle" {
                    "score S = S_e · S_t (0–1, dimensionless)"
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        assert_eq!(ticks(0.0, 1.0, 5), vec![0.0, 0.2, 0.4, 0.6, 0.8, 1.0]);
        let t = ticks(1.0, 1800.0, 6);
        assert_eq!(t.first(), Some(&0.0));
        assert!(*t.last().unwrap() >= 1800.0);
        let t = ticks(-47.6, -8.5, 5);
        assert!(t[0] <= -47.6 && *t.last().unwrap() >= -8.5);
        assert_eq!(t[1] - t[0], 10.0);
        // A flat series still gets an axis.
        assert!(ticks(3.0, 3.0, 5).len() >= 2);
    }

    #[test]
    fn tick_labels_use_the_decimals_of_the_step() {
        assert_eq!(tick_label(0.4, 0.2), "0.4");
        assert_eq!(tick_label(0.25, 0.05), "0.25");
        assert_eq!(tick_label(1500.0, 500.0), "1500");
        assert_eq!(tick_label(20000.0, 5000.0), "20\u{2009}000");
    }

    #[test]
    fn labels_are_escaped_text() {
        let chart = score_bars(
            "q",
            "top",
            &[Bar {
                label: "<script>alert(1)</script>".into(),
                value: 0.5,
                role: BarRole::Chosen,
            }],
            0.95,
            0.85,
        )
        .into_string();
        assert!(!chart.contains("<script>"));
        assert!(chart.contains("&lt;script&gt;"));
    }

    #[test]
    fn long_curves_are_thinned_but_keep_their_last_point() {
        let points: Vec<(f64, f64)> = (0..1801).map(|i| (i as f64, i as f64)).collect();
        let t = thin(&points);
        assert!(t.len() <= MAX_POINTS + 1);
        assert_eq!(t.last(), points.last());
    }

    #[test]
    fn an_empty_chart_says_so() {
        let c = line_chart(&LineChart {
            id: "c",
            title: "loss",
            x_label: "iteration",
            y_label: "loss",
            series: vec![],
        })
        .into_string();
        assert!(c.contains("No points yet"));
    }
}
