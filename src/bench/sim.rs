//! `skillgraph bench sim`.

#[derive(Debug, clap::Args)]
pub struct SimBenchArgs {}

pub fn run(_args: SimBenchArgs) -> anyhow::Result<()> {
    anyhow::bail!("bench sim is not built yet")
}
