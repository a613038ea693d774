#!/usr/bin/env bash
# Reproduces the learning tables of docs/agents.md (its "claims" paragraphs): every (task, preset, level, seed)
# run, one after another, then prints the tables. Budgets per task (steps of training, heat-up included):
# cartpole, reach, throw 100k (5-15 minutes each on 2 CPU cores); stay 300k (paper preset, levels 0 and 8, the
# first seed of the list: one multi-seed run of 2 members); walk (the ant), modern preset, levels 0 and 4, seeds
# 0-2, one multi-seed run of 3 members per level: 300k steps at level 0, 500k at level 4 (level 4 learns later;
# hours on 2 cores: resume by rerunning the command).
# Usage: benchmarks/learning_runs.sh [cartpole|reacher|stay|thrower|ant|all] [SEEDS...]
#        (default: all, seeds 0 1 2 3 4; thrower takes seeds 0-2 of the list)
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

multi() {  # multi NAME STEPS ARGS...: a multi-seed run (flexsuite-train --seeds/--flex), resumed if started
  local dir="$LOGDIR/$1" steps=$2; shift 2
  local resume=()
  if [ -f "$dir/multiseed.json" ]; then
    resume=(--resume)
    # every member finished: nothing to do
    [ "$(find "$dir" -name config.json | wc -l)" = "$(find "$dir" -name summary.json | wc -l)" ] && return
  fi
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
  done
done
first=${SEEDS%% *}
if wants stay; then
  multi flex_reacher-stay-angles-paper 300000 --domain flex_reacher --task stay --flex 0,8 --sensors angles \
    --preset paper --seeds "$first"
fi
if wants ant; then
  for flex in ${FLEXES:-0 4}; do
    steps=500000; [ "$flex" = 0 ] && steps=300000  # level 0 learns within 200k steps; level 4 later
    multi "flex_ant-walk-flex$flex-angles-modern" "$steps" --domain flex_ant --task walk --flex "$flex" \
      --sensors angles --preset modern --seeds 0-2
  done
fi
"$PY" -m benchmarks.learning_table "$LOGDIR" --claims
