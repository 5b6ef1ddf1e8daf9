"""Trained policies from the run folders of ``beast train`` (LeRobot's ``from_pretrained``, for a run).

Layout of a run folder::

    config.json          policy + train config (readable, written once)
    policy.json          how ``beast eval --checkpoint`` builds the policy
    normalization.json   mean/std of the training data (also inside the weights)
    tokenizer/           the fitted action tokenizer (BEAST, binning and FAST policies)
    checkpoints/step_<n>/model.safetensors, ema.safetensors, optimizer.pt, trainer_state.json
    checkpoints/latest   name of the newest complete checkpoint
    metrics.csv, loss.png

Training writes it (:mod:`beast.training.checkpoint`); this module reads it. Every missing,
truncated or mistyped file raises ``ValueError`` naming its path.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from safetensors.torch import load_model as _load_safetensors
from torch import nn

__all__ = [
    "CONFIG_FILE",
    "FORMAT_VERSION",
    "TOKENIZER_DIR",
    "from_pretrained",
    "latest_checkpoint",
    "load_trained_policy",
    "load_weights",
    "read_json_file",
    "read_run_config",
]

FORMAT_VERSION = 1
CONFIG_FILE = "config.json"
TOKENIZER_DIR = "tokenizer"


def one_line(exc: BaseException) -> str:
    """An exception's message on one line (at most 300 characters)."""
    return " ".join(str(exc).split())[:300]


def load_weights(module: nn.Module, path: Path) -> None:
    """Load :func:`save_weights` output into ``module`` (every key must match; tied copies may be absent)."""
    if not Path(path).is_file():
        raise ValueError(f"{path}: weights file not found (the checkpoint is incomplete)")
    try:
        missing, unexpected = _load_safetensors(module, str(path), strict=False)  # copied onto the module's device
    except Exception as exc:  # SafetensorError (truncated or corrupt), OSError, a shape mismatch
        raise ValueError(f"{path}: not a readable safetensors file for this model ({one_line(exc)})") from None
    if missing or unexpected:
        raise ValueError(f"{path}: weights do not fit the model: missing {missing[:5]}, unexpected {unexpected[:5]}")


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


def from_pretrained(out_dir: str | Path, *, device: str = "cpu", use_ema: bool = True) -> nn.Module:
    """The trained module of a run folder's newest checkpoint, in eval mode on ``device``."""
    from beast.policies.registry import POLICIES, build_policy, load_policy_tokenizer

    out_dir = Path(out_dir)
    data = read_run_config(out_dir)
    kind = data["policy"].get("type")
    spec = POLICIES.get(kind) if isinstance(kind, str) else None
    if spec is None:
        raise ValueError(f"{out_dir / CONFIG_FILE}: `policy.type` expected one of {sorted(POLICIES)}, got {kind!r}")
    config = spec.config_class.from_dict(data["policy"], source=str(out_dir / CONFIG_FILE))
    tokenizer = load_policy_tokenizer(config, out_dir / TOKENIZER_DIR)
    model = build_policy(config, tokenizer)
    ckpt = latest_checkpoint(out_dir)
    if ckpt is None:
        raise ValueError(f"`checkpoint_dir` {out_dir} has no complete checkpoint yet (checkpoints/latest)")
    weights = ckpt / "ema.safetensors"
    if not (use_ema and weights.is_file()):
        weights = ckpt / "model.safetensors"
    load_weights(model, weights)
    return model.to(device).eval()


def load_trained_policy(
    checkpoint_dir: str | Path,
    *,
    replan_every: int | None = None,
    temporal_ensemble_coeff: float | None = None,
    match_velocity: bool = False,
    device: str = "cpu",
    use_ema: bool = True,
) -> Any:
    """A trained policy as a :class:`~beast.policies.ChunkExecutor` (``reset``, ``predict_chunk``, ``select_action``).

    Loads the latest checkpoint of a ``beast train`` output folder (the EMA weights when
    there are some and ``use_ema``). ``replan_every`` / ``temporal_ensemble_coeff`` override
    the policy config's inference settings; ``match_velocity`` see :class:`ChunkExecutor`.
    """
    from beast.policies.executor import ChunkExecutor

    model = from_pretrained(checkpoint_dir, device=device, use_ema=use_ema)
    cfg = model.config
    return ChunkExecutor(
        model,
        replan_every=replan_every if replan_every is not None else cfg.replan_every,
        temporal_ensemble_coeff=(
            temporal_ensemble_coeff if temporal_ensemble_coeff is not None else cfg.temporal_ensemble_coeff
        ),
        match_velocity=match_velocity,
    )
