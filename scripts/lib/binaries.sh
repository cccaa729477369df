# Shared by scripts/loadtest.sh and callgrind.sh (sourced, not run): mtgp's release binary and the
# bare server's (`examples/bare_predict.rs`), built unless MTGP_BIN and BARE_BIN both name prebuilt
# ones (`CARGO_TARGET_DIR` is honoured), and a temporary directory. Expects ROOT and PORT; sets
# MTGP_BIN, BARE_BIN, BASE, BARE_BASE (the bare server's, on PORT + 1) and TMP. The servers whose
# pids are added to PIDS are stopped on exit, and TMP removed.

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
