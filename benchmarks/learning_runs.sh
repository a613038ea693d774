#!/usr/bin/env bash
# Reproduces the learning tables of docs/agents.md (its "claims" paragraphs): every (task, preset, level, seed)
# run, one after another, then prints the tables. Budgets per task (steps of training, heat-up included):
# cartpole, reach, stay, throw 100k (5-15 minutes each on 2 CPU cores); walk (the ant) 1M (DDPG on Gym's Ant
# needs about 1M steps: Fujimoto et al. 2018, TD3 paper, Fig. 1; several hours each here).
# Usage: benchmarks/learning_runs.sh [cartpole|reacher|stay|thrower|ant|all] [SEEDS...]
#        (default: all, seeds 0 1 2 3 4; stay, thrower and ant take seeds 0-2 of the list)
# PRESETS="paper modern" and FLEXES (default "0 4 8"; the ant "0 4") pick a subset, e.g. to split the runs
# over two shells. Runs resume where they stopped: rerun the same command after an interruption.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
WHAT=${1:-all}; shift || true
SEEDS=${*:-0 1 2 3 4}
LOGDIR=${LOGDIR:-logs/learning}
PRESETS=${PRESETS:-paper modern}
export MUJOCO_GL=${MUJOCO_GL:-disable}

run() {  # run NAME STEPS ARGS...
  local dir="$LOGDIR/$1" steps=$2; shift 2
  if [ -f "$dir/summary.json" ]; then return; fi
  local resume=(); [ -f "$dir/config.json" ] && resume=(--resume)
  nice "$PY" -m agents.train --no-progress --run-dir "$dir" "${resume[@]}" "$@" --steps "$steps"
}

flex_runs() {  # flex_runs DOMAIN TASK STEPS LEVELS PRESET SEED
  local flex
  for flex in $4; do
    run "$1-$2-flex$flex-angles-$5-s$6" "$3" --suite flexsuite --domain "$1" --task "$2" --flex "$flex" \
      --sensors angles --preset "$5" --seed "$6"
  done
}

wants() { [ "$WHAT" = "$1" ] || [ "$WHAT" = all ]; }

for seed in $SEEDS; do
  for preset in $PRESETS; do
    if wants cartpole && [ "$seed" -le 2 ]; then
      run "cartpole-balance-$preset-s$seed" 100000 --suite dm_control --domain cartpole --task balance \
        --preset "$preset" --seed "$seed"
    fi
    wants reacher && flex_runs flex_reacher reach 100000 "${FLEXES:-0 4 8}" "$preset" "$seed"
    [ "$seed" -le 2 ] || continue
    wants thrower && flex_runs flex_thrower throw 100000 "${FLEXES:-0 4 8}" "$preset" "$seed"
    wants stay && [ "$preset" = paper ] && flex_runs flex_reacher stay 100000 "${FLEXES:-0 8}" "$preset" "$seed"
    wants ant && flex_runs flex_ant walk 1000000 "${FLEXES:-0 4}" "$preset" "$seed"
  done
done
"$PY" -m benchmarks.learning_table "$LOGDIR" --claims
