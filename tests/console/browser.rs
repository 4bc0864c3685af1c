//! A real headless Chromium driven over WebDriver (chromedriver + fantoccini): one browser for
//! the whole test, a fresh profile, no network beyond the loopback server, the console-error
//! check and screenshots as test artefacts.

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use fantoccini::elements::Element;
use fantoccini::wd::WebDriverCompatibleCommand;
use fantoccini::{Client, ClientBuilder, Locator};
use serde_json::{json, Value};

/// How long an element may take to appear after a navigation or a poll.
pub const WAIT: Duration = Duration::from_secs(30);

/// Chromium's flags for a closed network: headless, no sandbox (root in CI), no GPU, and
/// nothing that phones home.
const CHROMIUM_FLAGS: [&str; 9] = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
];

fn tool(var: &str, default: &str) -> PathBuf {
    let path = std::env::var_os(var)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(default));
    assert!(
        path.exists(),
        "{} not found: the browser tests need Debian's chromium and chromium-driver \
         (`apt-get install -y chromium chromium-driver`; .ci/run installs them), or set {var}",
        path.display()
    );
    path
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// chromedriver's log endpoint: the browser console entries since the last call.
#[derive(Debug)]
struct BrowserLog;

impl WebDriverCompatibleCommand for BrowserLog {
    fn endpoint(
        &self,
        base_url: &url::Url,
        session_id: Option<&str>,
    ) -> Result<url::Url, url::ParseError> {
        base_url.join(&format!(
            "session/{}/se/log",
            session_id.unwrap_or_default()
        ))
    }

    fn method_and_body(&self, _: &url::Url) -> (http::Method, Option<String>) {
        (
            http::Method::POST,
            Some(json!({"type": "browser"}).to_string()),
        )
    }
}

pub struct Browser {
    pub client: Client,
    driver: Child,
    _profile: tempfile::TempDir,
    shots: PathBuf,
}

impl Browser {
    pub async fn start() -> Browser {
        let chromium = tool("TEST_CHROMIUM", "/usr/bin/chromium");
        let chromedriver = tool("TEST_CHROMEDRIVER", "/usr/bin/chromedriver");
        let port = free_port();
        let driver = Command::new(chromedriver)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("chromedriver starts");
        let base = format!("http://127.0.0.1:{port}");
        let started = Instant::now();
        let http = reqwest::Client::new();
        while http.get(format!("{base}/status")).send().await.is_err() {
            assert!(started.elapsed() < WAIT, "chromedriver did not start");
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        let profile = tempfile::tempdir().unwrap();
        let mut args: Vec<String> = CHROMIUM_FLAGS.iter().map(|s| s.to_string()).collect();
        args.push(format!("--user-data-dir={}", profile.path().display()));
        args.push("--window-size=1280,1000".into());
        let mut caps = serde_json::Map::new();
        caps.insert(
            "goog:chromeOptions".into(),
            json!({"binary": chromium, "args": args}),
        );
        caps.insert("goog:loggingPrefs".into(), json!({"browser": "ALL"}));
        let client = ClientBuilder::new(hyper_util::client::legacy::connect::HttpConnector::new())
            .capabilities(caps)
            .connect(&base)
            .await
            .expect("a Chromium session starts");
        let shots = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("console-screenshots");
        std::fs::create_dir_all(&shots).unwrap();
        eprintln!("console screenshots: {}", shots.display());
        Browser {
            client,
            driver,
            _profile: profile,
            shots,
        }
    }

    /// The console messages at level `SEVERE` (console.error, uncaught errors, failed loads,
    /// CSP violations) since the last call.
    pub async fn console_errors(&self) -> Vec<String> {
        let answer = self
            .client
            .issue_cmd(BrowserLog)
            .await
            .expect("browser log");
        let entries = match answer {
            Value::Object(ref o) if o.contains_key("value") => o["value"].clone(),
            other => other,
        };
        entries
            .as_array()
            .cloned()
            .unwrap_or_default()
            .iter()
            .filter(|e| e["level"] == "SEVERE")
            .map(|e| e["message"].as_str().unwrap_or_default().to_string())
            .collect()
    }

    /// Fails when the page logged errors; `what` names the page.
    pub async fn assert_no_console_errors(&self, what: &str) {
        let errors = self.console_errors().await;
        assert!(errors.is_empty(), "{what}: console errors {errors:?}");
    }

    /// After a form the server rightly refused: the only console errors are the browser's note
    /// that the page came with `status`.
    pub async fn expect_refusal(&self, status: u16) {
        let errors = self.console_errors().await;
        let note = format!("the server responded with a status of {status}");
        assert!(
            !errors.is_empty() && errors.iter().all(|e| e.contains(&note)),
            "expected only the {status} note, got {errors:?}"
        );
    }

    /// Opens `url` and checks that it loaded without console errors.
    pub async fn open(&self, url: &str) {
        self.console_errors().await;
        self.client.goto(url).await.unwrap();
        self.assert_no_console_errors(url).await;
    }

    pub async fn find(&self, css: &str) -> Element {
        self.client
            .wait()
            .at_most(WAIT)
            .for_element(Locator::Css(css))
            .await
            .unwrap_or_else(|e| panic!("no `{css}` on the page: {e}"))
    }

    pub async fn exists(&self, css: &str) -> bool {
        !self
            .client
            .find_all(Locator::Css(css))
            .await
            .unwrap()
            .is_empty()
    }

    pub async fn text(&self, css: &str) -> String {
        self.find(css).await.text().await.unwrap()
    }

    pub async fn fill(&self, css: &str, value: &str) {
        let e = self.find(css).await;
        e.clear().await.unwrap();
        e.send_keys(value).await.unwrap();
    }

    pub async fn choose(&self, css: &str, value: &str) {
        self.find(css).await.select_by_value(value).await.unwrap();
    }

    /// Clicks and waits until the next page shows `then` (a CSS selector).
    pub async fn click(&self, css: &str, then: &str) {
        self.find(css).await.click().await.unwrap();
        self.find(then).await;
    }

    pub async fn script(&self, js: &str) -> Value {
        self.client.execute(js, vec![]).await.unwrap()
    }

    /// Waits up to `limit` until `js` (an expression) is true.
    pub async fn wait_until(&self, js: &str, what: &str, limit: Duration) {
        let started = Instant::now();
        loop {
            if self.script(&format!("return !!({js});")).await == json!(true) {
                return;
            }
            assert!(started.elapsed() < limit, "timed out waiting for {what}");
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }

    pub async fn screenshot(&self, name: &str) -> PathBuf {
        let png = self.client.screenshot().await.unwrap();
        let path = self.shots.join(format!("{name}.png"));
        std::fs::write(&path, png).unwrap();
        path
    }

    pub async fn resize(&self, width: u32, height: u32) {
        self.client.set_window_size(width, height).await.unwrap();
    }

    pub fn shots_dir(&self) -> &Path {
        &self.shots
    }

    pub async fn close(mut self) {
        let client = self.client.clone();
        client.close().await.unwrap();
        let _ = self.driver.kill();
        let _ = self.driver.wait();
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.driver.kill();
    }
}
