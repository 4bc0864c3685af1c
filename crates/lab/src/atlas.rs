//! The outcome atlas of a library (docs/answers.md): the grid over each family's feature box,
//! the skills and the two-skill blends of neighbouring classes to measure on it, and the build.

use std::collections::HashMap;
use std::path::Path;

use anyhow::Context;
use skillgraph_graph::manifest::SkillSpec;
use skillgraph_graph::schema::Feature;
use skillgraph_graph::{Library, Schema};
use skillgraph_marl::atlas::{self, Atlas, Axis, FamilyGrid, Member, Subject, ATLAS_BLEND_WEIGHT};
use skillgraph_marl::policy::Policy;
use skillgraph_sim::Family;

use crate::library_training::nominal;

/// Task features the simulator takes as whole numbers (`SimConfig::from_features` rounds n_o):
/// their grid holds whole numbers only.
const WHOLE_FEATURES: &[&str] = &["n_o"];

/// Centre of a class range.
fn centre((lo, hi): (f64, f64)) -> f64 {
    0.5 * (lo + hi)
}

/// The features of family `f` that vary between its classes: the grid's axes.
fn varied(schema: &Schema, skills: &[SkillSpec], f: usize) -> Vec<usize> {
    (0..schema.families[f].features.len())
        .filter(|&j| {
            let mut centres = skills
                .iter()
                .filter(|s| s.family == f)
                .map(|s| centre(s.task_ranges[j]));
            let first = centres.next();
            centres.any(|c| Some(c) != first)
        })
        .collect()
}

/// One axis over a feature's box (its `norm` range): the box's ends, every class centre, and
/// between two neighbouring centres steps of about one class width (at least two steps, so the
/// midpoint is a grid value); a whole-number feature keeps the whole numbers of these.
fn axis(feature: &Feature, index: usize, classes: &[(f64, f64)]) -> Axis {
    let mut centres: Vec<f64> = classes.iter().map(|&r| centre(r)).collect();
    centres.sort_by(f64::total_cmp);
    centres.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    let width = classes
        .iter()
        .map(|(lo, hi)| hi - lo)
        .fold(f64::INFINITY, f64::min);
    let [lo, hi] = feature.norm.unwrap_or([
        classes.iter().map(|r| r.0).fold(f64::INFINITY, f64::min),
        classes
            .iter()
            .map(|r| r.1)
            .fold(f64::NEG_INFINITY, f64::max),
    ]);
    let mut values = vec![lo, hi];
    for pair in centres.windows(2) {
        let gap = pair[1] - pair[0];
        let steps = ((gap / width).round() as usize).max(2);
        values.extend((0..=steps).map(|k| pair[0] + gap * k as f64 / steps as f64));
    }
    values.extend(&centres);
    let whole = WHOLE_FEATURES.contains(&feature.name.as_str());
    if whole {
        values.retain(|v| (v - v.round()).abs() < 1e-9);
    }
    let r = |x: f64| (x * 1e6).round() / 1e6;
    let mut values: Vec<f64> = values.into_iter().map(r).collect();
    values.sort_by(f64::total_cmp);
    values.dedup();
    Axis {
        feature: feature.name.clone(),
        index,
        values,
        whole,
    }
}

/// The grid of every family of `library`: its varied features over their boxes.
pub fn grids(library: &Library, skills: &[SkillSpec]) -> anyhow::Result<Vec<FamilyGrid>> {
    let schema = &library.schema;
    (0..schema.families.len())
        .filter(|&f| skills.iter().any(|s| s.family == f))
        .map(|f| {
            let family = &schema.families[f];
            let sim_family = Family::parse(&family.name)?;
            let axes = varied(schema, skills, f)
                .into_iter()
                .map(|j| {
                    let feature = &family.features[j];
                    let index = sim_family
                        .feature_names()
                        .iter()
                        .position(|n| *n == feature.name)
                        .with_context(|| {
                            format!("the simulator has no {} feature", feature.name)
                        })?;
                    let classes: Vec<(f64, f64)> = skills
                        .iter()
                        .filter(|s| s.family == f)
                        .map(|s| s.task_ranges[j])
                        .collect();
                    Ok(axis(feature, index, &classes))
                })
                .collect::<anyhow::Result<Vec<Axis>>>()?;
            Ok(FamilyGrid {
                family: family.name.clone(),
                axes,
            })
        })
        .collect()
}

/// Pairs of skills of neighbouring classes: one family and environment class, task classes
/// whose centres differ in one varied feature only, with no class of the library between them
/// along it. These are the blends the decision rule can answer inside its span guard.
pub fn neighbour_pairs(library: &Library, skills: &[SkillSpec]) -> Vec<(usize, usize)> {
    let mut pairs = Vec::new();
    for (a, sa) in skills.iter().enumerate() {
        let axes = varied(&library.schema, skills, sa.family);
        for (b, sb) in skills.iter().enumerate().skip(a + 1) {
            if sb.family != sa.family || sb.env_class != sa.env_class {
                continue;
            }
            let differs: Vec<usize> = axes
                .iter()
                .copied()
                .filter(|&j| (centre(sa.task_ranges[j]) - centre(sb.task_ranges[j])).abs() > 1e-9)
                .collect();
            let [j] = differs.as_slice() else { continue };
            let (lo, hi) = {
                let (x, y) = (centre(sa.task_ranges[*j]), centre(sb.task_ranges[*j]));
                (x.min(y), x.max(y))
            };
            let between = skills.iter().any(|s| {
                s.family == sa.family
                    && s.env_class == sa.env_class
                    && axes.iter().all(|&k| {
                        k == *j
                            || (centre(s.task_ranges[k]) - centre(sa.task_ranges[k])).abs() < 1e-9
                    })
                    && centre(s.task_ranges[*j]) > lo + 1e-9
                    && centre(s.task_ranges[*j]) < hi - 1e-9
            });
            if !between {
                pairs.push((a, b));
            }
        }
    }
    pairs
}

/// The environment vector `(boundary, L)` and the family's nominal task vector of a skill.
fn features(library: &Library, spec: &SkillSpec) -> anyhow::Result<(Vec<f64>, Vec<f64>)> {
    let schema = &library.schema;
    let env = ["boundary", "length"]
        .iter()
        .map(|n| nominal(&schema.environment, &spec.env_ranges, n))
        .collect::<anyhow::Result<Vec<f64>>>()?;
    let family = &schema.families[spec.family];
    let task = Family::parse(&family.name)?
        .feature_names()
        .iter()
        .map(|n| nominal(&family.features, &spec.task_ranges, n))
        .collect::<anyhow::Result<Vec<f64>>>()?;
    Ok((env, task))
}

/// The nominal task vector of `family` (the family's order): its first skill's class midpoints,
/// into which a query or a grid point writes the varied features.
pub fn nominal_task(
    library: &Library,
    skills: &[SkillSpec],
    family: usize,
) -> anyhow::Result<Vec<f64>> {
    let spec = skills
        .iter()
        .find(|s| s.family == family)
        .context("a skill of the family")?;
    Ok(features(library, spec)?.1)
}

/// The actors of every library skill with weights (files under `dir`), by name.
pub fn load_policies(library: &Library, dir: &Path) -> anyhow::Result<HashMap<String, Policy>> {
    let mut policies = HashMap::new();
    for entry in &library.skills {
        if let Some(w) = &entry.weights {
            let path = dir.join(w);
            let bytes =
                std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
            let policy = Policy::from_safetensors(&bytes)
                .with_context(|| format!("reading {}", path.display()))?;
            policies.insert(entry.name.clone(), policy);
        }
    }
    Ok(policies)
}

/// What the atlas of `library` measures: every skill with weights over its family's whole grid,
/// and every neighbouring pair at 0.5 / 0.5 over the members' span widened by the features'
/// tolerance (where the span guard lets the rule blend them).
pub fn subjects(
    library: &Library,
    policies: &HashMap<String, Policy>,
) -> anyhow::Result<Vec<Subject>> {
    let skills = library.resolve()?.skills;
    let grids = grids(library, &skills)?;
    let mut out = Vec::new();
    for spec in skills.iter().filter(|s| policies.contains_key(&s.name)) {
        let (env, nominal) = features(library, spec)?;
        out.push(Subject {
            members: vec![Member {
                skill: spec.name.clone(),
                weight: 1.0,
            }],
            policies: vec![policies[&spec.name].clone()],
            family: Family::parse(&library.schema.families[spec.family].name)?,
            env,
            nominal,
            region: None,
        });
    }
    for (a, b) in neighbour_pairs(library, &skills) {
        let (sa, sb) = (&skills[a], &skills[b]);
        let (Some(pa), Some(pb)) = (policies.get(&sa.name), policies.get(&sb.name)) else {
            continue;
        };
        let family = &library.schema.families[sa.family];
        let grid = grids
            .iter()
            .find(|g| g.family == family.name)
            .context("a grid per family")?;
        let region = grid
            .axes
            .iter()
            .map(|axis| {
                let j = family
                    .features
                    .iter()
                    .position(|f| f.name == axis.feature)
                    .context("axis feature")?;
                let tol = family.features[j].tolerance;
                let (ra, rb) = (sa.task_ranges[j], sb.task_ranges[j]);
                Ok((ra.0.min(rb.0) - tol, ra.1.max(rb.1) + tol))
            })
            .collect::<anyhow::Result<Vec<(f64, f64)>>>()?;
        let (env, nominal) = features(library, sa)?;
        out.push(Subject {
            members: [sa, sb]
                .iter()
                .map(|s| Member {
                    skill: s.name.clone(),
                    weight: ATLAS_BLEND_WEIGHT,
                })
                .collect(),
            policies: vec![pa.clone(), pb.clone()],
            family: Family::parse(&family.name)?,
            env,
            nominal,
            region: Some(region),
        });
    }
    Ok(out)
}

/// Builds the atlas of the library in `dir`.
pub fn build(library: &Library, dir: &Path) -> anyhow::Result<Atlas> {
    let policies = load_policies(library, dir)?;
    let skills = library.resolve()?.skills;
    let grids = grids(library, &skills)?;
    let subjects = subjects(library, &policies)?;
    Ok(atlas::build(&subjects, &grids)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> Library {
        Library::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../skills")).unwrap()
    }

    #[test]
    fn the_grid_spans_each_family_box_through_the_class_centres() {
        let lib = shipped();
        let skills = lib.resolve().unwrap().skills;
        let grids = grids(&lib, &skills).unwrap();
        let axes: Vec<(&str, &[f64])> = grids
            .iter()
            .flat_map(|g| {
                g.axes
                    .iter()
                    .map(|a| (a.feature.as_str(), a.values.as_slice()))
            })
            .collect();
        assert_eq!(
            axes,
            vec![
                ("d_ref", &[0.35, 0.4, 0.5, 0.6, 0.7, 0.8, 0.85][..]),
                ("r_perc", &[1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 5.5][..]),
                ("n_o", &[2.0, 3.0, 4.0, 5.0][..]),
                (
                    "r_atta",
                    &[0.29, 0.3, 0.32, 0.34, 0.36, 0.38, 0.4, 0.41][..]
                ),
            ]
        );
        assert!(grids[1].axes[0].whole && !grids[1].axes[1].whole);
    }

    #[test]
    fn neighbouring_classes_differ_in_one_feature_with_none_between() {
        let lib = shipped();
        let skills = lib.resolve().unwrap().skills;
        let pairs = neighbour_pairs(&lib, &skills);
        let names: Vec<(&str, &str)> = pairs
            .iter()
            .map(|&(a, b)| (skills[a].name.as_str(), skills[b].name.as_str()))
            .collect();
        // per arena and family: 4 d_ref (or r_atta) pairs and 6 r_perc (or n_o) pairs
        assert_eq!(names.len(), 40);
        assert!(names.contains(&("floc_3_fixed", "floc_4_fixed")));
        assert!(names.contains(&("floc_3_fixed", "floc_5_fixed")));
        assert!(
            !names.contains(&("floc_1_fixed", "floc_5_fixed")),
            "floc_3 lies between"
        );
        assert!(
            !names.contains(&("floc_3_fixed", "floc_6_fixed")),
            "two features differ"
        );
        assert!(!names.contains(&("floc_3_fixed", "floc_3_periodic")));
    }
}
