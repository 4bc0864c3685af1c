//! Training a skill library (docs/library.md): one plan per manifest skill (its simulator, the
//! library recipe and their fingerprint), the up-to-date check that makes a run resumable, and
//! training one skill into the manifest with its evaluations against both red rules.

use std::path::Path;
use std::sync::Mutex;

use anyhow::Context;
use serde_json::json;
use sha2::{Digest, Sha256};
use skillgraph_graph::manifest::{Library, SkillEntry};
use skillgraph_graph::schema::Feature;
use skillgraph_marl::bars::{self, BarCheck};
use skillgraph_marl::evaluate::{evaluate, EvalConfig};
use skillgraph_marl::mlp::Mlp;
use skillgraph_marl::recipe::{library_probe, library_sim_config, library_train_config};
use skillgraph_marl::run::{self, Probe, RunOptions};
use skillgraph_marl::train::{RoundLog, TrainConfig, Trainer};
use skillgraph_sim::{Family, RedModel, SimConfig};

/// One skill to train: its simulator, its training configuration and their fingerprint.
#[derive(Debug, Clone)]
pub struct Plan {
    pub name: String,
    pub sim: SimConfig,
    pub config: TrainConfig,
    pub probe: Probe,
    /// SHA-256 of the configuration, the simulator and the probe schedule, recorded with the
    /// trained skill as `training_key`.
    pub key: String,
}

/// What the plans of a library run share.
#[derive(Debug, Clone)]
pub struct PlanOptions<'a> {
    /// Only skills whose name matches: `*` wildcards, comma-separated alternatives.
    pub only: Option<&'a str>,
    /// Training seed of every skill.
    pub seed: u64,
    /// Episodes per skill instead of the recipe's.
    pub episodes: Option<usize>,
    /// The red rule adversarial skills are trained against.
    pub red: RedModel,
}

/// `*`-wildcard match of a whole name.
fn glob(pattern: &str, name: &str) -> bool {
    let parts: Vec<&str> = pattern.split('*').collect();
    if parts.len() == 1 {
        return pattern == name;
    }
    let (first, last) = (parts[0], parts[parts.len() - 1]);
    if !name.starts_with(first) || !name[first.len()..].ends_with(last) {
        return false;
    }
    let mut rest = &name[first.len()..name.len() - last.len()];
    for part in &parts[1..parts.len() - 1] {
        match rest.find(part) {
            Some(i) => rest = &rest[i + part.len()..],
            None => return false,
        }
    }
    true
}

/// Whether `name` matches `only` (`*` wildcards, comma-separated alternatives; `None` matches
/// every name).
pub fn matches(only: Option<&str>, name: &str) -> bool {
    only.is_none_or(|o| o.split(',').map(str::trim).any(|p| glob(p, name)))
}

/// The nominal value (range midpoint) of the feature `name`, from a class's `ranges` in the
/// order of `features`.
pub fn nominal(features: &[Feature], ranges: &[(f64, f64)], name: &str) -> anyhow::Result<f64> {
    let i = features
        .iter()
        .position(|f| f.name == name)
        .with_context(|| format!("the schema has no feature `{name}`"))?;
    Ok(0.5 * (ranges[i].0 + ranges[i].1))
}

/// Training plans of the library's skills (those matching `options.only`), in manifest order.
pub fn plans(lib: &Library, options: &PlanOptions) -> anyhow::Result<Vec<Plan>> {
    let resolved = lib.resolve()?;
    let mut out = Vec::new();
    for spec in resolved
        .skills
        .iter()
        .filter(|s| matches(options.only, &s.name))
    {
        let family = &lib.schema.families[spec.family];
        let sim_family =
            Family::parse(&family.name).map_err(|e| anyhow::anyhow!("skill {}: {e}", spec.name))?;
        let env = [
            nominal(&lib.schema.environment, &spec.env_ranges, "boundary")?,
            nominal(&lib.schema.environment, &spec.env_ranges, "length")?,
        ];
        let task = sim_family
            .feature_names()
            .iter()
            .map(|n| nominal(&family.features, &spec.task_ranges, n))
            .collect::<anyhow::Result<Vec<f64>>>()?;
        let mut sim = library_sim_config(&env, &family.name, &task)
            .with_context(|| format!("skill {}", spec.name))?;
        sim.set_red_model(options.red);
        let mut config = library_train_config(sim_family);
        config.seed = options.seed;
        if let Some(episodes) = options.episodes {
            config.episodes = episodes;
        }
        let probe = library_probe(sim_family, sim.boundary);
        let canon = serde_json::to_vec(&json!({ "config": config, "sim": sim, "probe": probe }))?;
        let key = hex::encode(Sha256::digest(canon));
        out.push(Plan {
            name: spec.name.clone(),
            sim,
            config,
            probe,
            key,
        });
    }
    Ok(out)
}

/// Already trained with the same configuration: the weights file exists in `dir` and the
/// recorded training key is `key`.
pub fn up_to_date(dir: &Path, entry: &SkillEntry, key: &str) -> bool {
    let recorded = entry
        .metrics
        .as_ref()
        .and_then(|m| m.get("training_key"))
        .and_then(|k| k.as_str());
    let file = entry.weights.as_ref().map(|w| dir.join(w));
    recorded == Some(key) && file.is_some_and(|f| f.is_file())
}

/// A skill trained by [`train_one`].
#[derive(Debug, Clone)]
pub struct TrainedPlan {
    pub episodes: usize,
    pub train_s: f64,
    /// The final evaluation against the library bar.
    pub check: BarCheck,
}

/// Trains `plan`'s skill (reporting each round to `on_round`), evaluates it before and after —
/// an adversarial skill also against the other red rule — writes its weights and curve into
/// `dir` and records it in the manifest, which is saved at once so a stopped run resumes.
pub fn train_one(
    plan: &Plan,
    dir: &Path,
    lib: &Mutex<Library>,
    on_round: impl FnMut(&RoundLog),
) -> anyhow::Result<TrainedPlan> {
    let trainer = Trainer::new(plan.sim.clone(), plan.config)?;
    let eval = EvalConfig::default();
    let untrained = evaluate(trainer.learner().actor(), &plan.sim, &eval, None)?;
    // Adversarial skills are also evaluated against the other red rule.
    let other_red = plan.sim.red_model().map(|m| match m {
        RedModel::Paper => RedModel::Reference,
        RedModel::Reference => RedModel::Paper,
    });
    let against = |actor: &Mlp, red: RedModel| {
        let mut sim = plan.sim.clone();
        sim.set_red_model(red);
        evaluate(actor, &sim, &eval, None)
    };
    let untrained_other = other_red
        .map(|red| against(trainer.learner().actor(), red))
        .transpose()?;
    let opts = RunOptions {
        checkpoint: None,
        eval,
        probe: Some(plan.probe),
        provenance: Some(json!({ "library": plan.name })),
    };
    let trained = run::run(trainer, &opts, on_round)?;
    let boundary = plan.sim.boundary;
    let check = bars::check(&trained.evaluation, boundary);
    let first_pass = trained
        .probes
        .iter()
        .find(|p| bars::check(&p.evaluation, boundary).passed)
        .map(|p| p.episode);
    let probes: Vec<serde_json::Value> = trained
        .probes
        .iter()
        .map(|p| {
            let passed = bars::check(&p.evaluation, boundary).passed;
            json!({ "episode": p.episode, "score": p.evaluation.score(), "bar_passed": passed })
        })
        .collect();
    let trained_other = other_red
        .map(|red| against(&trained.skill.actor, red))
        .transpose()?;
    let weights = format!("{}.safetensors", plan.name);
    let curve = format!("{}.curve.csv", plan.name);
    trained.skill.save(&dir.join(&weights))?;
    trained.curve.write_csv(&dir.join(&curve))?;
    let metrics = json!({
        "evaluation": trained.evaluation,
        "bar": check,
        "untrained": untrained,
        "evaluation_other_red": trained_other,
        "untrained_other_red": untrained_other,
        "episodes": trained.episodes,
        "selected_episode": trained.selected_episode,
        "first_probe_passing_bar": first_pass,
        "train_seconds": trained.train_s,
        "probes": probes,
        "training_key": plan.key,
    });
    let mut lib = lib.lock().expect("manifest lock");
    let entry = lib
        .skills
        .iter_mut()
        .find(|s| s.name == plan.name)
        .expect("planned skills exist");
    entry.weights = Some(weights);
    entry.obs_dim = trained.skill.obs_dim();
    entry.act_dim = trained.skill.act_dim();
    entry.curve = Some(curve);
    entry.metrics = Some(metrics);
    entry.provenance = Some(format!(
        "trained here: local-MADDPG, {} episodes (policy of episode {}), seed {}",
        trained.episodes, trained.selected_episode, plan.config.seed
    ));
    lib.save(dir)?;
    Ok(TrainedPlan {
        episodes: trained.episodes,
        train_s: trained.train_s,
        check,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> (std::path::PathBuf, Library) {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../skills");
        let lib = Library::load(&dir).unwrap();
        (dir, lib)
    }

    #[test]
    fn only_takes_wildcards_and_comma_separated_alternatives() {
        assert!(matches(None, "floc_3_fixed"));
        assert!(matches(Some("floc_3_fixed"), "floc_3_fixed"));
        assert!(!matches(Some("floc_3"), "floc_3_fixed"));
        assert!(matches(Some("floc_*_fixed"), "floc_3_fixed"));
        assert!(matches(Some("adve_*, floc_*"), "floc_3_periodic"));
        assert!(matches(Some("*_f*d"), "floc_3_fixed"));
        assert!(!matches(Some("*_periodic"), "floc_3_fixed"));
    }

    #[test]
    fn plans_follow_the_manifest_and_their_key_covers_the_configuration() {
        let (_, lib) = shipped();
        let options = PlanOptions {
            only: Some("floc_*_fixed"),
            seed: 7,
            episodes: Some(12),
            red: RedModel::Paper,
        };
        let plans = plans(&lib, &options).unwrap();
        assert!(!plans.is_empty());
        let in_manifest: Vec<&str> = lib
            .skills
            .iter()
            .map(|s| s.name.as_str())
            .filter(|n| matches(options.only, n))
            .collect();
        let planned: Vec<&str> = plans.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(planned, in_manifest);
        assert!(plans
            .iter()
            .all(|p| p.config.seed == 7 && p.config.episodes == 12));
        let reseeded = super::plans(&lib, &PlanOptions { seed: 8, ..options }).unwrap();
        assert_ne!(plans[0].key, reseeded[0].key);
        assert_eq!(plans[0].key, super::plans(&lib, &options).unwrap()[0].key);
    }

    #[test]
    fn a_skill_is_up_to_date_with_its_key_and_its_weights_file() {
        let (dir, lib) = shipped();
        let mut entry = lib
            .skills
            .iter()
            .find(|s| s.weights.is_some())
            .unwrap()
            .clone();
        entry.metrics = Some(json!({ "training_key": "k" }));
        assert!(up_to_date(&dir, &entry, "k"));
        assert!(!up_to_date(&dir, &entry, "other"));
        entry.weights = Some("no-such.safetensors".into());
        assert!(!up_to_date(&dir, &entry, "k"));
    }

    #[test]
    fn the_nominal_value_is_the_middle_of_the_range() {
        let (_, lib) = shipped();
        let features = &lib.schema.environment;
        let ranges = vec![(0.0, 1.0); features.len()];
        assert_eq!(nominal(features, &ranges, &features[0].name).unwrap(), 0.5);
        assert!(nominal(features, &ranges, "no_such_feature").is_err());
    }
}
