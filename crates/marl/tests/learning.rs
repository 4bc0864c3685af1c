//! A real, seeded local-MADDPG run on a small adversarial scenario (10 green v 10 scripted red,
//! 3 m arena, 100-step episodes): the trained policy's return must clearly beat the untrained one's.

use skillgraph_marl::evaluate::{evaluate, AdversarialEval, EvalConfig, Evaluation};
use skillgraph_marl::mlp::NetShape;
use skillgraph_marl::train::{TrainConfig, Trainer};
use skillgraph_sim::{Boundary, Family, SimConfig, Task};

fn small_adversarial() -> SimConfig {
    let mut sim = SimConfig::adversarial(Boundary::Fixed, 3.0, 1.0, 0.0, 1.0, 3, 0.3);
    sim.n_agents = 10;
    sim.episode_len = 100;
    if let Task::Adversarial(a) = &mut sim.task {
        a.n_red = 10;
    }
    sim
}

fn adversarial(e: Evaluation) -> AdversarialEval {
    match e {
        Evaluation::Adversarial(a) => a,
        Evaluation::Flocking(_) => panic!("expected an adversarial evaluation"),
    }
}

#[test]
fn trained_green_team_outscores_the_untrained_one() {
    let sim = small_adversarial();
    let mut config = TrainConfig::paper(Family::Adversarial);
    config.episodes = 200;
    config.maddpg.actor = NetShape {
        hidden: 32,
        layers: 2,
    };
    config.maddpg.critic = config.maddpg.actor;
    config.maddpg.batch_size = 128;
    config.buffer_capacity = 50_000;
    config.seed = 1;
    // 20 evaluation episodes: with 5, one episode's spread (±0.2 per step) moves the untrained
    // mean by as much as the margin, and the verdict depended on the CPU's rounding (the same run
    // gave 0.79 vs 0.59 on an AVX2 machine; 0.79 vs 0.51 over 20 episodes).
    let eval = EvalConfig {
        episodes: 20,
        ..EvalConfig::default()
    };
    let mut trainer = Trainer::new(sim.clone(), config).unwrap();
    let untrained = adversarial(evaluate(trainer.learner().actor(), &sim, &eval, None).unwrap());
    while !trainer.finished() {
        trainer.train_round().unwrap();
    }
    let trained = adversarial(evaluate(trainer.learner().actor(), &sim, &eval, None).unwrap());
    assert!(
        trained.reward.mean > untrained.reward.mean + 0.2,
        "per-step return: trained {} vs untrained {}",
        trained.reward,
        untrained.reward
    );
    assert!(
        trained.red_alive.mean + 2.0 < untrained.red_alive.mean,
        "red survivors: trained {} vs untrained {}",
        trained.red_alive,
        untrained.red_alive
    );
}
