#!/bin/bash
# Whole-step latency of an older checkout against this tree, alternated in one run on one core.
#
#   git worktree add /tmp/old 4f49fa5 --detach
#   OLD=/tmp/old OUT=/tmp/vs bash benchmarks/sweeps/vs_commit.sh
#
# Each checkout runs its own benchmarks/plan_latency.py (same arguments: SEEDS seeds of
# SCENARIOS, sqp-qpoases, lidar noise 0.02 m, pinned to CORE) with its own code on
# PYTHONPATH and the same interpreter (PYTHON); OLD's `sh-mpc`, then this tree's `sh-mpc`
# (tracking) and `sh-mpc-static`, REPS times. Results: OUT/{old,new}_PLANNER_repK.{json,log}.
set -euo pipefail
: "${OLD:?a checkout of the older commit}" "${OUT:?output folder}"
NEW=${NEW:-$(cd "$(dirname "$0")/../.." && pwd)}
PYTHON=${PYTHON:-$NEW/.venv/bin/python}
CORE=${CORE:-1}
SEEDS=${SEEDS:-10}
REPS=${REPS:-2}
SCENARIOS=${SCENARIOS:-NarrowGap Clutter Forest}
mkdir -p "$OUT"
run() { # label checkout planner rep
  (cd "$2" && PYTHONPATH="$2" OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 taskset -c "$CORE" \
    "$PYTHON" benchmarks/plan_latency.py --scenarios $SCENARIOS --seeds "$SEEDS" \
    --solvers sqp-qpoases --core "$CORE" --planner "$3" --out "$OUT/$1_$3_rep$4.json" \
    > "$OUT/$1_$3_rep$4.log" 2>&1)
}
for rep in $(seq 1 "$REPS"); do
  run old "$OLD" sh-mpc "$rep"
  run new "$NEW" sh-mpc "$rep"
  run new "$NEW" sh-mpc-static "$rep"
done
