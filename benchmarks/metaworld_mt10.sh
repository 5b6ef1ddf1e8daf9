#!/usr/bin/env bash
# Meta-World MT10, state observations: one model for the ten tasks per policy (each sample
# conditioned on its task's instruction where the policy takes language), 50 expert
# demonstrations per task (seeds 0, 1, ...), CPU preset with the paper's LIBERO chunking
# (T = 20 actions, N = 10 basis functions), then 10 evaluation episodes per task (seeds
# 1000-1009) executing whole chunks, and the table (benchmarks/metaworld_table.py).
# Two lanes of one thread each run side by side (2 cores).
#   [SEED=S] bash benchmarks/metaworld_mt10.sh [STEPS] [OUT] [POLICY ...]
# POLICY: beast-d (parallel decoding), beast-d-ar (autoregressive), beast-act, act, beast-flow,
# flow (default: all six).
set -euo pipefail
STEPS=${1:-3000}
OUT=${2:-outputs/metaworld_mt10}
shift $(( $# < 2 ? $# : 2 ))
LANES=("$@")
[ $# -gt 0 ] || LANES=(beast-d beast-act beast-d-ar act beast-flow flow)
export BEAST=${BEAST:-.venv/bin/beast} SEED=${SEED:-0} STEPS OUT DATA=data/metaworld_mt10.h5
mkdir -p "$OUT"
[ -f "$DATA" ] || "$BEAST" record-demos --suite metaworld-mt10 --episodes 50 --obs state --out "$DATA"
lane() {  # run name
  local name=$1 policy=$1 extra="" run="$OUT/$1"
  case $name in
    beast-d-ar) policy=beast-d extra="policy.decoding=autoregressive" ;;
    beast-act) extra="policy.tail_weight=1.0" ;;  # the uniform loss weight its published rows trained with
  esac
  case $policy in
    act | flow) chunking="policy.chunk_size=20" ;;
    *) chunking="policy.chunk_size=20 policy.num_basis=10" ;;
  esac
  if [ -f "$run/config.json" ]; then  # an interrupted (or finished) run: continue it
    "$BEAST" train --policy "$policy" --data "$DATA" --out "$run" --resume --steps "$STEPS" > "$run.train.log" 2>&1
  else
    # shellcheck disable=SC2086  # the overrides are separate words
    "$BEAST" train --policy "$policy" --data "$DATA" --out "$run" --preset cpu --steps "$STEPS" \
      train.num_threads=1 train.seed="$SEED" $chunking $extra > "$run.train.log" 2>&1
  fi
  OMP_NUM_THREADS=1 "$BEAST" eval --checkpoint "$run" --suite metaworld-mt10 --episodes 10 --out "$run/eval" \
    --overwrite > "$run.eval.log" 2>&1
}
export -f lane
printf '%s\n' "${LANES[@]}" | xargs -P 2 -I{} bash -c 'lane {}'
.venv/bin/python benchmarks/metaworld_table.py "$OUT"  # with several seeds: metaworld_table.py OUT OUT_seed1 ...
