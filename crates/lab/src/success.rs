//! When a decision succeeds (ρ_succ, docs/training.md#mappo and the paper's §V-C): it selects or blends
//! exactly the stage's expected skills; a refine never does. The scenario against the service and
//! both schemes of Table III count with this one rule.

use skillgraph_graph::DecisionKind;
use skillgraph_sim::scenario::Stage;

/// The skills the paper's skill graph uses per stage (docs/scenario.md): select `floc_3_fixed`, select
/// `adve_2_fixed`, blend `floc_4_fixed` + `floc_3_fixed`.
pub const EXPECTED: [&[&str]; 3] = [
    &["floc_3_fixed"],
    &["adve_2_fixed"],
    &["floc_3_fixed", "floc_4_fixed"],
];

/// The skills `stage` expects.
pub fn expected(stage: Stage) -> &'static [&'static str] {
    EXPECTED[stage.number() - 1]
}

/// Whether a decision of `kind` naming `skills` (repeats allowed) succeeds at `stage`.
pub fn is_success<'a>(
    stage: Stage,
    kind: DecisionKind,
    skills: impl IntoIterator<Item = &'a str>,
) -> bool {
    let mut used: Vec<&str> = skills.into_iter().collect();
    used.sort_unstable();
    used.dedup();
    let mut want = expected(stage).to_vec();
    want.sort_unstable();
    kind != DecisionKind::Refine && used == want
}

#[cfg(test)]
mod tests {
    use super::*;
    use DecisionKind::*;

    #[test]
    fn success_needs_exactly_the_expected_skills() {
        assert!(is_success(Stage::Flocking, Select, ["floc_3_fixed"]));
        assert!(!is_success(Stage::Flocking, Select, ["floc_4_fixed"]));
        assert!(!is_success(Stage::Flocking, Refine, ["floc_3_fixed"]));
        assert!(is_success(
            Stage::Survivors,
            Blend,
            ["floc_4_fixed", "floc_3_fixed"]
        ));
        assert!(!is_success(Stage::Survivors, Select, ["floc_4_fixed"]));
        assert!(!is_success(
            Stage::Survivors,
            Blend,
            ["floc_4_fixed", "floc_3_fixed", "floc_2_fixed"]
        ));
        assert!(is_success(Stage::Adversarial, Select, ["adve_2_fixed"]));
    }

    #[test]
    fn a_repeated_member_counts_once() {
        assert!(is_success(
            Stage::Flocking,
            Blend,
            ["floc_3_fixed", "floc_3_fixed"]
        ));
    }
}
