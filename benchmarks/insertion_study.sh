#!/usr/bin/env bash
# ALOHA Insertion, state setting, CPU preset: the whole-chunk gap between BEAST-ACT and ACT.
# Each ROW is trained with every training seed of SEEDS and evaluated on EPISODES episodes from
# EVAL_SEED on (20000-20099 by default: neither the demonstrations, seeds 0-~60, nor the
# earlier tables, 1000-1099, used them) under each protocol of PROTOCOLS:
#   whole (execute 100-action chunks open loop), replan50 (replan every 50 actions),
#   c1 / replan50_c1 (the same with the first velocity matched, BEAST policies only).
# Runs one after the other, one thread each (run two invocations side by side on 2 cores).
#   [SEEDS="0 1 2"] [STEPS=3000] [PROTOCOLS="whole replan50"] bash benchmarks/insertion_study.sh ROW [ROW ...]
# ROW: act, beast-act (N = 15, uniform loss weight: the paper's BEAST-ACT), nK (N = K, e.g. n5
# n10 n20 n25 n30), degree3, cp (loss on the control points), both (both losses), std (loss in
# ACT's mean/std units), tail2 (weight rising linearly to 2 at the chunk's end: BEAST-ACT's
# default since this study), long (6000 steps), novae (no CVAE: no latent, no KL term),
# kl30 (KL weight 30 instead of 10). Then:
#   .venv/bin/python benchmarks/insertion_study_table.py outputs/insertion_study
set -euo pipefail
BEAST=${BEAST:-.venv/bin/beast}
OUT=${OUT:-outputs/insertion_study}
SEEDS=${SEEDS:-0 1 2}
STEPS=${STEPS:-3000}
PROTOCOLS=${PROTOCOLS:-whole replan50}
EVAL_SEED=${EVAL_SEED:-20000}
EPISODES=${EPISODES:-100}
DATA=data/aloha_insertion.h5
mkdir -p "$OUT"
[ -f "$DATA" ] || "$BEAST" record-demos --task insertion --episodes 50 --out "$DATA"
row_args() {  # row -> policy, steps, overrides (every BEAST-ACT row but tail2 with the uniform weight)
  local u=policy.tail_weight=1.0
  case $1 in
    act) echo "act $STEPS" ;;
    beast-act) echo "beast-act $STEPS $u" ;;
    n[0-9]*) echo "beast-act $STEPS $u policy.tokenizer.num_basis=${1#n}" ;;
    degree3) echo "beast-act $STEPS $u policy.tokenizer.degree=3" ;;
    cp) echo "beast-act $STEPS $u policy.beast_loss=control_points" ;;
    both) echo "beast-act $STEPS $u policy.beast_loss=both" ;;
    std) echo "beast-act $STEPS $u policy.beast_loss_units=std" ;;
    tail2) echo "beast-act $STEPS policy.tail_weight=2.0" ;;
    long) echo "beast-act $((2 * STEPS)) $u" ;;
    novae) echo "beast-act $STEPS $u policy.use_vae=false" ;;
    kl30) echo "beast-act $STEPS $u policy.kl_weight=30" ;;
    *) echo "unknown row: $1" >&2; exit 2 ;;
  esac
}
for row in "$@"; do
  read -r policy steps overrides <<< "$(row_args "$row")"
  for seed in $SEEDS; do
    run="$OUT/${row}_s$seed"
    if [ -f "$run/config.json" ]; then  # an interrupted (or finished) run: continue it
      "$BEAST" train --policy "$policy" --data "$DATA" --out "$run" --resume --steps "$steps" > "$run.train.log" 2>&1
    else
      # shellcheck disable=SC2086  # the overrides are separate words
      "$BEAST" train --policy "$policy" --data "$DATA" --out "$run" --preset cpu --steps "$steps" \
        train.num_threads=1 train.seed="$seed" $overrides > "$run.train.log" 2>&1
    fi
    for protocol in $PROTOCOLS; do
      case $protocol in
        whole) options=() ;;
        replan50) options=(--replan-every 50) ;;
        c1) options=(--match-velocity) ;;
        replan50_c1) options=(--replan-every 50 --match-velocity) ;;
        *) echo "unknown protocol: $protocol" >&2; exit 2 ;;
      esac
      [ "$policy" = act ] && [[ $protocol == *c1 ]] && continue
      [ -f "$run/eval_$protocol/eval.json" ] && continue
      OMP_NUM_THREADS=1 "$BEAST" eval --checkpoint "$run" --task insertion --episodes "$EPISODES" \
        --seed "$EVAL_SEED" --out "$run/eval_$protocol" --overwrite "${options[@]}" > "$run.eval_$protocol.log" 2>&1
    done
  done
done
