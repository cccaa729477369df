# Shared by scripts/loadtest.sh and callgrind.sh (sourced, not run): mtgp's release binary and the
# bare server's (`examples/bare_predict.rs`), built unless MTGP_BIN and BARE_BIN both name prebuilt
# ones (`CARGO_TARGET_DIR` is honoured), a temporary directory, and `make_model`, the models they
# measure. Expects ROOT and PORT (and AUTH for the requests of `api.sh`); sets MTGP_BIN, BARE_BIN,
# BASE, BARE_BASE (the bare server's, on PORT + 1), TMP and JSON. The servers whose pids are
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

# shellcheck source=api.sh
source "$ROOT/scripts/lib/api.sh"
# Fixed hyperparameters (`optimize: false`): the cost of a prediction does not depend on their values.
FEATURES='{"0g":[0.0,0.3],"78g":[0.13,0.3],"200g":[0.33,0.3],"300g":[0.5,0.3],"430g":[0.72,0.3],"600g":[1.0,0.3]}'
hyper() { # lengthscales-json -> one output's hyperparameters
  echo "{\"signal_variance\":1e-3,\"lengthscales\":$1,\"noise_variance\":1e-5,\"task_features\":$FEATURES}"
}

# dataset name, preset, inputs, outputs -> model id (ready)
make_model() {
  local name=$1 preset=$2 inputs=$3 outputs=$4 lengths=$5
  make_dataset "$name" "$preset"
  local hp
  hp=$(jq -cn --argjson outs "$outputs" --argjson h "$(hyper "$lengths")" '[$outs[] | {(.): $h}] | add')
  local id
  id=$(post /v1/models "{\"dataset\":\"$name\",\"inputs\":$inputs,\"outputs\":$outputs,\"optimize\":false,\"hyperparameters\":$hp}" | jq -r .id)
  await_ready "$id" 0.5
  echo "$id"
}
