//! Trains the graph on the shipped paper library with the default protocol and checks quality:
//! class centres, random points all over every class, the paper's worked queries, warm retrains,
//! extreme in-domain skills, the shipped model, and the model artefact round trip.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use skillgraph_graph::manifest::{ClassValue, SkillEntry, TaskClass};
use skillgraph_graph::schema::Bounds;
use skillgraph_graph::{DecisionConfig, GraphModel, Library, Query, TrainProtocol};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn library() -> Library {
    Library::load(&root().join("skills")).unwrap()
}

fn trained() -> &'static GraphModel {
    static MODEL: OnceLock<GraphModel> = OnceLock::new();
    MODEL.get_or_init(|| {
        let t = std::time::Instant::now();
        let m = skillgraph_graph::train::train(&library(), &TrainProtocol::default(), &mut |_| {})
            .unwrap();
        eprintln!(
            "trained in {:.1}s: {:?}",
            t.elapsed().as_secs_f64(),
            m.meta().stats
        );
        m
    })
}

#[test]
fn every_class_centre_ranks_its_own_skill_first_with_high_score() {
    let q = trained().quality();
    eprintln!("{q:?}");
    assert_eq!(q.centres_first, 32, "{q:?}");
    assert!(q.min_centre_score >= 0.95);
}

#[test]
fn losses_decrease_during_training() {
    let curve = &trained().meta().curve;
    let first = curve[0].losses.total;
    let last = curve.last().unwrap().losses.total;
    assert!(last < 0.2 * first, "loss {first} -> {last}");
}

/// Random points inside every skill's classes (64 per skill: the centre, two points 2 % inside
/// each class edge per varying feature, the rest uniform; a seed other than the model's own
/// quality points) must be answered `select` with that skill. Measured: 2 046 of 2 048 (99.9 %);
/// 2 042 before the twin pairs, 2 030 before the mirror pairs. A point may miss only by going to
/// the neighbour across a face its class shares, within 1 % of a class width of that face
/// (`SHARED_FACE_BAND`, where the two skills' scores differ by a few 1e-4; over six training
/// seeds and three point sets every miss lay there, docs/decisions/README.md, "Twin pairs: one env score per environment
/// class"); a point next to a class edge scoring its own skill first just under α_high (none
/// measured since the twin pairs) is allowed too. The bars pin that level (2 044–2 047 over six
/// training seeds here; the bar leaves room for another CPU's rounding of the same training).
#[test]
fn random_in_class_points_select_their_skill_except_next_to_a_class_edge() {
    use skillgraph_graph::quality::{in_class_points, SHARED_FACE_BAND};
    let model = trained();
    let points = in_class_points(model.skills(), 64, 7);
    let mut selected = 0;
    for p in &points {
        let r = model.score_raw(&p.env, p.family, &p.task);
        let best = (0..r.total.len())
            .max_by(|&a, &b| r.total[a].total_cmp(&r.total[b]).then(b.cmp(&a)))
            .unwrap();
        if p.accept.contains(&best) && r.total[best] as f64 > 0.95 {
            selected += 1;
            continue;
        }
        let s = &model.skills()[p.skill];
        let near_shared = p
            .neighbours_within(model.skills(), SHARED_FACE_BAND)
            .contains(&best);
        let own = r.total[p.skill];
        let rank_miss = near_shared && r.total[best] - own < 0.002;
        // (none measured here; allowed for other CPUs' rounding of the same training)
        let near_an_edge = p
            .env
            .iter()
            .zip(&s.env_ranges)
            .chain(p.task.iter().zip(&s.task_ranges))
            .any(|(&x, &(lo, hi))| hi > lo && (x - lo).min(hi - x) < 0.05 * (hi - lo));
        let level_miss = p.accept.contains(&best) && own > 0.945 && near_an_edge;
        assert!(
            rank_miss || level_miss,
            "{} at env {:?} task {:?}: own {own:.4}, best {} {:.4}",
            s.name,
            p.env,
            p.task,
            model.skills()[best].name,
            r.total[best]
        );
    }
    eprintln!("in-class points selected: {selected} of {}", points.len());
    assert!(
        selected as f64 >= 0.997 * points.len() as f64,
        "{selected} of {} selected",
        points.len()
    );
}

/// Across every face two classes share (the 12 r_perc faces of the flocking skills), the answer
/// turns from one skill to the other within `FACE_SWITCH_BOUND` (2.5 % of a class width) of the
/// face, with no third skill ahead there. 32 seeded points per face, each switch found by
/// bisection. Measured: 0.85 % at most with this training on an AVX2 machine, 0.85–2.05 % over
/// six training seeds (a CPU that rounds differently trains like another seed).
#[test]
fn the_answer_switches_next_to_every_shared_face() {
    use skillgraph_graph::quality::FACE_SWITCH_BOUND;
    let model = trained();
    let switches = model.face_switches(32, 3);
    assert_eq!(switches.len(), 12 * 32);
    let mut worst = 0.0f64;
    for s in &switches {
        let offset = s.offset.unwrap_or(f64::INFINITY);
        worst = worst.max(offset.abs());
        assert!(
            offset.abs() <= FACE_SWITCH_BOUND && !s.other_first,
            "face {}: {s:?}",
            s.face
        );
    }
    eprintln!(
        "largest switch offset: {:.3} % of a class width",
        100.0 * worst
    );
}

/// Checks the five worked queries of the paper (skills/paper_queries.json) against `model`.
fn assert_paper_cases(model: &GraphModel, what: &str) {
    let cases = skillgraph_graph::paper::load(&root().join("skills")).unwrap();
    assert_eq!(cases.len(), 5);
    for case in &cases {
        let r = model
            .query(&case.query(), &DecisionConfig::default())
            .unwrap();
        let top: Vec<String> = r
            .ranking
            .iter()
            .take(5)
            .map(|s| format!("{} {:.3}", s.skill, s.score))
            .collect();
        eprintln!(
            "{what}: {}: {:?} {:?} {}",
            case.name, r.decision.kind, top, r.decision.reason
        );
        if let Err(e) = case.check(&r) {
            panic!("{what}: {e}");
        }
    }
}

#[test]
fn paper_queries_give_the_expected_decisions() {
    assert_paper_cases(trained(), "cold");
}

/// The shipped library plus one flocking skill of a new class with the given d_ref and r_perc
/// ranges, in the fixed environment.
fn with_new_skill(name: &str, d_ref: [f64; 2], r_perc: [f64; 2]) -> Library {
    let mut lib = library();
    lib.tasks.push(TaskClass {
        name: name.into(),
        family: "flocking".into(),
        features: BTreeMap::from([
            ("v_max".to_string(), ClassValue::Number(1.0)),
            ("v_min".to_string(), ClassValue::Number(0.0)),
            ("d_ref".to_string(), ClassValue::Range(d_ref)),
            ("r_perc".to_string(), ClassValue::Range(r_perc)),
        ]),
    });
    lib.skills.push(SkillEntry {
        name: format!("{name}_fixed"),
        environment: "fixed".into(),
        task: name.into(),
        obs_dim: 28,
        act_dim: 2,
        weights: None,
        metrics: None,
        curve: None,
        provenance: None,
    });
    lib
}

#[test]
fn an_extreme_in_domain_skill_moves_neither_the_bounds_nor_any_decision() {
    // d_ref = 5 m is the top of its domain (0, 5]: a refine there once stretched the min–max
    // normalisation and broke two of the paper cases.
    let lib = with_new_skill("floc_far", [4.95, 5.0], [9.5, 10.0]);
    let layout = lib.schema.task_layout();
    assert_eq!(
        Bounds::of_tasks(&lib.schema, &layout),
        Bounds::of_tasks(&library().schema, &library().schema.task_layout())
    );
    // and the encoders see the new class's far values compressed, still in order
    let b = Bounds::of_tasks(&lib.schema, &layout);
    assert!(b.encode(2, 5.0) < 5.0 && b.encode(2, 5.0) > b.encode(2, 2.0));
}

#[test]
fn a_retrain_with_an_extreme_in_domain_skill_keeps_the_paper_cases_and_every_centre() {
    // As the service retrains after an upload or a refine: warm from the active model, cold
    // when the warm run misses the quality stop rule.
    let lib = with_new_skill("floc_far", [4.95, 5.0], [9.5, 10.0]);
    let t = std::time::Instant::now();
    let cfg = TrainProtocol::default();
    let model =
        skillgraph_graph::train::train_warm(&lib, &cfg.warm(), trained(), &mut |_| {}).unwrap();
    let model = if model.quality().holds_against(Some(trained().quality())) {
        eprintln!("warm retrain in {:.1}s", t.elapsed().as_secs_f64());
        model
    } else {
        eprintln!(
            "warm retrain missed the stop rule: {:?}; cold",
            model.quality()
        );
        skillgraph_graph::train::train(&lib, &cfg, &mut |_| {}).unwrap()
    };
    let q = model.quality();
    assert_eq!(q.centres_first, 33, "{q:?}");
    assert!(q.min_centre_score >= 0.95, "{q:?}");
    assert_paper_cases(&model, "retrained with floc_far");
}

/// After an upload of a skill for a new class that shares a face with an old one and widens the
/// r_perc range (the benchmark's `floc_9`), the warm retrain clears its bar and is as good as a
/// cold run on the new library, within the warm bar's tolerance; it records the cold run behind it.
#[test]
fn a_warm_retrain_after_an_upload_is_as_good_as_a_cold_run_on_the_new_library() {
    use skillgraph_graph::model::WARM_QUALITY_TOLERANCE;
    let lib = with_new_skill("floc_9", [0.35, 0.45], [5.5, 6.5]);
    let cfg = TrainProtocol::default();
    let warm =
        skillgraph_graph::train::train_warm(&lib, &cfg.warm(), trained(), &mut |_| {}).unwrap();
    let cold = skillgraph_graph::train::train(&lib, &cfg, &mut |_| {}).unwrap();
    let (w, c) = (warm.quality(), cold.quality());
    eprintln!("warm {w:?}\ncold {c:?}");
    assert!(w.holds_against(Some(trained().quality())), "{w:?}");
    assert_eq!(w.centres_first, 33, "{w:?}");
    assert!(
        w.in_class_select_fraction() >= c.in_class_select_fraction() - WARM_QUALITY_TOLERANCE,
        "warm {w:?} cold {c:?}"
    );
    assert_eq!(
        w.cold_reference,
        Some(trained().quality().in_class_select_fraction())
    );
    assert_eq!(c.cold_reference, None);
    assert_paper_cases(&warm, "warm retrained with floc_9");
}

/// The model `serve` imports on a fresh data directory (`skills/graph.safetensors`, written by
/// `graph train --ship`): trained on exactly the shipped library (its fingerprint is checked on
/// load), and as good as a fresh training.
#[test]
fn the_shipped_model_fits_the_shipped_library_and_answers_the_paper_cases() {
    let path = root()
        .join("skills")
        .join(skillgraph_graph::model::SHIPPED_MODEL_FILE);
    let model = GraphModel::load(&path, &library()).unwrap_or_else(|e| {
        panic!("{e}: retrain it with `cargo run --release -- graph train --ship`")
    });
    let q = model.quality();
    assert_eq!(q.centres_first, 32, "{q:?}");
    assert!(q.min_centre_score >= 0.95, "{q:?}");
    assert_paper_cases(&model, "shipped");
}

/// Queries run the encoders with half-precision weights; every score stays within
/// `ENCODER_ROUNDING_SCORE_BOUND` of the trained f32 weights' score, over in-class points of
/// every skill and the same points moved by up to ±20 % per feature, and the in-class selections
/// are those of the trained weights but for points whose top two skills are that close.
#[test]
fn half_precision_inference_scores_are_within_the_stated_bound_of_the_trained_weights() {
    use rand::{Rng, SeedableRng};
    use skillgraph_graph::model::ENCODER_ROUNDING_SCORE_BOUND;
    let path = root()
        .join("skills")
        .join(skillgraph_graph::model::SHIPPED_MODEL_FILE);
    let model = GraphModel::load(&path, &library()).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
    let points = skillgraph_graph::quality::in_class_points(model.skills(), 8, 31);
    let (mut worst, mut moved_selections) = (0.0f32, 0);
    for p in &points {
        let mut jitter = |v: &[f64]| -> Vec<f64> {
            v.iter()
                .map(|x| x * (1.0 + rng.random_range(-0.2..0.2)))
                .collect()
        };
        let (env, task) = (jitter(&p.env), jitter(&p.task));
        for (env, task) in [(&p.env, &p.task), (&env, &task)] {
            let half = model.score_raw(env, p.family, task);
            let exact = model.score_raw_exact(env, p.family, task);
            worst = worst.max(half.max_difference(&exact));
            let top =
                |s: &[f32]| (0..s.len()).max_by(|&a, &b| s[a].total_cmp(&s[b]).then(b.cmp(&a)));
            let (h, e) = (top(&half.total).unwrap(), top(&exact.total).unwrap());
            if h != e {
                moved_selections += 1;
                assert!(
                    (exact.total[e] - exact.total[h]).abs() < 2.0 * ENCODER_ROUNDING_SCORE_BOUND,
                    "the top skill changed between scores {} and {}",
                    exact.total[e],
                    exact.total[h]
                );
            }
        }
    }
    eprintln!(
        "largest score difference {worst:.2e}; top skill changed at {moved_selections} of {} points",
        2 * points.len()
    );
    assert!(
        worst > 0.0 && worst <= ENCODER_ROUNDING_SCORE_BOUND,
        "{worst}"
    );
}

#[test]
fn consecutive_queries_on_one_thread_answer_alike_whichever_encoder_runs_first() {
    // a thread alternates the order of the two encoders from query to query
    let model = trained();
    let q = Query::vectors(&[1.0, 6.0], "flocking", &[1.0, 0.0, 0.6, 3.0]);
    let cfg = DecisionConfig::default();
    let (a, b, c) = (
        model.query(&q, &cfg).unwrap(),
        model.query(&q, &cfg).unwrap(),
        model.query(&q, &cfg).unwrap(),
    );
    assert_eq!(a, b);
    assert_eq!(b, c);
}

#[test]
fn model_round_trips_through_safetensors_and_checks_the_library() {
    let model = trained();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.safetensors");
    model.save(&path).unwrap();
    let back = GraphModel::load(&path, &library()).unwrap();
    assert_eq!(back.version(), model.version());
    let q = Query::vectors(&[1.0, 6.0], "flocking", &[1.0, 0.0, 0.4, 3.0]);
    assert_eq!(
        back.query(&q, &DecisionConfig::default()).unwrap(),
        model.query(&q, &DecisionConfig::default()).unwrap()
    );
    let mut other = library();
    other.skills.pop();
    let err = GraphModel::load(&path, &other).unwrap_err().to_string();
    assert!(err.contains("retrain"), "{err}");
}
