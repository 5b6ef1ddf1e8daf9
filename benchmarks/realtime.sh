#!/usr/bin/env bash
# Real-time chunking on ALOHA (state observations, CPU preset, 3000 steps): success and smoothness against the
# inference delay D for every strategy that applies to a policy (docs/results/realtime.md).
#   [SEEDS="0 1"] [DELAYS="0 2 5 10 20"] [EPISODES=50] [EVAL_SEED=50000] [REPLAN=50] \
#     bash benchmarks/realtime.sh TASK POLICY [POLICY ...]      # TASK: insertion or transfer_cube
# POLICY: a registered policy, beast-act-uniform (BEAST-ACT with the paper's uniform loss weight, tail_weight=1.0) or
# beast-act-delay (BEAST-ACT trained for inference delays up to 20 steps, policy.max_delay=20: it reads the committed actions).
# Trains RUNS/TASK_POLICY_sSEED when it is missing (beast train ... train.seed=SEED, one thread; an interrupted run
# resumes), then evaluates it with `beast eval --inference-delay D --strategy S --replan-every REPLAN` on
# EPISODES episodes from EVAL_SEED (50000-50049 by default: no table, no demonstration, no earlier study used them)
# into OUT/TASK_POLICY_sSEED/dD_S. Strategies: naive and ensemble for every policy, beast for BEAST policies, rtc for
# flow and beast-flow (at D = 0 the committed prefix is empty: rtc is naive there and is not run); ensemble only at the
# delays of ENSEMBLE_DELAYS ("0 10" by default: it costs a run per point and needs overlapping chunks). HEADLINE=1 also runs
# D = 0 whole chunks and every 50 on 100 episodes (the Insertion headline). Existing results are kept. Then:
#   .venv/bin/python benchmarks/realtime_table.py OUT
set -euo pipefail
BEAST=${BEAST:-.venv/bin/beast}
RUNS=${RUNS:-outputs/realtime/runs}
OUT=${OUT:-outputs/realtime/eval}
SEEDS=${SEEDS:-0 1}
DELAYS=${DELAYS-0 2 5 10 20}  # DELAYS="" with HEADLINE=1: the headline only
EPISODES=${EPISODES:-50}
EVAL_SEED=${EVAL_SEED:-50000}
REPLAN=${REPLAN:-50}
HEADLINE=${HEADLINE:-0}
ENSEMBLE_DELAYS=${ENSEMBLE_DELAYS-0 10}
task=$1; shift
DATA=data/aloha_$task.h5
[ -f "$DATA" ] || "$BEAST" record-demos --task "$task" --episodes 50 --out "$DATA"
mkdir -p "$RUNS" "$OUT"
evaluate() {  # run name label options...
  local run=$1 name=$2 label=$3; shift 3
  [ -f "$OUT/$name/$label/eval.json" ] && return 0
  mkdir -p "$OUT/$name"
  OMP_NUM_THREADS=1 "$BEAST" eval --checkpoint "$run" --task "aloha/$task" --out "$OUT/$name/$label" --overwrite "$@" \
    > "$OUT/$name/$label.log" 2>&1 || { echo "failed: $name $label (see $OUT/$name/$label.log)"; return 0; }
  echo "$(date +%T) $name $label: $(tail -1 "$OUT/$name/$label.log" | cut -c1-80)"
}
for policy in "$@"; do
  strategies="naive ensemble"
  case $policy in beast-*) strategies="$strategies beast" ;; esac
  case $policy in flow|beast-flow) strategies="$strategies rtc" ;; esac
  train_as=$policy extra=()
  [ "$policy" = beast-act-uniform ] && train_as=beast-act extra=(policy.tail_weight=1.0)
  [ "$policy" = beast-act-delay ] && train_as=beast-act extra=(policy.max_delay=20)
  for seed in $SEEDS; do
    name=${task}_${policy}_s$seed
    run=$RUNS/$name
    if [ ! -d "$run/checkpoints/step_0003000" ]; then  # not trained (or interrupted)
      if [ -f "$run/config.json" ]; then
        "$BEAST" train --policy "$train_as" --data "$DATA" --out "$run" --resume --steps 3000 > "$run.train.log" 2>&1
      else
        "$BEAST" train --policy "$train_as" --data "$DATA" --out "$run" --preset cpu --steps 3000 \
          train.num_threads=1 train.seed="$seed" "${extra[@]}" > "$run.train.log" 2>&1
      fi
    fi
    if [ "$HEADLINE" = 1 ]; then
      evaluate "$run" "$name" whole --episodes 100 --seed "$EVAL_SEED"
      evaluate "$run" "$name" every50 --episodes 100 --seed "$EVAL_SEED" --replan-every 50
    fi
    for d in $DELAYS; do
      for s in $strategies; do
        [ "$d" = 0 ] && [ "$s" = rtc ] && continue
        [ "$s" = ensemble ] && [[ " $ENSEMBLE_DELAYS " != *" $d "* ]] && continue
        evaluate "$run" "$name" "d${d}_$s" --episodes "$EPISODES" --seed "$EVAL_SEED" --replan-every "$REPLAN" \
          --inference-delay "$d" --strategy "$s"
      done
    done
  done
done
