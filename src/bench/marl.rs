//! `skillgraph bench marl`: local-MADDPG training-loop speed at the paper table's settings — one
//! 200-step episode plus 20 updates of batch 512 — for flocking, adversarial and the reference's
//! net; with `--peer torch`, the same update in PyTorch (`bench/peer/torch_maddpg.py`) at the
//! library's and the reference's adversarial networks, and the ratios of the two.

use std::path::PathBuf;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::peer::{self, Peer};
use crate::marl::buffer::Batch;
use crate::marl::maddpg::{
    GradientEngine, LearnerState, LocalMaddpg, MaddpgConfig, ADVERSARIAL_NET, FLOCKING_NET,
    REFERENCE_ADVERSARIAL_NET,
};
use crate::marl::mlp::{Mlp, NetShape};
use crate::marl::train::{
    TrainConfig, Trainer, PAPER_EPISODES_ADVERSARIAL, PAPER_EPISODES_FLOCKING,
};
use crate::sim::SimConfig;

/// Reference per-episode times on this machine class (measured: torch, 2 threads, 200 steps + 20
/// updates): flocking 0.30 s, adversarial 0.84 s (hidden 256 × 3).
const REF_FLOCKING_EPISODE_S: f64 = 0.30;
const REF_ADVERSARIAL_EPISODE_S: f64 = 0.84;
/// Reference cost of one update of batch 512 (measured): flocking 3.7 ms, adversarial hidden 256 12 ms.
const REF_FLOCKING_UPDATE_MS: f64 = 3.7;
const REF_ADVERSARIAL_UPDATE_MS: f64 = 12.0;
/// Skills per family in the paper library (docs/model.md#classes-and-entity-samples: 2 environments × 8 tasks).
const LIBRARY_SKILLS_PER_FAMILY: f64 = 16.0;
/// `/proc/self/stat` reports CPU time in USER_HZ ticks, fixed at 100 on Linux.
const USER_HZ: f64 = 100.0;
/// The adversarial task of the adversarial figures (and of the peer's shapes).
const ADVERSARIAL_TASK: [f64; 5] = [1.0, 0.0, 1.0, 3.0, 0.3];
/// The PyTorch peer, run with `python -c` so it does not depend on the working directory.
const TORCH_PEER: &str = include_str!("../../bench/peer/torch_maddpg.py");
/// The networks whose update is timed beside the peer's: the library's and the reference's
/// adversarial networks.
const PEER_NETS: [NetShape; 2] = [ADVERSARIAL_NET, REFERENCE_ADVERSARIAL_NET];
/// Updates per timed run of an update figure (ours and the peer's), after as many warm-up ones
/// as [`PEER_WARMUP`].
const PEER_UPDATES: usize = 50;
const PEER_WARMUP: usize = 10;

#[derive(Debug, clap::Args)]
pub struct MarlBenchArgs {
    /// Timed episodes per figure (each one 200-step episode plus 20 updates), after one warm-up.
    #[arg(long, default_value_t = 10)]
    pub episodes: usize,
    /// Timed runs per figure; the fastest is reported (the machine is shared).
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
    /// Skip the (slow) figure at the reference's adversarial network, hidden 256 × 3.
    #[arg(long)]
    pub skip_h256: bool,
    /// After our figures, time the same update (batch 512) at the adversarial 128 × 2 and 256 × 3
    /// networks, ours and a peer implementation's, and print the ratios (torch:
    /// `bench/peer/torch_maddpg.py`; set up with `bench/peer/setup.sh`).
    #[arg(long, value_enum)]
    pub peer: Option<Peer>,
    /// Python interpreter that runs the peer.
    #[arg(long, default_value = "bench/peer/.venv/bin/python")]
    pub peer_python: PathBuf,
}

/// Process CPU time (user + system) in seconds, where the platform reports it.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / USER_HZ)
}

struct Figures {
    episode_s: f64,
    cpu_s: Option<f64>,
    env_steps_per_s: f64,
    updates_per_s: f64,
    update_ms: f64,
    rollout_steps_per_s: f64,
}

/// The fastest of `repeats` runs of [`measure_once`].
fn measure(
    family: &str,
    task: &[f64],
    net: NetShape,
    args: &MarlBenchArgs,
) -> anyhow::Result<Figures> {
    measure_with(family, task, net, args, GradientEngine::default())
}

fn measure_with(
    family: &str,
    task: &[f64],
    net: NetShape,
    args: &MarlBenchArgs,
    engine: GradientEngine,
) -> anyhow::Result<Figures> {
    let mut best: Option<Figures> = None;
    for _ in 0..args.repeats {
        let f = measure_once(family, task, net, args.episodes, engine)?;
        if best.as_ref().is_none_or(|b| f.episode_s < b.episode_s) {
            best = Some(f);
        }
    }
    best.ok_or_else(|| anyhow::anyhow!("--repeats must be at least 1"))
}

fn measure_once(
    family: &str,
    task: &[f64],
    net: NetShape,
    episodes: usize,
    engine: GradientEngine,
) -> anyhow::Result<Figures> {
    let sim = SimConfig::from_features(&[1.0, 6.0], family, task)?;
    let mut config = TrainConfig::paper(sim.family());
    config.maddpg.actor = net;
    config.maddpg.critic = net;
    config.maddpg.gradient_engine = engine;
    config.episodes = episodes + 1;
    let mut trainer = Trainer::new(sim, config)?;
    trainer.train_round()?;
    let (cpu0, start) = (cpu_seconds(), Instant::now());
    let (mut steps, mut updates, mut rollout_s, mut update_s) = (0usize, 0usize, 0.0, 0.0);
    while !trainer.finished() {
        let log = trainer.train_round()?;
        steps += log.env_steps;
        updates += log.updates;
        rollout_s += log.rollout_s;
        update_s += log.update_s;
    }
    let wall = start.elapsed().as_secs_f64();
    let cpu = cpu_seconds()
        .zip(cpu0)
        .map(|(b, a)| (b - a) / episodes as f64);
    Ok(Figures {
        episode_s: wall / episodes as f64,
        cpu_s: cpu,
        env_steps_per_s: steps as f64 / wall,
        updates_per_s: updates as f64 / wall,
        update_ms: 1e3 * update_s / updates.max(1) as f64,
        rollout_steps_per_s: steps as f64 / rollout_s,
    })
}

/// Prints one figure per line; `reference` describes the reference figures compared against.
fn report(name: &str, f: &Figures, ref_episode_s: f64, ref_update_ms: f64, reference: &str) {
    println!("marl_{name}_episode_s {:.4} s", f.episode_s);
    if let Some(cpu) = f.cpu_s {
        println!("marl_{name}_episode_cpu_s {cpu:.4} s");
    }
    println!(
        "marl_{name}_speedup_vs_reference {:.1} x ({reference}: {ref_episode_s} s/episode)",
        ref_episode_s / f.episode_s
    );
    println!(
        "marl_{name}_env_steps_per_s {:.0} steps/s",
        f.env_steps_per_s
    );
    println!("marl_{name}_updates_per_s {:.0} updates/s", f.updates_per_s);
    println!(
        "marl_{name}_update_ms {:.2} ms ({reference}: {ref_update_ms} ms)",
        f.update_ms
    );
    println!(
        "marl_{name}_rollout_env_steps_per_s {:.0} steps/s",
        f.rollout_steps_per_s
    );
}

/// A learner of the adversarial family's shapes with `net`, and a fixed random minibatch of the
/// paper's size.
fn update_case(net: NetShape, seed: u64) -> anyhow::Result<(LocalMaddpg, Batch)> {
    let sim = SimConfig::from_features(&[1.0, 6.0], "adversarial", &ADVERSARIAL_TASK)?;
    let (od, ad) = (sim.obs_dim(), crate::sim::ACT_DIM);
    let config = MaddpgConfig::paper(net);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let state = LearnerState::init(od, ad, &config, &mut rng);
    let n = config.batch_size;
    let mut uniform =
        |len: usize| -> Vec<f32> { (0..len).map(|_| rng.random_range(-1.0..1.0)).collect() };
    let batch = Batch {
        size: n,
        obs: uniform(n * od),
        act: uniform(n * ad),
        rew: uniform(n),
        next_obs: uniform(n * od),
        done: (0..n).map(|i| f32::from(i % 20 == 0)).collect(),
    };
    Ok((LocalMaddpg::new(config, state)?, batch))
}

/// The median over `repeats` runs of the mean time of one update, in ms.
fn own_update_ms(learner: &mut LocalMaddpg, batch: &Batch, repeats: usize) -> anyhow::Result<f64> {
    for _ in 0..PEER_WARMUP {
        learner.update(batch)?;
    }
    let mut runs = Vec::with_capacity(repeats);
    for _ in 0..repeats {
        let start = Instant::now();
        for _ in 0..PEER_UPDATES {
            learner.update(batch)?;
        }
        runs.push(1e3 * start.elapsed().as_secs_f64() / PEER_UPDATES as f64);
    }
    runs.sort_by(f64::total_cmp);
    Ok(runs[runs.len() / 2])
}

/// A network's parameter shapes as the peer writes them: `out×in,out` per layer, `fc1` first
/// (`256x30,256,256x256,256,…`).
fn shapes_text(net: &Mlp) -> String {
    let layers: Vec<String> = net
        .layers()
        .iter()
        .map(|l| format!("{}x{},{}", l.out_dim(), l.in_dim(), l.out_dim()))
        .collect();
    layers.join(",")
}

/// The name suffix of a network's figures: `h256x3`.
fn net_suffix(net: NetShape) -> String {
    format!("h{}x{}", net.hidden, net.layers)
}

/// The peer's arguments for these learners: their widths, batch and networks, and the shapes the
/// peer must have built (it fails otherwise).
fn peer_args(learners: &[(NetShape, LocalMaddpg, Batch)], repeats: usize) -> Vec<String> {
    let (_, first, batch) = &learners[0];
    let nets: Vec<String> = learners
        .iter()
        .map(|(n, ..)| n.hidden.to_string() + "x" + &n.layers.to_string())
        .collect();
    let mut args: Vec<String> = [
        ("--obs", first.actor().input_dim()),
        ("--act", first.actor().output_dim()),
        ("--batch", batch.size),
        ("--updates", PEER_UPDATES),
        ("--warmup", PEER_WARMUP),
        ("--repeats", repeats),
        (
            "--threads",
            std::thread::available_parallelism().map_or(1, usize::from),
        ),
    ]
    .into_iter()
    .flat_map(|(flag, v)| [flag.to_string(), v.to_string()])
    .collect();
    args.extend(["--nets".to_string(), nets.join(",")]);
    for (net, learner, _) in learners {
        for (role, mlp) in [("actor", learner.actor()), ("critic", learner.critic())] {
            let name = format!("torch_maddpg_{role}_shapes_{}", net_suffix(*net));
            args.extend([
                "--expect".to_string(),
                format!("{name}={}", shapes_text(mlp)),
            ]);
        }
    }
    args
}

/// Our update and the peer's at [`PEER_NETS`], timed one after the other, and their ratios.
fn run_peer(args: &MarlBenchArgs) -> anyhow::Result<()> {
    let mut learners = Vec::new();
    for (k, net) in PEER_NETS.into_iter().enumerate() {
        let (learner, batch) = update_case(net, 100 + k as u64)?;
        learners.push((net, learner, batch));
    }
    let mut own = Vec::new();
    for (net, learner, batch) in &mut learners {
        let ms = own_update_ms(learner, batch, args.repeats)?;
        println!("marl_update_ms_{} {ms:.3} ms", net_suffix(*net));
        own.push(ms);
    }
    let lines = peer::run(
        &args.peer_python,
        TORCH_PEER,
        &peer_args(&learners, args.repeats),
    )?;
    for ((net, ..), ours) in learners.iter().zip(own) {
        let suffix = net_suffix(*net);
        let theirs = peer::figure(&lines, &format!("torch_maddpg_update_ms_{suffix}"))?;
        println!("marl_update_ratio_vs_torch_{suffix} {:.2} x", theirs / ours);
    }
    Ok(())
}

pub fn run(args: MarlBenchArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.episodes > 0, "--episodes must be at least 1");
    anyhow::ensure!(args.repeats > 0, "--repeats must be at least 1");
    if args.peer.is_some() {
        peer::check_python(&args.peer_python)?;
    }
    // The two gradient engines side by side, same run, same settings (flocking net).
    for engine in [GradientEngine::Candle, GradientEngine::Manual] {
        let f = measure_with(
            "flocking",
            &[1.0, 0.0, 0.4, 3.0],
            FLOCKING_NET,
            &args,
            engine,
        )?;
        let name = match engine {
            GradientEngine::Candle => "candle",
            GradientEngine::Manual => "manual",
        };
        println!("marl_flocking_update_ms_{name} {:.2} ms", f.update_ms);
        println!("marl_flocking_episode_s_{name} {:.4} s", f.episode_s);
    }
    let flocking = measure("flocking", &[1.0, 0.0, 0.4, 3.0], FLOCKING_NET, &args)?;
    report(
        "flocking",
        &flocking,
        REF_FLOCKING_EPISODE_S,
        REF_FLOCKING_UPDATE_MS,
        "reference, same settings",
    );
    let adversarial = measure("adversarial", &ADVERSARIAL_TASK, ADVERSARIAL_NET, &args)?;
    report(
        "adversarial",
        &adversarial,
        REF_ADVERSARIAL_EPISODE_S,
        REF_ADVERSARIAL_UPDATE_MS,
        "reference at its own 256 × 3 network",
    );
    if !args.skip_h256 {
        let h256 = measure(
            "adversarial",
            &ADVERSARIAL_TASK,
            REFERENCE_ADVERSARIAL_NET,
            &args,
        )?;
        report(
            "adversarial_h256",
            &h256,
            REF_ADVERSARIAL_EPISODE_S,
            REF_ADVERSARIAL_UPDATE_MS,
            "reference, same settings",
        );
    }
    let minutes = LIBRARY_SKILLS_PER_FAMILY
        * (PAPER_EPISODES_FLOCKING as f64 * flocking.episode_s
            + PAPER_EPISODES_ADVERSARIAL as f64 * adversarial.episode_s)
        / 60.0;
    println!("library_train_minutes_estimate {minutes:.1} min (one job; `skillgraph library train` reports the measured time)");
    if let Some(Peer::Torch) = args.peer {
        run_peer(&args)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The peer declares (without torch) the shapes of the networks it times; they are the
    /// learner's, weight and bias of every layer (bench/peer/test_torch_maddpg.py checks that its
    /// torch networks have the declared shapes).
    #[test]
    fn the_peers_networks_have_the_learners_shapes() {
        let learners: Vec<_> = PEER_NETS
            .into_iter()
            .map(|net| {
                let (learner, batch) = update_case(net, 1).unwrap();
                (net, learner, batch)
            })
            .collect();
        let mut args = peer_args(&learners, 1);
        args.push("--shapes-only".to_string());
        let python = std::env::var_os("PYTHON").unwrap_or_else(|| "python3".into());
        let out = std::process::Command::new(&python)
            .arg("-c")
            .arg(TORCH_PEER)
            .args(&args)
            .output()
            .expect("python3 runs the peer's shape declaration (no torch needed)");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            out.status.success(),
            "the peer rejected our shapes: {stderr}"
        );
        let stdout = String::from_utf8_lossy(&out.stdout);
        for (net, learner, _) in &learners {
            for (role, mlp) in [("actor", learner.actor()), ("critic", learner.critic())] {
                let want = format!(
                    "torch_maddpg_{role}_shapes_{} {} shapes",
                    net_suffix(*net),
                    shapes_text(mlp)
                );
                assert!(stdout.lines().any(|l| l == want), "no `{want}` in {stdout}");
            }
        }
        let wrong = std::process::Command::new(&python)
            .arg("-c")
            .arg(TORCH_PEER)
            .args(&args)
            .args(["--expect", "torch_maddpg_actor_shapes_h256x3=256x9,256"])
            .output()
            .expect("python3 runs the peer");
        assert!(
            !wrong.status.success(),
            "the peer accepted shapes that are not its own"
        );
        assert_eq!(learners[1].2.size, 512, "the paper's minibatch");
        assert_eq!(
            learners[1].1.actor().layers().len(),
            4,
            "256 × 3: four layers"
        );
    }
}
