#!/usr/bin/env bash
# Reproduces the learning table of docs/agents.md (its "claims" paragraph): every (task, preset, seed) run of
# 100k steps, one after another (each takes 5-15 minutes on 2 CPU cores), then prints the summaries.
# Usage: benchmarks/learning_runs.sh [cartpole|reacher|all] [SEEDS...]    (default: all, seeds 0 1 2 3 4)
# PRESETS="paper modern" and FLEXES="0 4 8" (the defaults) pick a subset, e.g. to split the runs over two shells.
# Runs resume where they stopped: rerun the same command after an interruption.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
WHAT=${1:-all}; shift || true
SEEDS=${*:-0 1 2 3 4}
LOGDIR=${LOGDIR:-logs/learning}
PRESETS=${PRESETS:-paper modern}
FLEXES=${FLEXES:-0 4 8}
export MUJOCO_GL=${MUJOCO_GL:-disable}

run() {  # run NAME ARGS...
  local dir="$LOGDIR/$1"; shift
  if [ -f "$dir/summary.json" ]; then return; fi
  local resume=(); [ -f "$dir/config.json" ] && resume=(--resume)
  nice "$PY" -m agents.train --no-progress --run-dir "$dir" "${resume[@]}" "$@" --steps 100000
}

for seed in $SEEDS; do
  for preset in $PRESETS; do
    if [ "$WHAT" = cartpole ] || [ "$WHAT" = all ]; then
      [ "$seed" -le 2 ] && run "cartpole-balance-$preset-s$seed" --suite dm_control --domain cartpole \
        --task balance --preset "$preset" --seed "$seed"
    fi
    if [ "$WHAT" = reacher ] || [ "$WHAT" = all ]; then
      for flex in $FLEXES; do
        run "flex_reacher-reach-flex$flex-angles-$preset-s$seed" --suite flexsuite --domain flex_reacher \
          --task reach --flex "$flex" --sensors angles --preset "$preset" --seed "$seed"
      done
    fi
  done
done
"$PY" -m benchmarks.learning_table "$LOGDIR"
