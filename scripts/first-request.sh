#!/usr/bin/env bash
# What the first request after a restart costs: trains a six-output model (c1..c6 from p1..p3,
# n = 1296 per output, of the simulator's `trajectory` preset by default), restarts the server twice on the same database and times the
# first and the second single-point predict and adapt of each start. Once with
# `--model-cache-mb 0` (nothing fits, so nothing is prepared at start: the first request loads
# the model) and once with the default budget (the model is prepared at start; the first request
# is sent after the log says so).
#
# Usage: scripts/first-request.sh
# Environment: MTGP_BIN (a release binary; built if unset), PORT (default 18090), PRESET (the
# simulator's preset, default `trajectory`: no shared inputs, so every factor is dense).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
PORT=${PORT:-18090}
PRESET=${PRESET:-trajectory}
# shellcheck source=lib/server.sh
source "$ROOT/scripts/lib/server.sh"

start_server
make_dataset bha "$PRESET"
read -r secs MODEL < <(train '{"dataset":"bha","inputs":["p1","p2","p3"],"outputs":["c1","c2","c3","c4","c5","c6"],"seed":7}')
echo "trained the six-output model in $secs s"
ROWS=$(grep '^430g' "$TMP/bha.csv" | sed -n '1p;100p;200p' | awk -F, '{printf "%s{\"values\":{\"p1\":%s,\"p2\":%s,\"p3\":%s,\"p4\":%s,\"p5\":%s,\"p6\":%s,\"c1\":%s,\"c2\":%s,\"c3\":%s,\"c4\":%s,\"c5\":%s,\"c6\":%s}}", (NR>1?",":""), $2,$3,$4,$5,$6,$7,$8,$9,$10,$11,$12,$13}')

timed() { # path body -> milliseconds of the request
  curl -s -o /dev/null -w '%{time_total}' "$BASE$1" -H "$JSON" -d "$2" | awk '{printf "%.1f", $1 * 1000}'
}

restart() { # mode
  kill "$SERVER_PID"; wait "$SERVER_PID" 2>/dev/null || true
  local budget=()
  [[ $1 == unprepared ]] && budget=(--model-cache-mb 0)
  RUST_LOG=info "$MTGP_BIN" serve --addr "127.0.0.1:$PORT" --database-url "sqlite://$TMP/peers.db" \
    "${budget[@]}" --log-format json >"$TMP/server.log" 2>&1 &
  SERVER_PID=$!
  for _ in $(seq 100); do curl -sf "$BASE/readyz" >/dev/null && break; sleep 0.05; done
  if [[ $1 == prepared ]]; then
    for _ in $(seq 400); do grep -q 'prepared the newest ready models' "$TMP/server.log" && break; sleep 0.05; done
    PREPARED=$(grep 'prepared the newest ready models' "$TMP/server.log" | grep -o '"ms":[0-9]*' | head -1)
  fi
}

ADAPT="{\"task\":\"430g\",\"observations\":[$ROWS]}"
for mode in unprepared prepared; do
  restart "$mode"
  p1=$(timed "/v1/models/$MODEL/predict" '{"task":"600g","inputs":[[0.4,0.8,1.2]]}')
  p2=$(timed "/v1/models/$MODEL/predict" '{"task":"600g","inputs":[[0.5,0.8,1.2]]}')
  restart "$mode"
  a1=$(timed "/v1/models/$MODEL/adapt" "$ADAPT")
  a2=$(timed "/v1/models/$MODEL/adapt" "$ADAPT")
  echo "$mode${PREPARED:+ (start-up preparation $PREPARED)}: predict first $p1 ms, second $p2 ms; adapt first $a1 ms, second $a2 ms"
done
