#!/usr/bin/env bash
# Load test of the service on loopback: single-point predictions per second with p50/p99 at
# concurrency 32 for (a) a one-input, one-output model of `--preset small` (n = 306) and (b) a
# three-input, six-output model of `--preset big` (n = 1296 per output); a batch predict of 1,000
# points; `adapt` with 8 rows, end to end. Prints a summary table.
#
# Usage: scripts/loadtest.sh            (builds release, uses both cores for about two minutes)
# Environment: DURATION (wrk, default 20s), CONNECTIONS (32), THREADS (2), RUNS (timed runs of the
# batch and adapt, 7), PAIRS (alternating runs of (a) and the bare server, 3; medians reported), PORT (18080; the bare server takes PORT + 1), MTGP_BIN and BARE_BIN (prebuilt
# binaries: skip the release build).
#
# The server runs as a deployment would: `--auth writes` (predictions open, changes with a token),
# metrics on. Beside it, in the same run, the HTTP stack alone: `examples/bare_predict.rs`, an axum
# server that parses the same request and answers a fixed prediction of the same shape; mtgp's
# single-point requests/s and p99 are reported as ratios to its.
set -euo pipefail

DURATION=${DURATION:-20s}
CONNECTIONS=${CONNECTIONS:-32}
THREADS=${THREADS:-2}
RUNS=${RUNS:-7}
PAIRS=${PAIRS:-3}
PORT=${PORT:-18080}
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
# shellcheck source=lib/two_servers.sh
source "$ROOT/scripts/lib/two_servers.sh"
if ! command -v wrk >/dev/null; then
  apt-get install -y wrk
fi

TOKEN=$("$MTGP_BIN" token create --scope write --name load --database-url "sqlite://$TMP/load.db")
AUTH="authorization: Bearer $TOKEN"
RUST_LOG=warn "$MTGP_BIN" serve --addr "127.0.0.1:$PORT" --database-url "sqlite://$TMP/load.db" \
  --auth writes >"$TMP/server.log" 2>&1 &
SERVER_PID=$!
PIDS+=("$SERVER_PID")
"$BARE_BIN" "127.0.0.1:$((PORT + 1))" >"$TMP/bare.log" 2>&1 &
BARE_PID=$!
PIDS+=("$BARE_PID")
for _ in $(seq 100); do
  curl -sf "$BASE/readyz" >/dev/null && break
  sleep 0.1
done
curl -sf "$BASE/readyz" >/dev/null || { echo "the server did not come up:" >&2; cat "$TMP/server.log" >&2; exit 1; }

# "status seconds" lines -> the seconds, failing on any status but $1
expect() { awk -v want="$1" '$1 != want {print "unexpected status " $1 >"/dev/stderr"; exit 1} {print $2}'; }
median() { sort -n | awk '{a[NR] = $1} END {print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2}'; }

# model id, dimension, points -> a predict body of `points` points spread over [0, 1.5] bar
points_body() {
  awk -v d="$2" -v p="$3" 'BEGIN {
    printf "{\"task\":\"430g\",\"inputs\":["
    for (i = 0; i < p; i++) {
      printf "%s[", (i ? "," : "")
      for (j = 0; j < d; j++) printf "%s%.4f", (j ? "," : ""), 1.5 * ((i * (j + 1) * 7919) % 1000) / 1000
      printf "]"
    }
    printf "]}"
  }'
}

# model id, csv name, inputs -> 8 rows of the 430g load as an adapt body for a new task
adapt_body() {
  grep '^430g' "$TMP/$2.csv" | awk -F, -v task="$3" 'NR % 25 == 1 && n < 8 {
      n++
      rows = rows sprintf("%s{\"values\":{\"p1\":%s,\"p2\":%s,\"p3\":%s,\"p4\":%s,\"p5\":%s,\"p6\":%s,\"c1\":%s,\"c2\":%s,\"c3\":%s,\"c4\":%s,\"c5\":%s,\"c6\":%s}}", (n > 1 ? "," : ""), $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13)
    }
    END { printf "{\"task\":\"%s\",\"observations\":[%s]}", task, rows }'
}

CLK_TCK=$(getconf CLK_TCK)
cpu_ticks() { awk '{print $14 + $15}' "/proc/$1/stat"; } # pid -> user + system time, in ticks

# label, model id, single-point body[, base url[, server pid]] -> "rps p50 p99 errors cpu_us", the
# last the server's CPU time per request in µs (user and system, from /proc: what the server itself
# spends, less sensitive than requests/s to what else the two cores run)
run_wrk() {
  local base=${4:-$BASE} pid=${5:-$SERVER_PID} t0 t1 requests cpu
  curl -sf "$base/v1/models/$2/predict" -H "$JSON" -d "$3" >/dev/null # warm, outside the measurement
  t0=$(cpu_ticks "$pid")
  WRK_BODY=$3 wrk -t"$THREADS" -c"$CONNECTIONS" -d"$DURATION" --latency \
    -s "$ROOT/scripts/wrk/predict.lua" "$base/v1/models/$2/predict" >"$TMP/wrk-$1.txt"
  t1=$(cpu_ticks "$pid")
  requests=$(awk '/requests in/ {print $1}' "$TMP/wrk-$1.txt")
  cpu=$(awk -v a="$t0" -v b="$t1" -v n="$requests" -v t="$CLK_TCK" 'BEGIN {printf "%.2f", (b - a) / t * 1e6 / n}')
  sed -n "s/^RESULT rps=\([0-9.]*\) p50_ms=\([0-9.]*\) p99_ms=\([0-9.]*\) errors=\([0-9]*\)$/\1 \2 \3 \4 $cpu/p" "$TMP/wrk-$1.txt"
}

# model id, body file -> median seconds of RUNS predicts
time_batch() {
  for _ in $(seq "$RUNS"); do
    curl -s -o /dev/null -w '%{http_code} %{time_total}\n' "$BASE/v1/models/$1/predict" -H "$JSON" --data-binary "@$2"
  done | expect 200 | median
}

# model id, csv name, label -> median seconds of RUNS adaptations (each a new task)
time_adapt() {
  for i in $(seq "$RUNS"); do
    adapt_body "$1" "$2" "new-$3-$i" >"$TMP/adapt.json"
    curl -s -o /dev/null -w '%{http_code} %{time_total}\n' "$BASE/v1/models/$1/adapt" -H "$JSON" -H "$AUTH" --data-binary "@$TMP/adapt.json"
  done | expect 201 | median
}

echo "creating the models ..." >&2
A=$(make_model small small '["p1"]' '["c4"]' '[0.4]')
B=$(make_model big big '["p1","p2","p3"]' '["c1","c2","c3","c4","c5","c6"]' '[0.5,0.5,0.5]')

echo "wrk -t$THREADS -c$CONNECTIONS -d$DURATION on (a) and (b) ..." >&2
# (a) and the bare server alternate PAIRS times: each pair's ratios are of neighbouring runs, and
# the table reports the medians (these shared machines drift more between runs than most changes).
ONE='{"task":"430g","inputs":[[0.5]]}'
: >"$TMP/pairs.txt"
for i in $(seq "$PAIRS"); do
  # The bare server ignores the id; (a)'s makes the request the same, byte for byte.
  read -r z_rps _ z_p99 _ z_cpu < <(run_wrk "bare-$i" "$A" "$ONE" "$BARE_BASE" "$BARE_PID")
  read -r a_rps a_p50 a_p99 a_err a_cpu < <(run_wrk "a-$i" "$A" "$ONE")
  echo "$z_rps $z_p99 $a_rps $a_p50 $a_p99 $a_err $z_cpu $a_cpu" >>"$TMP/pairs.txt"
done
column_median() { awk -v c="$1" '{print $c}' "$TMP/pairs.txt" | median; }
Z_RPS=$(column_median 1)
Z_P99=$(column_median 2)
A_RPS=$(column_median 3)
A_P50=$(column_median 4)
A_P99=$(column_median 5)
A_ERR=$(awk '{s += $6} END {print s}' "$TMP/pairs.txt")
RPS_RATIO=$(awk '{print $3 / $1}' "$TMP/pairs.txt" | median)
P99_RATIO=$(awk '{print $5 / $2}' "$TMP/pairs.txt" | median)
Z_CPU=$(column_median 7)
A_CPU=$(column_median 8)
CPU_RATIO=$(awk '{print $8 / $7}' "$TMP/pairs.txt" | median)
sed "s/^/pair (bare rps, bare p99, a rps, a p50, a p99, a errors, bare cpu µs, a cpu µs): /" "$TMP/pairs.txt" >&2
read -r B_RPS B_P50 B_P99 B_ERR B_CPU < <(run_wrk b "$B" '{"task":"430g","inputs":[[0.5,1.0,1.0]]}')

echo "batch predicts and adaptations, $RUNS runs each ..." >&2
points_body "$A" 1 1000 >"$TMP/batch-a.json"
points_body "$B" 3 1000 >"$TMP/batch-b.json"
A_BATCH=$(time_batch "$A" "$TMP/batch-a.json")
B_BATCH=$(time_batch "$B" "$TMP/batch-b.json")
A_ADAPT=$(time_adapt "$A" small a)
B_ADAPT=$(time_adapt "$B" big b)

ms() { awk -v s="$1" 'BEGIN {printf "%.1f", 1000 * s}'; }
echo
echo "| measurement (loopback, $("$MTGP_BIN" --version 2>/dev/null || echo mtgp)) | (a) small, c4 ~ p1, n = 306 | (b) big, c1..c6 ~ p1..p3, n = 1296 × 6 | target (a) / (b) |"
echo "| --- | --- | --- | --- |"
echo "| single-point predict, requests/s (wrk -c$CONNECTIONS -d$DURATION; (a): median of $PAIRS) | $A_RPS | $B_RPS | ≥ 5000 / ≥ 1000 |"
echo "| single-point predict p50, ms | $A_P50 | $B_P50 | |"
echo "| single-point predict p99, ms | $A_P99 | $B_P99 | ≤ 10 / ≤ 20 |"
echo "| failed responses during wrk | $A_ERR | $B_ERR | 0 |"
ratio() { awk -v a="$1" -v b="$2" 'BEGIN {printf "%.2f", a / b}'; }
echo "| server CPU per single-point request (user + system), µs ((a): median of $PAIRS) | $A_CPU | $B_CPU | |"
echo "| bare axum server (same request and answer shape): requests/s, p99 ms, CPU per request µs | $Z_RPS, $Z_P99, $Z_CPU | | |"
echo "| (a) against the bare server: CPU per request ratio, median of $PAIRS pairs | $(ratio "$CPU_RATIO" 1) | | |"
echo "| (a) against the bare server, median of $PAIRS alternating pairs: requests/s ratio, p99 ratio | $(ratio "$RPS_RATIO" 1), $(ratio "$P99_RATIO" 1) | | ≥ 0.80, ≤ 1.5 |"
echo "| batch predict of 1,000 points, median of $RUNS, ms | $(ms "$A_BATCH") | $(ms "$B_BATCH") | |"
echo "| adapt with 8 rows (new task), median of $RUNS, ms | $(ms "$A_ADAPT") | $(ms "$B_ADAPT") | ≤ 50 |"
