//! Hand-computed single steps of the physics (docs/simulator.md#one-step, #flocking-leaders).

use skillgraph_sim::{flocking::default_leader_path, Boundary, Task, VelocityClip};

use crate::helpers::{assert_close, env, flocking};

fn one_agent_step(
    boundary: Boundary,
    p: [f64; 2],
    v: [f64; 2],
    a: [f32; 2],
) -> ([f64; 2], [f64; 2]) {
    let mut e = env(flocking(boundary, 1));
    e.reset_to(&[p], &[v]);
    e.step(&a);
    let (p, v) = (e.positions()[0], e.velocities()[0]);
    ([p.x, p.y], [v.x, v.y])
}

#[test]
fn semi_implicit_euler_uses_the_new_velocity() {
    // v' = v + a·dt/m = (0.15, 0.1); p' = p + v'·dt.
    let (p, v) = one_agent_step(Boundary::Fixed, [0.0, 0.0], [0.1, 0.2], [0.5, -1.0]);
    assert_close(v[0], 0.15, "v_x");
    assert_close(v[1], 0.1, "v_y");
    assert_close(p[0], 0.015, "p_x");
    assert_close(p[1], 0.01, "p_y");
}

#[test]
fn actions_are_clamped_to_unit_force() {
    let (_, v) = one_agent_step(Boundary::Fixed, [0.0, 0.0], [0.0, 0.0], [7.0, f32::NAN]);
    assert_close(v[0], 0.1, "a_x clamped to 1");
    assert_close(v[1], 0.0, "NaN action counts as 0");
}

#[test]
fn velocity_is_clipped_per_component_by_default() {
    let (p, v) = one_agent_step(Boundary::Fixed, [0.0, 0.0], [0.95, -0.95], [1.0, -1.0]);
    assert_eq!(v, [1.0, -1.0]);
    assert_close(p[0], 0.1, "p_x");
    assert_close(p[1], -0.1, "p_y");
}

#[test]
fn norm_clip_scales_the_speed_to_v_max() {
    let mut cfg = flocking(Boundary::Fixed, 1);
    cfg.velocity_clip = VelocityClip::Norm;
    let mut e = env(cfg);
    e.reset_to(&[[0.0, 0.0]], &[[0.95, -0.95]]);
    e.step(&[1.0, -1.0]);
    let v = e.velocities()[0];
    assert_close(v.norm(), 1.0, "speed");
    assert_close(v.x, std::f64::consts::FRAC_1_SQRT_2, "v_x");
}

#[test]
fn v_min_rescales_slow_agents_but_not_standing_ones() {
    let mut cfg = flocking(Boundary::Fixed, 2);
    cfg.v_min = 0.5;
    let mut e = env(cfg);
    e.reset_to(&[[0.0, 0.0], [1.0, 1.0]], &[[0.1, 0.0], [0.0, 0.0]]);
    e.step(&[0.0; 4]);
    assert_close(e.velocities()[0].x, 0.5, "slow agent raised to v_min");
    assert_eq!(
        e.velocities()[1].norm(),
        0.0,
        "a zero velocity has no direction"
    );
}

#[test]
fn periodic_arena_wraps_positions_and_keeps_velocity() {
    let (p, v) = one_agent_step(Boundary::Periodic, [2.99, -2.99], [0.5, -0.5], [0.0, 0.0]);
    assert_close(p[0], -2.96, "x wrapped");
    assert_close(p[1], 2.96, "y wrapped");
    assert_eq!(v, [0.5, -0.5]);
}

#[test]
fn fixed_walls_are_damped_springs() {
    // e_right = 3 − (2.98 + 0.035) = −0.015: F = −100·0.015 − 5·0.2 = −2.5 N.
    let (p, v) = one_agent_step(Boundary::Fixed, [2.98, 0.0], [0.2, 0.0], [0.0, 0.0]);
    assert_close(v[0], -0.05, "pushed back");
    assert_close(p[0], 2.975, "x");
    let (p, v) = one_agent_step(Boundary::Fixed, [-2.98, -2.98], [-0.2, -0.2], [0.0, 0.0]);
    assert_close(v[0], 0.05, "left wall");
    assert_close(v[1], 0.05, "bottom wall");
    assert_close(p[1], -2.975, "y");
    let (_, v) = one_agent_step(Boundary::Fixed, [2.9, 0.0], [0.2, 0.0], [0.0, 0.0]);
    assert_close(v[0], 0.2, "no contact, no force");
    let (_, v) = one_agent_step(Boundary::Periodic, [2.98, 0.0], [0.2, 0.0], [0.0, 0.0]);
    assert_close(v[0], 0.2, "no walls on a periodic arena");
}

#[test]
fn overlapping_agents_push_each_other_apart() {
    // d = 0.05 < 2·0.035: |f| = 30·0.02·d/(d + 1e-8).
    let mut e = env(flocking(Boundary::Fixed, 2));
    e.reset_to(&[[0.0, 0.0], [0.05, 0.0]], &[[0.0, 0.0], [0.0, 0.0]]);
    e.step(&[0.0; 4]);
    let f = 30.0 * 0.02 * 0.05 / (0.05 + 1e-8);
    assert_close(e.velocities()[0].x, -f * 0.1, "v0");
    assert_close(e.velocities()[1].x, f * 0.1, "v1");
    assert_close(e.positions()[0].x, -f * 0.01, "p0");
    assert_close(e.velocities()[0].y, 0.0, "no sideways force");
}

#[test]
fn contacts_act_across_the_periodic_seam() {
    let mut e = env(flocking(Boundary::Periodic, 2));
    e.reset_to(&[[2.98, 0.0], [-2.97, 0.0]], &[[0.0, 0.0], [0.0, 0.0]]);
    e.step(&[0.0; 4]);
    assert!(
        e.velocities()[0].x < 0.0 && e.velocities()[1].x > 0.0,
        "pushed apart through the seam"
    );
}

#[test]
fn periodic_leaders_keep_a_fixed_heading() {
    let mut e = env(skillgraph_sim::SimConfig::flocking(
        Boundary::Periodic,
        6.0,
        1.0,
        0.0,
        0.4,
        3.0,
    ));
    assert_eq!(e.n_leaders(), 1);
    e.reset(3);
    let v0 = e.velocities()[0];
    assert_close(v0.norm(), 0.3, "leader speed");
    let k = v0.y.atan2(v0.x).rem_euclid(std::f64::consts::TAU) / (std::f64::consts::TAU / 15.0);
    assert!(
        (k - k.round()).abs() < 1e-9,
        "heading is a multiple of 2π/15, got k = {k}"
    );
    assert!(
        !e.learner_mask()[0] && e.learner_mask()[1],
        "leaders do not learn"
    );
    let p0 = e.positions()[0];
    let actions = vec![1.0f32; e.n_agents() * 2];
    for _ in 0..10 {
        e.step(&actions);
    }
    assert_eq!(
        e.velocities()[0],
        v0,
        "actions and contacts do not move leaders"
    );
    let moved = e.arena().delta(p0, e.positions()[0]);
    assert_close(moved.x, v0.x, "10 steps of 0.1 s");
    assert!(!e.transition_mask()[0], "no transitions for leaders");
}

#[test]
fn fixed_arena_leader_follows_the_path_loop() {
    let cfg = skillgraph_sim::SimConfig::flocking(Boundary::Fixed, 6.0, 1.0, 0.0, 0.4, 3.0);
    let path = default_leader_path(3.0);
    assert!(
        path.iter()
            .all(|p| p[0].abs() <= 2.5 + 1e-12 && p[1].abs() <= 2.5 + 1e-12),
        "0.5 m from the walls"
    );
    let mut e = env(cfg);
    e.reset(1);
    assert_close(
        e.positions()[0].x,
        path[0][0],
        "a single leader starts on the first waypoint",
    );
    let actions = vec![0.0f32; e.n_agents() * 2];
    e.step(&actions);
    // Heading along −x towards the second waypoint at 0.3 m/s.
    assert_close(e.velocities()[0].x, -0.3, "leader v_x");
    assert_close(e.positions()[0].x, path[0][0] - 0.03, "leader x");
    for _ in 0..300 {
        e.step(&actions);
    }
    assert!(e.done());
    e.reset(1);
    // Reset restarts the path (the ref kept its waypoint counter: docs/simulator.md#one-step quirk).
    assert_close(e.positions()[0].x, path[0][0], "restart");

    let mut long = skillgraph_sim::SimConfig::flocking(Boundary::Fixed, 6.0, 1.0, 0.0, 0.4, 3.0);
    long.episode_len = 3000;
    let mut e = env(long);
    e.reset(1);
    let mut back = f64::MAX;
    for t in 0..3000 {
        e.step(&actions);
        let p = e.positions()[0];
        assert!(p.x.abs() < 2.6 && p.y.abs() < 2.6, "leader stays inside");
        if t > 200 {
            back = back.min(((p.x - path[0][0]).powi(2) + (p.y - path[0][1]).powi(2)).sqrt());
        }
    }
    assert!(
        back < 0.1,
        "the closed loop brings the leader back to its start (closest {back})"
    );
}

#[test]
fn open_leader_path_stops_at_its_end() {
    let mut cfg = skillgraph_sim::SimConfig::flocking(Boundary::Fixed, 6.0, 1.0, 0.0, 0.4, 3.0);
    if let Task::Flocking(f) = &mut cfg.task {
        f.leader_path = Some(vec![[0.0, 0.0], [0.3, 0.0]]);
        f.leader_path_closed = false;
    }
    let mut e = env(cfg);
    e.reset(2);
    let actions = vec![0.0f32; e.n_agents() * 2];
    for _ in 0..40 {
        e.step(&actions);
    }
    assert!(
        (e.positions()[0].x - 0.3).abs() < 0.11,
        "stopped near the last waypoint"
    );
    assert!(
        e.velocities()[0].norm() < 1e-3,
        "velocity decays at the end"
    );
}

#[test]
fn a_finished_episode_does_not_advance() {
    let mut cfg = flocking(Boundary::Fixed, 2);
    cfg.episode_len = 3;
    let mut e = env(cfg);
    e.reset(5);
    let actions = [0.5f32; 4];
    for _ in 0..3 {
        assert!(!e.done());
        e.step(&actions);
    }
    assert!(e.done() && e.info().step == 3);
    let before = e.positions().to_vec();
    let info = *e.step(&actions);
    assert_eq!(info.step, 3);
    assert_eq!(e.positions(), &before[..]);
    assert!(e.rewards().iter().all(|&r| r == 0.0));
    assert!(e.transition_mask().iter().all(|&m| !m));
}
