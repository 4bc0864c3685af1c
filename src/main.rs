use clap::Parser;
use skillgraph::cli::{Cli, Command};

fn main() {
    let cli = Cli::parse();
    // The allocator thresholds are process-wide, so they are decided once, before any thread
    // allocates: `serve` from its configuration (`tune_allocator`), every other command (training,
    // evaluation, the worker) tuned for training (`skillgraph_marl::malloc`).
    if !matches!(cli.command, Command::Serve(_)) {
        skillgraph_marl::malloc::tune_for_training();
    }
    std::process::exit(skillgraph::cli::run(cli));
}
