#!/usr/bin/env bash
# Meta-World MT50 from pixels: one BEAST-D model for the 50 tasks, each sample conditioned on its
# task's instruction, trained on 50 expert demonstrations per task (seeds 0, 1, ...) recorded from
# the corner2 camera at IMAGE (64x64 by default) plus the 4-D state, CPU preset with the paper's
# LIBERO chunking (T = 20 actions, N = 10 basis functions), then 10 evaluation episodes per task
# (seeds 1000-1009) executing whole chunks. One thread (the other core can run something else).
#   [SEED=S] [IMAGE=HxW] bash benchmarks/metaworld_mt50_pixels.sh [STEPS] [OUT] [POLICY]
# POLICY: beast-d (parallel decoding, default) or beast-d-ar (autoregressive).
set -euo pipefail
STEPS=${1:-3000}
OUT=${2:-outputs/metaworld_mt50_pixels}
NAME=${3:-beast-d}
BEAST=${BEAST:-.venv/bin/beast}
SEED=${SEED:-0}
IMAGE=${IMAGE:-64x64}
DATA=data/metaworld_mt50_pixels$IMAGE.h5
export OMP_NUM_THREADS=1 LP_NUM_THREADS=1  # one core, the renderer included
mkdir -p "$OUT"
[ -f "$DATA" ] || "$BEAST" record-demos --suite metaworld-mt50 --episodes 50 --obs pixels --image-size "$IMAGE" \
  --out "$DATA" > "$OUT/record.log" 2>&1
extra=""
[ "$NAME" = beast-d-ar ] && extra="policy.decoding=autoregressive"
run="$OUT/$NAME"
if [ -f "$run/config.json" ]; then  # an interrupted (or finished) run: continue it
  "$BEAST" train --policy beast-d --data "$DATA" --out "$run" --resume --steps "$STEPS" > "$run.train.log" 2>&1
else
  # shellcheck disable=SC2086  # the overrides are separate words
  "$BEAST" train --policy beast-d --data "$DATA" --out "$run" --preset cpu --steps "$STEPS" train.num_threads=1 \
    train.seed="$SEED" policy.obs=pixels 'policy.cameras=["corner2"]' policy.chunk_size=20 policy.tokenizer.num_basis=10 \
    $extra > "$run.train.log" 2>&1
fi
"$BEAST" eval --checkpoint "$run" --suite metaworld-mt50 --episodes 10 --out "$run/eval" --overwrite > "$run.eval.log" 2>&1
.venv/bin/python benchmarks/suite_table.py "$OUT"
