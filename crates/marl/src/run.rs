//! One complete skill-training run, shared by the CLI, the library trainer and refine jobs:
//! rounds until the episode budget, periodic checkpoints, then the skill, its curve and evaluation.

use std::path::PathBuf;
use std::time::Instant;

use serde_json::json;

use crate::curve::Curve;
use crate::evaluate::{evaluate, EvalConfig, Evaluation};
use crate::skill::Skill;
use crate::train::{RoundLog, Trainer};
use crate::MarlError;

/// Where and how to checkpoint and evaluate.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Trainer checkpoint (networks, targets, Adam) written every `checkpoint_every` episodes.
    pub checkpoint: Option<PathBuf>,
    pub eval: EvalConfig,
    /// Free-form provenance stored in the skill's `training` metadata (e.g. the base skill).
    pub provenance: Option<serde_json::Value>,
}

/// What a finished run produced.
#[derive(Debug, Clone)]
pub struct TrainedSkill {
    pub skill: Skill,
    pub curve: Curve,
    pub evaluation: Evaluation,
    pub episodes: usize,
    pub train_s: f64,
}

fn training_meta(trainer: &Trainer, opts: &RunOptions, train_s: f64) -> serde_json::Value {
    json!({
        "algorithm": "local-maddpg",
        "episodes": trainer.episodes_done(),
        "train_seconds": train_s,
        "config": trainer.config(),
        "sim": trainer.sim(),
        "provenance": opts.provenance,
    })
}

/// Trains until the configured episodes are done, calling `on_round` after every round.
pub fn run(
    mut trainer: Trainer,
    opts: &RunOptions,
    mut on_round: impl FnMut(&RoundLog),
) -> Result<TrainedSkill, MarlError> {
    let started = Instant::now();
    let mut curve = Curve::default();
    let every = trainer.config().checkpoint_every.max(1);
    while !trainer.finished() {
        let before = trainer.episodes_done();
        let log = trainer.train_round()?;
        on_round(&log);
        curve.push(log);
        if let Some(path) = &opts.checkpoint {
            if before / every != trainer.episodes_done() / every || trainer.finished() {
                let meta = training_meta(&trainer, opts, started.elapsed().as_secs_f64());
                trainer.skill(meta, true).save(path)?;
            }
        }
    }
    let train_s = started.elapsed().as_secs_f64();
    let skill = trainer.skill(training_meta(&trainer, opts, train_s), false);
    let evaluation = evaluate(&skill.actor, trainer.sim(), &opts.eval, None)?;
    Ok(TrainedSkill {
        skill,
        curve,
        evaluation,
        episodes: trainer.episodes_done(),
        train_s,
    })
}
