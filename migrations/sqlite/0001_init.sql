-- Datasets, tasks, observations, models and training jobs.
-- Timestamps are RFC 3339 text; lease times are unix milliseconds. JSON is stored as text.

CREATE TABLE datasets (
    id          TEXT PRIMARY KEY,
    name        TEXT NOT NULL UNIQUE,
    columns     TEXT NOT NULL,              -- JSON array of column names, in row order
    description TEXT,
    created_at  TEXT NOT NULL
);

CREATE TABLE tasks (
    id          INTEGER PRIMARY KEY,
    dataset_id  TEXT NOT NULL REFERENCES datasets (id) ON DELETE CASCADE,
    name        TEXT NOT NULL,
    attributes  TEXT NOT NULL,              -- JSON object
    created_at  TEXT NOT NULL,
    UNIQUE (dataset_id, name)
);

CREATE TABLE observations (
    id          INTEGER PRIMARY KEY,
    dataset_id  TEXT NOT NULL REFERENCES datasets (id) ON DELETE CASCADE,
    task_id     INTEGER NOT NULL REFERENCES tasks (id) ON DELETE CASCADE,
    vals        TEXT NOT NULL               -- JSON array of numbers, in the dataset's column order
);
CREATE INDEX observations_by_dataset ON observations (dataset_id, id);
CREATE INDEX observations_by_task ON observations (task_id, id);

CREATE TABLE models (
    id          TEXT PRIMARY KEY,
    name        TEXT,
    dataset_id  TEXT REFERENCES datasets (id) ON DELETE SET NULL,
    parent_id   TEXT REFERENCES models (id) ON DELETE SET NULL,
    config      TEXT NOT NULL,              -- JSON: the model config as posted
    snapshot    TEXT NOT NULL,              -- JSON: the model's own copy of its training rows
    status      TEXT NOT NULL,              -- queued | training | ready | failed | cancelled
    error       TEXT,
    training    TEXT,                       -- JSON: the training report, once ready
    created_at  TEXT NOT NULL,
    updated_at  TEXT NOT NULL
);
CREATE INDEX models_by_dataset ON models (dataset_id);

-- One fitted GP per model output: the serialized fitted model (spec, rows, hyperparameters).
CREATE TABLE model_outputs (
    model_id    TEXT NOT NULL REFERENCES models (id) ON DELETE CASCADE,
    output      TEXT NOT NULL,
    fitted      TEXT NOT NULL,
    report      TEXT NOT NULL,              -- JSON: this output's training report
    PRIMARY KEY (model_id, output)
);

-- One training job per model output.
CREATE TABLE jobs (
    id               INTEGER PRIMARY KEY,
    model_id         TEXT NOT NULL REFERENCES models (id) ON DELETE CASCADE,
    output           TEXT NOT NULL,
    state            TEXT NOT NULL,         -- queued | running | succeeded | failed | cancelled
    attempts         INTEGER NOT NULL,
    lease_owner      TEXT,
    lease_expires_at BIGINT,
    progress         TEXT,                  -- JSON
    error            TEXT,
    created_at       TEXT NOT NULL,
    updated_at       TEXT NOT NULL
);
CREATE INDEX jobs_by_state ON jobs (state, id);
CREATE INDEX jobs_by_model ON jobs (model_id);
