//! The paper's three-stage demo (docs/scenario.md) against the served paper model: the scenario
//! asks the service at each stage and acts on its decision with the downloaded actors.

use skillgraph::lab::scenario::{run_scenarios, Options};
use skillgraph::lab::service::ServiceClient;
use skillgraph::sim::scenario::{Stage, StageEnd};

use crate::helpers::spawn_paper_app;

#[tokio::test]
async fn short_scenario_passes_all_three_stages_with_the_expected_decisions() {
    let app = spawn_paper_app().await;
    let mut options = Options::new(app.base.clone());
    options.seeds = 1;
    options.agents = 10;
    options.limits = [300, 600, 30];
    let (report, text) = tokio::task::spawn_blocking(move || {
        let mut out = Vec::new();
        let report = run_scenarios(&options, &mut out).unwrap();
        (report, String::from_utf8(out).unwrap())
    })
    .await
    .unwrap();
    let run = &report.cases[0].runs[0];
    let stages: Vec<Stage> = run.stages.iter().map(|s| s.record.stage).collect();
    assert_eq!(stages, Stage::ALL, "{text}");
    assert_eq!(run.stages[0].record.end, StageEnd::Encounter);
    assert!(matches!(
        run.stages[1].record.end,
        StageEnd::Eliminated { .. }
    ));
    assert_eq!(run.stages[2].record.end, StageEnd::Finished);
    assert_eq!(run.stages[2].record.steps, 30);
    let used: Vec<Vec<&str>> = run
        .stages
        .iter()
        .map(|s| {
            let mut names: Vec<&str> = s.skills.iter().map(|(n, _)| n.as_str()).collect();
            names.sort();
            names
        })
        .collect();
    assert_eq!(
        used,
        [
            vec!["floc_3_fixed"],
            vec!["adve_2_fixed"],
            vec!["floc_3_fixed", "floc_4_fixed"]
        ]
    );
    assert!(run.stages.iter().all(|s| s.success), "{text}");
    assert_eq!(report.rho_succ(), 1.0);
    assert!(text.lines().any(|l| l == "rho_succ 1.0000"), "{text}");
    assert!(text.contains("stage 2 adversarial: query"), "{text}");
    app.stop().await;
}

#[tokio::test]
async fn a_decided_skill_without_weights_is_an_error_naming_it() {
    let app = spawn_paper_app().await;
    let options = Options::new(app.base.clone());
    let err = tokio::task::spawn_blocking(move || {
        let mut client = ServiceClient::new(&options.server, options.token.clone()).unwrap();
        client.load("floc_9_nowhere").unwrap_err().to_string()
    })
    .await
    .unwrap();
    assert!(err.contains("`floc_9_nowhere`"), "{err}");
    assert!(err.contains("no weights"), "{err}");
    app.stop().await;
}
