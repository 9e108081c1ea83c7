-- needlerl job store, version 5: the jobs table without a CHECK on its kind.
-- needlerl: rebuilds tables
-- A job's kind is one of the rows of kJobKinds (server/store/job_vocab.h), and only there: the API
-- validates every submitted kind against that table (the kind enum of job.common.schema.json and
-- the kind filter are written from it), so the database keeps no second list that a new kind
-- would have to migrate. SQLite cannot drop a CHECK, so this rebuilds jobs the way SQLite
-- documents (https://www.sqlite.org/lang_altertable.html, "Making Other Kinds Of Table Schema
-- Changes"): Db::Migrate turns foreign keys off around this transaction, so dropping the old
-- table cascades to no row of job_deps, metrics, metric_blocks, checkpoints, events, recordings
-- or slurm_runs (they reference jobs by name and find the new one), and runs PRAGMA
-- foreign_key_check before it commits. Every other column, constraint and index is as before.
CREATE TABLE new_jobs (
  id              INTEGER PRIMARY KEY,
  kind            TEXT    NOT NULL,            -- a row of kJobKinds (server/store/job_vocab.h)
  name            TEXT    NOT NULL DEFAULT '',
  spec            TEXT    NOT NULL,            -- normalized spec (JSON), every default filled in
  state           TEXT    NOT NULL CHECK (state IN
                    ('waiting', 'queued', 'running', 'succeeded', 'failed', 'cancelled')),
  priority        INTEGER NOT NULL DEFAULT 0,
  parent_id       INTEGER REFERENCES jobs(id) ON DELETE CASCADE,
  idempotency_key TEXT UNIQUE,
  attempts        INTEGER NOT NULL DEFAULT 0,
  max_attempts    INTEGER NOT NULL DEFAULT 3,
  lease_owner     TEXT,
  lease_expires   REAL,
  cancel_requested INTEGER NOT NULL DEFAULT 0,
  steps_done      INTEGER NOT NULL DEFAULT 0,
  steps_total     INTEGER NOT NULL DEFAULT 0,
  result          TEXT,                        -- JSON
  error_reason    TEXT,
  error_message   TEXT,
  created_at      REAL    NOT NULL,
  started_at      REAL,
  finished_at     REAL,
  updated_at      REAL    NOT NULL,
  interrupted     INTEGER NOT NULL DEFAULT 0
);

INSERT INTO new_jobs (id, kind, name, spec, state, priority, parent_id, idempotency_key, attempts,
                      max_attempts, lease_owner, lease_expires, cancel_requested, steps_done,
                      steps_total, result, error_reason, error_message, created_at, started_at,
                      finished_at, updated_at, interrupted)
SELECT id, kind, name, spec, state, priority, parent_id, idempotency_key, attempts, max_attempts,
       lease_owner, lease_expires, cancel_requested, steps_done, steps_total, result, error_reason,
       error_message, created_at, started_at, finished_at, updated_at, interrupted
FROM jobs;

DROP TABLE jobs;
ALTER TABLE new_jobs RENAME TO jobs;

CREATE INDEX jobs_claim ON jobs (state, priority DESC, id);
CREATE INDEX jobs_parent ON jobs (parent_id);
