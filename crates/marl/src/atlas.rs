//! The outcome atlas (docs/answers.md): every library skill, and blends of neighbouring classes,
//! measured on seeded episodes over a grid of its family's feature box in its own arena, and the
//! pure lookup of what an answer is expected to do at a query (no simulation).

use std::ops::Range;
use std::path::Path;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use skillgraph_sim::{Boundary, Family};

use crate::bars::{check_metrics, BarMetrics};
use crate::evaluate::{evaluate_acting, Acting, EvalConfig};
use crate::policy::Policy;
use crate::recipe::library_sim_config;
use crate::skill::fit_simulator;
use crate::MarlError;

/// `format` of an atlas file.
pub const ATLAS_FORMAT: &str = "skillgraph-atlas/1";
/// The file the atlas is shipped in, beside the library manifest.
pub const ATLAS_FILE: &str = "atlas.json";
/// The episode seeds the atlas may use: 300…399, disjoint from the probe seeds (100…, at most 10
/// episodes), the evaluation seeds (200…219) and the queries of `experiment answers` (1 000 000…).
pub const ATLAS_SEEDS: Range<u64> = 300..400;
/// Episodes per flocking cell: a flock's figures vary little between seeds (the library's
/// evaluation std of the distance ratio is about 0.005 over 20 episodes), so one episode of the
/// evaluation's length keeps the whole library within its time budget (docs/answers.md).
pub const ATLAS_FLOCKING_EPISODES: usize = 1;
/// Episodes per adversarial cell: a fight's outcome varies more, and an episode ends with a team.
pub const ATLAS_ADVERSARIAL_EPISODES: usize = 4;
/// The weight of each member of an atlas blend: the decision rule weighs two band members by
/// S_j / ΣS with both scores in (α_low, α_high], so its weights lie within 0.47…0.53.
pub const ATLAS_BLEND_WEIGHT: f64 = 0.5;

/// Episodes per cell of `family`.
pub fn atlas_episodes(family: Family) -> usize {
    match family {
        Family::Flocking => ATLAS_FLOCKING_EPISODES,
        Family::Adversarial => ATLAS_ADVERSARIAL_EPISODES,
    }
}

/// The evaluation of an atlas cell of `family`: the library's evaluation episodes (flocking 500
/// steps, figures over the last 100; adversarial until a team is eliminated or 500 steps) on the
/// first seeds of [`ATLAS_SEEDS`].
pub fn atlas_eval(family: Family) -> EvalConfig {
    EvalConfig {
        episodes: atlas_episodes(family),
        first_seed: ATLAS_SEEDS.start,
        ..EvalConfig::default()
    }
}

/// One varied task feature of a family's grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Axis {
    pub feature: String,
    /// Position of the feature in the family's task vector.
    pub index: usize,
    /// Grid values, ascending.
    pub values: Vec<f64>,
    /// The simulator takes the feature as a whole number: a query is rounded before the lookup.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub whole: bool,
}

/// The grid of one family: every combination of its axes' values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FamilyGrid {
    pub family: String,
    pub axes: Vec<Axis>,
}

impl FamilyGrid {
    /// The grid points (axis values, first axis slowest) inside `region` (per-axis bounds).
    pub fn points(&self, region: Option<&[(f64, f64)]>) -> Vec<Vec<f64>> {
        let mut points = vec![Vec::new()];
        for (k, axis) in self.axes.iter().enumerate() {
            let inside = |x: f64| region.is_none_or(|r| x >= r[k].0 - 1e-9 && x <= r[k].1 + 1e-9);
            points = points
                .into_iter()
                .flat_map(|p| {
                    axis.values.iter().filter(|&&x| inside(x)).map(move |&x| {
                        let mut q = p.clone();
                        q.push(x);
                        q
                    })
                })
                .collect();
        }
        points
    }
}

/// A skill of an atlas entry and its action weight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Member {
    pub skill: String,
    pub weight: f64,
}

/// One measured grid point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// The task features of the point (the family's order).
    pub task: Vec<f64>,
    pub episodes: usize,
    /// Episode k is seeded `first_seed + k`.
    pub first_seed: u64,
    pub metrics: BarMetrics,
    /// Whether the figures pass the library's bar.
    pub passed: bool,
}

/// A skill (one member) or a blend measured over a grid, in one arena.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    pub members: Vec<Member>,
    pub family: String,
    /// The arena `(boundary, L)`.
    pub env: Vec<f64>,
    pub cells: Vec<Cell>,
}

/// The atlas of a library.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Atlas {
    pub format: String,
    pub grids: Vec<FamilyGrid>,
    /// Seconds the build took.
    pub wall_s: f64,
    pub entries: Vec<Entry>,
}

/// What to measure: a skill or a blend with its policies, arena and region.
#[derive(Debug, Clone)]
pub struct Subject {
    pub members: Vec<Member>,
    /// The members' actors, in `members` order.
    pub policies: Vec<Policy>,
    pub family: Family,
    pub env: Vec<f64>,
    /// The task vector the grid's axes are written into (the library's nominal features).
    pub nominal: Vec<f64>,
    /// Per-axis bounds of the cells to measure (`None`: the whole grid).
    pub region: Option<Vec<(f64, f64)>>,
}

/// A grid cell the lookup interpolated from, and its weight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellUse {
    pub task: Vec<f64>,
    pub weight: f64,
}

/// The expected outcome of an answer at a query.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Expected {
    pub metrics: BarMetrics,
    pub cells: Vec<CellUse>,
    /// The expected figures miss the library's bar.
    pub misses_bar: bool,
    /// The query lies beyond the measured cells on some axis: the nearest cells stand in.
    pub extrapolated: bool,
}

fn boundary_of(env: &[f64]) -> Result<Boundary, MarlError> {
    let feature = env.first().copied().unwrap_or(f64::NAN);
    Boundary::from_feature(feature).map_err(MarlError::from)
}

/// The bar figures of `members` (one actor, or a blend as `/v1/act` blends) at `env` `(boundary,
/// L)` and `task` of `family` in the library's simulator, evaluated under `eval`, and whether
/// they pass the library's bar.
pub fn measure_at(
    members: &[(&Policy, f64)],
    family: Family,
    env: &[f64],
    task: &[f64],
    eval: &EvalConfig,
) -> Result<(BarMetrics, bool), MarlError> {
    let mut sim = library_sim_config(env, family.name(), task)?;
    let Some((first, _)) = members.first() else {
        return Err(MarlError::Config("nothing to measure".into()));
    };
    fit_simulator(&mut sim, first.obs_dim(), first.act_dim())
        .map_err(|e| MarlError::Config(e.to_string()))?;
    let evaluation = match members {
        [(policy, _)] => evaluate_acting(Acting::Actor(policy.actor()), &sim, eval, None)?,
        _ => evaluate_acting(Acting::Blend(members), &sim, eval, None)?,
    };
    let metrics = BarMetrics::of(&evaluation);
    Ok((metrics, check_metrics(&metrics, sim.boundary).passed))
}

/// Measures one cell of `subject` at the grid point `at`.
fn measure(subject: &Subject, grid: &FamilyGrid, at: &[f64]) -> Result<Cell, MarlError> {
    let mut task = subject.nominal.clone();
    for (axis, &x) in grid.axes.iter().zip(at) {
        task[axis.index] = x;
    }
    let members: Vec<(&Policy, f64)> = subject
        .policies
        .iter()
        .zip(&subject.members)
        .map(|(p, m)| (p, m.weight))
        .collect();
    let eval = atlas_eval(subject.family);
    let (metrics, passed) = measure_at(&members, subject.family, &subject.env, &task, &eval)
        .map_err(|e| MarlError::Config(format!("{}: {e}", subject.members[0].skill)))?;
    Ok(Cell {
        task,
        episodes: eval.episodes,
        first_seed: eval.first_seed,
        metrics,
        passed,
    })
}

/// Measures every subject on its family's grid (within its region), all cells in parallel.
pub fn build(subjects: &[Subject], grids: &[FamilyGrid]) -> Result<Atlas, MarlError> {
    let started = std::time::Instant::now();
    let grid_of = |family: Family| {
        grids
            .iter()
            .find(|g| g.family == family.name())
            .ok_or_else(|| MarlError::Config(format!("the atlas has no {family} grid")))
    };
    let mut jobs = Vec::new();
    for (s, subject) in subjects.iter().enumerate() {
        let grid = grid_of(subject.family)?;
        for at in grid.points(subject.region.as_deref()) {
            jobs.push((s, at));
        }
    }
    let cells: Vec<(usize, Cell)> = jobs
        .par_iter()
        .map(|(s, at)| {
            let subject = &subjects[*s];
            measure(subject, grid_of(subject.family)?, at).map(|c| (*s, c))
        })
        .collect::<Result<_, MarlError>>()?;
    let mut entries: Vec<Entry> = subjects
        .iter()
        .map(|s| Entry {
            members: s.members.clone(),
            family: s.family.name().to_string(),
            env: s.env.clone(),
            cells: Vec::new(),
        })
        .collect();
    for (s, cell) in cells {
        entries[s].cells.push(cell);
    }
    Ok(Atlas {
        format: ATLAS_FORMAT.to_string(),
        grids: grids.to_vec(),
        wall_s: started.elapsed().as_secs_f64(),
        entries,
    })
}

/// The bracket of `x` in the ascending `values`: `(i, j, t)` with x ≈ (1 − t)·v_i + t·v_j,
/// clamped to the ends.
fn bracket(values: &[f64], x: f64) -> (usize, usize, f64) {
    let last = values.len() - 1;
    if x <= values[0] {
        return (0, 0, 0.0);
    }
    if x >= values[last] {
        return (last, last, 0.0);
    }
    let j = values.partition_point(|&v| v <= x).min(last);
    let i = j - 1;
    (i, j, (x - values[i]) / (values[j] - values[i]))
}

/// The atlas entry of these members in this arena: the same skills (weights aside; of several,
/// the nearest weights).
fn entry<'a>(atlas: &'a Atlas, members: &[(&str, f64)], boundary: Boundary) -> Option<&'a Entry> {
    let same_skills = |e: &Entry| {
        e.members.len() == members.len()
            && members
                .iter()
                .all(|(name, _)| e.members.iter().any(|m| m.skill == *name))
    };
    let weight_gap = |e: &Entry| -> f64 {
        members
            .iter()
            .map(|(name, w)| {
                let m = e.members.iter().find(|m| m.skill == *name);
                m.map_or(1.0, |m| (m.weight - w).abs())
            })
            .sum()
    };
    atlas
        .entries
        .iter()
        .filter(|e| same_skills(e) && boundary_of(&e.env).ok() == Some(boundary))
        .min_by(|a, b| weight_gap(a).total_cmp(&weight_gap(b)))
}

/// The expected outcome of the answer `members` (one skill, or a blend as `(skill, weight)`) at
/// the query `env` `(boundary, L)` and `task` (the family's feature order): the entry's cells
/// around the query interpolated multilinearly along the grid's axes (a query beyond the
/// measured cells takes the nearest ones; a whole-number axis is rounded first), judged against
/// the library's bar. `None` when the atlas has no such skill or blend in that arena.
pub fn expected(
    atlas: &Atlas,
    members: &[(&str, f64)],
    env: &[f64],
    task: &[f64],
) -> Option<Expected> {
    let boundary = boundary_of(env).ok()?;
    let entry = entry(atlas, members, boundary)?;
    let grid = atlas.grids.iter().find(|g| g.family == entry.family)?;
    let mut corners: Vec<(Vec<f64>, f64)> = vec![(Vec::new(), 1.0)];
    let mut extrapolated = false;
    for axis in &grid.axes {
        let mut values: Vec<f64> = entry.cells.iter().map(|c| c.task[axis.index]).collect();
        values.sort_by(f64::total_cmp);
        values.dedup();
        let x = *task.get(axis.index)?;
        let x = if axis.whole { x.round() } else { x };
        extrapolated |= x < values[0] - 1e-9 || x > values[values.len() - 1] + 1e-9;
        let (i, j, t) = bracket(&values, x);
        corners = corners
            .into_iter()
            .flat_map(|(at, w)| {
                let mut sides = vec![(values[i], w * (1.0 - t))];
                if j != i && t > 0.0 {
                    sides.push((values[j], w * t));
                }
                sides.into_iter().map(move |(v, w)| {
                    let mut at = at.clone();
                    at.push(v);
                    (at, w)
                })
            })
            .filter(|(_, w)| *w > 0.0)
            .collect();
    }
    let mut sum: Option<Vec<f64>> = None;
    let mut template = None;
    let mut cells = Vec::new();
    for (at, w) in corners {
        let cell = entry.cells.iter().find(|c| {
            grid.axes
                .iter()
                .zip(&at)
                .all(|(a, v)| (c.task[a.index] - v).abs() < 1e-9)
        })?;
        let values = cell.metrics.values();
        let acc = sum.get_or_insert_with(|| vec![0.0; values.len()]);
        for (a, v) in acc.iter_mut().zip(values) {
            *a += w * v;
        }
        template = Some(cell.metrics);
        cells.push(CellUse {
            task: cell.task.clone(),
            weight: w,
        });
    }
    let metrics = template?.with_values(&sum?);
    Some(Expected {
        misses_bar: !check_metrics(&metrics, boundary).passed,
        metrics,
        cells,
        extrapolated,
    })
}

/// An answer revised by its expected outcome ([`revise`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Revised {
    /// Queue a refine job for the query.
    pub refine: bool,
    /// What acts (meanwhile, for a refine): one skill, or the rule's blend.
    pub members: Vec<(String, f64)>,
    pub expected: Option<Expected>,
}

/// The outcome layer over the decision rule (docs/answers.md): the rule's answer stands where the
/// atlas expects it to meet the bar, and wherever the query lies beyond the atlas's cells (an
/// unfamiliar task is the rule's to judge); where it is expected to miss it (or the rule refines), the
/// candidate skill with the best expected figures is selected if it is expected to meet the bar,
/// else the answer is a refine acting meanwhile with that skill. `refine` and `members` are the
/// rule's answer (for a refine, its base skill); `candidates` the library's skills of the query's
/// family and arena. Pure: atlas lookups only.
pub fn revise(
    atlas: &Atlas,
    refine: bool,
    members: &[(&str, f64)],
    candidates: &[&str],
    env: &[f64],
    task: &[f64],
) -> Revised {
    let own = expected(atlas, members, env, task);
    let kept = |refine: bool, expected: Option<Expected>| Revised {
        refine,
        members: members.iter().map(|(s, w)| (s.to_string(), *w)).collect(),
        expected,
    };
    let beyond = own.as_ref().is_none_or(|e| e.extrapolated);
    if beyond || (!refine && own.as_ref().is_some_and(|e| !e.misses_bar)) {
        return kept(refine, own);
    }
    let Ok(boundary) = boundary_of(env) else {
        return kept(refine, own);
    };
    let best = candidates
        .iter()
        .filter_map(|&c| expected(atlas, &[(c, 1.0)], env, task).map(|e| (c, e)))
        .max_by(|a, b| {
            a.1.metrics
                .score(boundary)
                .total_cmp(&b.1.metrics.score(boundary))
        });
    match best {
        Some((skill, e)) => Revised {
            refine: e.misses_bar,
            members: vec![(skill.to_string(), 1.0)],
            expected: Some(e),
        },
        None => kept(refine, own),
    }
}

impl Atlas {
    /// Writes the atlas as JSON, one entry per line (small and diffable).
    pub fn save(&self, path: &Path) -> Result<(), MarlError> {
        let head = serde_json::json!({
            "format": self.format,
            "grids": self.grids,
            "wall_s": (self.wall_s * 10.0).round() / 10.0,
        });
        let mut text = serde_json::to_string(&head).map_err(json_err)?;
        text.pop();
        text.push_str(",\"entries\":[\n");
        let lines: Vec<String> = self
            .entries
            .iter()
            .map(|e| serde_json::to_string(&rounded(e)).map_err(json_err))
            .collect::<Result<_, _>>()?;
        text.push_str(&lines.join(",\n"));
        text.push_str("\n]}\n");
        std::fs::write(path, text).map_err(|e| MarlError::io(path, e))
    }

    /// Reads an atlas file.
    pub fn load(path: &Path) -> Result<Atlas, MarlError> {
        let text = std::fs::read_to_string(path).map_err(|e| MarlError::io(path, e))?;
        let atlas: Atlas = serde_json::from_str(&text)
            .map_err(|e| MarlError::Format(format!("{}: {e}", path.display())))?;
        if atlas.format != ATLAS_FORMAT {
            return Err(MarlError::Format(format!(
                "{}: format `{}` is not `{ATLAS_FORMAT}`",
                path.display(),
                atlas.format
            )));
        }
        Ok(atlas)
    }
}

fn json_err(e: serde_json::Error) -> MarlError {
    MarlError::Format(e.to_string())
}

/// `e` with its figures to 4 decimals (the atlas measures 2–4 episodes a cell: more digits are
/// noise).
fn rounded(e: &Entry) -> Entry {
    let r = |x: f64| (x * 1e4).round() / 1e4;
    let mut e = e.clone();
    for c in &mut e.cells {
        c.metrics = c
            .metrics
            .with_values(&c.metrics.values().into_iter().map(r).collect::<Vec<_>>());
        c.task = c.task.iter().map(|&x| r(x)).collect();
    }
    e
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::evaluate::{EVAL_EPISODES, EVAL_FIRST_SEED};
    use crate::run::PROBE_FIRST_SEED;

    fn grid() -> FamilyGrid {
        FamilyGrid {
            family: "flocking".into(),
            axes: vec![
                Axis {
                    feature: "d_ref".into(),
                    index: 2,
                    values: vec![0.4, 0.6, 0.8],
                    whole: false,
                },
                Axis {
                    feature: "r_perc".into(),
                    index: 3,
                    values: vec![2.0, 3.0],
                    whole: false,
                },
            ],
        }
    }

    #[test]
    fn atlas_seeds_are_disjoint_from_probes_evaluation_and_queries() {
        let probes = PROBE_FIRST_SEED..PROBE_FIRST_SEED + 100;
        let evaluation = EVAL_FIRST_SEED..EVAL_FIRST_SEED + EVAL_EPISODES as u64;
        for family in [Family::Flocking, Family::Adversarial] {
            let eval = atlas_eval(family);
            let used = eval.first_seed..eval.first_seed + eval.episodes as u64;
            assert!(used.start >= ATLAS_SEEDS.start && used.end <= ATLAS_SEEDS.end);
            for other in [&probes, &evaluation] {
                assert!(
                    used.end <= other.start || used.start >= other.end,
                    "{used:?} {other:?}"
                );
            }
            assert_eq!(eval.flocking_steps, 500, "the library's evaluation length");
        }
    }

    #[test]
    fn grid_points_cover_the_box_or_the_region() {
        let g = grid();
        assert_eq!(g.points(None).len(), 6);
        assert_eq!(g.points(None)[1], vec![0.4, 3.0]);
        let region = [(0.35, 0.65), (2.5, 3.5)];
        assert_eq!(
            g.points(Some(&region)),
            vec![vec![0.4, 3.0], vec![0.6, 3.0]]
        );
    }

    fn cell(d_ref: f64, r_perc: f64, ratio: f64, order: f64) -> Cell {
        Cell {
            task: vec![1.0, 0.0, d_ref, r_perc],
            episodes: 2,
            first_seed: 300,
            metrics: BarMetrics::Flocking {
                distance_error_ratio: ratio,
                order,
            },
            passed: ratio <= 0.25 && order >= 0.75,
        }
    }

    fn atlas() -> Atlas {
        let cells = vec![
            cell(0.4, 2.0, 0.1, 0.9),
            cell(0.4, 3.0, 0.2, 0.8),
            cell(0.6, 2.0, 0.3, 0.7),
            cell(0.6, 3.0, 0.4, 0.6),
            cell(0.8, 2.0, 0.5, 0.5),
            cell(0.8, 3.0, 0.6, 0.4),
        ];
        Atlas {
            format: ATLAS_FORMAT.into(),
            grids: vec![grid()],
            wall_s: 0.0,
            entries: vec![Entry {
                members: vec![Member {
                    skill: "floc_3_fixed".into(),
                    weight: 1.0,
                }],
                family: "flocking".into(),
                env: vec![1.0, 6.0],
                cells,
            }],
        }
    }

    #[test]
    fn expected_interpolates_the_cells_around_the_query() {
        let a = atlas();
        let e = expected(
            &a,
            &[("floc_3_fixed", 1.0)],
            &[1.0, 6.0],
            &[1.0, 0.0, 0.5, 2.5],
        )
        .unwrap();
        let BarMetrics::Flocking {
            distance_error_ratio,
            order,
        } = e.metrics
        else {
            panic!("flocking expected");
        };
        // the mean of the four corners (0.1, 0.2, 0.3, 0.4) and (0.9, 0.8, 0.7, 0.6)
        assert!((distance_error_ratio - 0.25).abs() < 1e-12);
        assert!((order - 0.75).abs() < 1e-12);
        assert_eq!(e.cells.len(), 4);
        assert!(e.cells.iter().all(|c| (c.weight - 0.25).abs() < 1e-12));
        // on a grid point: that cell alone; beyond the grid: the nearest cells
        let on = expected(
            &a,
            &[("floc_3_fixed", 1.0)],
            &[1.0, 6.0],
            &[1.0, 0.0, 0.4, 2.0],
        )
        .unwrap();
        assert_eq!(on.cells.len(), 1);
        assert!(!on.misses_bar);
        let beyond = expected(
            &a,
            &[("floc_3_fixed", 1.0)],
            &[1.0, 6.0],
            &[1.0, 0.0, 0.9, 3.5],
        )
        .unwrap();
        assert_eq!(beyond.cells[0].task, vec![1.0, 0.0, 0.8, 3.0]);
        assert!(beyond.misses_bar && beyond.extrapolated && !on.extrapolated);
        // another arena or skill: nothing to expect
        assert!(expected(
            &a,
            &[("floc_3_fixed", 1.0)],
            &[0.0, 6.0],
            &[1.0, 0.0, 0.4, 2.0]
        )
        .is_none());
        assert!(expected(
            &a,
            &[("floc_4_fixed", 1.0)],
            &[1.0, 6.0],
            &[1.0, 0.0, 0.4, 2.0]
        )
        .is_none());
    }

    #[test]
    fn the_outcome_layer_keeps_answers_expected_to_pass_and_refines_the_others() {
        let mut a = atlas();
        let mut other = a.entries[0].clone();
        other.members[0].skill = "floc_4_fixed".into();
        // floc_4 passes where floc_3 fails: at d_ref 0.8
        for c in &mut other.cells {
            c.metrics = BarMetrics::Flocking {
                distance_error_ratio: 1.0 - c.task[2],
                order: 0.9,
            };
        }
        a.entries.push(other);
        let env = [1.0, 6.0];
        let both = ["floc_3_fixed", "floc_4_fixed"];
        let at = |d_ref: f64| [1.0, 0.0, d_ref, 2.0];
        let r = revise(&a, false, &[("floc_3_fixed", 1.0)], &both, &env, &at(0.4));
        assert_eq!((r.refine, r.members[0].0.as_str()), (false, "floc_3_fixed"));
        let r = revise(&a, false, &[("floc_3_fixed", 1.0)], &both, &env, &at(0.8));
        assert_eq!((r.refine, r.members[0].0.as_str()), (false, "floc_4_fixed"));
        let r = revise(
            &a,
            false,
            &[("floc_3_fixed", 1.0)],
            &both[..1],
            &env,
            &at(0.8),
        );
        assert_eq!((r.refine, r.members[0].0.as_str()), (true, "floc_3_fixed"));
        // a refine where a candidate is expected to pass: that candidate
        let r = revise(&a, true, &[("floc_3_fixed", 1.0)], &both, &env, &at(0.8));
        assert!(!r.refine && r.members[0].0 == "floc_4_fixed");
        // beyond the measured cells the rule's answer stands
        let r = revise(&a, true, &[("floc_3_fixed", 1.0)], &both, &env, &at(1.0));
        assert!(r.refine && r.members[0].0 == "floc_3_fixed");
    }

    #[test]
    fn an_atlas_file_round_trips() {
        let a = atlas();
        let path = std::env::temp_dir().join(format!("atlas-{}.json", std::process::id()));
        a.save(&path).unwrap();
        assert_eq!(Atlas::load(&path).unwrap(), a);
        std::fs::remove_file(&path).unwrap();
    }
}
