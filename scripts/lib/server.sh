# Shared by scripts/peers.sh, fittime.sh, first-request.sh and client.sh (sourced, not run): a server
# (the release build unless MTGP_BIN names another) on a
# temporary SQLite database and loopback port, a dataset from the simulator, a model trained to
# `ready`. Expects ROOT and PORT; sets MTGP_BIN, TMP, BASE.

BASE="http://127.0.0.1:$PORT"
# shellcheck source=api.sh
source "$ROOT/scripts/lib/api.sh"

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

# model body -> "seconds id": wall seconds from the POST until `ready`
train() {
  local started id
  started=$(date +%s.%N)
  id=$(post /v1/models "$1" | jq -r .id)
  await_ready "$id" 0.05
  echo "$(echo "$(date +%s.%N) - $started" | bc) $id"
}
