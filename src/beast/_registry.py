"""The package's one registry mechanism: a name -> entry mapping, and the one lazy ``"module:attribute"`` loader.

Policies, tokenizers, benchmarks and checkpoint policy factories are each a :class:`LazyRegistry`;
an entry may be ``"module:attribute"`` text written in this package's code (never read from a
file), imported by :func:`load_attribute` when the entry is first used.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterator, Mapping
from typing import Any, Generic, TypeVar

T = TypeVar("T")

__all__ = ["LazyRegistry", "load_attribute"]


def load_attribute(path: str) -> Any:
    """The object ``"module:attribute"`` names (for registry entries the package's code writes, imported on use)."""
    module, sep, attr = path.partition(":")
    if not sep or not module or not attr:
        raise ValueError(f"expected 'module:attribute', got {path!r}")
    return getattr(importlib.import_module(module), attr)


class LazyRegistry(Mapping[str, T], Generic[T]):
    """Entries by name; ``load_builtins()`` runs once, on the first read or addition, and may call :meth:`add`.

    Registering a name again replaces it. ``label`` names the registry in its ``repr``.
    """

    def __init__(self, label: str, load_builtins: Callable[[], None]) -> None:
        self._label, self._load_builtins = label, load_builtins
        self._entries: dict[str, T] = {}
        self._loaded = False

    def _load(self) -> None:
        if not self._loaded:
            self._loaded = True
            self._load_builtins()

    def add(self, name: str, entry: T) -> None:
        self._load()
        self._entries[name] = entry

    __setitem__ = add

    def __delitem__(self, name: str) -> None:
        self._load()
        del self._entries[name]

    def __getitem__(self, name: str) -> T:
        self._load()
        return self._entries[name]

    def __iter__(self) -> Iterator[str]:
        self._load()
        return iter(self._entries)

    def __len__(self) -> int:
        self._load()
        return len(self._entries)

    def resolve(self, name: str, build: Callable[[Any], T] | None = None) -> T:
        """The entry ``name``, a ``"module:attribute"`` entry imported (then ``build`` applied) and kept."""
        entry = self[name]
        if isinstance(entry, str):
            entry = load_attribute(entry)
            entry = build(entry) if build is not None else entry
            self._entries[name] = entry
        return entry

    def __repr__(self) -> str:
        return f"{self._label}({sorted(self)})"
