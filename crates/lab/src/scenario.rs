//! The paper's three-stage demonstration (docs/scenario.md) against a running service: each
//! stage asks `/v1/query`, acts on the decision with the downloaded actors (a blend acts with
//! `a = Σ w_j a_j`) and counts ρ_succ (docs/training.md#mappo). How it is built: docs/scenario.md.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, Context};
use skillgraph_graph::schema::FeatureInput;
use skillgraph_marl::policy::{blend_learner_rows, Policy};
use skillgraph_sim::render::{self, Frame};
use skillgraph_sim::scenario::{Case, Scenario, ScenarioConfig, STAGE_LIMITS};
use skillgraph_sim::RedModel;
use skillgraph_wire::query::QueryRequest;

use crate::report::{describe, kind_name, summarise, CaseReport, Report, RunReport, StageReport};
use crate::service::ServiceClient;
use crate::success::{expected, is_success};

/// GIF: one frame every this many steps (plus each stage's last state).
const GIF_EVERY: u32 = 5;
/// GIF frame delay, hundredths of a second.
const GIF_DELAY_CS: u16 = 6;

/// What a scenario run needs, parsed and checked.
#[derive(Debug, Clone)]
pub struct Options {
    pub server: String,
    pub token: Option<String>,
    pub seeds: u32,
    pub first_seed: u64,
    pub cases: Vec<Case>,
    pub agents: usize,
    pub limits: [u32; 3],
    pub out: Option<PathBuf>,
    pub gif: bool,
    pub red: RedModel,
}

impl Options {
    /// The defaults of the command line against `server`.
    pub fn new(server: impl Into<String>) -> Self {
        Self {
            server: server.into(),
            token: None,
            seeds: 20,
            first_seed: 0,
            cases: vec![Case::Base],
            agents: 50,
            limits: STAGE_LIMITS,
            out: None,
            gif: false,
            red: RedModel::Paper,
        }
    }
}

/// Runs every case over the seeds, printing each stage's query, decision and outcome, each case's
/// summary and `rho_succ` lines to `out`; snapshots go to `options.out`.
pub fn run_scenarios(options: &Options, out: &mut dyn Write) -> anyhow::Result<Report> {
    let mut client = ServiceClient::new(&options.server, options.token.clone())?;
    if let Some(dir) = &options.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let mut report = Report { cases: Vec::new() };
    for &case in &options.cases {
        let mut cfg = ScenarioConfig::for_case(case, options.agents);
        cfg.limits = options.limits;
        cfg.red = options.red;
        let mut runs = Vec::new();
        for k in 0..options.seeds {
            let seed = options.first_seed + u64::from(k);
            let pictures = (k == 0).then_some(()).and(options.out.as_deref());
            let run = run_one(&mut client, &cfg, case, seed, pictures, options.gif, out)?;
            runs.push(run);
        }
        let case_report = CaseReport { case, runs };
        writeln!(out, "{}", summarise(&case_report))?;
        let (s, t) = case_report.decisions();
        writeln!(
            out,
            "rho_succ_{case} {:.4} ({s}/{t})",
            case_report.rho_succ()
        )?;
        report.cases.push(case_report);
    }
    writeln!(out, "rho_succ {:.4}", report.rho_succ())?;
    Ok(report)
}

/// One seed: the three stages, one query each.
fn run_one(
    client: &mut ServiceClient,
    cfg: &ScenarioConfig,
    case: Case,
    seed: u64,
    pictures: Option<&Path>,
    gif: bool,
    out: &mut dyn Write,
) -> anyhow::Result<RunReport> {
    let mut scenario = Scenario::new(cfg.clone(), seed)?;
    let mut stages = Vec::new();
    let mut frames: Vec<Frame> = Vec::new();
    let record_gif = pictures.is_some() && gif;
    if record_gif {
        frames.push(scenario.frame());
    }
    loop {
        let stage = scenario.stage();
        let q = scenario.query().clone();
        let query = QueryRequest::new(
            FeatureInput::numbers(&cfg.environment),
            q.family.name(),
            FeatureInput::numbers(&q.task),
        );
        let response = client.query(&query)?;
        let decision = &response.decision;
        let skills: Vec<(String, f64)> = decision
            .skills
            .iter()
            .map(|m| (m.skill.clone(), m.weight))
            .collect();
        let success = is_success(
            stage,
            decision.kind.into(),
            skills.iter().map(|(s, _)| s.as_str()),
        );
        writeln!(
            out,
            "case {case} seed {seed} stage {} {}: query {}",
            stage.number(),
            q.family,
            serde_json::to_string(&query)?
        )?;
        writeln!(
            out,
            "  decision {} {} (expected {}: {})",
            kind_name(decision.kind),
            skills
                .iter()
                .map(|(s, w)| format!("{s} {w:.3}"))
                .collect::<Vec<_>>()
                .join(" + "),
            expected(stage).join(" + "),
            if success {
                "the expected answer"
            } else {
                "not the expected answer"
            }
        )?;
        for (skill, _) in &skills {
            client.load(skill)?;
        }
        let members: Vec<(&Policy, f64)> =
            skills.iter().map(|(s, w)| (client.policy(s), *w)).collect();
        if let Some((policy, _)) = members.first() {
            // An adversarial skill observes as it was trained (28 values, or 32 with health).
            scenario.match_obs_dim(policy.obs_dim())?;
        }
        for ((skill, _), (policy, _)) in skills.iter().zip(&members) {
            let need = scenario.envs()[0].obs_dim();
            if policy.obs_dim() != need || policy.act_dim() != 2 {
                return Err(anyhow!(
                    "skill `{skill}`: its actor maps {} observations to {} actions; stage {} needs {need} → 2",
                    policy.obs_dim(),
                    policy.act_dim(),
                    stage.number()
                ));
            }
        }
        let record = loop {
            let actions = scenario
                .envs()
                .iter()
                .map(|env| blend_learner_rows(env, &members))
                .collect::<Result<Vec<_>, _>>()?;
            let ended = scenario.step(&actions)?;
            if record_gif && (ended.is_some() || scenario.steps().1 % GIF_EVERY == 0) {
                frames.push(scenario.frame());
            }
            if let Some(record) = ended {
                break record;
            }
        };
        writeln!(out, "  outcome {}", describe(&record))?;
        if let Some(dir) = pictures {
            let mut frame = scenario
                .stage_frames()
                .last()
                .expect("a finished stage has a frame")
                .clone();
            frame.caption.push(format!(
                "decision {}: {} · {}",
                kind_name(decision.kind),
                skills
                    .iter()
                    .map(|(s, w)| format!("{s} {w:.2}"))
                    .collect::<Vec<_>>()
                    .join(" + "),
                if success {
                    "the expected answer"
                } else {
                    "not the expected answer"
                }
            ));
            let path = dir.join(format!("{case}-seed{seed}-stage{}.png", stage.number()));
            render::png(&frame, &path).with_context(|| format!("writing {}", path.display()))?;
            writeln!(out, "  wrote {}", path.display())?;
        }
        stages.push(StageReport {
            record,
            kind: decision.kind,
            skills,
            success,
        });
        if scenario.is_over() {
            break;
        }
    }
    if let (Some(dir), true) = (pictures, record_gif) {
        let path = dir.join(format!("{case}-seed{seed}.gif"));
        render::gif(&frames, &path, GIF_DELAY_CS)
            .with_context(|| format!("writing {}", path.display()))?;
        writeln!(out, "  wrote {} ({} frames)", path.display(), frames.len())?;
    }
    Ok(RunReport { seed, stages })
}
