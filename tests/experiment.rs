//! `skillgraph experiment refine` end to end on tiny settings: a small library whose skills carry
//! freshly initialised weights, a tiny graph model, 4 agents and a few short episodes.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::{json, Value};
use skillgraph::graph::{encoder::EncoderConfig, Library, TrainProtocol};
use skillgraph::lab::refine::{episodes_to_threshold, moving_average};
use skillgraph::marl::recipe::library_sim_config;
use skillgraph::marl::train::{TrainConfig, Trainer};
use skillgraph::registry::{Paths, Registry};
use skillgraph::sim::Family;
use tempfile::TempDir;

const SKILLS: [&str; 4] = [
    "floc_1_fixed",
    "floc_2_fixed",
    "floc_4_fixed",
    "adve_1_fixed",
];

/// A library of [`SKILLS`] (untrained weights when `with_weights`) and a data directory whose
/// database holds it, with a graph model trained on it with a protocol that takes well under a
/// second as the active one.
struct Fixture {
    _dir: TempDir,
    library: PathBuf,
    data: PathBuf,
}

/// A skill file with freshly initialised networks for the library simulator of its family.
fn untrained_skill(name: &str, path: &Path) {
    let (family, task) = if name.starts_with("adve_") {
        (Family::Adversarial, &[1.0, 0.0, 1.0, 3.0, 0.8][..])
    } else {
        (Family::Flocking, &[1.0, 0.0, 1.0, 3.0][..])
    };
    let sim = library_sim_config(&[1.0, 6.0], family.name(), task).unwrap();
    let mut config = TrainConfig::paper(family);
    config.buffer_capacity = config.maddpg.batch_size;
    let trainer = Trainer::new(sim, config).unwrap();
    let meta = json!({ "provenance": { "library": name } });
    trainer.skill(meta, false).save(path).unwrap();
}

fn fixture(with_weights: bool) -> Fixture {
    let dir = TempDir::new().unwrap();
    let (library, data) = (dir.path().join("skills"), dir.path().join("data"));
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("skills");
    let mut lib = Library::load(&shipped).unwrap();
    lib.skills.retain(|s| SKILLS.contains(&s.name.as_str()));
    lib.environments
        .retain(|e| lib.skills.iter().any(|s| s.environment == e.name));
    lib.tasks
        .retain(|t| lib.skills.iter().any(|s| s.task == t.name));
    std::fs::create_dir_all(&library).unwrap();
    for skill in &mut lib.skills {
        skill.metrics = None;
        skill.curve = None;
        skill.weights = with_weights.then(|| format!("{}.safetensors", skill.name));
        if let Some(file) = &skill.weights {
            untrained_skill(&skill.name, &library.join(file));
        }
    }
    lib.save(&library).unwrap();
    let protocol = TrainProtocol {
        sample_count: 10,
        encoder: EncoderConfig {
            hidden: vec![32],
            dim: 16,
            ..EncoderConfig::default()
        },
        iterations: 3,
        batch: 32,
        early_stop: None,
        ..TrainProtocol::default()
    };
    let paths = Paths {
        library: library.clone(),
        data: data.clone(),
    };
    Registry::open(&paths)
        .unwrap()
        .train(&protocol, &[])
        .unwrap();
    Fixture {
        _dir: dir,
        library,
        data,
    }
}

impl Fixture {
    /// `experiment refine` with tiny settings plus `extra` flags.
    fn refine(&self, family: &str, task: &str, extra: &[&str]) -> Output {
        Command::new(env!("CARGO_BIN_EXE_skillgraph"))
            .args(["experiment", "refine", "--env", "1,6", "--family", family])
            .args(["--task", task])
            .arg("--library")
            .arg(&self.library)
            .arg("--data")
            .arg(&self.data)
            .args(["--agents", "4", "--steps", "20", "--eval-episodes", "1"])
            .args(extra)
            .output()
            .unwrap()
    }

    fn out(&self) -> PathBuf {
        self.data.join("out")
    }
}

/// The value of the stdout line `name value`.
fn figure(stdout: &str, name: &str) -> String {
    stdout
        .lines()
        .find_map(|l| l.strip_prefix(name).and_then(|r| r.strip_prefix(' ')))
        .unwrap_or_else(|| panic!("no `{name}` line in:\n{stdout}"))
        .to_string()
}

#[test]
fn refine_vs_scratch_prints_episodes_to_threshold_and_writes_both_curves() {
    let f = fixture(true);
    let out = f.out();
    let result = f.refine(
        "flocking",
        "1,0,1,3",
        &[
            "--episodes",
            "6",
            "--window",
            "2",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    let stdout = String::from_utf8_lossy(&result.stdout);
    assert!(
        result.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&result.stderr)
    );
    let base = figure(&stdout, "base");
    assert!(SKILLS.iter().any(|s| base.starts_with(s)), "{base}");
    let scratch: usize = figure(&stdout, "scratch_episodes_to_threshold")
        .parse()
        .unwrap();
    assert!((2..=6).contains(&scratch), "{scratch}");
    let refine = figure(&stdout, "refine_episodes_to_threshold");
    assert!(
        refine == "none" || (2..=6).contains(&refine.parse::<usize>().unwrap()),
        "{refine}"
    );
    let threshold: f64 = figure(&stdout, "threshold")
        .trim_end_matches(" reward")
        .parse()
        .unwrap();
    for stem in ["refine", "scratch"] {
        let csv = std::fs::read_to_string(out.join(format!("{stem}.curve.csv"))).unwrap();
        assert_eq!(csv.lines().count(), 1 + 6, "{stem}");
    }
    let png = std::fs::read(out.join("refine_vs_scratch.png")).unwrap();
    assert_eq!(&png[..4], b"\x89PNG");
    let summary: Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert!((summary["threshold"].as_f64().unwrap() - threshold).abs() < 1e-5);
    assert_eq!(summary["scratch"]["episodes_to_threshold"], scratch);
    assert_eq!(summary["episodes"], 6);
    assert!(summary["refine"]["metrics"]["base"]["sha256"].is_string());
}

#[test]
fn a_top_skill_without_weights_is_an_input_error() {
    let f = fixture(false);
    let result = f.refine("flocking", "1,0,1,3", &["--episodes", "2", "--window", "1"]);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("no trained weights"), "{stderr}");
}

#[test]
fn bad_flags_are_input_errors_naming_the_flag() {
    let f = fixture(true);
    for (family, task, extra, flag) in [
        ("formation", "1,0,1,3", &["--episodes", "2"][..], "--family"),
        (
            "flocking",
            "1,0,1",
            &["--episodes", "2", "--window", "1"][..],
            "task",
        ),
        (
            "flocking",
            "1,0,1,3",
            &["--episodes", "2", "--window", "3"][..],
            "--window",
        ),
        (
            "flocking",
            "1,0,1,3",
            &["--episodes", "0"][..],
            "--episodes",
        ),
    ] {
        let result = f.refine(family, task, extra);
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{flag}: {stderr}");
        assert!(stderr.contains(flag), "{flag}: {stderr}");
    }
}

#[test]
fn episodes_to_threshold_counts_full_moving_average_windows_only() {
    let rewards: Vec<(f64, f64)> = [4.0, 0.0, 0.0, 1.0, 2.0, 3.0]
        .iter()
        .enumerate()
        .map(|(i, &r)| ((i + 1) as f64, r))
        .collect();
    let smooth = moving_average(&rewards, 2);
    assert_eq!(
        smooth,
        vec![(2.0, 2.0), (3.0, 0.0), (4.0, 0.5), (5.0, 1.5), (6.0, 2.5)]
    );
    // The lucky first episode (4.0) alone does not count: only full windows do.
    assert_eq!(episodes_to_threshold(&smooth, 2.5), Some(6));
    assert_eq!(episodes_to_threshold(&smooth, 2.0), Some(2));
    assert_eq!(episodes_to_threshold(&smooth, 3.0), None);
    assert!(moving_average(&rewards, 7).is_empty());
}
