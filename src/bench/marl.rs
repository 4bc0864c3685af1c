//! `skillgraph bench marl`.

#[derive(Debug, clap::Args)]
pub struct MarlBenchArgs {}

pub fn run(_args: MarlBenchArgs) -> anyhow::Result<()> {
    anyhow::bail!("bench marl is not built yet")
}
