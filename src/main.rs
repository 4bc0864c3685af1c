use clap::Parser;

fn main() {
    let cli = skillgraph::cli::Cli::parse();
    std::process::exit(skillgraph::cli::run(cli));
}
