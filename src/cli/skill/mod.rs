//! `skillgraph skill …`: train (or fine-tune) one skill with local-MADDPG and evaluate a skill
//! file deterministically, writing weights, reward curve, metrics and a snapshot.

pub mod eval;
pub mod flags;
pub mod report;
pub mod train;

use std::path::Path;

use clap::Subcommand;

use crate::cli::InputError;
use crate::marl::skill::Skill;
use eval::EvalArgs;
use train::TrainArgs;

#[derive(Debug, Subcommand)]
pub enum SkillCommand {
    /// Train a skill from scratch (local-MADDPG, or MAPPO with --algo mappo; fine-tune a
    /// local-MADDPG skill with --init) and evaluate it.
    Train(TrainArgs),
    /// Evaluate a skill file: deterministic seeded episodes, metrics and a snapshot PNG.
    Eval(EvalArgs),
}

pub fn run(command: SkillCommand) -> anyhow::Result<()> {
    match command {
        SkillCommand::Train(args) => train::train(args),
        SkillCommand::Eval(args) => eval::eval(args),
    }
}

/// Reads a skill file; an unreadable or malformed file is an input error naming `flag`.
pub fn load_skill(path: &Path, flag: &str) -> Result<Skill, InputError> {
    Skill::load(path).map_err(|e| InputError::new(format!("{flag}: {e}")))
}
