//! How an answer is judged against the library at a query (docs/answers.md): the best library
//! skill by the family's bar score, the regret of an answer, whether it is right within the
//! tolerance, and whether its refine matches what the library can do there.

use skillgraph_graph::DecisionKind;
use skillgraph_sim::Family;

/// An answer is right when its score is within this share of the best library answer's…
pub const RIGHT_RELATIVE: f64 = 0.10;
/// …plus this floor: flocking 0.02 bar multiples (about the figures' spread between two seeds),
/// adversarial 1 agent of survivor margin.
pub fn right_floor(family: Family) -> f64 {
    match family {
        Family::Flocking => 0.02,
        Family::Adversarial => 1.0,
    }
}

/// What a policy did at a query: its bar score (`BarMetrics::score`) and whether it passed the bar.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    pub score: f64,
    pub passed: bool,
}

/// Index of the best of the library's outcomes (highest score; ties: the first).
pub fn best(library: &[Outcome]) -> Option<usize> {
    (0..library.len()).max_by(|&a, &b| {
        library[a]
            .score
            .total_cmp(&library[b].score)
            .then(b.cmp(&a))
    })
}

/// How much worse `score` is than the best library score (0 when it is as good or better).
pub fn regret(best: f64, score: f64) -> f64 {
    (best - score).max(0.0)
}

/// Whether `score` is within the tolerance of the best library score `best`.
pub fn is_right(best: f64, score: f64, family: Family) -> bool {
    best - score <= RIGHT_RELATIVE * best.abs() + right_floor(family)
}

/// Whether the answer's kind matches the library: refine exactly where no library skill passes
/// the bar at the query.
pub fn refine_agrees(kind: DecisionKind, library: &[Outcome]) -> bool {
    (kind == DecisionKind::Refine) == !library.iter().any(|o| o.passed)
}

/// The `q`-quantile (0…1) of `values` by the nearest-rank rule; 0 for none.
pub fn quantile(values: &[f64], q: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let rank = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
    v[rank - 1]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A two-skill toy library at one query: skill A scores 1.2 bar multiples and passes, skill B
    /// 0.9 and fails.
    fn toy() -> [Outcome; 2] {
        [
            Outcome {
                score: 1.2,
                passed: true,
            },
            Outcome {
                score: 0.9,
                passed: false,
            },
        ]
    }

    #[test]
    fn regret_is_the_gap_to_the_best_library_skill() {
        let lib = toy();
        let b = best(&lib).unwrap();
        assert_eq!(b, 0);
        // answering B: 1.2 − 0.9 = 0.3; answering A: none; a blend better than A: none
        assert!((regret(lib[b].score, lib[1].score) - 0.3).abs() < 1e-12);
        assert_eq!(regret(lib[b].score, lib[0].score), 0.0);
        assert_eq!(regret(lib[b].score, 1.5), 0.0);
        // right within 10 % of 1.2 plus 0.02: down to 1.06
        assert!(is_right(1.2, 1.07, Family::Flocking));
        assert!(!is_right(1.2, 1.05, Family::Flocking));
        assert!(!is_right(1.2, 0.9, Family::Flocking));
        // adversarial margins: best 40 agents, 10 % + 1 = 5 agents
        assert!(is_right(40.0, 35.0, Family::Adversarial));
        assert!(!is_right(40.0, 34.9, Family::Adversarial));
    }

    #[test]
    fn refine_agrees_exactly_where_no_library_skill_passes() {
        let lib = toy();
        assert!(refine_agrees(DecisionKind::Select, &lib));
        assert!(!refine_agrees(DecisionKind::Refine, &lib));
        let failing = [lib[1], lib[1]];
        assert!(refine_agrees(DecisionKind::Refine, &failing));
        assert!(!refine_agrees(DecisionKind::Blend, &failing));
    }

    #[test]
    fn quantiles_by_nearest_rank() {
        let v: Vec<f64> = (1..=20).map(f64::from).collect();
        assert_eq!(quantile(&v, 0.95), 19.0);
        assert_eq!(quantile(&v, 1.0), 20.0);
        assert_eq!(quantile(&[], 0.95), 0.0);
    }
}
