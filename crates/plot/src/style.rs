//! The project's one plotting style: a colour-blind-safe palette (Okabe and Ito's eight colours,
//! yellow left out: it vanishes on white), line styles, font sizes, and tick labels written to
//! the precision the axis needs.

use plotters::style::RGBColor;

/// Colours in the order cases get them: blue, vermillion, bluish green, reddish purple, orange,
/// sky blue, black.
pub const PALETTE: [RGBColor; 7] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
];

/// Grey for what is drawn as context (thresholds, the dead, walls of a periodic arena).
pub const GREY: RGBColor = RGBColor(150, 150, 150);

/// The `i`-th colour of the palette (wrapping).
pub fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// How a line is drawn: one style per scheme, so cases keep their colour across schemes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Dash {
    #[default]
    Solid,
    Dashed,
    Dotted,
}

pub const TITLE_SIZE: u32 = 22;
pub const SUBTITLE_SIZE: u32 = 15;
pub const LABEL_SIZE: u32 = 15;
pub const TICK_SIZE: u32 = 14;

/// Decimals a tick label needs on a linear axis spanning `span`: plotters puts about ten ticks
/// at steps of 1, 2 or 5 × 10^k, so the labels need the decimals of that step (none for ≥ 1).
pub fn decimals(span: f64) -> usize {
    if !(span.is_finite() && span > 0.0) {
        return 0;
    }
    let step = span / 10.0;
    // 1, 2 or 5 × 10^k all have the decimals of 10^k.
    (-(step.log10().floor() as i32)).max(0) as usize
}

/// A linear-axis tick label with `decimals` decimals, never "-0".
pub fn linear_tick(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

/// An integer-axis tick label: the integer, or nothing between integers.
pub fn integer_tick(v: f64) -> String {
    if (v - v.round()).abs() < 1e-9 {
        linear_tick(v.round(), 0)
    } else {
        String::new()
    }
}

/// A log-axis tick label: plain digits from 0.001 to 99 999, a power of ten beyond.
pub fn log_tick(v: f64) -> String {
    if (1e-3..1e5).contains(&v.abs()) {
        let decimals = (-(v.abs().log10().floor() as i32)).max(0) as usize;
        linear_tick(v, decimals)
    } else {
        format!("{v:.0e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimals_follow_the_tick_step() {
        assert_eq!(decimals(100.0), 0); // step 10
        assert_eq!(decimals(10.0), 0); // step 1
        assert_eq!(decimals(1.0), 1); // step 0.1
        assert_eq!(decimals(1.2), 1); // step 0.12 → 0.1
        assert_eq!(decimals(0.05), 3); // step 0.005
        assert_eq!(decimals(0.0), 0);
    }

    #[test]
    fn tick_labels_are_as_precise_as_the_data() {
        assert_eq!(linear_tick(1.599_999_999_9, 1), "1.6");
        assert_eq!(linear_tick(-0.000_01, 2), "0.00");
        assert_eq!(integer_tick(3.0), "3");
        assert_eq!(integer_tick(2.5), "");
        assert_eq!(log_tick(0.01), "0.01");
        assert_eq!(log_tick(200.0), "200");
        assert_eq!(log_tick(1e-4), "1e-4");
    }
}
