//! `openapi.yaml` is generated from the router's route list: the committed file must equal the
//! generated one (set `UPDATE_OPENAPI=1` to rewrite it), and every documented operation must be
//! routed by the running server.

use serde_json::Value;

use crate::helpers::{root, spawn_app};

#[test]
fn committed_openapi_yaml_matches_the_router() {
    let generated = skillgraph::api::openapi_yaml();
    let path = root().join("openapi.yaml");
    if std::env::var_os("UPDATE_OPENAPI").is_some() {
        std::fs::write(&path, &generated).unwrap();
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == generated,
        "openapi.yaml is out of date with the router; run `UPDATE_OPENAPI=1 cargo test -p skillgraph --test api openapi` and commit it"
    );
}

#[test]
fn document_is_openapi_3_1_with_problem_responses_and_bearer_auth() {
    let doc: Value = serde_json::to_value(skillgraph::api::openapi()).unwrap();
    assert!(doc["openapi"].as_str().unwrap().starts_with("3.1"));
    assert_eq!(
        doc["components"]["securitySchemes"]["bearer"]["scheme"],
        "bearer"
    );
    assert!(doc["components"]["schemas"]["Problem"].is_object());
    for (path, item) in doc["paths"].as_object().unwrap() {
        for (method, op) in item.as_object().unwrap() {
            let responses = op["responses"].as_object().unwrap();
            assert!(
                responses.contains_key("default"),
                "{method} {path} lacks the default problem response"
            );
            if path.starts_with("/v1/") {
                assert!(responses.contains_key("401"), "{method} {path} lacks 401");
            }
        }
    }
}

/// Every documented operation reaches a handler: neither 405 nor the no-route 404. Requests carry
/// a body of the wrong media type (or name nothing that exists) so they change nothing.
#[tokio::test]
async fn every_documented_operation_is_routed() {
    let app = spawn_app().await;
    let before = app.db_digest().await;
    let doc: Value = serde_json::to_value(skillgraph::api::openapi()).unwrap();
    let mut operations = 0;
    for (path, item) in doc["paths"].as_object().unwrap() {
        let concrete = path
            .replace("{name}", "no_such_skill")
            .replace("{version}", "g000000000000")
            .replace("{id}", "999999");
        for method in item.as_object().unwrap().keys() {
            let req = match method.as_str() {
                "get" => app.client.get(app.url(&concrete)),
                "post" => app
                    .client
                    .post(app.url(&concrete))
                    .header("content-type", "text/plain")
                    .body("x"),
                other => panic!("unexpected method {other}"),
            };
            let r = req.bearer_auth(&app.operator).send().await.unwrap();
            let status = r.status().as_u16();
            let body = r.text().await.unwrap();
            assert_ne!(status, 405, "{method} {path}");
            assert!(
                !body.contains("no-route"),
                "{method} {path} is documented but not routed"
            );
            operations += 1;
        }
    }
    assert!(operations >= 20, "{operations} operations");
    assert_eq!(app.db_digest().await, before);
    app.stop().await;
}
