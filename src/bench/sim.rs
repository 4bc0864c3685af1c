//! `skillgraph bench sim`: simulator steps/s — flocking 50 agents and adversarial 50 v 50 in one
//! environment and in a batch of 64, and agent-steps/s for N = 50 … 5 000 (flocking) to show
//! the scaling. Random green actions (drawn before timing, cycled), scripted red, after warm-up;
//! each figure is the best of `--repeats` timed runs, so a busy shared machine disturbs it less.

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::sim::{BatchEnv, Env, SimConfig};

#[derive(Debug, clap::Args)]
pub struct SimBenchArgs {
    /// Timed steps per single-environment figure (the reference measured 2 000).
    #[arg(long, default_value_t = 2000)]
    pub steps: u32,
    /// Untimed steps first.
    #[arg(long, default_value_t = 200)]
    pub warmup: u32,
    /// Environments in the batch figures.
    #[arg(long, default_value_t = 64)]
    pub batch: usize,
    /// Largest N of the scaling figures.
    #[arg(long, default_value_t = 5000)]
    pub max_agents: usize,
    /// Timed runs per figure; the best is reported.
    #[arg(long, default_value_t = 5)]
    pub repeats: u32,
}

/// Distinct random action blocks cycled through, so the timing measures the simulator rather
/// than the random number generator.
const ACTION_POOL: usize = 64;

fn action_pool(len: usize, seed: u64) -> Vec<Vec<f32>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..ACTION_POOL)
        .map(|_| (0..len).map(|_| rng.random_range(-1.0f32..=1.0)).collect())
        .collect()
}

/// Steps/s of one environment, resetting whenever an episode ends (as the reference loop).
fn single(cfg: &SimConfig, warmup: u32, steps: u32, repeats: u32) -> anyhow::Result<f64> {
    let mut env = Env::new(cfg.clone())?;
    let pool = action_pool(env.n_agents() * env.act_dim(), 7);
    let mut seed = 0;
    env.reset(seed);
    let mut run = |env: &mut Env, count: u32| {
        for k in 0..count as usize {
            if env.done() {
                seed += 1;
                env.reset(seed);
            }
            env.step(&pool[k % ACTION_POOL]);
        }
    };
    run(&mut env, warmup);
    Ok(best_of(repeats, || {
        let start = Instant::now();
        run(&mut env, steps);
        f64::from(steps) / start.elapsed().as_secs_f64()
    }))
}

fn best_of(repeats: u32, mut rate: impl FnMut() -> f64) -> f64 {
    (0..repeats.max(1)).map(|_| rate()).fold(0.0, f64::max)
}

/// Environment-steps/s of a batch stepped in parallel.
fn batch(
    cfg: &SimConfig,
    count: usize,
    warmup: u32,
    steps: u32,
    repeats: u32,
) -> anyhow::Result<f64> {
    let mut envs = BatchEnv::new(cfg.clone(), count)?;
    let block = envs.env(0).n_agents() * envs.env(0).act_dim();
    let pool = action_pool(block * count, 11);
    let seeds: Vec<u64> = (0..count as u64).collect();
    envs.reset(&seeds);
    let mut next_seed = count as u64;
    let mut run = |envs: &mut BatchEnv, n: u32| {
        for k in 0..n as usize {
            for e in 0..envs.len() {
                if envs.env(e).done() {
                    envs.reset_one(e, next_seed);
                    next_seed += 1;
                }
            }
            envs.step(&pool[k % ACTION_POOL]);
        }
    };
    run(&mut envs, warmup);
    Ok(best_of(repeats, || {
        let start = Instant::now();
        run(&mut envs, steps);
        count as f64 * f64::from(steps) / start.elapsed().as_secs_f64()
    }))
}

pub fn run(args: SimBenchArgs) -> anyhow::Result<()> {
    let flocking = |boundary: f64, length: f64| {
        SimConfig::from_features(&[boundary, length], "flocking", &[1.0, 0.0, 0.6, 3.0])
    };
    let adversarial =
        SimConfig::from_features(&[1.0, 6.0], "adversarial", &[1.0, 0.0, 1.0, 3.0, 0.3])?;
    // The reference's adversarial defaults (docs/simulator.md#state-and-constants, #adversarial-attacks-health-rewards): h = 1.6, v_max 0.8,
    // r_perc 5, n_o 2, r_atta 0.4.
    let mut adversarial_ref =
        SimConfig::from_features(&[1.0, 3.2], "adversarial", &[0.8, 0.0, 1.0, 2.0, 0.4])?;
    adversarial_ref.r_perc = 5.0;
    let (warmup, steps, repeats) = (args.warmup, args.steps, args.repeats);
    let line = |name: &str, value: f64, unit: &str| println!("{name} {value:.0} {unit}");

    line(
        "sim_flocking50_steps_per_s",
        single(&flocking(0.0, 6.0)?, warmup, steps, repeats)?,
        "steps/s",
    );
    line(
        "sim_flocking50_fixed_steps_per_s",
        single(&flocking(1.0, 6.0)?, warmup, steps, repeats)?,
        "steps/s",
    );
    line(
        "sim_adversarial50v50_steps_per_s",
        single(&adversarial, warmup, steps, repeats)?,
        "steps/s",
    );
    line(
        "sim_adversarial50v50_ref_steps_per_s",
        single(&adversarial_ref, warmup, steps, repeats)?,
        "steps/s",
    );

    let batch_steps = (steps / 4).max(50);
    let batch_warmup = (warmup / 4).max(10);
    let name = |family: &str| format!("sim_{family}_batch{}_steps_per_s", args.batch);
    line(
        &name("flocking50"),
        batch(
            &flocking(0.0, 6.0)?,
            args.batch,
            batch_warmup,
            batch_steps,
            repeats,
        )?,
        "env_steps/s",
    );
    line(
        &name("adversarial50v50"),
        batch(&adversarial, args.batch, batch_warmup, batch_steps, repeats)?,
        "env_steps/s",
    );

    // Scaling: constant density (50 agents per 36 m²), periodic arena.
    for n in [50usize, 200, 1000, 5000]
        .into_iter()
        .filter(|&n| n <= args.max_agents)
    {
        let mut cfg = flocking(0.0, 6.0 * (n as f64 / 50.0).sqrt())?;
        cfg.n_agents = n;
        let timed = ((u64::from(steps) * 50 / n as u64) as u32).max(40);
        let rate = single(&cfg, (timed / 10).max(5), timed, repeats)?;
        line(
            &format!("sim_flocking_n{n}_agent_steps_per_s"),
            rate * n as f64,
            "agent_steps/s",
        );
    }
    Ok(())
}
