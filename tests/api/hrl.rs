//! The Table III decision protocol for the skill graph in-process (docs/hrl.md): on a short
//! scenario with the paper model every decision names the stage's expected skill(s), the stage-3
//! decisions are the `floc_3_fixed` + `floc_4_fixed` blend, and query noise is seeded.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use skillgraph::graph::{DecisionKind, GraphModel, Library};
use skillgraph::lab::rho_succ::{
    load_policies, stage_skills, with_low_level, Drift, GraphDecider, MAPPO_LOW_LEVEL_DIR,
};
use skillgraph::lab::success::is_success;
use skillgraph::marl::hrl::run_protocol;
use skillgraph::sim::scenario::{ScenarioConfig, Stage};

use crate::helpers::{paper_model, skills_dir};

#[tokio::test]
async fn skill_graph_decides_every_interval_with_the_expected_skills() {
    let model_path = paper_model().await;
    tokio::task::spawn_blocking(move || {
        let library = Library::load(&skills_dir()).unwrap();
        let model = GraphModel::load(&model_path, &library).unwrap();
        // floc_4_fixed stands in for the stage-3 MAPPO skill; the skill graph never names it.
        let policies = load_policies(
            &library,
            &skills_dir(),
            &skills_dir().join("floc_4_fixed.safetensors"),
        )
        .unwrap();
        let mut cfg = ScenarioConfig::paper(10);
        cfg.limits = [300, 600, 30];
        let drift = Drift::new(&library).unwrap();
        let mut decider = GraphDecider {
            model: &model,
            drift: &drift,
            noise: 0.0,
            rng: ChaCha8Rng::seed_from_u64(0),
        };
        let run = run_protocol(&cfg, 4, 10, false, &mut decider, &policies).unwrap();
        let stages: Vec<Stage> = run.records.iter().map(|r| r.stage).collect();
        assert_eq!(stages, Stage::ALL, "{:?}", run.records);
        // A decision every 10 steps from step 0, and one at each stage start off that grid; in
        // stage 1 one per group.
        let mut starts = Vec::new();
        let mut total = 0u32;
        for r in &run.records {
            starts.push(total);
            total += r.steps;
        }
        let stage1 = run.records[0].steps;
        let expected: usize = (0..total)
            .filter(|s| s % 10 == 0 || starts.contains(s))
            .map(|s| if s < stage1 { 2 } else { 1 })
            .sum();
        assert_eq!(run.decisions.len(), expected, "{:?}", run.decisions);
        assert_eq!(run.rho_succ(), 1.0, "{:?}", run.decisions);
        for d in run.decisions.iter().filter(|d| d.stage == Stage::Survivors) {
            let mut names = d.skills.clone();
            names.sort();
            assert_eq!(names, ["floc_3_fixed", "floc_4_fixed"]);
        }
        // ±10 % query noise: seeded (the same seed gives the same decisions).
        let noisy = |seed| {
            let mut d = GraphDecider {
                model: &model,
                drift: &drift,
                noise: 0.1,
                rng: ChaCha8Rng::seed_from_u64(seed),
            };
            run_protocol(&cfg, 4, 10, false, &mut d, &policies).unwrap()
        };
        assert_eq!(noisy(5).decisions, noisy(5).decisions);
    })
    .await
    .unwrap();
}

#[test]
fn a_skill_graph_success_needs_exactly_the_expected_set() {
    use DecisionKind::*;
    let graph_success =
        |stage, kind, names: &[&str]| is_success(stage, kind, names.iter().copied());
    assert!(graph_success(Stage::Flocking, Select, &["floc_3_fixed"]));
    assert!(!graph_success(Stage::Flocking, Refine, &["floc_3_fixed"]));
    assert!(graph_success(
        Stage::Survivors,
        Blend,
        &["floc_4_fixed", "floc_3_fixed"]
    ));
    assert!(!graph_success(Stage::Survivors, Select, &["floc_3_fixed"]));
    assert!(!graph_success(
        Stage::Adversarial,
        Select,
        &["adve_6_fixed"]
    ));
}

#[test]
fn scheme_2s_mappo_low_level_stands_in_for_the_three_stage_skills_only() {
    let library = Library::load(&skills_dir()).unwrap();
    let survivors = skills_dir().join("hrl/floc_d06_fixed.safetensors");
    let policies = load_policies(&library, &skills_dir(), &survivors).unwrap();
    let stages = stage_skills();
    let mappo =
        with_low_level(&policies, &skills_dir().join(MAPPO_LOW_LEVEL_DIR), &stages).unwrap();
    assert_eq!(mappo.len(), policies.len(), "no skill added or lost");
    let stage_names = [&stages.flocking, &stages.fight, &stages.survivors];
    for (name, policy) in &policies {
        if stage_names.contains(&name) {
            assert_ne!(
                &mappo[name], policy,
                "{name} is replaced by its MAPPO skill"
            );
        } else {
            assert_eq!(&mappo[name], policy, "{name} stays the library's");
        }
    }
    // The shipped MAPPO fight skill reads the 28-value observation (no health), the library's 32.
    assert_eq!(mappo[&stages.fight].obs_dim(), 28);
    assert_eq!(policies[&stages.fight].obs_dim(), 32);
    let err = with_low_level(&policies, &skills_dir().join("no-such-dir"), &stages).unwrap_err();
    assert!(err.to_string().contains("--low-level mappo"), "{err}");
}
