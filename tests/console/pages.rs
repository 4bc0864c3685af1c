//! The console's pages in a real browser, one server (the shipped library with the paper
//! model) and one browser for all steps: every page loads without console errors (and the
//! check fails on a page that logs one), the paper's first query, a refine job cancelled, an
//! upload through the form, validation messages beside their fields, escaping, a retrain
//! followed live, rolling back to an older version, a narrow screen. Screenshots of each page
//! go to `<target>/tmp/console-screenshots/`.

use std::time::{Duration, Instant};

use serde_json::json;

use crate::browser::{Browser, WAIT};
use crate::helpers::{skill_weights, spawn_paper_app, TestApp};

/// The markup an attacker would like to see rendered; it must show as text.
const SCRIPT_NAME: &str = "<script>window.__xss=1</script>";
const MARKUP_PROVENANCE: &str = "<img src=x onerror=\"window.__xss=2\"> <b>bold</b>";
const MARKUP_CLASS: &str = "<b id=\"xss-task\">task</b>";
/// Longest wait for the retrain the test follows (1 500 iterations of the tiny protocol).
const RUN_LIMIT: Duration = Duration::from_secs(300);

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "needs headless Chromium and chromedriver: `cargo test --test console -- --ignored` \
            (docs/testing.md)"]
async fn the_console_works_in_a_real_browser() {
    let started = Instant::now();
    // The browser first: without one the test fails at once, before the server trains anything.
    let browser = Browser::start().await;
    let app = spawn_paper_app().await;
    let files = tempfile::tempdir().unwrap();
    let weights = files.path().join("policy.safetensors");
    std::fs::write(&weights, skill_weights(28, 2)).unwrap();

    console_errors_are_caught(&browser).await;
    reading_needs_no_sign_in(&app, &browser).await;
    signing_in_sets_a_strict_http_only_cookie(&app, &browser).await;
    the_paper_query_selects_floc_3_fixed(&app, &browser).await;
    let job = a_refine_query_links_its_job(&app, &browser).await;
    cancelling_a_job_changes_its_status(&app, &browser, job).await;
    validation_messages_stand_beside_their_fields(&app, &browser, &weights).await;
    markup_in_names_is_shown_as_text(&app, &browser, &weights).await;
    an_upload_through_the_form_appears_in_the_skills_table(&app, &browser, &weights).await;
    a_skill_page_shows_its_curve_and_evaluation(&app, &browser).await;
    a_retrain_is_followed_live_and_an_older_version_can_be_activated(&app, &browser).await;
    a_narrow_screen_does_not_overflow(&app, &browser).await;

    eprintln!(
        "browser test: {:.1} s, screenshots in {}",
        started.elapsed().as_secs_f64(),
        browser.shots_dir().display()
    );
    browser.close().await;
    app.stop().await;
}

async fn console_errors_are_caught(browser: &Browser) {
    browser.console_errors().await;
    browser
        .client
        .goto("data:text/html,%3Cscript%3Econsole.error(%22negative%20control%22)%3C%2Fscript%3E")
        .await
        .unwrap();
    let errors = browser.console_errors().await;
    assert!(
        errors.iter().any(|e| e.contains("negative control")),
        "the console-error check missed a console.error: {errors:?}"
    );
}

async fn reading_needs_no_sign_in(app: &TestApp, browser: &Browser) {
    browser.open(&app.url("/")).await;
    browser.find("#active-version").await;
    assert!(browser.text("header .who").await.contains("Sign in"));
    browser.screenshot("overview-anonymous").await;
    browser.open(&app.url("/ui/jobs")).await;
    browser.open(&app.url("/ui/upload")).await;
    // Operator actions are not offered to readers.
    assert!(!browser.exists("#train-form").await);
}

async fn signing_in_sets_a_strict_http_only_cookie(app: &TestApp, browser: &Browser) {
    browser.open(&app.url("/ui/login")).await;
    browser.screenshot("login").await;
    browser.fill("#token", "sg_not_a_token").await;
    browser
        .click("form.card button[type=submit]", "#token-error")
        .await;
    assert!(browser.text("#token-error").await.contains("Unknown token"));
    browser.expect_refusal(401).await;
    browser.fill("#token", &app.operator).await;
    browser
        .click("form.card button[type=submit]", "#active-version")
        .await;
    assert!(browser.text("header .who").await.contains("operator"));
    let cookies = browser.client.get_all_cookies().await.unwrap();
    let c = cookies
        .iter()
        .find(|c| c.name() == skillgraph::api::ui::COOKIE)
        .expect("the console cookie is set");
    assert_eq!(c.http_only(), Some(true));
    assert_eq!(c.same_site(), Some(cookie::SameSite::Strict));
    assert_eq!(c.path(), Some("/ui"));
    // Scripts cannot read it.
    assert_eq!(browser.script("return document.cookie;").await, json!(""));
    browser.assert_no_console_errors("after sign-in").await;
    browser.screenshot("overview").await;
}

async fn ask(browser: &Browser, task: [&str; 4]) {
    browser
        .open(&browser_url(browser, "/ui/query?family=flocking").await)
        .await;
    browser.choose("#q-env-boundary", "fixed").await;
    browser.fill("#q-env-length", "6").await;
    for (name, value) in ["v_max", "v_min", "d_ref", "r_perc"].iter().zip(task) {
        browser.fill(&format!("#q-task-{name}"), value).await;
    }
    browser
        .click("#query-form button[type=submit]", "#decision")
        .await;
    browser.assert_no_console_errors("query answer").await;
}

/// The current page's origin + `path` (the tests talk to one server).
async fn browser_url(browser: &Browser, path: &str) -> String {
    let here = browser.client.current_url().await.unwrap();
    match here.scheme() {
        "http" => format!("{}{path}", here.origin().ascii_serialization()),
        _ => panic!("not on the console: {here}"),
    }
}

async fn the_paper_query_selects_floc_3_fixed(_app: &TestApp, browser: &Browser) {
    ask(browser, ["1", "0", "0.4", "3"]).await;
    assert_eq!(browser.text("#decision").await, "select floc_3_fixed");
    // The bar chart: one bar per ranked skill, the chosen one marked, both thresholds drawn.
    let bars = browser
        .script("return document.querySelectorAll('#answer svg rect:not(.swatch)').length;")
        .await;
    assert_eq!(bars, json!(10), "top 10 bars");
    let chosen = browser
        .script("return [...document.querySelectorAll('#answer svg rect.bar-chosen:not(.swatch)')].map(r => r.querySelector('title').textContent);")
        .await;
    assert!(
        chosen[0].as_str().unwrap().starts_with("floc_3_fixed"),
        "{chosen}"
    );
    assert!(browser.exists("#answer svg line.alpha-high").await);
    assert!(browser.exists("#answer svg line.alpha-low").await);
    let curl = browser.text("#curl").await;
    assert!(curl.starts_with("curl -s 'http://127.0.0.1:"), "{curl}");
    assert!(curl.contains(r#""family":"flocking""#), "{curl}");
    browser
        .script("document.getElementById('answer').scrollIntoView(); return null;")
        .await;
    browser.screenshot("query").await;
}

async fn a_refine_query_links_its_job(_app: &TestApp, browser: &Browser) -> i64 {
    ask(browser, ["1", "0", "1", "3"]).await;
    assert!(browser
        .text("#decision")
        .await
        .starts_with("refine from floc_4_fixed"));
    let link = browser.find("#refine-job a").await;
    let href = link.attr("href").await.unwrap().unwrap();
    let id: i64 = href.rsplit('/').next().unwrap().parse().unwrap();
    link.click().await.unwrap();
    browser.find("#job-status").await;
    browser.assert_no_console_errors("job page").await;
    assert_eq!(browser.text("#job-status").await, "queued");
    id
}

async fn cancelling_a_job_changes_its_status(app: &TestApp, browser: &Browser, job: i64) {
    browser.screenshot("job").await;
    browser
        .click(
            "section.danger button[type=submit]",
            "#job-status [data-status=cancelled]",
        )
        .await;
    browser.assert_no_console_errors("cancelled job").await;
    let api: serde_json::Value = app
        .get(&format!("/v1/jobs/{job}"))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(api["status"], "cancelled");
    browser.open(&app.url("/ui/jobs?status=cancelled")).await;
    assert!(browser.text("#jobs").await.contains(&format!("#{job}")));
    browser.screenshot("jobs").await;
}

/// Fills the upload form: the fixed environment, a new flocking task class.
async fn fill_upload(
    browser: &Browser,
    name: &str,
    obs_dim: &str,
    weights: &std::path::Path,
    d_ref: &str,
) {
    browser
        .open(&browser_url(browser, "/ui/upload").await)
        .await;
    browser.fill("#u-name", name).await;
    browser.fill("#u-obs_dim", obs_dim).await;
    browser.fill("#u-act_dim", "2").await;
    browser.choose("#u-environment", "fixed").await;
    browser.choose("#u-task", "+new:flocking").await;
    for (feature, value) in [
        ("v_max", "1"),
        ("v_min", "0"),
        ("d_ref", d_ref),
        ("r_perc", "3"),
    ] {
        browser
            .fill(&format!("#u-task-flocking-{feature}"), value)
            .await;
    }
    browser
        .find("#u-weights")
        .await
        .send_keys(&weights.display().to_string())
        .await
        .unwrap();
}

async fn validation_messages_stand_beside_their_fields(
    app: &TestApp,
    browser: &Browser,
    weights: &std::path::Path,
) {
    let before = app.db_digest().await;
    // The weights take 28 inputs: the service refuses 27 and says so beside the weights field.
    fill_upload(browser, "console_bad_dims", "27", weights, "0.6").await;
    browser
        .click("#upload-form button[type=submit]", ".field-error")
        .await;
    browser.expect_refusal(422).await;
    let error = browser.text("#u-weights-error").await;
    assert!(error.contains("28") || error.contains("obs_dim"), "{error}");
    assert_eq!(
        browser
            .find("#u-weights")
            .await
            .attr("aria-invalid")
            .await
            .unwrap()
            .as_deref(),
        Some("true")
    );
    // The form keeps what was typed.
    assert_eq!(
        browser
            .find("#u-name")
            .await
            .prop("value")
            .await
            .unwrap()
            .as_deref(),
        Some("console_bad_dims")
    );
    browser.screenshot("upload-errors").await;
    assert_eq!(
        app.db_digest().await,
        before,
        "a refused upload changes nothing"
    );
}

async fn markup_in_names_is_shown_as_text(
    app: &TestApp,
    browser: &Browser,
    weights: &std::path::Path,
) {
    // A skill name with a script is refused; the message and the echoed value are text.
    fill_upload(browser, SCRIPT_NAME, "28", weights, "0.6").await;
    browser
        .click("#upload-form button[type=submit]", "#u-name-error")
        .await;
    browser.expect_refusal(422).await;
    assert_eq!(
        browser
            .find("#u-name")
            .await
            .prop("value")
            .await
            .unwrap()
            .as_deref(),
        Some(SCRIPT_NAME)
    );
    no_injected_markup(browser).await;
    // Provenance and class names may hold any text: a skill stored with markup in both shows
    // them literally in the table and on its page.
    fill_upload(browser, "console_markup", "28", weights, "0.7").await;
    browser.fill("#u-provenance", MARKUP_PROVENANCE).await;
    browser.fill("#u-task_name", MARKUP_CLASS).await;
    browser
        .click("#upload-form button[type=submit]", "#skills")
        .await;
    browser
        .assert_no_console_errors("skills after the markup upload")
        .await;
    assert!(browser.text("#skills").await.contains(MARKUP_CLASS));
    no_injected_markup(browser).await;
    browser.open(&app.url("/ui/skills/console_markup")).await;
    assert_eq!(browser.text("#provenance").await, MARKUP_PROVENANCE);
    no_injected_markup(browser).await;
}

async fn no_injected_markup(browser: &Browser) {
    let found = browser
        .script(
            "return {inline: document.querySelectorAll('script:not([src])').length, \
             img: document.querySelectorAll('main img').length, \
             bold: document.querySelectorAll('#xss-task, main b').length, \
             xss: window.__xss === undefined ? null : window.__xss};",
        )
        .await;
    assert_eq!(
        found,
        json!({"inline": 0, "img": 0, "bold": 0, "xss": null})
    );
}

async fn an_upload_through_the_form_appears_in_the_skills_table(
    app: &TestApp,
    browser: &Browser,
    weights: &std::path::Path,
) {
    fill_upload(browser, "console_upload", "28", weights, "0.6").await;
    browser
        .fill("#u-provenance", "uploaded through the console")
        .await;
    browser
        .click("#upload-form button[type=submit]", "#skills")
        .await;
    browser
        .assert_no_console_errors("skills after upload")
        .await;
    assert!(browser.text("p.notice").await.contains("console_upload"));
    assert!(browser.text("#skills").await.contains("console_upload"));
    let api = app.get("/v1/skills/console_upload").await;
    assert_eq!(api.status(), 200);
    browser.open(&app.url("/ui/skills?family=flocking")).await;
    browser.screenshot("skills").await;
}

async fn a_skill_page_shows_its_curve_and_evaluation(app: &TestApp, browser: &Browser) {
    browser.open(&app.url("/ui/skills/floc_3_fixed")).await;
    assert!(
        browser
            .exists("svg[aria-labelledby=reward-title] polyline")
            .await
    );
    assert!(browser.text("#evaluation").await.contains("order"));
    let href = browser
        .find("#weights-download")
        .await
        .attr("href")
        .await
        .unwrap()
        .unwrap();
    let download = app.get(&href).await;
    assert_eq!(download.status(), 200, "weights download");
    let (bytes, _) = app.service.skill_weights("floc_3_fixed").await.unwrap();
    assert_eq!(download.bytes().await.unwrap().to_vec(), bytes);
    browser.screenshot("skill").await;
}

async fn a_retrain_is_followed_live_and_an_older_version_can_be_activated(
    app: &TestApp,
    browser: &Browser,
) {
    let imported = app.service.active_version().unwrap();
    browser.open(&app.url("/ui/graph")).await;
    // Long enough to be seen training (the tiny protocol takes a few ms per iteration).
    browser.fill("#train-iterations", "1500").await;
    browser
        .click("#train-form button[type=submit]", "section.live[data-live]")
        .await;
    browser
        .assert_no_console_errors("graph while training")
        .await;
    // The script replaces the live section with a fresh one from the server.
    browser
        .script("document.querySelector('section.live').dataset.seen = '1'; return null;")
        .await;
    browser
        .wait_until("(() => { const s = document.querySelector('section.live'); return s && !s.dataset.seen; })()", "a live update", WAIT)
        .await;
    browser.screenshot("graph-training").await;
    browser
        .wait_until("document.querySelector('section.live') && !document.querySelector('section.live').hasAttribute('data-live')", "the run to finish", RUN_LIMIT)
        .await;
    browser
        .assert_no_console_errors("graph after the run")
        .await;
    let trained = app.service.active_version().unwrap();
    assert_ne!(trained, imported);
    browser.open(&app.url("/ui")).await;
    assert_eq!(browser.text("#overview-version").await, trained);
    browser.open(&app.url("/ui/graph")).await;
    browser.screenshot("graph").await;
    browser
        .click(
            &format!("tr[data-version={imported}] button[type=submit]"),
            "p.notice",
        )
        .await;
    browser.assert_no_console_errors("after activation").await;
    browser.open(&app.url("/ui")).await;
    assert_eq!(browser.text("#overview-version").await, imported);
    assert_eq!(app.service.active_version().unwrap(), imported);
    let runs = browser.find("#runs a").await;
    runs.click().await.unwrap();
    browser.find("section.live svg polyline").await;
    browser.assert_no_console_errors("run page").await;
    browser.screenshot("run").await;
}

async fn a_narrow_screen_does_not_overflow(app: &TestApp, browser: &Browser) {
    browser.resize(390, 844).await;
    for (path, shot) in [
        ("/ui", "narrow-overview"),
        ("/ui/skills", "narrow-skills"),
        ("/ui/query", "narrow-query"),
    ] {
        browser.open(&app.url(path)).await;
        let overflow = browser
            .script("return document.documentElement.scrollWidth - document.documentElement.clientWidth;")
            .await;
        assert_eq!(
            overflow,
            json!(0),
            "{path} scrolls sideways on a narrow screen"
        );
        browser.screenshot(shot).await;
    }
    browser.resize(1280, 1000).await;
}
