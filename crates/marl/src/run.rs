//! One complete skill-training run, shared by the CLI, the library trainer and refine jobs and by
//! local-MADDPG and MAPPO alike ([`TrainingRun`]): rounds until the episode budget, checkpoints,
//! optional probe evaluations (keeping the best policy by its bar and evaluation score), then the
//! skill, its training record, its curve and its final evaluation.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};
use serde_json::json;

use skillgraph_sim::{Boundary, SimConfig};

use crate::bars;
use crate::curve::Curve;
use crate::evaluate::{evaluate, EvalConfig, Evaluation};
use crate::mlp::Mlp;
use crate::skill::Skill;
use crate::train::{RoundLog, Trainer};
use crate::MarlError;

/// Seed of the first probe episode: disjoint from the final evaluation's 200…219, so choosing
/// the best probe does not tune on the reported figures.
pub const PROBE_FIRST_SEED: u64 = 100;

/// Periodic short evaluations during training.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Probe {
    /// Evaluate after every this many episodes (and at the end).
    pub every: usize,
    pub eval: EvalConfig,
    /// Ship the probed policy with the best [`Evaluation::score`] instead of the last one.
    pub keep_best: bool,
    /// Rank probes by the bars of this arena first (`bars::check`): a probe that passes beats
    /// one that does not, then the higher score decides. `None`: the score alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rank_by_bar: Option<Boundary>,
}

impl Probe {
    /// `episodes` deterministic episodes every `every` episodes, seeds from [`PROBE_FIRST_SEED`].
    pub fn new(every: usize, episodes: usize, keep_best: bool) -> Self {
        let eval = EvalConfig {
            episodes,
            first_seed: PROBE_FIRST_SEED,
            ..EvalConfig::default()
        };
        Self {
            every,
            eval,
            keep_best,
            rank_by_bar: None,
        }
    }

    /// How this probe ranks `evaluation`: (passes the bar, score), compared in that order.
    pub fn rank(&self, evaluation: &Evaluation) -> Rank {
        Rank {
            passes: self
                .rank_by_bar
                .is_some_and(|b| bars::check(evaluation, b).passed),
            score: evaluation.score(),
        }
    }
}

/// A probe's standing: a policy that passes its bar first, then the higher score.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rank {
    pub passes: bool,
    pub score: f64,
}

impl Rank {
    pub fn beats(&self, other: &Rank) -> bool {
        (self.passes, self.score) > (other.passes, other.score)
    }
}

/// Where and how to checkpoint and evaluate.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Trainer checkpoint (networks, targets or critic, Adam) written every `checkpoint_every`
    /// episodes and at the end.
    pub checkpoint: Option<PathBuf>,
    pub eval: EvalConfig,
    pub probe: Option<Probe>,
    /// Free-form provenance stored in the skill's `training` metadata (e.g. the base skill).
    pub provenance: Option<serde_json::Value>,
}

/// One probe evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProbePoint {
    pub episode: usize,
    pub evaluation: Evaluation,
}

/// What a finished run produced.
#[derive(Debug, Clone)]
pub struct TrainedSkill {
    pub skill: Skill,
    pub curve: Curve,
    pub evaluation: Evaluation,
    pub probes: Vec<ProbePoint>,
    /// The episode whose policy was shipped (the last one unless a better probe was kept).
    pub selected_episode: usize,
    pub episodes: usize,
    pub train_s: f64,
}

/// A training run the loop of [`run_while`] drives: rounds until its episode budget, its current
/// policy as a skill, its checkpoint. local-MADDPG's [`Trainer`] and MAPPO's
/// [`crate::mappo::train::MappoTrainer`] are the two.
pub trait TrainingRun {
    /// The algorithm's name in a skill's training record.
    const ALGORITHM: &'static str;

    /// One round of episodes and the updates they feed.
    fn train_round(&mut self) -> Result<RoundLog, MarlError>;
    fn episodes_done(&self) -> usize;
    /// The episode budget is spent.
    fn finished(&self) -> bool;
    /// Episodes between checkpoints.
    fn checkpoint_every(&self) -> usize;
    fn sim(&self) -> &SimConfig;
    /// The current deterministic actor.
    fn actor(&self) -> &Mlp;
    /// The current policy as a shippable skill (no trainer state) with `training` as its record.
    fn skill(&self, training: serde_json::Value) -> Skill;
    /// Writes the full trainer state to `path`, with `training` as its record.
    fn save_checkpoint(&self, path: &Path, training: &serde_json::Value) -> Result<(), MarlError>;
    /// The run's settings in the training record: `config`, and whatever else the algorithm
    /// records.
    fn settings(&self) -> serde_json::Map<String, serde_json::Value>;
    /// The policy before the first round is a candidate too (a behaviour-cloned warm start).
    fn probes_before_training(&self) -> bool {
        false
    }
}

impl TrainingRun for Trainer {
    const ALGORITHM: &'static str = "local-maddpg";

    fn train_round(&mut self) -> Result<RoundLog, MarlError> {
        Trainer::train_round(self)
    }

    fn episodes_done(&self) -> usize {
        Trainer::episodes_done(self)
    }

    fn finished(&self) -> bool {
        Trainer::finished(self)
    }

    fn checkpoint_every(&self) -> usize {
        self.config().checkpoint_every
    }

    fn sim(&self) -> &SimConfig {
        Trainer::sim(self)
    }

    fn actor(&self) -> &Mlp {
        self.learner().actor()
    }

    fn skill(&self, training: serde_json::Value) -> Skill {
        Trainer::skill(self, training, false)
    }

    fn save_checkpoint(&self, path: &Path, training: &serde_json::Value) -> Result<(), MarlError> {
        Trainer::skill(self, training.clone(), true).save(path)
    }

    fn settings(&self) -> serde_json::Map<String, serde_json::Value> {
        serde_json::Map::from_iter([("config".to_string(), json!(self.config()))])
    }

    fn probes_before_training(&self) -> bool {
        self.config().imitation.is_some()
    }
}

/// The training record of a skill: the algorithm and its settings, the simulator, how far the
/// run got, which episode's policy it is and the caller's provenance.
fn training_meta<R: TrainingRun>(
    run: &R,
    opts: &RunOptions,
    train_s: f64,
    episode: usize,
) -> serde_json::Value {
    let mut meta = serde_json::Map::from_iter([
        ("algorithm".to_string(), json!(R::ALGORITHM)),
        ("episodes".to_string(), json!(run.episodes_done())),
        ("selected_episode".to_string(), json!(episode)),
        ("train_seconds".to_string(), json!(train_s)),
        ("sim".to_string(), json!(run.sim())),
        ("provenance".to_string(), json!(opts.provenance)),
    ]);
    meta.extend(run.settings());
    serde_json::Value::Object(meta)
}

/// Trains until the configured episodes are done, calling `on_round` after every round.
pub fn run<R: TrainingRun>(
    run: R,
    opts: &RunOptions,
    mut on_round: impl FnMut(&RoundLog),
) -> Result<TrainedSkill, MarlError> {
    run_while(run, opts, |log| {
        on_round(log);
        true
    })
}

/// Like [`run`], but stops with [`MarlError::Cancelled`] as soon as `on_round` returns false.
pub fn run_while<R: TrainingRun>(
    mut run: R,
    opts: &RunOptions,
    mut on_round: impl FnMut(&RoundLog) -> bool,
) -> Result<TrainedSkill, MarlError> {
    let started = Instant::now();
    let mut curve = Curve::default();
    let mut probes = Vec::new();
    let mut best: Option<(Rank, usize, Skill)> = None;
    let every = run.checkpoint_every().max(1);
    let crossed = |before: usize, after: usize, step: usize| before / step != after / step;
    // A warm-started policy (behaviour cloning) is a candidate too: probe it before training.
    if let (Some(probe), true) = (&opts.probe, run.probes_before_training()) {
        let evaluation = evaluate(run.actor(), run.sim(), &probe.eval, None)?;
        probes.push(ProbePoint {
            episode: 0,
            evaluation,
        });
        if probe.keep_best {
            let meta = training_meta(&run, opts, 0.0, 0);
            best = Some((probe.rank(&evaluation), 0, run.skill(meta)));
        }
    }
    while !run.finished() {
        let before = run.episodes_done();
        let log = run.train_round()?;
        if !on_round(&log) {
            return Err(MarlError::Cancelled);
        }
        curve.push(log);
        let (done, finished) = (run.episodes_done(), run.finished());
        if let Some(probe) = &opts.probe {
            if crossed(before, done, probe.every.max(1)) || finished {
                let evaluation = evaluate(run.actor(), run.sim(), &probe.eval, None)?;
                probes.push(ProbePoint {
                    episode: done,
                    evaluation,
                });
                let rank = probe.rank(&evaluation);
                if probe.keep_best && best.as_ref().is_none_or(|(r, _, _)| rank.beats(r)) {
                    let meta = training_meta(&run, opts, started.elapsed().as_secs_f64(), done);
                    best = Some((rank, done, run.skill(meta)));
                }
            }
        }
        if let Some(path) = &opts.checkpoint {
            if crossed(before, done, every) || finished {
                let meta = training_meta(&run, opts, started.elapsed().as_secs_f64(), done);
                run.save_checkpoint(path, &meta)?;
            }
        }
    }
    let train_s = started.elapsed().as_secs_f64();
    let (skill, selected_episode) = match best {
        Some((_, episode, mut skill)) => {
            skill.meta.training = training_meta(&run, opts, train_s, episode);
            (skill, episode)
        }
        None => {
            let done = run.episodes_done();
            (run.skill(training_meta(&run, opts, train_s, done)), done)
        }
    };
    let evaluation = evaluate(&skill.actor, run.sim(), &opts.eval, None)?;
    Ok(TrainedSkill {
        skill,
        curve,
        evaluation,
        probes,
        selected_episode,
        episodes: run.episodes_done(),
        train_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::evaluate::{FlockingEval, MeanStd};

    fn flock(order: f64, reward: f64) -> Evaluation {
        let m = |mean| MeanStd { mean, std: 0.0 };
        Evaluation::Flocking(FlockingEval {
            episodes: 5,
            steps: 500,
            window: 100,
            d_ref: 0.4,
            distance_error: m(0.08),
            distance_error_ratio: m(0.2),
            order: m(order),
            distance_metric: m(0.3),
            reward: m(reward),
        })
    }

    #[test]
    fn a_probe_ranked_by_the_bar_prefers_a_passing_policy_over_a_higher_return() {
        // Fixed arena: order bar 0.75. The higher return misses it, the lower one passes.
        let (missing, passing) = (flock(0.70, -2.4), flock(0.80, -3.7));
        let by_bar = Probe {
            rank_by_bar: Some(Boundary::Fixed),
            ..Probe::new(100, 5, true)
        };
        assert!(by_bar.rank(&passing).beats(&by_bar.rank(&missing)));
        assert!(!by_bar.rank(&missing).beats(&by_bar.rank(&passing)));
        // Both passing (or both missing): the return decides.
        assert!(by_bar.rank(&flock(0.9, -2.0)).beats(&by_bar.rank(&passing)));
        let by_score = Probe::new(100, 5, true);
        assert!(by_score.rank(&missing).beats(&by_score.rank(&passing)));
    }
}
