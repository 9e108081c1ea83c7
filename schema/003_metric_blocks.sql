-- needlerl job store, version 3: pre-aggregated metric blocks, so that a downsampled query of a
-- long series reads a few thousand rows instead of every point (issue 20: 1M points in <= 50 ms).
-- A block of level k (1..6) covers the steps [block * 16^k, (block + 1) * 16^k - 1] of one
-- series and keeps its minimum and its maximum point (the earliest step among equal values), as
-- server/downsample.h keeps them per bucket. Store::WriteProgress keeps the blocks of the points
-- it writes up to date; this migration builds them for the points already stored, each level
-- from the one below.
CREATE TABLE metric_blocks (
  job_id    INTEGER NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,
  name      TEXT    NOT NULL,
  level     INTEGER NOT NULL CHECK (level BETWEEN 1 AND 6),
  block     INTEGER NOT NULL,                -- step >> (4 * level)
  min_step  INTEGER NOT NULL,
  min_value REAL    NOT NULL,
  max_step  INTEGER NOT NULL,
  max_value REAL    NOT NULL,
  PRIMARY KEY (job_id, name, level, block)
) WITHOUT ROWID;

INSERT INTO metric_blocks
SELECT g.job_id, g.name, 1, g.block,
       (SELECT min(m.step) FROM metrics m WHERE m.job_id = g.job_id AND m.name = g.name
          AND m.step BETWEEN g.block * 16 AND g.block * 16 + 15 AND m.value = g.lo), g.lo,
       (SELECT min(m.step) FROM metrics m WHERE m.job_id = g.job_id AND m.name = g.name
          AND m.step BETWEEN g.block * 16 AND g.block * 16 + 15 AND m.value = g.hi), g.hi
FROM (SELECT job_id, name, step >> 4 AS block, min(value) AS lo, max(value) AS hi
      FROM metrics GROUP BY job_id, name, step >> 4) g;

INSERT INTO metric_blocks
SELECT g.job_id, g.name, 2, g.block,
       (SELECT min(c.min_step) FROM metric_blocks c WHERE c.job_id = g.job_id AND c.name = g.name
          AND c.level = 1 AND c.block BETWEEN g.block * 16 AND g.block * 16 + 15
          AND c.min_value = g.lo), g.lo,
       (SELECT min(c.max_step) FROM metric_blocks c WHERE c.job_id = g.job_id AND c.name = g.name
          AND c.level = 1 AND c.block BETWEEN g.block * 16 AND g.block * 16 + 15
          AND c.max_value = g.hi), g.hi
FROM (SELECT job_id, name, block >> 4 AS block, min(min_value) AS lo, max(max_value) AS hi
      FROM metric_blocks WHERE level = 1 GROUP BY job_id, name, block >> 4) g;

INSERT INTO metric_blocks
SELECT g.job_id, g.name, 3, g.block,
       (SELECT min(c.min_step) FROM metric_blocks c WHERE c.job_id = g.job_id AND c.name = g.name
          AND c.level = 2 AND c.block BETWEEN g.block * 16 AND g.block * 16 + 15
          AND c.min_value = g.lo), g.lo,
       (SELECT min(c.max_step) FROM metric_blocks c WHERE c.job_id = g.job_id AND c.name = g.name
          AND c.level = 2 AND c.block BETWEEN g.block * 16 AND g.block * 16 + 15
          AND c.max_value = g.hi), g.hi
FROM (SELECT job_id, name, block >> 4 AS block, min(min_value) AS lo, max(max_value) AS hi
      FROM metric_blocks WHERE level = 2 GROUP BY job_id, name, block >> 4) g;

INSERT INTO metric_blocks
SELECT g.job_id, g.name, 4, g.block,
       (SELECT min(c.min_step) FROM metric_blocks c WHERE c.job_id = g.job_id AND c.name = g.name
          AND c.level = 3 AND c.block BETWEEN g.block * 16 AND g.block * 16 + 15
          AND c.min_value = g.lo), g.lo,
       (SELECT min(c.max_step) FROM metric_blocks c WHERE c.job_id = g.job_id AND c.name = g.name
          AND c.level = 3 AND c.block BETWEEN g.block * 16 AND g.block * 16 + 15
          AND c.max_value = g.hi), g.hi
FROM (SELECT job_id, name, block >> 4 AS block, min(min_value) AS lo, max(max_value) AS hi
      FROM metric_blocks WHERE level = 3 GROUP BY job_id, name, block >> 4) g;

INSERT INTO metric_blocks
SELECT g.job_id, g.name, 5, g.block,
       (SELECT min(c.min_step) FROM metric_blocks c WHERE c.job_id = g.job_id AND c.name = g.name
          AND c.level = 4 AND c.block BETWEEN g.block * 16 AND g.block * 16 + 15
          AND c.min_value = g.lo), g.lo,
       (SELECT min(c.max_step) FROM metric_blocks c WHERE c.job_id = g.job_id AND c.name = g.name
          AND c.level = 4 AND c.block BETWEEN g.block * 16 AND g.block * 16 + 15
          AND c.max_value = g.hi), g.hi
FROM (SELECT job_id, name, block >> 4 AS block, min(min_value) AS lo, max(max_value) AS hi
      FROM metric_blocks WHERE level = 4 GROUP BY job_id, name, block >> 4) g;

INSERT INTO metric_blocks
SELECT g.job_id, g.name, 6, g.block,
       (SELECT min(c.min_step) FROM metric_blocks c WHERE c.job_id = g.job_id AND c.name = g.name
          AND c.level = 5 AND c.block BETWEEN g.block * 16 AND g.block * 16 + 15
          AND c.min_value = g.lo), g.lo,
       (SELECT min(c.max_step) FROM metric_blocks c WHERE c.job_id = g.job_id AND c.name = g.name
          AND c.level = 5 AND c.block BETWEEN g.block * 16 AND g.block * 16 + 15
          AND c.max_value = g.hi), g.hi
FROM (SELECT job_id, name, block >> 4 AS block, min(min_value) AS lo, max(max_value) AS hi
      FROM metric_blocks WHERE level = 5 GROUP BY job_id, name, block >> 4) g;
