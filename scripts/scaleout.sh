#!/usr/bin/env bash
# Scale-out benchmark on PostgreSQL: the job queue and the prediction hot path.
#
# 1. Queue throughput: 200 small models (one output of `--preset small`, 1 restart x 10
#    iterations) are queued at once through a `serve` without workers; then 1 (and, in a second
#    round on a fresh database, 2) `mtgp worker` processes of one thread each start, and the
#    time until all 200 are ready is measured. On two cores the second worker shows the queue's
#    overhead and contention (SKIP LOCKED claims, fenced completions), not more compute. The same
#    two rounds on SQLite (processes sharing one file) are the peer, in the same run.
# 2. Claim latency of an idle worker (queued -> running): 30 models posted one at a time, 300 ms
#    apart, while the workers idle; each job's claim time minus its creation time, p50 and p99.
#    The LISTEN/NOTIFY wake-up is what keeps this far below the idle poll (`--poll-ms`, 1 s).
# 3. Single-point predict through one `serve` on PostgreSQL against one on SQLite, in the same run
#    (wrk, alternating, PAIRS times): the factor cache keeps the database off the hot path.
#
# Usage: scripts/scaleout.sh      (builds release; uses both cores for about three minutes)
# Environment: MTGP_BENCH_POSTGRES_URL (a server to create scratch databases on; default
# postgres://postgres@127.0.0.1:5432/test), MODELS (200), DURATION (wrk, 10s), PAIRS (3),
# PORT (18180 and up), MTGP_BIN (a prebuilt binary: skip the build).
set -euo pipefail

ADMIN=${MTGP_BENCH_POSTGRES_URL:-postgres://postgres@127.0.0.1:5432/test}
MODELS=${MODELS:-200}
DURATION=${DURATION:-10s}
PAIRS=${PAIRS:-3}
PORT=${PORT:-18180}
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
JSON='content-type: application/json'

if [[ -z "${MTGP_BIN:-}" ]]; then
  (cd "$ROOT" && cargo build --release --bin mtgp)
  MTGP_BIN=${CARGO_TARGET_DIR:-$ROOT/target}/release/mtgp
fi
for tool in wrk jq psql; do
  command -v "$tool" >/dev/null || apt-get install -y "$tool" >/dev/null
done

TMP=$(mktemp -d)
PIDS=()
DATABASES=()
cleanup() {
  for pid in "${PIDS[@]}"; do kill "$pid" 2>/dev/null || true; done
  for pid in "${PIDS[@]}"; do wait "$pid" 2>/dev/null || true; done
  for db in "${DATABASES[@]}"; do
    psql "$ADMIN" -qAtc "DROP DATABASE IF EXISTS $db WITH (FORCE)" >/dev/null || true
  done
  rm -rf "$TMP"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

"$MTGP_BIN" simulate --preset small >"$TMP/small.csv"

# -> FRESH_URL: a fresh database on the server (dropped on exit; not in a subshell, which
# would lose the record of it)
fresh_database() {
  local name
  name="mtgp_bench_$(date +%s%N)"
  psql "$ADMIN" -qAtc "CREATE DATABASE $name" >/dev/null
  DATABASES+=("$name")
  FRESH_URL="${ADMIN%/*}/$name"
}

# url, port, extra args... -> starts `serve`, waits until ready
start_serve() {
  local url=$1 port=$2
  shift 2
  RUST_LOG=warn "$MTGP_BIN" serve --addr "127.0.0.1:$port" --database-url "$url" \
    --max-training-per-dataset 100000 "$@" >>"$TMP/serve-$port.log" 2>&1 &
  PIDS+=($!)
  for _ in $(seq 200); do
    curl -sf "http://127.0.0.1:$port/readyz" >/dev/null && return
    sleep 0.05
  done
  echo "serve on $url did not come up:" >&2
  cat "$TMP/serve-$port.log" >&2
  exit 1
}

# base -> uploads the small preset as dataset bha
upload() {
  curl -sf "$1/v1/datasets" -H "$JSON" \
    -d '{"name":"bha","columns":["p1","p2","p3","p4","p5","p6","c1","c2","c3","c4","c5","c6"]}' >/dev/null
  curl -sf "$1/v1/datasets/bha/observations?create_tasks=true" -H 'content-type: text/csv' \
    --data-binary "@$TMP/small.csv" >/dev/null
}

# base, seed -> queues one small model
queue_model() {
  curl -sf "$1/v1/models" -H "$JSON" \
    -d "{\"dataset\":\"bha\",\"inputs\":[\"p1\"],\"outputs\":[\"c4\"],\"restarts\":1,\"max_iterations\":10,\"seed\":$2}" >/dev/null
}

# base -> models ready
ready_count() { curl -sf "$1/v1/models" | jq '[.models[] | select(.status == "ready")] | length'; }

now() { date +%s.%N; }

echo "== queue throughput: $MODELS models queued at once"
THROUGHPUT=()
round=0
for setup in "postgres 1" "postgres 2" "sqlite 1" "sqlite 2"; do
  read -r backend workers <<<"$setup"
  round=$((round + 1))
  if [[ $backend == postgres ]]; then fresh_database; url=$FRESH_URL; else url="sqlite://$TMP/queue-$round.db"; fi
  port=$((PORT + round))
  start_serve "$url" "$port" --workers 0
  base="http://127.0.0.1:$port"
  upload "$base"
  for i in $(seq "$MODELS"); do queue_model "$base" "$i"; done
  started=$(now)
  for _ in $(seq "$workers"); do
    RUST_LOG=warn "$MTGP_BIN" worker --database-url "$url" --workers 1 >>"$TMP/worker.log" 2>&1 &
    PIDS+=($!)
  done
  until [[ $(ready_count "$base") -ge $MODELS ]]; do sleep 0.05; done
  seconds=$(echo "$(now) - $started" | bc -l)
  line=$(printf '%-8s %d worker process(es): %d models ready in %.2f s (%.1f models/s)' \
    "$backend" "$workers" "$MODELS" "$seconds" "$(echo "$MODELS / $seconds" | bc -l)")
  if [[ $backend == postgres ]]; then
    reclaimed=$(psql "$url" -qAtc "SELECT COUNT(DISTINCT job_id) FROM job_events e WHERE e.event = 'claimed' AND (
        SELECT COUNT(*) FROM job_events f WHERE f.job_id = e.job_id AND f.event = 'claimed') > 1")
    line="$line, $reclaimed jobs claimed more than once"
  fi
  THROUGHPUT+=("$line")
  echo "$line"
  if [[ $backend == postgres && $workers == 2 ]]; then
    echo "== claim latency of idle workers (30 models, one every 300 ms)"
    psql "$url" -qAtc "TRUNCATE job_events" >/dev/null
    for i in $(seq 30); do
      queue_model "$base" $((10000 + i))
      sleep 0.3
    done
    until [[ $(ready_count "$base") -ge $((MODELS + 30)) ]]; do sleep 0.05; done
    LATENCY=$(psql "$url" -qAtc "
      SELECT format('p50 %s ms, p99 %s ms, max %s ms over %s jobs',
        round(percentile_cont(0.5) WITHIN GROUP (ORDER BY ms)::numeric, 1),
        round(percentile_cont(0.99) WITHIN GROUP (ORDER BY ms)::numeric, 1),
        round(max(ms)::numeric, 1), count(*))
      FROM (SELECT e.at_ms - extract(epoch FROM j.created_at::timestamptz) * 1000 AS ms
            FROM job_events e JOIN jobs j ON j.id = e.job_id
            WHERE e.event = 'claimed' AND e.attempt = 1) claims")
    echo "claim latency: $LATENCY"
  fi
  # Stop this round's processes, so the next round has the cores to itself.
  for pid in $(jobs -p); do kill "$pid" 2>/dev/null || true; done
  for pid in $(jobs -p); do wait "$pid" 2>/dev/null || true; done
done

echo "== single-point predict: one serve on PostgreSQL, one on SQLite"
fresh_database
pg_url=$FRESH_URL
sqlite_url="sqlite://$TMP/bench.db"
declare -A BASES MODEL
for backend in postgres sqlite; do
  if [[ $backend == postgres ]]; then url=$pg_url; port=$((PORT + 10)); else url=$sqlite_url; port=$((PORT + 11)); fi
  start_serve "$url" "$port" --workers 1
  base="http://127.0.0.1:$port"
  upload "$base"
  id=$(curl -sf "$base/v1/models" -H "$JSON" \
    -d '{"dataset":"bha","inputs":["p1"],"outputs":["c4"],"restarts":1,"max_iterations":50,"seed":1}' | jq -r .id)
  until [[ $(curl -sf "$base/v1/models/$id" | jq -r .status) == ready ]]; do sleep 0.1; done
  BASES[$backend]=$base
  MODEL[$backend]=$id
done
BODY='{"task":"430g","inputs":[[0.42]]}'
for backend in postgres sqlite; do
  curl -sf "${BASES[$backend]}/v1/models/${MODEL[$backend]}/predict" -H "$JSON" -d "$BODY" >/dev/null
done
for pair in $(seq "$PAIRS"); do
  for backend in postgres sqlite; do
    WRK_BODY=$BODY wrk -t2 -c32 -d"$DURATION" --latency -s "$ROOT/scripts/wrk/predict.lua" \
      "${BASES[$backend]}/v1/models/${MODEL[$backend]}/predict" >"$TMP/wrk-$backend-$pair.txt"
    sed -n "s/^RESULT rps=\([0-9.]*\) p50_ms=\([0-9.]*\) p99_ms=\([0-9.]*\) errors=\([0-9]*\)$/$backend \1 \2 \3 \4/p" \
      "$TMP/wrk-$backend-$pair.txt" >>"$TMP/predict.txt"
  done
done
echo
echo "== summary"
printf '%s\n' "${THROUGHPUT[@]}"
echo "claim latency (idle workers, queued -> running): $LATENCY"
awk '{rps[$1] = rps[$1] " " $2; p99[$1] = p99[$1] " " $4; err[$1] += $5}
     END {for (b in rps) printf "predict on %-8s requests/s:%s   p99 ms:%s   errors: %d\n", b, rps[b], p99[b], err[b]}' \
  "$TMP/predict.txt" | sort
awk '{s[$1] += $2; n[$1]++} END {printf "PostgreSQL / SQLite requests/s (mean of %d pairs): %.3f\n", n["postgres"], (s["postgres"] / n["postgres"]) / (s["sqlite"] / n["sqlite"])}' "$TMP/predict.txt"
