-- Idempotency keys of storing requests (a POST with an `Idempotency-Key` header), kept 24 hours.
-- The row is written in the transaction of the write it answers; `body`, the answer, right after
-- that commits. A retry finds the write and its key, or neither; after a crash between the
-- commit and the answer, it is answered from `resource`.
CREATE TABLE idempotency_keys (
    key          TEXT PRIMARY KEY,
    fingerprint  TEXT NOT NULL,              -- SHA-256 (hex) of the method, path, content type and body
    status       INTEGER NOT NULL,           -- the answer's HTTP status
    resource     TEXT NOT NULL,              -- what the write made: a dataset, task or model id, or a row count
    body         TEXT,                       -- the answer (JSON), once sent
    created_at   TEXT NOT NULL
);
CREATE INDEX idempotency_keys_by_age ON idempotency_keys (created_at);
