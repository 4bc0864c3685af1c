//! The paper's Table III (§V-C): ρ_succ of high-level MAPPO for `dim` available skills and five
//! test cases, beside the skill graph answering the same decisions in-process, under one decision
//! protocol (`marl::hrl`), plus the drift axis. How it is built and what it measured: docs/hrl.md.

mod decider;
mod drift;
mod skills;
mod table;

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde_json::json;
use skillgraph_graph::{GraphModel, Library};
use skillgraph_marl::hrl::log::TEAMS;
use skillgraph_marl::hrl::{
    self, available, run_protocol, Available, Decider, HighLevelSpec, MappoDecider, ProtocolRun,
};
use skillgraph_marl::mappo::Mappo;
use skillgraph_marl::policy::Policy;
use skillgraph_marl::MarlError;
use skillgraph_sim::metrics::mean_std;
use skillgraph_sim::scenario::{Case, ScenarioConfig};

pub use decider::GraphDecider;
pub use drift::{Drift, Expected};
pub use skills::{
    load_policies, stage_skills, with_low_level, LowLevel, MAPPO_LOW_LEVEL_DIR, SURVIVORS_FILE,
    SURVIVORS_SKILL,
};
pub use table::{
    paper_cell, stats, ByCase, ByNoise, Table3, PAPER_MAPPO_DIM12_INIT_NUM_09,
    PAPER_MAPPO_DIM2_BASE, PAPER_SKILL_GRAPH,
};

use crate::InputError;

/// What a Table III run needs, checked: the grid, the protocol and where results go.
#[derive(Clone, Debug)]
pub struct Options {
    /// Numbers of available skills, each at least 2.
    pub dims: Vec<usize>,
    pub cases: Vec<Case>,
    /// Test runs per cell (scenario seeds 0, 1, …).
    pub seeds: u32,
    /// High-level training seeds per dim.
    pub train_seeds: u32,
    /// The high level's training and its protocol (decision interval, velocity input).
    pub spec: HighLevelSpec,
    /// Noise levels of the noise axis (base case), fractions in [0, 1).
    pub noise: Vec<f64>,
    /// Robots per group before the case's factor.
    pub agents: usize,
    pub stage3_steps: u32,
    pub low_level: LowLevel,
    /// Results, and the trained high-level policies kept for reuse.
    pub out: PathBuf,
    /// Train again even when a kept policy matches.
    pub retrain: bool,
}

/// The actors of both schemes: the skill graph acts with the library's skills, Scheme 2 with
/// its own low level.
pub struct Actors {
    pub library: HashMap<String, Policy>,
    pub high_level: HashMap<String, Policy>,
}

/// One trained (or loaded) pair of high-level policies (teams A, B).
struct Trained {
    learners: [Mappo; 2],
    train_s: f64,
    /// Mean decisions per training episode of each team.
    decisions: [f64; 2],
    now: bool,
}

fn case_config(options: &Options, case: Case) -> ScenarioConfig {
    let mut cfg = ScenarioConfig::for_case(case, options.agents);
    cfg.limits[2] = options.stage3_steps;
    cfg
}

fn noise_seed(seed: u64, level: f64) -> u64 {
    seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ (level * 1e6) as u64
}

/// Runs `seeds` protocol runs of `cfg` in parallel, a fresh decider per run.
fn runs<D: Decider>(
    cfg: &ScenarioConfig,
    options: &Options,
    policies: &HashMap<String, Policy>,
    make: impl Fn(u64) -> D + Sync,
) -> Result<Vec<ProtocolRun>, MarlError> {
    let (interval, velocity) = (options.spec.interval, options.spec.velocity);
    (0..u64::from(options.seeds))
        .into_par_iter()
        .map(|seed| {
            let mut d = make(seed);
            run_protocol(cfg, seed, interval, velocity, &mut d, policies)
        })
        .collect()
}

/// The skill graph per case and per noise level: the same for every dim (it answers from the
/// whole library).
fn skill_graph_runs(
    options: &Options,
    model: &GraphModel,
    drift: &Drift,
    policies: &HashMap<String, Policy>,
) -> Result<(ByCase, ByNoise), MarlError> {
    let mut graph = ByCase::new();
    for &case in &options.cases {
        let r = runs(&case_config(options, case), options, policies, |s| {
            GraphDecider {
                model,
                drift,
                noise: 0.0,
                rng: ChaCha8Rng::seed_from_u64(s),
            }
        })?;
        graph.insert(case.name(), r);
    }
    let mut graph_noise = ByNoise::new();
    for &level in &options.noise {
        let r = runs(&case_config(options, Case::Base), options, policies, |s| {
            GraphDecider {
                model,
                drift,
                noise: level,
                rng: ChaCha8Rng::seed_from_u64(noise_seed(s, level)),
            }
        })?;
        graph_noise.push((level, r));
    }
    Ok((graph, graph_noise))
}

/// High-level MAPPO (both teams) for one available set and training seed: the policies kept at
/// `high-dim<d>-seed<s>-{A,B}.safetensors` when they were trained for the same set, spec and low
/// level, else trained now on the base case (the per-update log written beside them).
fn train_or_load(
    options: &Options,
    dim: usize,
    set: &Available,
    seed: u64,
    policies: &HashMap<String, Policy>,
) -> anyhow::Result<Trained> {
    let (out, spec, low_level) = (&options.out, &options.spec, options.low_level.name());
    let stem = out.join(format!("high-dim{dim}-seed{seed}"));
    let paths = TEAMS.map(|t| out.join(format!("high-dim{dim}-seed{seed}-{t}.safetensors")));
    if !options.retrain {
        if let (Ok((a, meta)), Ok((b, _))) = (Mappo::load(&paths[0]), Mappo::load(&paths[1])) {
            if meta["available"] == json!(set)
                && meta["spec"] == json!(spec)
                && meta["low_level"] == json!(low_level)
            {
                let decisions = serde_json::from_value(meta["decisions_per_episode"].clone())
                    .unwrap_or([0.0; 2]);
                return Ok(Trained {
                    learners: [a, b],
                    train_s: meta["train_seconds"].as_f64().unwrap_or(0.0),
                    decisions,
                    now: false,
                });
            }
        }
    }
    let hl = hrl::train_high_level(
        spec,
        &case_config(options, Case::Base),
        set,
        policies,
        seed,
        |_| {},
    )?;
    let meta = json!({
        "available": set, "spec": spec, "seed": seed, "train_seconds": hl.train_s,
        "low_level": low_level, "decisions_per_episode": hl.decisions_per_episode,
    });
    for (learner, path) in hl.learners.iter().zip(&paths) {
        learner.save(path, &meta)?;
    }
    hl.log.write_csv(&stem.with_extension("updates.csv"))?;
    hl.log.plot(
        &stem,
        &format!("high-level MAPPO, dim {dim}, training seed {seed}"),
    )?;
    Ok(Trained {
        learners: hl.learners,
        train_s: hl.train_s,
        decisions: hl.decisions_per_episode,
        now: true,
    })
}

/// HRL-MAPPO's runs per dim, per case and per noise level: all (train seed × test run) runs of
/// the policies trained for that dim.
fn mappo_runs(
    options: &Options,
    sets: &[Available],
    trained: &[(usize, &[Mappo; 2])],
    policies: &HashMap<String, Policy>,
) -> Result<(Vec<ByCase>, Vec<ByNoise>), MarlError> {
    let mut mappo = Vec::new();
    let mut mappo_noise = Vec::new();
    for (i, set) in sets.iter().enumerate() {
        let mut per_case = ByCase::new();
        let mut per_noise: ByNoise = options.noise.iter().map(|&l| (l, Vec::new())).collect();
        for (_, [a, b]) in trained.iter().filter(|(j, _)| *j == i) {
            for &case in &options.cases {
                let r = runs(&case_config(options, case), options, policies, |s| {
                    MappoDecider::new([a, b], set, 0.0, s, false)
                })?;
                per_case.entry(case.name()).or_default().extend(r);
            }
            for (level, acc) in per_noise.iter_mut() {
                let l = *level;
                let r = runs(&case_config(options, Case::Base), options, policies, |s| {
                    MappoDecider::new([a, b], set, l, noise_seed(s, l), false)
                })?;
                acc.extend(r);
            }
        }
        mappo.push(per_case);
        mappo_noise.push(per_noise);
    }
    Ok((mappo, mappo_noise))
}

/// Every library skill with weights, by name: the skills a high level may be offered.
fn skill_names(library: &Library) -> Vec<String> {
    library
        .skills
        .iter()
        .filter(|s| s.weights.is_some())
        .map(|s| s.name.clone())
        .collect()
}

/// Runs Table III: the skill graph, then high-level MAPPO per dim and training seed (trained or
/// loaded), then its evaluation; prints the tables and one line per figure to `out` and writes
/// `rho_succ.png`, `results.json` and `table.md` to `options.out`.
pub fn run(
    options: &Options,
    model: &GraphModel,
    library: &Library,
    actors: &Actors,
    out: &mut dyn Write,
) -> anyhow::Result<Table3> {
    let started = Instant::now();
    let stages = stage_skills();
    for name in [&stages.flocking, &stages.fight] {
        if !actors.library.contains_key(name) {
            return Err(
                InputError::new(format!("--library: skill `{name}` has no weights")).into(),
            );
        }
    }
    let dir: &Path = &options.out;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let (seeds, interval, spec) = (options.seeds, options.spec.interval, &options.spec);
    writeln!(
        out,
        "protocol: decision every {interval} steps (both teams in stage 1); {seeds} test runs per \
         cell (seeds 0..{}); {} high-level training seeds × {} episodes per dim; stage limits \
         {:?}; HRL-MAPPO's low level: {}",
        seeds - 1,
        options.train_seeds,
        spec.config.episodes,
        case_config(options, Case::Base).limits,
        options.low_level.name()
    )?;
    writeln!(
        out,
        "high-level training: one policy per team, a decision every {} step(s), buffer {} rows per \
         team, first update at {} rows, each update {} batches of {} rows",
        spec.train_interval, spec.buffer, spec.gate, spec.config.ppo_epochs, spec.config.batch_size
    )?;

    let drift = Drift::new(library).map_err(|e| InputError::new(format!("--library: {e}")))?;
    let t0 = Instant::now();
    let (graph, graph_noise) = skill_graph_runs(options, model, &drift, &actors.library)?;
    let graph_s = t0.elapsed().as_secs_f64();

    let t1 = Instant::now();
    let names = skill_names(library);
    let sets: Vec<Available> = options
        .dims
        .iter()
        .map(|&d| available(d, &stages, &names))
        .collect::<Result<_, _>>()
        .map_err(|e| InputError::new(format!("--dims: {e}")))?;
    let jobs: Vec<(usize, u64)> = (0..options.dims.len())
        .flat_map(|i| (0..u64::from(options.train_seeds)).map(move |s| (i, s)))
        .collect();
    let trained: Vec<Trained> = jobs
        .par_iter()
        .map(|&(i, s)| train_or_load(options, options.dims[i], &sets[i], s, &actors.high_level))
        .collect::<anyhow::Result<_>>()?;
    let train_s = t1.elapsed().as_secs_f64();

    let t2 = Instant::now();
    let learners: Vec<(usize, &[Mappo; 2])> = jobs
        .iter()
        .zip(&trained)
        .map(|(&(i, _), t)| (i, &t.learners))
        .collect();
    let (mappo, mappo_noise) = mappo_runs(options, &sets, &learners, &actors.high_level)?;
    let eval_s = t2.elapsed().as_secs_f64();

    let results = Table3 {
        dims: options.dims.clone(),
        cases: options.cases.clone(),
        noise: options.noise.clone(),
        graph,
        graph_noise,
        mappo,
        mappo_noise,
    };
    let table = results.table();
    let noise_table = results.noise_table();
    writeln!(out, "Table III: rho_succ in % (mean (std) over {} train seeds x {seeds} runs for MAPPO, {seeds} runs for the skill graph)", options.train_seeds)?;
    write!(out, "{table}")?;
    if !noise_table.is_empty() {
        writeln!(out, "Noise axis (base case): rho_succ in %")?;
        write!(out, "{noise_table}")?;
    }
    results.write_lines(out)?;
    let trained_now = trained.iter().filter(|t| t.now).count();
    let train_each: Vec<f64> = trained.iter().map(|t| t.train_s).collect();
    let (tm, _) = mean_std(&train_each);
    writeln!(
        out,
        "high_level_train_seconds_mean {tm:.1} s ({trained_now} trained now, {} loaded)",
        trained.len() - trained_now
    )?;
    for (team, name) in TEAMS.iter().enumerate() {
        let per: Vec<f64> = trained.iter().map(|t| t.decisions[team]).collect();
        let (m, s) = mean_std(&per);
        writeln!(
            out,
            "high_level_train_decisions_per_episode team={name} mean={m:.1} std={s:.1} interval={}",
            spec.train_interval
        )?;
    }
    writeln!(out, "wall_skill_graph {graph_s:.1} s")?;
    writeln!(out, "wall_mappo_train {train_s:.1} s")?;
    writeln!(out, "wall_mappo_eval {eval_s:.1} s")?;

    let png = dir.join("rho_succ.png");
    results.plot(&png)?;
    let (mappo_json, graph_json) = results.json();
    let summary = json!({
        "dims": options.dims, "cases": options.cases.iter().map(|c| c.name()).collect::<Vec<_>>(),
        "seeds": seeds, "train_seeds": options.train_seeds, "interval": interval, "spec": spec,
        "available": sets,
        "mappo": mappo_json,
        "skill_graph": graph_json,
        "wall_seconds": {"skill_graph": graph_s, "mappo_train": train_s, "mappo_eval": eval_s, "total": started.elapsed().as_secs_f64()},
    });
    std::fs::write(
        dir.join("results.json"),
        serde_json::to_string_pretty(&summary)? + "\n",
    )?;
    std::fs::write(dir.join("table.md"), format!("{table}\n{noise_table}"))?;
    writeln!(out, "wrote {}", png.display())?;
    writeln!(out, "wall_total {:.1} s", started.elapsed().as_secs_f64())?;
    Ok(results)
}
