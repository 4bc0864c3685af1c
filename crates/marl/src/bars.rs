//! The evaluation bars a shipped skill must pass (docs/library.md): flocking
//! distance error and order over the last 100 steps, adversarial red survivors and win rate.

use serde::{Deserialize, Serialize};

use skillgraph_sim::Boundary;

use crate::evaluate::Evaluation;

/// Flocking: mean |d_ij − d_ref| ≤ 0.25·d_ref over the last 100 steps.
pub const FLOCKING_MAX_ERROR_RATIO: f64 = 0.25;
/// Flocking: order (mean neighbour velocity cosine) ≥ 0.98 over the last 100 steps.
pub const FLOCKING_MIN_ORDER: f64 = 0.98;
/// Flocking in a fixed-wall arena: order ≥ 0.75. Set from the measurement (docs/library.md): the
/// walls keep turning the flock, and trained fixed-arena skills reach about 0.8 while periodic
/// ones reach 0.99+; the distance bar is the same for both arenas.
pub const FLOCKING_FIXED_MIN_ORDER: f64 = 0.75;
/// Adversarial: at most 20 of 50 red alive on average (the reference leaves 22.1 at L = 6).
pub const ADVERSARIAL_MAX_RED_ALIVE: f64 = 20.0;
/// Adversarial goal (reported, the paper's Fig. 6b): green wins at least half the episodes.
pub const ADVERSARIAL_GOAL_WIN_RATE: f64 = 0.5;

/// One criterion of a bar.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Criterion {
    pub name: String,
    pub value: f64,
    /// Human-readable bar, e.g. `≤ 0.25`.
    pub bar: String,
    pub passed: bool,
    /// A goal that is reported but does not decide `passed` of the bar.
    pub goal_only: bool,
}

/// Whether an evaluation passes its family's bar.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BarCheck {
    pub passed: bool,
    pub criteria: Vec<Criterion>,
}

fn at_most(name: &str, value: f64, bar: f64, goal_only: bool) -> Criterion {
    Criterion {
        name: name.into(),
        value,
        bar: format!("≤ {bar}"),
        passed: value <= bar,
        goal_only,
    }
}

fn at_least(name: &str, value: f64, bar: f64, goal_only: bool) -> Criterion {
    Criterion {
        name: name.into(),
        value,
        bar: format!("≥ {bar}"),
        passed: value >= bar,
        goal_only,
    }
}

/// The figures a bar judges, of an evaluation or an atlas cell: flocking distance error / d_ref
/// and order, adversarial win rate and both teams' survivors (means over the episodes).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "family", rename_all = "lowercase")]
pub enum BarMetrics {
    Flocking {
        distance_error_ratio: f64,
        order: f64,
    },
    Adversarial {
        win_rate: f64,
        red_alive: f64,
        green_alive: f64,
    },
}

impl BarMetrics {
    /// The bar figures of `evaluation`.
    pub fn of(evaluation: &Evaluation) -> Self {
        match evaluation {
            Evaluation::Flocking(f) => BarMetrics::Flocking {
                distance_error_ratio: f.distance_error_ratio.mean,
                order: f.order.mean,
            },
            Evaluation::Adversarial(a) => BarMetrics::Adversarial {
                win_rate: a.win_rate,
                red_alive: a.red_alive.mean,
                green_alive: a.green_alive.mean,
            },
        }
    }

    /// The figures as numbers in declaration order (for averaging and interpolation).
    pub fn values(&self) -> Vec<f64> {
        match *self {
            BarMetrics::Flocking {
                distance_error_ratio,
                order,
            } => vec![distance_error_ratio, order],
            BarMetrics::Adversarial {
                win_rate,
                red_alive,
                green_alive,
            } => vec![win_rate, red_alive, green_alive],
        }
    }

    /// The same family's figures from `values` (in [`Self::values`] order).
    pub fn with_values(&self, values: &[f64]) -> Self {
        match self {
            BarMetrics::Flocking { .. } => BarMetrics::Flocking {
                distance_error_ratio: values[0],
                order: values[1],
            },
            BarMetrics::Adversarial { .. } => BarMetrics::Adversarial {
                win_rate: values[0],
                red_alive: values[1],
                green_alive: values[2],
            },
        }
    }

    /// One figure per family for comparing answers, higher is better (docs/answers.md):
    /// flocking the bar multiple of the weaker criterion, min(0.25 / ratio, order / order bar),
    /// at least 1 exactly where both criteria pass; adversarial the survivor margin green alive −
    /// red alive, the library's own ranking of adversarial policies.
    pub fn score(&self, boundary: Boundary) -> f64 {
        match *self {
            BarMetrics::Flocking {
                distance_error_ratio,
                order,
            } => (FLOCKING_MAX_ERROR_RATIO / distance_error_ratio.max(1e-9))
                .min(order / min_order(boundary)),
            BarMetrics::Adversarial {
                red_alive,
                green_alive,
                ..
            } => green_alive - red_alive,
        }
    }
}

/// The flocking order bar of an arena with `boundary`.
pub fn min_order(boundary: Boundary) -> f64 {
    match boundary {
        Boundary::Periodic => FLOCKING_MIN_ORDER,
        Boundary::Fixed => FLOCKING_FIXED_MIN_ORDER,
    }
}

/// Checks `evaluation` (made in an arena with `boundary`) against the bars above.
pub fn check(evaluation: &Evaluation, boundary: Boundary) -> BarCheck {
    check_metrics(&BarMetrics::of(evaluation), boundary)
}

/// Checks bar figures (measured in an arena with `boundary`) against the bars above.
pub fn check_metrics(metrics: &BarMetrics, boundary: Boundary) -> BarCheck {
    let criteria = match *metrics {
        BarMetrics::Flocking {
            distance_error_ratio,
            order,
        } => vec![
            at_most(
                "distance_error_ratio",
                distance_error_ratio,
                FLOCKING_MAX_ERROR_RATIO,
                false,
            ),
            at_least("order", order, min_order(boundary), false),
        ],
        BarMetrics::Adversarial {
            win_rate,
            red_alive,
            ..
        } => vec![
            at_most("red_alive", red_alive, ADVERSARIAL_MAX_RED_ALIVE, false),
            at_least("win_rate", win_rate, ADVERSARIAL_GOAL_WIN_RATE, true),
        ],
    };
    let passed = criteria.iter().all(|c| c.passed || c.goal_only);
    BarCheck { passed, criteria }
}

impl std::fmt::Display for BarCheck {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let parts: Vec<String> = self
            .criteria
            .iter()
            .map(|c| {
                let mark = if c.passed {
                    "ok"
                } else if c.goal_only {
                    "goal missed"
                } else {
                    "FAIL"
                };
                format!(
                    "{} {:.3} (bar {}{}: {mark})",
                    c.name,
                    c.value,
                    c.bar,
                    if c.goal_only { ", goal" } else { "" }
                )
            })
            .collect();
        write!(
            f,
            "{}: {}",
            if self.passed { "PASS" } else { "FAIL" },
            parts.join(", ")
        )
    }
}
