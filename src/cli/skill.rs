//! `skillgraph skill …`: train and evaluate one skill with local-MADDPG.

use clap::Subcommand;

#[derive(Debug, Subcommand)]
pub enum SkillCommand {}

pub fn run(command: SkillCommand) -> anyhow::Result<()> {
    match command {}
}
