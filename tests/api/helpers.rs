//! Test harness: `spawn_app()` starts the real server in-process on a free port with a fresh data
//! directory; `spawn_child()` runs the binary as a child process. Trained graph models are cached
//! under the target directory, keyed by the library, the protocol and the training code.
//! Logs are silent unless `TEST_LOG` is set.
//!
//! The backend: SQLite files by default; with `TEST_POSTGRES_URL` set (a PostgreSQL
//! URL whose role may create databases), every data directory gets its own fresh PostgreSQL
//! database instead (`sgtest_<hash of the directory>`), so the same tests run on both backends.

use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

use reqwest::multipart::{Form, Part};
use reqwest::{Response, StatusCode};
use safetensors::tensor::TensorView;
use safetensors::Dtype;
use serde_json::{json, Value};
use sha2::{Digest, Sha256};
use skillgraph::api::Server;
use skillgraph::config::{Config, GraphConfig, JobsConfig, RateLimitConfig, RetrainPolicy};
use skillgraph::graph::{encoder::EncoderConfig, GraphModel, Library, TrainProtocol};
use skillgraph::service::auth::create_token;
use skillgraph::service::Service;
use skillgraph::store::tokens::Role;
use tokio::sync::oneshot;

/// The PostgreSQL server the tests run on instead of SQLite, if any.
pub fn postgres_base() -> Option<String> {
    let url = std::env::var("TEST_POSTGRES_URL")
        .ok()
        .filter(|u| !u.is_empty())?;
    assert!(
        url.starts_with("postgres://") || url.starts_with("postgresql://"),
        "TEST_POSTGRES_URL is not a PostgreSQL URL: {url:?}"
    );
    Some(url)
}

/// On PostgreSQL, the URL of the database of `data_dir` (created when missing); `None` on SQLite.
pub async fn database_for(data_dir: &Path) -> Option<String> {
    use sqlx::Connection;
    let base = postgres_base()?;
    let digest = hex::encode(Sha256::digest(data_dir.as_os_str().as_encoded_bytes()));
    let name = format!("sgtest_{}", &digest[..24]);
    let mut admin = sqlx::PgConnection::connect(&base).await.unwrap();
    let exists: Option<(i32,)> = sqlx::query_as("SELECT 1 FROM pg_database WHERE datname = $1")
        .bind(&name)
        .fetch_optional(&mut admin)
        .await
        .unwrap();
    if exists.is_none() {
        sqlx::query(&format!("CREATE DATABASE {name}"))
            .execute(&mut admin)
            .await
            .unwrap();
    }
    admin.close().await.unwrap();
    let (server, _) = base
        .rsplit_once('/')
        .expect("a postgres URL names a database");
    Some(format!("{server}/{name}"))
}

/// [`database_for`] from synchronous code.
pub fn database_for_blocking(data_dir: &Path) -> Option<String> {
    postgres_base()?;
    let dir = data_dir.to_path_buf();
    std::thread::spawn(move || {
        tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap()
            .block_on(database_for(&dir))
    })
    .join()
    .unwrap()
}

/// `--database-url URL` for a command on `data_dir`'s database (nothing on SQLite).
pub fn database_args(data_dir: &Path) -> Vec<String> {
    match database_for_blocking(data_dir) {
        Some(url) => vec!["--database-url".into(), url],
        None => Vec::new(),
    }
}

/// Opens the database of `data_dir` (its SQLite file, or its PostgreSQL database when
/// `TEST_POSTGRES_URL` is set), e.g. to inspect a stopped server's data.
pub async fn open_store(data_dir: &Path) -> skillgraph::store::Store {
    use skillgraph::store::{Location, Store};
    let location = match database_for(data_dir).await {
        Some(url) => Location::Postgres(url),
        None => Location::Sqlite(data_dir.join("skillgraph.sqlite")),
    };
    Store::open_at(&location).await.unwrap()
}

/// Runs one statement (parameters `$1`, `$2`, … on both backends) with integer parameters in a
/// write transaction of `store`.
pub async fn execute(store: &skillgraph::store::Store, sql: &str, params: &[i64]) {
    let mut tx = store.begin().await.unwrap();
    crate::on_backend!(tx, |c| {
        let mut q = sqlx::query(sql);
        for p in params {
            q = q.bind(*p);
        }
        q.execute(&mut *c).await.unwrap();
    });
    skillgraph::store::commit(tx).await.unwrap();
}

/// Runs `$body` with `$c` bound to the connection of either backend (for portable SQL).
#[macro_export]
macro_rules! on_backend {
    ($conn:expr, |$c:ident| $body:expr) => {
        match $conn.backend() {
            skillgraph::store::Backend::Sqlite($c) => $body,
            skillgraph::store::Backend::Postgres($c) => $body,
        }
    };
}

/// How long a test waits for a server or a run before failing.
pub const WAIT: Duration = Duration::from_secs(900);

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn skills_dir() -> PathBuf {
    root().join("skills")
}

/// The skills of the reduced library most tests run on: four flocking and two adversarial
/// skills of the fixed environment.
pub const SMALL_LIBRARY: [&str; 6] = [
    "floc_1_fixed",
    "floc_2_fixed",
    "floc_3_fixed",
    "floc_4_fixed",
    "adve_1_fixed",
    "adve_2_fixed",
];

/// The skill of the small library that has no weights.
pub const UNWEIGHTED: &str = "floc_1_fixed";

/// A library directory with the [`SMALL_LIBRARY`] subset of the shipped library, [`UNWEIGHTED`]
/// without its weights.
pub fn small_library_dir() -> PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let mut lib = Library::load(&skills_dir()).unwrap();
        lib.skills
            .retain(|s| SMALL_LIBRARY.contains(&s.name.as_str()));
        // One skill is listed without a trained policy, as an operator may list one.
        for s in lib.skills.iter_mut().filter(|s| s.name == UNWEIGHTED) {
            s.weights = None;
            s.curve = None;
            s.metrics = None;
        }
        lib.environments
            .retain(|e| lib.skills.iter().any(|s| s.environment == e.name));
        lib.tasks
            .retain(|t| lib.skills.iter().any(|s| s.task == t.name));
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("skillgraph-small-library");
        lib.save(&dir).unwrap();
        for file in lib
            .skills
            .iter()
            .flat_map(|s| s.weights.iter().chain(&s.curve))
        {
            std::fs::copy(skills_dir().join(file), dir.join(file)).unwrap();
        }
        dir
    })
    .clone()
}

/// A protocol that only proves a retrain happened (well under a second).
pub fn tiny_protocol() -> TrainProtocol {
    TrainProtocol {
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
    }
}

fn init_logs() {
    static INIT: OnceLock<()> = OnceLock::new();
    INIT.get_or_init(|| {
        if std::env::var_os("TEST_LOG").is_some() {
            let _ = tracing_subscriber::fmt()
                .with_env_filter("info")
                .with_test_writer()
                .try_init();
        }
    });
}

/// Source files of the graph crate and of the network kernels and optimiser it trains with,
/// hashed into the model cache key.
fn graph_sources_digest() -> String {
    fn walk(dir: &Path, files: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(&path, files);
            } else {
                files.push(path);
            }
        }
    }
    let mut files = Vec::new();
    for dir in ["crates/graph/src", "crates/nn/src"] {
        walk(&root().join(dir), &mut files);
    }
    files.sort();
    let mut h = Sha256::new();
    for f in files {
        h.update(
            f.strip_prefix(root())
                .unwrap()
                .as_os_str()
                .as_encoded_bytes(),
        );
        h.update(std::fs::read(&f).unwrap());
    }
    hex::encode(h.finalize())
}

/// A model of the library in `library_dir` trained with `protocol`, from the cache (under the
/// target directory, keyed by library, protocol and training code) or trained now.
pub fn trained_model(name: &str, library_dir: &Path, protocol: &TrainProtocol) -> PathBuf {
    static LOCK: Mutex<()> = Mutex::new(());
    let _one_at_a_time = LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let lib = Library::load(library_dir).unwrap();
    let mut h = Sha256::new();
    h.update(lib.fingerprint());
    h.update(serde_json::to_vec(protocol).unwrap());
    h.update(graph_sources_digest());
    let key = &hex::encode(h.finalize())[..16];
    let path = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("skillgraph-model-{name}-{key}.safetensors"));
    if GraphModel::load(&path, &lib).is_err() {
        let started = Instant::now();
        let model = skillgraph::graph::train::train(&lib, protocol, &mut |_| {}).unwrap();
        eprintln!(
            "trained the {name} model in {:.1} s: {:?}",
            started.elapsed().as_secs_f64(),
            model.quality()
        );
        model.save(&path).unwrap();
        remove_stale_models(name, &path);
    }
    path
}

/// Removes cached models of `name` other than `keep` (left by earlier training code).
fn remove_stale_models(name: &str, keep: &Path) {
    let prefix = format!("skillgraph-model-{name}-");
    for entry in std::fs::read_dir(env!("CARGO_TARGET_TMPDIR"))
        .unwrap()
        .flatten()
    {
        let path = entry.path();
        let stale = path
            .file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with(&prefix));
        if stale && path != keep {
            let _ = std::fs::remove_file(path);
        }
    }
}

/// The shipped library with the full default protocol (the paper's decisions need it).
pub async fn paper_model() -> PathBuf {
    tokio::task::spawn_blocking(|| trained_model("paper", &skills_dir(), &TrainProtocol::default()))
        .await
        .unwrap()
}

/// The small library with the default protocol: decisions as a real deployment makes them.
pub async fn small_default_model() -> PathBuf {
    tokio::task::spawn_blocking(|| {
        trained_model(
            "small-default",
            &small_library_dir(),
            &TrainProtocol::default(),
        )
    })
    .await
    .unwrap()
}

/// The small library with the tiny protocol: any model will do.
pub async fn small_model() -> PathBuf {
    tokio::task::spawn_blocking(|| trained_model("small", &small_library_dir(), &tiny_protocol()))
        .await
        .unwrap()
}

/// A configuration for a test server: free port, fresh data directory, `library_dir` with
/// `model` imported, the tiny training protocol, retraining off.
pub fn test_config(data_dir: &Path, library_dir: &Path, model: &Path) -> Config {
    Config {
        listen: SocketAddr::from(([127, 0, 0, 1], 0)),
        data_dir: data_dir.to_path_buf(),
        library_dir: library_dir.to_path_buf(),
        graph: GraphConfig {
            import_model: Some(model.to_path_buf()),
            train: tiny_protocol(),
            retrain: RetrainPolicy::Off,
            ..GraphConfig::default()
        },
        // Tests run workers themselves when they want one.
        jobs: JobsConfig {
            workers: 0,
            ..JobsConfig::default()
        },
        // Tests that poll or hammer the query routes would trip it; the rate-limit tests turn
        // it on with its defaults.
        rate_limit: RateLimitConfig {
            enabled: false,
            ..RateLimitConfig::default()
        },
        ..Config::default()
    }
}

pub struct TestApp {
    pub base: String,
    pub client: reqwest::Client,
    pub service: Arc<Service>,
    pub operator: String,
    /// A `query` token: refine answers of its queries queue jobs (anonymous ones do not).
    pub querier: String,
    pub data_dir: tempfile::TempDir,
    shutdown: Option<oneshot::Sender<()>>,
    server: Option<tokio::task::JoinHandle<()>>,
}

/// The server on the small library.
pub async fn spawn_app() -> TestApp {
    spawn_app_with(|_| {}).await
}

/// The server on the small library, its configuration adjusted by `adjust`.
pub async fn spawn_app_with(adjust: impl FnOnce(&mut Config)) -> TestApp {
    let model = small_model().await;
    spawn_server(&small_library_dir(), &model, adjust).await
}

/// The server on the shipped library with the paper model.
pub async fn spawn_paper_app() -> TestApp {
    let model = paper_model().await;
    spawn_server(&skills_dir(), &model, |_| {}).await
}

pub async fn spawn_server(
    library_dir: &Path,
    model: &Path,
    adjust: impl FnOnce(&mut Config),
) -> TestApp {
    init_logs();
    let data_dir = tempfile::tempdir().unwrap();
    let mut config = test_config(data_dir.path(), library_dir, model);
    config.database_url = database_for(data_dir.path()).await;
    adjust(&mut config);
    let configured = config.auth.operator_token.clone();
    let server = Server::build(config).await.unwrap();
    let base = format!("http://{}", server.local_addr());
    let service = Arc::clone(server.service());
    let (tx, rx) = oneshot::channel::<()>();
    let handle = tokio::spawn(async move {
        server
            .run(
                async {
                    let _ = rx.await;
                },
                async {},
            )
            .await
            .unwrap()
    });
    let operator = configured.unwrap_or_else(|| {
        std::fs::read_to_string(data_dir.path().join("operator.token"))
            .unwrap()
            .trim()
            .to_string()
    });
    let client = reqwest::Client::builder()
        .timeout(Duration::from_secs(60))
        .build()
        .unwrap();
    let querier = create_token(service.store(), Role::Query, "test querier")
        .await
        .unwrap();
    TestApp {
        base,
        client,
        service,
        operator,
        querier,
        data_dir,
        shutdown: Some(tx),
        server: Some(handle),
    }
}

impl TestApp {
    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    pub async fn token(&self, role: Role) -> String {
        create_token(self.service.store(), role, "test")
            .await
            .unwrap()
    }

    pub async fn get(&self, path: &str) -> Response {
        self.client.get(self.url(path)).send().await.unwrap()
    }

    /// A GET with the operator token.
    pub async fn get_as_operator(&self, path: &str) -> Response {
        self.client
            .get(self.url(path))
            .bearer_auth(&self.operator)
            .send()
            .await
            .unwrap()
    }

    pub async fn post_json(&self, path: &str, body: &Value, token: Option<&str>) -> Response {
        let mut req = self.client.post(self.url(path)).json(body);
        if let Some(t) = token {
            req = req.bearer_auth(t);
        }
        req.send().await.unwrap()
    }

    /// An anonymous query.
    pub async fn query(&self, body: &Value) -> Response {
        self.post_json("/v1/query", body, None).await
    }

    /// A query with the [`TestApp::querier`] token.
    pub async fn query_with_token(&self, body: &Value) -> Response {
        self.post_json("/v1/query", body, Some(&self.querier)).await
    }

    pub async fn upload_skill(&self, metadata: &Value, weights: Vec<u8>) -> Response {
        let form = Form::new()
            .text("metadata", metadata.to_string())
            .part("weights", Part::bytes(weights).file_name("w.safetensors"));
        self.client
            .post(self.url("/v1/skills"))
            .bearer_auth(&self.operator)
            .multipart(form)
            .send()
            .await
            .unwrap()
    }

    /// Starts a run with the given protocol overrides and returns its id.
    pub async fn train(&self, config: Value) -> i64 {
        let r = self
            .post_json(
                "/v1/graph/train",
                &json!({ "config": config }),
                Some(&self.operator),
            )
            .await;
        assert_eq!(r.status(), StatusCode::ACCEPTED);
        r.json::<Value>().await.unwrap()["run_id"].as_i64().unwrap()
    }

    /// Polls a run until it is no longer running.
    pub async fn wait_run(&self, id: i64) -> Value {
        let started = Instant::now();
        loop {
            let run: Value = self
                .get(&format!("/v1/graph/runs/{id}"))
                .await
                .json()
                .await
                .unwrap();
            if run["status"] != "running" {
                return run;
            }
            assert!(started.elapsed() < WAIT, "run {id} did not finish");
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }

    /// Row counts and contents digest of every table: equal before and after means unchanged.
    pub async fn db_digest(&self) -> String {
        db_digest(self.service.store()).await
    }

    pub async fn stop(mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        if let Some(h) = self.server.take() {
            h.await.unwrap();
        }
    }
}

pub async fn db_digest(store: &skillgraph::store::Store) -> String {
    let mut conn = store.read().await.unwrap();
    on_backend!(conn, |c| {
        let mut out = String::new();
        let tables = [
            "feature_schema",
            "env_classes",
            "task_classes",
            "weights",
            "skills",
            "training_runs",
            "graph_models",
            "active_model",
            "api_tokens",
            "jobs",
        ];
        for t in tables {
            let (n,): (i64,) = sqlx::query_as(&format!("SELECT COUNT(*) FROM {t}"))
                .fetch_one(&mut *c)
                .await
                .unwrap();
            out.push_str(&format!("{t}={n};"));
        }
        let (schema,): (String,) = sqlx::query_as("SELECT body FROM feature_schema")
            .fetch_one(&mut *c)
            .await
            .unwrap();
        let skills: Vec<(String, String)> =
            sqlx::query_as("SELECT name, status FROM skills ORDER BY id")
                .fetch_all(&mut *c)
                .await
                .unwrap();
        let active: Option<(String,)> = sqlx::query_as("SELECT version FROM active_model")
            .fetch_optional(&mut *c)
            .await
            .unwrap();
        out.push_str(&format!(
            "{}|{skills:?}|{active:?}",
            hex::encode(Sha256::digest(schema))
        ));
        out
    })
}

/// Safetensors networks for a skill: actor obs_dim → 16 → act_dim, critic obs+act → 16 → 1.
pub fn skill_weights(obs_dim: usize, act_dim: usize) -> Vec<u8> {
    let layers = [
        ("actor.fc1", 16, obs_dim),
        ("actor.fc2", act_dim, 16),
        ("critic.fc1", 16, obs_dim + act_dim),
        ("critic.fc2", 1, 16),
    ];
    let data: Vec<(String, Vec<usize>, Vec<u8>)> = layers
        .iter()
        .flat_map(|&(name, out, inp)| {
            let w: Vec<u8> = (0..out * inp)
                .flat_map(|i| (i as f32 * 1e-3).to_le_bytes())
                .collect();
            [
                (format!("{name}.weight"), vec![out, inp], w),
                (format!("{name}.bias"), vec![out], vec![0u8; 4 * out]),
            ]
        })
        .collect();
    let views: Vec<(String, TensorView<'_>)> = data
        .iter()
        .map(|(n, s, d)| {
            (
                n.clone(),
                TensorView::new(Dtype::F32, s.clone(), d).unwrap(),
            )
        })
        .collect();
    safetensors::serialize(views, None).unwrap()
}

/// Upload metadata of a flocking skill in the fixed arena with its own task class at
/// (d_ref, r_perc), forced into the library: the tests
/// using it are about uploads and the library's life cycle, so the skill is answered at once
/// (admission by qualification has tests of its own, `admission.rs`).
pub fn flocking_skill(name: &str, d_ref: f64, r_perc: f64) -> Value {
    json!({
        "force": true,
        "name": name,
        "environment": "fixed",
        "task": {"family": "flocking", "features": {"v_max": 1, "v_min": 0, "d_ref": d_ref, "r_perc": r_perc}},
        "obs_dim": 28,
        "act_dim": 2,
        "provenance": "integration test"
    })
}

/// The binary as a child process (`serve` on a free port); stdout's first line gives the address.
pub struct ChildServer {
    pub child: Child,
    pub base: String,
}

pub fn spawn_child(
    data_dir: &Path,
    library_dir: &Path,
    model: &Path,
    extra: &[&str],
) -> ChildServer {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_skillgraph"));
    cmd.args(["serve", "--listen", "127.0.0.1:0"])
        .arg("--data-dir")
        .arg(data_dir)
        .arg("--library")
        .arg(library_dir)
        .arg("--set")
        .arg(format!(
            "graph.import_model={}",
            toml_string(&model.display().to_string())
        ))
        .args(["--set", "graph.retrain=\"off\""])
        .args(database_args(data_dir))
        .args(extra)
        .env_remove("RUST_LOG")
        .stdout(Stdio::piped())
        .stderr(if std::env::var_os("TEST_LOG").is_some() {
            Stdio::inherit()
        } else {
            Stdio::null()
        });
    let mut child = cmd.spawn().unwrap();
    let stdout = child.stdout.take().unwrap();
    let mut line = String::new();
    BufReader::new(stdout).read_line(&mut line).unwrap();
    let base = line
        .trim()
        .strip_prefix("listening on ")
        .unwrap_or_else(|| panic!("unexpected first line {line:?}"))
        .to_string();
    ChildServer { child, base }
}

pub fn toml_string(s: &str) -> String {
    format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\""))
}

/// Waits until `/readyz` answers 200.
pub async fn wait_ready(client: &reqwest::Client, base: &str) -> Value {
    let started = Instant::now();
    loop {
        if let Ok(r) = client.get(format!("{base}/readyz")).send().await {
            if r.status() == StatusCode::OK {
                return r.json().await.unwrap();
            }
        }
        assert!(started.elapsed() < WAIT, "{base} did not become ready");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}
