//! The HRL-MAPPO high level (docs/training.md#mappo): its observation and reward against hand-computed
//! values, the distractor rule, and the decision protocol on a short scenario (decision times,
//! success counting, the recorded trajectory's rewards).

use std::collections::HashMap;
use std::path::PathBuf;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use skillgraph_marl::hrl::{
    available, observation, observation_spans, perturb_observation, reward, run_protocol, state,
    Available, Choice, Decider, DecisionPoint, MappoDecider, StageSkills,
};
use skillgraph_marl::mappo::learner::{Head, Mappo};
use skillgraph_marl::mappo::MappoConfig;
use skillgraph_marl::policy::Policy;
use skillgraph_marl::MarlError;
use skillgraph_sim::scenario::{Scenario, ScenarioConfig, Stage};

fn stages() -> StageSkills {
    StageSkills {
        flocking: "floc_3_fixed".into(),
        fight: "adve_2_fixed".into(),
        survivors: "floc_d06_fixed".into(),
    }
}

#[test]
fn observation_is_the_relative_centre_and_the_scaled_counts() {
    // Start radius 0: every robot sits on its leader's start, A at (2, −1.5), B at (−2, 1.5).
    let mut cfg = ScenarioConfig::paper(5);
    cfg.start_radius = 0.0;
    let s = Scenario::new(cfg, 0).unwrap();
    let o = observation(&s, 0, false);
    let want = [-4.0, 3.0, 5.0 / 50.0, 5.0 / 50.0];
    for (a, b) in o.iter().zip(want) {
        assert!((a - b).abs() < 1e-6, "{o:?}");
    }
    // B's view is the mirror image; with velocity, v_rg = v_A − v_B (the other's minus its own):
    // both groups start at the leader speed 0.3 along their first leg, A towards −x, B towards +x,
    // so v_rg = (−0.3 − 0.3, 0) = (−0.6, 0).
    let ob = observation(&s, 1, true);
    let want = [4.0, -3.0, -0.6, 0.0, 0.1, 0.1];
    for (a, b) in ob.iter().zip(want) {
        assert!((a - b).abs() < 1e-6, "{ob:?}");
    }
    assert_eq!(
        state(&s, 0, false),
        [o.clone(), observation(&s, 1, false)].concat()
    );
}

#[test]
fn observation_noise_is_additive_so_zero_values_move_too() {
    // Stage 3 after an elimination: x_rg = 0 and the other group's count 0.
    let clean = [0.0f32, 0.0, 0.6, 0.0];
    let spans = observation_spans(clean.len(), 6.0);
    assert_eq!(spans, [6.0, 6.0, 1.0, 1.0]);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut moved = [false; 4];
    for _ in 0..50 {
        let mut o = clean;
        perturb_observation(&mut o, &spans, 0.05, &mut rng);
        for j in 0..4 {
            let d = (o[j] - clean[j]).abs();
            assert!(d <= 0.05 * spans[j] + 1e-6, "{o:?}");
            moved[j] |= d > 0.0;
        }
    }
    assert_eq!(moved, [true; 4], "every value moves, the zeros included");
    let mut o = clean;
    perturb_observation(&mut o, &spans, 0.0, &mut rng);
    assert_eq!(o, clean, "level 0 leaves the observation alone");
    assert_eq!(observation_spans(6, 6.0), [6.0, 6.0, 1.0, 1.0, 1.0, 1.0]);
}

#[test]
fn reward_is_minus_one_on_a_mismatch() {
    assert_eq!(reward(2, 2), 0.0);
    assert_eq!(reward(0, 2), -1.0);
    assert_eq!(reward(5, 1), -1.0);
}

#[test]
fn available_skills_follow_the_seeded_distractor_rule() {
    let library: Vec<String> = (1..=8)
        .flat_map(|k| [format!("floc_{k}_fixed"), format!("adve_{k}_fixed")])
        .collect();
    let two = available(2, &stages(), &library).unwrap();
    assert_eq!(two.names, ["floc_3_fixed", "adve_2_fixed"]);
    assert_eq!(two.expected, [0, 1, 0]);
    let three = available(3, &stages(), &library).unwrap();
    assert_eq!(
        three.names,
        ["floc_3_fixed", "adve_2_fixed", "floc_d06_fixed"]
    );
    assert_eq!(three.expected, [0, 1, 2]);
    let mut previous = three.names.clone();
    for dim in [4, 6, 8, 12] {
        let set = available(dim, &stages(), &library).unwrap();
        assert_eq!(set.names.len(), dim);
        assert_eq!(set.names[..previous.len()], previous[..], "nested");
        let mut unique = set.names.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), dim, "no duplicates: {:?}", set.names);
        previous = set.names;
    }
    // Seeded: the same call gives the same set; too many asked for is an error.
    assert_eq!(
        available(8, &stages(), &library).unwrap(),
        available(8, &stages(), &library).unwrap()
    );
    assert!(available(20, &stages(), &library).is_err());
    assert!(available(1, &stages(), &library).is_err());
}

fn policy(name: &str) -> Policy {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../skills")
        .join(format!("{name}.safetensors"));
    Policy::from_safetensors(&std::fs::read(&path).unwrap()).unwrap()
}

fn policies() -> HashMap<String, Policy> {
    let mut p = HashMap::new();
    p.insert("floc_3_fixed".to_string(), policy("floc_3_fixed"));
    p.insert("adve_2_fixed".to_string(), policy("adve_2_fixed"));
    // A stand-in for the stage-3 skill (only its name matters here).
    p.insert("floc_d06_fixed".to_string(), policy("floc_4_fixed"));
    p
}

fn short() -> ScenarioConfig {
    let mut cfg = ScenarioConfig::paper(10);
    cfg.limits = [300, 600, 30];
    cfg
}

/// Always the stage's expected skill: an oracle that records what it saw.
struct Oracle {
    set: Available,
    seen: Vec<(Stage, u32, usize)>,
}

impl Decider for Oracle {
    fn decide(&mut self, p: &DecisionPoint<'_>) -> Result<Choice, MarlError> {
        self.seen.push((p.stage, p.step, p.group));
        let k = self.set.expected[p.stage.number() - 1];
        Ok(Choice {
            skills: vec![(self.set.names[k].clone(), 1.0)],
            success: true,
            reference: None,
        })
    }
}

#[test]
fn protocol_decides_every_interval_and_counts_successes() {
    let set = available(
        3,
        &stages(),
        &["floc_3_fixed".into(), "adve_2_fixed".into()],
    )
    .unwrap();
    let mut oracle = Oracle {
        set: set.clone(),
        seen: Vec::new(),
    };
    let run = run_protocol(&short(), 4, 10, false, &mut oracle, &policies()).unwrap();
    let stages: Vec<Stage> = run.records.iter().map(|r| r.stage).collect();
    assert_eq!(stages, Stage::ALL, "{:?}", run.records);
    let total: u32 = run.records.iter().map(|r| r.steps).sum();
    // Every 10 steps, plus one at each stage start that falls between two of them; in stage 1
    // both groups decide (A then B), later one group.
    let stage1 = run.records[0].steps;
    let points: Vec<u32> = run
        .decisions
        .iter()
        .filter(|d| d.group == 0 || d.stage != Stage::Flocking)
        .map(|d| d.step)
        .collect();
    assert!(points.len() as u32 >= total.div_ceil(10));
    assert!(points.len() as u32 <= total.div_ceil(10) + 2);
    let groups: Vec<(u32, usize)> = run
        .decisions
        .iter()
        .filter(|d| d.stage == Stage::Flocking)
        .map(|d| (d.step, d.group))
        .collect();
    let want: Vec<(u32, usize)> = (0..stage1)
        .step_by(10)
        .flat_map(|s| [(s, 0), (s, 1)])
        .collect();
    assert_eq!(groups, want);
    assert!(
        oracle
            .seen
            .iter()
            .filter(|s| s.0 == Stage::Adversarial)
            .all(|s| s.2 == 0),
        "only group A decides in the fight"
    );
    // Every multiple of 10 is a decision step; the others start a stage.
    let steps: Vec<u32> = run.decisions.iter().map(|d| d.step).collect();
    assert!(
        (0..total).step_by(10).all(|s| steps.contains(&s)),
        "{steps:?}"
    );
    let mut starts = 0;
    for r in &run.records[..run.records.len() - 1] {
        starts += r.steps;
        assert!(
            steps.contains(&starts),
            "a decision at the stage start {starts}: {steps:?}"
        );
    }
    assert_eq!(run.rho_succ(), 1.0);
    // The stage at each decision is the one the scenario was in at that step.
    for d in &run.decisions {
        if d.step < stage1 {
            assert_eq!(d.stage, Stage::Flocking);
        }
    }
    assert_eq!(run.records[2].steps, 30);

    // An untrained MAPPO decider on the same run: its successes are its expected-index hits, and
    // its recorded rewards are −1 exactly on the failures.
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let learner = Mappo::new(
        MappoConfig::high_level(),
        Head::Discrete { actions: 3 },
        4,
        8,
        &mut rng,
    )
    .unwrap();
    let mut d = MappoDecider::new([&learner, &learner], &set, 0.0, 9, true);
    let run = run_protocol(&short(), 4, 10, false, &mut d, &policies()).unwrap();
    // Each team's record holds exactly its own decisions, in order.
    for team in 0..2 {
        let mine: Vec<_> = run.decisions.iter().filter(|x| x.group == team).collect();
        let rec = &d.records[team];
        assert_eq!(rec.rewards.len(), mine.len());
        for ((dec, r), stage) in mine.iter().zip(&rec.rewards).zip(&rec.stages) {
            assert_eq!(*r, if dec.success { 0.0 } else { -1.0 });
            assert_eq!(*stage, dec.stage);
            let k = set.names.iter().position(|n| *n == dec.skills[0]).unwrap();
            assert_eq!(dec.success, k == set.expected[dec.stage.number() - 1]);
        }
        assert_eq!(rec.batch.rows, mine.len());
        assert_eq!(rec.batch.obs.len(), 4 * mine.len());
    }
    assert!(d.records[1].batch.rows > 0, "group B decides in stage 1");
}
