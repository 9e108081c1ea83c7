-- needlerl job store, version 2: attempts lost to a daemon restart, counted apart.
-- A job running when its daemon died (kill -9, a crash, a power cut) did nothing wrong: the next
-- start requeues it and counts the attempt here, not against max_attempts (which bounds
-- attempts - interrupted). A separate cap (store.h) ends a job interrupted too often.
ALTER TABLE jobs ADD COLUMN interrupted INTEGER NOT NULL DEFAULT 0;
