#!/usr/bin/env bash
# Training time of the default model as a user meets it: c4 from p1..p3, every option at its
# default (10 restarts, 200 iterations), trained through `POST /v1/models` until `ready`, on the
# simulator's `big` (one grid of pressures shared by every load) and `trajectory` (no two loads
# share an input). Prints the wall time, the inference path, and how many restarts converged and
# why each stopped.
#
# Usage: scripts/fittime.sh   (builds release)
# Environment: PORT (18091), MTGP_BIN (a prebuilt binary), PRESETS ("big trajectory"), BODY (extra
# model fields as JSON, merged into the default body, e.g. '{"objective":{"type":"cross_validation"}}').
set -euo pipefail

PORT=${PORT:-18091}
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
PRESETS=${PRESETS:-big trajectory}
BODY=${BODY:-\{\}}
# shellcheck source=scripts/lib/server.sh
source "$ROOT/scripts/lib/server.sh"

start_server
for preset in $PRESETS; do
  make_dataset "$preset" "$preset"
  body=$(jq -cn --arg d "$preset" --argjson extra "$BODY" \
    '{dataset: $d, inputs: ["p1","p2","p3"], outputs: ["c4"]} + $extra')
  read -r seconds id < <(train "$body")
  out=$(curl -sf "$BASE/v1/models/$id" | jq -c '.training.outputs.c4')
  jq -r --arg p "$preset" --arg s "$seconds" '
    "\($p): \($s | tonumber * 100 | round / 100) s, n = \(.n), path \(.inference[0].path),"
    + " converged \([.restarts[] | select(.converged)] | length)/\(.restarts | length),"
    + " stops \([.restarts[] | .stop] | group_by(.) | map("\(.[0]) \(length)") | join(", ")),"
    + " log p \(.log_marginal_likelihood | . * 100 | round / 100)"' <<<"$out"
done
