#!/usr/bin/env bash
# ACT vs BEAST-ACT on ALOHA sim, state setting, CPU preset: train both policies on both tasks
# with the same budget and seed, evaluate each on 100 episodes (seeds 1000-1099, disjoint from
# the demonstration seeds), then write the table. Two lanes of one thread each on 2 cores.
#   bash benchmarks/aloha_policies.sh [STEPS] [OUT]
set -euo pipefail
STEPS=${1:-3000}
OUT=${2:-outputs/aloha_policies}
BEAST=${BEAST:-.venv/bin/beast}
mkdir -p "$OUT"
for task in transfer_cube insertion; do
  [ -f "data/aloha_${task}.h5" ] || "$BEAST" record-demos --task "$task" --episodes 50 --out "data/aloha_${task}.h5"
done
lane() {  # policy
  for task in transfer_cube insertion; do
    run="$OUT/$1_$task"
    if [ -f "$run/config.json" ]; then  # an interrupted (or finished) run: continue it
      "$BEAST" train --policy "$1" --data "data/aloha_${task}.h5" --out "$run" --resume --steps "$STEPS" > "$run.train.log" 2>&1
    else
      "$BEAST" train --policy "$1" --data "data/aloha_${task}.h5" --out "$run" --preset cpu --steps "$STEPS" \
        train.num_threads=1 > "$run.train.log" 2>&1
    fi
    OMP_NUM_THREADS=1 "$BEAST" eval --checkpoint "$run" --task "$task" --episodes 100 --out "$run/eval" --video 2 \
      > "$run.eval.log" 2>&1
  done
}
lane beast-act & lane act & wait
OMP_NUM_THREADS=1 "$BEAST" eval --checkpoint "$OUT/act_transfer_cube" --task transfer_cube --episodes 100 \
  --temporal-ensemble 0.01 --workers 2 --out "$OUT/act_transfer_cube/eval_te" > "$OUT/act_transfer_cube.eval_te.log" 2>&1
.venv/bin/python benchmarks/aloha_table.py "$OUT"
