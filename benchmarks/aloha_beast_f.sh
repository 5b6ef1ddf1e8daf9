#!/usr/bin/env bash
# BEAST-F (tiny random Florence-2 trained from scratch, CPU preset) on ALOHA TransferCube with the
# top camera at 120x160 (resized to 96x128 for DaViT): train, then evaluate on the same 100
# episodes as the other policies (seeds 1000-1099), whole chunks and a new prediction every 50.
#   [LR=1e-3] bash benchmarks/aloha_beast_f.sh [STEPS] [OUT]      (the README's T = 100 run: LR=3e-4, 2000 steps)
set -euo pipefail
STEPS=${1:-3000}
LR=${LR:-1e-3}
OUT=${2:-outputs/aloha_beast_f}
BEAST=${BEAST:-.venv/bin/beast}
DATA=data/aloha_transfer_cube_pixels.h5
RUN="$OUT/beast-f_transfer_cube"
mkdir -p "$OUT"
[ -f "$DATA" ] || "$BEAST" record-demos --task transfer_cube --episodes 50 --obs pixels --image-size 120x160 --out "$DATA"
if [ -f "$RUN/config.json" ]; then
  "$BEAST" train --policy beast-f --data "$DATA" --out "$RUN" --resume --steps "$STEPS" > "$RUN.train.log" 2>&1
else
  "$BEAST" train --policy beast-f --data "$DATA" --out "$RUN" --preset cpu --steps "$STEPS" train.num_threads=1 \
    train.lr="$LR" train.lr_backbone="$LR" policy.max_prompt_tokens=77 \
    'policy.instruction="pick up the cube and hand it to the other arm"' > "$RUN.train.log" 2>&1
fi
for replan in 100 50; do
  OMP_NUM_THREADS=1 "$BEAST" eval --checkpoint "$RUN" --task transfer_cube --episodes 100 --replan-every "$replan" \
    --out "$RUN/eval_replan$replan" --video 1 > "$RUN.eval_replan$replan.log" 2>&1
done
