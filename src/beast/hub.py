"""The Hugging Face Hub for tokenizers and trained policies: load by repo id, push with a model card (extra ``[hub]``).

``BeastTokenizer.from_pretrained("org/name", revision=...)``, ``BeastProcessor.from_pretrained``
and :func:`beast.policies.from_pretrained` accept a local folder or a Hub repo id; a repo id is
resolved by :func:`resolve_folder` through ``huggingface_hub.snapshot_download``, so the cache,
``HF_HUB_OFFLINE=1``, ``HF_ENDPOINT`` and tokens work as everywhere in the ecosystem.
:func:`push_folder` uploads a folder (creating the repo) and is what every ``push_to_hub`` calls.
Without a network, or without a token for an upload, each ends in one ``ValueError`` that says so.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

from beast.errors import require

__all__ = [
    "PROCESSOR_CLASSES",
    "PROCESSOR_CONFIG",
    "REMOTE_MODULE",
    "check_processor_files",
    "is_repo_id",
    "push_folder",
    "resolve_folder",
    "tokenizer_card",
    "write_processor_files",
]

PROCESSOR_CONFIG = "processor_config.json"
REMOTE_MODULE = "processing_beast.py"
REMOTE_SOURCE = '''"""BEAST action tokenizer for transformers.AutoProcessor (trust_remote_code=True).

The implementation is the `beast-tokenizer` package; this file only points at it.
"""

try:
    from beast.processing import BeastProcessor, FastProcessor
except ImportError as exc:  # transformers skips imports inside try blocks when it checks requirements
    raise ImportError(
        "this BEAST processor needs the beast-tokenizer package: pip install beast-tokenizer"
    ) from exc

__all__ = ["BeastProcessor", "FastProcessor"]
'''


def write_processor_files(folder: str | os.PathLike, processor_class: str = "BeastProcessor") -> None:
    """``processor_config.json`` (its ``auto_map`` names ``processing_beast.<processor_class>``) and that module.

    Beside a tokenizer's ``tokenizer_config.json`` they make the folder loadable by
    ``AutoProcessor.from_pretrained(folder, trust_remote_code=True)`` (:mod:`beast.processing`).
    """
    from beast._io import write_json_atomic, write_text_atomic

    folder = Path(folder)
    write_text_atomic(folder / REMOTE_MODULE, REMOTE_SOURCE)
    write_json_atomic(
        folder / PROCESSOR_CONFIG,
        {"processor_class": processor_class, "auto_map": {"AutoProcessor": f"processing_beast.{processor_class}"}},
    )


PROCESSOR_CLASSES = ("BeastProcessor", "FastProcessor")


def check_processor_files(folder: str | os.PathLike) -> str | None:
    """The processor class ``AutoProcessor`` would build from ``folder``; ``None`` without ``processor_config.json``.

    Checks what ``AutoProcessor.from_pretrained(folder, trust_remote_code=True)`` reads: the
    config is a JSON object whose ``auto_map.AutoProcessor`` names ``processing_beast.<class>`` for
    one of :data:`PROCESSOR_CLASSES`, and ``processing_beast.py`` is the module this package
    writes (which only imports :mod:`beast.processing`). Anything else raises ``ValueError``
    naming the damaged file. Nothing in the folder is imported.
    """
    folder = Path(folder)
    config_path = folder / PROCESSOR_CONFIG
    if not config_path.is_file():
        return None
    try:
        config = json.loads(config_path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{config_path}: not a JSON object ({' '.join(str(exc).split())}), so AutoProcessor "
                         "cannot load the folder; save the tokenizer again (save_pretrained)") from None  # fmt: skip
    auto = config.get("auto_map") if isinstance(config, dict) else None
    target = auto.get("AutoProcessor") if isinstance(auto, dict) else None
    names = [f"processing_beast.{c}" for c in PROCESSOR_CLASSES]
    if target not in names:
        raise ValueError(f"{config_path}: `auto_map.AutoProcessor` expected one of {names}, got {target!r:.80}, "
                         "so AutoProcessor cannot load the folder; save the tokenizer again")  # fmt: skip
    module = folder / REMOTE_MODULE
    if not module.is_file():
        raise ValueError(f"{module}: not found, but {config_path} points AutoProcessor at it")
    try:
        same = module.read_text() == REMOTE_SOURCE
    except (OSError, UnicodeDecodeError):
        same = False
    if not same:
        raise ValueError(f"{module}: not the module beast-tokenizer writes (it would run other code under "
                         "trust_remote_code=True); save the tokenizer again (save_pretrained)")  # fmt: skip
    return target.removeprefix("processing_beast.")


_REPO_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*/[A-Za-z0-9][A-Za-z0-9._-]*$")


def is_repo_id(name: str | os.PathLike) -> bool:
    """Whether ``name`` reads as ``org/name`` and is not an existing local path."""
    text = str(name)
    return bool(_REPO_ID.match(text)) and not Path(text).exists()


def _hub_failure(exc: BaseException, what: str) -> ValueError:
    """One line for the ways a Hub call fails: offline, unreachable, no token, no such repo."""
    name = type(exc).__name__
    text = " ".join(str(exc).split())[:200]
    if name in ("OfflineModeIsEnabled", "LocalEntryNotFoundError") or "offline" in text.lower():
        hint = "it is not in the local cache and the Hub is not reachable (HF_HUB_OFFLINE=1 or no network)"
    elif name in ("LocalTokenNotFoundError",) or ("token" in text.lower() and "not" in text.lower()):
        hint = "no Hugging Face token is set: log in with `hf auth login` or set HF_TOKEN"
    elif name in ("RepositoryNotFoundError", "RevisionNotFoundError", "GatedRepoError"):
        hint = f"the Hub has no such repository or revision, or it is private ({name})"
    else:
        hint = f"the Hub could not be reached ({name}: {text})"
    return ValueError(f"{what}: {hint}")


def resolve_folder(
    name_or_path: str | os.PathLike,
    *,
    revision: str | None = None,
    cache_dir: str | os.PathLike | None = None,
    token: str | bool | None = None,
    **_: Any,
) -> Path:
    """A local folder for ``name_or_path``: the folder itself, or the snapshot of a Hub repo id (fetched or cached).

    Either way the folder is checked to lead nowhere else (:func:`beast._io.check_contained`):
    a link in it that resolves outside it (outside the repository's cache folder, for a
    snapshot) raises ``ValueError`` before anything in it is read.
    """
    from beast._io import check_contained

    path = Path(name_or_path)
    if path.exists() or not is_repo_id(name_or_path):
        return check_contained(path)
    hub = require("huggingface_hub", "loading from the Hugging Face Hub")
    try:
        snapshot = Path(hub.snapshot_download(str(name_or_path), revision=revision, cache_dir=cache_dir, token=token))
    except Exception as exc:  # offline, no network, not found: huggingface_hub's many error types
        raise _hub_failure(exc, f"`pretrained_model_name_or_path` {name_or_path!s}") from None
    # <cache>/models--org--name/snapshots/<revision>/...: the files are links into <cache>/models--org--name/blobs
    repo_root = snapshot.parent.parent if snapshot.parent.name == "snapshots" else snapshot
    return check_contained(snapshot, root=repo_root)


def push_folder(
    folder: str | os.PathLike,
    repo_id: str,
    *,
    private: bool | None = None,
    commit_message: str | None = None,
    token: str | None = None,
    ignore_patterns: list[str] | None = None,
) -> str:
    """Upload ``folder`` to the Hub repo ``repo_id`` (created if needed); return the commit's URL.

    ``ignore_patterns``: glob patterns of files left out (older checkpoints, optimiser states).
    """
    if not isinstance(repo_id, str) or not _REPO_ID.match(repo_id):
        raise ValueError(f"`repo_id` expected 'org/name', got {repo_id!r}")
    hub = require("huggingface_hub", "pushing to the Hugging Face Hub")
    api = hub.HfApi(token=token)
    try:
        api.create_repo(repo_id, private=private, exist_ok=True)
        info = api.upload_folder(
            repo_id=repo_id,
            folder_path=str(folder),
            commit_message=commit_message or "Upload with beast-tokenizer",
            ignore_patterns=ignore_patterns,
        )
    except Exception as exc:
        raise _hub_failure(exc, f"push_to_hub({repo_id!r})") from None
    return str(getattr(info, "commit_url", info))


def tokenizer_card(tokenizer: Any, fit_report: dict[str, Any] | None = None) -> str:
    """A model card (README.md) for a BEAST tokenizer: what it was fitted on, its settings and error."""
    c = tokenizer.config
    report = fit_report or {}
    rows = [
        ("chunk length T", c.seq_len),
        ("degrees of freedom D", c.action_dim),
        ("control points per DoF N", c.num_basis),
        ("tokens per chunk N·D", tokenizer.num_tokens),
        ("B-spline degree", c.degree),
        ("bins per token", c.vocab_size),
        ("binary gripper DoFs", list(c.gripper_dims) or "none"),
        ("quantisation bounds", f"{c.bounds} (margin {c.bounds_margin})"),
        ("fitted on", report.get("data", "not recorded")),
        ("chunks fitted", report.get("chunks", "not recorded")),
        ("reconstruction MSE at fit time (normalised units)", report.get("mse", "not recorded")),
    ]
    table = "\n".join(f"| {k} | {v} |" for k, v in rows)
    return f"""---
library_name: beast-tokenizer
tags:
- robotics
- action-tokenizer
- beast
---

# BEAST action tokenizer

A B-spline Encoded Action Sequence Tokenizer (Zhou et al., NeurIPS 2025), fitted with
[beast-tokenizer](https://pypi.org/project/beast-tokenizer/).

| setting | value |
|---|---|
{table}

```python
from transformers import AutoProcessor  # pip install beast-tokenizer transformers

tok = AutoProcessor.from_pretrained("REPO_ID", trust_remote_code=True)
tokens = tok(action_chunk)  # (T, D) or (B, T, D) -> B lists of N·D tokens
actions = tok.decode(tokens, time_horizon={c.seq_len}, action_dim={c.action_dim})
```
"""
