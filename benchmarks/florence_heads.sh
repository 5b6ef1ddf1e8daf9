#!/usr/bin/env bash
# The paper's tokenizer comparison (Figure 5) on BEAST-F's backbone, reduced to this CPU: the tiny
# Florence-2 of the cpu preset trained from scratch with four action heads on ALOHA TransferCube
# (top camera 120x160, resized to 96x128), with the paper's LIBERO chunking (T = 20, N = 10); then
# greedy chunk errors and latency on 10 fresh demonstrations (benchmarks/token_heads.py).
#   [LR=1e-3] bash benchmarks/florence_heads.sh [STEPS] [OUT] [VARIANT...]
# VARIANT: beast-pd beast-ar binning-ar fast-ar (default: all, one after another); evaluated when all are trained.
set -euo pipefail
STEPS=${1:-2400}
LR=${LR:-1e-3}
OUT=${2:-outputs/florence_heads_lr$LR}
shift $(( $# > 2 ? 2 : $# ))
VARIANTS=("$@")
[ ${#VARIANTS[@]} -gt 0 ] || VARIANTS=(beast-pd beast-ar binning-ar fast-ar)
BEAST=${BEAST:-.venv/bin/beast}
DATA=data/aloha_transfer_cube_pixels.h5
mkdir -p "$OUT"
[ -f "$DATA" ] || "$BEAST" record-demos --task transfer_cube --episodes 50 --obs pixels --image-size 120x160 --out "$DATA"
declare -A HEAD=(
  [beast-pd]=""
  [beast-ar]="policy.decoding=autoregressive"
  [binning-ar]="policy.action_tokens=binning policy.decoding=autoregressive"
  [fast-ar]="policy.action_tokens=fast policy.decoding=autoregressive"
)
for v in "${VARIANTS[@]}"; do
  [ -f "$OUT/$v/config.json" ] && continue
  # shellcheck disable=SC2086  # the head's overrides are separate words
  "$BEAST" train --policy beast-f --data "$DATA" --out "$OUT/$v" --preset cpu --steps "$STEPS" train.num_threads=1 \
    train.lr="$LR" train.lr_backbone="$LR" policy.chunk_size=20 policy.tokenizer.num_basis=10 policy.max_prompt_tokens=77 ${HEAD[$v]} \
    'policy.instruction="pick up the cube and hand it to the other arm"' > "$OUT/$v.train.log" 2>&1
done
# Evaluated once all four are trained (two lanes may train them side by side).
RUNS=()
for v in beast-pd beast-ar binning-ar fast-ar; do
  [ -f "$OUT/$v/checkpoints/step_$(printf %07d "$STEPS")/model.safetensors" ] || { echo "$v: not trained yet"; exit 0; }
  RUNS+=("$OUT/$v")
done
OMP_NUM_THREADS=1 .venv/bin/python benchmarks/token_heads.py "$OUT/token_heads.json" "${RUNS[@]}"
