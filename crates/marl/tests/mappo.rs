//! MAPPO learns: a discrete contextual task (the high level's shape: pick the action that matches
//! the region of the observation, reward −1 on a mismatch) and a continuous one through the
//! simulator (flocking, 10 agents): trained beats untrained. Both seeded, a few seconds each.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skillgraph_marl::evaluate::{evaluate, EvalConfig, Evaluation};
use skillgraph_marl::mappo::learner::{Head, Mappo, PpoBatch};
use skillgraph_marl::mappo::math::gae;
use skillgraph_marl::mappo::train::MappoTrainer;
use skillgraph_marl::mappo::MappoConfig;
use skillgraph_marl::mlp::{NetShape, Workspace};
use skillgraph_sim::{Boundary, SimConfig, Task};

/// The correct action for observation x ∈ [−1, 1]: 0 left, 1 middle, 2 right.
fn target(x: f32) -> usize {
    if x < -0.33 {
        0
    } else if x > 0.33 {
        2
    } else {
        1
    }
}

fn accuracy(m: &Mappo, rng: &mut ChaCha8Rng) -> f64 {
    let xs: Vec<f32> = (0..500).map(|_| rng.random_range(-1.0..1.0)).collect();
    let obs: Vec<f32> = xs.iter().flat_map(|&x| [x, 1.0]).collect();
    let (a, _) = m.act(&obs, xs.len(), &mut Workspace::default(), None);
    xs.iter()
        .zip(&a)
        .filter(|(x, a)| target(**x) == **a as usize)
        .count() as f64
        / xs.len() as f64
}

/// Episodes gathered into one PPO update of the discrete task.
const EPISODES_PER_UPDATE: usize = 4;

#[test]
fn discrete_head_learns_the_matching_action() {
    let mut cfg = MappoConfig::high_level();
    cfg.ppo_epochs = 10;
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut m = Mappo::new(cfg, Head::Discrete { actions: 3 }, 2, 2, &mut rng).unwrap();
    let before = accuracy(&m, &mut ChaCha8Rng::seed_from_u64(1));
    let mut ws = Workspace::default();
    // 60 updates of 4 episodes each. With one episode (30 rows) per update the policy often
    // settled on two of the three regions (accuracy 0.63–0.98 over seeds 1–3 and 7, and seed 7
    // fell from 0.97 to 0.67 between 120 and 200 updates); with 4 episodes: 0.968–0.994 over
    // seeds 1–5 and 7.
    for _ in 0..60 {
        let mut batch = PpoBatch::default();
        for _ in 0..EPISODES_PER_UPDATE {
            // An episode of 30 decisions sweeps the observation across [−1, 1] (as a scenario
            // run passes through its three stages), with a little noise; reward −1 on a mismatch.
            let (mut rewards, mut values) = (Vec::new(), Vec::new());
            for t in 0..30 {
                let x =
                    (-1.0 + 2.0 * t as f32 / 29.0 + rng.random_range(-0.1..0.1)).clamp(-1.0, 1.0);
                let obs = [x, 1.0];
                let (a, lp) = m.act(&obs, 1, &mut ws, Some(&mut rng));
                values.push(m.values(&obs, 1, &mut ws)[0]);
                rewards.push(if target(x) == a[0] as usize {
                    0.0
                } else {
                    -1.0
                });
                batch.rows += 1;
                batch.obs.extend_from_slice(&obs);
                batch.share.extend_from_slice(&obs);
                batch.actions.push(a[0]);
                batch.logp.push(lp[0]);
            }
            let (adv, ret) = gae(&rewards, &values, 0.0, true, 0.99, 0.95);
            batch.adv.extend(adv);
            batch.returns.extend(ret);
        }
        m.update(&batch, &mut rng).unwrap();
    }
    let after = accuracy(&m, &mut ChaCha8Rng::seed_from_u64(1));
    assert!(
        after > 0.9 && after > before + 0.3,
        "accuracy {before} → {after}"
    );
}

fn small_flocking() -> SimConfig {
    let mut sim = SimConfig::flocking(Boundary::Periodic, 3.0, 1.0, 0.0, 0.4, 3.0);
    sim.n_agents = 10;
    if let Task::Flocking(f) = &mut sim.task {
        f.n_leaders = 0;
    }
    sim
}

fn reward(e: Evaluation) -> f64 {
    match e {
        Evaluation::Flocking(f) => f.reward.mean,
        Evaluation::Adversarial(a) => a.reward.mean,
    }
}

#[test]
fn gaussian_head_improves_a_small_flocking_swarm() {
    let sim = small_flocking();
    let mut cfg = MappoConfig::paper(skillgraph_sim::Family::Flocking);
    cfg.episodes = 60;
    cfg.episode_len = 50;
    cfg.ppo_epochs = 5;
    cfg.batch_size = 500;
    cfg.actor = NetShape {
        hidden: 32,
        layers: 2,
    };
    cfg.critic = cfg.actor;
    cfg.seed = 3;
    let eval = EvalConfig {
        episodes: 3,
        flocking_steps: 100,
        flocking_window: 50,
        ..EvalConfig::default()
    };
    let mut trainer = MappoTrainer::new(sim.clone(), cfg, 2).unwrap();
    let untrained = reward(evaluate(&trainer.learner().actor, &sim, &eval, None).unwrap());
    while !trainer.finished() {
        trainer.train_round().unwrap();
    }
    let trained = reward(evaluate(&trainer.learner().actor, &sim, &eval, None).unwrap());
    assert!(
        trained > untrained + 1.0,
        "per-step return: trained {trained} vs untrained {untrained}"
    );
}
