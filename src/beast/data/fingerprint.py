"""A cheap fingerprint of a dataset (a file or a folder), to tell whether a resumed run's data changed.

It records every file's relative path, size and modification time (one directory walk, no
reading), the total size, and a SHA-256 of a bounded sample of the bytes: the whole of every
small metadata file (LeRobot's ``meta/*.json``) and four 64 KiB blocks (start, two interior
points, end) of at most :data:`SAMPLED_FILES` files spread over the sorted file list. What it
reads does not grow with the dataset: at most 4 MiB of samples plus the metadata, whether the
data is 1 MB or 100 GB. A change that keeps every size, time and sampled byte goes unseen; a
changed time or size, an added or removed file, or rewritten sampled bytes do not.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

__all__ = ["SAMPLED_FILES", "data_fingerprint", "fingerprint_changes"]

SAMPLED_FILES = 16
BLOCK = 64 * 1024
METADATA_BYTES = 1 << 20  # metadata files up to this size are hashed whole


def _files(path: Path) -> list[Path]:
    if path.is_file():
        return [path]
    found = []
    for root, dirs, names in os.walk(path):
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        found.extend(Path(root) / n for n in sorted(names) if not n.startswith("."))
    return found


def _sample(file: Path, size: int, digest: Any) -> None:
    with open(file, "rb") as fh:
        if size <= 4 * BLOCK:
            digest.update(fh.read())
            return
        for offset in (0, size // 3, 2 * size // 3, size - BLOCK):
            fh.seek(offset)
            digest.update(fh.read(BLOCK))


def data_fingerprint(path: str | os.PathLike) -> dict[str, Any]:
    """``{"files", "bytes", "listing_sha256", "sample_sha256"}`` of a dataset file or folder (see the module)."""
    root = Path(path)
    if not root.exists():
        raise ValueError(f"`data` expected an existing file or folder, got {root} (not found)")
    files = _files(root)
    listing, sample = hashlib.sha256(), hashlib.sha256()
    sizes = {}
    for f in files:
        st = f.stat()
        sizes[f] = st.st_size
        rel = f.name if root.is_file() else f.relative_to(root).as_posix()
        listing.update(f"{rel}\0{st.st_size}\0{st.st_mtime_ns}\n".encode())
    metadata = [f for f in files if f.suffix == ".json" and sizes[f] <= METADATA_BYTES]
    others = [f for f in files if f not in set(metadata)]
    step = max(1, -(-len(others) // SAMPLED_FILES))
    for f in [*metadata, *others[::step][:SAMPLED_FILES]]:
        sample.update(f"{f.name}\0".encode())
        _sample(f, sizes[f], sample)
    return {
        "files": len(files),
        "bytes": sum(sizes.values()),
        "listing_sha256": listing.hexdigest(),
        "sample_sha256": sample.hexdigest(),
    }


def fingerprint_changes(saved: dict[str, Any], current: dict[str, Any]) -> list[str]:
    """What differs between two fingerprints, in words (empty when they agree)."""
    out = []
    if saved.get("files") != current.get("files"):
        out.append(f"{saved.get('files')} -> {current.get('files')} files")
    if saved.get("bytes") != current.get("bytes"):
        out.append(f"{saved.get('bytes')} -> {current.get('bytes')} bytes")
    if saved.get("listing_sha256") != current.get("listing_sha256") and not out:
        out.append("file names, sizes or modification times")
    if saved.get("sample_sha256") != current.get("sample_sha256"):
        out.append("the sampled contents")
    return out
