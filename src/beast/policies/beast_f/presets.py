"""Named starting points of ``beast train --preset`` for BEAST-F (TrainConfig and policy fields)."""

from __future__ import annotations

from typing import Any

_BEAST_F_ADAMW = {"lr": 2e-5, "lr_backbone": 2e-5, "betas": [0.9, 0.95], "weight_decay": 0.0}
BEAST_F_PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    # Florence-2-base with the paper's optimiser (appendix: AdamW 2e-5, betas (0.9, 0.95)) and the
    # official warm-up / hold / cosine schedule (5 % / 10 % / 85 %, down to half the rate), EMA
    # weights for evaluation, bf16 where the GPU has it.
    "default": {
        "train": {
            **_BEAST_F_ADAMW,
            "batch_size": 32,
            "steps": 30_000,
            "warmup_steps": 1500,
            "hold_steps": 3000,
            "final_lr_fraction": 0.5,
            "ema_decay": 0.999,
        },
        "policy": {},
    },
    # The paper's LIBERO-Long setting: T = 20, N = 10, batch 128, 70k steps.
    "paper": {
        "train": {
            **_BEAST_F_ADAMW,
            "batch_size": 128,
            "steps": 70_000,
            "warmup_steps": 3500,
            "hold_steps": 7000,
            "final_lr_fraction": 0.5,
            "ema_decay": 0.999,
        },
        "policy": {"chunk_size": 20, "tokenizer": {"name": "beast", "num_basis": 10}},
    },
    # The tiny random Florence-2 from scratch on 2 CPU cores, small images. The learning rate 1e-3 was
    # chosen by benchmarks/token_heads.py (docs/results/beast-f.md).
    "cpu": {
        "train": {
            "lr": 1e-3,
            "lr_backbone": 1e-3,
            "betas": [0.9, 0.95],
            "weight_decay": 0.0,
            "batch_size": 16,
            "steps": 3000,
            "warmup_steps": 100,
            "log_every": 25,
            "save_every": 500,
        },
        "policy": {"vlm": "tiny", "vlm_image_size": [96, 128], "max_prompt_tokens": 192},
    },
}
