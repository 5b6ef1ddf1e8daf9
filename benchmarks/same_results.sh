#!/usr/bin/env bash
# Same results as an older commit: tiny runs trained by both codes (weights compared bit for bit), the old
# runs evaluated by both codes and the new runs by the new one (eval.json compared without timings), on
# ALOHA TransferCube with the naive, beast and ensemble strategies (delay 2, 10 actions per chunk).
# Usage: git worktree add /tmp/old d226d6d && OLD_SRC=/tmp/old/src bash benchmarks/same_results.sh
set -e
ROOT=$(cd "$(dirname "$0")/.." && pwd)
OLD_SRC=$(cd "${OLD_SRC:?set OLD_SRC to the src/ of the commit to compare with}" && pwd)
NEW_SRC=$ROOT/src
PY=${PY:-$ROOT/.venv/bin/python}
OUT=${OUT:-outputs/same_results}
mkdir -p "$OUT" && cd "$OUT" && rm -rf ./*
# demos with old code
PYTHONPATH=$OLD_SRC $PY -m beast.cli record-demos --task aloha/transfer_cube --episodes 3 --out demos.h5 > /dev/null
for P in beast-act beast-d act; do
  EXTRA="policy.hidden_dim=32 policy.n_heads=4 policy.dim_feedforward=64 policy.n_encoder_layers=1 policy.n_decoder_layers=1 policy.n_vae_encoder_layers=1"
  [ $P = beast-d ] && EXTRA="policy.d_model=32 policy.n_layer=1 policy.n_head=4"
  NB=""; [ $P != act ] && NB="policy.num_basis=6"
  PYTHONPATH=$OLD_SRC $PY -m beast.cli train --policy $P --data demos.h5 --out old_$P --preset cpu train.steps=20 train.batch_size=4 policy.chunk_size=20 $NB $EXTRA > /dev/null 2>&1
  PYTHONPATH=$NEW_SRC $PY -m beast.cli train --policy $P --data demos.h5 --out new_$P --preset cpu train.steps=20 train.batch_size=4 policy.chunk_size=20 $NB $EXTRA > /dev/null 2>&1
  for S in naive beast ensemble; do
    [ $P = act ] && [ $S = beast ] && continue
    ARGS="--episodes 2 --task aloha/transfer_cube"
    [ $S != naive ] && ARGS="$ARGS --strategy $S --inference-delay 2 --replan-every 10"
    PYTHONPATH=$OLD_SRC $PY -m beast.cli eval --checkpoint old_$P $ARGS --out ev_old_${P}_$S > /dev/null 2>&1
    PYTHONPATH=$NEW_SRC $PY -m beast.cli eval --checkpoint old_$P $ARGS --out ev_new_${P}_$S > /dev/null 2>&1
    PYTHONPATH=$NEW_SRC $PY -m beast.cli eval --checkpoint new_$P $ARGS --out ev_newrun_${P}_$S > /dev/null 2>&1
  done
done
$PY - <<'PY'
import json, glob, hashlib
from safetensors.numpy import load_file
def strip(d):
    if isinstance(d, dict): return {k: strip(v) for k, v in d.items() if k not in ("wall_seconds","policy_latency_ms","latency_ms","created","date","command","versions","commit","seconds","episode_seconds","steps_per_second") and "second" not in k and "latency" not in k}
    if isinstance(d, list): return [strip(v) for v in d]
    return d
for f in sorted(glob.glob("ev_old_*/eval.json")):
    tag = f.split("/")[0][len("ev_old_"):]
    a = strip(json.load(open(f))); b = strip(json.load(open(f"ev_new_{tag}/eval.json"))); c = strip(json.load(open(f"ev_newrun_{tag}/eval.json")))
    print(tag, "old run, old vs new code:", "identical" if a == b else "DIFFERENT", "| new run:", "identical" if a == c else "DIFFERENT")
for P in ("beast-act","beast-d","act"):
    wa = sorted(glob.glob(f"old_{P}/checkpoints/*/model.safetensors"))[-1]; wb = sorted(glob.glob(f"new_{P}/checkpoints/*/model.safetensors"))[-1]
    A, B = load_file(wa), load_file(wb)
    print(P, "weights after 20 steps:", "bit-identical" if A.keys() == B.keys() and all((A[k] == B[k]).all() for k in A) else "DIFFERENT")
PY
