//! `POST /v1/query` and `/v1/query/batch`: the query and its answer as HTTP bodies. They mirror
//! `graph::Query` / `graph::QueryResult` field by field (exhaustive conversions, so the compiler
//! reports any drift).

use serde::{Deserialize, Serialize};
use skillgraph_graph::decision::{Decision, Excluded, Member};
use skillgraph_graph::query::RankedSkill;
use skillgraph_graph::schema::FeatureInput;
use skillgraph_graph::{DecisionKind, Query, QueryResult};
use utoipa::ToSchema;

use crate::jobs::JobStatusView;

/// An environment + task query (docs/model.md#decision-rule).
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"environment": [1, 6], "family": "flocking", "task": [1, 0, 0.4, 3]}))]
pub struct QueryRequest {
    /// Environment features: `[boundary, length]` or by name.
    #[schema(schema_with = crate::docs::features)]
    pub environment: FeatureInput,
    /// Task family, e.g. `flocking` or `adversarial`.
    pub family: String,
    /// Task features in the family's order (flocking: v_max, v_min, d_ref, r_perc) or by name.
    #[schema(schema_with = crate::docs::features)]
    pub task: FeatureInput,
    /// Select above this score (default 0.95); 0 < alpha_low ≤ alpha_high < 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha_high: Option<f64>,
    /// Refine at or below this score (default 0.85).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha_low: Option<f64>,
    /// Most skills in a blend (default 2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(minimum = 1)]
    pub max_blend: Option<usize>,
    /// Refine instead of blending outside the members' class span (default true).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub span_guard: Option<bool>,
    /// Ranking rows to return (default 32).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(minimum = 1)]
    pub top_k: Option<usize>,
}

impl QueryRequest {
    /// A query with the service's default decision settings.
    pub fn new(environment: FeatureInput, family: impl Into<String>, task: FeatureInput) -> Self {
        QueryRequest {
            environment,
            family: family.into(),
            task,
            alpha_high: None,
            alpha_low: None,
            max_blend: None,
            span_guard: None,
            top_k: None,
        }
    }
}

impl From<QueryRequest> for Query {
    fn from(r: QueryRequest) -> Query {
        let QueryRequest {
            environment,
            family,
            task,
            alpha_high,
            alpha_low,
            max_blend,
            span_guard,
            top_k,
        } = r;
        Query {
            environment,
            family,
            task,
            alpha_high,
            alpha_low,
            max_blend,
            span_guard,
            top_k,
        }
    }
}

/// A batch of queries, answered by one model version.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct BatchRequest {
    pub queries: Vec<QueryRequest>,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct RankedSkillView {
    pub skill: String,
    /// S = S_e · S_t.
    pub score: f64,
    pub env_score: f64,
    pub task_score: f64,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum DecisionKindView {
    Select,
    Blend,
    Refine,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct MemberView {
    pub skill: String,
    /// Action weight; the weights of a decision sum to 1.
    pub weight: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct ExcludedView {
    pub skill: String,
    pub score: f64,
    pub reason: String,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct DecisionView {
    pub kind: DecisionKindView,
    /// The skills to run and their weights; for `refine`, what to use meanwhile (the base skill).
    pub skills: Vec<MemberView>,
    /// Blend candidates that were left out, and why.
    pub excluded: Vec<ExcludedView>,
    /// The top-scoring skill.
    pub base: String,
    pub reason: String,
}

/// The refine job a `refine` decision queued (or reused).
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct JobRefView {
    pub id: i64,
    pub status: JobStatusView,
    /// Where to follow it.
    pub href: String,
    /// The refined skill, once the job has succeeded.
    pub result_skill: Option<String>,
}

/// An outcome-atlas cell the expected figures were interpolated from.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct AtlasCellView {
    /// The cell's task features (the family's order).
    pub task: Vec<f64>,
    /// Its interpolation weight (the weights sum to 1).
    pub weight: f64,
}

/// What the acting skill (or blend) is expected to do at the query, from the outcome atlas
/// (docs/answers.md): measured figures interpolated between grid cells, no simulation.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct ExpectedView {
    /// The library's bar figures: `{"family": "flocking", "distance_error_ratio", "order"}` or
    /// `{"family": "adversarial", "win_rate", "red_alive", "green_alive"}`.
    #[schema(schema_with = crate::docs::object)]
    pub metrics: serde_json::Value,
    pub cells: Vec<AtlasCellView>,
    /// The expected figures miss the library's bar.
    pub misses_bar: bool,
}

/// The answer to one query.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct QueryResponse {
    /// The graph model version that answered.
    pub model_version: String,
    /// Skills by score, best first.
    pub ranking: Vec<RankedSkillView>,
    pub decision: DecisionView,
    /// For a `refine` decision: the fine-tuning job for this target (use `decision.skills`, the
    /// base skill, meanwhile) — queued now, still open, or succeeded already; `null` otherwise
    /// or when none was queued (`job_note` says why).
    pub job: Option<JobRefView>,
    /// For a `refine` decision: why no job was queued (anonymous caller, quota, disabled), or
    /// what the succeeded job's skill is waiting for; `null` otherwise.
    pub job_note: Option<String>,
    /// What the acting skills are expected to do here (the outcome atlas); `null` when the atlas
    /// has no entry for them in this arena.
    #[serde(default)]
    pub expected: Option<ExpectedView>,
}

impl QueryResponse {
    /// The engine's answer, with the refine job it led to (if any) and the note about it (the
    /// expected outcome is set by the caller that has the atlas).
    pub fn new(result: QueryResult, job: Option<JobRefView>, job_note: Option<String>) -> Self {
        let QueryResult {
            model_version,
            ranking,
            decision,
        } = result;
        let Decision {
            kind,
            skills,
            excluded,
            base,
            reason,
        } = decision;
        QueryResponse {
            model_version,
            ranking: ranking
                .into_iter()
                .map(
                    |RankedSkill {
                         skill,
                         score,
                         env_score,
                         task_score,
                     }| RankedSkillView {
                        skill: skill.to_string(),
                        score,
                        env_score,
                        task_score,
                    },
                )
                .collect(),
            decision: DecisionView {
                kind: kind.into(),
                skills: skills.into_iter().map(MemberView::from).collect(),
                excluded: excluded
                    .into_iter()
                    .map(
                        |Excluded {
                             skill,
                             score,
                             reason,
                         }| ExcludedView {
                            skill,
                            score,
                            reason,
                        },
                    )
                    .collect(),
                base,
                reason,
            },
            job,
            job_note,
            expected: None,
        }
    }
}

impl From<DecisionKind> for DecisionKindView {
    fn from(kind: DecisionKind) -> Self {
        match kind {
            DecisionKind::Select => DecisionKindView::Select,
            DecisionKind::Blend => DecisionKindView::Blend,
            DecisionKind::Refine => DecisionKindView::Refine,
        }
    }
}

impl From<DecisionKindView> for DecisionKind {
    fn from(kind: DecisionKindView) -> Self {
        match kind {
            DecisionKindView::Select => DecisionKind::Select,
            DecisionKindView::Blend => DecisionKind::Blend,
            DecisionKindView::Refine => DecisionKind::Refine,
        }
    }
}

impl From<Member> for MemberView {
    fn from(Member { skill, weight }: Member) -> Self {
        MemberView { skill, weight }
    }
}

impl From<MemberView> for Member {
    fn from(MemberView { skill, weight }: MemberView) -> Self {
        Member { skill, weight }
    }
}

/// Answers of a batch, in request order.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct BatchResponse {
    pub model_version: String,
    pub results: Vec<QueryResponse>,
}
