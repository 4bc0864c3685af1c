-- The PostgreSQL twin of ../0002_hardening.sql: who asked for each job (quotas), revocable
-- tokens, one open refine job per target. A PostgreSQL database starts empty, so the SQLite
-- migration's rewrite of existing dedupe keys has nothing to do here.
ALTER TABLE jobs ADD COLUMN requester TEXT;
ALTER TABLE api_tokens ADD COLUMN revoked_at TEXT;
DROP INDEX jobs_open_by_dedupe_key;
CREATE UNIQUE INDEX jobs_open_by_target ON jobs (dedupe_key) WHERE status IN ('queued', 'running');
CREATE INDEX jobs_by_target ON jobs (dedupe_key, id);
CREATE INDEX jobs_open_by_requester ON jobs (requester) WHERE status IN ('queued', 'running');
