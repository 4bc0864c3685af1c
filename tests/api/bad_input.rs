//! The bad-input matrix: each case gets its 4xx, a problem body naming the field, and leaves the
//! database unchanged.

use reqwest::multipart::{Form, Part};
use reqwest::RequestBuilder;
use serde_json::{json, Value};

use crate::helpers::{flocking_skill, skill_weights, spawn_app_with, TestApp};

/// Small limits so the oversize cases stay small.
const JSON_LIMIT: usize = 4096;
const WEIGHTS_LIMIT: usize = 512 * 1024;

fn q(task: Value) -> Value {
    json!({"environment": [1, 6], "family": "flocking", "task": task})
}

enum Body {
    Json(Value),
    Raw(&'static str, Vec<u8>),
    Upload(Value, Vec<u8>),
    UploadParts(Vec<(&'static str, Vec<u8>)>),
    Empty,
}

struct Case {
    name: &'static str,
    method: &'static str,
    path: &'static str,
    body: Body,
    status: u16,
    field: Option<&'static str>,
}

fn case(
    name: &'static str,
    method: &'static str,
    path: &'static str,
    body: Body,
    status: u16,
    field: Option<&'static str>,
) -> Case {
    Case {
        name,
        method,
        path,
        body,
        status,
        field,
    }
}

fn request(app: &TestApp, c: &Case) -> RequestBuilder {
    let req = match c.method {
        "GET" => app.client.get(app.url(c.path)),
        _ => app.client.post(app.url(c.path)),
    }
    .bearer_auth(&app.operator);
    match &c.body {
        Body::Json(v) => req.json(v),
        Body::Raw(ct, bytes) => req.header("content-type", *ct).body(bytes.clone()),
        Body::Upload(meta, weights) => req.multipart(
            Form::new()
                .text("metadata", meta.to_string())
                .part("weights", Part::bytes(weights.clone())),
        ),
        Body::UploadParts(parts) => {
            let form = parts
                .iter()
                .fold(Form::new(), |f, (n, b)| f.part(*n, Part::bytes(b.clone())));
            req.multipart(form)
        }
        Body::Empty => req,
    }
}

fn cases() -> Vec<Case> {
    use Body::*;
    let upload = |meta: Value| Upload(meta, skill_weights(28, 2));
    let mut wrong_dims = flocking_skill("wrong_dims", 0.6, 3.0);
    wrong_dims["obs_dim"] = json!(30);
    vec![
        case(
            "wrong vector length",
            "POST",
            "/v1/query",
            Json(q(json!([1, 0, 0.4]))),
            422,
            Some("task"),
        ),
        case(
            "wrong environment length",
            "POST",
            "/v1/query",
            Json(json!({"environment": [1], "family": "flocking", "task": [1, 0, 0.4, 3]})),
            422,
            Some("environment"),
        ),
        case(
            "unknown family",
            "POST",
            "/v1/query",
            Json(json!({"environment": [1, 6], "family": "formation", "task": [1]})),
            422,
            Some("family"),
        ),
        case(
            "unknown feature name",
            "POST",
            "/v1/query",
            Json(json!({"environment": [1, 6], "family": "flocking", "task": {"speed": 1}})),
            422,
            Some("task.speed"),
        ),
        case(
            "NaN as a string",
            "POST",
            "/v1/query",
            Json(q(json!([1, 0, "NaN", 3]))),
            422,
            Some("task[2]"),
        ),
        case(
            "infinity as a string",
            "POST",
            "/v1/query",
            Json(q(json!([1, 0, "inf", 3]))),
            422,
            Some("task[2]"),
        ),
        case(
            "null feature",
            "POST",
            "/v1/query",
            Json(q(json!([1, 0, null, 3]))),
            422,
            Some("task[2]"),
        ),
        case(
            "unknown category",
            "POST",
            "/v1/query",
            Json(json!({"environment": ["open", 6], "family": "flocking", "task": [1, 0, 0.4, 3]})),
            422,
            Some("environment[0]"),
        ),
        case(
            "huge exponent",
            "POST",
            "/v1/query",
            Raw(
                "application/json",
                br#"{"environment": [1, 6], "family": "flocking", "task": [1, 0, 1e999, 3]}"#
                    .to_vec(),
            ),
            400,
            Some("task[2]"),
        ),
        // Out of each feature's declared domain (skills/library.json): refused at the edge, so no
        // refine job is queued (the operator token could enqueue one) and nothing is stored.
        case(
            "negative arena length",
            "POST",
            "/v1/query",
            Json(json!({"environment": [1, -6], "family": "flocking", "task": [1, 0, 0.4, 3]})),
            422,
            Some("environment[1]"),
        ),
        case(
            "boundary between its codes",
            "POST",
            "/v1/query",
            Json(json!({"environment": [0.5, 6], "family": "flocking", "task": [1, 0, 0.4, 3]})),
            422,
            Some("environment[0]"),
        ),
        case(
            "a billion opponents",
            "POST",
            "/v1/query",
            Json(
                json!({"environment": [1, 6], "family": "adversarial", "task": [1, 0, 1, 1e9, 0.3]}),
            ),
            422,
            Some("task[3]"),
        ),
        case(
            "d_ref of 1e308",
            "POST",
            "/v1/query",
            Json(q(json!([1, 0, 1e308, 3]))),
            422,
            Some("task[2]"),
        ),
        case(
            "d_ref of 1e308 in an act query",
            "POST",
            "/v1/act",
            Json(
                json!({"observations": [vec![0.0; 28]], "query": {"environment": [1, 6], "family": "flocking", "task": [1, 0, 1e308, 3]}}),
            ),
            422,
            Some("task[2]"),
        ),
        case(
            "alpha_high above 1",
            "POST",
            "/v1/query",
            Json(
                json!({"environment": [1, 6], "family": "flocking", "task": [1, 0, 0.4, 3], "alpha_high": 1.5}),
            ),
            422,
            Some("alpha_high"),
        ),
        case(
            "alpha_low above alpha_high",
            "POST",
            "/v1/query",
            Json(
                json!({"environment": [1, 6], "family": "flocking", "task": [1, 0, 0.4, 3], "alpha_high": 0.9, "alpha_low": 0.95}),
            ),
            422,
            Some("alpha_low"),
        ),
        case(
            "negative alpha_low",
            "POST",
            "/v1/query",
            Json(
                json!({"environment": [1, 6], "family": "flocking", "task": [1, 0, 0.4, 3], "alpha_low": -0.1}),
            ),
            422,
            Some("alpha_low"),
        ),
        case(
            "max_blend zero",
            "POST",
            "/v1/query",
            Json(
                json!({"environment": [1, 6], "family": "flocking", "task": [1, 0, 0.4, 3], "max_blend": 0}),
            ),
            422,
            Some("max_blend"),
        ),
        case(
            "unknown top-level field",
            "POST",
            "/v1/query",
            Json(
                json!({"environment": [1, 6], "family": "flocking", "task": [1, 0, 0.4, 3], "alpha": 1}),
            ),
            422,
            Some("alpha"),
        ),
        case(
            "missing field",
            "POST",
            "/v1/query",
            Json(json!({"environment": [1, 6], "task": [1, 0, 0.4, 3]})),
            422,
            None,
        ),
        case(
            "malformed JSON",
            "POST",
            "/v1/query",
            Raw("application/json", b"{\"environment\": [1,".to_vec()),
            400,
            None,
        ),
        case(
            "trailing garbage",
            "POST",
            "/v1/query",
            Raw(
                "application/json",
                b"{\"environment\": [1, 6], \"family\": \"flocking\", \"task\": [1, 0, 0.4, 3]} x"
                    .to_vec(),
            ),
            400,
            None,
        ),
        case(
            "not JSON at all",
            "POST",
            "/v1/query",
            Raw("text/plain", b"environment=1,6".to_vec()),
            415,
            None,
        ),
        case(
            "body over the size limit",
            "POST",
            "/v1/query",
            Raw("application/json", vec![b' '; JSON_LIMIT + 1]),
            413,
            None,
        ),
        case(
            "batch member invalid",
            "POST",
            "/v1/query/batch",
            Json(json!({"queries": [q(json!([1, 0, 0.4, 3])), q(json!([1, 0]))]})),
            422,
            Some("queries[1].task"),
        ),
        case(
            "empty batch",
            "POST",
            "/v1/query/batch",
            Json(json!({"queries": []})),
            422,
            Some("queries"),
        ),
        case(
            "unknown skill",
            "GET",
            "/v1/skills/no_such_skill",
            Empty,
            404,
            Some("name"),
        ),
        case(
            "weights of a skill without weights",
            "GET",
            "/v1/skills/floc_1_fixed/weights",
            Empty,
            404,
            Some("name"),
        ),
        case(
            "unknown model version",
            "POST",
            "/v1/graph/versions/g000000000000/activate",
            Empty,
            404,
            Some("version"),
        ),
        case(
            "unknown run",
            "GET",
            "/v1/graph/runs/999",
            Empty,
            404,
            Some("id"),
        ),
        case(
            "non-numeric run id",
            "GET",
            "/v1/graph/runs/abc",
            Empty,
            404,
            Some("id"),
        ),
        case(
            "unknown query parameter",
            "GET",
            "/v1/skills?colour=red",
            Empty,
            400,
            None,
        ),
        case(
            "training without a body",
            "POST",
            "/v1/graph/train",
            Empty,
            400,
            None,
        ),
        case(
            "page size zero",
            "GET",
            "/v1/skills?limit=0",
            Empty,
            422,
            Some("limit"),
        ),
        case(
            "page size not a number",
            "GET",
            "/v1/skills?limit=ten",
            Empty,
            400,
            Some("limit"),
        ),
        case(
            "unknown status filter",
            "GET",
            "/v1/skills?status=gone",
            Empty,
            400,
            Some("status"),
        ),
        case(
            "weights that are not safetensors",
            "POST",
            "/v1/skills",
            Upload(
                flocking_skill("pickled", 0.6, 3.0),
                b"\x80\x04\x95pickle".to_vec(),
            ),
            422,
            Some("weights"),
        ),
        case(
            "weights with the wrong obs dim",
            "POST",
            "/v1/skills",
            Upload(flocking_skill("bad_shape", 0.6, 3.0), skill_weights(27, 2)),
            422,
            Some("weights"),
        ),
        case(
            "weights with the wrong act dim",
            "POST",
            "/v1/skills",
            Upload(flocking_skill("bad_act", 0.6, 3.0), skill_weights(28, 3)),
            422,
            Some("weights"),
        ),
        case(
            "declared dims the weights do not have",
            "POST",
            "/v1/skills",
            upload(wrong_dims),
            422,
            Some("weights"),
        ),
        case(
            "duplicate skill name",
            "POST",
            "/v1/skills",
            upload(flocking_skill("floc_1_fixed", 0.6, 3.0)),
            409,
            Some("name"),
        ),
        case(
            "invalid skill name",
            "POST",
            "/v1/skills",
            upload(flocking_skill("../etc", 0.6, 3.0)),
            422,
            Some("name"),
        ),
        case(
            "unknown environment class",
            "POST",
            "/v1/skills",
            upload(
                json!({"name": "x1", "environment": "moon", "task": "floc_1", "obs_dim": 28, "act_dim": 2}),
            ),
            422,
            Some("environment"),
        ),
        case(
            "unknown task class",
            "POST",
            "/v1/skills",
            upload(
                json!({"name": "x2", "environment": "fixed", "task": "floc_99", "obs_dim": 28, "act_dim": 2}),
            ),
            422,
            Some("task"),
        ),
        case(
            "unknown family in a new task class",
            "POST",
            "/v1/skills",
            upload(
                json!({"name": "x3", "environment": "fixed", "task": {"family": "formation", "features": {"v_max": 1}}, "obs_dim": 28, "act_dim": 2}),
            ),
            422,
            Some("task.family"),
        ),
        case(
            "missing feature in a new task class",
            "POST",
            "/v1/skills",
            upload(
                json!({"name": "x4", "environment": "fixed", "task": {"family": "flocking", "features": {"v_max": 1, "v_min": 0, "d_ref": 0.6}}, "obs_dim": 28, "act_dim": 2}),
            ),
            422,
            Some("task.features.r_perc"),
        ),
        case(
            "reversed range in a new class",
            "POST",
            "/v1/skills",
            upload(
                json!({"name": "x5", "environment": {"features": {"boundary": "fixed", "length": [7, 6]}}, "task": "floc_1", "obs_dim": 28, "act_dim": 2}),
            ),
            422,
            Some("environment.features.length"),
        ),
        case(
            "existing class name with other features",
            "POST",
            "/v1/skills",
            upload(
                json!({"name": "x6", "environment": {"name": "fixed", "features": {"boundary": "fixed", "length": 9}}, "task": "floc_1", "obs_dim": 28, "act_dim": 2}),
            ),
            409,
            Some("environment.name"),
        ),
        case(
            "negative obs dim",
            "POST",
            "/v1/skills",
            upload(
                json!({"name": "x7", "environment": "fixed", "task": "floc_1", "obs_dim": -1, "act_dim": 2}),
            ),
            422,
            Some("metadata.obs_dim"),
        ),
        case(
            "metadata not JSON",
            "POST",
            "/v1/skills",
            UploadParts(vec![
                ("metadata", b"{name".to_vec()),
                ("weights", skill_weights(28, 2)),
            ]),
            400,
            Some("metadata"),
        ),
        case(
            "missing weights part",
            "POST",
            "/v1/skills",
            UploadParts(vec![(
                "metadata",
                flocking_skill("x8", 0.6, 3.0).to_string().into_bytes(),
            )]),
            422,
            Some("weights"),
        ),
        case(
            "unexpected part",
            "POST",
            "/v1/skills",
            UploadParts(vec![
                (
                    "metadata",
                    flocking_skill("x9", 0.6, 3.0).to_string().into_bytes(),
                ),
                ("weights", skill_weights(28, 2)),
                ("extra", vec![1]),
            ]),
            422,
            Some("extra"),
        ),
        case(
            "weights over the size limit",
            "POST",
            "/v1/skills",
            Upload(
                flocking_skill("huge", 0.6, 3.0),
                vec![0u8; WEIGHTS_LIMIT + 1],
            ),
            422,
            Some("weights"),
        ),
        case(
            "upload body over the limit",
            "POST",
            "/v1/skills",
            Upload(
                flocking_skill("huger", 0.6, 3.0),
                vec![0u8; WEIGHTS_LIMIT + (2 << 20)],
            ),
            413,
            None,
        ),
        case(
            "upload that is not multipart",
            "POST",
            "/v1/skills",
            Json(flocking_skill("x10", 0.6, 3.0)),
            415,
            None,
        ),
        case(
            "duplicate family",
            "POST",
            "/v1/schema/families",
            Json(
                json!({"name": "flocking", "features": [{"name": "v", "min": 0, "max": 1, "tolerance": 0, "margin_weight": 1}]}),
            ),
            409,
            Some("name"),
        ),
        case(
            "family with a negative tolerance",
            "POST",
            "/v1/schema/families",
            Json(
                json!({"name": "formation", "features": [{"name": "spacing", "min": 0, "max": 1, "tolerance": -1, "margin_weight": 1}]}),
            ),
            422,
            Some("spacing"),
        ),
        case(
            "family without features",
            "POST",
            "/v1/schema/families",
            Json(json!({"name": "formation", "features": []})),
            422,
            Some("features"),
        ),
        case(
            "zero training iterations",
            "POST",
            "/v1/graph/train",
            Json(json!({"config": {"iterations": 0}})),
            422,
            Some("config.iterations"),
        ),
        case(
            "unknown training setting",
            "POST",
            "/v1/graph/train",
            Json(json!({"config": {"iterationz": 5}})),
            422,
            Some("config.iterationz"),
        ),
        case(
            "training protocol over the limits",
            "POST",
            "/v1/graph/train",
            Json(json!({"config": {"iterations": 1000000000}})),
            422,
            Some("config.iterations"),
        ),
    ]
}

#[tokio::test]
async fn bad_input_gets_a_4xx_problem_naming_the_field_and_changes_nothing() {
    let app = spawn_app_with(|c| {
        c.limits.json_body_bytes = JSON_LIMIT;
        c.limits.weights_bytes = WEIGHTS_LIMIT;
    })
    .await;
    let before = app.db_digest().await;
    for c in cases() {
        let r = request(&app, &c).send().await.unwrap();
        let status = r.status().as_u16();
        let content_type = r
            .headers()
            .get("content-type")
            .map(|v| v.to_str().unwrap().to_string());
        let body = r.text().await.unwrap();
        assert_eq!(status, c.status, "{}: {body}", c.name);
        assert_eq!(
            content_type.as_deref(),
            Some("application/problem+json"),
            "{}",
            c.name
        );
        let p: Value =
            serde_json::from_str(&body).unwrap_or_else(|e| panic!("{}: {e}: {body}", c.name));
        assert_eq!(p["status"], c.status, "{}", c.name);
        assert!(
            p["type"]
                .as_str()
                .unwrap()
                .starts_with("urn:skillgraph:problem:"),
            "{}",
            c.name
        );
        assert!(
            !p["title"].as_str().unwrap().is_empty() && !p["detail"].as_str().unwrap().is_empty(),
            "{}",
            c.name
        );
        if let Some(field) = c.field {
            assert_eq!(p["field"], field, "{}: {body}", c.name);
        }
        assert_eq!(
            app.db_digest().await,
            before,
            "{} changed the database",
            c.name
        );
    }
    app.stop().await;
}

#[tokio::test]
async fn downloading_weights_of_a_skill_without_them_says_why() {
    let app = spawn_app_with(|_| {}).await;
    let p: Value = app
        .get("/v1/skills/floc_1_fixed/weights")
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(p["type"], "urn:skillgraph:problem:no-weights");
    assert!(
        p["detail"]
            .as_str()
            .unwrap()
            .contains("without a trained policy"),
        "{p}"
    );
    app.stop().await;
}
