"""Checks shared by the tokenizer configuration dataclasses."""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

import numpy as np

C = TypeVar("C")


def check_ints(config: Any, minimums: dict[str, int]) -> None:
    """Each named field must be an int (not bool) of at least its minimum."""
    for name, minimum in minimums.items():
        value = getattr(config, name)
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise TypeError(f"`{name}` expected an int, got {type(value).__name__} {value!r}")
        if value < minimum:
            raise ValueError(f"`{name}` expected >= {minimum}, got {value}")


def check_quantiles(low: float, high: float) -> None:
    if not 0 <= low < high <= 1:
        raise ValueError(f"`low_quantile`, `high_quantile` expected 0 <= low < high <= 1, got {low}, {high}")


def config_from_dict(cls: type[C], data: dict[str, Any], tuple_fields: tuple[str, ...] = ()) -> C:
    """``cls(**data)`` that names unknown keys and turns JSON lists back into tuples."""
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f"`config` has unknown keys {unknown}; expected a subset of {sorted(known)}")
    data = {k: tuple(v) if k in tuple_fields else v for k, v in data.items()}
    return cls(**data)
