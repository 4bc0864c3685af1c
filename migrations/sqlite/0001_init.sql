-- The service's storage (SPEC §5): feature schema, environment and task classes, skills with
-- content-addressed weights, immutable graph model versions, training runs, API tokens and jobs.
-- Timestamps are UTC RFC 3339 text written by SQLite, so they sort and compare as strings.

-- The feature schema of the library: one row holding the engine's `Schema` as JSON.
CREATE TABLE feature_schema (
    id         INTEGER PRIMARY KEY CHECK (id = 1),
    body       TEXT NOT NULL,
    updated_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);

-- Classes keep their insertion order (id): the library snapshot a model is trained on, and its
-- fingerprint, list them in that order.
CREATE TABLE env_classes (
    id         INTEGER PRIMARY KEY,
    name       TEXT NOT NULL UNIQUE,
    features   TEXT NOT NULL,
    created_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);

CREATE TABLE task_classes (
    id         INTEGER PRIMARY KEY,
    name       TEXT NOT NULL UNIQUE,
    family     TEXT NOT NULL,
    features   TEXT NOT NULL,
    created_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);

-- Safetensors files, addressed by the SHA-256 of their bytes.
CREATE TABLE weights (
    sha256 TEXT PRIMARY KEY,
    size   INTEGER NOT NULL,
    bytes  BLOB NOT NULL
);

CREATE TABLE skills (
    id             INTEGER PRIMARY KEY,
    name           TEXT NOT NULL UNIQUE,
    environment    TEXT NOT NULL REFERENCES env_classes (name),
    task           TEXT NOT NULL REFERENCES task_classes (name),
    obs_dim        INTEGER NOT NULL CHECK (obs_dim > 0),
    act_dim        INTEGER NOT NULL CHECK (act_dim > 0),
    weights_sha256 TEXT REFERENCES weights (sha256),
    metrics        TEXT,
    curve          TEXT,
    provenance     TEXT,
    status         TEXT NOT NULL DEFAULT 'active' CHECK (status IN ('active', 'retired')),
    created_at     TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    retired_at     TEXT
);

CREATE INDEX skills_by_status ON skills (status, id);

CREATE TABLE training_runs (
    id                  INTEGER PRIMARY KEY,
    status              TEXT NOT NULL CHECK (status IN ('running', 'succeeded', 'failed')),
    trigger             TEXT NOT NULL,
    config              TEXT NOT NULL,
    library_fingerprint TEXT NOT NULL,
    skills              INTEGER NOT NULL,
    iteration           INTEGER NOT NULL DEFAULT 0,
    iterations          INTEGER NOT NULL,
    losses              TEXT,
    curve               TEXT NOT NULL DEFAULT '[]',
    model_version       TEXT,
    error               TEXT,
    created_at          TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    finished_at         TEXT
);

-- Trained graph models: the engine's safetensors artefact plus a JSON summary of its metadata.
CREATE TABLE graph_models (
    version             TEXT PRIMARY KEY,
    library_fingerprint TEXT NOT NULL,
    skills              INTEGER NOT NULL,
    summary             TEXT NOT NULL,
    run_id              INTEGER REFERENCES training_runs (id),
    bytes               BLOB NOT NULL,
    created_at          TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);

CREATE TRIGGER graph_models_are_immutable BEFORE UPDATE ON graph_models
BEGIN
    SELECT RAISE(ABORT, 'graph model versions are immutable');
END;

-- The version that answers queries: one row, replaced in the activating transaction.
CREATE TABLE active_model (
    id           INTEGER PRIMARY KEY CHECK (id = 1),
    version      TEXT NOT NULL REFERENCES graph_models (version),
    activated_at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);

-- Bearer tokens, stored as the SHA-256 of the token.
CREATE TABLE api_tokens (
    id           INTEGER PRIMARY KEY,
    name         TEXT NOT NULL,
    role         TEXT NOT NULL CHECK (role IN ('query', 'operator', 'worker')),
    token_sha256 TEXT NOT NULL UNIQUE,
    created_at   TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);

-- Refine jobs (SPEC §6): a worker holds a job through a lease that it renews by heartbeat.
CREATE TABLE jobs (
    id               INTEGER PRIMARY KEY,
    status           TEXT NOT NULL CHECK (status IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')),
    base_skill       TEXT NOT NULL REFERENCES skills (name),
    family           TEXT NOT NULL,
    environment      TEXT NOT NULL,
    task             TEXT NOT NULL,
    dedupe_key       TEXT NOT NULL,
    episodes         INTEGER NOT NULL CHECK (episodes > 0),
    attempts         INTEGER NOT NULL DEFAULT 0,
    lease_owner      TEXT,
    lease_token      TEXT,
    lease_expires_at TEXT,
    progress         TEXT,
    result_skill     TEXT REFERENCES skills (name),
    error            TEXT,
    created_at       TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    updated_at       TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);

-- At most one open job per base skill and rounded query.
CREATE UNIQUE INDEX jobs_open_by_dedupe_key ON jobs (dedupe_key) WHERE status IN ('queued', 'running');
CREATE INDEX jobs_by_status ON jobs (status, id);
