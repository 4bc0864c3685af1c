//! The actors Table III acts with: every library skill with weights, the stage-3 (d_ref 0.6)
//! skill, and Scheme 2's own MAPPO low level standing in for the three stage skills
//! (docs/hrl.md).

use std::collections::HashMap;
use std::path::Path;

use skillgraph_graph::Library;
use skillgraph_marl::hrl::StageSkills;
use skillgraph_marl::policy::Policy;

use crate::success::EXPECTED;
use crate::InputError;

/// The stage-3 (d_ref 0.6) skill's name in the protocol.
pub const SURVIVORS_SKILL: &str = "floc_d06_fixed";
/// Its default file, relative to the library directory.
pub const SURVIVORS_FILE: &str = "hrl/floc_d06_fixed.safetensors";

/// Where the MAPPO low-level skills of Scheme 2 lie, relative to the library directory: one file
/// per stage skill, named after the library skill it stands in for (docs/hrl.md).
pub const MAPPO_LOW_LEVEL_DIR: &str = "hrl/mappo";

/// The low level of Scheme 2 (HRL-MAPPO): its own MAPPO skills, or the local-MADDPG skills the skill
/// graph routes to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LowLevel {
    Mappo,
    Maddpg,
}

impl LowLevel {
    /// The name the results record (`mappo`, `maddpg`).
    pub fn name(self) -> &'static str {
        match self {
            LowLevel::Mappo => "mappo",
            LowLevel::Maddpg => "maddpg",
        }
    }
}

/// Every library skill with weights (files under `dir`), plus the stage-3 skill, as actors.
pub fn load_policies(
    library: &Library,
    dir: &Path,
    survivors: &Path,
) -> anyhow::Result<HashMap<String, Policy>> {
    let mut policies = crate::atlas::load_policies(library, dir)?;
    let bytes = std::fs::read(survivors).map_err(|e| {
        InputError::new(format!(
            "--survivors-skill: cannot read {}: {e} (train it: docs/hrl.md)",
            survivors.display()
        ))
    })?;
    let policy = Policy::from_safetensors(&bytes)
        .map_err(|e| InputError::new(format!("--survivors-skill: {e}")))?;
    policies.insert(SURVIVORS_SKILL.to_string(), policy);
    Ok(policies)
}

/// `policies` with each stage skill that has a file in `dir` (`<name>.safetensors`) replaced by it:
/// Scheme 2's own MAPPO low level; every stage skill must have one.
pub fn with_low_level(
    policies: &HashMap<String, Policy>,
    dir: &Path,
    stages: &StageSkills,
) -> anyhow::Result<HashMap<String, Policy>> {
    let mut out = policies.clone();
    for name in [&stages.flocking, &stages.fight, &stages.survivors] {
        let path = dir.join(format!("{name}.safetensors"));
        let bytes = std::fs::read(&path).map_err(|e| {
            InputError::new(format!(
                "--low-level mappo: cannot read {}: {e} (docs/hrl.md trains it)",
                path.display()
            ))
        })?;
        let policy = Policy::from_safetensors(&bytes)
            .map_err(|e| InputError::new(format!("--low-level mappo: {}: {e}", path.display())))?;
        out.insert(name.clone(), policy);
    }
    Ok(out)
}

/// The stage skills' names (the library's local-MADDPG skills, or Scheme 2's MAPPO skills standing
/// in for them; docs/hrl.md).
pub fn stage_skills() -> StageSkills {
    StageSkills {
        flocking: EXPECTED[0][0].to_string(),
        fight: EXPECTED[1][0].to_string(),
        survivors: SURVIVORS_SKILL.to_string(),
    }
}
