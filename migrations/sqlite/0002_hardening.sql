-- Hardening (issue 9): who asked for each job (quotas), revocable tokens, and one refine job per
-- target whatever its base skill, so one target gets one refined skill.

-- `token <id>`, `token <hash prefix>` (tokens that live only in memory) or `address <ip>`.
ALTER TABLE jobs ADD COLUMN requester TEXT;

-- A revoked token is refused from its next request on; the row stays for the record.
ALTER TABLE api_tokens ADD COLUMN revoked_at TEXT;

-- The dedupe key was `<base>|<family>|<env>|<task>`; it is now the target `<family>|<env>|<task>`.
DROP INDEX jobs_open_by_dedupe_key;
UPDATE jobs SET dedupe_key = substr(dedupe_key, instr(dedupe_key, '|') + 1);
-- Open jobs that now share a target: the newest stays open, the others are cancelled.
UPDATE jobs SET status = 'cancelled', lease_expires_at = NULL,
        error = 'cancelled when jobs became one per target (another open job has the same target)',
        updated_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')
    WHERE status IN ('queued', 'running')
      AND id NOT IN (SELECT MAX(id) FROM jobs WHERE status IN ('queued', 'running') GROUP BY dedupe_key);
CREATE UNIQUE INDEX jobs_open_by_target ON jobs (dedupe_key) WHERE status IN ('queued', 'running');
CREATE INDEX jobs_by_target ON jobs (dedupe_key, id);
CREATE INDEX jobs_open_by_requester ON jobs (requester) WHERE status IN ('queued', 'running');
