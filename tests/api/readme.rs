//! The README's `curl` example against a real server: its body is posted to `/v1/query` on the
//! shipped library and model, and the answer must show what the README's trimmed answer shows.

use serde_json::Value;

use crate::helpers::{root, skills_dir, spawn_server};

/// The fenced blocks of a Markdown text, as (info string, body) pairs.
fn fenced_blocks(markdown: &str) -> Vec<(&str, String)> {
    let mut blocks = Vec::new();
    let mut lines = markdown.lines();
    while let Some(line) = lines.next() {
        if let Some(info) = line.strip_prefix("```") {
            let body: Vec<&str> = lines
                .by_ref()
                .take_while(|l| !l.starts_with("```"))
                .collect();
            blocks.push((info.trim(), body.join("\n")));
        }
    }
    blocks
}

/// The `-d '…'` argument of a shell `curl` command.
fn curl_body(command: &str) -> &str {
    let start = command
        .find("-d '")
        .expect("the curl command has a -d '…' body")
        + 4;
    let len = command[start..]
        .find('\'')
        .expect("the body's closing quote");
    &command[start..start + len]
}

/// Every string value of `key` in `text`, in order (`"key": "value"`).
fn string_values<'a>(text: &'a str, key: &str) -> Vec<&'a str> {
    let pattern = format!("\"{key}\": \"");
    text.match_indices(&pattern)
        .map(|(at, _)| {
            let rest = &text[at + pattern.len()..];
            &rest[..rest.find('"').unwrap()]
        })
        .collect()
}

/// The README's example: the curl command's body and the trimmed answer after it.
struct Example {
    body: Value,
    ranking: String,
    decision: String,
}

fn readme_example() -> Example {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let blocks = fenced_blocks(&readme);
    let at = blocks
        .iter()
        .position(|(info, body)| *info == "sh" && body.contains("curl"))
        .expect("a ```sh block with a curl command");
    let body = serde_json::from_str(curl_body(&blocks[at].1)).expect("the curl body is JSON");
    let answer = &blocks
        .get(at + 1)
        .expect("the trimmed answer after the curl block")
        .1;
    let split = answer
        .find("\"decision\"")
        .expect("the answer shows the decision");
    Example {
        body,
        ranking: answer[..split].to_string(),
        decision: answer[split..].to_string(),
    }
}

/// Whether `real` is what the README shows as `shown`: equal, or, where `shown` ends in `…`, its
/// leading part (`0.96…` for 0.9613).
fn shows(shown: &str, real: &str) -> bool {
    match shown.strip_suffix('…') {
        Some(prefix) => real.starts_with(prefix),
        None => shown == real,
    }
}

/// The trimmed numbers of `key` in `text` (`"key": 0.96…`).
fn trimmed_numbers<'a>(text: &'a str, key: &str) -> Vec<&'a str> {
    let pattern = format!("\"{key}\": ");
    text.match_indices(&pattern)
        .filter_map(|(at, _)| {
            let rest = &text[at + pattern.len()..];
            let end = rest.find(|c: char| !(c.is_ascii_digit() || c == '.' || c == '…'))?;
            let number = &rest[..end];
            (number.len() > '…'.len_utf8() && number.ends_with('…')).then_some(number)
        })
        .collect()
}

#[tokio::test]
async fn the_readme_curl_example_answers_as_the_readme_shows() {
    let example = readme_example();
    let shipped_model = skills_dir().join("graph.safetensors");
    let app = spawn_server(&skills_dir(), &shipped_model, |_| {}).await;
    let response = app.query(&example.body).await;
    assert_eq!(response.status(), 200);
    let answer: Value = response.json().await.unwrap();
    // Shown when the test fails, to update the README from.
    eprintln!("{}", serde_json::to_string_pretty(&answer).unwrap());
    for shown in string_values(&example.ranking, "model_version") {
        assert!(
            shows(shown, answer["model_version"].as_str().unwrap()),
            "model version"
        );
    }

    let ranking = answer["ranking"].as_array().unwrap();
    let shown = string_values(&example.ranking, "skill");
    assert!(
        !shown.is_empty(),
        "the README shows the ranking's first rows"
    );
    for (row, name) in ranking.iter().zip(&shown) {
        assert_eq!(row["skill"], *name, "ranking order");
    }
    // The README's rows give their scores trimmed, the first rows the most.
    for key in ["score", "env_score", "task_score"] {
        for (row, shown) in ranking.iter().zip(trimmed_numbers(&example.ranking, key)) {
            assert!(
                shows(shown, &row[key].to_string()),
                "{key} {shown} vs {row}"
            );
        }
    }

    let decision = &answer["decision"];
    assert_eq!(
        decision["kind"],
        string_values(&example.decision, "kind")[0]
    );
    let members: Vec<&str> = decision["skills"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["skill"].as_str().unwrap())
        .collect();
    assert_eq!(members, string_values(&example.decision, "skill"));
    assert_eq!(
        decision["base"],
        string_values(&example.decision, "base")[0]
    );
    let reason = string_values(&example.decision, "reason")[0];
    let real = decision["reason"].as_str().unwrap();
    assert_eq!(
        reason.split(' ').count(),
        real.split(' ').count(),
        "{real:?} vs {reason:?}"
    );
    for (shown, word) in reason.split(' ').zip(real.split(' ')) {
        assert!(shows(shown, word), "reason {real:?} vs {reason:?}");
    }
    if example.decision.contains("\"excluded\": []") {
        assert_eq!(decision["excluded"], serde_json::json!([]));
    }
    app.stop().await;
}
