"""Named starting points of ``beast train --preset`` for ACT and BEAST-ACT (TrainConfig and policy fields)."""

from __future__ import annotations

from typing import Any

ACT_PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    # ACT's published hyperparameters (the config defaults) and its optimiser settings.
    "default": {"train": {"batch_size": 8, "lr": 1e-5, "lr_backbone": 1e-5, "steps": 100_000}, "policy": {}},
    # A few minutes to tens of minutes on 2 CPU cores. Dropout off: on CPU, drawing the
    # attention-dropout masks takes half of each step.
    "cpu": {
        "train": {
            "batch_size": 16,
            "lr": 1e-4,
            "lr_backbone": 1e-4,
            "steps": 3000,
            "warmup_steps": 100,
            "log_every": 25,
            "save_every": 1000,
        },
        "policy": {
            "hidden_dim": 128,
            "n_heads": 4,
            "dim_feedforward": 512,
            "n_encoder_layers": 4,
            "n_decoder_layers": 4,
            "n_vae_encoder_layers": 4,
            "dropout": 0.0,
        },
    },
    # The paper's ALOHA setting: ACT's network and chunk on the top camera (record it at 480x640).
    "paper": {
        "train": {"batch_size": 8, "lr": 1e-5, "lr_backbone": 1e-5, "steps": 100_000},
        "policy": {"obs": "pixels", "cameras": ["top"]},
    },
}
