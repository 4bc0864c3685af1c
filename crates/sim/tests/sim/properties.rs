//! Properties over random configurations and action sequences (proptest).

use proptest::prelude::*;
use skillgraph_sim::{policy, BatchEnv, Boundary, Env, SimConfig, VelocityClip};

/// A random but valid configuration: family, boundary, arena, speeds, team size.
fn configs() -> impl Strategy<Value = SimConfig> {
    (
        any::<bool>(),
        any::<bool>(),
        2.0..10.0f64,
        0.2..2.0f64,
        0.0..0.5f64,
        2usize..40,
        any::<bool>(),
        0.2..1.0f64,
    )
        .prop_map(
            |(adversarial, periodic, length, v_max, v_min_frac, n, norm_clip, d_ref)| {
                let env = [if periodic { 0.0 } else { 1.0 }, length];
                let v_min = v_min_frac * v_max;
                let mut cfg = if adversarial {
                    SimConfig::from_features(&env, "adversarial", &[v_max, v_min, 1.0, 3.0, 0.3])
                        .unwrap()
                } else {
                    SimConfig::from_features(&env, "flocking", &[v_max, v_min, d_ref, 3.0]).unwrap()
                };
                cfg.n_agents = n;
                if let skillgraph_sim::Task::Adversarial(a) = &mut cfg.task {
                    a.n_red = n / 2 + 1;
                    // Faster games: more agents die within the short runs.
                    a.delta_h = 20.0;
                }
                if norm_clip {
                    cfg.velocity_clip = VelocityClip::Norm;
                }
                cfg
            },
        )
}

/// How far past a spring wall a centre may get (a bounded overlap, §7.3 step 3).
const WALL_SLACK: f64 = 0.25;

fn check_state(e: &Env) -> Result<(), TestCaseError> {
    let cfg = e.config();
    let h = cfg.half();
    prop_assert!(e.obs().iter().all(|x| x.is_finite()), "observations finite");
    prop_assert!(e.rewards().iter().all(|x| x.is_finite()), "rewards finite");
    for (i, (p, v)) in e.positions().iter().zip(e.velocities()).enumerate() {
        prop_assert!(p.x.is_finite() && p.y.is_finite() && v.x.is_finite() && v.y.is_finite());
        let slack = if cfg.boundary == Boundary::Periodic {
            0.0
        } else {
            WALL_SLACK
        };
        prop_assert!(
            p.x.abs() <= h + slack && p.y.abs() <= h + slack,
            "agent {i} at {p:?} outside ±{h}"
        );
        let bound = match cfg.velocity_clip {
            VelocityClip::Component => v.x.abs().max(v.y.abs()),
            VelocityClip::Norm => v.norm(),
        };
        prop_assert!(
            bound <= cfg.v_max * (1.0 + 1e-12),
            "agent {i} speed {v:?} above v_max {}",
            cfg.v_max
        );
        if !e.alive()[i] && !e.died()[i] {
            prop_assert!(
                e.obs_row(i).iter().all(|&x| x == 0.0),
                "dead row {i} is zero"
            );
        }
    }
    Ok(())
}

fn run(cfg: &SimConfig, seed: u64, steps: usize) -> Vec<(Vec<f32>, Vec<f32>)> {
    let mut e = Env::new(cfg.clone()).unwrap();
    e.reset(seed);
    let mut act = policy::random(seed ^ 0x5eed);
    let mut actions = vec![0.0; e.n_agents() * 2];
    (0..steps)
        .map(|_| {
            act(e.obs(), &mut actions);
            e.step(&actions);
            (e.obs().to_vec(), e.rewards().to_vec())
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn state_stays_finite_bounded_and_in_the_arena(cfg in configs(), seed in any::<u64>(), steps in 1usize..80) {
        let mut e = Env::new(cfg).unwrap();
        e.reset(seed);
        check_state(&e)?;
        let mut act = policy::random(seed);
        let mut actions = vec![0.0; e.n_agents() * 2];
        for _ in 0..steps {
            act(e.obs(), &mut actions);
            e.step(&actions);
            check_state(&e)?;
        }
    }

    #[test]
    fn same_seed_same_episode(cfg in configs(), seed in any::<u64>()) {
        prop_assert_eq!(run(&cfg, seed, 30), run(&cfg, seed, 30));
    }

    #[test]
    fn batch_stepping_equals_sequential_stepping(cfg in configs(), seed in any::<u64>()) {
        let count = 3;
        let seeds: Vec<u64> = (0..count).map(|k| seed.wrapping_add(k)).collect();
        let mut batch = BatchEnv::new(cfg.clone(), count as usize).unwrap();
        batch.reset(&seeds);
        let mut singles: Vec<Env> = seeds.iter().map(|&s| { let mut e = Env::new(cfg.clone()).unwrap(); e.reset(s); e }).collect();
        let per_env = singles[0].n_agents() * 2;
        let mut act = policy::random(seed);
        let mut actions = vec![0.0; per_env * count as usize];
        for _ in 0..25 {
            act(&[], &mut actions);
            batch.step(&actions);
            for (k, e) in singles.iter_mut().enumerate() {
                e.step(&actions[k * per_env..(k + 1) * per_env]);
                prop_assert_eq!(batch.env(k).obs(), e.obs());
                prop_assert_eq!(batch.env(k).rewards(), e.rewards());
                prop_assert_eq!(batch.infos()[k], *e.info());
            }
        }
    }
}

#[test]
fn different_seeds_give_different_starts() {
    let cfg = SimConfig::from_features(&[0.0, 6.0], "flocking", &[1.0, 0.0, 0.4, 3.0]).unwrap();
    let mut a = Env::new(cfg.clone()).unwrap();
    let mut b = Env::new(cfg).unwrap();
    a.reset(1);
    b.reset(2);
    assert_ne!(a.obs(), b.obs());
    a.reset(2);
    assert_eq!(a.obs(), b.obs());
}
