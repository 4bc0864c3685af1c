//! `POST /v1/act`: observations (one row per agent) and a query or an explicit decision, and the
//! actions `a = Σ w_j a_j` of the decided skills' actors.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use crate::query::{MemberView, QueryRequest, QueryResponse};

/// Which skills act: a query decides, or the caller names them.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ActDecision {
    /// The skills and their weights (summing to 1), e.g. a blend decision's `skills`.
    pub skills: Vec<MemberView>,
}

/// Body of `POST /v1/act`: `observations` and exactly one of `query` and `decision`.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({
    "observations": [[0.1, 0.0, 0.2, -0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                      0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]],
    "decision": {"skills": [{"skill": "floc_3_fixed", "weight": 1.0}]}
}))]
pub struct ActRequest {
    /// One observation row per agent, each of the skills' observation size (28 for the paper's
    /// families, laid out as the simulator does).
    pub observations: Vec<Vec<f64>>,
    /// Answer this query and act with its decision (for `refine`: the base skill).
    #[serde(default)]
    pub query: Option<QueryRequest>,
    #[serde(default)]
    pub decision: Option<ActDecision>,
}

#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct ActResponse {
    /// One action row per observation row.
    pub actions: Vec<Vec<f64>>,
    /// The skills that acted and their weights.
    pub skills: Vec<MemberView>,
    pub obs_dim: usize,
    pub act_dim: usize,
    /// The query's answer when the request carried a query.
    pub query: Option<QueryResponse>,
}
