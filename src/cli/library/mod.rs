//! `skillgraph library …`: train the skills of a library manifest with local-MADDPG (resumable,
//! several at a time), print the trained library's table of episodes, time and bars, and
//! measure its outcome atlas.

pub mod atlas;
pub mod report;
pub mod train;

use std::path::PathBuf;

use clap::Subcommand;

use crate::marl::train::PAPER_SEED;

#[derive(Debug, Subcommand)]
pub enum LibraryCommand {
    /// Train the library's skills (skipping those already trained with the same configuration)
    /// and write weights, metrics and curves next to the manifest.
    Train(LibraryTrainArgs),
    /// Print the trained library as a Markdown table: skill, episodes, time, metrics vs bar.
    Report(LibraryReportArgs),
    /// Measure every trained skill, and the blends of neighbouring classes, on seeded episodes
    /// over a grid of its family's feature box and write the outcome atlas (docs/answers.md).
    Atlas(LibraryAtlasArgs),
}

#[derive(Debug, clap::Args)]
pub struct LibraryAtlasArgs {
    /// Library directory holding `library.json` and the skill files.
    #[arg(long, default_value = "skills")]
    pub dir: PathBuf,
    /// Where to write the atlas (default `<dir>/atlas.json`).
    #[arg(long)]
    pub out: Option<PathBuf>,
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
        LibraryCommand::Train(args) => train::train(args),
        LibraryCommand::Report(args) => report::report(args),
        LibraryCommand::Atlas(args) => atlas::atlas(args),
    }
}
