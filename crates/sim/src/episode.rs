//! One episode's figures (docs/training.md#evaluation): the flocking metrics averaged over its steps, the
//! adversarial outcome, runners that play episodes with any action function — a
//! [`crate::policy::Controller`] or a trained actor — and the summary of several episodes.

use crate::config::Task;
use crate::env::{Env, Outcome};
use crate::metrics::mean_std;
use crate::render::Frame;

/// Averages per-step flocking figures over an episode (docs/training.md#evaluation: over agents and steps).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct FlockingEpisode {
    pub steps: u32,
    /// Mean distance metric.
    pub distance: f64,
    /// Mean |d − d_ref|.
    pub distance_error: f64,
    /// Mean order metric.
    pub order: f64,
    /// Mean per-step reward over the learning agents.
    pub mean_reward: f64,
}

impl FlockingEpisode {
    /// Adds the env's current step.
    pub fn record(&mut self, env: &Env) {
        let g = &env.info().green;
        let k = f64::from(self.steps);
        let mix = |old: f64, new: f64| (old * k + new) / (k + 1.0);
        self.distance = mix(self.distance, g.distance_metric.unwrap_or(0.0));
        self.distance_error = mix(self.distance_error, g.distance_error.unwrap_or(0.0));
        self.order = mix(self.order, g.order);
        self.mean_reward = mix(self.mean_reward, learner_mean_reward(env));
        self.steps += 1;
    }
}

/// Mean reward of the last step over its transition rows (the learning agents).
pub fn learner_mean_reward(env: &Env) -> f64 {
    let (mut sum, mut count) = (0.0, 0usize);
    for (r, &m) in env.rewards().iter().zip(env.transition_mask()) {
        if m {
            sum += f64::from(*r);
            count += 1;
        }
    }
    if count > 0 {
        sum / count as f64
    } else {
        0.0
    }
}

/// The result of one adversarial episode (docs/training.md#evaluation).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct AdversarialEpisode {
    /// Green alive > 0 and red alive = 0.
    pub win: bool,
    pub outcome: Option<Outcome>,
    pub green_alive: u32,
    pub red_alive: u32,
    /// Red agents killed by green.
    pub kills: u32,
    /// Green agents lost.
    pub losses: u32,
    /// (N_green − green alive) / N_green.
    pub self_damage: f64,
    /// Simulated time at the end (at elimination if it ended early), s.
    pub time: f64,
    pub steps: u32,
    /// Health lost to attacks by each team over the episode.
    pub green_damage: f64,
    pub red_damage: f64,
}

impl AdversarialEpisode {
    /// Red health lost / green health lost (`None` if green lost none).
    pub fn exchange_ratio(&self) -> Option<f64> {
        (self.green_damage > 0.0).then(|| self.red_damage / self.green_damage)
    }

    /// Reads the outcome from an env (normally once it is done).
    pub fn from_env(env: &Env) -> Self {
        let info = env.info();
        let n_green = env.n_green() as u32;
        Self {
            win: info.green.alive > 0 && info.red.alive == 0,
            outcome: info.outcome,
            green_alive: info.green.alive,
            red_alive: info.red.alive,
            kills: info.green.kills,
            losses: n_green - info.green.alive,
            self_damage: f64::from(n_green - info.green.alive) / f64::from(n_green),
            time: info.time,
            steps: info.step,
            green_damage: info.green.damage_taken,
            red_damage: info.red.damage_taken,
        }
    }
}

/// The figures of one finished episode.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(tag = "family", rename_all = "lowercase")]
pub enum Episode {
    Flocking(FlockingEpisode),
    Adversarial(AdversarialEpisode),
}

/// Runs one episode from `reset(seed)` until done, calling `on_step` after every step (for
/// recording frames), and returns its metrics.
pub fn run_episode(
    env: &mut Env,
    seed: u64,
    policy: &mut dyn FnMut(&[f32], &mut [f32]),
    mut on_step: impl FnMut(&Env),
) -> Episode {
    env.reset(seed);
    let mut actions = vec![0.0f32; env.n_agents() * env.act_dim()];
    let mut flocking = FlockingEpisode::default();
    while !env.done() {
        policy(env.obs(), &mut actions);
        env.step(&actions);
        flocking.record(env);
        on_step(env);
    }
    match env.config().task {
        Task::Flocking(_) => Episode::Flocking(flocking),
        Task::Adversarial(_) => Episode::Adversarial(AdversarialEpisode::from_env(env)),
    }
}

/// Runs episode 0 from `reset(seed)` like [`run_episode`] and records its frames: the reset
/// state and every `frame_every`-th step (none when `frame_every` is `None`).
pub fn record_episode(
    env: &mut Env,
    seed: u64,
    policy: &mut dyn FnMut(&[f32], &mut [f32]),
    frame_every: Option<u32>,
) -> (Episode, Vec<Frame>) {
    let mut frames = Vec::new();
    env.reset(seed);
    if frame_every.is_some() {
        frames.push(Frame::capture(env));
    }
    let episode = run_episode(env, seed, policy, |env| {
        if frame_every.is_some_and(|k| env.info().step % k == 0) {
            frames.push(Frame::capture(env));
        }
    });
    (episode, frames)
}

/// Runs `count` episodes, episode k from `reset(first_seed + k)`, hands each one's figures to
/// `on_episode(k, seed, &episode)` as it ends, and returns them in order.
pub fn run_episodes(
    env: &mut Env,
    first_seed: u64,
    count: u32,
    policy: &mut dyn FnMut(&[f32], &mut [f32]),
    mut on_episode: impl FnMut(u32, u64, &Episode),
) -> Vec<Episode> {
    (0..count)
        .map(|k| {
            let seed = first_seed + u64::from(k);
            let episode = run_episode(env, seed, policy, |_| {});
            on_episode(k, seed, &episode);
            episode
        })
        .collect()
}

/// Red health lost / green health lost over `episodes` (`None` if green lost none).
pub fn exchange_ratio(episodes: &[AdversarialEpisode]) -> Option<f64> {
    let red: f64 = episodes.iter().map(|e| e.red_damage).sum();
    let green: f64 = episodes.iter().map(|e| e.green_damage).sum();
    (green > 0.0).then(|| red / green)
}

/// One figure's mean and (population) standard deviation over episodes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FigureStat {
    pub name: &'static str,
    pub mean: f64,
    pub std: f64,
}

/// Several episodes' figures: flocking distance, distance error, order and mean reward, or,
/// when any episode is adversarial, the win rate, survivors and kills of the adversarial ones
/// and their [`exchange_ratio`].
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeSummary {
    pub episodes: usize,
    pub figures: Vec<FigureStat>,
    pub adversarial: bool,
    pub exchange_ratio: Option<f64>,
}

/// The [`EpisodeSummary`] of `episodes`.
pub fn summarise(episodes: &[Episode]) -> EpisodeSummary {
    let stat = |name: &'static str, values: Vec<f64>| {
        let (mean, std) = mean_std(&values);
        FigureStat { name, mean, std }
    };
    let mut flocking = Vec::new();
    let mut adversarial = Vec::new();
    for episode in episodes {
        match episode {
            Episode::Flocking(f) => flocking.push(*f),
            Episode::Adversarial(a) => adversarial.push(*a),
        }
    }
    let figures = if adversarial.is_empty() {
        vec![
            stat("distance", flocking.iter().map(|f| f.distance).collect()),
            stat(
                "distance_error",
                flocking.iter().map(|f| f.distance_error).collect(),
            ),
            stat("order", flocking.iter().map(|f| f.order).collect()),
            stat(
                "mean_reward",
                flocking.iter().map(|f| f.mean_reward).collect(),
            ),
        ]
    } else {
        let pick = |f: fn(&AdversarialEpisode) -> f64| adversarial.iter().map(f).collect();
        vec![
            stat("win_rate", pick(|a| f64::from(u8::from(a.win)))),
            stat("green_alive", pick(|a| f64::from(a.green_alive))),
            stat("red_alive", pick(|a| f64::from(a.red_alive))),
            stat("kills", pick(|a| f64::from(a.kills))),
        ]
    };
    EpisodeSummary {
        episodes: episodes.len(),
        figures,
        adversarial: !adversarial.is_empty(),
        exchange_ratio: exchange_ratio(&adversarial),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SimConfig;
    use crate::policy;

    fn flocking_env() -> Env {
        let mut cfg =
            SimConfig::from_features(&[1.0, 6.0], "flocking", &[1.0, 0.0, 0.4, 3.0]).unwrap();
        cfg.n_agents = 6;
        cfg.episode_len = 12;
        Env::new(cfg).unwrap()
    }

    #[test]
    fn run_episodes_seeds_episode_k_with_first_seed_plus_k() {
        let mut env = flocking_env();
        let mut random = policy::random(3);
        let mut seen = Vec::new();
        let episodes = run_episodes(&mut env, 10, 3, &mut random, |k, seed, _| {
            seen.push((k, seed))
        });
        assert_eq!(seen, [(0, 10), (1, 11), (2, 12)]);
        assert_eq!(episodes.len(), 3);
        let mut scripted = policy::scripted(env.config());
        let again = run_episode(&mut env, 11, &mut scripted, |_| {});
        let mut scripted = policy::scripted(env.config());
        let listed = run_episodes(&mut env, 11, 1, &mut scripted, |_, _, _| {});
        assert_eq!(listed, [again]);
    }

    #[test]
    fn record_episode_keeps_the_reset_state_and_every_kth_step() {
        let mut env = flocking_env();
        let mut scripted = policy::scripted(env.config());
        let (episode, frames) = record_episode(&mut env, 5, &mut scripted, Some(4));
        assert_eq!(frames.len(), 1 + 12 / 4);
        let mut scripted = policy::scripted(env.config());
        assert_eq!(episode, run_episode(&mut env, 5, &mut scripted, |_| {}));
        let (_, none) = record_episode(&mut env, 5, &mut scripted, None);
        assert!(none.is_empty());
    }

    #[test]
    fn summary_of_flocking_episodes_is_the_mean_and_spread_of_each_figure() {
        let episode = |distance: f64| {
            Episode::Flocking(FlockingEpisode {
                steps: 10,
                distance,
                distance_error: 0.1,
                order: 0.9,
                mean_reward: -1.0,
            })
        };
        let summary = summarise(&[episode(1.0), episode(3.0)]);
        assert_eq!(summary.episodes, 2);
        assert!(!summary.adversarial);
        assert_eq!(summary.exchange_ratio, None);
        let names: Vec<&str> = summary.figures.iter().map(|f| f.name).collect();
        assert_eq!(
            names,
            ["distance", "distance_error", "order", "mean_reward"]
        );
        assert_eq!(
            (summary.figures[0].mean, summary.figures[0].std),
            (2.0, 1.0)
        );
    }

    #[test]
    fn summary_of_adversarial_episodes_has_the_win_rate_and_exchange_ratio() {
        let episode = |win: bool, red_damage: f64| {
            Episode::Adversarial(AdversarialEpisode {
                win,
                outcome: None,
                green_alive: 4,
                red_alive: u32::from(!win),
                kills: 3,
                losses: 1,
                self_damage: 0.2,
                time: 10.0,
                steps: 100,
                green_damage: 2.0,
                red_damage,
            })
        };
        let summary = summarise(&[episode(true, 6.0), episode(false, 2.0)]);
        assert!(summary.adversarial);
        assert_eq!(summary.figures[0].name, "win_rate");
        assert_eq!(summary.figures[0].mean, 0.5);
        assert_eq!(summary.exchange_ratio, Some(2.0));
    }
}
