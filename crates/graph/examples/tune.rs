use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skillgraph_graph::{DecisionConfig, Library, Query, TrainConfig};
use std::path::Path;

fn env(name: &str, default: f64) -> f64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut lib = Library::load(&root.join("skills")).unwrap();
    if env("UPLOAD", 0.0) > 0.0 {
        use skillgraph_graph::library::{ClassValue, SkillEntry, TaskClass};
        use std::collections::BTreeMap;
        lib.tasks.push(TaskClass {
            name: "floc_9".into(),
            family: "flocking".into(),
            features: BTreeMap::from([
                ("v_max".to_string(), ClassValue::Number(1.0)),
                ("v_min".to_string(), ClassValue::Number(0.0)),
                ("d_ref".to_string(), ClassValue::Range([0.35, 0.45])),
                ("r_perc".to_string(), ClassValue::Range([5.5, 6.5])),
            ]),
        });
        lib.skills.push(SkillEntry {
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
    }
    let mut cfg = TrainConfig::default();
    cfg.seed = env("SEED", 226.0) as u64;
    cfg.loss_weights.rival = env("RIVAL", cfg.loss_weights.rival);
    cfg.loss_weights.select = env("SELECT", cfg.loss_weights.select);
    cfg.edge_sample_fraction = env("EDGE", cfg.edge_sample_fraction);
    cfg.first_layer_lr_scale = env("FIRST_LR", cfg.first_layer_lr_scale);
    cfg.learning_rate = env("LR", cfg.learning_rate);
    cfg.final_lr_fraction = env("FINAL", cfg.final_lr_fraction);
    cfg.sample_count = env("SAMPLES", cfg.sample_count as f64) as usize;
    cfg.batch = env("BATCH", cfg.batch as f64) as usize;
    cfg.steps_per_iteration = env("STEPS", cfg.steps_per_iteration as f64) as usize;
    cfg.local_virtual_fraction = env("LOCAL", 0.0);
    cfg.neighbour_margin = env("MARGIN", 0.0);
    cfg.resample_every_iteration = env("RESAMPLE", 0.0) > 0.0;
    if env("NOSTOP", 0.0) > 0.0 {
        cfg.early_stop = None;
    }
    let t = std::time::Instant::now();
    let m = skillgraph_graph::train::train(&lib, &cfg, &mut |_| {}).unwrap();
    let secs = t.elapsed().as_secs_f64();
    if let Ok(p) = std::env::var("SAVE") {
        m.save(Path::new(&p)).unwrap();
    }
    let q = m.quality();
    let q64 = m.measure_quality_with(64);
    let points = skillgraph_graph::quality::in_class_points(m.skills(), 64, 7);
    let mut sel7 = 0;
    let (mut rank_miss, mut level_miss) = (0, 0);
    for p in &points {
        let r = m.score_raw(&p.env, p.family, &p.task);
        let best = (0..r.total.len())
            .max_by(|&a, &b| r.total[a].total_cmp(&r.total[b]).then(b.cmp(&a)))
            .unwrap();
        if p.accept.contains(&best) && r.total[best] as f64 > 0.95 {
            sel7 += 1;
        } else {
            if !p.accept.contains(&best) {
                rank_miss += 1;
            } else {
                level_miss += 1;
            }
            if std::env::var("SHOW").is_ok() {
                let s = &m.skills()[p.skill];
                let rel: Vec<String> = p
                    .env
                    .iter()
                    .zip(&s.env_ranges)
                    .chain(p.task.iter().zip(&s.task_ranges))
                    .map(|(&x, &(lo, hi))| {
                        if hi > lo {
                            format!("{:.2}", (x - lo) / (hi - lo))
                        } else {
                            "-".into()
                        }
                    })
                    .collect();
                eprintln!(
                    "{} rel {:?} own {:.4} (e {:.4} t {:.4}) best {} {:.4} (e {:.4} t {:.4})",
                    s.name,
                    rel,
                    r.total[p.skill],
                    r.env[p.skill],
                    r.task[p.skill],
                    m.skills()[best].name,
                    r.total[best],
                    r.env[best],
                    r.task[best]
                );
            }
        }
    }
    let cases = skillgraph_graph::paper::load(&root.join("skills")).unwrap();
    let mut lost = Vec::new();
    for c in &cases {
        let r = m.query(&c.query(), &DecisionConfig::default()).unwrap();
        if c.check(&r).is_err() {
            lost.push(c.name.clone());
        }
    }
    // stage 3 under ±2 % and ±5 % noise
    let stage3 = cases.iter().find(|c| c.name.starts_with("stage3")).unwrap();
    let mut robust = Vec::new();
    for level in [0.02, 0.05] {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut ok = 0;
        for _ in 0..400 {
            let mut q: Query = stage3.query();
            for (skip, f) in [(1, &mut q.environment), (0, &mut q.task)] {
                if let skillgraph_graph::schema::FeatureInput::Vector(vs) = f {
                    for v in vs.iter_mut().skip(skip) {
                        let x = v.as_f64().unwrap() * (1.0 + rng.random_range(-level..=level));
                        *v = serde_json::json!(x);
                    }
                }
            }
            let r = m.query(&q, &DecisionConfig::default()).unwrap();
            if stage3.check(&r).is_ok() {
                ok += 1;
            }
        }
        robust.push(ok);
    }
    println!(
        "seed {} rival {} edge {} local {} margin {} resample {}: {:.1}s iters {} | quality {}/{} | q64 {}/{} min {:.3} | seed7 {}/{} (rank {} level {}) | lost {:?} | stage3 ±2% {}/400 ±5% {}/400",
        cfg.seed, cfg.loss_weights.rival, cfg.edge_sample_fraction, cfg.local_virtual_fraction,
        cfg.neighbour_margin, cfg.resample_every_iteration, secs, m.meta().stats.iterations_run,
        q.in_class_selected, q.in_class_points, q64.in_class_selected, q64.in_class_points,
        q64.min_in_class_score, sel7, points.len(), rank_miss, level_miss, lost, robust[0], robust[1]
    );
}
