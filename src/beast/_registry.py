"""A name -> entry mapping whose built-in entries are registered on first access (the package's registries)."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from typing import Generic, TypeVar

T = TypeVar("T")

__all__ = ["LazyRegistry"]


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

    def __getitem__(self, name: str) -> T:
        self._load()
        return self._entries[name]

    def __iter__(self) -> Iterator[str]:
        self._load()
        return iter(self._entries)

    def __len__(self) -> int:
        self._load()
        return len(self._entries)

    def __repr__(self) -> str:
        return f"{self._label}({sorted(self)})"
