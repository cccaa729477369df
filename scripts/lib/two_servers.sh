# Shared by scripts/loadtest.sh and callgrind.sh (sourced, not run): mtgp's release binary and the
# bare server's (`examples/bare_predict.rs`), built unless MTGP_BIN and BARE_BIN both name prebuilt
# ones (`CARGO_TARGET_DIR` is honoured), a temporary directory, and `make_model`, the models they
# measure. Expects ROOT and PORT (and JSON and AUTH for `post` and `make_model`); sets MTGP_BIN,
# BARE_BIN, BASE, BARE_BASE (the bare server's, on PORT + 1) and TMP. The servers whose pids are
# added to PIDS are stopped on exit, and TMP removed.

if [[ -z "${MTGP_BIN:-}" || -z "${BARE_BIN:-}" ]]; then
  (cd "$ROOT" && cargo build --release --bin mtgp --example bare_predict)
  MTGP_BIN=${MTGP_BIN:-${CARGO_TARGET_DIR:-$ROOT/target}/release/mtgp}
  BARE_BIN=${BARE_BIN:-${CARGO_TARGET_DIR:-$ROOT/target}/release/examples/bare_predict}
fi
BASE="http://127.0.0.1:$PORT"
BARE_BASE="http://127.0.0.1:$((PORT + 1))"

TMP=$(mktemp -d)
PIDS=()
cleanup() {
  for pid in "${PIDS[@]}"; do
    kill "$pid" 2>/dev/null || true
    wait "$pid" 2>/dev/null || true
  done
  rm -rf "$TMP"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

post() { # path body -> response body; fails on a non-2xx status
  curl -sf "$BASE$1" -H "$JSON" -H "$AUTH" -d "$2"
}
COLUMNS_JSON='["p1","p2","p3","p4","p5","p6","c1","c2","c3","c4","c5","c6"]'
# Fixed hyperparameters (`optimize: false`): the cost of a prediction does not depend on their values.
FEATURES='{"0g":[0.0,0.3],"78g":[0.13,0.3],"200g":[0.33,0.3],"300g":[0.5,0.3],"430g":[0.72,0.3],"600g":[1.0,0.3]}'
hyper() { # lengthscales-json -> one output's hyperparameters
  echo "{\"signal_variance\":1e-3,\"lengthscales\":$1,\"noise_variance\":1e-5,\"task_features\":$FEATURES}"
}

# dataset name, preset, inputs, outputs -> model id (ready)
make_model() {
  local name=$1 preset=$2 inputs=$3 outputs=$4 lengths=$5
  "$MTGP_BIN" simulate --preset "$preset" >"$TMP/$name.csv"
  post /v1/datasets "{\"name\":\"$name\",\"columns\":$COLUMNS_JSON}" >/dev/null
  curl -sf "$BASE/v1/datasets/$name/observations?create_tasks=true" -H 'content-type: text/csv' \
    -H "$AUTH" --data-binary "@$TMP/$name.csv" >/dev/null
  local hp
  hp=$(jq -cn --argjson outs "$outputs" --argjson h "$(hyper "$lengths")" '[$outs[] | {(.): $h}] | add')
  local id
  id=$(post /v1/models "{\"dataset\":\"$name\",\"inputs\":$inputs,\"outputs\":$outputs,\"optimize\":false,\"hyperparameters\":$hp}" | jq -r .id)
  for _ in $(seq 1200); do
    local status
    status=$(curl -sf "$BASE/v1/models/$id" | jq -r .status)
    case $status in
      ready) echo "$id"; return ;;
      failed|cancelled) echo "model $name: $status: $(curl -s "$BASE/v1/models/$id")" >&2; exit 1 ;;
    esac
    sleep 0.5
  done
  echo "model $name not ready after 10 minutes" >&2
  exit 1
}
