//! Skills shipped in `skills/`, loaded from their safetensors files and evaluated briefly:
//! the flocking skill passes its bar; the adversarial skill (32-value observations
//! with health, docs/library.md) wins against the paper's red and clearly beats an untrained team.

use std::path::PathBuf;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use skillgraph_marl::bars;
use skillgraph_marl::evaluate::{evaluate, EvalConfig, Evaluation};
use skillgraph_marl::maddpg::{LearnerState, MaddpgConfig};
use skillgraph_marl::skill::Skill;
use skillgraph_sim::{RedModel, SimConfig};

fn shipped(name: &str) -> (Skill, SimConfig) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../skills")
        .join(format!("{name}.safetensors"));
    let skill = Skill::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let sim = serde_json::from_value(skill.meta.training["sim"].clone())
        .expect("the skill records its simulator");
    (skill, sim)
}

fn short_eval() -> EvalConfig {
    EvalConfig {
        episodes: 5,
        ..EvalConfig::default()
    }
}

#[test]
fn shipped_flocking_skill_passes_its_bar() {
    let (skill, sim) = shipped("floc_3_periodic");
    let evaluation = evaluate(&skill.actor, &sim, &short_eval(), None).unwrap();
    let check = bars::check(&evaluation, sim.boundary);
    assert!(check.passed, "floc_3_periodic: {check}");
}

#[test]
fn shipped_adversarial_skill_wins_and_kills_far_more_red_than_an_untrained_team() {
    let (skill, sim) = shipped("adve_2_periodic");
    assert_eq!(
        sim.obs_dim(),
        skill.obs_dim(),
        "the recorded simulator fits the skill"
    );
    let adversarial = |e: Evaluation| match e {
        Evaluation::Adversarial(a) => a,
        Evaluation::Flocking(_) => panic!("adve_2_periodic is adversarial"),
    };
    let trained = adversarial(evaluate(&skill.actor, &sim, &short_eval(), None).unwrap());
    assert_eq!(trained.red_model, Some(RedModel::Paper));
    assert!(trained.win_rate >= 0.6, "win rate {}", trained.win_rate);
    let config = MaddpgConfig::paper(skill.actor.spec().shape);
    let fresh = LearnerState::init(
        skill.obs_dim(),
        2,
        &config,
        &mut ChaCha8Rng::seed_from_u64(226),
    );
    let untrained = adversarial(evaluate(&fresh.actor, &sim, &short_eval(), None).unwrap());
    assert!(
        trained.red_alive.mean + 10.0 < untrained.red_alive.mean,
        "red alive: trained {} vs untrained {}",
        trained.red_alive.mean,
        untrained.red_alive.mean
    );
}
