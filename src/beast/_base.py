"""Plumbing every tokenizer shares: config-backed properties and the saved description."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from beast import _arrays as xp
from beast._arrays import Array
from beast._config import check_arg
from beast._io import check_header, read_config, write_json_atomic

CONFIG_NAME = "tokenizer_config.json"


class TokenizerBase:
    """Base of :class:`beast.BeastTokenizer` and the baselines.

    Subclasses set ``config_class`` (a dataclass with ``to_dict``/``from_dict`` and the fields
    ``action_dim``, ``seq_len``, ``vocab_size``), ``self.config`` and ``self._is_fitted``, and
    implement ``_fitted_dict`` and ``_from_description``.
    """

    config_class: ClassVar[type]
    format_version: ClassVar[int] = 1
    config: Any
    _is_fitted: bool

    @property
    def action_dim(self) -> int:
        return self.config.action_dim

    @property
    def seq_len(self) -> int:
        return self.config.seq_len

    @property
    def vocab_size(self) -> int:
        return self.config.vocab_size

    @property
    def is_fitted(self) -> bool:
        """True once ``fit`` ran (or fitted statistics were loaded)."""
        return self._is_fitted

    def _fitted_dict(self) -> dict[str, Any]:
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:
        """Readable description: class tag, format version, config and fitted statistics (or None)."""
        return {
            "tokenizer_class": type(self).__name__,
            "format_version": self.format_version,
            "config": self.config.to_dict(),
            "fitted": self._fitted_dict() if self._is_fitted else None,
        }

    def _save_files(self, directory: Path) -> None:
        """Files besides the config (written first, so a config never points at a missing file)."""

    def save_pretrained(self, save_directory: str | os.PathLike) -> Path:
        """Write ``tokenizer_config.json`` (indent 2, sorted keys) and any other files, atomically."""
        directory = Path(save_directory)
        directory.mkdir(parents=True, exist_ok=True)
        self._save_files(directory)
        write_json_atomic(directory / CONFIG_NAME, self.to_dict())
        return directory / CONFIG_NAME

    def push_to_hub(
        self,
        repo_id: str,
        *,
        private: bool | None = None,
        commit_message: str | None = None,
        token: str | None = None,
        fit_report: dict[str, Any] | None = None,
    ) -> str:
        """Upload what :meth:`save_pretrained` writes (and a model card) to the Hub repo ``repo_id``; return its URL.

        ``fit_report``: what the card says the tokenizer was fitted on (``data``, ``chunks``,
        ``mse``; ``beast tokenizer fit`` writes it as ``fit_report.json``).
        """
        import tempfile

        from beast.hub import push_folder

        with tempfile.TemporaryDirectory() as tmp:
            self._save_for_hub(Path(tmp), fit_report)
            return push_folder(tmp, repo_id, private=private, commit_message=commit_message, token=token)

    def _save_for_hub(self, folder: Path, fit_report: dict[str, Any] | None) -> None:
        self.save_pretrained(folder)

    @classmethod
    def _config_from_description(cls, data: dict[str, Any], overrides: dict[str, Any]) -> Any:
        check_header(data, cls.__name__, cls.format_version)
        if "config" not in data:
            raise ValueError("tokenizer description is missing the key 'config'")
        config = data["config"]
        if not isinstance(config, dict):
            raise TypeError(f"`config` expected a JSON object, got {type(config).__name__} {config!r}")
        return cls.config_class.from_dict({**config, **overrides})

    @classmethod
    def _from_description(cls, data: dict[str, Any], folder: Path, **overrides: Any) -> Any:
        raise NotImplementedError

    @classmethod
    def from_pretrained(
        cls,
        pretrained_path: str | os.PathLike,
        *,
        revision: str | None = None,
        cache_dir: str | os.PathLike | None = None,
        token: str | bool | None = None,
        **overrides: Any,
    ) -> Any:
        """Load what :meth:`save_pretrained` wrote: a folder, its JSON, or a Hub repo id (``org/name``, ``revision``).

        ``overrides`` replace config fields. A repo id goes through the Hugging Face cache
        (:func:`beast.hub.resolve_folder`; ``HF_HUB_OFFLINE=1`` reads the cache only).
        """
        from beast.hub import resolve_folder

        pretrained_path = resolve_folder(pretrained_path, revision=revision, cache_dir=cache_dir, token=token)
        data, folder = read_config(pretrained_path, CONFIG_NAME)
        try:
            return cls._from_description(data, folder, **overrides)
        except (TypeError, ValueError) as exc:
            raise type(exc)(f"{folder / CONFIG_NAME}: {exc}") from None


class VLMIdsMixin:
    """Mapping a fixed-length tokenizer's tokens onto ids of a language model (BEAST, binning)."""

    num_tokens: int
    vocab_size: int

    def to_vlm_ids(self, tokens: ArrayLike | Array, vlm_vocab_size: int, *, offset: int | None = None) -> Array:
        """Map action tokens onto ``vocab_size`` consecutive ids of a language model's vocabulary.

        Parameters
        ----------
        tokens : ints, shape (..., num_tokens)
        vlm_vocab_size : int
            Size of the language model's vocabulary.
        offset : int, optional
            First id used; default ``vlm_vocab_size - vocab_size`` (the last ids, which
            OpenVLA and FAST also overwrite). Token ``v`` maps to ``offset + v``.
        """
        offset = self._vlm_offset(vlm_vocab_size, offset)
        return xp.check_int_tokens(tokens, "tokens", self.num_tokens, self.vocab_size) + offset

    def from_vlm_ids(self, ids: ArrayLike | Array, vlm_vocab_size: int, *, offset: int | None = None) -> Array:
        """Inverse of :meth:`to_vlm_ids`; ids outside the action range raise ``ValueError``.

        Restrict the model's logits to ``offset + [0, vocab_size)`` so this never fails.
        """
        offset = self._vlm_offset(vlm_vocab_size, offset)
        if xp.is_tensor(ids):
            shifted = ids - offset
        else:
            ids = np.asarray(ids)
            if ids.dtype.kind not in "iu":
                raise TypeError(f"`ids` expected integer ids, got dtype {ids.dtype}")
            shifted = ids.astype(np.int64) - offset
        try:
            return xp.check_int_tokens(shifted, "ids - offset", self.num_tokens, self.vocab_size)
        except ValueError as exc:
            raise ValueError(f"`ids` expected action ids in [{offset}, {offset + self.vocab_size}): {exc}") from None

    def _vlm_offset(self, vlm_vocab_size: int, offset: int | None) -> int:
        vlm_vocab_size = check_arg("vlm_vocab_size", vlm_vocab_size, int, ge=1)
        offset = check_arg("offset", offset, int | None, ge=0)
        if vlm_vocab_size < self.vocab_size:
            raise ValueError(f"`vlm_vocab_size` expected >= vocab_size = {self.vocab_size}, got {vlm_vocab_size}")
        offset = vlm_vocab_size - self.vocab_size if offset is None else int(offset)
        if not 0 <= offset <= vlm_vocab_size - self.vocab_size:
            raise ValueError(f"`offset` expected in [0, {vlm_vocab_size - self.vocab_size}], got {offset}")
        return offset
