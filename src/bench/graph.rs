//! `skillgraph bench graph`: training time and quality for the default protocol, step time,
//! query latency at 32 to 100 000 skills, and batch throughput.

use std::time::Instant;

use crate::cli::graph::{paper_queries_path, Paths};
use crate::graph::decision::DecisionKind;
use crate::graph::train::train;
use crate::graph::{DecisionConfig, GraphModel, Library, Query, TrainConfig};

/// Reference figures measured on this machine class (issue: authors' PyTorch reference, 2 threads).
const REF_STEP_MS: f64 = 250.0;
const REF_TRAIN_SECONDS: f64 = 22.0 * 60.0 + 30.0;
const REF_QUERY_US_P50: f64 = 350.0;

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
    let text = std::fs::read_to_string(paper_queries_path(paths))?;
    let cases: serde_json::Value = serde_json::from_str(&text)?;
    let mut queries = Vec::new();
    let mut passed = 0;
    for case in cases["cases"].as_array().into_iter().flatten() {
        let nums = |k: &str| -> Vec<f64> {
            case[k]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(|v| v.as_f64())
                .collect()
        };
        let q = Query::vectors(
            &nums("environment"),
            case["family"].as_str().unwrap_or(""),
            &nums("task"),
        );
        let r = model.query(&q, &DecisionConfig::default())?;
        let e = &case["expect"];
        let kind = serde_json::to_value(r.decision.kind)?;
        let mut ok = kind == e["decision"];
        if let Some(top) = e.get("top").and_then(|v| v.as_str()) {
            ok &= r.ranking[0].skill == top;
        }
        if let Some(base) = e.get("base").and_then(|v| v.as_str()) {
            ok &= r.decision.base == base;
        }
        if let Some(members) = e.get("members_exactly").and_then(|v| v.as_array()) {
            let mut want: Vec<&str> = members.iter().filter_map(|v| v.as_str()).collect();
            let mut got: Vec<&str> = r.decision.skills.iter().map(|m| m.skill.as_str()).collect();
            want.sort();
            got.sort();
            ok &= r.decision.kind == DecisionKind::Blend && want == got;
        }
        passed += usize::from(ok);
        queries.push(q);
    }
    Ok((queries, passed))
}

pub fn run(args: GraphBenchArgs) -> anyhow::Result<()> {
    let library = Library::load(&args.paths.library)?;
    let stored = if args.reuse_model {
        crate::cli::graph::find_model(&args.paths, &library)?
    } else {
        None
    };
    let model = match stored {
        Some(model) => model,
        None => {
            let start = Instant::now();
            let model = train(&library, &TrainConfig::default(), &mut |_| {})?;
            let train_s = start.elapsed().as_secs_f64();
            let stats = &model.meta().stats;
            println!("graph_train_seconds {train_s:.2} s");
            println!("graph_train_iterations {} iterations", stats.iterations_run);
            println!("graph_train_steps {} steps", stats.steps);
            println!("graph_step_ms {:.2} ms", stats.mean_step_ms);
            println!(
                "graph_step_speedup_vs_reference {:.1} x",
                REF_STEP_MS / stats.mean_step_ms
            );
            println!(
                "graph_train_speedup_vs_reference {:.1} x",
                REF_TRAIN_SECONDS / train_s
            );
            println!(
                "graph_distinct_entities_per_step {:.0} entities",
                stats.mean_distinct_entities
            );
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
    let (paper, passed) = paper_cases(&model, &args.paths)?;
    println!("graph_paper_cases_passed {passed} of {}", paper.len());

    let (p50, p99) = latency(&model, &paper, args.queries);
    println!("query_us_p50 {p50:.1} us");
    println!("query_us_p99 {p99:.1} us");
    println!("query_speedup_vs_reference {:.1} x", REF_QUERY_US_P50 / p50);
    let mut n = 1_000;
    while n <= args.max_skills {
        let big = model.with_synthetic_skills(n, 7);
        let (p50, p99) = latency(
            &big,
            &paper,
            (args.queries * 1_000 / n).clamp(50, args.queries),
        );
        println!("query_us_p50_{n}_skills {p50:.1} us");
        println!("query_us_p99_{n}_skills {p99:.1} us");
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
    Ok(())
}
