-- API bearer tokens. Only the SHA-256 of a token is kept (lowercase hex); the token itself is
-- shown once, when it is created. A revoked token keeps its row (for `mtgp token list`).

CREATE TABLE api_tokens (
    id          TEXT PRIMARY KEY,
    name        TEXT UNIQUE,
    scope       TEXT NOT NULL CHECK (scope IN ('read', 'write')),
    token_hash  TEXT NOT NULL UNIQUE,
    created_at  TEXT NOT NULL,
    revoked_at  TEXT
);
