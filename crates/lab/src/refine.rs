//! Refine vs from scratch (the paper's Fig. 7 h and j): train the graph's top-scoring skill
//! further and a fresh policy with the same budget and seed, side by side, and compare the
//! episodes each needs to reach the from-scratch run's final reward (docs/refine.md).

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde_json::json;
use skillgraph_graph::{DecisionConfig, GraphModel, Library, Query};
use skillgraph_marl::refine::{fine_tune, train_from_scratch, RefineSpec, Refined};
use skillgraph_marl::train::RoundLog;
use skillgraph_marl::MarlError;
use skillgraph_plot::{style, Chart, Dash, Series};
use skillgraph_sim::Family;

use crate::{graph_error, InputError};

/// Moving-average window of the episodes-to-threshold comparison, episodes: long enough that
/// one lucky episode does not count as reaching the threshold (docs/refine.md).
pub const DEFAULT_WINDOW: usize = 50;

/// Trailing mean over `window` rounds, from the first full window on: `(episode, mean)`.
pub fn moving_average(points: &[(f64, f64)], window: usize) -> Vec<(f64, f64)> {
    if window == 0 {
        return Vec::new();
    }
    points
        .windows(window)
        .map(|w| {
            let mean = w.iter().map(|p| p.1).sum::<f64>() / window as f64;
            (w[window - 1].0, mean)
        })
        .collect()
}

/// The first episode whose smoothed reward is at least `threshold`.
pub fn episodes_to_threshold(smoothed: &[(f64, f64)], threshold: f64) -> Option<usize> {
    smoothed
        .iter()
        .find(|p| p.1 >= threshold)
        .map(|p| p.0 as usize)
}

/// The skill the graph ranks first for the query among the skills of its family (a base of
/// another family cannot act in the target's simulator), its score and its weights file.
#[derive(Clone, Debug)]
pub struct Base {
    pub skill: String,
    pub score: f64,
    pub path: PathBuf,
}

/// The top-scoring skill of `model` for `query` among the skills of `query.family`, whose weights
/// must lie in `library_dir`.
pub fn top_skill(
    model: &GraphModel,
    library: &Library,
    library_dir: &Path,
    query: &Query,
) -> anyhow::Result<Base> {
    let result = model
        .query(query, &DecisionConfig::default())
        .map_err(graph_error)?;
    let of_family = |skill: &str| {
        let task = library.skill(skill).map(|s| s.task.as_str());
        library
            .tasks
            .iter()
            .any(|t| Some(t.name.as_str()) == task && t.family == query.family)
    };
    let top = result
        .ranking
        .iter()
        .find(|r| of_family(&r.skill))
        .with_context(|| format!("the graph ranks no skill of family {}", query.family))?;
    let weights = library
        .skill(&top.skill)
        .and_then(|s| s.weights.as_ref())
        .map(|w| library_dir.join(w))
        .filter(|p| p.is_file())
        .ok_or_else(|| {
            InputError::new(format!(
                "--library: the top-scoring skill {} has no trained weights in {} (train it with \
                 `skillgraph library train --dir {} --only {}`)",
                top.skill,
                library_dir.display(),
                library_dir.display(),
                top.skill
            ))
        })?;
    Ok(Base {
        skill: top.skill.to_string(),
        score: top.score,
        path: weights,
    })
}

/// One comparison: the query as the user wrote it (for the summary and the chart), both runs'
/// training, the smoothing window and where results go.
pub struct Experiment {
    pub env: String,
    pub family: Family,
    pub task: String,
    /// Both runs' budget and seed (`episodes` set).
    pub spec: RefineSpec,
    pub window: usize,
    pub out: PathBuf,
}

/// What the comparison measured.
pub struct Comparison {
    pub refined: Refined,
    pub scratch: Refined,
    /// The from-scratch run's final smoothed reward.
    pub threshold: f64,
    pub refine_episodes: Option<usize>,
    pub scratch_episodes: Option<usize>,
    /// Refine's episodes to the threshold over scratch's.
    pub ratio: Option<f64>,
    /// The chart written.
    pub png: PathBuf,
}

/// A finished run and its reward per episode.
type Run = (Refined, Vec<(f64, f64)>);

/// Both runs' rewards per episode, trained side by side (one core each); each round is also
/// handed to that run's `progress`.
fn train_both(
    base: &[u8],
    spec: &RefineSpec,
    refine_progress: impl FnMut(&RoundLog) + Send,
    scratch_progress: impl FnMut(&RoundLog) + Send,
) -> anyhow::Result<[Run; 2]> {
    fn run(
        base: Option<&[u8]>,
        spec: &RefineSpec,
        mut progress: impl FnMut(&RoundLog),
    ) -> Result<Run, MarlError> {
        let mut rewards = Vec::new();
        let on_round = |log: &RoundLog| {
            progress(log);
            rewards.push((log.episode as f64, log.reward));
            true
        };
        let refined = match base {
            Some(base) => fine_tune(base, spec, on_round)?,
            None => train_from_scratch(spec, on_round)?,
        };
        Ok((refined, rewards))
    }
    let (refined, scratch) = std::thread::scope(|s| {
        let refined = s.spawn(|| run(Some(base), spec, refine_progress));
        let scratch = run(None, spec, scratch_progress);
        (refined.join().expect("refine thread"), scratch)
    });
    Ok([refined.context("refine")?, scratch.context("from scratch")?])
}

fn write(path: &Path, bytes: impl AsRef<[u8]>) -> anyhow::Result<()> {
    std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))
}

/// Trains both runs from `base` (its skill file's bytes), compares them and writes each run's
/// curve and skill, `refine_vs_scratch.png` and `summary.json` to `experiment.out`.
pub fn run(
    experiment: &Experiment,
    base: &Base,
    base_bytes: &[u8],
    refine_progress: impl FnMut(&RoundLog) + Send,
    scratch_progress: impl FnMut(&RoundLog) + Send,
) -> anyhow::Result<Comparison> {
    let Experiment {
        env,
        family,
        task,
        spec,
        window,
        out,
    } = experiment;
    let (window, episodes) = (*window, spec.episodes.unwrap_or(0));
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let [(refined, refine_rewards), (scratch, scratch_rewards)] =
        train_both(base_bytes, spec, refine_progress, scratch_progress)
            .with_context(|| format!("training from {}", base.skill))?;

    let refine_smooth = moving_average(&refine_rewards, window);
    let scratch_smooth = moving_average(&scratch_rewards, window);
    let threshold = scratch_smooth.last().expect("window ≤ episodes").1;
    let refine_n = episodes_to_threshold(&refine_smooth, threshold);
    let scratch_n = episodes_to_threshold(&scratch_smooth, threshold);
    let ratio = match (refine_n, scratch_n) {
        (Some(r), Some(s)) => Some(r as f64 / s as f64),
        _ => None,
    };

    for (stem, run) in [("refine", &refined), ("scratch", &scratch)] {
        write(&out.join(format!("{stem}.curve.csv")), &run.curve_csv)?;
        write(&out.join(format!("{stem}.safetensors")), &run.skill_bytes)?;
    }
    let png = out.join("refine_vs_scratch.png");
    let line = [(window as f64, threshold), (episodes as f64, threshold)];
    let refine_name = format!("refined from {} (moving average {window})", base.skill);
    let scratch_name = format!("from scratch (moving average {window})");
    let series = [
        Series::new(&refine_name, &refine_smooth).color(style::color(0)),
        Series::new(&scratch_name, &scratch_smooth).color(style::color(1)),
        Series::new("threshold: final from-scratch reward", &line)
            .color(style::GREY)
            .dash(Dash::Dashed),
    ];
    let title = format!("refine vs from scratch: env {env} / {family} {task}");
    let subtitle = format!(
        "both runs: {episodes} episodes, training seed {}",
        spec.seed
    );
    Chart::new(&title, "episode", "episode reward (per-step mean)")
        .subtitle(&subtitle)
        .draw(&png, &series)?;
    let summary = json!({
        "query": { "env": env, "family": family.name(), "task": task },
        "base": { "skill": base.skill, "score": base.score, "weights": base.path },
        "episodes": episodes,
        "seed": spec.seed,
        "window": window,
        "threshold": threshold,
        "refine": { "episodes_to_threshold": refine_n, "metrics": refined.metrics },
        "scratch": { "episodes_to_threshold": scratch_n, "metrics": scratch.metrics },
        "ratio": ratio,
    });
    write(
        &out.join("summary.json"),
        serde_json::to_string_pretty(&summary)? + "\n",
    )?;
    Ok(Comparison {
        refined,
        scratch,
        threshold,
        refine_episodes: refine_n,
        scratch_episodes: scratch_n,
        ratio,
        png,
    })
}
