//! The record of a training run, kept with the model it produced: the loss curve, the run's
//! summary numbers and what a warm start took over; the curve as CSV or as a plot.

use serde::{Deserialize, Serialize};

use crate::error::GraphError;
use crate::loss::Losses;

/// Loss curve point: the mean losses of one iteration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    pub iteration: usize,
    pub losses: Losses,
}

/// Summary numbers of a finished run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunStats {
    pub iterations_run: usize,
    pub steps: usize,
    pub seconds: f64,
    pub mean_step_ms: f64,
    pub mean_distinct_entities: f64,
    pub stopped_early: bool,
    pub final_losses: Losses,
    /// Set when the run started from an earlier model (a warm start).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warm_start: Option<WarmStart>,
}

/// What a warm start took over from the model it started from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WarmStart {
    pub from_version: String,
    /// Skills whose classes are unchanged: their relation vectors and embeddings are reused.
    pub reused_skills: usize,
    /// Skills new to (or changed in) the library: reference initialisation.
    pub new_skills: usize,
}

impl RunStats {
    /// The stats of a model built mid-run, to measure its quality.
    pub(crate) fn placeholder() -> RunStats {
        RunStats {
            iterations_run: 0,
            steps: 0,
            seconds: 0.0,
            mean_step_ms: 0.0,
            mean_distinct_entities: 0.0,
            stopped_early: false,
            final_losses: Losses::default(),
            warm_start: None,
        }
    }
}

/// Writes the loss curve as CSV
/// (`iteration,total,ranking,score,calibration,select,entity,orth,rival,mirror,twin`).
pub fn curve_csv(curve: &[CurvePoint]) -> String {
    let mut s = String::from(
        "iteration,total,ranking,score,calibration,select,entity,orth,rival,mirror,twin\n",
    );
    for c in curve {
        let l = &c.losses;
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{}\n",
            c.iteration,
            l.total,
            l.ranking,
            l.score,
            l.calibration,
            l.select,
            l.entity,
            l.orth,
            l.rival,
            l.mirror,
            l.twin
        ));
    }
    s
}

/// Plots the loss curve (log scale) into a PNG.
pub fn plot_curve(curve: &[CurvePoint], path: &std::path::Path) -> Result<(), GraphError> {
    use skillgraph_plot::{Chart, Series};
    let pick = |f: fn(&Losses) -> f64| -> Vec<(f64, f64)> {
        curve
            .iter()
            .map(|c| (c.iteration as f64, f(&c.losses)))
            .collect()
    };
    let (total, ranking, score) = (pick(|l| l.total), pick(|l| l.ranking), pick(|l| l.score));
    let (calibration, entity) = (pick(|l| l.calibration), pick(|l| l.entity));
    let (select, rival) = (pick(|l| l.select), pick(|l| l.rival));
    let (mirror, twin) = (pick(|l| l.mirror), pick(|l| l.twin));
    let named = [
        ("total", &total),
        ("ranking", &ranking),
        ("score", &score),
        ("calibration", &calibration),
        ("select", &select),
        ("rival", &rival),
        ("mirror", &mirror),
        ("twin", &twin),
        ("entity", &entity),
    ];
    let series: Vec<Series> = named
        .iter()
        .map(|(name, points)| Series::new(name, points))
        .collect();
    Chart::new(
        "skill-graph training loss, by term",
        "iteration",
        "loss (log scale)",
    )
    .log_y()
    .draw(path, &series)
    .map_err(|e| GraphError::Model(e.to_string()))
}
