use skillgraph_sim::{Boundary, Env, SimConfig, Task};

/// A leaderless flocking env of `n` agents on an arena of side 6.
pub fn flocking(boundary: Boundary, n: usize) -> SimConfig {
    let mut cfg = SimConfig::flocking(boundary, 6.0, 1.0, 0.0, 0.4, 3.0);
    cfg.n_agents = n;
    if let Task::Flocking(f) = &mut cfg.task {
        f.n_leaders = 0;
    }
    cfg
}

/// An adversarial env of `green` v `red` on a fixed arena of side 6 whose red agents keep their
/// velocity (zero scripted gains), so geometry can be set up by hand.
pub fn adversarial(green: usize, red: usize, n_o: usize) -> SimConfig {
    let mut cfg = SimConfig::adversarial(Boundary::Fixed, 6.0, 1.0, 0.0, 1.0, n_o, 0.3);
    cfg.n_agents = green;
    if let Task::Adversarial(a) = &mut cfg.task {
        a.n_red = red;
        a.red.k_p = 0.0;
        a.red.k_v = 0.0;
    }
    cfg
}

pub fn env(cfg: SimConfig) -> Env {
    Env::new(cfg).expect("valid config")
}

pub fn assert_close(got: f64, want: f64, what: &str) {
    assert!((got - want).abs() < 1e-9, "{what}: got {got}, want {want}");
}

pub fn assert_close_f32(got: f32, want: f64, what: &str) {
    assert!(
        (f64::from(got) - want).abs() < 1e-5,
        "{what}: got {got}, want {want}"
    );
}
