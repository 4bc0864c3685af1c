//! The command line: one submodule per command group. `main.rs` parses and calls [`run`].
//! Input errors exit with code 2 and a one-line message naming the field; other failures exit 1.

pub mod experiment;
pub mod graph;
pub mod library;
pub mod rho_succ;
pub mod scenario;
pub mod serve;
pub mod sim;
pub mod skill;
pub mod token;
pub mod worker;

use clap::{Parser, Subcommand};

/// A problem with what the user typed (bad vector, unknown family, …): exit code 2. The
/// experiments report theirs with the same type.
pub use crate::lab::InputError;

#[derive(Debug, Parser)]
#[command(
    name = "skillgraph",
    version,
    about = "Pick, blend or refine multi-agent skills with a skill graph"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Train and inspect the skill graph.
    Graph {
        #[command(subcommand)]
        command: graph::GraphCommand,
    },
    /// Rank the skills for an environment + task and decide select / blend / refine.
    Query(graph::query::QueryCommand),
    /// Train the skill library's skills and report their evaluation against the bars.
    Library {
        #[command(subcommand)]
        command: library::LibraryCommand,
    },
    /// Swarm simulator: run episodes and render snapshots.
    Sim {
        #[command(subcommand)]
        command: sim::SimCommand,
    },
    /// The paper's three-stage demo against a running service; reports ρ_succ.
    Scenario {
        #[command(subcommand)]
        command: scenario::ScenarioCommand,
    },
    /// Train and evaluate single skills with local-MADDPG.
    Skill {
        #[command(subcommand)]
        command: skill::SkillCommand,
    },
    /// The HTTP service (SQLite under ./data, the /v1 API, metrics).
    Serve(serve::ServeArgs),
    /// A refine worker: claims jobs from a service and fine-tunes their skills.
    Worker(worker::WorkerArgs),
    /// API tokens: create one with a role.
    Token {
        #[command(subcommand)]
        command: token::TokenCommand,
    },
    /// The paper's experiments: refine vs from scratch, Table III (ρ_succ vs HRL-MAPPO).
    Experiment {
        #[command(subcommand)]
        command: experiment::ExperimentCommand,
    },
    /// Benchmarks; each prints one line per figure: `name value unit`.
    Bench {
        #[command(subcommand)]
        command: crate::bench::BenchCommand,
    },
}

/// Runs a parsed command line and returns the process exit code.
pub fn run(cli: Cli) -> i32 {
    let result = match cli.command {
        Command::Graph { command } => graph::run(command),
        Command::Query(command) => graph::query::run_query(command),
        Command::Library { command } => library::run(command),
        Command::Sim { command } => sim::run(command),
        Command::Scenario { command } => scenario::run(command),
        Command::Skill { command } => skill::run(command),
        Command::Serve(args) => serve::run(args),
        Command::Worker(args) => worker::run(args),
        Command::Token { command } => token::run(command),
        Command::Experiment { command } => experiment::run(command),
        Command::Bench { command } => crate::bench::run(command),
    };
    match result {
        Ok(()) => 0,
        Err(err) => {
            if let Some(input) = err.downcast_ref::<InputError>() {
                eprintln!("error: {input}");
                2
            } else {
                eprintln!("error: {err:#}");
                1
            }
        }
    }
}
