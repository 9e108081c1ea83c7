-- needlerl job store, version 4: the Slurm jobs that ran each job's attempts.
-- One row per Slurm job (an sbatch submission, or one task of a job array), written by the Slurm
-- executor as it learns of them from sbatch, squeue and sacct (or scontrol): where each attempt
-- ran, how it ended and its peak memory. A job's result lists them as result.slurm.
CREATE TABLE slurm_runs (
  job_id        INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
  slurm_id      TEXT NOT NULL,   -- "1234", or "1234_5" for an array task
  attempt       INTEGER NOT NULL,
  state         TEXT NOT NULL,   -- Slurm's: PENDING, RUNNING, COMPLETED, OUT_OF_MEMORY, ...
  exit_code     INTEGER,         -- the batch step's exit status, once it ended
  node          TEXT,
  elapsed_s     REAL,
  max_rss_bytes INTEGER,         -- peak resident memory, when Slurm's accounting knows it
  updated_at    REAL NOT NULL,
  PRIMARY KEY (job_id, slurm_id)
);
