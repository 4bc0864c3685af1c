//! `skillgraph library …`: train the skills of a library manifest with local-MADDPG (resumable,
//! several at a time) and print the trained library's table of episodes, time and bars.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::Context;
use clap::Subcommand;
use indicatif::MultiProgress;
use serde_json::json;
use sha2::{Digest, Sha256};

use crate::cli::skill::{progress_bar, round_message};
use crate::cli::InputError;
use crate::graph::manifest::{Library, SkillEntry};
use crate::marl::bars;
use crate::marl::evaluate::{evaluate, EvalConfig, Evaluation};
use crate::marl::recipe::{library_probe, library_sim_config, library_train_config};
use crate::marl::run::{self, Probe, RunOptions};
use crate::marl::train::{TrainConfig, Trainer, PAPER_SEED};
use crate::sim::{Boundary, Family, RedModel, SimConfig};

#[derive(Debug, Subcommand)]
pub enum LibraryCommand {
    /// Train the library's skills (skipping those already trained with the same configuration)
    /// and write weights, metrics and curves next to the manifest.
    Train(LibraryTrainArgs),
    /// Print the trained library as a Markdown table: skill, episodes, time, metrics vs bar.
    Report(LibraryReportArgs),
}

#[derive(Debug, clap::Args)]
pub struct LibraryTrainArgs {
    /// Library directory holding `library.json`.
    #[arg(long, default_value = "skills")]
    pub dir: PathBuf,
    /// Only skills whose name matches: `*` wildcards, comma-separated alternatives.
    #[arg(long)]
    pub only: Option<String>,
    /// Skills trained at the same time.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Retrain skills that are already trained with the same configuration.
    #[arg(long)]
    pub force: bool,
    /// Episodes per skill (default: the paper table, 1800 flocking / 1200 adversarial).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Training seed of every skill.
    #[arg(long, default_value_t = PAPER_SEED)]
    pub seed: u64,
    /// Adversarial: the red rule trained against, `paper` (default) or `reference`; every
    /// adversarial skill is evaluated against both.
    #[arg(long, default_value = "paper")]
    pub red: String,
}

#[derive(Debug, clap::Args)]
pub struct LibraryReportArgs {
    /// Library directory holding `library.json`.
    #[arg(long, default_value = "skills")]
    pub dir: PathBuf,
}

pub fn run(command: LibraryCommand) -> anyhow::Result<()> {
    match command {
        LibraryCommand::Train(args) => train(args),
        LibraryCommand::Report(args) => report(args),
    }
}

/// One skill to train: its simulator, its training configuration and their fingerprint.
struct Plan {
    name: String,
    sim: SimConfig,
    config: TrainConfig,
    probe: Probe,
    key: String,
}

/// `*`-wildcard match of a whole name.
fn glob(pattern: &str, name: &str) -> bool {
    let parts: Vec<&str> = pattern.split('*').collect();
    if parts.len() == 1 {
        return pattern == name;
    }
    let (first, last) = (parts[0], parts[parts.len() - 1]);
    if !name.starts_with(first) || !name[first.len()..].ends_with(last) {
        return false;
    }
    let mut rest = &name[first.len()..name.len() - last.len()];
    for part in &parts[1..parts.len() - 1] {
        match rest.find(part) {
            Some(i) => rest = &rest[i + part.len()..],
            None => return false,
        }
    }
    true
}

fn matches(only: Option<&str>, name: &str) -> bool {
    only.is_none_or(|o| o.split(',').map(str::trim).any(|p| glob(p, name)))
}

/// The nominal value (range midpoint) of every feature, by name.
fn nominal(
    features: &[crate::graph::schema::Feature],
    ranges: &[(f64, f64)],
    name: &str,
) -> anyhow::Result<f64> {
    let i = features
        .iter()
        .position(|f| f.name == name)
        .with_context(|| format!("the schema has no feature `{name}`"))?;
    Ok(0.5 * (ranges[i].0 + ranges[i].1))
}

/// Training plans of the library's skills (those matching `--only`), in manifest order.
fn plans(lib: &Library, args: &LibraryTrainArgs) -> anyhow::Result<Vec<Plan>> {
    let resolved = lib.resolve()?;
    let mut out = Vec::new();
    for spec in resolved
        .skills
        .iter()
        .filter(|s| matches(args.only.as_deref(), &s.name))
    {
        let family = &lib.schema.families[spec.family];
        let sim_family =
            Family::parse(&family.name).map_err(|e| anyhow::anyhow!("skill {}: {e}", spec.name))?;
        let env = [
            nominal(&lib.schema.environment, &spec.env_ranges, "boundary")?,
            nominal(&lib.schema.environment, &spec.env_ranges, "length")?,
        ];
        let task = sim_family
            .feature_names()
            .iter()
            .map(|n| nominal(&family.features, &spec.task_ranges, n))
            .collect::<anyhow::Result<Vec<f64>>>()?;
        let mut sim = library_sim_config(&env, &family.name, &task)
            .with_context(|| format!("skill {}", spec.name))?;
        sim.set_red_model(crate::cli::sim::parse_red(&args.red)?);
        let mut config = library_train_config(sim_family);
        config.seed = args.seed;
        if let Some(episodes) = args.episodes {
            config.episodes = episodes;
        }
        let probe = library_probe(sim_family, sim.boundary);
        let canon = serde_json::to_vec(&json!({ "config": config, "sim": sim, "probe": probe }))?;
        let key = hex::encode(Sha256::digest(canon));
        out.push(Plan {
            name: spec.name.clone(),
            sim,
            config,
            probe,
            key,
        });
    }
    Ok(out)
}

/// Already trained with the same configuration: the weights file exists and the recorded
/// training key matches.
fn up_to_date(dir: &Path, entry: &SkillEntry, key: &str) -> bool {
    let recorded = entry
        .metrics
        .as_ref()
        .and_then(|m| m.get("training_key"))
        .and_then(|k| k.as_str());
    let file = entry.weights.as_ref().map(|w| dir.join(w));
    recorded == Some(key) && file.is_some_and(|f| f.is_file())
}

/// Trains one skill and records it in the manifest (saved at once, so a stopped run resumes).
fn train_one(
    plan: &Plan,
    dir: &Path,
    lib: &Mutex<Library>,
    bars_out: &MultiProgress,
) -> anyhow::Result<String> {
    let trainer = Trainer::new(plan.sim.clone(), plan.config)?;
    let eval = EvalConfig::default();
    let untrained = evaluate(trainer.learner().actor(), &plan.sim, &eval, None)?;
    // Adversarial skills are also evaluated against the other red rule.
    let other_red = plan.sim.red_model().map(|m| match m {
        RedModel::Paper => RedModel::Reference,
        RedModel::Reference => RedModel::Paper,
    });
    let against = |actor: &crate::marl::mlp::Mlp, red: RedModel| {
        let mut sim = plan.sim.clone();
        sim.set_red_model(red);
        evaluate(actor, &sim, &eval, None)
    };
    let untrained_other = other_red
        .map(|red| against(trainer.learner().actor(), red))
        .transpose()?;
    let opts = RunOptions {
        checkpoint: None,
        eval,
        probe: Some(plan.probe),
        provenance: Some(json!({ "library": plan.name })),
    };
    let bar = bars_out.add(progress_bar(
        plan.config.episodes,
        &format!("{:<16}", plan.name),
    ));
    let trained = run::run(trainer, &opts, |log| {
        bar.set_position(log.episode as u64);
        bar.set_message(round_message(log));
    })?;
    bar.finish_and_clear();
    let boundary = plan.sim.boundary;
    let check = bars::check(&trained.evaluation, boundary);
    let first_pass = trained
        .probes
        .iter()
        .find(|p| bars::check(&p.evaluation, boundary).passed)
        .map(|p| p.episode);
    let probes: Vec<serde_json::Value> = trained
        .probes
        .iter()
        .map(|p| {
            let passed = bars::check(&p.evaluation, boundary).passed;
            json!({ "episode": p.episode, "score": p.evaluation.score(), "bar_passed": passed })
        })
        .collect();
    let trained_other = other_red
        .map(|red| against(&trained.skill.actor, red))
        .transpose()?;
    let weights = format!("{}.safetensors", plan.name);
    let curve = format!("{}.curve.csv", plan.name);
    trained.skill.save(&dir.join(&weights))?;
    trained.curve.write_csv(&dir.join(&curve))?;
    let metrics = json!({
        "evaluation": trained.evaluation,
        "bar": check,
        "untrained": untrained,
        "evaluation_other_red": trained_other,
        "untrained_other_red": untrained_other,
        "episodes": trained.episodes,
        "selected_episode": trained.selected_episode,
        "first_probe_passing_bar": first_pass,
        "train_seconds": trained.train_s,
        "probes": probes,
        "training_key": plan.key,
    });
    let mut lib = lib.lock().expect("manifest lock");
    let entry = lib
        .skills
        .iter_mut()
        .find(|s| s.name == plan.name)
        .expect("planned skills exist");
    entry.weights = Some(weights);
    entry.obs_dim = trained.skill.obs_dim();
    entry.act_dim = trained.skill.act_dim();
    entry.curve = Some(curve);
    entry.metrics = Some(metrics);
    entry.provenance = Some(format!(
        "trained here: local-MADDPG, {} episodes (policy of episode {}), seed {}",
        trained.episodes, trained.selected_episode, plan.config.seed
    ));
    lib.save(dir)?;
    Ok(format!(
        "{:<16} {:>5} episodes {:>7.1} s  {check}",
        plan.name, trained.episodes, trained.train_s
    ))
}

fn train(args: LibraryTrainArgs) -> anyhow::Result<()> {
    if args.jobs == 0 {
        return Err(InputError::new("--jobs: must be at least 1").into());
    }
    if args.episodes == Some(0) {
        return Err(InputError::new("--episodes: must be at least 1").into());
    }
    let lib = Library::load(&args.dir).map_err(|e| InputError::new(format!("--dir: {e}")))?;
    let all = plans(&lib, &args)?;
    if all.is_empty() {
        return Err(InputError::new(format!(
            "--only: no skill matches `{}`",
            args.only.unwrap_or_default()
        ))
        .into());
    }
    let todo: VecDeque<Plan> = all
        .into_iter()
        .filter(|p| {
            let entry = lib.skill(&p.name).expect("planned skills exist");
            let skip = !args.force && up_to_date(&args.dir, entry, &p.key);
            if skip {
                println!("{:<16} up to date, skipped", p.name);
            }
            !skip
        })
        .collect();
    let count = todo.len();
    let started = Instant::now();
    let (queue, lib) = (Mutex::new(todo), Mutex::new(lib));
    let bars_out = MultiProgress::new();
    let failures = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..args.jobs.min(count) {
            s.spawn(|| loop {
                let Some(plan) = queue.lock().expect("queue lock").pop_front() else {
                    break;
                };
                match train_one(&plan, &args.dir, &lib, &bars_out) {
                    Ok(line) if bars_out.is_hidden() => println!("{line}"),
                    Ok(line) => bars_out.println(line).unwrap_or(()),
                    Err(e) => failures
                        .lock()
                        .expect("failure lock")
                        .push(format!("{}: {e:#}", plan.name)),
                }
            });
        }
    });
    let minutes = started.elapsed().as_secs_f64() / 60.0;
    println!(
        "trained {count} skills in {minutes:.1} min ({} jobs)",
        args.jobs
    );
    let failures = failures.into_inner().expect("failure lock");
    anyhow::ensure!(
        failures.is_empty(),
        "{} skills failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
    Ok(())
}

/// The headline figure cells of an evaluation, for the report table.
fn cells(e: &Evaluation) -> String {
    match e {
        Evaluation::Flocking(f) => format!(
            "distance error {:.3} m = {:.3}·d_ref ± {:.3}, order {:.4} ± {:.4}",
            f.distance_error.mean,
            f.distance_error_ratio.mean,
            f.distance_error_ratio.std,
            f.order.mean,
            f.order.std
        ),
        Evaluation::Adversarial(a) => format!(
            "{}red alive {:.1} ± {:.1}, green alive {:.1}, wins {}/{}, exchange {}",
            a.red_model
                .map(|m| format!("vs {m} red: "))
                .unwrap_or_default(),
            a.red_alive.mean,
            a.red_alive.std,
            a.green_alive.mean,
            a.wins,
            a.episodes,
            a.exchange_ratio
                .map_or("–".to_string(), |x| format!("{x:.2}"))
        ),
    }
}

/// The cells of an evaluation and, for adversarial skills, the one against the other red.
fn both_cells(main: Option<Evaluation>, other: Option<Evaluation>) -> String {
    match (main, other) {
        (Some(m), Some(o)) => format!("{}; {}", cells(&m), cells(&o)),
        (Some(m), None) => cells(&m),
        _ => String::new(),
    }
}

fn report(args: LibraryReportArgs) -> anyhow::Result<()> {
    let lib = Library::load(&args.dir).map_err(|e| InputError::new(format!("--dir: {e}")))?;
    let resolved = lib.resolve()?;
    println!("| skill | episodes (shipped) | wall time | trained | untrained | bar |");
    println!("|---|---|---|---|---|---|");
    let mut total = 0.0;
    for (entry, spec) in lib.skills.iter().zip(&resolved.skills) {
        let Some(m) = &entry.metrics else {
            println!("| {} | – | – | not trained | – | – |", entry.name);
            continue;
        };
        let eval = |k: &str| {
            m.get(k)
                .cloned()
                .and_then(|v| serde_json::from_value::<Evaluation>(v).ok())
        };
        let boundary = Boundary::from_feature(nominal(
            &lib.schema.environment,
            &spec.env_ranges,
            "boundary",
        )?)?;
        let check = eval("evaluation").map(|e| bars::check(&e, boundary));
        let secs = m
            .get("train_seconds")
            .and_then(|v| v.as_f64())
            .unwrap_or(0.0);
        total += secs;
        println!(
            "| {} | {} ({}) | {:.1} min | {} | {} | {} |",
            entry.name,
            m.get("episodes").and_then(|v| v.as_u64()).unwrap_or(0),
            m.get("selected_episode")
                .and_then(|v| v.as_u64())
                .unwrap_or(0),
            secs / 60.0,
            both_cells(eval("evaluation"), eval("evaluation_other_red")),
            both_cells(eval("untrained"), eval("untrained_other_red")),
            check
                .map(|c| if c.passed { "pass" } else { "**fail**" })
                .unwrap_or("–"),
        );
    }
    println!("\nsum of per-skill training times: {:.1} min", total / 60.0);
    Ok(())
}
