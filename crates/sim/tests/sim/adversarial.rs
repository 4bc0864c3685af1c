//! Attack geometry, health, adversarial rewards and termination (docs/simulator.md#adversarial-attacks-health-rewards), and the
//! scripted red team (docs/simulator.md#the-scripted-red-team).

use std::f64::consts::PI;

use skillgraph_sim::adversarial::attacks;
use skillgraph_sim::episode::{self, AdversarialEpisode};
use skillgraph_sim::{policy, Boundary, Env, Outcome, RedModel, SimConfig, Task, Vec2, NONE};

use crate::helpers::{adversarial, assert_close, env};

fn rotate(v: Vec2, angle: f64) -> Vec2 {
    Vec2::new(
        v.x * angle.cos() - v.y * angle.sin(),
        v.x * angle.sin() + v.y * angle.cos(),
    )
}

#[test]
fn attack_geometry_table() {
    let cos_k = (0.4 * PI).cos();
    let v_i = Vec2::new(1.0, 0.0);
    let behind = Vec2::new(-0.2, 0.0);
    let at_victim = |delta: Vec2| -delta / delta.norm();
    let edge = 0.4 * PI;
    // Victim moving +x at the origin; `delta` = attacker − victim.
    let rear = |phi: f64| 0.2 * Vec2::new(-phi.cos(), phi.sin());
    let rows: [(&str, Vec2, Vec2, Vec2, bool); 9] = [
        (
            "directly behind, heading at the victim",
            v_i,
            Vec2::new(1.0, 0.0),
            behind,
            true,
        ),
        (
            "rear cone, just inside",
            v_i,
            at_victim(rear(edge - 0.01)),
            rear(edge - 0.01),
            true,
        ),
        (
            "rear cone, just outside",
            v_i,
            at_victim(rear(edge + 0.01)),
            rear(edge + 0.01),
            false,
        ),
        (
            "heading cone, just inside",
            v_i,
            rotate(Vec2::new(1.0, 0.0), edge - 0.01),
            behind,
            true,
        ),
        (
            "heading cone, just outside",
            v_i,
            rotate(Vec2::new(1.0, 0.0), edge + 0.01),
            behind,
            false,
        ),
        (
            "in front, heading at the victim",
            v_i,
            Vec2::new(-1.0, 0.0),
            -behind,
            false,
        ),
        (
            "behind but heading away",
            v_i,
            Vec2::new(-1.0, 0.0),
            behind,
            false,
        ),
        (
            "stationary victim",
            Vec2::zeros(),
            Vec2::new(1.0, 0.0),
            behind,
            false,
        ),
        ("stationary attacker", v_i, Vec2::zeros(), behind, false),
    ];
    for (what, v_i, v_k, delta, want) in rows {
        assert_eq!(
            attacks(cos_k, v_i, v_k, delta, delta.norm()),
            want,
            "{what}"
        );
    }
}

/// Green 0 moving +x at the origin, red attackers given by position, all with the victim's
/// velocity so the geometry survives the step unchanged.
fn chase(reds: &[[f64; 2]], n_o: usize, hp: f64) -> Env {
    let mut e = env(adversarial(1, reds.len(), n_o));
    let mut pos = vec![[0.0, 0.0]];
    pos.extend_from_slice(reds);
    e.reset_to(&pos, &vec![[0.5, 0.0]; pos.len()]);
    e.set_hp(0, hp);
    e.step(&vec![0.0; 2 * pos.len()]);
    e
}

#[test]
fn attack_radius_is_strict() {
    let e = chase(&[[-0.295, 0.0]], 3, 80.0);
    assert_close(e.hp()[0], 79.0, "inside r_atta: Δh = 1");
    assert_eq!(e.attacks(), &[(1, 0)]);
    let e = chase(&[[-0.305, 0.0]], 3, 80.0);
    assert_close(
        e.hp()[0],
        80.0,
        "outside r_atta: regeneration capped at hp_max",
    );
    assert!(e.attacks().is_empty());
}

#[test]
fn at_most_n_o_nearest_attackers_count() {
    // Distances 0.1, 0.156, 0.156 (tie), 0.22; n_o = 2 credits rows 1 and 2.
    let reds = [[-0.1, 0.0], [-0.12, 0.1], [-0.12, -0.1], [-0.22, 0.0]];
    let e = chase(&reds, 2, 80.0);
    assert_close(e.hp()[0], 78.0, "two of four attackers count");
    let mut pairs = e.attacks().to_vec();
    pairs.sort();
    assert_eq!(
        pairs,
        vec![(1, 0), (2, 0)],
        "the nearest, ties to the lower index"
    );
    assert_eq!(
        e.rewards(),
        &[0.0, 1.0, 1.0, 0.0, 0.0],
        "k_situ to credited attackers only"
    );
    assert_eq!(e.info().red.attacks, 2);
    let e = chase(&reds, 5, 80.0);
    assert_close(e.hp()[0], 76.0, "n_o above the number of attackers");
}

#[test]
fn regeneration_is_a_tenth_of_delta_h_up_to_hp_max() {
    let e = chase(&[[2.0, 2.0]], 3, 50.0);
    assert_close(e.hp()[0], 50.1, "0.1·Δh");
    let mut cfg = adversarial(1, 1, 3);
    if let Task::Adversarial(a) = &mut cfg.task {
        a.delta_h = 2.0;
    }
    let mut e = env(cfg.clone());
    e.reset_to(&[[0.0, 0.0], [2.0, 2.0]], &[[0.0, 0.0], [0.0, 0.0]]);
    e.set_hp(0, 50.0);
    e.step(&[0.0; 4]);
    assert_close(e.hp()[0], 50.2, "0.1·Δh with Δh = 2");
    cfg.ref_compat = true;
    let mut e = env(cfg);
    e.reset_to(&[[0.0, 0.0], [2.0, 2.0]], &[[0.0, 0.0], [0.0, 0.0]]);
    e.set_hp(0, 50.0);
    e.step(&[0.0; 4]);
    assert_close(e.hp()[0], 50.1, "ref: absolute 0.1");
}

#[test]
fn death_gives_the_last_transition_then_removes_the_agent() {
    // Rows: green 0 (victim, attacking red 4), green 1 (far away), red 2 and 3 behind green 0,
    // red 4 ahead of green 0.
    let mut e = env(adversarial(2, 3, 3));
    let pos = [
        [0.0, 0.0],
        [2.0, 2.0],
        [-0.1, 0.0],
        [-0.2, 0.0],
        [0.15, 0.0],
    ];
    let vel = [[0.5, 0.0], [0.0, 0.0], [0.5, 0.0], [0.5, 0.0], [0.5, 0.0]];
    e.reset_to(&pos, &vel);
    e.set_hp(0, 1.5);
    let actions = [0.0f32; 10];
    e.step(&actions);
    assert_eq!(e.died(), &[true, false, false, false, false]);
    assert!(!e.alive()[0]);
    assert!(
        e.transition_mask()[0],
        "the dying agent's last transition is kept"
    );
    assert!(
        e.obs_row(0).iter().any(|&x| x != 0.0),
        "with its last observation"
    );
    assert!(!e.learner_mask()[0], "and it acts no more");
    assert_close(
        e.hp()[4],
        79.0,
        "a victim killed in this step still attacks in it",
    );
    // −k_surv for dying, +k_situ for its own attack; attackers +k_situ + k_surv.
    assert_eq!(e.rewards(), &[-4.0, 0.0, 6.0, 6.0, 0.0]);
    let info = *e.info();
    assert_eq!(
        (info.green.alive, info.green.deaths, info.red.kills),
        (1, 1, 1)
    );
    assert!(!info.done, "green 1 is still alive");
    assert!(
        e.neighbours(1).contains(&0),
        "others still see it in its last step"
    );
    let frozen = e.positions()[0];
    e.step(&actions);
    assert!(e.obs_row(0).iter().all(|&x| x == 0.0), "dead rows are zero");
    assert!(
        !e.neighbours(1).contains(&0),
        "then it disappears from neighbour lists"
    );
    assert!(!e.transition_mask()[0]);
    assert_eq!(e.positions()[0], frozen);
    assert_eq!(e.velocities()[0], Vec2::zeros());
    assert_close(e.hp()[4], 79.1, "no more attacks from the dead");
    assert_eq!(e.neighbours(0), &[NONE; 6]);
}

#[test]
fn the_red_team_is_rewarded_too_unless_ref_compat() {
    // Red 1 attacks green 0 each step; at hp 0.5 green dies in the first step.
    let mut cfg = adversarial(1, 1, 3);
    let run = |cfg: SimConfig| {
        let mut e = env(cfg);
        e.reset_to(&[[0.0, 0.0], [-0.1, 0.0]], &[[0.5, 0.0], [0.5, 0.0]]);
        e.set_hp(0, 0.5);
        e.step(&[0.0; 4]);
        (e.rewards().to_vec(), *e.info())
    };
    let (rewards, info) = run(cfg.clone());
    assert_eq!(rewards, vec![-5.0, 6.0]);
    assert!(info.done);
    assert_eq!(info.outcome, Some(Outcome::RedWins));
    cfg.ref_compat = true;
    let (rewards, _) = run(cfg);
    assert_eq!(
        rewards,
        vec![0.0, 0.0],
        "ref: green's death and red's credits are not computed"
    );
}

#[test]
fn eliminating_red_wins() {
    let mut e = env(adversarial(1, 1, 3));
    // Green 0 behind red 1, both moving +x.
    e.reset_to(&[[-0.1, 0.0], [0.0, 0.0]], &[[0.5, 0.0], [0.5, 0.0]]);
    e.set_hp(1, 1.0);
    e.step(&[0.0; 4]);
    let info = *e.info();
    assert!(info.done);
    assert_eq!(info.outcome, Some(Outcome::GreenWins));
    assert_eq!(e.rewards()[0], 6.0);
    let result = AdversarialEpisode::from_env(&e);
    assert!(result.win);
    assert_eq!(
        (result.kills, result.losses, result.self_damage),
        (1, 0, 0.0)
    );
    assert_close(result.time, 0.1, "time at elimination");
}

/// One red agent at (1, 0) at rest, the nearest green at (0, 0) moving +y at 0.5, another
/// green far away; one step under `model`. Returns red's velocity after the step.
fn red_after_one_step(model: RedModel) -> Vec2 {
    let mut cfg = SimConfig::adversarial(Boundary::Fixed, 6.0, 1.0, 0.0, 1.0, 3, 0.3);
    cfg.n_agents = 2;
    if let Task::Adversarial(a) = &mut cfg.task {
        a.n_red = 1;
        a.red.model = model;
    }
    let mut e = env(cfg);
    e.reset_to(
        &[[0.0, 0.0], [-2.5, -2.5], [1.0, 0.0]],
        &[[0.0, 0.5], [0.0, 0.0], [0.0, 0.0]],
    );
    e.step(&[0.0; 6]);
    e.velocities()[2]
}

#[test]
fn reference_red_pursues_a_point_behind_the_nearest_green_unclipped() {
    // f = (p_c − p) + 2(v_c − v) with p_c = (0, −0.2·0.5/(0.5 + 1e-6)): (−1, −0.2 + 1) = (−1, 0.8).
    let back = 0.2 * 0.5 / (0.5 + 1e-6);
    let f = Vec2::new(-1.0, -back) + 2.0 * Vec2::new(0.0, 0.5);
    let v = red_after_one_step(RedModel::Reference);
    assert_close(v.x, f.x * 0.1, "v_x");
    assert_close(v.y, f.y * 0.1, "v_y");
    // Far from the target the reference force exceeds green's actuator limit.
    let mut cfg = SimConfig::adversarial(Boundary::Fixed, 6.0, 1.0, 0.0, 1.0, 3, 0.3);
    cfg.n_agents = 1;
    if let Task::Adversarial(a) = &mut cfg.task {
        a.n_red = 1;
        a.red.model = RedModel::Reference;
    }
    let mut e = env(cfg);
    e.reset_to(&[[-2.0, 0.0], [2.0, 0.0]], &[[0.0, 0.0], [0.0, 0.0]]);
    e.step(&[0.0; 4]);
    // f = (−4, 0) unclipped → Δv = −0.4.
    assert_close(e.velocities()[1].x, -0.4, "unclipped v_x");
}

#[test]
fn paper_red_aims_at_the_nearest_green_itself_clipped_like_green() {
    // f = (p_k − p) + 2(v_k − v) = (−1, 0) + (0, 1) = (−1, 1): inside the clip.
    let v = red_after_one_step(RedModel::Paper);
    assert_close(v.x, -0.1, "v_x");
    assert_close(v.y, 0.1, "v_y");
    // Far away: f = (−4, 0) is clipped to (−1, 0), green's actuator limit.
    let mut cfg = SimConfig::adversarial(Boundary::Fixed, 6.0, 1.0, 0.0, 1.0, 3, 0.3);
    cfg.n_agents = 1;
    if let Task::Adversarial(a) = &mut cfg.task {
        a.n_red = 1;
    }
    let mut e = env(cfg);
    e.reset_to(&[[-2.0, 0.0], [2.0, 0.0]], &[[0.0, 0.0], [0.0, 0.0]]);
    e.step(&[0.0; 4]);
    assert_close(e.velocities()[1].x, -0.1, "clipped v_x");
    assert_close(e.velocities()[1].y, 0.0, "clipped v_y");
}

#[test]
fn red_model_parses_and_rejects_unknown_names() {
    assert_eq!(RedModel::parse("paper").unwrap(), RedModel::Paper);
    assert_eq!(RedModel::parse("Reference").unwrap(), RedModel::Reference);
    let err = RedModel::parse("smart").unwrap_err().to_string();
    assert!(err.contains("red.model"), "{err}");
}

/// Symmetric sanity check : green playing red's own rule (the scripted policy,
/// clipped to the same actuator limit) against the paper red, from random intermixed starts,
/// wins about as often as red. 200 seeds of 10 v 10 (50 v 50 would make the test slow in debug
/// builds) until elimination or 500 steps. Identical rules include identical information:
/// scripted red finds its nearest green anywhere in the arena, green sees enemies within r_perc,
/// so green's r_perc is set beyond the arena's diagonal (with r_perc 3 a green that sees no enemy
/// stands idle while red keeps hunting: red then wins 112 to 75, docs/library.md).
#[test]
fn scripted_green_and_paper_red_under_identical_rules_win_alike() {
    let mut cfg =
        SimConfig::from_features(&[1.0, 6.0], "adversarial", &[1.0, 0.0, 1.0, 3.0, 0.3]).unwrap();
    cfg.n_agents = 10;
    cfg.episode_len = 500;
    cfg.r_perc = 9.0;
    if let Task::Adversarial(a) = &mut cfg.task {
        a.n_red = 10;
    }
    let mut e = Env::new(cfg.clone()).unwrap();
    let mut green = policy::scripted(&cfg);
    let (mut green_wins, mut red_wins) = (0i32, 0i32);
    for seed in 0..200 {
        let episode::Episode::Adversarial(r) =
            episode::run_episode(&mut e, seed, &mut green, |_| {})
        else {
            unreachable!()
        };
        match r.outcome {
            Some(Outcome::GreenWins) => green_wins += 1,
            Some(Outcome::RedWins) => red_wins += 1,
            _ => {}
        }
    }
    let gap = (green_wins - red_wins).abs();
    assert!(
        gap <= 20,
        "green won {green_wins}, red {red_wins} of 200: gap {gap} > 10 points"
    );
    assert!(
        green_wins + red_wins >= 50,
        "most fights should end: {green_wins} + {red_wins}"
    );
}

#[test]
fn health_is_observed_when_switched_on() {
    // Green 0 at the origin with 40 hp; red 2 at (1, 0) with 20 hp, red 3 at (0, 2) full;
    // green 1 far away. n_h = 6: 3 teammate + 3 enemy slots, then own hp and enemy hp.
    let mut cfg = SimConfig::adversarial(Boundary::Fixed, 6.0, 1.0, 0.0, 1.0, 3, 0.3);
    cfg.n_agents = 2;
    if let Task::Adversarial(a) = &mut cfg.task {
        a.n_red = 2;
        a.observe_health = true;
        a.red.k_p = 0.0;
        a.red.k_v = 0.0;
    }
    assert_eq!(cfg.obs_dim(), 32);
    let mut e = env(cfg);
    e.reset_to(
        &[[0.0, 0.0], [-2.5, -2.5], [1.0, 0.0], [0.0, 2.0]],
        &[[0.0; 2]; 4],
    );
    e.set_hp(0, 40.0);
    e.set_hp(2, 20.0);
    // Health changes take effect with the next step; nobody moves, so nobody attacks and
    // everyone regenerates 0.1.
    e.step(&[0.0; 8]);
    let o = e.obs_row(0);
    assert_eq!(o.len(), 32);
    let close = |got: f32, want: f64, what: &str| {
        assert!(
            (f64::from(got) - want).abs() < 1e-6,
            "{what}: got {got}, want {want}"
        )
    };
    close(o[28], 40.1 / 80.0, "own hp");
    close(o[29], 20.1 / 80.0, "nearest enemy hp (red 2 at 1 m)");
    close(o[30], 1.0, "second enemy hp (red 3 at 2 m, full)");
    close(o[31], 0.0, "empty enemy slot");
    // The first 28 values are the docs/simulator.md#observation-and-action layout: enemy slot 1 is red 2 at Δp = (1, 0).
    close(o[16], 1.0, "enemy 1 Δp_x");
    close(o[17], 0.0, "enemy 1 Δp_y");
}

#[test]
fn damage_taken_term_and_exchange_ratio() {
    // Red 1 directly behind green 0, both moving +x: one credited attack on green per step.
    let mut cfg = SimConfig::adversarial(Boundary::Fixed, 6.0, 1.0, 0.0, 1.0, 3, 0.3);
    cfg.n_agents = 1;
    if let Task::Adversarial(a) = &mut cfg.task {
        a.n_red = 1;
        a.k_damage = 0.5;
        a.red.k_p = 0.0;
        a.red.k_v = 0.0;
    }
    let mut e = env(cfg);
    e.reset_to(&[[0.0, 0.0], [-0.2, 0.0]], &[[0.5, 0.0], [0.5, 0.0]]);
    e.step(&[0.0; 4]);
    assert_eq!(e.attacks(), &[(1, 0)]);
    // Green lost Δh = 1: reward −0.5·1 (no other term applies to green).
    assert_close(f64::from(e.rewards()[0]), -0.5, "damage-taken reward");
    assert_close(e.info().green.damage_taken, 1.0, "green damage");
    assert_close(e.info().red.damage_taken, 0.0, "red damage");
    e.step(&[0.0; 4]);
    assert_close(e.info().green.damage_taken, 2.0, "cumulative green damage");
    let ep = AdversarialEpisode::from_env(&e);
    assert_eq!(ep.exchange_ratio(), Some(0.0));
}

#[test]
fn team_reward_sharing_mixes_in_the_team_mean() {
    // Green 0 attacks red 2 (+1); green 1 is idle (0). With s = 0.5 each green gets
    // 0.5·own + 0.5·mean(1, 0).
    let mut cfg = SimConfig::adversarial(Boundary::Fixed, 6.0, 1.0, 0.0, 1.0, 3, 0.3);
    cfg.n_agents = 2;
    if let Task::Adversarial(a) = &mut cfg.task {
        a.n_red = 1;
        a.reward_sharing = 0.5;
        a.red.k_p = 0.0;
        a.red.k_v = 0.0;
    }
    let mut e = env(cfg);
    e.reset_to(
        &[[-0.2, 0.0], [-2.5, -2.5], [0.0, 0.0]],
        &[[0.5, 0.0], [0.0, 0.0], [0.5, 0.0]],
    );
    e.step(&[0.0; 6]);
    assert_eq!(e.attacks(), &[(0, 2)]);
    assert_close(f64::from(e.rewards()[0]), 0.75, "attacker");
    assert_close(f64::from(e.rewards()[1]), 0.25, "idle teammate");
}

#[test]
fn scripted_red_beats_random_green_in_most_seeds() {
    let cfg =
        SimConfig::from_features(&[1.0, 6.0], "adversarial", &[1.0, 0.0, 1.0, 3.0, 0.3]).unwrap();
    let mut e = Env::new(cfg).unwrap();
    let mut random = policy::random(11);
    let mut red_ahead = 0;
    for seed in 0..10 {
        let episode::Episode::Adversarial(result) =
            episode::run_episode(&mut e, seed, &mut random, |_| {})
        else {
            unreachable!()
        };
        let red_kills = result.losses;
        if red_kills > result.kills && result.red_alive > result.green_alive {
            red_ahead += 1;
        }
    }
    assert!(red_ahead >= 8, "red ahead in {red_ahead} of 10 episodes");
}
