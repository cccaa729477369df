#!/usr/bin/env bash
# The OpenAPI document as client generators see it: validates `openapi/openapi.json` with
# openapi-spec-validator, generates a Python client from the running debug server's
# `/openapi.json` with openapi-python-client (both from PyPI, in a venv), and drives the README's
# walkthrough through that client (scripts/client/walkthrough.py), checking every answer against
# the same request sent as plain HTTP. Nothing generated is kept.
#
# Usage: scripts/client.sh
# Environment: MTGP_BIN (default: the debug build, built if missing), CLIENT_VENV (default
# $TMPDIR/mtgp-client-venv), OPENAPI_PYTHON_CLIENT_VERSION (pip spec, default "==0.29.*").
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
VENV=${CLIENT_VENV:-${TMPDIR:-/tmp}/mtgp-client-venv}
GENERATOR_VERSION=${OPENAPI_PYTHON_CLIENT_VERSION:-==0.29.*}

if [[ -z "${MTGP_BIN:-}" ]]; then
  MTGP_BIN="${CARGO_TARGET_DIR:-$ROOT/target}/debug/mtgp"
  [[ -x "$MTGP_BIN" ]] || (cd "$ROOT" && cargo build --bin mtgp)
fi

if [[ ! -x "$VENV/bin/openapi-python-client" || ! -x "$VENV/bin/openapi-spec-validator" ]]; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install --quiet openapi-spec-validator "openapi-python-client$GENERATOR_VERSION"
fi

"$VENV/bin/openapi-spec-validator" "$ROOT/openapi/openapi.json"

PORT=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
# shellcheck source=lib/server.sh
source "$ROOT/scripts/lib/server.sh"
start_server

"$VENV/bin/openapi-python-client" generate --url "$BASE/openapi.json" --meta none \
  --output-path "$TMP/generated/mtgp_client" >"$TMP/generate.log" 2>&1 \
  || { cat "$TMP/generate.log" >&2; exit 1; }
# What the generator skipped (it says so in warnings): the SVG plots and the `text/csv` upload.
grep -i -E "warning|skip" "$TMP/generate.log" | sed 's/^/generator: /' || true

"$MTGP_BIN" simulate --preset small --out "$TMP/small.csv"
status=0
PYTHONPATH="$TMP/generated" "$VENV/bin/python" "$ROOT/scripts/client/walkthrough.py" "$BASE" "$TMP/small.csv" \
  || status=$?
if [[ $status -ne 0 ]]; then
  echo "--- server log (last 50 lines)" >&2
  tail -n 50 "$TMP/server.log" >&2
fi
exit "$status"
