#!/usr/bin/env bash
# Soak of the service on loopback: a bounded run of mixed traffic against one `mtgp serve` —
# single-point predictions and small uploads through wrk (scripts/wrk/mixed.lua), and a client loop
# that trains a small model, predicts with it and deletes it, over and over — while sampling the
# server's resident memory (VmRSS), open files, threads and database size. Prints the samples and a
# summary: requests by type, errors, and the figures before the load, after warm-up, at the end and
# after the load, with the growth from warm-up to the end.
#
# Usage: scripts/soak.sh
# Environment: DURATION (seconds of load, default 180), CONNECTIONS (8), THREADS (1), UPLOAD_EVERY
# (every n-th wrk request is an upload, 20), SAMPLE_SECS (10), SCRAPE (1: read /metrics with every
# sample, as Prometheus would; 0: never), TRAIN (1: run the training loop; 0: wrk only), PORT (18090), MTGP_BIN (the binary;
# default: a debug build, `cargo build --bin mtgp`), KEEP (a directory to keep the database and log in).
set -euo pipefail

DURATION=${DURATION:-180}
CONNECTIONS=${CONNECTIONS:-8}
THREADS=${THREADS:-1}
UPLOAD_EVERY=${UPLOAD_EVERY:-20}
SAMPLE_SECS=${SAMPLE_SECS:-10}
SCRAPE=${SCRAPE:-1}
TRAIN=${TRAIN:-1}
PORT=${PORT:-18090}
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
BASE="http://127.0.0.1:$PORT"
JSON='content-type: application/json'

if [[ -z "${MTGP_BIN:-}" ]]; then
  (cd "$ROOT" && cargo build --bin mtgp)
  MTGP_BIN="${CARGO_TARGET_DIR:-$ROOT/target}/debug/mtgp"
fi
command -v wrk >/dev/null || { echo "wrk is needed (apt-get install wrk)" >&2; exit 1; }
command -v jq >/dev/null || { echo "jq is needed (apt-get install jq)" >&2; exit 1; }

TMP=${KEEP:-$(mktemp -d)}
mkdir -p "$TMP"
SERVER_PID=
TRAINER_PID=
cleanup() {
  for pid in $TRAINER_PID $SERVER_PID; do
    kill "$pid" 2>/dev/null || true
    wait "$pid" 2>/dev/null || true
  done
  [[ -n "${KEEP:-}" ]] || rm -rf "$TMP"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

RUST_LOG=warn "$MTGP_BIN" serve --addr "127.0.0.1:$PORT" --database-url "sqlite://$TMP/soak.db" \
  --workers 1 >"$TMP/server.log" 2>&1 &
SERVER_PID=$!
for _ in $(seq 300); do
  curl -sf "$BASE/readyz" >/dev/null && break
  sleep 0.1
done
curl -sf "$BASE/readyz" >/dev/null || { echo "the server did not come up:" >&2; cat "$TMP/server.log" >&2; exit 1; }

post() { curl -sf "$BASE$1" -H "$JSON" -d "$2"; }

# The predicted model: `--preset small`, fixed hyperparameters (ready without an optimization).
"$MTGP_BIN" simulate --preset small >"$TMP/small.csv"
post /v1/datasets '{"name":"soak","columns":["p1","p2","p3","p4","p5","p6","c1","c2","c3","c4","c5","c6"]}' >/dev/null
curl -sf "$BASE/v1/datasets/soak/observations?create_tasks=true" -H 'content-type: text/csv' \
  --data-binary "@$TMP/small.csv" >/dev/null
FEATURES='{"0g":[0.0,0.3],"78g":[0.13,0.3],"200g":[0.33,0.3],"300g":[0.5,0.3],"430g":[0.72,0.3],"600g":[1.0,0.3]}'
MODEL=$(post /v1/models "{\"dataset\":\"soak\",\"inputs\":[\"p1\"],\"outputs\":[\"c4\"],\"optimize\":false,\"hyperparameters\":{\"c4\":{\"signal_variance\":1e-3,\"lengthscales\":[0.4],\"noise_variance\":1e-5,\"task_features\":$FEATURES}}}" | jq -r .id)
for _ in $(seq 600); do
  [[ $(curl -sf "$BASE/v1/models/$MODEL" | jq -r .status) == ready ]] && break
  sleep 0.2
done
post "/v1/models/$MODEL/predict" '{"task":"430g","inputs":[[0.5]]}' >/dev/null
# The uploads go to a dataset of their own, so the training data stays the same. Its tasks exist
# before the load: concurrent first uploads with `create_tasks=true` of one new task race (one 409).
post /v1/datasets '{"name":"soak-up","columns":["x","y"]}' >/dev/null
for t in t1 t2; do post /v1/datasets/soak-up/tasks "{\"name\":\"$t\"}" >/dev/null; done

# One sample: "seconds rss_kib anon_kib fds threads db_kib wal_kib metrics_lines". VmRSS includes
# the pages of the binary as they are first run (RssFile); RssAnon is the heap and stacks alone.
sample() {
  local rss anon fds threads db wal lines
  rss=$(awk '/^VmRSS:/ {print $2}' "/proc/$SERVER_PID/status")
  anon=$(awk '/^RssAnon:/ {print $2}' "/proc/$SERVER_PID/status")
  threads=$(awk '/^Threads:/ {print $2}' "/proc/$SERVER_PID/status")
  fds=$(ls "/proc/$SERVER_PID/fd" | wc -l)
  db=$(( $(stat -c %s "$TMP/soak.db") / 1024 ))
  wal=$(( $( (stat -c %s "$TMP/soak.db-wal" 2>/dev/null || echo 0) ) / 1024 ))
  lines=-
  [[ $SCRAPE == 0 ]] || lines=$(curl -sf "$BASE/metrics" | wc -l)
  echo "$1 $rss $anon $fds $threads $db $wal $lines"
}

# Train, predict, delete, until the deadline; counts to $TMP/trainer.txt.
trainer() {
  local until=$1 trained=0 failed=0 errors=0 seed=0
  local cfg id status
  while (( $(date +%s) < until )); do
    seed=$((seed + 1))
    cfg="{\"dataset\":\"soak\",\"inputs\":[\"p1\"],\"outputs\":[\"c4\"],\"tasks\":[\"0g\",\"600g\"],\"restarts\":1,\"max_iterations\":15,\"seed\":$seed}"
    if ! id=$(post /v1/models "$cfg" | jq -r .id); then errors=$((errors + 1)); sleep 1; continue; fi
    status=queued
    for _ in $(seq 600); do
      status=$(curl -sf "$BASE/v1/models/$id" | jq -r .status) || status=error
      [[ $status == queued || $status == training ]] || break
      sleep 0.2
    done
    if [[ $status == ready ]]; then
      trained=$((trained + 1))
      post "/v1/models/$id/predict" '{"task":"0g","inputs":[[0.5]]}' >/dev/null || errors=$((errors + 1))
    else
      failed=$((failed + 1))
    fi
    curl -sf -X DELETE "$BASE/v1/models/$id" >/dev/null || errors=$((errors + 1))
    echo "$trained $failed $errors" >"$TMP/trainer.txt"
  done
}

echo "# build: $("$MTGP_BIN" --version) at $MTGP_BIN; ${DURATION}s of load, wrk -t$THREADS -c$CONNECTIONS" >&2
echo "# seconds rss_kib anon_kib fds threads db_kib wal_kib metrics_lines"
BEFORE=$(sample 0)
echo "$BEFORE"
START=$(date +%s)
echo "0 0 0" >"$TMP/trainer.txt"
if [[ $TRAIN != 0 ]]; then
  trainer $((START + DURATION)) &
  TRAINER_PID=$!
fi
MODEL=$MODEL UPLOAD_EVERY=$UPLOAD_EVERY wrk -t"$THREADS" -c"$CONNECTIONS" -d"${DURATION}s" --timeout 10s \
  -s "$ROOT/scripts/wrk/mixed.lua" "$BASE" >"$TMP/wrk.txt" &
WRK_PID=$!
SAMPLES=()
while kill -0 "$WRK_PID" 2>/dev/null; do
  sleep "$SAMPLE_SECS"
  kill -0 "$WRK_PID" 2>/dev/null || break
  s=$(sample $(( $(date +%s) - START )))
  SAMPLES+=("$s")
  echo "$s"
done
wait "$WRK_PID"
[[ -z "$TRAINER_PID" ]] || wait "$TRAINER_PID" || true
TRAINER_PID=
sleep 5
AFTER=$(sample "after+5")
echo "$AFTER"

# Warm-up: the sample nearest a quarter of the run; end: the last sample under load.
WARM=${SAMPLES[$(( ${#SAMPLES[@]} / 4 ))]}
END=${SAMPLES[$(( ${#SAMPLES[@]} - 1 ))]}
read -r T_PREDICTS T_UPLOADS OK_P OK_U BAD SOCK RPS P99 < <(sed -n \
  's/^RESULT predicts=\([0-9]*\) uploads=\([0-9]*\) ok_predicts=\([0-9]*\) ok_uploads=\([0-9]*\) bad_status=\([0-9]*\) socket_errors=\([0-9]*\) rps=\([0-9.]*\) p99_ms=\([0-9.]*\)$/\1 \2 \3 \4 \5 \6 \7 \8/p' "$TMP/wrk.txt")
read -r TRAINED TFAILED TERRORS <"$TMP/trainer.txt"
field() { echo "$1" | awk -v i="$2" '{print $i}'; }
echo
echo "| soak ($("$MTGP_BIN" --version), ${DURATION}s, wrk -t$THREADS -c$CONNECTIONS) | figure |"
echo "| --- | --- |"
echo "| single-point predicts sent / answered 200 | $T_PREDICTS / $OK_P |"
echo "| uploads (2 rows) sent / answered 201 | $T_UPLOADS / $OK_U |"
echo "| wrk: other statuses / socket errors; requests/s; p99 ms | $BAD / $SOCK; $RPS; $P99 |"
echo "| models trained, predicted, deleted / failed / client errors | $TRAINED / $TFAILED / $TERRORS |"
for i in 2:"VmRSS, KiB" 3:"RssAnon, KiB" 4:"open files" 5:"threads" 6:"database, KiB" 7:"WAL, KiB" 8:"/metrics lines"; do
  n=${i%%:*}
  echo "| ${i#*:}: before / warm-up / end / after | $(field "$BEFORE" "$n") / $(field "$WARM" "$n") / $(field "$END" "$n") / $(field "$AFTER" "$n") |"
done
grep '^LAST_BAD' "$TMP/wrk.txt" || true
