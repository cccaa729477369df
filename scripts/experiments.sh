#!/usr/bin/env bash
# Regenerates the experiment record of docs/experiments.md: runs the thesis protocol with
# `mtgp experiment` for the `small` and `big` presets, forward and inverse, R = 10 draws per cell,
# into docs/figures/<preset>-<direction>/ (results.csv, results.md, the SVG figures), then replaces
# the tables of docs/experiments.md (between its `tables:begin` and `tables:end` markers) with the
# four runs' results.md; then the collection study (`mtgp collection`) on each preset with 5 and 1
# previously seen tasks into docs/figures/<preset>-collection[-prev1]/, and the sharing study
# (`mtgp sharing`) into docs/figures/<preset>-sharing/.
#
# Optimizer budget per fit: `small` 3 restarts × at most 200 L-BFGS iterations, `big` 1 start × at
# most 50 (docs/experiments.md says why). A stopped run carries on where it stopped (`--resume`):
# re-run the script. On two idle cores the whole record takes under two hours.
#
# Usage: scripts/experiments.sh
# Environment: MTGP_BIN (a prebuilt binary: skips the release build), THREADS (default all cores).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
OUT="$ROOT/docs/figures"
DOC="$ROOT/docs/experiments.md"

if [[ -z "${MTGP_BIN:-}" ]]; then
  (cd "$ROOT" && cargo build --release --bin mtgp)
  MTGP_BIN="${CARGO_TARGET_DIR:-$ROOT/target}/release/mtgp"
fi

RUNS=("small forward 3 200" "small inverse 3 200" "big forward 1 50" "big inverse 1 50")

for spec in "${RUNS[@]}"; do
  read -r preset direction restarts iterations <<<"$spec"
  echo "$preset $direction: $restarts restarts × $iterations iterations per fit ..." >&2
  "$MTGP_BIN" experiment --preset "$preset" --direction "$direction" --repeats 10 --seed 0 \
    --restarts "$restarts" --max-iterations "$iterations" ${THREADS:+--threads "$THREADS"} \
    --resume --out "$OUT/$preset-$direction"
done

# Which rows of a new load to measure (docs/experiments.md): seconds each.
for preset in small big trajectory; do
  "$MTGP_BIN" collection --preset "$preset" --out "$OUT/$preset-collection"
  "$MTGP_BIN" collection --preset "$preset" --prev 1 --out "$OUT/$preset-collection-prev1"
done

# The six cables with their own task features and with shared ones (docs/experiments.md): 8 s,
# 1.5 min and 9 min.
for preset in small big trajectory; do
  "$MTGP_BIN" sharing --preset "$preset" --out "$OUT/$preset-sharing"
done

# Each run's results.md under a heading of its own, its headings two levels down.
TABLES=$(mktemp)
trap 'rm -f "$TABLES"' EXIT
for spec in "${RUNS[@]}"; do
  read -r preset direction _ <<<"$spec"
  printf '### `%s-%s`\n\n' "$preset" "$direction"
  sed -e '1d' -e 's/^## /#### /' "$OUT/$preset-$direction/results.md"
  echo
done >"$TABLES"

grep -q '^<!-- tables:begin -->$' "$DOC" && grep -q '^<!-- tables:end -->$' "$DOC" || {
  echo "$DOC has no tables:begin / tables:end markers" >&2
  exit 1
}
awk -v tables="$TABLES" '
  /^<!-- tables:begin -->$/ { print; while ((getline line < tables) > 0) print line; skip = 1; next }
  /^<!-- tables:end -->$/ { skip = 0 }
  !skip { print }
' "$DOC" >"$DOC.new"
mv "$DOC.new" "$DOC"
echo "updated $DOC and $OUT/" >&2
