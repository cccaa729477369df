#!/usr/bin/env bash
# mtgp against GPy on the same rows, in one run: GPy's ICM (GPy.util.multioutput.ICM, RBF ARD,
# rank 2, per-output noise, L-BFGS-B restarts) and mtgp's `free_form` `cholesky` rank 2
# marginal-likelihood model with per-task noise and `normalize: false`, trained through
# `POST /v1/models`; c4 from the simulator's presets: `small` (p1, n = 306) with 3 restarts and
# `big` (p1..p3, n = 1296) with 1 start. Prints both times (mtgp: POST to `ready`), their ratio and
# both log marginal likelihoods.
#
# Usage: scripts/peers.sh   (builds release; installs GPy from PyPI into a venv at $PEERS_VENV,
# default .peers-venv)
# Environment: PORT (18090), MTGP_BIN (a prebuilt binary), PEERS_VENV, CASES ("small big").
set -euo pipefail

PORT=${PORT:-18090}
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
VENV=${PEERS_VENV:-$ROOT/.peers-venv}
CASES=${CASES:-small big}
# shellcheck source=scripts/lib/server.sh
source "$ROOT/scripts/lib/server.sh"

if [[ ! -x "$VENV/bin/python" ]] || ! "$VENV/bin/python" -c 'import GPy' 2>/dev/null; then
  echo "installing GPy into $VENV ..." >&2
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install -q GPy
fi

start_server
printf '%-6s %5s %8s | %10s %12s | %10s %12s | %6s\n' case n restarts "mtgp s" "mtgp log p" "GPy s" "GPy log p" ratio
for case in $CASES; do
  case $case in
    small) inputs='["p1"]'; restarts=3 ;;
    big) inputs='["p1","p2","p3"]'; restarts=1 ;;
    *) echo "unknown case $case" >&2; exit 2 ;;
  esac
  make_dataset "$case" "$case"
  read -r seconds id < <(train "{\"dataset\":\"$case\",\"inputs\":$inputs,\"outputs\":[\"c4\"],
    \"task_similarity\":{\"type\":\"free_form\",\"parametrization\":\"cholesky\",\"rank\":2},
    \"noise\":\"per_task\",\"objective\":{\"type\":\"marginal_likelihood\"},
    \"restarts\":$restarts,\"seed\":0,\"normalize\":false}")
  report=$(curl -sf "$BASE/v1/models/$id")
  n=$(jq -r '.training.outputs.c4.n' <<<"$report")
  mtgp_lml=$(jq -r '.training.outputs.c4.log_marginal_likelihood' <<<"$report")
  read -r gpy_seconds gpy_lml < <("$VENV/bin/python" - "$TMP/$case.csv" "$inputs" "$restarts" <<'PY'
import json, sys, time, warnings
import numpy as np
import GPy

warnings.filterwarnings("ignore")
path, inputs, restarts = sys.argv[1], json.loads(sys.argv[2]), int(sys.argv[3])
rows = [line.rstrip("\n").split(",") for line in open(path)]
header, rows = rows[0], rows[1:]
col = {name: i for i, name in enumerate(header)}
tasks = sorted({r[0] for r in rows}, key=lambda t: [r[0] for r in rows].index(t))
xs = [np.array([[float(r[col[c]]) for c in inputs] for r in rows if r[0] == t]) for t in tasks]
ys = [np.array([[float(r[col["c4"]])] for r in rows if r[0] == t]) for t in tasks]
np.random.seed(0)
kernel = GPy.util.multioutput.ICM(input_dim=len(inputs), num_outputs=len(tasks),
                                  kernel=GPy.kern.RBF(len(inputs), ARD=True), W_rank=2)
started = time.perf_counter()
model = GPy.models.GPCoregionalizedRegression(xs, ys, kernel=kernel)
model.optimize_restarts(num_restarts=restarts, optimizer="lbfgsb", robust=True, verbose=False)
print(time.perf_counter() - started, float(model.log_likelihood()))
PY
)
  ratio=$(echo "scale=1; $gpy_seconds / $seconds" | bc)
  printf '%-6s %5s %8s | %10.2f %12.2f | %10.2f %12.2f | %5sx\n' "$case" "$n" "$restarts" \
    "$seconds" "$mtgp_lml" "$gpy_seconds" "$gpy_lml" "$ratio"
done
