//! The peer implementations the benchmarks time beside ours (`--peer torch`): running a peer
//! script, echoing its `name value unit` lines and reading its figures back.

use std::path::Path;
use std::process::{Command, Stdio};

/// A peer implementation of what a benchmark times.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Peer {
    /// PyTorch on the CPU.
    Torch,
}

/// One `name value unit` line of a peer.
pub struct PeerLine {
    pub name: String,
    pub value: String,
}

/// Fails unless `python` is an interpreter file (set up with `bench/peer/setup.sh`).
pub fn check_python(python: &Path) -> anyhow::Result<()> {
    anyhow::ensure!(
        python.is_file(),
        "no Python interpreter at {}: run bench/peer/setup.sh (or pass --peer-python)",
        python.display()
    );
    Ok(())
}

/// Runs `script` (its source, through `python -c`, so it does not depend on the working
/// directory) with `args`, prints its lines and returns them.
pub fn run(python: &Path, script: &str, args: &[String]) -> anyhow::Result<Vec<PeerLine>> {
    let out = Command::new(python)
        .arg("-c")
        .arg(script)
        .args(args)
        .stderr(Stdio::inherit())
        .output()
        .map_err(|e| anyhow::anyhow!("cannot run {}: {e}", python.display()))?;
    anyhow::ensure!(
        out.status.success(),
        "the torch peer failed ({})",
        out.status
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let mut lines = Vec::new();
    for line in stdout.lines().filter(|l| !l.trim().is_empty()) {
        let parts: Vec<&str> = line.split_whitespace().collect();
        let [name, value, _] = parts[..] else {
            anyhow::bail!("the torch peer printed `{line}`, not `name value unit`");
        };
        println!("{}", parts.join(" "));
        lines.push(PeerLine {
            name: name.to_string(),
            value: value.to_string(),
        });
    }
    Ok(lines)
}

/// The value of the peer's line `name`.
pub fn text<'a>(lines: &'a [PeerLine], name: &str) -> anyhow::Result<&'a str> {
    lines
        .iter()
        .find(|l| l.name == name)
        .map(|l| l.value.as_str())
        .ok_or_else(|| anyhow::anyhow!("the torch peer printed no `{name}` line"))
}

/// The number on the peer's line `name`.
pub fn figure(lines: &[PeerLine], name: &str) -> anyhow::Result<f64> {
    let value = text(lines, name)?;
    value
        .parse()
        .map_err(|_| anyhow::anyhow!("the torch peer's `{name}` is `{value}`, not a number"))
}
