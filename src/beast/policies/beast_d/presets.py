"""Named starting points of ``beast train --preset`` for BEAST-D; the flow policies share them (same network)."""

from __future__ import annotations

from typing import Any

_BEAST_D_ADAMW = {"betas": [0.9, 0.999], "weight_decay": 0.05}
BEAST_D_PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    # The paper's BEAST-D hyperparameters (appendix, real-robot table): AdamW 3e-4, betas
    # (0.9, 0.999), weight decay 0.05, no EMA; batch 256 needs a GPU.
    "default": {
        "train": {
            **_BEAST_D_ADAMW,
            "batch_size": 256,
            "lr": 3e-4,
            "lr_backbone": 3e-4,
            "steps": 60_000,
            "warmup_steps": 1000,
        },
        "policy": {},
    },
    # Minutes on 2 CPU cores: a narrower network, no dropout (its masks cost half a step on CPU).
    "cpu": {
        "train": {
            **_BEAST_D_ADAMW,
            **{"batch_size": 16, "lr": 3e-4, "lr_backbone": 1e-4, "steps": 3000, "warmup_steps": 100},
            **{"log_every": 25, "save_every": 1000},
        },
        "policy": {"d_model": 128, "n_layer": 4, "n_head": 4, "dropout": 0.0},
    },
}
