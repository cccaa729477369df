-- The history of every job's claims: one row when a worker claims it, one when that claim ends
-- (see `JobEvent` in store/src/jobs.rs for the events). Append-only; `attempt` and `owner`
-- identify the claim.
CREATE TABLE job_events (
    id       INTEGER PRIMARY KEY,
    job_id   INTEGER NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    attempt  INTEGER NOT NULL,
    owner    TEXT NOT NULL,
    event    TEXT NOT NULL,
    at_ms    BIGINT NOT NULL
);
CREATE INDEX job_events_by_job ON job_events (job_id, id);
