//! The expected outcome of an answer (docs/answers.md): the outcome atlas — each skill's and
//! each neighbouring blend's measured bar figures over a grid of its family's features — kept in
//! the database and in memory, and looked up (no simulation) for every query's answer. The atlas
//! shipped beside the library (`atlas.json`) is imported on first start, entries of skills the
//! library does not hold left out.

use std::sync::Arc;

use serde_json::json;
use skillgraph_graph::{Decision, DecisionKind, Query, Schema};
use skillgraph_marl::atlas::{self, Atlas, Entry, Expected, ATLAS_FILE, ATLAS_FORMAT};
use skillgraph_store::{atlas as atlas_rows, skills as skill_rows};

use super::{Service, ServiceError};

/// The atlas key of an entry: its members in order and its arena.
fn entry_key(entry: &Entry) -> String {
    let members: Vec<&str> = entry.members.iter().map(|m| m.skill.as_str()).collect();
    let env: Vec<String> = entry.env.iter().map(|x| x.to_string()).collect();
    format!("{}|{}", members.join("+"), env.join(","))
}

/// The skills (and weights) that act for a decision: the selected skill, the blend, or a
/// refine's base skill meanwhile.
fn acting(decision: &Decision) -> Vec<(&str, f64)> {
    match decision.kind {
        DecisionKind::Refine => vec![(decision.base.as_str(), 1.0)],
        _ => decision
            .skills
            .iter()
            .map(|m| (m.skill.as_str(), m.weight))
            .collect(),
    }
}

impl Service {
    /// Imports the library's `atlas.json` when the database holds no atlas yet; entries naming a
    /// skill the database does not hold are left out.
    pub(super) async fn import_atlas_if_none(&self) -> Result<(), ServiceError> {
        let path = self.config.library_dir.join(ATLAS_FILE);
        if !path.exists() {
            return Ok(());
        }
        let mut tx = self.store.begin().await?;
        if atlas_rows::grids(&mut tx).await?.is_some() {
            return Ok(());
        }
        let shipped = Atlas::load(&path)
            .map_err(|e| ServiceError::Internal(format!("cannot import the atlas: {e}")))?;
        atlas_rows::set_grids(&mut tx, &json!(shipped.grids)).await?;
        let mut kept = 0;
        for entry in &shipped.entries {
            let mut known = true;
            for m in &entry.members {
                known &= skill_rows::get(&mut tx, &m.skill).await?.is_some();
            }
            if let (true, Some(first)) = (known, entry.members.first()) {
                atlas_rows::put_entry(&mut tx, &first.skill, &entry_key(entry), &json!(entry))
                    .await?;
                kept += 1;
            }
        }
        skillgraph_store::commit(tx).await?;
        tracing::info!(entries = kept, file = %path.display(), "imported the outcome atlas");
        Ok(())
    }

    /// Reads the atlas from the database into memory (none when no atlas was imported).
    pub(super) async fn load_atlas(&self) -> Result<(), ServiceError> {
        let mut conn = self.store.read().await?;
        let Some(grids) = atlas_rows::grids(&mut conn).await? else {
            self.atlas.store(None);
            return Ok(());
        };
        let corrupt = |e: serde_json::Error| ServiceError::Internal(format!("stored atlas: {e}"));
        let entries = atlas_rows::entries(&mut conn)
            .await?
            .into_iter()
            .map(serde_json::from_value)
            .collect::<Result<Vec<Entry>, _>>()
            .map_err(corrupt)?;
        self.atlas.store(Some(Arc::new(Atlas {
            format: ATLAS_FORMAT.to_string(),
            grids: serde_json::from_value(grids).map_err(corrupt)?,
            wall_s: 0.0,
            entries,
        })));
        Ok(())
    }

    /// The expected outcome of `decision` at `query` from the atlas; `None` without an atlas or
    /// when it has no entry for the acting skill (or blend) in the query's arena.
    pub fn expected_outcome(
        &self,
        schema: &Schema,
        query: &Query,
        decision: &Decision,
    ) -> Option<Expected> {
        let atlas = self.atlas.load_full()?;
        let env =
            Schema::parse_features(&schema.environment, &query.environment, "environment").ok()?;
        let family = schema.family_index(&query.family).ok()?;
        let task =
            Schema::parse_features(&schema.families[family].features, &query.task, "task").ok()?;
        atlas::expected(&atlas, &acting(decision), &env, &task)
    }
}
