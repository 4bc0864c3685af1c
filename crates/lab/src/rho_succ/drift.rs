//! The drift axis of Table III (docs/hrl.md): the skill graph's query noise, scaled to each varying
//! feature's normalisation span; the expected answer of a perturbed query, read from the library's
//! class ranges; and the ideal model, the designed similarity (1 − δ_e)(1 − δ_t) under the
//! decision rule, to score on the same perturbed queries.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use skillgraph_graph::decision::{decide, QueryPoint};
use skillgraph_graph::manifest::SkillSpec;
use skillgraph_graph::schema::Feature;
use skillgraph_graph::{Decision, DecisionConfig, DecisionKind, GraphError, Library, Schema};

/// A class bound is met within this slack (the library's own inside test).
const SLACK: f64 = 1e-12;

/// What a query deserves from the library's class ranges alone.
#[derive(Clone, Debug, PartialEq)]
pub enum Expected {
    /// Inside these skills' classes: selecting any one of them is right.
    Select(Vec<String>),
    /// Outside every class, between the classes of these two skills along one feature and inside
    /// both in every other: their blend is right.
    Blend([String; 2]),
    /// Neither: only a refine is right.
    Refine,
}

impl Expected {
    /// Whether a decision of `kind` naming `skills` (repeats allowed) gives this answer.
    pub fn accepts<'a>(
        &self,
        kind: DecisionKind,
        skills: impl IntoIterator<Item = &'a str>,
    ) -> bool {
        let mut used: Vec<&str> = skills.into_iter().collect();
        used.sort_unstable();
        used.dedup();
        match self {
            Expected::Select(any) => {
                kind == DecisionKind::Select && used.len() == 1 && any.iter().any(|s| s == used[0])
            }
            Expected::Blend(pair) => {
                let mut want: Vec<&str> = pair.iter().map(String::as_str).collect();
                want.sort_unstable();
                kind == DecisionKind::Blend && used == want
            }
            Expected::Refine => kind == DecisionKind::Refine,
        }
    }
}

/// The library's classes and which features the drift axis perturbs, with their spans.
pub struct Drift {
    schema: Schema,
    skills: Vec<SkillSpec>,
    /// Per environment feature and per family feature: the normalisation span of a feature the
    /// classes give different ranges; `None` for a categorical feature or one every class gives
    /// the same range (a point feature such as v_max, or L), which is left alone.
    env_spans: Vec<Option<f64>>,
    task_spans: Vec<Vec<Option<f64>>>,
}

fn spans(features: &[Feature], classes: &[&[(f64, f64)]]) -> Vec<Option<f64>> {
    features
        .iter()
        .enumerate()
        .map(|(j, f)| {
            let varies = classes.windows(2).any(|w| w[0][j] != w[1][j]);
            (f.categories.is_none() && varies).then(|| {
                let (lo, hi) = f.norm_range();
                hi - lo
            })
        })
        .collect()
}

fn inside(x: &[f64], ranges: &[(f64, f64)]) -> bool {
    x.iter()
        .zip(ranges)
        .all(|(&v, &(lo, hi))| v >= lo - SLACK && v <= hi + SLACK)
}

/// Σ k_j·d_j / (extra + Σ k_j) with d_j the distance of `x_j` from `ranges_j` on features
/// normalised by their spans (0 inside): the margin δ of docs/model.md#samples, capped at 1.
fn margin(features: &[Feature], x: &[f64], ranges: &[(f64, f64)], extra: f64) -> f64 {
    let mut num = 0.0;
    let mut den = extra;
    for ((f, &v), &(lo, hi)) in features.iter().zip(x).zip(ranges) {
        let (a, b) = f.norm_range();
        let gap = (lo - v).max(v - hi).max(0.0) / (b - a);
        num += f.margin_weight * gap;
        den += f.margin_weight;
    }
    if den > 0.0 {
        (num / den).min(1.0)
    } else {
        0.0
    }
}

impl Drift {
    pub fn new(library: &Library) -> Result<Self, GraphError> {
        let resolved = library.resolve()?;
        let env_classes: Vec<&[(f64, f64)]> =
            resolved.env_classes.iter().map(Vec::as_slice).collect();
        let env_spans = spans(&library.schema.environment, &env_classes);
        let task_spans = library
            .schema
            .families
            .iter()
            .enumerate()
            .map(|(f, family)| {
                let classes: Vec<&[(f64, f64)]> = resolved
                    .task_classes
                    .iter()
                    .filter(|(fam, _)| *fam == f)
                    .map(|(_, r)| r.as_slice())
                    .collect();
                spans(&family.features, &classes)
            })
            .collect();
        Ok(Self {
            schema: library.schema.clone(),
            skills: resolved.skills,
            env_spans,
            task_spans,
        })
    }

    pub fn schema(&self) -> &Schema {
        &self.schema
    }

    /// The query with `u·span` added to every perturbed feature, u ~ U(−level, level) drawn per
    /// feature in order (environment first), kept inside the feature's domain; level 0 draws nothing.
    pub fn perturb(
        &self,
        env: &[f64],
        family: usize,
        task: &[f64],
        level: f64,
        rng: &mut ChaCha8Rng,
    ) -> (Vec<f64>, Vec<f64>) {
        let mut shift = |x: &[f64], spans: &[Option<f64>], features: &[Feature]| -> Vec<f64> {
            x.iter()
                .zip(spans)
                .zip(features)
                .map(|((&v, span), f)| match span {
                    Some(s) if level > 0.0 => {
                        (v + s * rng.random_range(-level..=level)).clamp(f.min, f.max)
                    }
                    _ => v,
                })
                .collect()
        };
        let env = shift(env, &self.env_spans, &self.schema.environment);
        let task = shift(
            task,
            &self.task_spans[family],
            &self.schema.families[family].features,
        );
        (env, task)
    }

    /// The answer the library's class ranges give the query ([`Expected`]).
    pub fn expected(&self, env: &[f64], family: usize, task: &[f64]) -> Expected {
        let candidates: Vec<&SkillSpec> = self
            .skills
            .iter()
            .filter(|s| s.family == family && inside(env, &s.env_ranges))
            .collect();
        let within: Vec<String> = candidates
            .iter()
            .filter(|s| inside(task, &s.task_ranges))
            .map(|s| s.name.clone())
            .collect();
        if !within.is_empty() {
            return Expected::Select(within);
        }
        // Between two classes along one feature k, inside both in every other: the pair with the
        // narrowest gap in k (the neighbours, not classes farther out).
        let mut best: Option<(f64, [String; 2])> = None;
        for (i, a) in candidates.iter().enumerate() {
            for b in &candidates[i + 1..] {
                if a.env_class != b.env_class {
                    continue;
                }
                for k in 0..task.len() {
                    let others = (0..task.len()).filter(|&m| m != k).all(|m| {
                        inside(&task[m..=m], &a.task_ranges[m..=m])
                            && inside(&task[m..=m], &b.task_ranges[m..=m])
                    });
                    let ((_, a_hi), (b_lo, _)) = if a.task_ranges[k].1 <= b.task_ranges[k].0 {
                        (a.task_ranges[k], b.task_ranges[k])
                    } else {
                        (b.task_ranges[k], a.task_ranges[k])
                    };
                    let between = task[k] > a_hi && task[k] < b_lo;
                    let gap = b_lo - a_hi;
                    if others && between && best.as_ref().is_none_or(|(g, _)| gap < *g) {
                        best = Some((gap, [a.name.clone(), b.name.clone()]));
                    }
                }
            }
        }
        best.map_or(Expected::Refine, |(_, pair)| Expected::Blend(pair))
    }

    /// The designed similarity of every skill: (1 − δ_e)(1 − δ_t), δ the margin from the query
    /// to the skill's class boxes (another family: δ_t = 1).
    pub fn ideal_scores(&self, env: &[f64], family: usize, task: &[f64]) -> Vec<f32> {
        self.skills
            .iter()
            .map(|s| {
                let se = 1.0 - margin(&self.schema.environment, env, &s.env_ranges, 0.0);
                let st = if s.family == family {
                    1.0 - margin(
                        &self.schema.families[family].features,
                        task,
                        &s.task_ranges,
                        self.schema.family_margin_weight,
                    )
                } else {
                    0.0
                };
                (se * st) as f32
            })
            .collect()
    }

    /// The ideal model's decision: the decision rule on [`Drift::ideal_scores`].
    pub fn ideal(
        &self,
        env: &[f64],
        family: usize,
        task: &[f64],
        cfg: &DecisionConfig,
    ) -> Decision {
        let scores = self.ideal_scores(env, family, task);
        decide(
            &self.schema,
            &self.skills,
            &scores,
            &QueryPoint { env, family, task },
            cfg,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use std::path::Path;

    fn drift() -> Drift {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../skills");
        Drift::new(&Library::load(&dir).unwrap()).unwrap()
    }

    const FIXED_6: [f64; 2] = [1.0, 6.0];
    const FLOCKING: usize = 0;
    const ADVERSARIAL: usize = 1;

    #[test]
    fn a_point_inside_a_class_expects_its_skill() {
        let d = drift();
        assert_eq!(
            d.expected(&FIXED_6, FLOCKING, &[1.0, 0.0, 0.4, 3.0]),
            Expected::Select(vec!["floc_3_fixed".into()])
        );
        // near the edge, still inside: d_ref 0.449 of [0.35, 0.45]
        assert_eq!(
            d.expected(&FIXED_6, ADVERSARIAL, &[1.0, 0.0, 1.0, 3.05, 0.309]),
            Expected::Select(vec!["adve_2_fixed".into()])
        );
        assert_eq!(
            d.expected(&[0.0, 6.0], FLOCKING, &[1.0, 0.0, 0.449, 3.0]),
            Expected::Select(vec!["floc_3_periodic".into()])
        );
    }

    #[test]
    fn a_point_between_two_classes_expects_their_blend() {
        let d = drift();
        let blend = |a: &str, b: &str| Expected::Blend([a.into(), b.into()]);
        // the paper's stage-3 query: between d_ref 0.4 and 0.8 at r_perc 3
        assert_eq!(
            d.expected(&FIXED_6, FLOCKING, &[1.0, 0.0, 0.6, 3.0]),
            blend("floc_3_fixed", "floc_4_fixed")
        );
        // n_o 3.2: between adve_2 (n_o 3) and adve_3 (n_o 4), not adve_1 (2) and adve_3
        assert_eq!(
            d.expected(&FIXED_6, ADVERSARIAL, &[1.0, 0.0, 1.0, 3.2, 0.3]),
            blend("adve_2_fixed", "adve_3_fixed")
        );
        // just past the d_ref class edge
        assert_eq!(
            d.expected(&FIXED_6, FLOCKING, &[1.0, 0.0, 0.46, 3.0]),
            blend("floc_3_fixed", "floc_4_fixed")
        );
    }

    #[test]
    fn a_point_outside_all_classes_and_bands_expects_a_refine() {
        let d = drift();
        // past the library's last d_ref class (the paper's refine query)
        assert_eq!(
            d.expected(&FIXED_6, FLOCKING, &[1.0, 0.0, 1.0, 3.0]),
            Expected::Refine
        );
        // outside in two features at once: n_o between classes and r_atta beyond its class
        assert_eq!(
            d.expected(&FIXED_6, ADVERSARIAL, &[1.0, 0.0, 1.0, 3.2, 0.32]),
            Expected::Refine
        );
        // another arena side than any environment class
        assert_eq!(
            d.expected(&[1.0, 8.0], FLOCKING, &[1.0, 0.0, 0.4, 3.0]),
            Expected::Refine
        );
    }

    #[test]
    fn an_answer_counts_only_with_its_kind_and_exact_members() {
        let sel = Expected::Select(vec!["a".into(), "b".into()]);
        assert!(sel.accepts(DecisionKind::Select, ["b"]));
        assert!(!sel.accepts(DecisionKind::Select, ["c"]));
        assert!(!sel.accepts(DecisionKind::Blend, ["a", "b"]));
        let blend = Expected::Blend(["a".into(), "b".into()]);
        assert!(blend.accepts(DecisionKind::Blend, ["b", "a"]));
        assert!(!blend.accepts(DecisionKind::Select, ["a"]));
        assert!(Expected::Refine.accepts(DecisionKind::Refine, ["a"]));
        assert!(!Expected::Refine.accepts(DecisionKind::Select, ["a"]));
    }

    #[test]
    fn noise_moves_only_the_features_the_classes_vary_in_by_their_span() {
        let d = drift();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let task = [1.0, 0.0, 0.4, 3.0];
        for _ in 0..200 {
            let (env, t) = d.perturb(&FIXED_6, FLOCKING, &task, 0.1, &mut rng);
            // boundary (categorical), L (one range in every class), v_max, v_min: untouched
            assert_eq!(env, FIXED_6);
            assert_eq!(t[..2], task[..2]);
            // d_ref within 10 % of its span 0.5, r_perc within 10 % of its span 4
            assert!((t[2] - 0.4).abs() <= 0.05 + 1e-12, "{t:?}");
            assert!((t[3] - 3.0).abs() <= 0.4 + 1e-12, "{t:?}");
        }
        let (_, t) = d.perturb(
            &FIXED_6,
            ADVERSARIAL,
            &[1.0, 0.0, 1.0, 3.0, 0.3],
            0.0,
            &mut rng,
        );
        assert_eq!(t, [1.0, 0.0, 1.0, 3.0, 0.3]);
    }

    #[test]
    fn the_ideal_model_answers_the_paper_queries_as_the_paper() {
        let d = drift();
        let cfg = DecisionConfig::default();
        let ideal = |fam, task: &[f64]| d.ideal(&FIXED_6, fam, task, &cfg);
        let sel = ideal(FLOCKING, &[1.0, 0.0, 0.4, 3.0]);
        assert_eq!(
            (sel.kind, sel.skills[0].skill.as_str()),
            (DecisionKind::Select, "floc_3_fixed")
        );
        let fight = ideal(ADVERSARIAL, &[1.0, 0.0, 1.0, 3.0, 0.3]);
        assert_eq!(
            (fight.kind, fight.skills[0].skill.as_str()),
            (DecisionKind::Select, "adve_2_fixed")
        );
        let blend = ideal(FLOCKING, &[1.0, 0.0, 0.6, 3.0]);
        let mut names: Vec<&str> = blend.skills.iter().map(|m| m.skill.as_str()).collect();
        names.sort_unstable();
        assert_eq!(
            (blend.kind, names),
            (DecisionKind::Blend, vec!["floc_3_fixed", "floc_4_fixed"])
        );
        assert_eq!(
            ideal(FLOCKING, &[1.0, 0.0, 1.0, 3.0]).kind,
            DecisionKind::Refine
        );
    }
}
