//! `experiment answers` (docs/answers.md): seeded random queries over each family's whole
//! feature box and both arenas, answered by the graph, the nearest-class lookup and the designed
//! similarity, each judged by what it does in the simulator against every library skill of that
//! family and arena on the same fresh episodes; the atlas's expectation beside the measurement.

pub mod deciders;
pub mod judge;
pub mod maps;

use std::collections::HashMap;
use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use skillgraph_graph::{DecisionKind, GraphModel, Library};
use skillgraph_marl::atlas::{expected, measure_at, Atlas, Expected};
use skillgraph_marl::bars::BarMetrics;
use skillgraph_marl::evaluate::EvalConfig;
use skillgraph_marl::policy::Policy;
use skillgraph_sim::{Boundary, Family};

pub use deciders::{Answer, Deciders};
use judge::{best, is_right, quantile, refine_agrees, regret, Outcome};

/// First episode seed of the queries: far above the probe (100…), evaluation (200…219) and atlas
/// (300…399) seeds. Query `i` of query seed `s` runs episodes from
/// `ANSWERS_FIRST_SEED + (s · 100 000 + i) · MAX_EPISODES`.
pub const ANSWERS_FIRST_SEED: u64 = 1_000_000;
/// Most episodes a query may run per policy (so the seed blocks of two queries never overlap).
pub const MAX_EPISODES: usize = 8;
/// The arena side of every query: the paper's queries use L = 6 (docs/model.md#classes-and-entity-samples).
pub const QUERY_LENGTH: f64 = 6.0;

/// Calibration tolerance per bar figure: flocking distance ratio and order ± 0.05, adversarial
/// win rate ± 0.25 and survivors ± 5 agents.
pub fn calibration_tolerance(metric: usize, family: Family) -> f64 {
    match (family, metric) {
        (Family::Flocking, _) => 0.05,
        (Family::Adversarial, 0) => 0.25,
        (Family::Adversarial, _) => 5.0,
    }
}

/// The names of a family's bar figures ([`BarMetrics::values`] order).
pub fn metric_names(family: Family) -> &'static [&'static str] {
    match family {
        Family::Flocking => &["distance_error_ratio", "order"],
        Family::Adversarial => &["win_rate", "red_alive", "green_alive"],
    }
}

/// What a run needs.
#[derive(Debug, Clone)]
pub struct Options {
    pub queries: usize,
    pub seed: u64,
    pub flocking_episodes: usize,
    pub adversarial_episodes: usize,
    /// Where the CSV goes.
    pub out: PathBuf,
    /// Add the outcome layer over the graph's answers as a fourth decider.
    pub outcome: bool,
}

/// A query: family (schema index), arena `(boundary, L)` and task (the family's order).
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    pub family: usize,
    pub env: Vec<f64>,
    pub task: Vec<f64>,
}

/// One answer at a query: what it did, how it compares and what the atlas expected.
#[derive(Debug, Clone)]
pub struct Judged {
    pub answer: Answer,
    pub metrics: Option<BarMetrics>,
    pub outcome: Outcome,
    pub regret: f64,
    pub right: bool,
    pub refine_agrees: bool,
    pub expected: Option<Expected>,
}

/// Everything measured at one query.
#[derive(Debug, Clone)]
pub struct QueryReport {
    pub point: Point,
    /// The library skills of the family and arena and what each did.
    pub library: Vec<(String, Outcome)>,
    pub best: usize,
    /// One per decider, in [`Deciders::names`] order.
    pub judged: Vec<Judged>,
}

/// `n` seeded queries: family and arena uniform, every varied task feature uniform over its box
/// (whole-number features over their whole numbers), the others at the library's nominal value.
pub fn draw_queries(library: &Library, n: usize, seed: u64) -> anyhow::Result<Vec<Point>> {
    let skills = library.resolve()?.skills;
    let grids = crate::atlas::grids(library, &skills)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let families: Vec<usize> = (0..library.schema.families.len())
        .filter(|&f| skills.iter().any(|s| s.family == f))
        .collect();
    let boundary = library
        .schema
        .environment
        .iter()
        .find(|f| f.name == "boundary")
        .and_then(|f| f.categories.clone())
        .context("the schema's boundary categories")?;
    let arenas: Vec<f64> = boundary.values().copied().collect();
    (0..n)
        .map(|_| {
            let family = families[rng.random_range(0..families.len())];
            let env = vec![arenas[rng.random_range(0..arenas.len())], QUERY_LENGTH];
            let name = &library.schema.families[family].name;
            let mut task = crate::atlas::nominal_task(library, &skills, family)?;
            let grid = grids.iter().find(|g| &g.family == name).expect("a grid");
            for axis in &grid.axes {
                let (lo, hi) = (axis.values[0], axis.values[axis.values.len() - 1]);
                task[axis.index] = if axis.whole {
                    rng.random_range(lo as i64..=hi as i64) as f64
                } else {
                    rng.random_range(lo..=hi)
                };
            }
            Ok(Point { family, env, task })
        })
        .collect()
}

/// The episodes of query `i` of query seed `seed`.
fn eval_config(options: &Options, family: Family, i: usize) -> EvalConfig {
    let episodes = match family {
        Family::Flocking => options.flocking_episodes,
        Family::Adversarial => options.adversarial_episodes,
    };
    EvalConfig {
        episodes,
        first_seed: ANSWERS_FIRST_SEED + (options.seed * 100_000 + i as u64) * MAX_EPISODES as u64,
        ..EvalConfig::default()
    }
}

/// Judges every decider at one query.
fn judge_query(
    deciders: &Deciders<'_>,
    policies: &HashMap<String, Policy>,
    atlas: &Atlas,
    options: &Options,
    i: usize,
    point: &Point,
) -> anyhow::Result<QueryReport> {
    let name = &deciders.library.schema.families[point.family].name;
    let family = Family::parse(name)?;
    let boundary = Boundary::from_feature(point.env[0])?;
    let eval = eval_config(options, family, i);
    let mut measured: HashMap<Vec<(String, u64)>, Option<BarMetrics>> = HashMap::new();
    let mut measure = |members: &[(String, f64)]| -> Option<BarMetrics> {
        let key: Vec<(String, u64)> = members
            .iter()
            .map(|(s, w)| (s.clone(), w.to_bits()))
            .collect();
        measured
            .entry(key)
            .or_insert_with(|| {
                let ps: Option<Vec<(&Policy, f64)>> = members
                    .iter()
                    .map(|(s, w)| policies.get(s).map(|p| (p, *w)))
                    .collect();
                // A skill without weights, or of another family, does nothing the bar counts.
                ps.and_then(|ps| measure_at(&ps, family, &point.env, &point.task, &eval).ok())
                    .map(|(m, _)| m)
            })
            .to_owned()
    };
    let outcome_of = |m: &Option<BarMetrics>| match m {
        Some(m) => Outcome {
            score: m.score(boundary),
            passed: skillgraph_marl::bars::check_metrics(m, boundary).passed,
        },
        None => Outcome {
            score: f64::NEG_INFINITY,
            passed: false,
        },
    };
    let library: Vec<(String, Outcome)> =
        deciders::arena_skills(&deciders.skills, point.family, &point.env)
            .into_iter()
            .filter(|&j| policies.contains_key(&deciders.skills[j].name))
            .map(|j| {
                let skill = deciders.skills[j].name.clone();
                let m = measure(&[(skill.clone(), 1.0)]);
                (skill, outcome_of(&m))
            })
            .collect();
    let outcomes: Vec<Outcome> = library.iter().map(|(_, o)| *o).collect();
    let b = best(&outcomes).context("no library skill in the query's arena")?;
    let best_score = outcomes[b].score;
    let judged = deciders
        .answers(point.family, &point.env, &point.task)?
        .into_iter()
        .map(|answer| {
            let metrics = measure(&answer.members);
            let outcome = outcome_of(&metrics);
            let members: Vec<(&str, f64)> = answer
                .members
                .iter()
                .map(|(s, w)| (s.as_str(), *w))
                .collect();
            let score = if outcome.score.is_finite() {
                outcome.score
            } else {
                outcomes
                    .iter()
                    .map(|o| o.score)
                    .fold(f64::INFINITY, f64::min)
            };
            Judged {
                regret: regret(best_score, score),
                right: is_right(best_score, score, family),
                refine_agrees: refine_agrees(answer.kind, &outcomes),
                expected: expected(atlas, &members, &point.env, &point.task),
                metrics,
                outcome,
                answer,
            }
        })
        .collect();
    Ok(QueryReport {
        point: point.clone(),
        library,
        best: b,
        judged,
    })
}

/// Runs the queries (in parallel), writes the CSV and prints the figures to `out`.
pub fn run(
    library: &Library,
    model: &GraphModel,
    policies: &HashMap<String, Policy>,
    atlas: &Atlas,
    options: &Options,
    out: &mut dyn Write,
) -> anyhow::Result<Vec<QueryReport>> {
    anyhow::ensure!(
        (1..=MAX_EPISODES).contains(&options.flocking_episodes)
            && (1..=MAX_EPISODES).contains(&options.adversarial_episodes),
        "episodes per query must be 1 to {MAX_EPISODES}"
    );
    let started = std::time::Instant::now();
    let deciders = Deciders::new(library, model, options.outcome.then_some(atlas))?;
    let names = deciders.names();
    let points = draw_queries(library, options.queries, options.seed)?;
    let reports: Vec<QueryReport> = points
        .par_iter()
        .enumerate()
        .map(|(i, p)| judge_query(&deciders, policies, atlas, options, i, p))
        .collect::<anyhow::Result<_>>()?;
    std::fs::create_dir_all(&options.out)
        .with_context(|| format!("creating {}", options.out.display()))?;
    let csv = options
        .out
        .join(format!("answers-seed{}.csv", options.seed));
    write_csv(library, &names, &reports, &csv)?;
    print_figures(library, &names, &reports, options, out)?;
    writeln!(
        out,
        "answers_wall_s {:.1} s",
        started.elapsed().as_secs_f64()
    )?;
    writeln!(out, "wrote {}", csv.display())?;
    Ok(reports)
}

fn family_of(library: &Library, p: &Point) -> Family {
    Family::parse(&library.schema.families[p.family].name).expect("a simulator family")
}

/// The `name value unit` figures of every decider, then the atlas's calibration.
fn print_figures(
    library: &Library,
    names: &[&str],
    reports: &[QueryReport],
    options: &Options,
    out: &mut dyn Write,
) -> anyhow::Result<()> {
    let n = reports.len().max(1) as f64;
    writeln!(
        out,
        "queries {} (seed {}, {} flocking / {} adversarial episodes per policy, seeds from {})",
        reports.len(),
        options.seed,
        options.flocking_episodes,
        options.adversarial_episodes,
        ANSWERS_FIRST_SEED
    )?;
    let no_pass = reports
        .iter()
        .filter(|r| !r.library.iter().any(|(_, o)| o.passed))
        .count();
    writeln!(out, "queries_without_a_passing_skill {no_pass} queries")?;
    for (d, name) in names.iter().enumerate() {
        let judged: Vec<&Judged> = reports.iter().map(|r| &r.judged[d]).collect();
        let count = |f: &dyn Fn(&Judged) -> bool| judged.iter().filter(|j| f(j)).count() as f64;
        writeln!(
            out,
            "{name}_right_fraction {:.4} fraction",
            count(&|j| j.right) / n
        )?;
        writeln!(
            out,
            "{name}_refine_agreement {:.4} fraction",
            count(&|j| j.refine_agrees) / n
        )?;
        for kind in [
            DecisionKind::Select,
            DecisionKind::Blend,
            DecisionKind::Refine,
        ] {
            writeln!(
                out,
                "{name}_{} {} queries",
                format!("{kind:?}").to_lowercase(),
                count(&|j| j.answer.kind == kind)
            )?;
        }
        for family in [Family::Flocking, Family::Adversarial] {
            let regrets: Vec<f64> = reports
                .iter()
                .filter(|r| family_of(library, &r.point) == family)
                .map(|r| r.judged[d].regret)
                .collect();
            let unit = match family {
                Family::Flocking => "bar_multiples",
                Family::Adversarial => "agents",
            };
            let mean = regrets.iter().sum::<f64>() / regrets.len().max(1) as f64;
            writeln!(out, "{name}_regret_mean_{family} {mean:.4} {unit}")?;
            writeln!(
                out,
                "{name}_regret_p95_{family} {:.4} {unit}",
                quantile(&regrets, 0.95)
            )?;
        }
    }
    // Calibration of the atlas lookup: the graph's answers' expected figures vs the measured ones.
    for family in [Family::Flocking, Family::Adversarial] {
        let pairs: Vec<(Vec<f64>, Vec<f64>)> = reports
            .iter()
            .filter(|r| family_of(library, &r.point) == family)
            .filter_map(|r| {
                let j = &r.judged[0];
                Some((j.expected.as_ref()?.metrics.values(), j.metrics?.values()))
            })
            .collect();
        let total = reports
            .iter()
            .filter(|r| family_of(library, &r.point) == family)
            .count();
        writeln!(
            out,
            "calibration_{family}_answers_with_expectation {} of {total} queries",
            pairs.len()
        )?;
        for (k, metric) in metric_names(family).iter().enumerate() {
            let mae = pairs.iter().map(|(e, m)| (e[k] - m[k]).abs()).sum::<f64>()
                / pairs.len().max(1) as f64;
            writeln!(out, "calibration_{family}_mae_{metric} {mae:.4} {metric}")?;
        }
        let within = pairs
            .iter()
            .filter(|(e, m)| {
                e.iter()
                    .zip(m)
                    .enumerate()
                    .all(|(k, (a, b))| (a - b).abs() <= calibration_tolerance(k, family))
            })
            .count();
        writeln!(
            out,
            "calibration_{family}_within_tolerance {:.4} fraction",
            within as f64 / pairs.len().max(1) as f64
        )?;
        let bar_agrees = reports
            .iter()
            .filter(|r| family_of(library, &r.point) == family)
            .filter(|r| {
                let j = &r.judged[0];
                matches!(&j.expected, Some(e) if e.misses_bar == !j.outcome.passed)
            })
            .count();
        writeln!(
            out,
            "calibration_{family}_bar_agreement {:.4} fraction",
            bar_agrees as f64 / pairs.len().max(1) as f64
        )?;
    }
    Ok(())
}

/// One row per query: the point, the best library skill, and per decider its answer, score,
/// regret, right, refine agreement and the atlas's expected score.
fn write_csv(
    library: &Library,
    names: &[&str],
    reports: &[QueryReport],
    path: &std::path::Path,
) -> anyhow::Result<()> {
    let mut text = String::from("query,family,boundary,length,task,best_skill,best_score,any_pass");
    for d in names {
        text.push_str(&format!(
            ",{d}_answer,{d}_score,{d}_passed,{d}_regret,{d}_right,{d}_refine_agrees,{d}_expected_score,{d}_expected_misses_bar"
        ));
    }
    text.push('\n');
    for (i, r) in reports.iter().enumerate() {
        let family = family_of(library, &r.point);
        let boundary = Boundary::from_feature(r.point.env[0])?;
        let task: Vec<String> = r.point.task.iter().map(|x| format!("{x:.4}")).collect();
        let (best_name, best) = &r.library[r.best];
        text.push_str(&format!(
            "{i},{family},{},{},{},{best_name},{:.4},{}",
            boundary.name(),
            r.point.env[1],
            task.join(" "),
            best.score,
            r.library.iter().any(|(_, o)| o.passed)
        ));
        for j in &r.judged {
            let expected = j.expected.as_ref();
            text.push_str(&format!(
                ",{},{:.4},{},{:.4},{},{},{},{}",
                j.answer.describe(),
                j.outcome.score,
                j.outcome.passed,
                j.regret,
                j.right,
                j.refine_agrees,
                expected.map_or(String::new(), |e| format!(
                    "{:.4}",
                    e.metrics.score(boundary)
                )),
                expected.map_or(String::new(), |e| e.misses_bar.to_string())
            ));
        }
        text.push('\n');
    }
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use skillgraph_marl::atlas::ATLAS_SEEDS;
    use std::path::Path;

    #[test]
    fn query_seeds_lie_above_the_atlas_and_never_overlap() {
        assert!(ANSWERS_FIRST_SEED >= ATLAS_SEEDS.end);
        let options = Options {
            queries: 500,
            seed: 2,
            flocking_episodes: MAX_EPISODES,
            adversarial_episodes: 2,
            out: PathBuf::new(),
            outcome: false,
        };
        let a = eval_config(&options, Family::Flocking, 7);
        let b = eval_config(&options, Family::Flocking, 8);
        assert_eq!(a.first_seed + a.episodes as u64, b.first_seed);
        let next_seed = Options {
            seed: 3,
            ..options.clone()
        };
        assert!(
            eval_config(&next_seed, Family::Flocking, 0).first_seed
                > eval_config(&options, Family::Flocking, 99_999).first_seed
        );
    }

    #[test]
    fn queries_cover_both_families_and_arenas_inside_the_boxes() {
        let lib =
            Library::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../skills")).unwrap();
        let points = draw_queries(&lib, 200, 1).unwrap();
        assert_eq!(points, draw_queries(&lib, 200, 1).unwrap(), "seeded");
        for family in 0..2 {
            for arena in [0.0, 1.0] {
                assert!(points
                    .iter()
                    .any(|p| p.family == family && p.env[0] == arena));
            }
        }
        for p in points.iter().filter(|p| p.family == 0) {
            assert!((0.35..=0.85).contains(&p.task[2]) && (1.5..=5.5).contains(&p.task[3]));
            // v_max, v_min at the library's nominal values (the class midpoints it trains at)
            assert!((p.task[0] - 1.0).abs() < 1e-9 && (0.0..=0.05).contains(&p.task[1]));
        }
        for p in points.iter().filter(|p| p.family == 1) {
            assert!([2.0, 3.0, 4.0, 5.0].contains(&p.task[3]));
            assert!((0.29..=0.41).contains(&p.task[4]));
        }
    }
}
