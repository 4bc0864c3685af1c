//! The service's one typed configuration: defaults, overridden in turn by a TOML file,
//! `SKILLGRAPH_*` environment variables and command-line `--set key=value` flags.

use std::net::{IpAddr, SocketAddr};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use skillgraph_graph::{DecisionConfig, TrainProtocol};

/// Prefix of the environment variables that override settings; `__` separates nested keys
/// (`SKILLGRAPH_GRAPH__RETRAIN=off` sets `graph.retrain`).
pub const ENV_PREFIX: &str = "SKILLGRAPH_";
/// Environment variable naming the configuration file (not a setting itself).
pub const ENV_CONFIG_FILE: &str = "SKILLGRAPH_CONFIG";

/// Everything `skillgraph serve` can be told.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// Address to listen on.
    pub listen: SocketAddr,
    /// Directory of the SQLite database and the generated operator token.
    pub data_dir: PathBuf,
    /// The database: unset → the SQLite file `<data_dir>/skillgraph.sqlite`; `postgres://…` →
    /// PostgreSQL (shared by any number of replicas); `sqlite:PATH` → that SQLite file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub database_url: Option<String>,
    /// Skill library imported on first start (manifest + safetensors files).
    pub library_dir: PathBuf,
    pub log: LogConfig,
    pub auth: AuthConfig,
    pub limits: Limits,
    pub rate_limit: RateLimitConfig,
    pub graph: GraphConfig,
    pub jobs: JobsConfig,
    /// Raise glibc's mmap and trim thresholds for the whole process at start
    /// (`skillgraph_marl::malloc`; the measurement behind the default is in docs/decisions/README.md).
    pub tune_allocator: bool,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            listen: SocketAddr::from(([127, 0, 0, 1], 8080)),
            data_dir: PathBuf::from("data"),
            database_url: None,
            library_dir: PathBuf::from("skills"),
            log: LogConfig::default(),
            auth: AuthConfig::default(),
            limits: Limits::default(),
            rate_limit: RateLimitConfig::default(),
            graph: GraphConfig::default(),
            jobs: JobsConfig::default(),
            tune_allocator: false,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LogConfig {
    /// One JSON object per line instead of human-readable lines.
    pub json: bool,
    /// `tracing` filter directives, used when `RUST_LOG` is not set.
    pub filter: String,
}

impl Default for LogConfig {
    fn default() -> Self {
        LogConfig {
            json: false,
            filter: "info".into(),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AuthConfig {
    /// Callers without a token may read and query (the default on localhost); when false every
    /// `/v1` route needs a token.
    pub anonymous_reads: bool,
    /// A bootstrap operator token from configuration; stored hashed at start.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub operator_token: Option<String>,
}

impl Default for AuthConfig {
    fn default() -> Self {
        AuthConfig {
            anonymous_reads: true,
            operator_token: None,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Limits {
    /// Largest JSON request body.
    pub json_body_bytes: usize,
    /// Largest safetensors upload (the whole multipart body may be 1 MiB larger).
    pub weights_bytes: usize,
    /// A request that takes longer is answered 408.
    pub request_timeout_seconds: f64,
    /// Most queries in one `POST /v1/query/batch`.
    pub batch_queries: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            json_body_bytes: 1 << 20,
            weights_bytes: 64 << 20,
            request_timeout_seconds: 30.0,
            batch_queries: 1024,
        }
    }
}

/// The rate limit of the query routes (`/v1/query`, `/v1/query/batch`, `/v1/act`): a token
/// bucket per bearer token, and per client address for anonymous callers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RateLimitConfig {
    pub enabled: bool,
    /// Sustained requests per second per caller.
    pub per_second: f64,
    /// Requests a caller may send at once before the sustained rate applies.
    pub burst: u32,
    /// Peers whose `X-Forwarded-For` header is believed (reverse proxies); the client address is
    /// the rightmost forwarded address that is not one of them. Anyone else's header is ignored.
    pub trusted_proxies: Vec<IpAddr>,
}

impl Default for RateLimitConfig {
    fn default() -> Self {
        RateLimitConfig {
            enabled: true,
            per_second: 20.0,
            burst: 40,
            trusted_proxies: Vec::new(),
        }
    }
}

/// When the graph is retrained after the library changes (upload, retire, new family).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RetrainPolicy {
    /// Only on `POST /v1/graph/train`.
    Off,
    /// Right after each change (one run at a time; changes during a run start one more after it).
    Immediate,
    /// Once no change has come for `retrain_debounce_seconds`.
    Debounced,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GraphConfig {
    /// The training protocol of every run (a `POST /v1/graph/train` body may override parts).
    pub train: TrainProtocol,
    /// Default decision thresholds; a query may override them.
    pub decision: DecisionConfig,
    /// A model file (`GraphModel::save`) to import at first start instead of training one; it
    /// must have been trained on the library being imported.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub import_model: Option<PathBuf>,
    pub retrain: RetrainPolicy,
    pub retrain_debounce_seconds: f64,
    /// Model versions kept besides the active one (the newest; older ones are deleted after each
    /// activation).
    pub keep_versions: usize,
}

impl Default for GraphConfig {
    fn default() -> Self {
        GraphConfig {
            train: TrainProtocol::default(),
            decision: DecisionConfig::default(),
            import_model: None,
            retrain: RetrainPolicy::Debounced,
            retrain_debounce_seconds: 1.0,
            keep_versions: 10,
        }
    }
}

/// Who may cause a refine job (~30 s of CPU, a new skill and a retrain) with a refine answer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EnqueuePolicy {
    /// Callers with a `query`, `worker` or `operator` token; anonymous refine answers say why no
    /// job was queued.
    Authenticated,
    /// Anyone who may query, anonymous callers included (quotas still apply).
    Anyone,
    /// Nobody: refine answers never queue a job.
    Never,
}

/// Refine jobs and the workers that run them (docs/service.md#refine-jobs-and-workers).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JobsConfig {
    /// Who may queue a job with a refine decision (one job per target, reused while open).
    pub enqueue: EnqueuePolicy,
    /// Most open (queued or running) jobs in all; beyond, refine answers queue nothing and say so.
    pub max_open: usize,
    /// Most open jobs one caller (token, or client address for anonymous callers) has asked for.
    pub max_open_per_token: usize,
    /// Finished jobs are deleted this many days after they finished (the succeeded job of a
    /// skill still in the library is kept: it marks the target as refined).
    pub keep_finished_days: f64,
    /// Workers `serve` runs in-process (0: only external `skillgraph worker` processes).
    pub workers: usize,
    /// A claimed job goes back to the queue when its worker has not sent a heartbeat for this long.
    pub lease_seconds: f64,
    /// A job whose lease expired this many times fails instead of going back to the queue.
    pub max_attempts: u32,
    /// Episodes of a refine job; `None`: 25 % of the family's from-scratch episodes (docs/training.md#fine-tuning-refine).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub episodes: Option<usize>,
    /// Retrain the graph as soon as a job has added its skill (otherwise `graph.retrain` decides).
    pub retrain_on_complete: bool,
    /// How often an idle worker asks for a job.
    pub poll_seconds: f64,
    /// Which refined skills the embedded workers upload: `beats-base` (only one that beats its
    /// base at the target, docs/refine.md) or `always`.
    pub admit: skillgraph_marl::refine::Admission,
}

impl Default for JobsConfig {
    fn default() -> Self {
        JobsConfig {
            enqueue: EnqueuePolicy::Authenticated,
            max_open: 16,
            max_open_per_token: 4,
            keep_finished_days: 30.0,
            workers: 1,
            lease_seconds: 60.0,
            max_attempts: 3,
            episodes: None,
            retrain_on_complete: true,
            poll_seconds: 2.0,
            admit: skillgraph_marl::refine::Admission::BeatsBase,
        }
    }
}

/// A configuration that cannot be read or does not make sense; names the source and the key.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config file {path}: {message}")]
    File { path: PathBuf, message: String },
    #[error("{source_name}: {message}")]
    Invalid {
        source_name: String,
        message: String,
    },
}

fn invalid(source_name: &str, message: impl std::fmt::Display) -> ConfigError {
    ConfigError::Invalid {
        source_name: source_name.to_string(),
        message: message.to_string(),
    }
}

/// A setting's value as a TOML literal (`20`, `true`, `[1, 2]`, `"x"`); anything that does not
/// parse as one is taken as a bare string, so `SKILLGRAPH_LISTEN=0.0.0.0:8080` works unquoted.
fn parse_value(raw: &str) -> toml::Value {
    match format!("v = {raw}").parse::<toml::Table>() {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(raw.to_string())),
        Err(_) => toml::Value::String(raw.to_string()),
    }
}

fn merge(base: &mut toml::Table, overlay: toml::Table) {
    for (key, value) in overlay {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

fn set_path(table: &mut toml::Table, path: &[String], value: toml::Value) {
    let (last, parents) = path.split_last().expect("non-empty key path");
    let mut t = table;
    for key in parents {
        let entry = t
            .entry(key.clone())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if !entry.is_table() {
            *entry = toml::Value::Table(toml::Table::new());
        }
        t = entry.as_table_mut().expect("just made a table");
    }
    t.insert(last.clone(), value);
}

fn key_path(key: &str, separator: &str, source_name: &str) -> Result<Vec<String>, ConfigError> {
    let path: Vec<String> = key.split(separator).map(|k| k.trim().to_string()).collect();
    if path.iter().any(|k| k.is_empty()) {
        return Err(invalid(
            source_name,
            format!("`{key}` is not a setting name"),
        ));
    }
    Ok(path)
}

impl Config {
    /// Defaults ← `file` ← `SKILLGRAPH_*` variables of `env` ← `flags` (`key.path`, TOML value).
    pub fn load(
        file: Option<&Path>,
        env: impl IntoIterator<Item = (String, String)>,
        flags: &[(String, String)],
    ) -> Result<Config, ConfigError> {
        let mut table =
            toml::Table::try_from(Config::default()).expect("default config serialises");
        let check = |table: &toml::Table, source_name: &str| -> Result<Config, ConfigError> {
            let config: Config = table
                .clone()
                .try_into()
                .map_err(|e| invalid(source_name, e))?;
            config.validate().map_err(|e| invalid(source_name, e))?;
            Ok(config)
        };
        if let Some(path) = file {
            let text = std::fs::read_to_string(path).map_err(|e| ConfigError::File {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
            let overlay: toml::Table =
                text.parse()
                    .map_err(|e: toml::de::Error| ConfigError::File {
                        path: path.to_path_buf(),
                        message: e.to_string(),
                    })?;
            merge(&mut table, overlay);
            check(&table, &path.display().to_string())?;
        }
        let mut vars: Vec<(String, String)> = env
            .into_iter()
            .filter(|(k, _)| k.starts_with(ENV_PREFIX) && k != ENV_CONFIG_FILE)
            .collect();
        vars.sort();
        for (key, raw) in &vars {
            let path = key_path(&key[ENV_PREFIX.len()..].to_lowercase(), "__", key)?;
            set_path(&mut table, &path, parse_value(raw));
            check(&table, &format!("environment variable {key}"))?;
        }
        for (key, raw) in flags {
            set_path(&mut table, &key_path(key, ".", key)?, parse_value(raw));
            check(&table, &format!("--set {key}"))?;
        }
        check(&table, "configuration")
    }

    /// Cross-field checks the types cannot express.
    pub fn validate(&self) -> Result<(), String> {
        let l = &self.limits;
        if l.json_body_bytes == 0 || l.weights_bytes == 0 || l.batch_queries == 0 {
            return Err("limits must be positive".into());
        }
        if !(l.request_timeout_seconds.is_finite() && l.request_timeout_seconds > 0.0) {
            return Err("limits.request_timeout_seconds must be a positive number".into());
        }
        let g = &self.graph;
        if !(g.retrain_debounce_seconds.is_finite() && g.retrain_debounce_seconds >= 0.0) {
            return Err("graph.retrain_debounce_seconds must be a number ≥ 0".into());
        }
        g.decision
            .validate()
            .map_err(|e| format!("graph.decision.{e}"))?;
        g.train.validate().map_err(|e| format!("graph.train.{e}"))?;
        let j = &self.jobs;
        for (name, value) in [
            ("lease_seconds", j.lease_seconds),
            ("poll_seconds", j.poll_seconds),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(format!("jobs.{name} must be a positive number"));
            }
        }
        self.database()?;
        if j.max_attempts == 0 || j.episodes == Some(0) {
            return Err("jobs.max_attempts and jobs.episodes must be at least 1".into());
        }
        if !(j.keep_finished_days.is_finite() && j.keep_finished_days > 0.0) {
            return Err("jobs.keep_finished_days must be a positive number".into());
        }
        let r = &self.rate_limit;
        if !(r.per_second.is_finite() && r.per_second > 0.0) || r.burst == 0 {
            return Err(
                "rate_limit.per_second must be a positive number and rate_limit.burst at least 1"
                    .into(),
            );
        }
        Ok(())
    }

    /// The SQLite database file of the default location.
    pub fn database_path(&self) -> PathBuf {
        self.data_dir.join("skillgraph.sqlite")
    }

    /// Where the database is (`database_url`, or the SQLite file under `data_dir`).
    pub fn database(&self) -> Result<skillgraph_store::Location, String> {
        match &self.database_url {
            None => Ok(skillgraph_store::Location::Sqlite(self.database_path())),
            Some(url) => {
                skillgraph_store::Location::parse(url).map_err(|e| format!("database_url: {e}"))
            }
        }
    }

    /// Where the generated operator token is written.
    pub fn operator_token_path(&self) -> PathBuf {
        self.data_dir.join("operator.token")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vars(pairs: &[(&str, &str)]) -> Vec<(String, String)> {
        pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect()
    }

    #[test]
    fn defaults_listen_on_localhost_with_data_under_data() {
        let c = Config::load(None, vec![], &[]).unwrap();
        assert_eq!(c.listen.to_string(), "127.0.0.1:8080");
        assert_eq!(c.database_path(), Path::new("data/skillgraph.sqlite"));
        assert!(c.auth.anonymous_reads);
        assert_eq!(c.graph.train, TrainProtocol::default());
        // The hardening defaults (docs/security.md).
        assert_eq!(c.jobs.enqueue, EnqueuePolicy::Authenticated);
        assert_eq!((c.jobs.max_open, c.jobs.max_open_per_token), (16, 4));
        assert_eq!(c.graph.keep_versions, 10);
        assert!(c.rate_limit.enabled && c.rate_limit.trusted_proxies.is_empty());
        let flags = vec![("jobs.enqueue".to_string(), "anyone".to_string())];
        assert_eq!(
            Config::load(None, vec![], &flags).unwrap().jobs.enqueue,
            EnqueuePolicy::Anyone
        );
        let flags = vec![("rate_limit.burst".to_string(), "0".to_string())];
        assert!(Config::load(None, vec![], &flags).is_err());
    }

    #[test]
    fn file_then_environment_then_flags_override_in_turn() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("c.toml");
        std::fs::write(
            &file,
            "listen = \"0.0.0.0:9000\"\n[graph.train]\niterations = 7\nseed = 1\n",
        )
        .unwrap();
        let env = vars(&[
            ("SKILLGRAPH_GRAPH__TRAIN__ITERATIONS", "9"),
            ("SKILLGRAPH_DATA_DIR", "/tmp/x"),
            ("SKILLGRAPH_CONFIG", "ignored"),
            ("OTHER", "1"),
        ]);
        let flags = vec![("graph.retrain".to_string(), "off".to_string())];
        let c = Config::load(Some(&file), env, &flags).unwrap();
        assert_eq!(c.listen.port(), 9000);
        assert_eq!(c.graph.train.iterations, 9);
        assert_eq!(c.graph.train.seed, 1);
        assert_eq!(c.data_dir, Path::new("/tmp/x"));
        assert_eq!(c.graph.retrain, RetrainPolicy::Off);
    }

    #[test]
    fn unknown_or_invalid_settings_name_their_source() {
        let err = Config::load(None, vars(&[("SKILLGRAPH_LISTN", "x")]), &[])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("SKILLGRAPH_LISTN") && err.contains("unknown field"),
            "{err}"
        );
        let flags = vec![("graph.decision.alpha_high".to_string(), "2".to_string())];
        let err = Config::load(None, vec![], &flags).unwrap_err().to_string();
        assert!(err.contains("alpha_high"), "{err}");
        let flags = vec![("limits.batch_queries".to_string(), "0".to_string())];
        assert!(Config::load(None, vec![], &flags).is_err());
    }
}
