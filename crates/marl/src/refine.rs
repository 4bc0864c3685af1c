//! Fine-tuning ("refine", docs/training.md#fine-tuning-refine): train a base skill further on a target environment
//! and task under the library's conventions, or run the same training from scratch to compare.
//! A refined skill is judged at its target beside its base on the same held-out episodes
//! ([`Judgement`]); one that does not beat its base there is not admitted.

use serde::{Deserialize, Serialize};
use serde_json::json;
use sha2::{Digest, Sha256};
use skillgraph_sim::{Boundary, Family, RedModel, SimConfig, Task};

use crate::bars::{self, BarCheck};
use crate::evaluate::{evaluate, EvalConfig, Evaluation, EVAL_EPISODES};
use crate::recipe::{library_probe, library_sim_config, library_train_config};
use crate::run::{run_while, Rank, RunOptions, TrainedSkill};
use crate::skill::{fit_simulator, Skill};
use crate::train::{RoundLog, TrainConfig, Trainer, PAPER_SEED, REFINE_FRACTION};
use crate::MarlError;

/// What to refine a skill for, and how long.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RefineSpec {
    /// Environment features in schema order `(boundary, L)`, e.g. `[1.0, 6.0]` (fixed, 6 m).
    pub environment: Vec<f64>,
    /// `flocking` or `adversarial`.
    pub family: String,
    /// Task features in the family's paper order.
    pub task: Vec<f64>,
    /// Training episodes; `None` is [`refine_episodes`] of the family.
    pub episodes: Option<usize>,
    pub seed: u64,
    /// Deterministic episodes of the final evaluation.
    pub eval_episodes: usize,
    /// Agents per team (`None`: the simulator's 50).
    pub n_agents: Option<usize>,
    /// Episode length in steps (`None`: 200); also caps the flocking evaluation episodes.
    pub steps: Option<u32>,
    /// Adversarial: the scripted red team's rule (`None`: the default, `paper`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub red: Option<RedModel>,
}

impl RefineSpec {
    /// The default run for a target: refine budget, [`PAPER_SEED`], [`EVAL_EPISODES`].
    pub fn new(environment: Vec<f64>, family: impl Into<String>, task: Vec<f64>) -> Self {
        Self {
            environment,
            family: family.into(),
            task,
            episodes: None,
            seed: PAPER_SEED,
            eval_episodes: EVAL_EPISODES,
            n_agents: None,
            steps: None,
            red: None,
        }
    }
}

/// A finished refine (or from-scratch) run.
#[derive(Debug, Clone)]
pub struct Refined {
    /// The skill file (actor, critic, metadata with the base skill), as [`Skill::to_bytes`].
    pub skill_bytes: Vec<u8>,
    pub obs_dim: usize,
    pub act_dim: usize,
    /// The training curve, [`crate::curve::Curve::to_csv`].
    pub curve_csv: String,
    pub evaluation: Evaluation,
    /// The refined skill beside its base at the target (`None` for a run from scratch).
    pub judgement: Option<Judgement>,
    /// Evaluation, episodes, training seconds, probes, the base skill and the judgement, as a
    /// JSON object.
    pub metrics: serde_json::Value,
    pub episodes: usize,
    pub train_s: f64,
}

/// A refined skill beside its base at the refine target, on the same seeded episodes: those of
/// the run's final evaluation (seeds [`crate::evaluate::EVAL_FIRST_SEED`]…), which neither the
/// training episodes (drawn from the run's seed) nor the probes that keep the best policy
/// ([`crate::run::PROBE_FIRST_SEED`]…) use. The refined skill is admitted when it beats its base
/// there: it passes the library's bar (`bars::check`) where the base does not, or both stand
/// on the same side of the bar and its score ([`Evaluation::score`]) is higher. A tie is not a
/// win: the base stays the answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Judgement {
    pub first_seed: u64,
    pub episodes: usize,
    pub refined: Evaluation,
    pub refined_bar: BarCheck,
    pub base: Evaluation,
    pub base_bar: BarCheck,
    pub admitted: bool,
}

impl Judgement {
    /// Judges `refined` against `base`, both evaluated with `eval` in an arena with `boundary`.
    pub fn new(
        refined: Evaluation,
        base: Evaluation,
        boundary: Boundary,
        eval: &EvalConfig,
    ) -> Self {
        let (refined_bar, base_bar) = (
            bars::check(&refined, boundary),
            bars::check(&base, boundary),
        );
        let rank = |bar: &BarCheck, e: &Evaluation| Rank {
            passes: bar.passed,
            score: e.score(),
        };
        let admitted = rank(&refined_bar, &refined).beats(&rank(&base_bar, &base));
        Self {
            first_seed: eval.first_seed,
            episodes: eval.episodes,
            refined,
            refined_bar,
            base,
            base_bar,
            admitted,
        }
    }

    /// One line for a job's outcome: both skills' bars and scores at the target.
    pub fn summary(&self) -> String {
        format!(
            "at the target ({} episodes from seed {}), refined: {} (score {:.4}); base: {} (score {:.4})",
            self.episodes,
            self.first_seed,
            self.refined_bar,
            self.refined.score(),
            self.base_bar,
            self.base.score()
        )
    }
}

/// Which refined skills a worker uploads as a job's result.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Admission {
    /// Only one whose [`Judgement`] at the target beats its base; otherwise the job fails with
    /// both skills' figures and the base stays the answer.
    #[default]
    BeatsBase,
    /// Every finished run, judged or not (for demonstrations with budgets too small to learn).
    Always,
}

impl Admission {
    /// Whether a run with this judgement is uploaded.
    pub fn admits(self, judgement: &Judgement) -> bool {
        self == Admission::Always || judgement.admitted
    }
}

/// The default refine budget: [`REFINE_FRACTION`] of the paper's from-scratch episodes.
pub fn refine_episodes(family: Family) -> usize {
    ((TrainConfig::paper(family).episodes as f64 * REFINE_FRACTION).round() as usize).max(1)
}

/// Simulator, training configuration and run options of `spec`.
pub(crate) fn plan(spec: &RefineSpec) -> Result<(SimConfig, TrainConfig, RunOptions), MarlError> {
    let mut sim = library_sim_config(&spec.environment, &spec.family, &spec.task)?;
    if let Some(n) = spec.n_agents {
        sim.n_agents = n;
        if let Task::Adversarial(a) = &mut sim.task {
            a.n_red = n;
        }
    }
    if let Some(steps) = spec.steps {
        sim.episode_len = steps;
    }
    if let Some(red) = spec.red {
        sim.set_red_model(red);
    }
    sim.validate()?;
    let family = sim.family();
    let mut config = library_train_config(family);
    config.seed = spec.seed;
    config.episodes = spec.episodes.unwrap_or_else(|| refine_episodes(family));
    if config.episodes == 0 {
        return Err(MarlError::Config("episodes must be at least 1".into()));
    }
    if spec.eval_episodes == 0 {
        return Err(MarlError::Config("eval_episodes must be at least 1".into()));
    }
    let cap = |mut eval: EvalConfig| {
        if let Some(steps) = spec.steps {
            eval.flocking_steps = eval.flocking_steps.min(steps);
        }
        eval
    };
    let mut probe = library_probe(family, sim.boundary);
    probe.eval = cap(probe.eval);
    let opts = RunOptions {
        checkpoint: None,
        eval: cap(EvalConfig {
            episodes: spec.eval_episodes,
            ..EvalConfig::default()
        }),
        probe: Some(probe),
        provenance: None,
    };
    Ok((sim, config, opts))
}

/// What the metrics and the skill's provenance say about the base skill.
fn describe_base(bytes: &[u8], skill: &Skill) -> serde_json::Value {
    let name = skill
        .meta
        .training
        .get("provenance")
        .and_then(|p| p.get("library"))
        .cloned();
    json!({
        "skill": name,
        "sha256": hex::encode(Sha256::digest(bytes)),
        "family": skill.meta.family,
        "env": skill.meta.env,
        "task": skill.meta.task,
    })
}

fn finish(
    trained: TrainedSkill,
    base: serde_json::Value,
    judgement: Option<Judgement>,
) -> Result<Refined, MarlError> {
    let mut metrics = json!({
        "evaluation": trained.evaluation,
        "episodes": trained.episodes,
        "selected_episode": trained.selected_episode,
        "train_seconds": trained.train_s,
        "probes": trained.probes,
        "base": base,
    });
    if let Some(j) = &judgement {
        metrics["judgement"] = json!(j);
    }
    Ok(Refined {
        skill_bytes: trained.skill.to_bytes()?,
        obs_dim: trained.skill.obs_dim(),
        act_dim: trained.skill.act_dim(),
        curve_csv: trained.curve.to_csv(),
        evaluation: trained.evaluation,
        judgement,
        metrics,
        episodes: trained.episodes,
        train_s: trained.train_s,
    })
}

/// Fine-tunes the skill file `base` on `spec`'s target (docs/training.md#fine-tuning-refine): its actor and critic
/// (plus targets and Adam for a checkpoint) start the run, the replay buffer starts empty, and
/// an actor-only base gets a fresh critic warmed up critic-only. `on_round` sees every round;
/// returning false stops the run with [`MarlError::Cancelled`]. The result carries its
/// [`Judgement`] against the base.
pub fn fine_tune(
    base: &[u8],
    spec: &RefineSpec,
    on_round: impl FnMut(&RoundLog) -> bool,
) -> Result<Refined, MarlError> {
    let (sim, config, mut opts) = plan(spec)?;
    let skill = Skill::from_bytes(base)?;
    let described = describe_base(base, &skill);
    opts.provenance = Some(json!({ "refined_from": described }));
    // The simulator as the trainer fits it to the skill (e.g. health observations), so both
    // skills are judged on the same episodes.
    let mut judged = sim.clone();
    fit_simulator(&mut judged, skill.obs_dim(), skill.act_dim())
        .map_err(|e| MarlError::Config(format!("the base skill {e}")))?;
    let base_actor = skill.actor.clone();
    let trainer = Trainer::from_skill(sim, config, skill)?;
    let trained = run_while(trainer, &opts, on_round)?;
    let base_evaluation = evaluate(&base_actor, &judged, &opts.eval, None)?;
    let judgement = Judgement::new(
        trained.evaluation,
        base_evaluation,
        judged.boundary,
        &opts.eval,
    );
    finish(trained, described, Some(judgement))
}

/// The same run as [`fine_tune`] from freshly initialised networks (the refine-vs-scratch
/// comparison, paper Fig. 7 h and j).
pub fn train_from_scratch(
    spec: &RefineSpec,
    on_round: impl FnMut(&RoundLog) -> bool,
) -> Result<Refined, MarlError> {
    let (sim, config, mut opts) = plan(spec)?;
    opts.provenance = Some(json!({ "from_scratch": true }));
    let trainer = Trainer::new(sim, config)?;
    finish(
        run_while(trainer, &opts, on_round)?,
        serde_json::Value::Null,
        None,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    const ENV: [f64; 2] = [1.0, 6.0];
    const FLOCKING: [f64; 4] = [1.0, 0.0, 1.0, 3.0];

    /// A tiny flocking run: 4 agents, `steps` steps per episode, `episodes` episodes.
    fn tiny(episodes: usize, steps: u32) -> RefineSpec {
        RefineSpec {
            episodes: Some(episodes),
            eval_episodes: 1,
            n_agents: Some(4),
            steps: Some(steps),
            ..RefineSpec::new(ENV.to_vec(), "flocking", FLOCKING.to_vec())
        }
    }

    /// A base skill file trained briefly on `spec` from scratch.
    fn base_bytes(spec: &RefineSpec) -> Vec<u8> {
        train_from_scratch(spec, |_| true).unwrap().skill_bytes
    }

    #[test]
    fn fine_tune_returns_a_loadable_skill_with_the_target_dims_and_one_curve_row_per_episode() {
        let spec = tiny(4, 50);
        let base = base_bytes(&tiny(1, 10));
        let refined = fine_tune(&base, &spec, |_| true).unwrap();
        assert_eq!((refined.obs_dim, refined.act_dim), (28, 2));
        assert_eq!(refined.episodes, 4);
        assert_eq!(refined.curve_csv.lines().count(), 1 + 4);
        let skill = Skill::from_bytes(&refined.skill_bytes).unwrap();
        assert_eq!(skill.obs_dim(), 28);
        assert!(skill.critic.is_some());
        assert_eq!(skill.meta.family, "flocking");
        assert_eq!(skill.meta.env, ENV.to_vec());
        let sha = hex::encode(Sha256::digest(&base));
        assert_eq!(refined.metrics["base"]["sha256"], sha.as_str());
        assert_eq!(
            skill.meta.training["provenance"]["refined_from"]["sha256"],
            sha.as_str()
        );
        assert_eq!(refined.metrics["episodes"], 4);
    }

    #[test]
    fn fine_tune_starts_from_the_base_actor() {
        let base = base_bytes(&tiny(1, 10));
        // 2 episodes × 10 steps × 4 agents = 80 transitions, less than one batch of 512: no
        // update runs, so the refined actor is the base's.
        let refined = fine_tune(&base, &tiny(2, 10), |_| true).unwrap();
        let (before, after) = (
            Skill::from_bytes(&base).unwrap(),
            Skill::from_bytes(&refined.skill_bytes).unwrap(),
        );
        assert_eq!(after.actor, before.actor);
        // With updates (4 × 50 × 4 = 800 transitions) the actor moves away from it.
        let trained = fine_tune(&base, &tiny(4, 50), |_| true).unwrap();
        let moved = Skill::from_bytes(&trained.skill_bytes).unwrap();
        assert_ne!(moved.actor, before.actor);
    }

    #[test]
    fn the_same_spec_and_seed_train_the_same_actor() {
        let spec = tiny(2, 10);
        let a = train_from_scratch(&spec, |_| true).unwrap();
        let b = train_from_scratch(&spec, |_| true).unwrap();
        assert_eq!(a.skill_bytes.len(), b.skill_bytes.len());
        assert_eq!(
            Skill::from_bytes(&a.skill_bytes).unwrap().actor,
            Skill::from_bytes(&b.skill_bytes).unwrap().actor
        );
        assert!(a.metrics["base"].is_null());
    }

    #[test]
    fn returning_false_from_on_round_cancels_the_run() {
        let base = base_bytes(&tiny(1, 10));
        let mut rounds = 0;
        let result = fine_tune(&base, &tiny(4, 10), |_| {
            rounds += 1;
            rounds < 2
        });
        assert!(matches!(result, Err(MarlError::Cancelled)), "{result:?}");
        assert_eq!(rounds, 2);
    }

    #[test]
    fn bad_targets_and_bases_are_rejected() {
        let base = base_bytes(&tiny(1, 10));
        let unknown = RefineSpec {
            family: "formation".into(),
            ..tiny(1, 10)
        };
        let err = fine_tune(&base, &unknown, |_| true).unwrap_err();
        assert!(err.to_string().contains("formation"), "{err}");
        let short = RefineSpec {
            task: vec![1.0, 0.0],
            ..tiny(1, 10)
        };
        let err = fine_tune(&base, &short, |_| true).unwrap_err();
        assert!(err.to_string().contains("task"), "{err}");
        let none = RefineSpec {
            episodes: Some(0),
            ..tiny(1, 10)
        };
        assert!(matches!(
            fine_tune(&base, &none, |_| true),
            Err(MarlError::Config(_))
        ));
        assert!(matches!(
            fine_tune(b"not a skill", &tiny(1, 10), |_| true),
            Err(MarlError::Safetensors(_) | MarlError::Format(_))
        ));
    }

    #[test]
    fn a_base_with_other_observation_dims_is_rejected() {
        let mut sim = library_sim_config(&ENV, "flocking", &FLOCKING).unwrap();
        sim.n_h = 4;
        sim.n_agents = 4;
        let trainer = Trainer::new(sim, TrainConfig::paper(Family::Flocking)).unwrap();
        let base = trainer
            .skill(serde_json::Value::Null, false)
            .to_bytes()
            .unwrap();
        let err = fine_tune(&base, &tiny(1, 10), |_| true).unwrap_err();
        assert!(matches!(err, MarlError::Config(_)), "{err}");
        assert!(err.to_string().contains("20"), "{err}");
    }

    /// A flocking evaluation with the given bar metrics and return.
    fn flocking(error_ratio: f64, order: f64, reward: f64) -> Evaluation {
        let m = |mean| crate::evaluate::MeanStd { mean, std: 0.0 };
        Evaluation::Flocking(crate::evaluate::FlockingEval {
            episodes: 20,
            steps: 300,
            window: 100,
            d_ref: 1.0,
            distance_error: m(error_ratio),
            distance_error_ratio: m(error_ratio),
            order: m(order),
            distance_metric: m(0.5),
            reward: m(reward),
        })
    }

    #[test]
    fn a_refined_skill_must_pass_the_bar_first_then_score_higher_than_its_base() {
        let eval = EvalConfig::default();
        let judge = |refined, base| Judgement::new(refined, base, Boundary::Fixed, &eval).admitted;
        let (passing, failing) = (flocking(0.2, 0.8, -12.0), flocking(0.3, 0.8, -10.0));
        // Passing the bar beats a higher return that misses it, and not the other way round.
        assert!(judge(passing, failing));
        assert!(!judge(failing, passing));
        // On the same side of the bar the return decides; a tie keeps the base.
        assert!(judge(flocking(0.2, 0.8, -11.0), passing));
        assert!(!judge(flocking(0.2, 0.8, -13.0), passing));
        assert!(!judge(passing, passing));
        let j = Judgement::new(passing, failing, Boundary::Fixed, &eval);
        assert_eq!((j.first_seed, j.episodes), (200, 20));
        assert!(j.refined_bar.passed && !j.base_bar.passed);
        assert!(j.summary().contains("refined: PASS"), "{}", j.summary());
    }

    #[test]
    fn a_refine_without_updates_ties_its_base_and_is_not_admitted() {
        let base = base_bytes(&tiny(1, 10));
        // 80 transitions, less than one batch: the refined actor is the base's.
        let refined = fine_tune(&base, &tiny(2, 10), |_| true).unwrap();
        let j = refined.judgement.expect("a refine is judged");
        assert_eq!(j.refined, j.base);
        assert!(!j.admitted);
        assert_eq!(refined.metrics["judgement"]["admitted"], false);
        assert!(train_from_scratch(&tiny(1, 10), |_| true)
            .unwrap()
            .judgement
            .is_none());
    }

    #[test]
    fn the_judging_episodes_are_none_of_the_training_or_probe_episodes() {
        let spec = tiny(3, 10);
        let (sim, config, opts) = plan(&spec).unwrap();
        let judged: Vec<u64> = (0..opts.eval.episodes as u64)
            .map(|k| opts.eval.first_seed + k)
            .collect();
        let probe = opts.probe.expect("the library's probe");
        let probed: Vec<u64> = (0..probe.eval.episodes as u64)
            .map(|k| probe.eval.first_seed + k)
            .collect();
        assert!(
            judged.iter().all(|s| !probed.contains(s)),
            "{judged:?} vs {probed:?}"
        );
        let mut trainer = Trainer::new(sim, config).unwrap();
        let mut trained = Vec::new();
        for _ in 0..3 {
            trainer.train_round().unwrap();
            trained.extend_from_slice(trainer.last_episode_seeds());
        }
        assert!(!trained.is_empty());
        assert!(trained
            .iter()
            .all(|s| !judged.contains(s) && !probed.contains(s)));
    }

    #[test]
    fn the_default_budget_is_a_quarter_of_the_paper_episodes() {
        assert_eq!(refine_episodes(Family::Flocking), 450);
        assert_eq!(refine_episodes(Family::Adversarial), 300);
    }
}
