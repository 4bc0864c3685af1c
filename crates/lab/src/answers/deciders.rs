//! The answers compared at each query: the graph's decision, the nearest-class lookup (the skill
//! whose class box is nearest in class-width units) and the decision the designed similarity of
//! the samples gives (the scores a perfectly calibrated model would have); optionally the graph's
//! answer revised by the atlas's expected outcome (the outcome layer).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use skillgraph_graph::decision::{decide, QueryPoint};
use skillgraph_graph::manifest::SkillSpec;
use skillgraph_graph::samples::SampleLibrary;
use skillgraph_graph::{Decision, DecisionConfig, DecisionKind, GraphModel, Library, Query};
use skillgraph_marl::atlas::{revise, Atlas};

/// An answer: its kind and the skills it acts with (refine: the base skill used meanwhile).
#[derive(Debug, Clone, PartialEq)]
pub struct Answer {
    pub kind: DecisionKind,
    pub members: Vec<(String, f64)>,
}

impl Answer {
    pub fn of(decision: &Decision) -> Answer {
        Answer {
            kind: decision.kind,
            members: decision
                .skills
                .iter()
                .map(|m| (m.skill.clone(), m.weight))
                .collect(),
        }
    }

    /// Selecting `skill`.
    pub fn select(skill: &str) -> Answer {
        Answer {
            kind: DecisionKind::Select,
            members: vec![(skill.to_string(), 1.0)],
        }
    }

    /// `select floc_3_fixed`, `blend floc_3_fixed 0.502 + floc_4_fixed 0.498`, `refine (floc_3_fixed)`.
    pub fn describe(&self) -> String {
        let names = |with_weights: bool| {
            self.members
                .iter()
                .map(|(s, w)| {
                    if with_weights {
                        format!("{s} {w:.3}")
                    } else {
                        s.clone()
                    }
                })
                .collect::<Vec<_>>()
                .join(" + ")
        };
        match self.kind {
            DecisionKind::Select => format!("select {}", names(false)),
            DecisionKind::Blend => format!("blend {}", names(true)),
            DecisionKind::Refine => format!("refine ({})", names(false)),
        }
    }

    /// The label of a decision map: the skills without their arena, `+` between blend members,
    /// `refine` for every refine.
    pub fn map_label(&self) -> String {
        if self.kind == DecisionKind::Refine {
            return "refine".to_string();
        }
        let mut names: Vec<&str> = self
            .members
            .iter()
            .map(|(s, _)| s.rsplit_once('_').map_or(s.as_str(), |(head, _)| head))
            .collect();
        names.sort_unstable();
        names.join("+")
    }
}

/// Which class-width units: per task feature the distance from `x` to the class range divided
/// by the range's width; features of zero width (a bare value with no tolerance) are skipped.
fn class_distance(ranges: &[(f64, f64)], task: &[f64]) -> f64 {
    ranges
        .iter()
        .zip(task)
        .filter(|((lo, hi), _)| hi > lo)
        .map(|(&(lo, hi), &x)| ((lo - x).max(x - hi).max(0.0) / (hi - lo)).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Whether `env` lies in the skill's environment class (its arena; any L within the class's
/// tolerance, as the span guard allows).
fn in_arena(skill: &SkillSpec, env: &[f64]) -> bool {
    let (lo, hi) = skill.env_ranges[0];
    env[0] >= lo - 1e-9 && env[0] <= hi + 1e-9
}

/// The nearest-class lookup: among the skills of `family` whose environment class holds the
/// query's arena, the one whose task class box is nearest to `task` in class-width units
/// (Euclidean over the features; ties: the first skill).
pub fn nearest_class(
    skills: &[SkillSpec],
    family: usize,
    env: &[f64],
    task: &[f64],
) -> Option<usize> {
    (0..skills.len())
        .filter(|&j| skills[j].family == family && in_arena(&skills[j], env))
        .min_by(|&a, &b| {
            class_distance(&skills[a].task_ranges, task)
                .total_cmp(&class_distance(&skills[b].task_ranges, task))
                .then(a.cmp(&b))
        })
}

/// The library's skills of `family` in the query's arena.
pub fn arena_skills(skills: &[SkillSpec], family: usize, env: &[f64]) -> Vec<usize> {
    (0..skills.len())
        .filter(|&j| skills[j].family == family && in_arena(&skills[j], env))
        .collect()
}

/// The deciders of one run.
pub struct Deciders<'a> {
    pub library: &'a Library,
    pub skills: Vec<SkillSpec>,
    pub model: &'a GraphModel,
    designed: SampleLibrary,
    /// With an atlas: the graph's answer revised by its expected outcome as a fourth decider.
    outcome: Option<&'a Atlas>,
}

impl<'a> Deciders<'a> {
    pub fn new(
        library: &'a Library,
        model: &'a GraphModel,
        outcome: Option<&'a Atlas>,
    ) -> anyhow::Result<Deciders<'a>> {
        let resolved = library.resolve()?;
        // One sample per class: only the class boxes and bounds are read.
        let designed = SampleLibrary::build(
            &library.schema,
            &resolved,
            1,
            0.0,
            &mut ChaCha8Rng::seed_from_u64(0),
        );
        Ok(Deciders {
            library,
            skills: resolved.skills,
            model,
            designed,
            outcome,
        })
    }

    /// Names of the deciders, in the order [`Self::answers`] gives them.
    pub fn names(&self) -> Vec<&'static str> {
        let mut names = vec!["graph", "nearest_class", "designed"];
        if self.outcome.is_some() {
            names.push("graph_outcome");
        }
        names
    }

    /// The graph's answer revised by the atlas ([`revise`]).
    fn revised(
        &self,
        atlas: &Atlas,
        graph: &Answer,
        family: usize,
        env: &[f64],
        task: &[f64],
    ) -> Answer {
        let members: Vec<(&str, f64)> = graph
            .members
            .iter()
            .map(|(s, w)| (s.as_str(), *w))
            .collect();
        let candidates: Vec<&str> = arena_skills(&self.skills, family, env)
            .into_iter()
            .map(|j| self.skills[j].name.as_str())
            .collect();
        let r = revise(
            atlas,
            graph.kind == DecisionKind::Refine,
            &members,
            &candidates,
            env,
            task,
        );
        let kind = if r.refine {
            DecisionKind::Refine
        } else if r.members == graph.members {
            graph.kind
        } else {
            DecisionKind::Select
        };
        Answer {
            kind,
            members: r.members,
        }
    }

    /// The graph's decision at a query (default decision settings).
    pub fn graph(&self, family: usize, env: &[f64], task: &[f64]) -> anyhow::Result<Answer> {
        let name = &self.library.schema.families[family].name;
        let q = Query::vectors(env, name, task);
        let result = self.model.query(&q, &DecisionConfig::default())?;
        Ok(Answer::of(&result.decision))
    }

    /// The decision rule on the designed scores.
    pub fn designed(&self, family: usize, env: &[f64], task: &[f64]) -> Answer {
        let scores = self.designed.designed_scores(env, family, task);
        let point = QueryPoint { env, family, task };
        let d = decide(
            &self.library.schema,
            &self.skills,
            &scores,
            &point,
            &DecisionConfig::default(),
        );
        Answer::of(&d)
    }

    /// Every decider's answer, in [`Self::names`] order.
    pub fn answers(&self, family: usize, env: &[f64], task: &[f64]) -> anyhow::Result<Vec<Answer>> {
        let nearest = nearest_class(&self.skills, family, env, task)
            .map(|j| Answer::select(&self.skills[j].name))
            .ok_or_else(|| anyhow::anyhow!("no skill of the family in the arena"))?;
        let graph = self.graph(family, env, task)?;
        let revised = self
            .outcome
            .map(|atlas| self.revised(atlas, &graph, family, env, task));
        let mut answers = vec![graph, nearest, self.designed(family, env, task)];
        answers.extend(revised);
        Ok(answers)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn shipped() -> Library {
        Library::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../skills")).unwrap()
    }

    #[test]
    fn the_nearest_class_counts_in_class_widths() {
        let lib = shipped();
        let skills = lib.resolve().unwrap().skills;
        let name = |j: Option<usize>| skills[j.unwrap()].name.clone();
        let fixed = [1.0, 6.0];
        // inside floc_3's box
        assert_eq!(
            name(nearest_class(&skills, 0, &fixed, &[1.0, 0.0, 0.42, 3.1])),
            "floc_3_fixed"
        );
        // d_ref 0.58: 1.3 widths (0.13 / 0.1) past floc_3, 1.7 before floc_4
        assert_eq!(
            name(nearest_class(&skills, 0, &fixed, &[1.0, 0.0, 0.58, 3.0])),
            "floc_3_fixed"
        );
        assert_eq!(
            name(nearest_class(&skills, 0, &fixed, &[1.0, 0.0, 0.62, 3.0])),
            "floc_4_fixed"
        );
        // r_perc 3.4 in floc_3's class even at d_ref 0.3, the periodic arena its own skills
        assert_eq!(
            name(nearest_class(
                &skills,
                0,
                &[0.0, 6.0],
                &[1.0, 0.0, 0.3, 3.4]
            )),
            "floc_3_periodic"
        );
        // adversarial n_o 3.3: 1 width past adve_2's [2.9, 3.1], 3 before adve_3's
        assert_eq!(
            name(nearest_class(
                &skills,
                1,
                &fixed,
                &[1.0, 0.0, 1.0, 3.3, 0.3]
            )),
            "adve_2_fixed"
        );
    }

    #[test]
    fn map_labels_name_the_skills_without_their_arena() {
        let blend = Answer {
            kind: DecisionKind::Blend,
            members: vec![("floc_4_fixed".into(), 0.5), ("floc_3_fixed".into(), 0.5)],
        };
        assert_eq!(blend.map_label(), "floc_3+floc_4");
        assert_eq!(Answer::select("adve_2_periodic").map_label(), "adve_2");
        let refine = Answer {
            kind: DecisionKind::Refine,
            ..Answer::select("floc_3_fixed")
        };
        assert_eq!(refine.map_label(), "refine");
        assert_eq!(refine.describe(), "refine (floc_3_fixed)");
    }
}
