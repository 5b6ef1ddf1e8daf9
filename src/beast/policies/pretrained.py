"""Trained policies from the run folders of ``beast train`` (LeRobot's ``from_pretrained``, for a run).

The folder's layout and the functions that read and write it are in
:mod:`beast.policies.run_folder`; the names below are re-exported from there.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from torch import nn

from beast.policies.run_folder import (
    CONFIG_FILE,
    FORMAT_VERSION,
    TOKENIZER_DIR,
    latest_checkpoint,
    load_weights,
    read_json_file,
    read_run_config,
)

__all__ = [
    "CONFIG_FILE",
    "FORMAT_VERSION",
    "TOKENIZER_DIR",
    "from_pretrained",
    "latest_checkpoint",
    "load_trained_policy",
    "load_weights",
    "push_to_hub",
    "read_json_file",
    "read_run_config",
]


def from_pretrained(
    out_dir: str | Path, *, device: str = "cpu", use_ema: bool = True, revision: str | None = None
) -> nn.Module:
    """The trained module of a run folder's newest checkpoint, in eval mode on ``device``.

    ``out_dir``: a ``beast train`` run folder, or a Hub repo id (``org/name``, at ``revision``)
    that :func:`push_to_hub` uploaded one to.
    """
    from beast.hub import resolve_folder
    from beast.policies.registry import POLICIES, build_policy, load_policy_tokenizer

    out_dir = resolve_folder(out_dir, revision=revision)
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
    inference_delay: int = 0,
    strategy: str = "naive",
) -> Any:
    """A trained policy as a :class:`~beast.policies.ChunkExecutor` (``reset``, ``predict_chunk``, ``select_action``).

    Loads the latest checkpoint of a ``beast train`` output folder (the EMA weights when
    there are some and ``use_ema``). ``replan_every`` / ``temporal_ensemble_coeff`` override
    the policy config's inference settings; ``match_velocity``, ``inference_delay`` and
    ``strategy``: see :class:`ChunkExecutor`.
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
        inference_delay=inference_delay,
        strategy=strategy,
    )


def push_to_hub(
    out_dir: str | Path,
    repo_id: str,
    *,
    private: bool | None = None,
    commit_message: str | None = None,
    token: str | None = None,
) -> str:
    """Upload a ``beast train`` run folder to the Hub: configs, tokenizer, normalisation, metrics, newest checkpoint.

    Older checkpoints and optimiser states stay local. Returns the commit's URL; load it back
    with ``from_pretrained(repo_id)``.
    """
    from beast.hub import push_folder

    out_dir = Path(out_dir)
    read_run_config(out_dir)  # a run folder, or one clear error
    newest = latest_checkpoint(out_dir)
    if newest is None:
        raise ValueError(f"`out_dir` {out_dir} has no complete checkpoint to upload yet")
    older = [f"checkpoints/{p.name}/*" for p in (out_dir / "checkpoints").glob("step_*") if p != newest]
    return push_folder(
        out_dir, repo_id, private=private, commit_message=commit_message, token=token,
        ignore_patterns=[*older, "**/optimizer.pt", ".*"],
    )  # fmt: skip
