//! Observation layout, padding and neighbour selection (docs/simulator.md#observation-and-action).

use skillgraph_sim::{Boundary, NONE};

use crate::helpers::{adversarial, assert_close, assert_close_f32, env, flocking};

#[test]
fn flocking_row_is_own_state_then_nearest_neighbours_then_zero_padding() {
    let mut e = env(flocking(Boundary::Periodic, 4));
    let pos = [[0.0, 0.0], [0.5, 0.0], [0.0, -0.3], [2.9, 2.9]];
    let vel = [[0.1, 0.0], [0.0, 0.2], [-0.1, 0.1], [0.0, 0.0]];
    e.reset_to(&pos, &vel);
    assert_eq!(e.obs_dim(), 28);
    assert_eq!(e.obs().len(), 4 * 28);
    // Agent 3 is 4.1 m away (minimum image on the 6 m torus): beyond r_perc = 3.
    assert_eq!(e.neighbours(0), &[2, 1, NONE, NONE, NONE, NONE]);
    let want = [
        0.0, 0.0, 0.1, 0.0, 0.0, -0.3, -0.2, 0.1, 0.5, 0.0, -0.1, 0.2,
    ];
    let row = e.obs_row(0);
    for (k, &w) in want.iter().enumerate() {
        assert_close_f32(row[k], w, &format!("obs[{k}]"));
    }
    assert!(
        row[12..].iter().all(|&x| x == 0.0),
        "empty slots are zero-padded"
    );
    assert_close(e.neighbour_distances(0)[0], 0.3, "nearest distance");
}

#[test]
fn periodic_deltas_use_the_minimum_image() {
    let mut e = env(flocking(Boundary::Periodic, 2));
    e.reset_to(&[[2.9, 0.0], [-2.9, 0.1]], &[[0.0, 0.0], [0.0, 0.0]]);
    assert_eq!(e.neighbours(0)[0], 1);
    assert_close_f32(e.obs_row(0)[4], 0.2, "Δx through the seam");
    assert_close_f32(e.obs_row(0)[5], 0.1, "Δy");
    assert_close_f32(e.obs_row(1)[4], -0.2, "and back");
    let mut e = env(flocking(Boundary::Fixed, 2));
    e.reset_to(&[[2.9, 0.0], [-2.9, 0.1]], &[[0.0, 0.0], [0.0, 0.0]]);
    assert_eq!(
        e.neighbours(0)[0],
        NONE,
        "5.8 m apart with walls: out of range"
    );
}

#[test]
fn perception_radius_is_strict() {
    let mut cfg = flocking(Boundary::Fixed, 3);
    cfg.length = 10.0;
    let mut e = env(cfg);
    e.reset_to(&[[0.0, 0.0], [3.0, 0.0], [0.0, 2.999]], &[[0.0; 2]; 3]);
    assert_eq!(
        e.neighbours(0),
        &[2, NONE, NONE, NONE, NONE, NONE],
        "d = r_perc is out, d < r_perc is in"
    );
}

#[test]
fn equal_distances_go_to_the_lower_index_and_at_most_n_h_are_kept() {
    let mut e = env(flocking(Boundary::Fixed, 10));
    let pos = [
        [0.0, 0.0],
        // Four at exactly 0.5 m, four at 0.6 m, one at 0.7 m, in scrambled directions.
        [0.0, -0.5],
        [0.5, 0.0],
        [-0.5, 0.0],
        [0.0, 0.5],
        [0.0, 0.6],
        [0.6, 0.0],
        [0.0, -0.6],
        [-0.6, 0.0],
        [0.7, 0.0],
    ];
    e.reset_to(&pos, &[[0.0, 0.0]; 10]);
    assert_eq!(e.neighbours(0), &[1, 2, 3, 4, 5, 6]);
}

#[test]
fn adversarial_row_is_own_state_then_teammates_then_enemies() {
    let mut e = env(adversarial(2, 2, 3));
    // green 0, green 1, red 2, red 3
    let pos = [[0.0, 0.0], [0.3, 0.0], [0.0, 0.4], [-1.0, 0.0]];
    let vel = [[0.1, 0.0], [0.0, 0.0], [0.0, -0.1], [0.0, 0.0]];
    e.reset_to(&pos, &vel);
    assert_eq!(e.obs_dim(), 28);
    assert_eq!(e.neighbours(0), &[1, NONE, NONE, 2, 3, NONE]);
    assert_eq!(e.neighbours(2), &[3, NONE, NONE, 0, 1, NONE]);
    let row = e.obs_row(0);
    assert_close_f32(row[4], 0.3, "teammate Δx");
    assert!(row[8..16].iter().all(|&x| x == 0.0), "teammate padding");
    assert_close_f32(row[16], 0.0, "enemy Δx");
    assert_close_f32(row[17], 0.4, "enemy Δy");
    assert_close_f32(row[19], -0.1, "enemy Δv_y");
    assert_close_f32(row[20], -1.0, "second enemy Δx");
    assert!(row[24..].iter().all(|&x| x == 0.0), "enemy padding");
    assert_eq!(
        e.learner_mask(),
        &[true, true, false, false],
        "green learns, red is scripted"
    );
}
