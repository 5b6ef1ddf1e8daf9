"""Readable, atomic persistence shared by the package: JSON configs, temporary names, output folders.

Every file is written under a temporary name beside its target and renamed into place, so a
crash never leaves half a file. Temporary names are ``.<target>.<pid>.<random>.tmp``; one left
by a killed process (its pid no longer runs) is removed the next time that target is written.
Files and folders get the usual modes under the user's umask (0644 / 0755 by default), not the
owner-only modes of :mod:`tempfile`.
"""

from __future__ import annotations

import errno
import fcntl
import json
import math
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

# A checkpoint folder names the registered factory that builds its policy (read by `beast eval --checkpoint`).
POLICY_FILE = "policy.json"


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def remove_stale_temporaries(target: Path) -> None:
    """Remove temporaries of ``target`` left by processes that no longer run."""
    parent = target.parent
    if not parent.is_dir():
        return
    for tmp in parent.glob(f".{target.name}.*.tmp"):
        pid = tmp.name[len(target.name) + 2 :].split(".", 1)[0]
        if pid.isdigit() and not _pid_alive(int(pid)):
            if tmp.is_dir() and not tmp.is_symlink():
                shutil.rmtree(tmp, ignore_errors=True)
            else:
                tmp.unlink(missing_ok=True)


def give_usual_mode(path: Path) -> None:
    """Set a file written by another library (which may use owner-only modes) to 0666 under the umask."""
    os.chmod(path, 0o666 & ~_umask())


def temporary_path(target: Path, *, directory: bool = False) -> Path:
    """A new temporary file (or folder) beside ``target``, with the umask's usual mode."""
    target = Path(target)
    remove_stale_temporaries(target)
    prefix = f".{target.name}.{os.getpid()}."
    if directory:
        tmp = Path(tempfile.mkdtemp(dir=target.parent, prefix=prefix, suffix=".tmp"))
        os.chmod(tmp, 0o777 & ~_umask())
    else:
        fd, name = tempfile.mkstemp(dir=target.parent, prefix=prefix, suffix=".tmp")
        os.close(fd)
        tmp = Path(name)
        os.chmod(tmp, 0o666 & ~_umask())
    return tmp


@contextmanager
def atomic_path(target: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; on success rename it onto ``target``, on failure remove it.

    For writers that need a file name (h5py, safetensors, torch.save)."""
    target = Path(target)
    tmp = temporary_path(target)
    try:
        yield tmp
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and ``os.replace``: never half a file."""
    with atomic_path(path) as tmp:
        with open(tmp, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())


def strict_json(value: Any) -> Any:
    """``value`` with every non-finite float (NaN, inf) replaced by ``None``, so it is strict JSON."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: strict_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict_json(v) for v in value]
    if hasattr(value, "item") and getattr(value, "ndim", None) == 0:  # NumPy / torch scalars
        return strict_json(value.item())
    if hasattr(value, "tolist"):
        return strict_json(value.tolist())
    return value


def write_json_atomic(path: Path, data: dict[str, Any]) -> None:
    """Strict JSON (undefined figures as ``null``) with indent 2, sorted keys and a trailing newline, atomically."""
    write_text_atomic(path, json.dumps(strict_json(data), indent=2, sort_keys=True, allow_nan=False) + "\n")


def overwrite_hint(name: str) -> str:
    """``--overwrite`` for command-line names (``--out``, ``OUT``), else the Python argument ``overwrite=True``."""
    return "--overwrite" if name.startswith("-") or name.isupper() else "overwrite=True"


def check_output_target(path: str | os.PathLike, *, overwrite: bool, name: str = "out") -> Path:
    """Refuse an output folder that is a file, or that holds files unless ``overwrite``."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"`{name}` expected a folder, got the existing file {path}")
    if path.is_dir() and any(path.iterdir()) and not overwrite:
        raise ValueError(
            f"`{name}` {path} is not empty; choose another folder or pass {overwrite_hint(name)} to replace it"
        )
    return path


def resolve_path(path: str | os.PathLike, name: str | None = None) -> Path:
    """``Path(path).resolve()``, with a symbolic link loop (or a link that cannot be followed) as ``ValueError``.

    Python 3.11 raises ``RuntimeError("Symlink loop ...")`` and newer ones ``OSError(ELOOP)``;
    either becomes one line naming the path (and the argument ``name``, if given).
    """
    try:
        return Path(path).resolve()
    except (RuntimeError, OSError) as exc:
        label = f"`{name}` {path}" if name else str(path)
        reason = "a symbolic link loop" if "loop" in str(exc).lower() or getattr(exc, "errno", None) == 40 else exc
        raise ValueError(f"{label}: cannot be followed ({reason})") from None


def check_output_apart(
    out: str | os.PathLike,
    inputs: dict[str, str | os.PathLike | None],
    *,
    name: str = "out",
    may_be_inside: tuple[str, ...] = (),
) -> None:
    """Refuse an output that is, contains, or lies inside one of the ``inputs`` (``{argument: path}``).

    Replacing such an output would delete or mix with its own input. ``may_be_inside`` names inputs
    an output may sit inside (``beast eval --checkpoint RUN --out RUN/eval``). Checked before
    anything is written.
    """
    target = resolve_path(out, name)
    for arg, given in inputs.items():
        if given is None:
            continue
        source = resolve_path(given, arg)
        if target == source or source.is_relative_to(target):
            how = "is" if target == source else "contains"
            raise ValueError(
                f"`{name}` {out} {how} the input `{arg}` {given}: writing it would replace the input; "
                "choose an output outside it"
            )
        if arg not in may_be_inside and source.is_dir() and target.is_relative_to(source):
            raise ValueError(f"`{name}` {out} lies inside the input `{arg}` {given}; choose an output outside it")


def _lock_holder(fd: int) -> str:
    text = os.pread(fd, 64, 0).decode(errors="replace").strip()
    return text if text.isdigit() else "unknown"


@contextmanager
def exclusive_output(path: str | os.PathLike, *, name: str = "out") -> Iterator[Path]:
    """Hold the lock on writing ``path`` (a file or a folder) for the duration of the block.

    The lock is an OS-level ``flock`` on ``.<name>.lock`` beside ``path``: it is released when its
    process ends, however it ends, so a killed writer never leaves a stale lock. A second writer
    gets one ``ValueError`` naming the holder's pid before it touches anything. Within one
    process the lock is not re-entrant.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lock = path.parent / f".{path.name}.lock"
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666 & ~_umask())
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                os.close(fd)
                raise
            holder = _lock_holder(fd)
            os.close(fd)
            raise ValueError(
                f"`{name}` {path} is being written by another process (pid {holder}); wait for it to finish, "
                "stop it, or choose another output"
            ) from None
        try:  # a holder that just finished removed the file this descriptor opened: take the new one
            current = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            current = False
        if current:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield path
    finally:
        lock.unlink(missing_ok=True)  # while still held, so no one waits on a removed file
        os.close(fd)


@contextmanager
def output_folder(path: str | os.PathLike, *, overwrite: bool = False, name: str = "out") -> Iterator[Path]:
    """A folder for a command's results that holds all of them or, after a failure, none.

    Refuses a non-empty folder unless ``overwrite``. With ``overwrite``, the old contents are moved
    aside and deleted only once the new results are complete; a failure removes what was written
    and puts them back. The folder is locked (:func:`exclusive_output`) while it is written.
    """
    with exclusive_output(path, name=name):
        with _output_folder(path, overwrite=overwrite, name=name) as folder:
            yield folder


@contextmanager
def _output_folder(path: str | os.PathLike, *, overwrite: bool, name: str) -> Iterator[Path]:
    path = check_output_target(path, overwrite=overwrite, name=name)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path)
    existed, aside = path.is_dir(), None
    if existed and any(path.iterdir()):
        aside = temporary_path(path, directory=True)
        os.replace(path, aside)
    elif existed:
        path.rmdir()
    path.mkdir()
    try:
        yield path
    except BaseException:
        shutil.rmtree(path, ignore_errors=True)
        if aside is not None:
            os.replace(aside, path)
        elif existed:
            path.mkdir()
        raise
    if aside is not None:
        shutil.rmtree(aside, ignore_errors=True)


def read_config(pretrained_path: str | os.PathLike, config_name: str) -> tuple[dict[str, Any], Path]:
    """Load ``config_name`` from a folder (or the file itself); return the dict and its folder."""
    path = Path(pretrained_path)
    if path.is_dir():
        path = path / config_name
    if not path.is_file():
        raise ValueError(f"`pretrained_path` expected a folder with {config_name}, got {pretrained_path} (not found)")
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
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


def check_contained(folder: str | os.PathLike, *, root: str | os.PathLike | None = None) -> Path:
    """``folder`` after checking that nothing in it leads outside ``root`` (default: the folder itself).

    A folder from elsewhere (a download, a Hub snapshot) is data: every symbolic link in it must
    resolve to a path inside ``root`` (a Hub snapshot's links point into its repository's
    ``blobs/``, so :func:`beast.hub.resolve_folder` passes the repository's cache folder).
    A link that leads outside raises ``ValueError`` naming it, before any file is read.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return folder
    top = resolve_path(root if root is not None else folder)
    for here, dirs, files in os.walk(folder, followlinks=False):
        for name in (*dirs, *files):
            path = Path(here) / name
            if path.is_symlink():
                target = resolve_path(path)
                if target != top and top not in target.parents:
                    raise ValueError(
                        f"{path}: a link to {target}, outside {top}; a folder may only refer to its own files"
                    )
    return folder
