# Shared by scripts/peers.sh, fittime.sh, first-request.sh and client.sh (sourced, not run): a server
# (the release build unless MTGP_BIN names another) on a
# temporary SQLite database and loopback port, a dataset from the simulator, a model trained to
# `ready`. Expects ROOT and PORT; sets MTGP_BIN, TMP, BASE.

BASE="http://127.0.0.1:$PORT"
JSON='content-type: application/json'
COLUMNS_JSON='["p1","p2","p3","p4","p5","p6","c1","c2","c3","c4","c5","c6"]'

if [[ -z "${MTGP_BIN:-}" ]]; then
  (cd "$ROOT" && cargo build --release --bin mtgp)
  MTGP_BIN="${CARGO_TARGET_DIR:-$ROOT/target}/release/mtgp"
fi
command -v jq >/dev/null || apt-get install -y jq

TMP=$(mktemp -d)
SERVER_PID=
cleanup() {
  if [[ -n "$SERVER_PID" ]]; then
    kill "$SERVER_PID" 2>/dev/null || true
    wait "$SERVER_PID" 2>/dev/null || true
  fi
  rm -rf "$TMP"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

start_server() {
  RUST_LOG=warn "$MTGP_BIN" serve --addr "127.0.0.1:$PORT" --database-url "sqlite://$TMP/peers.db" \
    >"$TMP/server.log" 2>&1 &
  SERVER_PID=$!
  for _ in $(seq 100); do
    curl -sf "$BASE/readyz" >/dev/null && return
    sleep 0.1
  done
  echo "the server did not come up:" >&2
  cat "$TMP/server.log" >&2
  exit 1
}

post() { # path body -> response body; fails on a non-2xx status
  curl -sf "$BASE$1" -H "$JSON" -d "$2"
}

# dataset name, preset -> the dataset, its CSV at $TMP/<name>.csv
make_dataset() {
  "$MTGP_BIN" simulate --preset "$2" >"$TMP/$1.csv"
  post /v1/datasets "{\"name\":\"$1\",\"columns\":$COLUMNS_JSON}" >/dev/null
  curl -sf "$BASE/v1/datasets/$1/observations?create_tasks=true" -H 'content-type: text/csv' \
    --data-binary "@$TMP/$1.csv" >/dev/null
}

# model body -> "seconds id": wall seconds from the POST until `ready`
train() {
  local started id status
  started=$(date +%s.%N)
  id=$(post /v1/models "$1" | jq -r .id)
  while :; do
    status=$(curl -sf "$BASE/v1/models/$id" | jq -r .status)
    case $status in
      ready) break ;;
      failed|cancelled) echo "model: $status: $(curl -s "$BASE/v1/models/$id")" >&2; exit 1 ;;
    esac
    sleep 0.05
  done
  echo "$(echo "$(date +%s.%N) - $started" | bc) $id"
}
