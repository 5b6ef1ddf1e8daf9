"""Readable, atomic persistence shared by every tokenizer (one JSON config per folder)."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

# A checkpoint folder names the callable that builds its policy (read by `beast eval --checkpoint`).
POLICY_FILE = "policy.json"


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and ``os.replace``: never half a file."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json_atomic(path: Path, data: dict[str, Any]) -> None:
    """JSON with indent 2, sorted keys and a trailing newline, written atomically."""
    write_text_atomic(path, json.dumps(data, indent=2, sort_keys=True) + "\n")


def read_config(pretrained_path: str | os.PathLike, config_name: str) -> tuple[dict[str, Any], Path]:
    """Load ``config_name`` from a folder (or the file itself); return the dict and its folder."""
    path = Path(pretrained_path)
    if path.is_dir():
        path = path / config_name
    if not path.is_file():
        raise ValueError(f"`pretrained_path` expected a folder with {config_name}, got {pretrained_path} (not found)")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path} is not valid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path} expected a JSON object, got {type(data).__name__}")
    return data, path.parent


def check_header(data: dict[str, Any], tokenizer_class: str, format_version: int) -> None:
    """Check the class tag and format version of a saved description."""
    if data.get("tokenizer_class") != tokenizer_class:
        raise ValueError(f"`tokenizer_class` expected {tokenizer_class!r}, got {data.get('tokenizer_class')!r}")
    if data.get("format_version") != format_version:
        raise ValueError(f"`format_version` expected {format_version}, got {data.get('format_version')!r}")
