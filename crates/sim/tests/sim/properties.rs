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

/// How far past a spring wall a centre may get (a bounded overlap, docs/simulator.md#one-step step 3).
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

/// Contact forces by brute force over all pairs (docs/simulator.md#one-step step 2).
fn brute_force_contacts(e: &Env) -> Vec<skillgraph_sim::Vec2> {
    let cfg = e.config();
    let reach = 2.0 * cfg.radius;
    let pos = e.positions();
    (0..pos.len())
        .map(|i| {
            let mut f = skillgraph_sim::Vec2::zeros();
            for j in 0..pos.len() {
                let delta = e.arena().delta(pos[i], pos[j]);
                let d = delta.norm();
                if j != i && d < reach {
                    f -= delta * (cfg.k_ball * (reach - d) / (d + 1e-8));
                }
            }
            f
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Crowds (more than n_h agents in contact, a perception radius below the contact reach)
    /// exercise the grid fallback of the contact pass.
    #[test]
    fn contact_forces_equal_brute_force(
        adversarial in any::<bool>(),
        periodic in any::<bool>(),
        raw in prop::collection::vec((-0.15..0.15f64, -0.15..0.15f64), 2..40),
        r_perc in prop::sample::select(vec![0.05, 0.2, 3.0]),
        n_h in 1usize..5,
    ) {
        let boundary = if periodic { Boundary::Periodic } else { Boundary::Fixed };
        let mut cfg = if adversarial {
            let mut cfg = SimConfig::adversarial(boundary, 6.0, 100.0, 0.0, 1.0, 3, 0.3);
            cfg.n_agents = raw.len().div_ceil(2);
            if let skillgraph_sim::Task::Adversarial(a) = &mut cfg.task {
                a.n_red = raw.len() - cfg.n_agents;
                a.red.k_p = 0.0;
                a.red.k_v = 0.0;
            }
            cfg.n_h = 2 * n_h;
            cfg
        } else {
            let mut cfg = SimConfig::flocking(boundary, 6.0, 100.0, 0.0, 0.4, 3.0);
            cfg.n_agents = raw.len();
            if let skillgraph_sim::Task::Flocking(f) = &mut cfg.task {
                f.n_leaders = 0;
            }
            cfg.n_h = n_h;
            cfg
        };
        prop_assume!(cfg.total_agents() == raw.len());
        cfg.r_perc = r_perc;
        let mut e = Env::new(cfg).unwrap();
        // Near the periodic seam, or in the middle of the walled arena.
        let offset = if periodic { 2.95 } else { 0.0 };
        let pos: Vec<[f64; 2]> = raw.iter().map(|&(x, y)| [x + offset, y]).collect();
        e.reset_to(&pos, &vec![[0.0, 0.0]; pos.len()]);
        let want = brute_force_contacts(&e);
        e.step(&vec![0.0; pos.len() * 2]);
        for (i, f) in want.iter().enumerate() {
            let v = e.velocities()[i];
            prop_assert!((v - f * 0.1).norm() < 1e-9, "agent {}: v {:?}, want {:?}", i, v, f * 0.1);
        }
    }
}

/// The ≤ k nearest alive agents of `rows` to agent i within r_perc, by brute force.
fn brute_force_neighbours(e: &Env, i: usize, rows: std::ops::Range<usize>, k: usize) -> Vec<u32> {
    let r = e.config().r_perc;
    let mut all: Vec<(f64, u32)> = rows
        .filter(|&j| j != i && (e.alive()[j] || e.died()[j]))
        .map(|j| {
            let d = e.arena().delta(e.positions()[i], e.positions()[j]);
            (d.x * d.x + d.y * d.y, j as u32)
        })
        .filter(|&(d2, _)| d2 < r * r)
        .collect();
    all.sort_by(|a, b| a.partial_cmp(b).unwrap());
    all.into_iter().take(k).map(|(_, j)| j).collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn neighbour_lists_equal_brute_force(cfg in configs(), seed in any::<u64>(), steps in 0usize..30, n_h in 1usize..5, r_perc in 0.3..6.0f64) {
        let mut cfg = cfg;
        let adversarial = matches!(cfg.task, skillgraph_sim::Task::Adversarial(_));
        cfg.n_h = if adversarial { 2 * n_h } else { n_h };
        cfg.r_perc = r_perc;
        let mut e = Env::new(cfg).unwrap();
        e.reset(seed);
        let mut act = policy::random(seed);
        let mut actions = vec![0.0; e.n_agents() * 2];
        for _ in 0..steps {
            act(e.obs(), &mut actions);
            e.step(&actions);
        }
        let n = e.n_agents();
        let g = e.n_green();
        for i in 0..n {
            if !(e.alive()[i] || e.died()[i]) {
                continue;
            }
            let slots = e.neighbours(i);
            let listed = |range: std::ops::Range<usize>| -> Vec<u32> { slots[range].iter().copied().take_while(|&j| j != skillgraph_sim::NONE).collect() };
            if adversarial {
                let (own, other) = if i < g { (0..g, g..n) } else { (g..n, 0..g) };
                prop_assert_eq!(listed(0..n_h), brute_force_neighbours(&e, i, own, n_h), "teammates of {}", i);
                prop_assert_eq!(listed(n_h..2 * n_h), brute_force_neighbours(&e, i, other, n_h), "enemies of {}", i);
            } else {
                prop_assert_eq!(listed(0..n_h), brute_force_neighbours(&e, i, 0..n, n_h), "neighbours of {}", i);
            }
        }
    }
}

/// A value in the half-open domain (0, max]: never 0.
fn positive_up_to(max: f64) -> impl Strategy<Value = f64> {
    (0.0..1.0f64).prop_map(move |u| max * (1.0 - u))
}

/// Targets inside the feature domains : length ∈ (0, 100], speeds ∈ [0, 10]
/// with v_max > 0 and v_min ≤ v_max, n_o ∈ [1, 10], r_atta ∈ (0, 2], Δh ∈ (0, 10], flocking
/// d_ref ∈ (0, 2], r_perc ∈ (0, 10]; both boundaries.
fn domain_targets() -> impl Strategy<Value = (Vec<f64>, &'static str, Vec<f64>)> {
    (
        any::<bool>(),
        any::<bool>(),
        positive_up_to(100.0),
        positive_up_to(10.0),
        0.0..=1.0f64,
        positive_up_to(10.0),
        1.0..=10.0f64,
        positive_up_to(2.0),
        positive_up_to(2.0),
        positive_up_to(10.0),
    )
        .prop_map(
            |(
                adversarial,
                periodic,
                length,
                v_max,
                v_min_frac,
                delta_h,
                n_o,
                r_atta,
                d_ref,
                r_perc,
            )| {
                let env = vec![if periodic { 0.0 } else { 1.0 }, length];
                let v_min = v_min_frac * v_max;
                if adversarial {
                    (env, "adversarial", vec![v_max, v_min, delta_h, n_o, r_atta])
                } else {
                    (env, "flocking", vec![v_max, v_min, d_ref, r_perc])
                }
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Any target inside the feature domains builds a simulator that resets and steps without
    /// panicking and stays finite.
    #[test]
    fn every_in_domain_target_builds_and_steps((env, family, task) in domain_targets(), seed in any::<u64>()) {
        let cfg = SimConfig::from_features(&env, family, &task)
            .map_err(|e| TestCaseError::fail(format!("{env:?} {family} {task:?}: {e}")))?;
        let mut e = Env::new(cfg).map_err(|e| TestCaseError::fail(e.to_string()))?;
        e.reset(seed);
        let mut act = policy::random(seed);
        let mut actions = vec![0.0f32; e.n_agents() * 2];
        act(e.obs(), &mut actions);
        e.step(&actions);
        prop_assert!(e.obs().iter().all(|x| x.is_finite()));
        prop_assert!(e.positions().iter().all(|p| p.x.is_finite() && p.y.is_finite()));
    }

    /// Outside the domains, numbers of any size give a simulator or an error, never a panic or
    /// an allocation failure.
    #[test]
    fn any_numbers_give_a_simulator_or_an_error(
        periodic in any::<bool>(),
        values in proptest::collection::vec(prop_oneof![any::<f64>(), -1e12..1e12f64, 0.0..20.0f64], 7)
    ) {
        let env = [if periodic { 0.0 } else { 1.0 }, values[0]];
        for (family, task) in [("adversarial", &values[1..6]), ("flocking", &values[1..5])] {
            if let Ok(cfg) = SimConfig::from_features(&env, family, task) {
                // Valid but possibly huge arenas or counts: building must not abort.
                if let Ok(mut e) = Env::new(cfg) {
                    let actions = vec![0.0f32; e.n_agents() * 2];
                    e.step(&actions);
                }
            }
        }
    }
}

#[test]
fn a_billion_attackers_is_harmless_and_a_billion_agents_an_error() {
    // n_o = 1e9 used to reach Vec::with_capacity(total · n_o) and abort the process.
    let cfg =
        SimConfig::from_features(&[1.0, 6.0], "adversarial", &[1.0, 0.0, 1.0, 1e9, 0.3]).unwrap();
    let mut e = Env::new(cfg).expect("n_o beyond the team size only caps nothing");
    e.step(&vec![0.0; e.n_agents() * 2]);
    let mut cfg =
        SimConfig::from_features(&[1.0, 6.0], "adversarial", &[1.0, 0.0, 1.0, 3.0, 0.3]).unwrap();
    cfg.n_agents = 1_000_000_000;
    let err = Env::new(cfg).unwrap_err().to_string();
    assert!(err.contains("n_agents"), "{err}");
}
