//! `skillgraph experiment rho-succ`: the paper's Table III (§V-C) — ρ_succ of high-level MAPPO
//! for `dim` available skills and five test cases, beside the skill graph answering the same
//! decisions in-process, under one decision protocol (`marl::hrl`), plus the noise axis.
//! How it is built and what it measured: docs/hrl.md.

use std::collections::{BTreeMap, HashMap};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde_json::json;
use skillgraph_plot::{line_chart, Series};

use crate::cli::graph::{model_for, Paths};
use crate::cli::scenario::EXPECTED;
use crate::cli::InputError;
use crate::graph::{DecisionConfig, DecisionKind, GraphModel, Library, Query};
use crate::marl::hrl::{
    self, available, perturb, run_protocol, Available, Choice, Decider, DecisionPoint,
    HighLevelSpec, MappoDecider, ProtocolRun, StageSkills, DECISION_INTERVAL,
};
use crate::marl::mappo::Mappo;
use crate::marl::policy::Policy;
use crate::marl::MarlError;
use crate::sim::metrics::mean_std;
use crate::sim::scenario::{Case, ScenarioConfig, Stage, STAGE_LIMITS};

/// The stage-3 (d_ref 0.6) skill's name in the protocol.
pub const SURVIVORS_SKILL: &str = "floc_d06_fixed";
/// Its default file, relative to the library directory.
pub const SURVIVORS_FILE: &str = "hrl/floc_d06_fixed.safetensors";

/// Where the MAPPO low-level skills of Scheme 2 lie, relative to the library directory: one file
/// per stage skill, named after the library skill it stands in for (docs/hrl.md).
pub const MAPPO_LOW_LEVEL_DIR: &str = "hrl/mappo";

/// The low level of Scheme 2 (HRL-MAPPO): its own MAPPO skills, or the local-MADDPG skills the skill
/// graph routes to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum LowLevel {
    Mappo,
    Maddpg,
}

/// The paper's Table III cells this project could read (percent): the range's two ends.
pub fn paper_cell(dim: usize, case: Case) -> Option<f64> {
    match (dim, case) {
        (2, Case::Base) => Some(95.2),
        (12, Case::InitNum09) => Some(86.8),
        _ => None,
    }
}

#[derive(Debug, clap::Args)]
pub struct RhoSuccArgs {
    /// Numbers of available skills, comma-separated.
    #[arg(long, default_value = "2,4,6,8,10,12")]
    pub dims: String,
    /// `all` or a comma-separated list of base, init-num-1.1, init-num-0.9, leader-v-1.4, leader-v-0.6.
    #[arg(long, default_value = "all")]
    pub cases: String,
    /// Test runs per cell (scenario seeds 0, 1, …).
    #[arg(long, default_value_t = 20)]
    pub seeds: u32,
    /// High-level training seeds per dim (each trains its own policy; the std covers them).
    #[arg(long, default_value_t = 2)]
    pub train_seeds: u32,
    /// High-level training episodes (§8.10: 200).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Steps between decisions, both schemes.
    #[arg(long, default_value_t = DECISION_INTERVAL)]
    pub interval: u32,
    /// Noise levels of the noise axis (base case), comma-separated fractions; empty: none.
    #[arg(long, default_value = "0.02,0.05,0.1")]
    pub noise: String,
    /// Robots per group before the case's factor.
    #[arg(long, default_value_t = 50)]
    pub agents: usize,
    /// Stage 3 length, steps (stages 1 and 2 keep the scenario's limits, 600 / 1500).
    #[arg(long, default_value_t = STAGE_LIMITS[2])]
    pub stage3_steps: u32,
    /// Add the relative mean velocity to the high-level observation (§8.10 option).
    #[arg(long)]
    pub velocity: bool,
    #[command(flatten)]
    pub paths: Paths,
    /// A graph model file (default: the newest model of the library in `<data>/models`, trained
    /// if there is none).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// The stage-3 (d_ref 0.6) skill for MAPPO (default `<library>/hrl/floc_d06_fixed.safetensors`).
    #[arg(long)]
    pub survivors_skill: Option<PathBuf>,
    /// Scheme 2's low-level skills: `mappo` (its own, `<library>/hrl/mappo/`, trained with
    /// `skill train --algo mappo`, docs/hrl.md) or `maddpg` (the local-MADDPG skills the skill
    /// graph uses). The skill graph always acts with the library's skills.
    #[arg(long, value_enum, default_value = "mappo")]
    pub low_level: LowLevel,
    /// Output directory (default `<data>/experiments/rho-succ`); trained policies are kept there
    /// and reused unless --retrain.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long)]
    pub retrain: bool,
}

fn parse_list<T: std::str::FromStr>(text: &str, flag: &str) -> Result<Vec<T>, InputError> {
    text.split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse()
                .map_err(|_| InputError::new(format!("{flag}: `{s}` is not a valid value")))
        })
        .collect()
}

/// The skill graph as a decider: one in-process query per decision (the stage's environment and
/// task, continuous features perturbed by the noise level), acting on its decision.
pub struct GraphDecider<'a> {
    pub model: &'a GraphModel,
    pub noise: f64,
    pub rng: ChaCha8Rng,
}

/// A skill-graph decision succeeds when it selects or blends exactly the stage's expected set
/// (stage 3: the blend of `floc_3_fixed` and `floc_4_fixed`); a refine never does.
pub fn graph_success(stage: Stage, kind: DecisionKind, skills: &[(String, f32)]) -> bool {
    let mut used: Vec<&str> = skills.iter().map(|(s, _)| s.as_str()).collect();
    used.sort_unstable();
    used.dedup();
    let mut expected = EXPECTED[stage.number() - 1].to_vec();
    expected.sort_unstable();
    kind != DecisionKind::Refine && used == expected
}

impl Decider for GraphDecider<'_> {
    fn decide(&mut self, point: &DecisionPoint<'_>) -> Result<Choice, MarlError> {
        // Boundary (feature 0) is categorical; the arena side and every task feature are continuous.
        let mut env: Vec<f32> = point.environment.iter().map(|&x| x as f32).collect();
        let mut side = [env[1]];
        perturb(&mut side, self.noise, &mut self.rng);
        env[1] = side[0];
        let mut task: Vec<f32> = point.query.task.iter().map(|&x| x as f32).collect();
        perturb(&mut task, self.noise, &mut self.rng);
        let env: Vec<f64> = env.iter().map(|&x| f64::from(x)).collect();
        let task: Vec<f64> = task.iter().map(|&x| f64::from(x)).collect();
        let q = Query::vectors(&env, point.query.family.name(), &task);
        let result = self
            .model
            .query(&q, &DecisionConfig::default())
            .map_err(|e| MarlError::Config(format!("skill-graph query {q:?}: {e}")))?;
        let skills: Vec<(String, f32)> = result
            .decision
            .skills
            .iter()
            .map(|m| (m.skill.clone(), m.weight as f32))
            .collect();
        Ok(Choice {
            success: graph_success(point.stage, result.decision.kind, &skills),
            skills,
        })
    }
}

/// Every library skill with weights, plus the stage-3 skill, as actors.
pub fn load_policies(
    library: &Library,
    dir: &Path,
    survivors: &Path,
) -> anyhow::Result<HashMap<String, Policy>> {
    let mut policies = HashMap::new();
    for entry in &library.skills {
        if let Some(w) = &entry.weights {
            let path = dir.join(w);
            let bytes =
                std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
            let policy = Policy::from_safetensors(&bytes)
                .with_context(|| format!("reading {}", path.display()))?;
            policies.insert(entry.name.clone(), policy);
        }
    }
    let bytes = std::fs::read(survivors).map_err(|e| {
        InputError::new(format!(
            "--survivors-skill: cannot read {}: {e} (train it: docs/hrl.md)",
            survivors.display()
        ))
    })?;
    let policy = Policy::from_safetensors(&bytes)
        .map_err(|e| InputError::new(format!("--survivors-skill: {e}")))?;
    policies.insert(SURVIVORS_SKILL.to_string(), policy);
    Ok(policies)
}

/// `policies` with each stage skill that has a file in `dir` (`<name>.safetensors`) replaced by it:
/// Scheme 2's own MAPPO low level; every stage skill must have one.
pub fn with_low_level(
    policies: &HashMap<String, Policy>,
    dir: &Path,
    stages: &StageSkills,
) -> anyhow::Result<HashMap<String, Policy>> {
    let mut out = policies.clone();
    for name in [&stages.flocking, &stages.fight, &stages.survivors] {
        let path = dir.join(format!("{name}.safetensors"));
        let bytes = std::fs::read(&path).map_err(|e| {
            InputError::new(format!(
                "--low-level mappo: cannot read {}: {e} (docs/hrl.md trains it)",
                path.display()
            ))
        })?;
        let policy = Policy::from_safetensors(&bytes)
            .map_err(|e| InputError::new(format!("--low-level mappo: {}: {e}", path.display())))?;
        out.insert(name.clone(), policy);
    }
    Ok(out)
}

/// The stage skills' names (the library's local-MADDPG skills, or Scheme 2's MAPPO skills standing
/// in for them; docs/hrl.md).
pub fn stage_skills() -> StageSkills {
    StageSkills {
        flocking: EXPECTED[0][0].to_string(),
        fight: EXPECTED[1][0].to_string(),
        survivors: SURVIVORS_SKILL.to_string(),
    }
}

/// Mean and population std of per-run ρ_succ.
fn stats(runs: &[ProtocolRun]) -> (f64, f64) {
    mean_std(&runs.iter().map(ProtocolRun::rho_succ).collect::<Vec<_>>())
}

/// Per stage (1–3): mean ± std of its steps over the runs that reached it.
fn stage_lengths(runs: &[ProtocolRun]) -> Vec<(usize, f64, f64, usize)> {
    Stage::ALL
        .iter()
        .map(|stage| {
            let steps: Vec<f64> = runs
                .iter()
                .filter_map(|r| r.records.iter().find(|x| x.stage == *stage))
                .map(|x| f64::from(x.steps))
                .collect();
            let (m, s) = mean_std(&steps);
            (stage.number(), m, s, steps.len())
        })
        .collect()
}

/// Runs `seeds` protocol runs of `cfg` in parallel, a fresh decider per run.
fn runs<D: Decider>(
    cfg: &ScenarioConfig,
    seeds: u32,
    interval: u32,
    velocity: bool,
    policies: &HashMap<String, Policy>,
    make: impl Fn(u64) -> D + Sync,
) -> Result<Vec<ProtocolRun>, MarlError> {
    (0..u64::from(seeds))
        .into_par_iter()
        .map(|seed| {
            let mut d = make(seed);
            run_protocol(cfg, seed, interval, velocity, &mut d, policies)
        })
        .collect()
}

fn noise_seed(seed: u64, level: f64) -> u64 {
    seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ (level * 1e6) as u64
}

pub fn run(args: RhoSuccArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    let dims: Vec<usize> = parse_list(&args.dims, "--dims")?;
    if dims.is_empty() || dims.iter().any(|&d| d < 2) {
        return Err(InputError::new("--dims: every dim must be at least 2").into());
    }
    let cases: Vec<Case> = if args.cases.trim() == "all" {
        Case::ALL.to_vec()
    } else {
        args.cases
            .split(',')
            .map(|c| {
                Case::parse(c)
                    .ok_or_else(|| InputError::new(format!("--cases: unknown case `{}`", c.trim())))
            })
            .collect::<Result<_, _>>()?
    };
    let noise: Vec<f64> = parse_list(&args.noise, "--noise")?;
    if noise.iter().any(|&n| !(0.0..1.0).contains(&n)) {
        return Err(InputError::new("--noise: levels must be in [0, 1)").into());
    }
    if args.seeds == 0 || args.train_seeds == 0 || args.interval == 0 || args.stage3_steps == 0 {
        return Err(InputError::new(
            "--seeds, --train-seeds, --interval, --stage3-steps: must be at least 1",
        )
        .into());
    }
    if args.agents < 2 {
        return Err(InputError::new("--agents: must be at least 2").into());
    }
    let mut spec = HighLevelSpec {
        interval: args.interval,
        velocity: args.velocity,
        ..HighLevelSpec::default()
    };
    if let Some(e) = args.episodes {
        if e == 0 {
            return Err(InputError::new("--episodes: must be at least 1").into());
        }
        spec.config.episodes = e;
    }
    let library = Library::load(&args.paths.library)
        .map_err(|e| InputError::new(format!("--library: {e}")))?;
    let model = match &args.model {
        Some(p) => {
            GraphModel::load(p, &library).map_err(|e| InputError::new(format!("--model: {e}")))?
        }
        None => model_for(&args.paths, &library)?,
    };
    let survivors = args
        .survivors_skill
        .clone()
        .unwrap_or_else(|| args.paths.library.join(SURVIVORS_FILE));
    let policies = load_policies(&library, &args.paths.library, &survivors)?;
    let names: Vec<String> = library
        .skills
        .iter()
        .filter(|s| s.weights.is_some())
        .map(|s| s.name.clone())
        .collect();
    let stages = stage_skills();
    for name in [&stages.flocking, &stages.fight] {
        if !policies.contains_key(name) {
            return Err(
                InputError::new(format!("--library: skill `{name}` has no weights")).into(),
            );
        }
    }
    // Scheme 2 acts with its own low level; the skill graph with the library's skills.
    let hl_policies = match args.low_level {
        LowLevel::Mappo => with_low_level(
            &policies,
            &args.paths.library.join(MAPPO_LOW_LEVEL_DIR),
            &stages,
        )?,
        LowLevel::Maddpg => policies.clone(),
    };
    let low_level = format!("{:?}", args.low_level).to_lowercase();
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| args.paths.data.join("experiments").join("rho-succ"));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let case_cfg = |case: Case| {
        let mut cfg = ScenarioConfig::for_case(case, args.agents);
        cfg.limits[2] = args.stage3_steps;
        cfg
    };
    let (seeds, interval, velocity) = (args.seeds, args.interval, args.velocity);
    println!(
        "protocol: decision every {interval} steps; {seeds} test runs per cell (seeds 0..{}); \
         {} high-level training seeds × {} episodes per dim; stage limits {:?}; HRL-MAPPO's \
         low level: {low_level}",
        seeds - 1,
        args.train_seeds,
        spec.config.episodes,
        case_cfg(Case::Base).limits
    );

    // The skill graph: the same for every dim (it answers from the whole library).
    let t0 = Instant::now();
    let mut graph: BTreeMap<&str, Vec<ProtocolRun>> = BTreeMap::new();
    for &case in &cases {
        let r = runs(&case_cfg(case), seeds, interval, velocity, &policies, |s| {
            GraphDecider {
                model: &model,
                noise: 0.0,
                rng: ChaCha8Rng::seed_from_u64(s),
            }
        })?;
        graph.insert(case.name(), r);
    }
    let mut graph_noise: Vec<(f64, Vec<ProtocolRun>)> = Vec::new();
    for &level in &noise {
        let r = runs(
            &case_cfg(Case::Base),
            seeds,
            interval,
            velocity,
            &policies,
            |s| GraphDecider {
                model: &model,
                noise: level,
                rng: ChaCha8Rng::seed_from_u64(noise_seed(s, level)),
            },
        )?;
        graph_noise.push((level, r));
    }
    let graph_s = t0.elapsed().as_secs_f64();

    // High-level MAPPO per dim and training seed (trained on the base case, or loaded).
    let t1 = Instant::now();
    let sets: Vec<Available> = dims
        .iter()
        .map(|&d| available(d, &stages, &names))
        .collect::<Result<_, _>>()
        .map_err(|e| InputError::new(format!("--dims: {e}")))?;
    let jobs: Vec<(usize, u64)> = (0..dims.len())
        .flat_map(|i| (0..u64::from(args.train_seeds)).map(move |s| (i, s)))
        .collect();
    let trained: Vec<(Mappo, f64, bool)> = jobs
        .par_iter()
        .map(|&(i, s)| -> anyhow::Result<(Mappo, f64, bool)> {
            let path = out.join(format!("high-dim{}-seed{s}.safetensors", dims[i]));
            if !args.retrain {
                if let Ok((m, meta)) = Mappo::load(&path) {
                    if meta["available"] == json!(sets[i])
                        && meta["spec"] == json!(spec)
                        && meta["low_level"] == json!(low_level)
                    {
                        return Ok((m, meta["train_seconds"].as_f64().unwrap_or(0.0), false));
                    }
                }
            }
            let hl = hrl::train_high_level(
                &spec,
                &case_cfg(Case::Base),
                &sets[i],
                &hl_policies,
                s,
                |_, _, _| {},
            )?;
            let meta = json!({
                "available": sets[i], "spec": spec, "seed": s, "train_seconds": hl.train_s,
                "low_level": low_level,
            });
            hl.learner.save(&path, &meta)?;
            let stem = out.join(format!("high-dim{}-seed{s}", dims[i]));
            hl.curve.write_csv(&stem.with_extension("curve.csv"))?;
            hl.curve.plot(
                &stem.with_extension("curve.png"),
                &format!(
                    "high-level MAPPO dim {} seed {s}: reward per decision",
                    dims[i]
                ),
            )?;
            Ok((hl.learner, hl.train_s, true))
        })
        .collect::<anyhow::Result<_>>()?;
    let train_s = t1.elapsed().as_secs_f64();
    let t2 = Instant::now();
    // MAPPO results: per dim, per case, all (train seed × test run) runs.
    let mut mappo: Vec<BTreeMap<&str, Vec<ProtocolRun>>> = Vec::new();
    let mut mappo_noise: Vec<Vec<(f64, Vec<ProtocolRun>)>> = Vec::new();
    for (i, set) in sets.iter().enumerate() {
        let mut per_case: BTreeMap<&str, Vec<ProtocolRun>> = BTreeMap::new();
        let mut per_noise: Vec<(f64, Vec<ProtocolRun>)> =
            noise.iter().map(|&l| (l, Vec::new())).collect();
        for ((j, _), (learner, _, _)) in jobs.iter().zip(&trained).filter(|((j, _), _)| *j == i) {
            debug_assert_eq!(*j, i);
            for &case in &cases {
                let r = runs(
                    &case_cfg(case),
                    seeds,
                    interval,
                    velocity,
                    &hl_policies,
                    |s| MappoDecider::new(learner, set, 0.0, s, false),
                )?;
                per_case.entry(case.name()).or_default().extend(r);
            }
            for (level, acc) in per_noise.iter_mut() {
                let l = *level;
                let r = runs(
                    &case_cfg(Case::Base),
                    seeds,
                    interval,
                    velocity,
                    &hl_policies,
                    |s| MappoDecider::new(learner, set, l, noise_seed(s, l), false),
                )?;
                acc.extend(r);
            }
        }
        mappo.push(per_case);
        mappo_noise.push(per_noise);
    }
    let eval_s = t2.elapsed().as_secs_f64();

    // Table III.
    let pct = |(m, s): (f64, f64)| format!("{:.1} ({:.1})", 100.0 * m, 100.0 * s);
    let mut table = String::new();
    let header: Vec<&str> = cases.iter().map(|c| c.name()).collect();
    let _ = writeln!(table, "| scheme | dim | {} |", header.join(" | "));
    let _ = writeln!(table, "|---|---|{}", "---|".repeat(cases.len()));
    for (i, &dim) in dims.iter().enumerate() {
        let cells: Vec<String> = cases
            .iter()
            .map(|c| pct(stats(&mappo[i][c.name()])))
            .collect();
        let _ = writeln!(
            table,
            "| HRL-MAPPO (ours) | {dim} | {} |",
            cells.join(" | ")
        );
        let cells: Vec<String> = cases
            .iter()
            .map(|&c| paper_cell(dim, c).map_or("–".into(), |v| format!("{v:.1}")))
            .collect();
        let _ = writeln!(
            table,
            "| HRL-MAPPO (paper) | {dim} | {} |",
            cells.join(" | ")
        );
        let cells: Vec<String> = cases.iter().map(|c| pct(stats(&graph[c.name()]))).collect();
        let _ = writeln!(
            table,
            "| skill graph (ours) | {dim} | {} |",
            cells.join(" | ")
        );
        let cells: Vec<String> = cases.iter().map(|_| "100".to_string()).collect();
        let _ = writeln!(
            table,
            "| skill graph (paper) | {dim} | {} |",
            cells.join(" | ")
        );
    }
    println!("Table III: rho_succ in % (mean (std) over {} train seeds x {seeds} runs for MAPPO, {seeds} runs for the skill graph)", args.train_seeds);
    print!("{table}");
    let mut noise_table = String::new();
    if !noise.is_empty() {
        let _ = writeln!(
            noise_table,
            "| scheme | dim | {} |",
            noise
                .iter()
                .map(|l| format!("±{:.0} %", 100.0 * l))
                .collect::<Vec<_>>()
                .join(" | ")
        );
        let _ = writeln!(noise_table, "|---|---|{}", "---|".repeat(noise.len()));
        for (i, &dim) in dims.iter().enumerate() {
            let cells: Vec<String> = mappo_noise[i].iter().map(|(_, r)| pct(stats(r))).collect();
            let _ = writeln!(
                noise_table,
                "| HRL-MAPPO (observation noise) | {dim} | {} |",
                cells.join(" | ")
            );
        }
        let cells: Vec<String> = graph_noise.iter().map(|(_, r)| pct(stats(r))).collect();
        let _ = writeln!(
            noise_table,
            "| skill graph (query noise) | any | {} |",
            cells.join(" | ")
        );
        println!("Noise axis (base case): rho_succ in %");
        print!("{noise_table}");
    }
    for (i, &dim) in dims.iter().enumerate() {
        for &case in &cases {
            let (m, s) = stats(&mappo[i][case.name()]);
            println!("rho_succ scheme=mappo dim={dim} case={case} mean={m:.4} std={s:.4}");
            let (m, s) = stats(&graph[case.name()]);
            println!("rho_succ scheme=skill_graph dim={dim} case={case} mean={m:.4} std={s:.4}");
        }
        for (level, r) in &mappo_noise[i] {
            let (m, s) = stats(r);
            println!("rho_succ_noise scheme=mappo dim={dim} noise={level} mean={m:.4} std={s:.4}");
        }
    }
    for (level, r) in &graph_noise {
        let (m, s) = stats(r);
        println!("rho_succ_noise scheme=skill_graph noise={level} mean={m:.4} std={s:.4}");
    }
    for &case in &cases {
        for (n, m, s, k) in stage_lengths(&graph[case.name()]) {
            println!("stage_steps scheme=skill_graph case={case} stage={n} mean={m:.1} std={s:.1} runs={k}");
        }
    }
    let decisions: usize = graph.values().flatten().map(|r| r.decisions.len()).sum();
    println!(
        "decisions_per_run {:.1}",
        decisions as f64 / graph.values().map(Vec::len).sum::<usize>().max(1) as f64
    );
    let trained_now = trained.iter().filter(|t| t.2).count();
    let train_each: Vec<f64> = trained.iter().map(|t| t.1).collect();
    let (tm, _) = mean_std(&train_each);
    println!(
        "high_level_train_seconds_mean {tm:.1} s ({trained_now} trained now, {} loaded)",
        trained.len() - trained_now
    );
    println!("wall_skill_graph {graph_s:.1} s");
    println!("wall_mappo_train {train_s:.1} s");
    println!("wall_mappo_eval {eval_s:.1} s");

    // PNG: ρ_succ against dim, one line per case and scheme.
    let mut owned: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for &case in &cases {
        owned.push((
            format!("MAPPO {case}"),
            dims.iter()
                .enumerate()
                .map(|(i, &d)| (d as f64, 100.0 * stats(&mappo[i][case.name()]).0))
                .collect(),
        ));
    }
    for &case in &cases {
        let v = 100.0 * stats(&graph[case.name()]).0;
        owned.push((
            format!("skill graph {case}"),
            dims.iter().map(|&d| (d as f64, v)).collect(),
        ));
    }
    let series: Vec<Series<'_>> = owned
        .iter()
        .map(|(n, p)| Series { name: n, points: p })
        .collect();
    let png = out.join("rho_succ.png");
    line_chart(
        &png,
        "rho_succ vs available skills (Table III)",
        "dim (available skills)",
        "rho_succ, %",
        &series,
        false,
    )?;
    let cell = |runs: &[ProtocolRun]| {
        let (m, s) = stats(runs);
        json!({"mean": m, "std": s, "runs": runs.len()})
    };
    let results = json!({
        "dims": dims, "cases": cases.iter().map(|c| c.name()).collect::<Vec<_>>(),
        "seeds": seeds, "train_seeds": args.train_seeds, "interval": interval, "spec": spec,
        "available": sets,
        "mappo": dims.iter().enumerate().map(|(i, d)| json!({
            "dim": d,
            "cases": cases.iter().map(|c| (c.name(), cell(&mappo[i][c.name()]))).collect::<BTreeMap<_, _>>(),
            "noise": mappo_noise[i].iter().map(|(l, r)| json!({"level": l, "rho_succ": cell(r)})).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "skill_graph": {
            "cases": cases.iter().map(|c| (c.name(), cell(&graph[c.name()]))).collect::<BTreeMap<_, _>>(),
            "noise": graph_noise.iter().map(|(l, r)| json!({"level": l, "rho_succ": cell(r)})).collect::<Vec<_>>(),
        },
        "wall_seconds": {"skill_graph": graph_s, "mappo_train": train_s, "mappo_eval": eval_s, "total": started.elapsed().as_secs_f64()},
    });
    std::fs::write(
        out.join("results.json"),
        serde_json::to_string_pretty(&results)? + "\n",
    )?;
    std::fs::write(out.join("table.md"), format!("{table}\n{noise_table}"))?;
    println!("wrote {}", png.display());
    println!("wall_total {:.1} s", started.elapsed().as_secs_f64());
    Ok(())
}
