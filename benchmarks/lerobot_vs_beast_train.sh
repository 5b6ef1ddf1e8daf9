#!/usr/bin/env bash
# BEAST-ACT trained by `beast train` and by `lerobot-train --policy.type=beast_act` (the plugin) on the same LeRobot
# export, with the same settings and training seeds, then all evaluated by `beast eval` on the same episodes
# (docs/lerobot.md):
#   LEROBOT_PY=.venv-lerobot/bin STEPS=800 SEEDS="0 1" EPISODES=30 OUT=outputs/lerobot_vs_beast \
#       bash benchmarks/lerobot_vs_beast_train.sh
# Needs `make test-lerobot` (or any environment with lerobot 0.4.4 and the plugin) for the LeRobot side. The two
# trainers of a seed run side by side, one thread each.
set -euo pipefail
STEPS=${STEPS:-800}
SEEDS=${SEEDS:-0 1}
EPISODES=${EPISODES:-30}
OUT=${OUT:-outputs/lerobot_vs_beast}
LR=${LEROBOT_PY:-.venv-lerobot/bin}
mkdir -p "$OUT"
[ -f "$OUT/demos.h5" ] || .venv/bin/beast record-demos --task transfer_cube --episodes 20 --obs pixels \
    --image-size 96x128 --out "$OUT/demos.h5"
[ -d "$OUT/lerobot" ] || .venv/bin/beast to-lerobot "$OUT/demos.h5" "$OUT/lerobot"
for seed in $SEEDS; do
    OMP_NUM_THREADS=1 .venv/bin/beast train --policy beast-act --preset cpu --data "$OUT/lerobot" \
        --out "$OUT/beast_run_$seed" --overwrite policy.obs=pixels 'policy.cameras=["top"]' train.seed="$seed" \
        train.steps="$STEPS" train.warmup_steps=0 train.hold_steps="$STEPS" train.grad_clip=10 train.log_every=25 \
        train.save_every="$STEPS" train.num_threads=1 train.image_cache=memory > "$OUT/beast_train_$seed.log" 2>&1 &
    rm -rf "$OUT/lerobot_run_$seed"
    OMP_NUM_THREADS=1 HF_HUB_OFFLINE=1 "$LR/lerobot-train" --dataset.repo_id=local/transfer_cube \
        --dataset.root="$OUT/lerobot" --policy.type=beast_act --policy.device=cpu --policy.push_to_hub=false \
        --policy.hidden_dim=128 --policy.n_heads=4 --policy.dim_feedforward=512 --policy.n_encoder_layers=4 \
        --policy.n_decoder_layers=4 --policy.n_vae_encoder_layers=4 --policy.dropout=0.0 --policy.optimizer_lr=1e-4 \
        --policy.optimizer_lr_backbone=1e-4 --policy.optimizer_weight_decay=1e-4 --policy.chunk_size=100 \
        --policy.n_action_steps=100 --policy.num_basis=15 --seed="$seed" --steps="$STEPS" --batch_size=16 \
        --num_workers=0 --save_freq="$STEPS" --log_freq=25 --wandb.enable=false --output_dir="$OUT/lerobot_run_$seed" \
        > "$OUT/lerobot_train_$seed.log" 2>&1
    wait
    MUJOCO_GL=egl .venv/bin/beast eval --checkpoint "$OUT/beast_run_$seed" --task transfer_cube \
        --episodes "$EPISODES" --seed 1000 --out "$OUT/eval_beast_$seed" --overwrite
    MUJOCO_GL=egl "$LR/beast" eval --checkpoint "$OUT/lerobot_run_$seed/checkpoints/last/pretrained_model" \
        --task transfer_cube --episodes "$EPISODES" --seed 1000 --out "$OUT/eval_lerobot_$seed" --overwrite
done
