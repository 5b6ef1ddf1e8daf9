"""The run folder of ``beast train``: its layout, and every function that writes or reads it.

Layout::

    config.json          policy + train config, the data and the episode split (readable, written once)
    policy.json          how ``beast eval --checkpoint`` builds the policy
    normalization.json   mean/std of the training data (also inside the weights)
    tokenizer/           the fitted action tokenizer (BEAST, binning and FAST policies)
    checkpoints/step_<n>/model.safetensors, ema.safetensors, optimizer.pt, trainer_state.json
    checkpoints/latest   name of the newest complete checkpoint
    metrics.csv, loss.png

Training (:mod:`beast.training.trainer`) writes it through :func:`write_new_run`,
:func:`save_checkpoint` and :func:`write_metrics`; :func:`~beast.policies.from_pretrained` and a
resumed run read it. Every file is written atomically (a temporary name, then a rename): a crash
never leaves a half-written file, and whatever ``checkpoints/latest`` names is complete. Every
missing, truncated or mistyped file raises ``ValueError`` naming its path.
"""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
from pathlib import Path
from typing import Any

import torch
from safetensors import safe_open
from safetensors.torch import load_model as _load_safetensors
from safetensors.torch import save_model as _save_safetensors
from torch import nn

from beast._io import POLICY_FILE, give_usual_mode, temporary_path, write_json_atomic, write_text_atomic

__all__ = [
    "CHECKPOINTS_DIR",
    "CONFIG_FILE",
    "FORMAT_VERSION",
    "LOSS_PLOT",
    "METRICS_FILE",
    "NORMALIZATION_FILE",
    "POLICY_FILE",
    "TOKENIZER_DIR",
    "latest_checkpoint",
    "load_training_state",
    "load_weights",
    "read_json_file",
    "read_metrics",
    "read_run_config",
    "save_checkpoint",
    "save_weights",
    "update_train_config",
    "write_metrics",
    "write_new_run",
]

FORMAT_VERSION = 1
CONFIG_FILE = "config.json"
TOKENIZER_DIR = "tokenizer"
NORMALIZATION_FILE = "normalization.json"
CHECKPOINTS_DIR = "checkpoints"
METRICS_FILE = "metrics.csv"
LOSS_PLOT = "loss.png"
CHECKPOINT_NAME = re.compile(r"step_[0-9]{1,12}")


def one_line(exc: BaseException) -> str:
    """An exception's message on one line (at most 300 characters)."""
    return " ".join(str(exc).split())[:300]


# ---------------------------------------------------------------- reading
def read_json_file(path: Path, what: str = "a JSON object") -> dict[str, Any]:
    """A JSON object from ``path``; a missing, unreadable or non-object file raises ``ValueError`` naming it."""
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ValueError(f"{path}: not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: expected {what}: {one_line(exc)}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected {what}, got a JSON {type(data).__name__}")
    return data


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


def latest_checkpoint(out_dir: str | Path) -> Path | None:
    """The newest complete checkpoint folder of a run, or ``None`` before the first one."""
    pointer = Path(out_dir) / CHECKPOINTS_DIR / "latest"
    if not pointer.is_file():
        return None
    try:
        name = pointer.read_text().strip()
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{pointer}: not readable ({one_line(exc)})") from None
    if not CHECKPOINT_NAME.fullmatch(name):  # never a path: nothing outside checkpoints/ is read
        raise ValueError(f"{pointer}: expected a checkpoint name such as 'step_0001000', got {name[:80]!r}")
    folder = pointer.parent / name
    return folder if folder.is_dir() and not folder.is_symlink() else None


def load_weights(module: nn.Module, path: Path) -> None:
    """Load :func:`save_weights` output into ``module`` (every key must match; tied copies may be absent).

    A file that does not fit raises one ``ValueError`` naming it and its missing, unexpected and
    mis-shaped tensors (at most five of each).
    """
    if not Path(path).is_file():
        raise ValueError(f"{path}: weights file not found (the checkpoint is incomplete)")
    try:
        with safe_open(str(path), framework="pt") as fh:
            shapes = {k: tuple(fh.get_slice(k).get_shape()) for k in fh.keys()}
    except Exception as exc:  # SafetensorError (truncated or corrupt), OSError
        raise ValueError(f"{path}: not a readable safetensors file ({one_line(exc)})") from None
    own = module.state_dict()
    misshaped = sorted(f"{k} {shapes[k]} (model {tuple(v.shape)})" for k, v in own.items()
                       if k in shapes and tuple(v.shape) != shapes[k])  # fmt: skip
    missing, unexpected = [], sorted(set(shapes) - set(own))
    if not misshaped and not unexpected:
        try:
            missing, unexpected = _load_safetensors(module, str(path), strict=False)  # onto the module's device
        except Exception as exc:
            raise ValueError(f"{path}: not a readable safetensors file for this model ({one_line(exc)})") from None
        missing, unexpected = sorted(missing), sorted(unexpected)
    if missing or unexpected or misshaped:
        parts = [f"{what} {names[:5]}" for what, names in
                 (("missing", missing), ("unexpected", unexpected), ("mis-shaped", misshaped)) if names]  # fmt: skip
        raise ValueError(f"{path}: the weights do not fit the model: {'; '.join(parts)}")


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


def read_metrics(out_dir: Path, up_to: int) -> list[dict[str, float]]:
    """The rows of ``metrics.csv`` up to step ``up_to`` (none when the file does not exist yet)."""
    path = Path(out_dir) / METRICS_FILE
    if not path.is_file():
        return []
    with path.open() as fh:
        rows = [{k: float(v) for k, v in r.items() if v != ""} for r in csv.DictReader(fh)]
    return [r for r in rows if r["step"] <= up_to]


# ---------------------------------------------------------------- writing
def save_weights(module: nn.Module, path: Path) -> None:
    """The module's state dict as safetensors; tied weights (a VLM's embeddings and head) are stored once."""
    _save_safetensors(module, str(path))
    give_usual_mode(path)  # safetensors writes owner-only files


def write_new_run(
    out_dir: Path,
    *,
    policy_config: Any,
    train_config: Any,
    data: str | Path,
    episodes: dict[str, int],
    tokenizer: Any,
    stats: dict[str, dict[str, Any]],
    data_fingerprint: dict[str, Any] | None = None,
) -> None:
    """The files a new run writes before its first step: tokenizer, normalisation, ``policy.json``, ``config.json``.

    ``data_fingerprint`` (:func:`beast.data.fingerprint.data_fingerprint`) lets a resume tell changed data.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    if tokenizer is not None:
        tokenizer.save_pretrained(out_dir / TOKENIZER_DIR)
    readable = {k: {s: v.tolist() for s, v in d.items()} for k, d in stats.items()}
    write_json_atomic(out_dir / NORMALIZATION_FILE, readable)
    write_json_atomic(out_dir / POLICY_FILE, {"factory": "beast", "kwargs": {}})
    write_json_atomic(
        out_dir / CONFIG_FILE,
        {
            "format_version": FORMAT_VERSION,
            "policy": policy_config.to_dict(),
            "train": train_config.to_dict(),
            "data": str(data),
            "episodes": episodes,
            "data_fingerprint": data_fingerprint,
        },
    )


def update_train_config(out_dir: Path, train_config: Any, *, data_fingerprint: dict[str, Any] | None = None) -> None:
    """Replace the ``train`` section (and the data fingerprint, when given) of a run's ``config.json`` on resume."""
    saved = read_run_config(out_dir)
    update = {"train": train_config.to_dict()}
    if data_fingerprint is not None:
        update["data_fingerprint"] = data_fingerprint
    write_json_atomic(out_dir / CONFIG_FILE, {**saved, **update})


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
    root = out_dir / CHECKPOINTS_DIR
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


def write_metrics(out_dir: Path, rows: list[dict[str, float]]) -> None:
    """``metrics.csv``: one row per logged step, ``step`` first, then the metrics in name order."""
    columns = sorted({k for r in rows for k in r}, key=lambda k: (k != "step", k))
    lines = [",".join(columns)] + [",".join(f"{r.get(c, ''):.6g}" if c in r else "" for c in columns) for r in rows]
    write_text_atomic(Path(out_dir) / METRICS_FILE, "\n".join(lines) + "\n")
