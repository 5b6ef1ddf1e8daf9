"""Checkpoint folders of ``beast train``, written so that a crash never leaves a broken one.

Layout of an output folder::

    config.json          policy + train config (readable, written once)
    policy.json          how ``beast eval --checkpoint`` builds the policy
    normalization.json   mean/std of the training data (also inside the weights)
    tokenizer/           the fitted BEAST tokenizer (BEAST policies)
    checkpoints/step_<n>/model.safetensors, ema.safetensors, optimizer.pt, trainer_state.json
    checkpoints/latest   name of the newest complete checkpoint
    metrics.csv, loss.png

A checkpoint is written into a temporary folder and renamed into place, then ``latest`` is
replaced atomically: whatever is named by ``latest`` is complete.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load_model as _load_safetensors
from safetensors.torch import save_model as _save_safetensors
from torch import nn

from beast._io import give_usual_mode, temporary_path, write_json_atomic, write_text_atomic

__all__ = ["latest_checkpoint", "load_model", "load_weights", "read_run_config", "save_checkpoint", "save_weights"]

FORMAT_VERSION = 1
CONFIG_FILE = "config.json"
TOKENIZER_DIR = "tokenizer"


def save_weights(module: nn.Module, path: Path) -> None:
    """The module's state dict as safetensors; tied weights (a VLM's embeddings and head) are stored once."""
    _save_safetensors(module, str(path))
    give_usual_mode(path)  # safetensors writes owner-only files


def load_weights(module: nn.Module, path: Path) -> None:
    """Load :func:`save_weights` output into ``module`` (every key must match; tied copies may be absent)."""
    if not Path(path).is_file():
        raise ValueError(f"{path}: weights file not found (the checkpoint is incomplete)")
    try:
        missing, unexpected = _load_safetensors(module, str(path), strict=False)  # copied onto the module's device
    except Exception as exc:  # SafetensorError (truncated or corrupt), OSError, a shape mismatch
        raise ValueError(f"{path}: not a readable safetensors file for this model ({_one_line(exc)})") from None
    if missing or unexpected:
        raise ValueError(f"{path}: weights do not fit the model: missing {missing[:5]}, unexpected {unexpected[:5]}")


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:300]


def load_training_state(path: Path, device: torch.device | str) -> dict[str, Any]:
    """The optimiser (and loss scaler) state of a checkpoint's ``optimizer.pt``, loaded safely (weights only)."""
    if not path.is_file():
        raise ValueError(f"{path}: optimizer state not found (the checkpoint is incomplete)")
    try:
        state = torch.load(path, map_location=device, weights_only=True)
    except Exception as exc:  # truncated zip, not a torch file, unpickling refused
        raise ValueError(f"{path}: not a readable optimizer state ({_one_line(exc)})") from None
    if not isinstance(state, dict) or "optimizer" not in state:
        raise ValueError(f"{path}: expected a dict with 'optimizer', got {type(state).__name__}")
    return state


def read_json_file(path: Path, what: str = "a JSON object") -> dict[str, Any]:
    """A JSON object from ``path``; a missing, unreadable or non-object file raises ``ValueError`` naming it."""
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ValueError(f"{path}: not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: expected {what}: {_one_line(exc)}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected {what}, got a JSON {type(data).__name__}")
    return data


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


def latest_checkpoint(out_dir: str | Path) -> Path | None:
    """The newest complete checkpoint folder of a run, or ``None`` before the first one."""
    pointer = Path(out_dir) / "checkpoints" / "latest"
    if not pointer.is_file():
        return None
    folder = pointer.parent / pointer.read_text().strip()
    return folder if folder.is_dir() else None


def read_run_config(out_dir: str | Path) -> dict[str, Any]:
    """The ``config.json`` of a run folder."""
    path = Path(out_dir) / CONFIG_FILE
    if not Path(out_dir).is_dir():
        raise ValueError(
            f"`checkpoint_dir` expected a beast train run folder with {CONFIG_FILE}, got {out_dir} (no folder)"
        )
    if not path.is_file():
        raise ValueError(f"`checkpoint_dir` {out_dir} expected a beast train run with {CONFIG_FILE} (not found)")
    data = read_json_file(path, "a beast train run config (JSON object)")
    if data.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"{path}: `format_version` expected {FORMAT_VERSION}, got {data.get('format_version')!r}")
    for section in ("policy", "train"):
        if not isinstance(data.get(section), dict):
            raise ValueError(f"{path}: `{section}` expected a JSON object, got {data.get(section)!r}")
    return data


def load_model(out_dir: str | Path, *, device: str = "cpu", use_ema: bool = True) -> nn.Module:
    """The trained module of a run folder's newest checkpoint, in eval mode on ``device``."""
    from beast.policies.registry import POLICIES, build_policy, load_tokenizer

    out_dir = Path(out_dir)
    data = read_run_config(out_dir)
    kind = data["policy"].get("type")
    spec = POLICIES.get(kind) if isinstance(kind, str) else None
    if spec is None:
        raise ValueError(f"{out_dir / CONFIG_FILE}: `policy.type` expected one of {sorted(POLICIES)}, got {kind!r}")
    config = spec.config_class.from_dict(data["policy"], source=str(out_dir / CONFIG_FILE))
    tokenizer = load_tokenizer(config, out_dir / TOKENIZER_DIR)
    model = build_policy(config, tokenizer)
    ckpt = latest_checkpoint(out_dir)
    if ckpt is None:
        raise ValueError(f"`checkpoint_dir` {out_dir} has no complete checkpoint yet (checkpoints/latest)")
    weights = ckpt / "ema.safetensors"
    if not (use_ema and weights.is_file()):
        weights = ckpt / "model.safetensors"
    load_weights(model, weights)
    return model.to(device).eval()
