#!/usr/bin/env bash
# LeRobot's own ACT and Diffusion Policy, trained by `lerobot-train` on the same LeRobot exports as our policies
# (ALOHA TransferCube and Insertion, state observations: observation.state + observation.environment_state) and
# evaluated by `beast eval` on the same episodes as the rows of docs/results/aloha.md (docs/lerobot.md,
# "LeRobot's own policies on our benchmarks"):
#   [LEROBOT_PY=.venv-lerobot/bin] [STEPS=3000] [SEEDS="0 1"] [TASKS="transfer_cube insertion"] [POLICIES="act diffusion"]
#   [EPISODES=100] [JOBS=2] [OUT=outputs/lerobot_baselines] bash benchmarks/lerobot_baselines.sh
# LeRobot's defaults scaled to our CPU preset's budget (3000 steps of batch 16, one thread): --steps, --batch_size
# and the network's width. ACT: the chunk is 100 actions (LeRobot's default and ours); dim_model 128, 4 heads and a
# feed-forward of 512 (our preset's widths: LeRobot's 512 / 8 / 3200 make a 40 M-parameter model that takes 6 s a
# step here, 5 hours a run); everything else LeRobot's: 4 encoder layers, 1 decoder layer, 4 VAE encoder layers,
# dropout 0.1, KL weight 10, lr 1e-5 (backbone 1e-5), weight decay 1e-4. ACT_LR=1e-4 reruns it at our preset's lr
# into OUT/act-lr1e-4_*; ACT_EXTRA="--policy.n_decoder_layers=4 --policy.dropout=0.0" ACT_NAME=act-ours adds more of
# our preset (our decoder depth, no dropout) into OUT/act-ours_*;
# ACT_EXTRA='--policy.normalization_mapping={"VISUAL":"MEAN_STD","STATE":"MEAN_STD","ENV":"MEAN_STD","ACTION":"MEAN_STD"}'
# ACT_NAME=act-env-norm standardises the object pose too (LeRobot's mapping has no ENV entry: it goes in raw);
# DIFFUSION_EXTRA / DIFFUSION_NAME do the same for Diffusion Policy (its mapping: VISUAL MEAN_STD, STATE and ACTION
# MIN_MAX; add "ENV":"MIN_MAX").
# Diffusion Policy: down_dims [128,256,512] (LeRobot's [512,1024,2048] is 16x the compute
# a step) and DDIM in 10 steps instead of DDPM's 100 at inference (the same training objective); every other value
# LeRobot's (horizon 16, n_action_steps 8, n_obs_steps 2, lr 1e-4, cosine schedule, 500 warm-up steps).
# Needs `make test-lerobot` (the LeRobot environment with the plugin) for the LeRobot side. An interrupted run
# resumes from its last checkpoint; a finished one (training and evaluation) is skipped. JOBS runs side by side,
# one thread each. Evaluation: whole chunks and, for ACT, every 50 steps too; Diffusion with its own
# n_action_steps. TransferCube on seeds 1000-1099 and Insertion on 50000-50099 (the episodes of the rows beside).
set -euo pipefail
STEPS=${STEPS:-3000}
SEEDS=${SEEDS:-0 1}
TASKS=${TASKS:-transfer_cube insertion}
POLICIES=${POLICIES:-act diffusion}
EPISODES=${EPISODES:-100}
OUT=${OUT:-outputs/lerobot_baselines}
export LR=${LEROBOT_PY:-.venv-lerobot/bin} STEPS EPISODES OUT ACT_LR=${ACT_LR:-} ACT_EXTRA=${ACT_EXTRA:-} ACT_NAME=${ACT_NAME:-}
export DIFFUSION_EXTRA=${DIFFUSION_EXTRA:-} DIFFUSION_NAME=${DIFFUSION_NAME:-}
TRACKER=$("$LR/python" -c "import lerobot; print('trackio' if tuple(map(int, lerobot.__version__.split('.')[:2])) >= (0, 7) else 'wandb')")
export TRACKER
mkdir -p "$OUT" data/lerobot
for task in $TASKS; do  # the demonstrations of our rows, and their LeRobot export
    [ -f "data/aloha_$task.h5" ] || .venv/bin/beast record-demos --task "$task" --episodes 50 --out "data/aloha_$task.h5"
    [ -d "data/lerobot/aloha_$task" ] || .venv/bin/beast to-lerobot "data/aloha_$task.h5" "data/lerobot/aloha_$task"
done

run() {  # policy task seed
    local policy=$1 task=$2 seed=$3 dir="$OUT/${1}_${2}_seed$3" sizes=""
    local ckpt done_step
    done_step=$(printf '%06d' "$STEPS")
    case $policy in
        act) sizes="--policy.chunk_size=100 --policy.n_action_steps=100 --policy.dim_model=128 --policy.n_heads=4"
             sizes="$sizes --policy.dim_feedforward=512"
             if [ -n "${ACT_LR:-}" ]; then
                 sizes="$sizes --policy.optimizer_lr=$ACT_LR --policy.optimizer_lr_backbone=$ACT_LR"
                 dir="$OUT/act-lr${ACT_LR}_${task}_seed$seed"
             fi
             if [ -n "${ACT_EXTRA:-}" ]; then  # more of our preset in LeRobot's ACT, in a run of its own
                 sizes="$sizes $ACT_EXTRA"
                 dir="$OUT/${ACT_NAME:?ACT_EXTRA needs ACT_NAME (the name of the run)}_${task}_seed$seed"
             fi ;;
        diffusion) sizes="--policy.down_dims=[128,256,512] --policy.noise_scheduler_type=DDIM --policy.num_inference_steps=10"
             if [ -n "${DIFFUSION_EXTRA:-}" ]; then  # a variant, in a run of its own
                 sizes="$sizes $DIFFUSION_EXTRA"
                 dir="$OUT/${DIFFUSION_NAME:?DIFFUSION_EXTRA needs DIFFUSION_NAME (the name of the run)}_${task}_seed$seed"
             fi ;;
    esac
    ckpt="$dir/checkpoints/last/pretrained_model"
    if [ ! -d "$dir/checkpoints/$done_step" ]; then
        if [ -f "$ckpt/train_config.json" ]; then  # interrupted: continue from the last checkpoint
            args=(--resume=true "--config_path=$ckpt/train_config.json")
        else
            rm -rf "$dir"
            # shellcheck disable=SC2206  # the sizes are separate words
            args=(--dataset.repo_id="local/aloha_$task" --dataset.root="data/lerobot/aloha_$task" --policy.type="$policy"
                  --policy.device=cpu --policy.push_to_hub=false $sizes --seed="$seed" --steps="$STEPS" --batch_size=16
                  --num_workers=0 --save_freq=1000 --log_freq=50 "--$TRACKER.enable=false" --output_dir="$dir")
        fi
        mkdir -p "$OUT/logs"
        OMP_NUM_THREADS=1 HF_HUB_OFFLINE=1 "$LR/lerobot-train" "${args[@]}" >> "$OUT/logs/$(basename "$dir").train.log" 2>&1
    fi
    local first=1000
    [ "$task" = insertion ] && first=50000
    local modes="whole"
    [ "$policy" = act ] && modes="whole every50"
    for mode in $modes; do
        local extra=() eval_dir="$dir/eval_$mode"
        [ "$mode" = every50 ] && extra=(--replan-every 50)
        [ -f "$eval_dir/eval.json" ] && continue
        OMP_NUM_THREADS=1 MUJOCO_GL=egl "$LR/beast" eval --checkpoint "$ckpt" --task "aloha/$task" --episodes "$EPISODES" \
            --seed "$first" "${extra[@]}" --out "$eval_dir" --overwrite > "$OUT/logs/$(basename "$dir")_$mode.eval.log" 2>&1
    done
}
export -f run
for seed in $SEEDS; do for task in $TASKS; do for policy in $POLICIES; do echo "$policy $task $seed"; done; done; done |
    xargs -P "${JOBS:-2}" -L 1 bash -c 'run "$0" "$1" "$2"'
.venv/bin/python benchmarks/lerobot_baselines_table.py "$OUT"
