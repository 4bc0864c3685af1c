//! What a scenario run reports: per stage the decision and its outcome, per case ρ_succ and the
//! summary line (stage durations, how the fight ended, the survivors' order).

use std::fmt::Write as _;

use skillgraph_sim::metrics::mean_std;
use skillgraph_sim::scenario::{Case, Stage, StageEnd, StageRecord, GROUPS};
use skillgraph_wire::query::DecisionKindView;

/// One stage of one run: the service's decision and what came of it.
#[derive(Debug, Clone)]
pub struct StageReport {
    pub record: StageRecord,
    pub kind: DecisionKindView,
    /// (skill, weight) as decided.
    pub skills: Vec<(String, f64)>,
    pub success: bool,
}

/// One seed of one case.
#[derive(Debug, Clone)]
pub struct RunReport {
    pub seed: u64,
    pub stages: Vec<StageReport>,
}

/// Every seed of one case.
#[derive(Debug, Clone)]
pub struct CaseReport {
    pub case: Case,
    pub runs: Vec<RunReport>,
}

impl CaseReport {
    /// (successful, total) decisions.
    pub fn decisions(&self) -> (usize, usize) {
        let all = self.runs.iter().flat_map(|r| &r.stages);
        let total = all.clone().count();
        (all.filter(|s| s.success).count(), total)
    }

    pub fn rho_succ(&self) -> f64 {
        ratio(self.decisions())
    }
}

/// Every case of a scenario run.
#[derive(Debug, Clone)]
pub struct Report {
    pub cases: Vec<CaseReport>,
}

impl Report {
    /// ρ_succ over every decision of every case.
    pub fn rho_succ(&self) -> f64 {
        ratio(
            self.cases
                .iter()
                .map(CaseReport::decisions)
                .fold((0, 0), |(s, t), (a, b)| (s + a, t + b)),
        )
    }
}

fn ratio((successes, total): (usize, usize)) -> f64 {
    if total == 0 {
        0.0
    } else {
        successes as f64 / total as f64
    }
}

/// The decision kind as the output prints it.
pub(crate) fn kind_name(kind: DecisionKindView) -> &'static str {
    match kind {
        DecisionKindView::Select => "select",
        DecisionKindView::Blend => "blend",
        DecisionKindView::Refine => "refine",
    }
}

/// One line of a stage's outcome.
pub(crate) fn describe(r: &StageRecord) -> String {
    let mut s = format!(
        "{} steps, {}, survivors A {} B {}",
        r.steps, r.end, r.alive[0], r.alive[1]
    );
    if let Some(order) = r.order {
        let _ = write!(s, ", order {order:.3}");
    }
    if let Some(e) = r.distance_error {
        let _ = write!(s, ", distance_error {e:.3}");
    }
    s
}

/// Per case: decisions, mean ± std stage durations, how stage 2 ended and the survivors.
pub(crate) fn summarise(c: &CaseReport) -> String {
    let stat = |values: &[f64]| {
        let (m, s) = mean_std(values);
        format!("{m:.1} ± {s:.1}")
    };
    let (succ, total) = c.decisions();
    let mut s = format!(
        "summary {}: {} seeds, {succ}/{total} decisions successful",
        c.case,
        c.runs.len()
    );
    for stage in Stage::ALL {
        let records: Vec<&StageRecord> = c
            .runs
            .iter()
            .filter_map(|r| r.stages.get(stage.number() - 1).map(|s| &s.record))
            .collect();
        if records.is_empty() {
            let _ = write!(s, "; stage {} never reached", stage.number());
            continue;
        }
        let steps: Vec<f64> = records.iter().map(|r| f64::from(r.steps)).collect();
        let _ = write!(
            s,
            "; stage {} ({} runs) {} steps",
            stage.number(),
            records.len(),
            stat(&steps)
        );
        if stage == Stage::Adversarial {
            let alive =
                |g: usize| -> Vec<f64> { records.iter().map(|r| f64::from(r.alive[g])).collect() };
            let wins = |g: usize| {
                records
                    .iter()
                    .filter(|r| r.end == StageEnd::Eliminated { survivor: g })
                    .count()
            };
            let timeouts = records
                .iter()
                .filter(|r| matches!(r.end, StageEnd::Timeout | StageEnd::BothEliminated))
                .count();
            let lost =
                |g: usize| -> f64 { records.iter().filter_map(|r| r.damage).map(|d| d[g]).sum() };
            let exchange = if lost(0) > 0.0 {
                format!("{:.2}", lost(1) / lost(0))
            } else {
                "–".to_string()
            };
            let _ = write!(
                s,
                ", survivors A {} B {}, {} survives {}×, {} survives {}×, unresolved {timeouts}, fight win rate A {:.2}, exchange ratio {exchange}",
                stat(&alive(0)),
                stat(&alive(1)),
                GROUPS[0],
                wins(0),
                GROUPS[1],
                wins(1),
                wins(0) as f64 / records.len() as f64
            );
        }
        if stage == Stage::Survivors {
            let order: Vec<f64> = records.iter().filter_map(|r| r.order).collect();
            let error: Vec<f64> = records.iter().filter_map(|r| r.distance_error).collect();
            let (o, _) = mean_std(&order);
            let (e, _) = mean_std(&error);
            let _ = write!(s, ", order {o:.3}, distance_error {e:.3}");
        }
    }
    s
}
