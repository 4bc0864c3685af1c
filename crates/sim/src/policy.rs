//! Policies that drive the learning rows without a trained network: uniform random actions and
//! hand-written scripted controllers (baselines, demos, benchmarks), each a [`Controller`].

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::config::{SimConfig, Task};

/// An action function: reads all rows' observations (n_agents × obs_dim) and writes all rows'
/// actions (n_agents × 2, in [−1, 1]); the env reads only the learning rows.
pub type Controller = Box<dyn FnMut(&[f32], &mut [f32]) + Send>;

/// Uniform random actions in [−1, 1]² from a seeded stream.
pub fn random(seed: u64) -> impl FnMut(&[f32], &mut [f32]) + Send {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    move |_obs, actions| {
        for a in actions.iter_mut() {
            *a = rng.random_range(-1.0f32..=1.0);
        }
    }
}

/// Flocking controller gains of [`scripted`]: spring towards d_ref along each neighbour, plus
/// velocity matching with the neighbours' mean.
const SCRIPTED_SPRING: f32 = 3.0;
const SCRIPTED_ALIGN: f32 = 2.0;

/// A scripted controller that acts from observations only. Flocking: a spring towards d_ref
/// with each observed neighbour plus velocity matching. Adversarial: red's own rule (docs/simulator.md#the-scripted-red-team, the
/// configured `red.model`) against the nearest observed enemy, clipped to green's [−1, 1].
pub fn scripted(cfg: &SimConfig) -> impl FnMut(&[f32], &mut [f32]) + Send {
    let obs_dim = cfg.obs_dim();
    let n_h = cfg.n_h;
    let mut task = cfg.task.clone();
    if let Task::Adversarial(a) = &mut task {
        // Red's rule at full strength, whatever a training curriculum does to red.
        a.red.strength = 1.0;
    }
    move |obs, actions| {
        for (o, a) in obs.chunks_exact(obs_dim).zip(actions.chunks_exact_mut(2)) {
            let slot = |s: usize| [o[4 + 4 * s], o[5 + 4 * s], o[6 + 4 * s], o[7 + 4 * s]];
            let present = |e: [f32; 4]| e.iter().any(|&x| x != 0.0);
            let mut f = [0.0f32; 2];
            match &task {
                Task::Flocking(p) => {
                    let d_ref = p.d_ref as f32;
                    let (mut dv, mut count) = ([0.0f32; 2], 0.0f32);
                    for e in (0..n_h).map(slot).take_while(|&e| present(e)) {
                        let d = (e[0] * e[0] + e[1] * e[1]).sqrt().max(1e-6);
                        let pull = SCRIPTED_SPRING * (d - d_ref) / d;
                        f[0] += pull * e[0];
                        f[1] += pull * e[1];
                        dv[0] += e[2];
                        dv[1] += e[3];
                        count += 1.0;
                    }
                    if count > 0.0 {
                        f[0] += SCRIPTED_ALIGN * dv[0] / count;
                        f[1] += SCRIPTED_ALIGN * dv[1] / count;
                    }
                }
                Task::Adversarial(p) => {
                    let e = slot(n_h / 2);
                    if present(e) {
                        let v = [f64::from(o[2]), f64::from(o[3])];
                        let v_k = [v[0] + f64::from(e[2]), v[1] + f64::from(e[3])];
                        let g = p.red.force([f64::from(e[0]), f64::from(e[1])], v, v_k);
                        f = [g[0] as f32, g[1] as f32];
                    }
                }
            }
            a[0] = f[0].clamp(-1.0, 1.0);
            a[1] = f[1].clamp(-1.0, 1.0);
        }
    }
}
