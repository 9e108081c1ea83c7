-- needlerl job store, version 1: jobs and their dependencies, metrics, checkpoints, events.
-- Times are Unix seconds (REAL). Applied in one transaction; PRAGMA user_version records it.

CREATE TABLE jobs (
  id              INTEGER PRIMARY KEY,
  kind            TEXT    NOT NULL CHECK (kind IN ('prior', 'target', 'ablation', 'eval')),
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
  updated_at      REAL    NOT NULL
);
CREATE INDEX jobs_claim ON jobs (state, priority DESC, id);
CREATE INDEX jobs_parent ON jobs (parent_id);

CREATE TABLE job_deps (
  job_id     INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
  depends_on INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
  PRIMARY KEY (job_id, depends_on)
);
CREATE INDEX job_deps_on ON job_deps (depends_on);

CREATE TABLE metrics (
  job_id INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
  name   TEXT    NOT NULL,
  step   INTEGER NOT NULL,
  value  REAL    NOT NULL,
  PRIMARY KEY (job_id, name, step)
) WITHOUT ROWID;

CREATE TABLE checkpoints (
  id         INTEGER PRIMARY KEY,
  job_id     INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
  step       INTEGER NOT NULL,
  kind       TEXT    NOT NULL CHECK (kind IN ('latest', 'final')),
  path       TEXT    NOT NULL,                 -- relative to the data directory
  bytes      INTEGER NOT NULL,
  sha256     TEXT    NOT NULL,
  created_at REAL    NOT NULL
);
CREATE INDEX checkpoints_job ON checkpoints (job_id, id);

CREATE TABLE events (
  id      INTEGER PRIMARY KEY,
  job_id  INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
  time    REAL    NOT NULL,
  level   TEXT    NOT NULL CHECK (level IN ('info', 'warn', 'error')),
  message TEXT    NOT NULL
);
CREATE INDEX events_job ON events (job_id, id);

-- Recorded episodes (sim's recording JSON) for the replay view.
CREATE TABLE recordings (
  id      INTEGER PRIMARY KEY,
  job_id  INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
  data    TEXT    NOT NULL
);
CREATE INDEX recordings_job ON recordings (job_id, id);
