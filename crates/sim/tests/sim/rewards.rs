//! Flocking rewards on hand-built 2–3 agent configurations equal docs/simulator.md#flocking-reward.

use skillgraph_sim::{Boundary, Task};

use crate::helpers::{assert_close_f32, env, flocking};

fn unit(v: [f64; 2]) -> [f64; 2] {
    let n = (v[0] * v[0] + v[1] * v[1]).sqrt() + 1e-8;
    [v[0] / n, v[1] / n]
}

#[test]
fn attraction_and_alignment_for_two_agents() {
    let mut e = env(flocking(Boundary::Periodic, 2));
    let (v0, v1) = ([0.2, 0.0], [0.0, 0.2]);
    e.reset_to(&[[0.0, 0.0], [0.5, 0.0]], &[v0, v1]);
    e.step(&[0.0; 4]);
    // No forces: the reward is computed on p + v·dt.
    let d = ((0.5f64 - 0.02).powi(2) + 0.02f64.powi(2)).sqrt();
    let (h0, h1) = (unit(v0), unit(v1));
    let align = ((h1[0] - h0[0]).powi(2) + (h1[1] - h0[1]).powi(2)).sqrt();
    let want = -6.0 * (d - 0.4 - 0.05) - 2.0 * align;
    assert_close_f32(e.rewards()[0], want, "r_0");
    assert_close_f32(e.rewards()[1], want, "r_1 (symmetric)");
}

#[test]
fn repulsion_and_attraction_are_summed_over_neighbours() {
    let mut e = env(flocking(Boundary::Fixed, 3));
    let v = [0.1, 0.0];
    e.reset_to(&[[0.0, 0.0], [0.3, 0.0], [0.0, 0.6]], &[v, v, v]);
    e.step(&[0.0; 6]);
    let d12 = (0.09f64 + 0.36).sqrt();
    let r0 = -(15.0 * (0.4 - 0.3 - 0.05)) - 6.0 * (0.6 - 0.4 - 0.05);
    let r1 = -(15.0 * (0.4 - 0.3 - 0.05)) - 6.0 * (d12 - 0.4 - 0.05);
    assert!(
        (f64::from(e.rewards()[0]) - r0).abs() < 1e-6,
        "r_0 = {} want {r0}",
        e.rewards()[0]
    );
    assert!(
        (f64::from(e.rewards()[1]) - r1).abs() < 1e-6,
        "r_1 = {} want {r1}",
        e.rewards()[1]
    );
}

#[test]
fn a_neighbour_exactly_at_d_ref_earns_the_dead_band_bonus() {
    let mut e = env(flocking(Boundary::Fixed, 2));
    e.reset_to(&[[0.0, 0.0], [0.4, 0.0]], &[[0.0, 0.0], [0.0, 0.0]]);
    e.step(&[0.0; 4]);
    assert_close_f32(e.rewards()[0], 6.0 * 0.05, "+0.05·k_attr");
}

#[test]
fn paper_form_without_dead_band() {
    let mut cfg = flocking(Boundary::Fixed, 2);
    if let Task::Flocking(f) = &mut cfg.task {
        f.dead_band = 0.0;
    }
    let mut e = env(cfg);
    e.reset_to(&[[0.0, 0.0], [0.25, 0.0]], &[[0.0, 0.0], [0.0, 0.0]]);
    e.step(&[0.0; 4]);
    assert!((f64::from(e.rewards()[0]) + 15.0 * 0.15).abs() < 1e-6);
}

#[test]
fn an_agent_without_neighbours_gets_zero() {
    let mut e = env(flocking(Boundary::Fixed, 2));
    e.reset_to(&[[-2.0, -2.0], [2.0, 2.0]], &[[0.3, 0.0], [0.0, 0.3]]);
    e.step(&[0.0; 4]);
    assert_eq!(e.rewards(), &[0.0, 0.0]);
}

#[test]
fn team_metrics_follow_the_neighbour_lists() {
    let mut e = env(flocking(Boundary::Fixed, 3));
    let v = [0.1, 0.0];
    e.reset_to(&[[0.0, 0.0], [0.42, 0.0], [0.0, 0.6]], &[v, v, v]);
    let info = e.info().green;
    // Headings are v/(‖v‖ + 1e-8), so aligned agents at 0.1 m/s give 1 − 2e-7.
    assert!((info.order - 1.0).abs() < 1e-6, "aligned: {}", info.order);
    // |d − d_ref| averaged per agent over its two neighbours, then over the agents.
    let d12 = (0.42f64 * 0.42 + 0.36).sqrt();
    let want = ((0.02 + 0.2) / 2.0 + (0.02 + (d12 - 0.4)) / 2.0 + (0.2 + (d12 - 0.4)) / 2.0) / 3.0;
    assert!((info.distance_error.unwrap() - want).abs() < 1e-9);
    // Within 0.05 of d_ref: agent 0 one of two, agent 1 one of two, agent 2 none.
    assert!((info.distance_metric.unwrap() - (0.5 + 0.5 + 0.0) / 3.0).abs() < 1e-12);
}
