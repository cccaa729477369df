#!/usr/bin/env bash
# User-space instructions per single-point prediction, counted by callgrind: the same for the same
# binary and requests whatever else the machine runs, so it shows changes that requests/s on two
# shared cores cannot (docs/performance.md). Model (a) of scripts/loadtest.sh (`c4 ~ p1` of
# `--preset small`, fixed hyperparameters), `--auth writes`; beside it the bare server of
# `examples/bare_predict.rs` on the same URL.
#
# Usage: scripts/callgrind.sh            (builds release)
# Environment: MTGP_BIN and BARE_BIN (prebuilt binaries: skip the build), DURATION (wrk, 8s),
# PORT (18090; the bare server takes PORT + 1), KEEP (a directory: keep the callgrind dumps there,
# for `callgrind_annotate`).
set -euo pipefail

DURATION=${DURATION:-8s}
PORT=${PORT:-18090}
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
# shellcheck source=lib/two_servers.sh
source "$ROOT/scripts/lib/two_servers.sh"
for tool in valgrind:valgrind callgrind_control:valgrind wrk:wrk jq:jq; do
  command -v "${tool%%:*}" >/dev/null || apt-get install -y "${tool#*:}"
done

wait_ready() { # url -> waits up to two minutes (a server under callgrind starts slowly)
  for _ in $(seq 600); do
    curl -sf "$1" >/dev/null && return
    sleep 0.2
  done
  echo "no answer from $1" >&2
  exit 1
}

# pid, url, body -> instructions per request over DURATION of `wrk -t1 -c4`
count() {
  local pid=$1 url=$2 body=$3 requests
  WRK_BODY=$body wrk -t1 -c4 -d2s -s "$ROOT/scripts/wrk/predict.lua" "$url" >/dev/null # warm
  callgrind_control -z "$pid" >/dev/null
  WRK_BODY=$body wrk -t1 -c4 -d"$DURATION" -s "$ROOT/scripts/wrk/predict.lua" "$url" >"$TMP/wrk-$pid.txt"
  callgrind_control -d "$pid" >/dev/null
  requests=$(awk '/requests in/ {print $1}' "$TMP/wrk-$pid.txt")
  # The dump after zeroing is the last one written: its totals are the measured requests'.
  local dump
  dump=$(ls -t "$TMP"/callgrind."$pid".* | head -n 1)
  if [[ -n "${KEEP:-}" ]]; then mkdir -p "$KEEP" && cp "$dump" "$KEEP/"; fi
  awk -v n="$requests" '/^(summary|totals):/ {t = $2} END {printf "%.0f %d\n", t / n, n}' "$dump"
}

TOKEN=$("$MTGP_BIN" token create --scope write --name callgrind --database-url "sqlite://$TMP/cg.db")
AUTH="authorization: Bearer $TOKEN"
RUST_LOG=warn valgrind --tool=callgrind --callgrind-out-file="$TMP/callgrind.%p" \
  "$MTGP_BIN" serve --addr "127.0.0.1:$PORT" --database-url "sqlite://$TMP/cg.db" --auth writes \
  >"$TMP/server.log" 2>&1 &
SERVER_PID=$!
PIDS+=("$SERVER_PID")
valgrind --tool=callgrind --callgrind-out-file="$TMP/callgrind.%p" \
  "$BARE_BIN" "127.0.0.1:$((PORT + 1))" >"$TMP/bare.log" 2>&1 &
BARE_PID=$!
PIDS+=("$BARE_PID")
wait_ready "$BASE/readyz"

ID=$(make_model small small '["p1"]' '["c4"]' '[0.4]')
ONE='{"task":"430g","inputs":[[0.5]]}'
for _ in $(seq 600); do
  curl -sf "$BARE_BASE/v1/models/$ID/predict" -H "$JSON" -d "$ONE" >/dev/null && break
  sleep 0.2
done
read -r mtgp_ir mtgp_n < <(count "$SERVER_PID" "$BASE/v1/models/$ID/predict" "$ONE")
read -r bare_ir bare_n < <(count "$BARE_PID" "$BARE_BASE/v1/models/$ID/predict" "$ONE")
echo "| server | instructions per request | requests counted |"
echo "| --- | --- | --- |"
echo "| mtgp ($("$MTGP_BIN" --version 2>/dev/null || echo mtgp)) | $mtgp_ir | $mtgp_n |"
echo "| bare server | $bare_ir | $bare_n |"
awk -v a="$mtgp_ir" -v b="$bare_ir" 'BEGIN {printf "ratio mtgp / bare: %.3f\n", a / b}'
