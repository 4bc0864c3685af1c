//! The select / blend / refine decision (docs/model.md#decision-rule): thresholds α_high / α_low, blend members
//! with matching spaces capped at `max_blend`, weights S_j / ΣS, and the span guard.

use serde::{Deserialize, Serialize};

use crate::error::GraphError;
use crate::manifest::SkillSpec;
use crate::schema::Schema;

/// Paper §V-B thresholds: select above α_high, refine at or below α_low.
pub const DEFAULT_ALPHA_HIGH: f64 = 0.95;
pub const DEFAULT_ALPHA_LOW: f64 = 0.85;
/// At most this many skills are blended (paper Fig. 7f blends two).
pub const DEFAULT_MAX_BLEND: usize = 2;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DecisionConfig {
    pub alpha_high: f64,
    pub alpha_low: f64,
    pub max_blend: usize,
    /// Refine instead of blending when the query lies outside the members' class span.
    pub span_guard: bool,
}

impl Default for DecisionConfig {
    fn default() -> Self {
        DecisionConfig {
            alpha_high: DEFAULT_ALPHA_HIGH,
            alpha_low: DEFAULT_ALPHA_LOW,
            max_blend: DEFAULT_MAX_BLEND,
            span_guard: true,
        }
    }
}

impl DecisionConfig {
    /// Requires 0 < α_low ≤ α_high < 1 and max_blend ≥ 1.
    pub fn validate(&self) -> Result<(), GraphError> {
        let (lo, hi) = (self.alpha_low, self.alpha_high);
        if !(hi.is_finite() && hi > 0.0 && hi < 1.0) {
            return Err(GraphError::input(
                "alpha_high",
                "must satisfy 0 < alpha_high < 1",
            ));
        }
        if !(lo.is_finite() && lo > 0.0 && lo < 1.0) {
            return Err(GraphError::input(
                "alpha_low",
                "must satisfy 0 < alpha_low < 1",
            ));
        }
        if lo > hi {
            return Err(GraphError::input("alpha_low", "must not exceed alpha_high"));
        }
        if self.max_blend == 0 {
            return Err(GraphError::input("max_blend", "must be at least 1"));
        }
        Ok(())
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DecisionKind {
    Select,
    Blend,
    Refine,
}

/// A skill used by the decision and its action weight.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Member {
    pub skill: String,
    pub weight: f64,
}

/// A blend candidate that was left out, and why.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Excluded {
    pub skill: String,
    pub score: f64,
    pub reason: String,
}

/// The decision of one query. For `refine`, `skills` is what to use meanwhile (the base skill).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    pub kind: DecisionKind,
    pub skills: Vec<Member>,
    pub excluded: Vec<Excluded>,
    /// The top-scoring skill: the selected one, or the base for blending and refining.
    pub base: String,
    pub reason: String,
}

/// The query's raw features: environment (schema order), family index, task (family order).
pub struct QueryPoint<'a> {
    pub env: &'a [f64],
    pub family: usize,
    pub task: &'a [f64],
}

/// `x` to 4 decimals without trailing zeros: the shortest form of `x` rounded to 4 decimals
/// (the exact-decimal `{:.4}` and a trim took about a microsecond a query, 5 % of its time).
fn fmt(x: f64) -> String {
    format!("{}", (x * 1e4).round() / 1e4)
}

/// First feature of the query outside the members' span ± tolerance, described.
fn outside_span(schema: &Schema, members: &[&SkillSpec], q: &QueryPoint<'_>) -> Option<String> {
    let check =
        |names: &[(String, f64)], ranges: &dyn Fn(&SkillSpec) -> &[(f64, f64)], values: &[f64]| {
            names.iter().enumerate().find_map(|(j, (name, tol))| {
                let lo = members
                    .iter()
                    .map(|m| ranges(m)[j].0)
                    .fold(f64::INFINITY, f64::min)
                    - tol;
                let hi = members
                    .iter()
                    .map(|m| ranges(m)[j].1)
                    .fold(f64::NEG_INFINITY, f64::max)
                    + tol;
                let x = values[j];
                (x < lo || x > hi)
                    .then(|| format!("{name} = {} is outside [{}, {}]", fmt(x), fmt(lo), fmt(hi)))
            })
        };
    let env: Vec<(String, f64)> = schema
        .environment
        .iter()
        .map(|f| (f.name.clone(), f.tolerance))
        .collect();
    let task: Vec<(String, f64)> = schema.families[q.family]
        .features
        .iter()
        .map(|f| (f.name.clone(), f.tolerance))
        .collect();
    check(&env, &|m: &SkillSpec| m.env_ranges.as_slice(), q.env)
        .or_else(|| check(&task, &|m: &SkillSpec| m.task_ranges.as_slice(), q.task))
}

/// Decides select / blend / refine from every skill's total score.
pub fn decide(
    schema: &Schema,
    skills: &[SkillSpec],
    scores: &[f32],
    q: &QueryPoint<'_>,
    cfg: &DecisionConfig,
) -> Decision {
    let top = (0..scores.len())
        .max_by(|&a, &b| scores[a].total_cmp(&scores[b]).then(b.cmp(&a)))
        .unwrap_or(0);
    let top_score = scores[top] as f64;
    let base = skills[top].name.clone();
    let refine = |reason: String, excluded: Vec<Excluded>| Decision {
        kind: DecisionKind::Refine,
        skills: vec![Member {
            skill: base.clone(),
            weight: 1.0,
        }],
        excluded,
        base: base.clone(),
        reason,
    };
    // The family comes first: a skill of another family is never selected or blended, however
    // high it scores.
    if skills[top].family != q.family {
        let fam = &schema.families[skills[top].family].name;
        return refine(
            format!("the best skill is a {fam} skill, not one of the queried family"),
            Vec::new(),
        );
    }
    if top_score > cfg.alpha_high {
        return Decision {
            kind: DecisionKind::Select,
            skills: vec![Member {
                skill: base.clone(),
                weight: 1.0,
            }],
            excluded: Vec::new(),
            base: base.clone(),
            reason: format!(
                "top score {} > alpha_high {}",
                fmt(top_score),
                fmt(cfg.alpha_high)
            ),
        };
    }
    if top_score <= cfg.alpha_low {
        return refine(
            format!(
                "top score {} <= alpha_low {}",
                fmt(top_score),
                fmt(cfg.alpha_low)
            ),
            Vec::new(),
        );
    }
    let mut band: Vec<usize> = (0..scores.len())
        .filter(|&j| {
            j != top && (scores[j] as f64) > cfg.alpha_low && (scores[j] as f64) <= cfg.alpha_high
        })
        .collect();
    band.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]).then(a.cmp(&b)));
    let t = &skills[top];
    let mut members = vec![top];
    let mut excluded = Vec::new();
    for j in band {
        let s = &skills[j];
        let reason = if (s.obs_dim, s.act_dim) != (t.obs_dim, t.act_dim) {
            Some(format!(
                "observation/action dims {}/{} differ from the top skill's {}/{}",
                s.obs_dim, s.act_dim, t.obs_dim, t.act_dim
            ))
        } else if s.family != t.family {
            Some("task family differs from the top skill's".to_string())
        } else if members.len() >= cfg.max_blend {
            Some(format!("beyond max_blend = {}", cfg.max_blend))
        } else {
            None
        };
        match reason {
            Some(reason) => excluded.push(Excluded {
                skill: s.name.clone(),
                score: scores[j] as f64,
                reason,
            }),
            None => members.push(j),
        }
    }
    if cfg.span_guard {
        let specs: Vec<&SkillSpec> = members.iter().map(|&j| &skills[j]).collect();
        if let Some(why) = outside_span(schema, &specs, q) {
            return refine(
                format!("span guard: {why} of the blend members' classes (an extrapolation)"),
                excluded,
            );
        }
    }
    let sum: f64 = members.iter().map(|&j| scores[j] as f64).sum();
    Decision {
        kind: DecisionKind::Blend,
        skills: members
            .iter()
            .map(|&j| Member {
                skill: skills[j].name.clone(),
                weight: scores[j] as f64 / sum,
            })
            .collect(),
        excluded,
        base,
        reason: format!(
            "alpha_low {} < top score {} <= alpha_high {}",
            fmt(cfg.alpha_low),
            fmt(top_score),
            fmt(cfg.alpha_high)
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manifest::tests::shipped;

    fn setup() -> (Schema, Vec<SkillSpec>) {
        let lib = shipped();
        let r = lib.resolve().unwrap();
        (lib.schema, r.skills)
    }

    fn scores_for(skills: &[SkillSpec], pairs: &[(&str, f32)]) -> Vec<f32> {
        skills
            .iter()
            .map(|s| {
                pairs
                    .iter()
                    .find(|p| p.0 == s.name)
                    .map(|p| p.1)
                    .unwrap_or(0.1)
            })
            .collect()
    }

    const ENV: [f64; 2] = [1.0, 6.0];

    #[test]
    fn numbers_in_reasons_have_four_decimals_at_most_as_with_a_trimmed_fixed_format() {
        let fixed = |x: f64| {
            format!("{:.4}", x)
                .trim_end_matches('0')
                .trim_end_matches('.')
                .to_string()
        };
        assert_eq!(fmt(0.95), "0.95");
        assert_eq!(fmt(1.0), "1");
        assert_eq!(fmt(0.97125), "0.9713");
        for k in 0..200_000u32 {
            // scores and thresholds: (0, 1], and a few above
            let x = (k as f64 * 0.618_033_988_7).fract() * 1.2 + 1e-6;
            assert_eq!(fmt(x), fixed(x), "{x}");
        }
    }

    #[test]
    fn select_when_top_score_above_alpha_high() {
        let (schema, skills) = setup();
        let s = scores_for(&skills, &[("floc_3_fixed", 0.97), ("floc_4_fixed", 0.9)]);
        let q = QueryPoint {
            env: &ENV,
            family: 0,
            task: &[1.0, 0.0, 0.4, 3.0],
        };
        let d = decide(&schema, &skills, &s, &q, &DecisionConfig::default());
        assert_eq!(d.kind, DecisionKind::Select);
        assert_eq!(
            d.skills,
            vec![Member {
                skill: "floc_3_fixed".into(),
                weight: 1.0
            }]
        );
    }

    #[test]
    fn blend_takes_the_two_best_candidates_weighted_by_score() {
        let (schema, skills) = setup();
        let s = scores_for(
            &skills,
            &[
                ("floc_3_fixed", 0.93),
                ("floc_4_fixed", 0.91),
                ("floc_1_fixed", 0.90),
                ("floc_5_fixed", 0.88),
            ],
        );
        let q = QueryPoint {
            env: &ENV,
            family: 0,
            task: &[1.0, 0.0, 0.6, 3.0],
        };
        let d = decide(&schema, &skills, &s, &q, &DecisionConfig::default());
        assert_eq!(d.kind, DecisionKind::Blend);
        let names: Vec<&str> = d.skills.iter().map(|m| m.skill.as_str()).collect();
        assert_eq!(names, ["floc_3_fixed", "floc_4_fixed"]);
        assert!((d.skills[0].weight - 0.93 / (0.93 + 0.91)).abs() < 1e-6);
        assert!((d.skills.iter().map(|m| m.weight).sum::<f64>() - 1.0).abs() < 1e-12);
        assert_eq!(d.excluded.len(), 2);
        assert!(d.excluded[0].reason.contains("max_blend"));
        // without the cap every candidate in the band is blended
        let all = DecisionConfig {
            max_blend: 10,
            ..DecisionConfig::default()
        };
        assert_eq!(decide(&schema, &skills, &s, &q, &all).skills.len(), 4);
    }

    #[test]
    fn blend_excludes_candidates_with_other_spaces() {
        let (schema, mut skills) = setup();
        let i = skills
            .iter()
            .position(|s| s.name == "floc_4_fixed")
            .unwrap();
        skills[i].obs_dim = 32;
        let s = scores_for(&skills, &[("floc_3_fixed", 0.93), ("floc_4_fixed", 0.91)]);
        let q = QueryPoint {
            env: &ENV,
            family: 0,
            task: &[1.0, 0.0, 0.5, 3.0],
        };
        let d = decide(&schema, &skills, &s, &q, &DecisionConfig::default());
        assert_eq!(d.skills.len(), 1);
        assert!(d.excluded[0].reason.contains("32/2"), "{:?}", d.excluded);
    }

    #[test]
    fn span_guard_refines_an_extrapolating_query_and_can_be_switched_off() {
        let (schema, skills) = setup();
        // d_ref 1.0 is beyond floc_4's 0.85 + tolerance 0.05
        let s = scores_for(&skills, &[("floc_4_fixed", 0.93), ("floc_2_fixed", 0.92)]);
        let q = QueryPoint {
            env: &ENV,
            family: 0,
            task: &[1.0, 0.0, 1.0, 3.0],
        };
        let d = decide(&schema, &skills, &s, &q, &DecisionConfig::default());
        assert_eq!(d.kind, DecisionKind::Refine);
        assert_eq!(d.base, "floc_4_fixed");
        assert!(
            d.reason.contains("d_ref = 1 is outside [0.7, 0.9]"),
            "{}",
            d.reason
        );
        let off = DecisionConfig {
            span_guard: false,
            ..DecisionConfig::default()
        };
        assert_eq!(
            decide(&schema, &skills, &s, &q, &off).kind,
            DecisionKind::Blend
        );
    }

    #[test]
    fn refine_when_top_at_or_below_alpha_low() {
        let (schema, skills) = setup();
        let s = scores_for(&skills, &[("adve_2_fixed", 0.85)]);
        let q = QueryPoint {
            env: &ENV,
            family: 1,
            task: &[1.0, 0.0, 1.0, 3.0, 0.8],
        };
        let d = decide(&schema, &skills, &s, &q, &DecisionConfig::default());
        assert_eq!(d.kind, DecisionKind::Refine);
        assert_eq!(d.skills[0].skill, "adve_2_fixed");
    }

    #[test]
    fn a_top_skill_of_another_family_is_never_selected() {
        let (schema, skills) = setup();
        // a crafted model whose best answer to a flocking query is an adversarial skill at 0.99
        let s = scores_for(&skills, &[("adve_2_fixed", 0.99), ("floc_3_fixed", 0.97)]);
        let q = QueryPoint {
            env: &ENV,
            family: 0,
            task: &[1.0, 0.0, 0.4, 3.0],
        };
        let d = decide(&schema, &skills, &s, &q, &DecisionConfig::default());
        assert_eq!(d.kind, DecisionKind::Refine, "{d:?}");
        assert_eq!(d.base, "adve_2_fixed");
        assert!(d.reason.contains("adversarial skill"), "{}", d.reason);
        // and in the blend band too
        let s = scores_for(&skills, &[("adve_2_fixed", 0.9), ("floc_3_fixed", 0.89)]);
        let d = decide(&schema, &skills, &s, &q, &DecisionConfig::default());
        assert_eq!(d.kind, DecisionKind::Refine, "{d:?}");
    }

    #[test]
    fn thresholds_are_validated() {
        let bad = [(0.9, 0.95), (1.0, 0.5), (0.9, 0.0), (f64::NAN, 0.5)];
        for (hi, lo) in bad {
            let c = DecisionConfig {
                alpha_high: hi,
                alpha_low: lo,
                ..DecisionConfig::default()
            };
            assert!(c.validate().is_err(), "{hi} {lo}");
        }
        DecisionConfig {
            alpha_high: 0.9,
            alpha_low: 0.9,
            ..DecisionConfig::default()
        }
        .validate()
        .unwrap();
    }
}
