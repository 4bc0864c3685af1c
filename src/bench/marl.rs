//! `skillgraph bench marl`: local-MADDPG training-loop speed at the paper table's settings — one
//! 200-step episode plus 20 updates of batch 512 — for flocking, adversarial and the reference's net.

use std::time::Instant;

use crate::marl::maddpg::{
    GradientEngine, ADVERSARIAL_NET, FLOCKING_NET, REFERENCE_ADVERSARIAL_NET,
};
use crate::marl::mlp::NetShape;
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

pub fn run(args: MarlBenchArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.episodes > 0, "--episodes must be at least 1");
    anyhow::ensure!(args.repeats > 0, "--repeats must be at least 1");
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
    let adversarial_task = [1.0, 0.0, 1.0, 3.0, 0.3];
    let adversarial = measure("adversarial", &adversarial_task, ADVERSARIAL_NET, &args)?;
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
            &adversarial_task,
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
    Ok(())
}
