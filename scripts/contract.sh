#!/usr/bin/env bash
# Contract test: schemathesis generates requests for every operation of the served `/openapi.json`
# and checks every response against the document (no 5xx, documented status codes, content types,
# headers and body schemas, negative data rejected, ...). The server runs on a temp SQLite file and
# a free loopback port, seeded with the simulator's small data set and a ready model so that the
# path parameters hit real datasets and models (schemathesis dictionaries, not only random strings).
#
# A second run gets no dictionaries at all, as a tester who has only the document would; it must
# find no failure and reach every operation past "not found" (scripts/contract/reached.py).
#
# Usage: scripts/contract.sh
# Environment: MTGP_BIN (default: the debug build, built if missing), MAX_EXAMPLES (per operation
# and phase, default 40), SEED (schemathesis seed, default 1), WORKERS (schemathesis threads,
# default 1: Python before 3.12 can fail parsing source in two threads at once), CONTRACT_VENV
# (where schemathesis is installed, default $TMPDIR/mtgp-contract-venv), SCHEMATHESIS_VERSION
# (pip spec, default ">=4,<5"), CONTRACT_KEEP (a directory to keep the second run's log and HAR in).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
MAX_EXAMPLES=${MAX_EXAMPLES:-40}
SEED=${SEED:-1}
WORKERS=${WORKERS:-1}
VENV=${CONTRACT_VENV:-${TMPDIR:-/tmp}/mtgp-contract-venv}
SCHEMATHESIS_VERSION=${SCHEMATHESIS_VERSION:->=4,<5}

if [[ -z "${MTGP_BIN:-}" ]]; then
  MTGP_BIN="${CARGO_TARGET_DIR:-$ROOT/target}/debug/mtgp"
  [[ -x "$MTGP_BIN" ]] || (cd "$ROOT" && cargo build --bin mtgp)
fi

# schemathesis 4 (its CLI and config differ from 3's), in a venv of its own.
if [[ ! -x "$VENV/bin/schemathesis" ]]; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install --quiet "schemathesis$SCHEMATHESIS_VERSION"
fi
echo "schemathesis: $("$VENV/bin/schemathesis" --version)"

TMP=$(mktemp -d)
SERVER_PID=
RUN_PID=
cleanup() {
  if [[ -n "$RUN_PID" ]]; then
    kill "$RUN_PID" 2>/dev/null || true
    wait "$RUN_PID" 2>/dev/null || true
  fi
  if [[ -n "$SERVER_PID" ]]; then
    kill "$SERVER_PID" 2>/dev/null || true
    wait "$SERVER_PID" 2>/dev/null || true
  fi
  rm -rf "$TMP"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# One training worker: generated configs may queue real fits, which must not starve the requests.
start_server() { # database file -> sets PORT, BASE, SERVER_PID (a previous server is stopped)
  if [[ -n "$SERVER_PID" ]]; then
    kill "$SERVER_PID" 2>/dev/null || true
    wait "$SERVER_PID" 2>/dev/null || true
  fi
  PORT=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
  BASE="http://127.0.0.1:$PORT"
  RUST_LOG=warn "$MTGP_BIN" serve --addr "127.0.0.1:$PORT" --database-url "sqlite://$1" \
    --workers 1 >"$TMP/server.log" 2>&1 &
  SERVER_PID=$!
  for _ in $(seq 100); do
    curl -sf "$BASE/readyz" >/dev/null && break
    sleep 0.1
  done
  curl -sf "$BASE/readyz" >/dev/null || { echo "the server did not come up:" >&2; cat "$TMP/server.log" >&2; exit 1; }
}
start_server "$TMP/contract.db"

JSON='content-type: application/json'
post() { # path body [content type] -> response body; fails on a non-2xx status
  curl -sf "$BASE$1" -H "content-type: ${3:-application/json}" --data-binary "$2"
}
id_of() { sed 's/.*"id":"\([^"]*\)".*/\1/'; }
wait_ready() { # model id
  for _ in $(seq 600); do
    case $(curl -sf "$BASE/v1/models/$1") in
      *'"status":"ready"'*) return 0 ;;
      *'"status":"failed"'* | *'"status":"cancelled"'*) echo "seed model $1 did not train" >&2; exit 1 ;;
    esac
    sleep 0.2
  done
  echo "seed model $1 did not get ready" >&2
  exit 1
}

COLUMNS_JSON='["p1","p2","p3","p4","p5","p6","c1","c2","c3","c4","c5","c6"]'
"$MTGP_BIN" simulate --preset small --out "$TMP/small.csv"
for d in bha-small scratch; do
  post /v1/datasets "{\"name\":\"$d\",\"columns\":$COLUMNS_JSON}" >/dev/null
  post "/v1/datasets/$d/observations?create_tasks=true" "@$TMP/small.csv" text/csv >/dev/null
done
post /v1/datasets/bha-small/tasks '{"name":"empty","attributes":{"load_g":999}}' >/dev/null
MODEL=$(post /v1/models '{"dataset":"bha-small","name":"fwd-c4","inputs":["p1"],"outputs":["c4"],
  "objective":{"type":"marginal_likelihood"},"restarts":1,"max_iterations":50,"seed":7}' | id_of)
DOOMED=$(post /v1/models '{"dataset":"scratch","inputs":["p1"],"outputs":["c4"],
  "objective":{"type":"marginal_likelihood"},"restarts":1,"max_iterations":20,"seed":7}' | id_of)
wait_ready "$MODEL"
wait_ready "$DOOMED"
echo "seeded: dataset bha-small, model $MODEL (ready); scratch dataset and model $DOOMED for DELETE"

# Real values for path parameters and body fields, used in 70-80 % of generated cases (the rest
# stay random so unknown ids are exercised too). DELETE gets its own sacrificial dataset and model
# so that it cannot pull the others out from under the remaining operations.
cat >"$TMP/schemathesis.toml" <<EOF
[dictionaries.models]
values = ["$MODEL"]
[dictionaries.doomed_models]
values = ["$DOOMED"]
[dictionaries.datasets]
values = ["bha-small"]
[dictionaries.doomed_datasets]
values = ["scratch"]
[dictionaries.tasks]
values = ["0g", "78g", "200g", "300g", "430g", "600g", "empty"]
[dictionaries.columns]
values = ["p1", "c4", "p2"]

[parameters]
"path.id" = { dictionary = "models", probability = 0.8 }
"path.dataset" = { dictionary = "datasets", probability = 0.8 }
"body.dataset" = { dictionary = "datasets", probability = 0.7 }
"body.task" = { dictionary = "tasks", probability = 0.7 }
"query.task" = { dictionary = "tasks", probability = 0.7 }
"body.inputs[*]" = { dictionary = "columns", probability = 0.7 }
"body.outputs[*]" = { dictionary = "columns", probability = 0.7 }

# Schema-valid is not always valid: columns, tasks and inputs are checked against the stored
# dataset and model (an unknown column, a task the model does not know), which no JSON schema can
# say; such requests get a 422 naming the field, which this check therefore accepts.
[checks.positive_data_acceptance]
expected-statuses = ["2XX", "3XX", 401, 403, 404, 409, 422, 429]

[[operations]]
include-method = "DELETE"
parameters = { "path.id" = { dictionary = "doomed_models", probability = 0.8 }, "path.dataset" = { dictionary = "doomed_datasets", probability = 0.8 } }
EOF

# config file, extra arguments -> runs schemathesis with every check; sets RUN_STATUS.
run_schemathesis() {
  local config=$1
  shift
  RUN_STATUS=0
  "$VENV/bin/schemathesis" --config-file "$config" run "$BASE/openapi.json" \
    --checks all \
    --max-examples "$MAX_EXAMPLES" \
    --seed "$SEED" \
    --workers "$WORKERS" \
    --request-timeout 30 \
    --no-color \
    "$@" &
  RUN_PID=$!
  wait "$RUN_PID" || RUN_STATUS=$?
  RUN_PID=
}

cd "$TMP"
started=$(date +%s)
run_schemathesis "$TMP/schemathesis.toml" --report junit --report-dir "$TMP/report"
status=$RUN_STATUS
echo "schemathesis finished in $(($(date +%s) - started)) s with status $status"
# Whether the seeded dataset and model outlived the run (its stateful phase deletes what its
# links reach).
echo "after the run: GET /v1/datasets/bha-small $(curl -s -o /dev/null -w '%{http_code}' "$BASE/v1/datasets/bha-small")," \
  "GET /v1/models/$MODEL $(curl -s -o /dev/null -w '%{http_code}' "$BASE/v1/models/$MODEL")"

# Once more as a tester with no hints: no dictionaries, so ids come only from the document's
# links (POST /v1/datasets and /v1/models to every operation on them) and from what the run
# creates itself. The same checks; a schema-valid request may still be refused for what is stored
# (the same exception as above).
cat >"$TMP/bare.toml" <<EOF
[checks.positive_data_acceptance]
expected-statuses = ["2XX", "3XX", 401, 403, 404, 409, 422, 429]
EOF
run_schemathesis "$TMP/bare.toml" --report har --report-har-path "$TMP/bare.har" >"$TMP/bare.log" 2>&1
bare_status=$RUN_STATUS
sed -n '/^=* WARNINGS =*$/,$p' "$TMP/bare.log"
echo "schemathesis without dictionaries finished with status $bare_status"
[[ -z "${CONTRACT_KEEP:-}" ]] || { mkdir -p "$CONTRACT_KEEP" && cp "$TMP/bare.har" "$TMP/bare.log" "$CONTRACT_KEEP/"; }
# Every operation must have been reached past "not found" (the statuses each got, from the HAR).
python3 "$ROOT/scripts/contract/reached.py" "$ROOT/openapi/openapi.json" "$TMP/bare.har" || bare_status=1
[[ $status -ne 0 ]] || status=$bare_status
if [[ $status -ne 0 ]]; then
  echo "--- server log (last 50 lines)" >&2
  tail -n 50 "$TMP/server.log" >&2
fi
exit "$status"
