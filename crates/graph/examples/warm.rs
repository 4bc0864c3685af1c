use skillgraph_graph::library::{ClassValue, SkillEntry, TaskClass};
use skillgraph_graph::{GraphModel, Library};
use std::collections::BTreeMap;
use std::path::Path;

fn env(name: &str, default: f64) -> f64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let lib = Library::load(&root.join("skills")).unwrap();
    let from = GraphModel::load(
        &std::env::var("FROM")
            .map(std::path::PathBuf::from)
            .unwrap_or(root.join("skills/graph.safetensors")),
        &lib,
    )
    .unwrap();
    let mut up = lib.clone();
    up.tasks.push(TaskClass {
        name: "floc_9".into(),
        family: "flocking".into(),
        features: BTreeMap::from([
            ("v_max".to_string(), ClassValue::Number(1.0)),
            ("v_min".to_string(), ClassValue::Number(0.0)),
            ("d_ref".to_string(), ClassValue::Range([0.35, 0.45])),
            (
                "r_perc".to_string(),
                ClassValue::Range([env("LO", 5.5), env("HI", 6.5)]),
            ),
        ]),
    });
    up.skills.push(SkillEntry {
        name: "floc_9_fixed".into(),
        environment: "fixed".into(),
        task: "floc_9".into(),
        obs_dim: 28,
        act_dim: 2,
        weights: None,
        metrics: None,
        curve: None,
        provenance: None,
    });
    let mut cfg = from.meta().config.warm();
    cfg.first_layer_lr_scale = env("FIRST_LR", cfg.first_layer_lr_scale);
    cfg.learning_rate = env("LR", cfg.learning_rate);
    cfg.iterations = env("ITERS", cfg.iterations as f64) as usize;
    let t = std::time::Instant::now();
    let mut log = Vec::new();
    let m = skillgraph_graph::train::train_warm(&up, &cfg, &from, &mut |p| log.push(p.iteration))
        .unwrap();
    let q = m.quality();
    let q64 = m.measure_quality_with(64);
    println!(
        "warm q64 {}/{} ({:.4}) centres {}",
        q64.in_class_selected,
        q64.in_class_points,
        q64.in_class_select_fraction(),
        q64.centres_first
    );
    println!(
        "warm first_lr {} lr {:e}: {:.2}s iters {} stopped_early {} | in-class {}/{} ({:.4}) vs start {:.4} | centres {} min {:.3}",
        cfg.first_layer_lr_scale, cfg.learning_rate, t.elapsed().as_secs_f64(), m.meta().stats.iterations_run,
        m.meta().stats.stopped_early, q.in_class_selected, q.in_class_points, q.in_class_select_fraction(),
        from.quality().in_class_select_fraction(), q.centres_first, q.min_centre_score
    );
}
