"""Writing the checkpoints of ``beast train``, so that a crash never leaves a broken one.

The layout of a run folder and its reading side are in :mod:`beast.policies.pretrained`.
A checkpoint is written into a temporary folder and renamed into place, then ``latest`` is
replaced atomically: whatever is named by ``latest`` is complete.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import save_model as _save_safetensors
from torch import nn

from beast._io import give_usual_mode, temporary_path, write_json_atomic, write_text_atomic
from beast.policies.pretrained import one_line

__all__ = ["load_training_state", "save_checkpoint", "save_weights"]


def save_weights(module: nn.Module, path: Path) -> None:
    """The module's state dict as safetensors; tied weights (a VLM's embeddings and head) are stored once."""
    _save_safetensors(module, str(path))
    give_usual_mode(path)  # safetensors writes owner-only files


def load_training_state(path: Path, device: torch.device | str) -> dict[str, Any]:
    """The optimiser (and loss scaler) state of a checkpoint's ``optimizer.pt``, loaded safely (weights only)."""
    if not path.is_file():
        raise ValueError(f"{path}: optimizer state not found (the checkpoint is incomplete)")
    try:
        state = torch.load(path, map_location=device, weights_only=True)
    except Exception as exc:  # truncated zip, not a torch file, unpickling refused
        raise ValueError(f"{path}: not a readable optimizer state ({one_line(exc)})") from None
    if not isinstance(state, dict) or "optimizer" not in state:
        raise ValueError(f"{path}: expected a dict with 'optimizer', got {type(state).__name__}")
    return state


def save_checkpoint(
    out_dir: Path,
    step: int,
    model: nn.Module,
    optimizer: torch.optim.Optimizer,
    extra: dict[str, Any],
    *,
    ema: nn.Module | None = None,
    scaler_state: dict[str, Any] | None = None,
    keep: int = 2,
) -> Path:
    """Write ``checkpoints/step_<step>`` atomically, point ``latest`` at it, keep the ``keep`` newest."""
    root = out_dir / "checkpoints"
    root.mkdir(parents=True, exist_ok=True)
    name = f"step_{step:07d}"
    tmp = temporary_path(root / name, directory=True)
    try:
        save_weights(model, tmp / "model.safetensors")
        if ema is not None:
            save_weights(ema, tmp / "ema.safetensors")
        torch.save({"optimizer": optimizer.state_dict(), "scaler": scaler_state}, tmp / "optimizer.pt")
        write_json_atomic(tmp / "trainer_state.json", {"step": step, **extra})
        final = root / name
        if final.exists():
            shutil.rmtree(final)
        os.replace(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    write_text_atomic(root / "latest", name + "\n")
    for old in sorted(p for p in root.glob("step_*") if p.is_dir())[:-keep]:
        shutil.rmtree(old)
    return final
