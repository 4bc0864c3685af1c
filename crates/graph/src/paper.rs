//! The paper's worked queries (section VI-B, Fig. 7), shipped beside the library as
//! `paper_queries.json`, and the one check of an answer against each case's expectation, shared
//! by the graph tests, the HTTP tests and `bench graph`.

use std::path::Path;

use serde::Deserialize;

use crate::decision::DecisionKind;
use crate::error::GraphError;
use crate::query::{Query, QueryResult};

/// File name of the cases in a library directory.
pub const PAPER_QUERIES_FILE: &str = "paper_queries.json";

/// What a case's answer must show.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Expectation {
    pub decision: DecisionKind,
    /// The top-ranked skill.
    pub top: Option<String>,
    /// The decision's base skill.
    pub base: Option<String>,
    /// The blend's members, in any order (their weights must sum to 1).
    pub members_exactly: Option<Vec<String>>,
    /// The base skill's family (skill names start with its first four letters).
    pub base_family: Option<String>,
    /// The base skill's environment (skill names end with it).
    pub base_environment: Option<String>,
}

/// One worked query.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct PaperCase {
    pub name: String,
    pub environment: Vec<f64>,
    pub family: String,
    pub task: Vec<f64>,
    pub expect: Expectation,
}

#[derive(Deserialize)]
struct CaseFile {
    cases: Vec<PaperCase>,
}

/// The cases of `<library_dir>/paper_queries.json`.
pub fn load(library_dir: &Path) -> Result<Vec<PaperCase>, GraphError> {
    let path = library_dir.join(PAPER_QUERIES_FILE);
    let text = std::fs::read_to_string(&path)
        .map_err(|e| GraphError::input("paper_queries", format!("{}: {e}", path.display())))?;
    let file: CaseFile = serde_json::from_str(&text)
        .map_err(|e| GraphError::input("paper_queries", format!("{}: {e}", path.display())))?;
    Ok(file.cases)
}

impl PaperCase {
    /// The case as a query with the default thresholds.
    pub fn query(&self) -> Query {
        Query::vectors(&self.environment, &self.family, &self.task)
    }

    /// `Ok` when `result` shows everything the case expects; otherwise what differs.
    pub fn check(&self, result: &QueryResult) -> Result<(), String> {
        let e = &self.expect;
        let d = &result.decision;
        let fail = |what: String| Err(format!("{}: {what} (decision {d:?})", self.name));
        if d.kind != e.decision {
            return fail(format!("decision {:?}, expected {:?}", d.kind, e.decision));
        }
        if let Some(top) = &e.top {
            let got = result.ranking.first().map(|r| &*r.skill);
            if got != Some(top.as_str()) {
                return fail(format!("top {got:?}, expected {top}"));
            }
        }
        if let Some(base) = &e.base {
            if &d.base != base {
                return fail(format!("base {}, expected {base}", d.base));
            }
        }
        if let Some(members) = &e.members_exactly {
            let mut want: Vec<&str> = members.iter().map(String::as_str).collect();
            let mut got: Vec<&str> = d.skills.iter().map(|m| m.skill.as_str()).collect();
            want.sort();
            got.sort();
            if want != got {
                return fail(format!("members {got:?}, expected {want:?}"));
            }
            let sum: f64 = d.skills.iter().map(|m| m.weight).sum();
            if (sum - 1.0).abs() > 1e-9 {
                return fail(format!("the weights sum to {sum}"));
            }
        }
        if let Some(family) = &e.base_family {
            let prefix: String = family.chars().take(4).collect();
            if !d.base.starts_with(&prefix) {
                return fail(format!("base {} is not of family {family}", d.base));
            }
        }
        if let Some(env) = &e.base_environment {
            if !d.base.ends_with(env.as_str()) {
                return fail(format!("base {} is not of environment {env}", d.base));
            }
        }
        Ok(())
    }
}
