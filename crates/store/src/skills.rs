//! Skill rows and their content-addressed weights. A skill is inserted whole (classes, weights
//! blob and row in the caller's transaction) and retired, never deleted.

pub use crate::records::skills::{
    NewSkill, SkillAdmission, SkillFilter, SkillRecord, SkillStatus, WeightsRef,
};

use crate::dispatch::dispatch;
use crate::error::StoreError;

dispatch! { skills;
    /// Stores a weights blob (once per content) and inserts the skill row.
    pub async fn insert(skill: &NewSkill<'_>) -> Result<(), StoreError>;
    pub async fn get(name: &str) -> Result<Option<SkillRecord>, StoreError>;
    /// One page of skills matching `filter`, in insertion order, and the number of all matches.
    pub async fn list(filter: &SkillFilter) -> Result<(Vec<SkillRecord>, usize), StoreError>;
    /// Marks an active skill retired; `false` when it was not active.
    pub async fn retire(name: &str) -> Result<bool, StoreError>;
    /// Records a skill's qualification; a pending skill that passed becomes admitted.
    pub async fn qualify(name: &str, qualification: &serde_json::Value, passed: bool)
        -> Result<(), StoreError>;
    /// Forces a pending skill into the library (`by`: who, when); `false` when it was not pending.
    pub async fn force(name: &str, by: &str) -> Result<bool, StoreError>;
    /// Number of active skills the graph may answer (admitted or forced).
    pub async fn count_active() -> Result<usize, StoreError>;
    /// The safetensors bytes of a skill's weights.
    pub async fn weights(sha256: &str) -> Result<Option<Vec<u8>>, StoreError>;
    /// The training reward curve (CSV) of a skill.
    pub async fn curve(name: &str) -> Result<Option<String>, StoreError>;
}
