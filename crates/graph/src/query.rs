//! Utilisation (docs/model.md#decision-rule): parse and normalise a query, encode it, score every skill
//! (S_e, S_t, S = S_e·S_t), rank best first and decide. Batches encode all queries at once.

use std::cell::Cell;
use std::sync::Arc;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::decision::{decide, Decision, DecisionConfig, QueryPoint};
use crate::error::GraphError;
use crate::manifest::SkillSpec;
use crate::model::{GraphModel, Scores};
use crate::schema::{FeatureInput, Schema};
use crate::screen::Keep;

/// Ranking entries returned when a query does not say `top_k`.
pub const DEFAULT_TOP_K: usize = 32;

/// An environment + task query, features in paper order or by name, thresholds optional.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Query {
    pub environment: FeatureInput,
    pub family: String,
    pub task: FeatureInput,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha_high: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha_low: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_blend: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub span_guard: Option<bool>,
    /// How many ranking entries to return (default [`DEFAULT_TOP_K`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub top_k: Option<usize>,
}

impl Query {
    /// A query from plain vectors (paper order).
    pub fn vectors(environment: &[f64], family: &str, task: &[f64]) -> Query {
        Query {
            environment: FeatureInput::numbers(environment),
            family: family.to_string(),
            task: FeatureInput::numbers(task),
            alpha_high: None,
            alpha_low: None,
            max_blend: None,
            span_guard: None,
            top_k: None,
        }
    }
}

/// A validated query: raw features in schema order and the decision settings.
#[derive(Clone, Debug, PartialEq)]
pub struct ParsedQuery {
    pub env: Vec<f64>,
    pub family: usize,
    pub task: Vec<f64>,
    pub decision: DecisionConfig,
    pub top_k: usize,
}

impl ParsedQuery {
    pub fn parse(
        schema: &Schema,
        q: &Query,
        defaults: &DecisionConfig,
    ) -> Result<ParsedQuery, GraphError> {
        let env = Schema::parse_features(&schema.environment, &q.environment, "environment")?;
        let family = schema.family_index(&q.family)?;
        let task = Schema::parse_features(&schema.families[family].features, &q.task, "task")?;
        let decision = DecisionConfig {
            alpha_high: q.alpha_high.unwrap_or(defaults.alpha_high),
            alpha_low: q.alpha_low.unwrap_or(defaults.alpha_low),
            max_blend: q.max_blend.unwrap_or(defaults.max_blend),
            span_guard: q.span_guard.unwrap_or(defaults.span_guard),
        };
        decision.validate()?;
        let top_k = q.top_k.unwrap_or(DEFAULT_TOP_K);
        if top_k == 0 {
            return Err(GraphError::input("top_k", "must be at least 1"));
        }
        Ok(ParsedQuery {
            env,
            family,
            task,
            decision,
            top_k,
        })
    }
}

impl ParsedQuery {
    /// What the answer needs exact: the ranking and every skill that can enter the blend band.
    pub fn keep(&self) -> Keep {
        Keep {
            top_k: self.top_k,
            floor: self.decision.alpha_low,
        }
    }
}

/// One ranking row.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RankedSkill {
    pub skill: Arc<str>,
    pub score: f64,
    pub env_score: f64,
    pub task_score: f64,
}

/// The answer to a query: which model answered, the ranking (best first) and the decision.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct QueryResult {
    pub model_version: String,
    pub ranking: Vec<RankedSkill>,
    pub decision: Decision,
}

/// Indices of the `k` best scores, best first (ties: lower index first).
fn top_indices(total: &[f32], k: usize) -> Vec<usize> {
    let cmp = |a: &usize, b: &usize| total[*b].total_cmp(&total[*a]).then(a.cmp(b));
    let mut idx: Vec<usize> = (0..total.len()).collect();
    if k < idx.len() {
        idx.select_nth_unstable_by(k, cmp);
        idx.truncate(k);
    }
    idx.sort_unstable_by(cmp);
    idx
}

impl GraphModel {
    /// Answers one query with the model's defaults overridden by the query's own settings.
    pub fn query(&self, q: &Query, defaults: &DecisionConfig) -> Result<QueryResult, GraphError> {
        let p = ParsedQuery::parse(self.schema(), q, defaults)?;
        Ok(self.answer(&p))
    }

    /// Answers a parsed query. The two encoders run one after the other, in the opposite order
    /// from the previous query on the same thread, so a query starts on the weights the previous
    /// one used last. Measured when the weights were f32 (1.2 MB for the paper's shape, more than
    /// a 1 MB L2 cache): the two encoders' products alone 13.9 against 14.7 µs (median of 8
    /// alternating rounds), whole queries 24.9 against 25.5 µs; in half precision (0.6 MB) both
    /// fit and the order matters less. The results do not depend on the order.
    pub fn answer(&self, p: &ParsedQuery) -> QueryResult {
        thread_local! {
            static TASK_FIRST: Cell<bool> = const { Cell::new(false) };
        }
        let (e, t) = self.encode_inputs(&p.env, p.family, &p.task);
        let task_first = TASK_FIRST.with(|f| f.replace(!f.get()));
        let (h_env, h_task) = if task_first {
            let h_task = self.task_encoder.forward(&t);
            (self.env_encoder.forward(&e), h_task)
        } else {
            let h_env = self.env_encoder.forward(&e);
            (h_env, self.task_encoder.forward(&t))
        };
        let scores = self.score_encoded_keep(&h_env, &h_task, p.keep());
        self.result(p, &scores)
    }

    fn result(&self, p: &ParsedQuery, scores: &Scores) -> QueryResult {
        let all = self.skills();
        // The skills the scores are of, in index order (a screened query scores a few).
        let subset: Vec<SkillSpec>;
        let skills = match &scores.ids {
            None => all,
            Some(ids) => {
                subset = ids.iter().map(|&j| all[j].clone()).collect();
                &subset
            }
        };
        let ranking = top_indices(&scores.total, p.top_k)
            .into_iter()
            .map(|j| RankedSkill {
                skill: Arc::clone(&self.names[scores.ids.as_ref().map_or(j, |ids| ids[j])]),
                score: scores.total[j] as f64,
                env_score: scores.env[j] as f64,
                task_score: scores.task[j] as f64,
            })
            .collect();
        let point = QueryPoint {
            env: &p.env,
            family: p.family,
            task: &p.task,
        };
        let decision = decide(self.schema(), skills, &scores.total, &point, &p.decision);
        QueryResult {
            model_version: self.version().to_string(),
            ranking,
            decision,
        }
    }

    /// Answers many queries: all are parsed, then encoded together in two matrix products, then
    /// scored in parallel. Each query succeeds or fails on its own.
    pub fn query_batch(
        &self,
        queries: &[Query],
        defaults: &DecisionConfig,
    ) -> Vec<Result<QueryResult, GraphError>> {
        let parsed: Vec<Result<ParsedQuery, GraphError>> = queries
            .iter()
            .map(|q| ParsedQuery::parse(self.schema(), q, defaults))
            .collect();
        let ok: Vec<&ParsedQuery> = parsed.iter().filter_map(|p| p.as_ref().ok()).collect();
        let (env_dim, task_dim) = (self.env_encoder.in_dim(), self.task_encoder.in_dim());
        let mut env_in = Vec::with_capacity(ok.len() * env_dim);
        let mut task_in = Vec::with_capacity(ok.len() * task_dim);
        for p in &ok {
            let (e, t) = self.encode_inputs(&p.env, p.family, &p.task);
            env_in.extend(e);
            task_in.extend(t);
        }
        let h_env = self.env_encoder.forward_batch(&env_in, ok.len());
        let h_task = self.task_encoder.forward_batch(&task_in, ok.len());
        let dim = self.env_encoder.out_dim();
        let answers: Vec<QueryResult> = ok
            .par_iter()
            .enumerate()
            .map(|(i, p)| {
                let scores = self.score_encoded_keep(
                    &h_env[i * dim..(i + 1) * dim],
                    &h_task[i * dim..(i + 1) * dim],
                    p.keep(),
                );
                self.result(p, &scores)
            })
            .collect();
        let mut answers = answers.into_iter();
        parsed
            .into_iter()
            .map(|p| p.map(|_| answers.next().expect("one answer per parsed query")))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn top_indices_are_best_first_with_stable_ties() {
        let s = [0.2, 0.9, 0.5, 0.9, 0.1];
        assert_eq!(top_indices(&s, 3), vec![1, 3, 2]);
        assert_eq!(top_indices(&s, 10), vec![1, 3, 2, 0, 4]);
    }
}
