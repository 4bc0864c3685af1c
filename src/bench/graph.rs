//! `skillgraph bench graph`: training time and quality for the default protocol, step time, a
//! warm retrain after an upload, training step time and peak memory at 32 / 320 / 3 200
//! synthetic skills (each in a child process), query latency at 32 to 100 000 skills, and batch
//! throughput; with `--peer torch`, the same training step and query in PyTorch
//! (`bench/peer/torch_graph.py`) and the ratios of the two.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rand::{Rng, SeedableRng};

use super::peer::{self, Peer, PeerLine};
use crate::graph::manifest::{ClassValue, SkillEntry, TaskClass};
use crate::graph::train::{train, train_warm};
use crate::graph::{DecisionConfig, GraphModel, Library, Query, TrainProtocol};
use crate::registry::{Paths, Registry};

#[derive(Debug, clap::Args)]
pub struct GraphBenchArgs {
    #[command(flatten)]
    pub paths: Paths,
    /// Single queries timed per library size.
    #[arg(long, default_value_t = 20_000)]
    pub queries: usize,
    /// Largest synthetic library size (1 000, 10 000, 100 000 by default).
    #[arg(long, default_value_t = 100_000)]
    pub max_skills: usize,
    /// Use the stored model of the current library instead of training (no training figures).
    #[arg(long)]
    pub reuse_model: bool,
    /// Synthetic library sizes whose training step time and peak memory are measured.
    #[arg(long, value_delimiter = ',', default_values_t = [32, 320, 3200])]
    pub scale_skills: Vec<usize>,
    /// Training iterations (of 10 steps) per synthetic library size.
    #[arg(long, default_value_t = 3)]
    pub scale_iterations: usize,
    /// The loss preset of the cold and warm runs (calibrated, reference or paper; default
    /// calibrated).
    #[arg(long, value_parser = crate::cli::graph::parse_loss)]
    pub loss: Option<crate::graph::LossPreset>,
    /// Internal: measure one synthetic library size in this process and exit.
    #[arg(long, hide = true)]
    pub scale_child: Option<usize>,
    /// After our figures, time the same training step and query in a peer implementation and
    /// print the ratios (torch: `bench/peer/torch_graph.py`; set up with `bench/peer/setup.sh`).
    #[arg(long, value_enum)]
    pub peer: Option<Peer>,
    /// Python interpreter that runs the peer.
    #[arg(long, default_value = "bench/peer/.venv/bin/python")]
    pub peer_python: PathBuf,
}

/// The PyTorch peer, run with `python -c` so it does not depend on the working directory.
const TORCH_PEER: &str = include_str!("../../bench/peer/torch_graph.py");
/// Iterations (of 10 steps) of the short run that times our step when `--reuse-model` skips
/// the cold run.
const PEER_STEP_ITERATIONS: usize = 5;

/// Our figures the peer's are divided by, and the shapes it is given.
struct OwnStep {
    step_ms: f64,
    distinct_entities: f64,
}

/// The paper library's schema and environments with `n` skills over `n / 2` synthetic task
/// classes (alternating families, class centres drawn within the normalisation ranges, the
/// paper's class widths), each in both environments.
pub fn synthetic_library(paper: &Library, n: usize, seed: u64) -> Library {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut lib = Library::new(paper.schema.clone());
    lib.environments = paper.environments.clone();
    let mut draw = |lo: f64, hi: f64, half: f64| {
        let c = rng.random_range(lo + half..=hi - half);
        ClassValue::Range([c - half, c + half])
    };
    for i in 0..n.div_ceil(2) {
        let name = format!("synth_{i}");
        let features: BTreeMap<String, ClassValue> = if i % 2 == 0 {
            BTreeMap::from([
                ("v_max".to_string(), ClassValue::Number(1.0)),
                ("v_min".to_string(), ClassValue::Number(0.0)),
                ("d_ref".to_string(), draw(0.35, 0.85, 0.05)),
                ("r_perc".to_string(), draw(1.5, 5.5, 0.5)),
            ])
        } else {
            BTreeMap::from([
                ("v_max".to_string(), ClassValue::Number(1.0)),
                ("v_min".to_string(), ClassValue::Number(0.0)),
                ("delta_h".to_string(), ClassValue::Number(1.0)),
                ("n_o".to_string(), draw(1.9, 5.1, 0.1)),
                ("r_atta".to_string(), draw(0.29, 0.41, 0.01)),
            ])
        };
        let family = if i % 2 == 0 {
            "flocking"
        } else {
            "adversarial"
        };
        lib.tasks.push(TaskClass {
            name: name.clone(),
            family: family.into(),
            features,
        });
        for env in &paper.environments {
            if lib.skills.len() < n {
                lib.skills.push(SkillEntry {
                    name: format!("{name}_{}", env.name),
                    environment: env.name.clone(),
                    task: name.clone(),
                    obs_dim: 28,
                    act_dim: 2,
                    weights: None,
                    metrics: None,
                    curve: None,
                    provenance: None,
                });
            }
        }
    }
    lib
}

/// Peak resident set size of this process in MiB (`VmHWM`).
fn peak_rss_mib() -> anyhow::Result<f64> {
    let status = std::fs::read_to_string("/proc/self/status")?;
    let kib: f64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .ok_or_else(|| anyhow::anyhow!("no VmHWM in /proc/self/status"))?;
    Ok(kib / 1024.0)
}

/// One synthetic size, in a child process so its peak memory is its own.
fn scale_child(paths: &Paths, n: usize, iterations: usize) -> anyhow::Result<()> {
    let paper = Library::load(&paths.library)?;
    let lib = synthetic_library(&paper, n, 11);
    let cfg = TrainProtocol {
        iterations,
        early_stop: None,
        ..TrainProtocol::default()
    };
    let model = train(&lib, &cfg, &mut |_| {})?;
    let stats = &model.meta().stats;
    println!("graph_step_ms_{n} {:.2} ms", stats.mean_step_ms);
    println!("graph_train_peak_rss_mib_{n} {:.1} MiB", peak_rss_mib()?);
    Ok(())
}

/// The paper library plus `floc_9_fixed`, a flocking class beyond the shipped r_perc range.
pub fn with_upload(paper: &Library) -> Library {
    let mut lib = paper.clone();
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
    lib
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// Times `n` single queries (cycling through `queries`) and returns (p50, p99) in µs.
fn latency(model: &GraphModel, queries: &[Query], n: usize) -> (f64, f64) {
    let cfg = DecisionConfig::default();
    for q in queries.iter().cycle().take(n.min(200)) {
        std::hint::black_box(model.query(q, &cfg).expect("valid query"));
    }
    let mut t: Vec<f64> = queries
        .iter()
        .cycle()
        .take(n)
        .map(|q| {
            let start = Instant::now();
            std::hint::black_box(model.query(q, &cfg).expect("valid query"));
            start.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    t.sort_by(f64::total_cmp);
    (percentile(&t, 0.5), percentile(&t, 0.99))
}

/// The paper's worked queries and whether a model answers each as expected.
fn paper_cases(model: &GraphModel, paths: &Paths) -> anyhow::Result<(Vec<Query>, usize)> {
    let cases = crate::graph::paper::load(Path::new(&paths.library))?;
    let mut passed = 0;
    for case in &cases {
        let r = model.query(&case.query(), &DecisionConfig::default())?;
        passed += usize::from(case.check(&r).is_ok());
    }
    Ok((cases.iter().map(|c| c.query()).collect(), passed))
}

pub fn run(args: GraphBenchArgs) -> anyhow::Result<()> {
    if let Some(n) = args.scale_child {
        return scale_child(&args.paths, n, args.scale_iterations);
    }
    if args.peer.is_some() {
        peer::check_python(&args.peer_python)?;
    }
    let library = Library::load(&args.paths.library)?;
    let protocol = args.loss.map(TrainProtocol::with_loss).unwrap_or_default();
    let stored = if args.reuse_model {
        Registry::open(&args.paths)?.active_model(&library)
    } else {
        None
    };
    let mut own_step = None;
    let model = match stored {
        Some(model) => model,
        None => {
            let start = Instant::now();
            let model = train(&library, &protocol, &mut |_| {})?;
            let train_s = start.elapsed().as_secs_f64();
            let stats = &model.meta().stats;
            println!("graph_train_seconds {train_s:.2} s");
            println!("graph_train_iterations {} iterations", stats.iterations_run);
            println!("graph_train_steps {} steps", stats.steps);
            println!("graph_step_ms {:.2} ms", stats.mean_step_ms);
            println!(
                "graph_distinct_entities_per_step {:.0} entities",
                stats.mean_distinct_entities
            );
            own_step = Some(OwnStep {
                step_ms: stats.mean_step_ms,
                distinct_entities: stats.mean_distinct_entities,
            });
            model
        }
    };
    let quality = model.quality();
    println!(
        "graph_quality_centres_first {} of {}",
        quality.centres_first, quality.skills
    );
    println!(
        "graph_quality_min_centre_score {:.4} score",
        quality.min_centre_score
    );
    // The stored quality counts 24 points per skill; the figure uses 64 fresh ones per skill.
    let wide = model.measure_quality_with(64);
    println!(
        "graph_in_class_select_fraction {:.4} fraction ({} of {} points)",
        wide.in_class_select_fraction(),
        wide.in_class_selected,
        wide.in_class_points
    );
    println!(
        "graph_in_class_misses_off_shared_faces {} points (misses other than a point within {} % of a class width of a face its class shares, answered by the neighbour across it)",
        misses_off_shared_faces(&model),
        crate::graph::quality::SHARED_FACE_BAND * 100.0
    );
    let switches = face_switch_offsets(&model);
    println!(
        "graph_face_switch_offset_p50 {:.3} % (of a class width, between the face two classes share and where the answer turns from one skill to the other; {} points on {} faces)",
        100.0 * switches.p50,
        switches.points,
        switches.faces
    );
    println!(
        "graph_face_switch_offset_max {:.3} % ({} switches farther than {} %, {} with a third skill first)",
        100.0 * switches.max,
        switches.beyond_bound,
        crate::graph::quality::FACE_SWITCH_BOUND * 100.0,
        switches.other_first
    );
    let (paper, passed) = paper_cases(&model, &args.paths)?;
    println!("graph_paper_cases_passed {passed} of {}", paper.len());
    println!(
        "query_encoder_rounding_max_score_error {:.2e} score",
        rounding_error(&model)
    );

    let upload = with_upload(&library);
    let start = Instant::now();
    let warm = train_warm(&upload, &protocol.warm(), &model, &mut |_| {})?;
    println!(
        "graph_warm_retrain_seconds {:.2} s",
        start.elapsed().as_secs_f64()
    );
    println!(
        "graph_warm_retrain_in_class_select_fraction {:.4} fraction",
        warm.quality().in_class_select_fraction()
    );

    for &n in &args.scale_skills {
        let out = std::process::Command::new(std::env::current_exe()?)
            .args(["bench", "graph", "--library"])
            .arg(&args.paths.library)
            .arg("--scale-iterations")
            .arg(args.scale_iterations.to_string())
            .arg("--scale-child")
            .arg(n.to_string())
            .output()?;
        if !out.status.success() {
            anyhow::bail!(
                "scale run at {n} skills failed: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        print!("{}", String::from_utf8_lossy(&out.stdout));
    }

    let (p50, p99) = latency(&model, &paper, args.queries);
    let query_p50_32 = p50;
    println!("query_us_p50_32 {p50:.1} us");
    println!("query_us_p99_32 {p99:.1} us");
    let mut n = 1_000;
    while n <= args.max_skills {
        let big = model.with_synthetic_skills(n, 7);
        let queries = (args.queries * 1_000 / n).clamp(50, args.queries);
        let (p50, p99) = latency(&big, &paper, queries);
        println!("query_us_p50_{n} {p50:.1} us");
        println!("query_us_p99_{n} {p99:.1} us");
        if big.is_screened() {
            // The baseline in the same run: the full-precision pass over every skill.
            let full = big.unscreened();
            let (f50, f99) = latency(&full, &paper, queries);
            println!("query_us_p50_{n}_full_pass {f50:.1} us");
            println!("query_us_p99_{n}_full_pass {f99:.1} us");
            println!("query_screen_speedup_{n} {:.2} ratio", f50 / p50);
        }
        n *= 10;
    }
    let batch: Vec<Query> = paper.iter().cycle().take(1_000).cloned().collect();
    let dcfg = DecisionConfig::default();
    std::hint::black_box(model.query_batch(&batch, &dcfg));
    let rounds = 20;
    let start = Instant::now();
    for _ in 0..rounds {
        std::hint::black_box(model.query_batch(&batch, &dcfg));
    }
    let per_s = (rounds * batch.len()) as f64 / start.elapsed().as_secs_f64();
    println!("batch_query_per_s {per_s:.0} queries/s");

    if let Some(Peer::Torch) = args.peer {
        let own = match own_step {
            Some(own) => own,
            None => {
                // `--reuse-model` skipped the cold run: time our step on a short one.
                let cfg = TrainProtocol {
                    iterations: PEER_STEP_ITERATIONS,
                    early_stop: None,
                    ..protocol.clone()
                };
                let short = train(&library, &cfg, &mut |_| {})?;
                let stats = &short.meta().stats;
                println!("graph_step_ms_short_run {:.2} ms", stats.mean_step_ms);
                OwnStep {
                    step_ms: stats.mean_step_ms,
                    distinct_entities: stats.mean_distinct_entities,
                }
            }
        };
        let lines = run_torch_peer(&args, &library, &protocol, &model, &own)?;
        let step = peer::figure(&lines, "torch_graph_step_ms")?;
        let query = peer::figure(&lines, "torch_query_us_p50")?;
        println!("graph_step_ratio_vs_torch {:.2} x", step / own.step_ms);
        println!("query_ratio_vs_torch {:.2} x", query / query_p50_32);
    }
    Ok(())
}

/// Runs the torch peer on our shapes, prints its lines and returns them.
fn run_torch_peer(
    args: &GraphBenchArgs,
    library: &Library,
    protocol: &TrainProtocol,
    model: &GraphModel,
    own: &OwnStep,
) -> anyhow::Result<Vec<PeerLine>> {
    use crate::graph::encoder::Activation;
    if protocol.encoder.activation != Activation::Tanh {
        anyhow::bail!("the torch peer implements tanh encoders only");
    }
    // Our steps encode `distinct_entities` env and task rows together; the peer splits them evenly.
    let entities = own.distinct_entities.round().max(2.0) as usize;
    let env_rows = entities / 2;
    let hidden: Vec<String> = protocol
        .encoder
        .hidden
        .iter()
        .map(usize::to_string)
        .collect();
    let threads = std::thread::available_parallelism().map_or(1, usize::from);
    let shapes = [
        ("--n-skills", model.n_skills()),
        ("--batch", protocol.batch),
        ("--env-rows", env_rows),
        ("--task-rows", entities - env_rows),
        ("--env-dim", library.schema.environment.len()),
        ("--task-dim", library.schema.task_layout().input_dim()),
        ("--dim", protocol.encoder.dim),
        ("--queries", args.queries),
        ("--threads", threads),
    ];
    let mut peer_args = vec!["--hidden".to_string(), hidden.join(",")];
    for (flag, value) in shapes {
        peer_args.extend([flag.to_string(), value.to_string()]);
    }
    peer::run(&args.peer_python, TORCH_PEER, &peer_args)
}

/// The largest difference between a score of the half-precision inference encoders and of the
/// trained f32 weights, over 16 in-class points per skill (S, S_e and S_t of every skill).
fn rounding_error(model: &GraphModel) -> f32 {
    crate::graph::quality::in_class_points(model.skills(), 16, 5)
        .iter()
        .map(|p| {
            let half = model.score_raw(&p.env, p.family, &p.task);
            half.max_difference(&model.score_raw_exact(&p.env, p.family, &p.task))
        })
        .fold(0.0, f32::max)
}

struct SwitchOffsets {
    faces: usize,
    points: usize,
    p50: f64,
    max: f64,
    beyond_bound: usize,
    other_first: usize,
}

/// Where the answer switches across the shared faces (32 seeded points per face): the median and
/// largest distance from the face in class widths (a face without a switch within
/// `SWITCH_SEARCH` counts as infinitely far).
fn face_switch_offsets(model: &GraphModel) -> SwitchOffsets {
    use crate::graph::quality::FACE_SWITCH_BOUND;
    let switches = model.face_switches(32, 3);
    let mut abs: Vec<f64> = switches
        .iter()
        .map(|s| s.offset.map_or(f64::INFINITY, f64::abs))
        .collect();
    abs.sort_by(f64::total_cmp);
    SwitchOffsets {
        faces: crate::graph::quality::shared_faces(model.skills()).len(),
        points: abs.len(),
        p50: abs.get(abs.len() / 2).copied().unwrap_or(0.0),
        max: abs.last().copied().unwrap_or(0.0),
        beyond_bound: abs.iter().filter(|&&x| x > FACE_SWITCH_BOUND).count(),
        other_first: switches.iter().filter(|s| s.other_first).count(),
    }
}

/// The points of `graph_in_class_select_fraction` (64 per skill) that are not selected with their
/// skill, other than those within `SHARED_FACE_BAND` of a face their class shares whose neighbour
/// across it ranks first.
fn misses_off_shared_faces(model: &GraphModel) -> usize {
    use crate::graph::quality::{in_class_points, QUALITY_SEED, SHARED_FACE_BAND};
    in_class_points(model.skills(), 64, QUALITY_SEED)
        .iter()
        .filter(|p| {
            let r = model.score_raw(&p.env, p.family, &p.task);
            let best = (0..r.total.len())
                .max_by(|&a, &b| r.total[a].total_cmp(&r.total[b]).then(b.cmp(&a)))
                .unwrap_or(0);
            let selected = p.accept.contains(&best)
                && r.total[best] as f64 > crate::graph::decision::DEFAULT_ALPHA_HIGH;
            !selected
                && !p
                    .neighbours_within(model.skills(), SHARED_FACE_BAND)
                    .contains(&best)
        })
        .count()
}
