//! The paper's worked queries (../shared/acceptance/paper_queries.json) over HTTP.

use serde_json::{json, Value};

use crate::helpers::{root, spawn_paper_app};

#[tokio::test]
async fn paper_cases_over_http_give_the_expected_decisions() {
    let app = spawn_paper_app().await;
    let text =
        std::fs::read_to_string(root().join("../shared/acceptance/paper_queries.json")).unwrap();
    let cases: Value = serde_json::from_str(&text).unwrap();
    let active = app.get("/readyz").await.json::<Value>().await.unwrap()["model_version"].clone();
    for case in cases["cases"].as_array().unwrap() {
        let name = &case["name"];
        let body = json!({"environment": case["environment"], "family": case["family"], "task": case["task"]});
        let response = app.query(&body).await;
        assert_eq!(response.status(), 200, "{name}");
        let version = response.headers()["x-model-version"]
            .to_str()
            .unwrap()
            .to_string();
        let r: Value = response.json().await.unwrap();
        assert_eq!(r["model_version"], active, "{name}");
        assert_eq!(version, active, "{name}");
        let d = &r["decision"];
        let expect = &case["expect"];
        assert_eq!(d["kind"], expect["decision"], "{name}: {d}");
        if let Some(top) = expect.get("top") {
            assert_eq!(&r["ranking"][0]["skill"], top, "{name}");
        }
        if let Some(base) = expect.get("base") {
            assert_eq!(&d["base"], base, "{name}");
        }
        if let Some(members) = expect.get("members_exactly") {
            let mut got: Vec<&str> = d["skills"]
                .as_array()
                .unwrap()
                .iter()
                .map(|m| m["skill"].as_str().unwrap())
                .collect();
            let mut want: Vec<&str> = members
                .as_array()
                .unwrap()
                .iter()
                .map(|m| m.as_str().unwrap())
                .collect();
            got.sort();
            want.sort();
            assert_eq!(got, want, "{name}");
            let sum: f64 = d["skills"]
                .as_array()
                .unwrap()
                .iter()
                .map(|m| m["weight"].as_f64().unwrap())
                .sum();
            assert!((sum - 1.0).abs() < 1e-9, "{name}: weights sum to {sum}");
        }
        let base = d["base"].as_str().unwrap();
        if let Some(family) = expect.get("base_family") {
            assert!(
                base.starts_with(&family.as_str().unwrap()[..4]),
                "{name}: base {base}"
            );
        }
        if let Some(env) = expect.get("base_environment") {
            assert!(base.ends_with(env.as_str().unwrap()), "{name}: base {base}");
        }
    }
    let batch = json!({"queries": cases["cases"].as_array().unwrap().iter()
        .map(|c| json!({"environment": c["environment"], "family": c["family"], "task": c["task"]}))
        .collect::<Vec<_>>()});
    let r: Value = app
        .post_json("/v1/query/batch", &batch, None)
        .await
        .json()
        .await
        .unwrap();
    for (case, result) in cases["cases"]
        .as_array()
        .unwrap()
        .iter()
        .zip(r["results"].as_array().unwrap())
    {
        assert_eq!(
            result["decision"]["kind"], case["expect"]["decision"],
            "batch {}",
            case["name"]
        );
    }
    app.stop().await;
}
