#!/usr/bin/env bash
# beast eval's wall time against an older commit's code (its src extracted with git archive and put
# first on PYTHONPATH in this environment), side by side: 8 ALOHA TransferCube episodes of CHECKPOINT
# serial (old and new) and on two workers (new), two rounds; then LIBERO-Object's scripted experts,
# one episode per task, old serial against new on two workers. Prints seconds per command.
#   OLD=d226d6d CHECKPOINT=RUN bash benchmarks/eval_speed_vs_old.sh
set -euo pipefail
OLD=${OLD:-d226d6d}
CHECKPOINT=${CHECKPOINT:?a beast train run folder trained on ALOHA TransferCube state}
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
git archive "$OLD" src | tar -x -C "$TMP"
export MUJOCO_GL=${MUJOCO_GL:-egl}
t() { local s; s=$(date +%s.%N); "$@" > /dev/null 2>&1; echo "$(date +%s.%N) - $s" | bc; }
B=.venv/bin/beast
for r in 1 2; do
  echo "round $r aloha old-serial $(PYTHONPATH=$TMP/src t $B eval --checkpoint "$CHECKPOINT" --task aloha/transfer_cube --episodes 8 --seed 1000 --workers 1 --out "$TMP/o1" --overwrite)"
  echo "round $r aloha new-serial $(t $B eval --checkpoint "$CHECKPOINT" --task aloha/transfer_cube --episodes 8 --seed 1000 --workers 1 --out "$TMP/n1" --overwrite)"
  echo "round $r aloha new-2workers $(t $B eval --checkpoint "$CHECKPOINT" --task aloha/transfer_cube --episodes 8 --seed 1000 --workers 2 --out "$TMP/n2" --overwrite)"
done
echo "libero old-serial $(PYTHONPATH=$TMP/src t $B eval --policy scripted --task libero/libero_object --episodes 1 --seed 1000 --workers 1 --out "$TMP/l1" --overwrite)"
echo "libero new-2workers $(t $B eval --policy scripted --task libero/libero_object --episodes 1 --seed 1000 --workers 2 --out "$TMP/l2" --overwrite)"
