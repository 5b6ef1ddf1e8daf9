#!/usr/bin/env bash
# Policies on ALOHA sim, state setting, CPU preset: train each on both tasks with the same
# budget and seed, evaluate each on 100 episodes (seeds 1000-1099, disjoint from the
# demonstration seeds) under the same execution protocols, then write the table.
# One lane of one thread per policy, run side by side (2 cores: two policies at a time).
#   [SEED=S] bash benchmarks/aloha_policies.sh [STEPS] [OUT] [POLICY ...]
# POLICY: act, beast-act (default: both), beast-d, beast-d-ar, binning-ar, flow, beast-flow. SEED: the training
# seed (default 0); the evaluation seeds stay 1000-1099.
set -euo pipefail
STEPS=${1:-3000}
OUT=${2:-outputs/aloha_policies}
shift $(( $# < 2 ? $# : 2 ))
LANES=("$@")
[ $# -gt 0 ] || LANES=(act beast-act)
BEAST=${BEAST:-.venv/bin/beast}
SEED=${SEED:-0}
mkdir -p "$OUT"
for task in transfer_cube insertion; do
  [ -f "data/aloha_${task}.h5" ] || "$BEAST" record-demos --task "$task" --episodes 50 --out "data/aloha_${task}.h5"
done
evaluate() {  # policy task folder [eval options...]
  local run="$OUT/$1_$2" task=$2 folder=$3
  shift 3
  OMP_NUM_THREADS=1 "$BEAST" eval --checkpoint "$run" --task "$task" --episodes 100 --out "$run/$folder" "$@" \
    > "$run.$folder.log" 2>&1
}
train_args() {  # run name -> beast train --policy and overrides
  case $1 in
    beast-d-ar) echo "beast-d policy.decoding=autoregressive" ;;
    binning-ar) echo "beast-d policy.action_tokens=binning policy.decoding=autoregressive" ;;
    beast-act) echo "beast-act policy.tail_weight=1.0" ;;  # the uniform loss weight its published rows trained with
    *) echo "$1" ;;
  esac
}
lane() {  # run name
  read -r policy overrides <<< "$(train_args "$1")"
  for task in transfer_cube insertion; do
    run="$OUT/$1_$task"
    if [ -f "$run/config.json" ]; then  # an interrupted (or finished) run: continue it
      "$BEAST" train --policy "$policy" --data "data/aloha_${task}.h5" --out "$run" --resume --steps "$STEPS" \
        > "$run.train.log" 2>&1
    else
      # shellcheck disable=SC2086  # the overrides are separate words
      "$BEAST" train --policy "$policy" --data "data/aloha_${task}.h5" --out "$run" --preset cpu --steps "$STEPS" \
        train.num_threads=1 train.seed="$SEED" $overrides > "$run.train.log" 2>&1
    fi
    evaluate "$1" "$task" eval --video 2                      # execute whole chunks (100 actions)
    evaluate "$1" "$task" eval_replan50 --replan-every 50  # replan every 50 actions
    if [ "$1" = beast-act ] || [ "$1" = beast-d ] || [ "$1" = beast-flow ]; then  # C1 at replanning (beyond the paper)
      evaluate "$1" "$task" eval_c1 --match-velocity
      evaluate "$1" "$task" eval_replan50_c1 --replan-every 50 --match-velocity
    fi
  done
}
for name in "${LANES[@]}"; do lane "$name" & done
wait
if [[ " ${LANES[*]} " == *" act "* ]]; then
  for task in transfer_cube insertion; do  # ACT's temporal ensembling: a prediction every step
    evaluate act "$task" eval_te --temporal-ensemble-coeff 0.01 --workers 2
  done
fi
.venv/bin/python benchmarks/aloha_table.py "$OUT"
