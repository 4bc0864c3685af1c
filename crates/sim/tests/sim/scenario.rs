//! The three-stage demo world (docs/scenario.md): leader paths, the encounter rule, stage
//! transitions and what is carried across them.

use skillgraph_sim::flocking::DEMO_PATH;
use skillgraph_sim::policy;
use skillgraph_sim::scenario::{
    self, encounter, leader_path, reflected, Case, Scenario, ScenarioConfig, Stage, StageEnd,
};
use skillgraph_sim::{Arena, Boundary, Vec2};

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

#[test]
fn leader_path_runs_from_the_first_to_the_last_corner_past_every_corner() {
    let path = leader_path();
    assert_eq!(path[0], DEMO_PATH[0]);
    assert!(dist(*path.last().unwrap(), DEMO_PATH[7]) < 1e-9);
    for corner in &DEMO_PATH[1..7] {
        let nearest = path
            .iter()
            .map(|&p| dist(p, *corner))
            .fold(f64::INFINITY, f64::min);
        assert!(nearest < 0.4, "corner {corner:?}: nearest sample {nearest}");
        assert!(nearest > 1e-3, "corner {corner:?} is rounded, not visited");
    }
    for w in path.windows(2) {
        let d = dist(w[0], w[1]);
        assert!(d > 1e-6 && d <= scenario::PATH_SPACING + 1e-9, "step {d}");
    }
}

#[test]
fn leader_paths_stay_within_2_3_of_the_centre() {
    let a = leader_path();
    for p in a.iter().chain(&reflected(&a)) {
        assert!(p[0].abs() <= 2.3 && p[1].abs() <= 2.3, "{p:?}");
    }
}

#[test]
fn group_b_rides_the_point_reflected_path_which_is_group_a_path_backwards() {
    let s = Scenario::new(ScenarioConfig::paper(5), 0).unwrap();
    let [a, b] = s.paths();
    assert_eq!(a.len(), b.len());
    for (p, q) in a.iter().zip(b) {
        assert_eq!([-p[0], -p[1]], *q);
    }
    for (p, q) in a.iter().zip(b.iter().rev()) {
        assert!(dist(*p, *q) < 1e-9, "{p:?} v {q:?}");
    }
    assert_eq!(b[0], [-2.0, 1.5]);
}

#[test]
fn groups_start_around_their_leaders_at_opposite_ends_without_an_encounter() {
    let s = Scenario::new(ScenarioConfig::paper(50), 3).unwrap();
    assert_eq!(s.stage(), Stage::Flocking);
    assert_eq!(s.envs().len(), 2);
    for (g, env) in s.envs().iter().enumerate() {
        assert_eq!(env.n_agents(), 50);
        assert_eq!(env.n_leaders(), 1);
        let start = Vec2::new(s.paths()[g][0][0], s.paths()[g][0][1]);
        assert!((env.positions()[0] - start).norm() < 1e-12);
        for p in env.positions() {
            assert!((p - start).norm() <= scenario::START_RADIUS + 1e-9);
        }
    }
    let (a, b) = (s.alive_positions(0), s.alive_positions(1));
    assert!(!encounter(s.arena(), &a, &b, 3.0));
}

#[test]
fn encounter_is_a_robot_within_r_perc_of_the_other_groups_centre() {
    let arena = Arena::new(Boundary::Fixed, 6.0);
    let b = vec![Vec2::new(1.5, 0.0), Vec2::new(2.5, 0.0)]; // centre (2, 0)
    let far = vec![Vec2::new(-2.5, 0.0), Vec2::new(-1.5, 0.0)]; // centre (−2, 0)
    assert!(!encounter(&arena, &far, &b, 3.0));
    let near = vec![Vec2::new(-2.5, 0.0), Vec2::new(-0.9, 0.0)];
    assert!(encounter(&arena, &near, &b, 3.0));
    // Either way round: a robot of B within r_perc of A's centre counts too.
    let b_near = vec![Vec2::new(0.9, 0.0), Vec2::new(3.1, 0.0)];
    assert!(encounter(&arena, &far, &b_near, 3.0));
    // Strictly within.
    let b_edge = vec![Vec2::new(1.0, 0.0), Vec2::new(3.0, 0.0)];
    assert!(!encounter(&arena, &far, &b_edge, 3.0));
    assert!(!encounter(&arena, &far, &[], 3.0));
}

#[test]
fn cases_scale_the_group_size_and_the_leader_speed() {
    assert_eq!(
        ScenarioConfig::for_case(Case::InitNum11, 50).agents,
        [55, 55]
    );
    assert_eq!(
        ScenarioConfig::for_case(Case::InitNum09, 50).agents,
        [45, 45]
    );
    let fast = ScenarioConfig::for_case(Case::LeaderV14, 50);
    assert!((fast.leader_speed - 0.42).abs() < 1e-12);
    let slow = ScenarioConfig::for_case(Case::LeaderV06, 50);
    assert!((slow.leader_speed - 0.18).abs() < 1e-12);
    for case in Case::ALL {
        assert_eq!(Case::parse(case.name()), Some(case));
    }
    assert_eq!(Case::parse("init-num-2"), None);
}

/// Zero actions in the flocking stages; in the fight green pursues (the scripted rule) and red
/// follows docs/simulator.md#the-scripted-red-team.
fn step_once(s: &mut Scenario, green: &mut dyn FnMut(&[f32], &mut [f32])) -> Option<StageEnd> {
    let actions: Vec<Vec<f32>> = s
        .envs()
        .iter()
        .map(|env| {
            let mut a = vec![0.0f32; env.n_agents() * 2];
            if s.stage() == Stage::Adversarial {
                green(env.obs(), &mut a);
            }
            a
        })
        .collect();
    s.step(&actions).unwrap().map(|r| r.end)
}

#[test]
fn stages_follow_encounter_elimination_and_the_survivors_step_limit() {
    let mut cfg = ScenarioConfig::paper(6);
    cfg.limits = [600, 1500, 20];
    let mut s = Scenario::new(cfg, 1).unwrap();
    let fight = s.config().stage_config(Stage::Adversarial).unwrap();
    let mut green = policy::scripted(&fight);
    let mut ended = Vec::new();
    while !s.is_over() {
        if let Some(end) = step_once(&mut s, &mut green) {
            ended.push(end);
            if s.stage() == Stage::Adversarial && !s.is_over() {
                let env = s.env_mut(0);
                assert_eq!((env.n_green(), env.n_agents()), (6, 12));
                // B's robots are one hit from death, so the fight ends quickly.
                for i in 6..12 {
                    env.set_hp(i, 1.0);
                }
            }
        }
    }
    assert_eq!(
        ended,
        [
            StageEnd::Encounter,
            StageEnd::Eliminated { survivor: 0 },
            StageEnd::Finished
        ]
    );
    let r = s.records();
    assert_eq!(r[0].alive, [6, 6]);
    assert_eq!(r[1].alive[1], 0);
    assert!(r[1].alive[0] > 0);
    assert_eq!(r[2].steps, 20);
    assert!(r[2].order.is_some() && r[2].distance_error.is_some());
    assert!(r[1].order.is_none());
    let env = &s.envs()[0];
    assert_eq!(env.n_agents() as u32, r[1].alive[0]);
    assert_eq!(env.n_leaders(), 1);
    assert!(s.robots(0).iter().all(|robot| robot.group == 0));
    let frame = s.frame();
    assert_eq!(frame.pos.len(), 12, "the dead are drawn where they fell");
    assert_eq!(
        frame.alive.iter().filter(|&&a| a).count() as u32,
        r[1].alive[0]
    );
}

#[test]
fn the_fight_starts_from_the_flocking_state() {
    let mut s = Scenario::new(ScenarioConfig::paper(4), 2).unwrap();
    let mut idle = |_: &[f32], _: &mut [f32]| {};
    let mut before = Vec::new();
    while s.stage() == Stage::Flocking && !s.is_over() {
        before = s
            .envs()
            .iter()
            .flat_map(|e| e.positions().to_vec())
            .collect();
        step_once(&mut s, &mut idle);
    }
    assert_eq!(s.records()[0].end, StageEnd::Encounter);
    assert!(s.records()[0].steps > 1);
    let env = &s.envs()[0];
    assert_eq!((env.n_green(), env.n_agents()), (4, 8));
    assert_eq!(env.positions().len(), before.len());
    // One flocking step separates the snapshot from the fight's start.
    for (p, q) in env.positions().iter().zip(&before) {
        assert!((p - q).norm() < 0.2, "{p} v {q}");
    }
}
