//! Snapshots and animations are written as real PNG / GIF files.

use skillgraph_sim::render::{self, Frame};
use skillgraph_sim::{policy, Env, SimConfig};

fn temp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("skillgraph-sim-render-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn snapshot_writes_a_png_for_both_families() {
    for (family, task) in [
        ("flocking", vec![1.0, 0.0, 0.4, 3.0]),
        ("adversarial", vec![1.0, 0.0, 1.0, 3.0, 0.3]),
    ] {
        let cfg = SimConfig::from_features(&[1.0, 6.0], family, &task).unwrap();
        let mut e = Env::new(cfg).unwrap();
        let mut p = policy::random(0);
        let mut actions = vec![0.0; e.n_agents() * 2];
        e.reset(0);
        for _ in 0..20 {
            p(e.obs(), &mut actions);
            e.step(&actions);
        }
        let path = temp(&format!("{family}.png"));
        render::snapshot(&e, &path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
    }
}

#[test]
fn gif_writes_an_animation() {
    let cfg = SimConfig::from_features(&[0.0, 6.0], "flocking", &[1.0, 0.0, 0.4, 3.0]).unwrap();
    let mut e = Env::new(cfg).unwrap();
    e.reset(1);
    let mut frames = vec![Frame::capture(&e)];
    let actions = vec![0.3f32; e.n_agents() * 2];
    for _ in 0..2 {
        e.step(&actions);
        frames.push(Frame::capture(&e));
    }
    assert!(frames[1].title.contains("step 1"));
    let path = temp("anim.gif");
    render::gif(&frames, &path, 5).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(&bytes[..6], b"GIF89a");
    assert!(render::gif(&[], &path, 5).is_err());
}
