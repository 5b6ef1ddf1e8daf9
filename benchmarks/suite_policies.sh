#!/usr/bin/env bash
# One model per policy for a multi-task suite, state observations (each sample conditioned on its
# task's instruction where the policy takes language), 50 expert demonstrations per task (seeds
# 0, 1, ...), CPU preset with the paper's LIBERO chunking (T = 20 actions, N = 10 basis
# functions), then EPISODES evaluation episodes per task (seeds EVAL_SEED ...: on LIBERO 1000-1049
# are the fixed init states) executing whole chunks, and the table (benchmarks/suite_table.py).
# JOBS lanes of one thread each run side by side (default 2: the 2 cores).
#   [SUITE=metaworld-mt10] [SEED=S] [EPISODES=10] [EVAL_SEED=1000] [JOBS=2] [BEAST_ACT_EXTRA=...] \
#     bash benchmarks/suite_policies.sh [STEPS] [OUT] [POLICY ...]
# SUITE: metaworld-mt10 (default), libero/libero_object, libero/libero_spatial, ...
# POLICY: beast-d (parallel decoding), beast-d-ar (autoregressive), beast-act, act, beast-flow,
# flow (default: all six). BEAST_ACT_EXTRA: overrides for BEAST-ACT only (metaworld_mt10.sh's
# published rows used policy.tail_weight=1.0).
set -euo pipefail
STEPS=${1:-3000}
SUITE=${SUITE:-metaworld-mt10}
name=$(.venv/bin/python -c "from beast.envs.benchmark import canonical_name; print(canonical_name('$SUITE').replace('/', '_'))")
OUT=${2:-outputs/$name}
shift $(( $# < 2 ? $# : 2 ))
LANES=("$@")
[ $# -gt 0 ] || LANES=(beast-d beast-act beast-d-ar act beast-flow flow)
export BEAST=${BEAST:-.venv/bin/beast} SEED=${SEED:-0} STEPS OUT SUITE DATA=${DATA:-data/$name.h5}
export EPISODES=${EPISODES:-10} EVAL_SEED=${EVAL_SEED:-1000} BEAST_ACT_EXTRA=${BEAST_ACT_EXTRA:-}
mkdir -p "$OUT"
[ -f "$DATA" ] || "$BEAST" record-demos --task "$SUITE" --episodes 50 --obs state --out "$DATA"
lane() {  # run name
  local name=$1 policy=$1 extra="" run="$OUT/$1"
  case $name in
    beast-d-ar) policy=beast-d extra="policy.decoding=autoregressive" ;;
    beast-act) extra="$BEAST_ACT_EXTRA" ;;
  esac
  case $policy in
    act | flow) chunking="policy.chunk_size=20" ;;
    *) chunking="policy.chunk_size=20 policy.tokenizer.num_basis=10" ;;
  esac
  if [ -f "$run/config.json" ]; then  # an interrupted (or finished) run: continue it
    "$BEAST" train --policy "$policy" --data "$DATA" --out "$run" --resume --steps "$STEPS" > "$run.train.log" 2>&1
  else
    # shellcheck disable=SC2086  # the overrides are separate words
    "$BEAST" train --policy "$policy" --data "$DATA" --out "$run" --preset cpu --steps "$STEPS" \
      train.num_threads=1 train.seed="$SEED" $chunking $extra > "$run.train.log" 2>&1
  fi
  OMP_NUM_THREADS=1 "$BEAST" eval --checkpoint "$run" --task "$SUITE" --episodes "$EPISODES" --seed "$EVAL_SEED" \
    --out "$run/eval" --overwrite > "$run.eval.log" 2>&1
}
export -f lane
printf '%s\n' "${LANES[@]}" | xargs -P "${JOBS:-2}" -I{} bash -c 'lane {}'
.venv/bin/python benchmarks/suite_table.py "$OUT"  # with several seeds: suite_table.py OUT OUT_seed1 ...
