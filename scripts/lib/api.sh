# Shared by scripts/lib/server.sh and two_servers.sh (sourced, not run): requests to the service at
# BASE, with the header AUTH when it is set; the simulator's datasets; waiting for a model to be
# ready. Expects BASE and MTGP_BIN (for `simulate`) and TMP.

JSON='content-type: application/json'
COLUMNS_JSON='["p1","p2","p3","p4","p5","p6","c1","c2","c3","c4","c5","c6"]'

post() { # path body -> response body; fails on a non-2xx status
  curl -sf "$BASE$1" -H "$JSON" ${AUTH:+-H "$AUTH"} -d "$2"
}

# dataset name, preset -> the dataset, its CSV at $TMP/<name>.csv
make_dataset() {
  "$MTGP_BIN" simulate --preset "$2" >"$TMP/$1.csv"
  post /v1/datasets "{\"name\":\"$1\",\"columns\":$COLUMNS_JSON}" >/dev/null
  curl -sf "$BASE/v1/datasets/$1/observations?create_tasks=true" -H 'content-type: text/csv' \
    ${AUTH:+-H "$AUTH"} --data-binary "@$TMP/$1.csv" >/dev/null
}

# model id, seconds between polls -> returns once the model is ready; exits when it failed, was
# cancelled or is not ready after 30 minutes
await_ready() {
  local id=$1 interval=$2 deadline=$((SECONDS + 1800)) status
  while ((SECONDS < deadline)); do
    status=$(curl -sf "$BASE/v1/models/$id" | jq -r .status)
    case $status in
      ready) return ;;
      failed|cancelled) echo "model $id: $status: $(curl -s "$BASE/v1/models/$id")" >&2; exit 1 ;;
    esac
    sleep "$interval"
  done
  echo "model $id not ready after 30 minutes" >&2
  exit 1
}
