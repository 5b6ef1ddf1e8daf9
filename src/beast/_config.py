"""One configuration mechanism for every config dataclass: typed fields, ranges, strict ``from_dict``.

A config is a dataclass that inherits :class:`ConfigMixin`. Each field is checked against its
annotation when the dataclass is built (from Python or from a saved dict):

* ``bool`` takes only ``True``/``False`` (never a truthy string or ``1``);
* ``int`` takes integers (not bools); ``float`` takes finite real numbers (ints are converted);
* ``str`` takes strings; ``Literal[...]`` one of its choices;
* ``tuple[X, ...]`` / ``tuple[X, Y]`` take lists or tuples whose items check as ``X`` (JSON
  lists come back as tuples);
* ``X | None`` also takes ``None``;
* a nested config class takes an instance or a mapping (checked by its own ``from_dict``).

Ranges are field metadata (:func:`bounded`). Errors name the field, what was expected and what
came: ``TypeError`` for a wrong type, ``ValueError`` for a value out of range or an unknown key.
Checks that involve several fields stay in each class's ``__post_init__``, after
``super().__post_init__()``.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import math
import numbers
import re
import types
import typing
import warnings
from collections.abc import Mapping
from functools import cache
from typing import Any, Literal, TypeVar, Union

import numpy as np

__all__ = [
    "MAX_IMAGE_SIDE",
    "ConfigMixin",
    "bounded",
    "check_arg",
    "check_fields",
    "config_from_dict",
    "field_docs",
    "field_types",
    "fields_help",
    "parse_value",
]

C = TypeVar("C")

# The largest camera side anything here renders or trains on. MuJoCo's offscreen framebuffer (robosuite grows it
# to any size asked for) is bounded by the GL's renderbuffer limit and by memory: a 20000x20000 frame takes ~2 GB
# and then fails inside MuJoCo ("Offscreen framebuffer is not complete") after a whole physics episode. 4096 is
# far above every benchmark's camera (ALOHA 480x640, Meta-World 480x480, LIBERO 128x128).
MAX_IMAGE_SIDE = 4096

_RANGE = "beast_range"


class RenamedFieldWarning(FutureWarning):
    """A field, option or argument given by its old name; the message names the new one (old ones go in a release)."""


def renamed(old: str, new: str, where: str = "policy") -> None:
    """Warn that ``where.old`` is now ``where.new`` (``where=""``: plain names such as ``--option``)."""
    prefix = f"{where}." if where else ""
    warnings.warn(f"`{prefix}{old}` is now `{prefix}{new}`; the old name goes in the next release",
                  RenamedFieldWarning, stacklevel=3)  # fmt: skip


def renamed_value(old: str, old_value: Any, new: str, new_value: Any) -> Any:
    """The value of an option or argument given by its old name (with a warning naming the new one) or its new one."""
    if old_value is None:
        return new_value
    if new_value is not None:
        raise ValueError(f"`{old}` is the old name of `{new}`: give `{new}` only")
    renamed(old, new, "")
    return old_value


def bounded(
    default: Any = dataclasses.MISSING,
    *,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
) -> Any:
    """A dataclass field whose number (or each number of a tuple) must lie in a range.

    >>> from dataclasses import dataclass
    >>> @dataclass
    ... class Example(ConfigMixin):
    ...     steps: int = bounded(10, ge=1)
    >>> Example(steps=0)
    Traceback (most recent call last):
    ...
    ValueError: `steps` expected an int >= 1, got 0
    """
    return dataclasses.field(default=default, metadata={_RANGE: (ge, gt, le, lt)})


@cache
def field_types(cls: type) -> dict[str, Any]:
    """The resolved annotations of a config dataclass's init fields, by name."""
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls) if f.init}


_DOC_ENTRY = re.compile(r"^(\s*)([A-Za-z_][\w]*(?:\s*,\s*[A-Za-z_][\w]*)*)\s*:\s+(\S.*)$")


@cache
def field_docs(cls: type) -> dict[str, str]:
    """Each init field's description from the class docstring (``name: text`` entries), by name.

    The docstrings of the config classes list their fields as ``name: text`` (or ``a, b: text``
    for fields described together) with continuation lines indented further; those entries are
    the one place a field is documented, and ``--help`` shows them. A field without an entry
    has ``""``. A subclass's entry comes before its bases' (the docstrings are read along the MRO).
    """
    names = set(field_types(cls))
    docs: dict[str, list[str]] = {}
    text = "\n".join(inspect.cleandoc(c.__doc__) for c in cls.__mro__ if c.__dict__.get("__doc__"))
    lines: list[str] = []
    for line in text.splitlines():  # names listed over two lines ("a, b,\n  c: text") as one
        if lines and re.fullmatch(r"\s*[A-Za-z_][\w]*(\s*,\s*[A-Za-z_][\w]*)*\s*,", lines[-1]):
            lines[-1] = f"{lines[-1]} {line.strip()}"
        else:
            lines.append(line)
    current: list[str] | None = None
    indent = 0
    for line in lines:
        match = _DOC_ENTRY.match(line)
        keys = [k.strip() for k in match.group(2).split(",")] if match else []
        if keys and all(k in names for k in keys):
            current, indent = [match.group(3).strip()], len(match.group(1))
            for key in keys:
                docs.setdefault(key, current)
        elif current is not None and line.strip() and len(line) - len(line.lstrip()) > indent:
            current.append(line.strip())
        else:
            current = None
    return {name: " ".join(docs.get(name, [])) for name in field_types(cls)}


def _default_text(f: dataclasses.Field) -> str:
    if f.default is not dataclasses.MISSING:
        value = f.default
    elif f.default_factory is not dataclasses.MISSING:
        value = f.default_factory()
    else:
        return "required"
    plain = _plain(value)
    return json.dumps(plain, default=str) if not isinstance(plain, str) else plain


def fields_help(
    sections: Mapping[str, type],
    *,
    exclude: tuple[str, ...] = (),
    defaults: Mapping[str, Any] | None = None,
    width: int = 100,
) -> list[str]:
    """``--help`` lines for the KEY=VALUE fields of config classes: ``section.field = default  doc``.

    Parameters
    ----------
    sections : mapping
        Dotted prefix (``"train"``, ``"policy.tokenizer"``) to its config dataclass.
    exclude : tuple of str
        Field names left out (a tokenizer's ``action_dim`` and ``seq_len``, set from the data).
    defaults : mapping, optional
        Field name to the default its owner starts from, shown instead of the class's (a
        tokenizer's registered defaults, such as BEAST's ``num_basis``).
    width : int
        Lines longer than this are cut with ``...`` (the docstring says the rest).
    """
    lines: list[str] = []
    for prefix, cls in sections.items():
        docs = field_docs(cls)
        for f in dataclasses.fields(cls):
            if not f.init or f.name not in docs or f.name in exclude:
                continue
            doc = docs[f.name].replace("``", "").split(". ")[0].rstrip(".")
            if defaults is not None and f.name in defaults:
                shown = _plain(defaults[f.name])
                default = shown if isinstance(shown, str) else json.dumps(shown, default=str)
            else:
                default = _default_text(f)
            text = f"  {prefix}.{f.name} = {default}" + (f"  {doc}" if doc else "")
            lines.append(text if len(text) <= width else text[: width - 3] + "...")
    return lines


def _is_union(tp: Any) -> bool:
    return typing.get_origin(tp) in (Union, types.UnionType)


def describe(tp: Any) -> str:
    """What a value of annotation ``tp`` is, for error messages ("an int", "a list of ints", ...)."""
    if tp is Any:
        return "any value"
    if tp is type(None):
        return "None"
    if tp is bool:
        return "a bool (true or false)"
    if tp is int:
        return "an int"
    if tp is float:
        return "a number"
    if tp is str:
        return "a string"
    if _is_union(tp):
        return " or ".join(describe(a) for a in typing.get_args(tp))
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is Literal:
        return f"one of {args!r}"
    if origin in (tuple, list):
        if origin is list or (len(args) == 2 and args[1] is Ellipsis):
            item = describe(args[0]).removeprefix("an ").removeprefix("a ")
            return f"a list of {item}s"
        return f"a list of {len(args)} items ({', '.join(describe(a) for a in args)})"
    if origin is dict or tp is dict:
        return "a mapping"
    return getattr(tp, "__name__", str(tp))


def _got(value: Any) -> str:
    text = repr(value)
    if len(text) > 80:
        text = text[:77] + "..."
    return f"{type(value).__name__} {text}"


class _Mismatch(Exception):
    """The value does not have the annotated type (turned into a TypeError naming the field)."""


class _NotAChoice(Exception):
    """The value has the right type but is none of a ``Literal``'s choices (a ValueError)."""


def _coerce(value: Any, tp: Any) -> Any:
    """``value`` as annotation ``tp`` (lists to tuples, ints to floats, NumPy scalars to Python), or raise."""
    if tp is Any:
        return value
    if tp is type(None):
        if value is None:
            return None
        raise _Mismatch
    if _is_union(tp):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(value, arg)
            except (_Mismatch, _NotAChoice):
                pass
        raise _Mismatch
    if tp is bool:
        if isinstance(value, (bool, np.bool_)):
            return bool(value)
        raise _Mismatch
    if tp is int:
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
            raise _Mismatch
        return int(value)
    if tp is float:
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
            raise _Mismatch
        return float(value)
    if tp is str:
        if isinstance(value, str):
            return value
        raise _Mismatch
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is Literal:
        for choice in args:
            if type(value) is type(choice) and value == choice:
                return choice
        if any(type(value) is type(choice) for choice in args):
            raise _NotAChoice
        raise _Mismatch
    if origin in (tuple, list):
        if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, (list, tuple, np.ndarray)):
            raise _Mismatch
        items = list(value)
        if origin is list or (len(args) == 2 and args[1] is Ellipsis):
            out = [_coerce(v, args[0]) for v in items]
        else:
            if len(items) != len(args):
                raise _Mismatch
            out = [_coerce(v, a) for v, a in zip(items, args, strict=True)]
        return tuple(out) if origin is tuple else out
    if origin is dict or tp is dict:
        if isinstance(value, Mapping):
            return dict(value)
        raise _Mismatch
    if isinstance(tp, type) and issubclass(tp, ConfigMixin):  # a nested config: its own checks, its own errors
        if isinstance(value, tp):
            return value
        if isinstance(value, Mapping):
            return tp.from_dict(value)
        raise _Mismatch
    if isinstance(tp, type):
        if isinstance(value, tp):
            return value
        raise _Mismatch
    return value  # an annotation this module does not check


def _numbers(value: Any) -> list[float]:
    if isinstance(value, (tuple, list)):
        return [v for item in value for v in _numbers(item)]
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return [value]
    return []


def check_value(name: str, value: Any, tp: Any, bounds: tuple | None = None) -> Any:
    """Check one field; return its value in canonical form (tuples, Python scalars)."""
    try:
        value = _coerce(value, tp)
    except _Mismatch:
        raise TypeError(f"`{name}` expected {describe(tp)}, got {_got(value)}") from None
    except _NotAChoice:
        raise ValueError(f"`{name}` expected {describe(tp)}, got {value!r}") from None
    except (TypeError, ValueError) as exc:  # a nested config's own message, under this field's name
        raise type(exc)(f"`{name}`: {exc}") from None
    nums = _numbers(value)
    for v in nums:
        if isinstance(v, float) and not math.isfinite(v):
            raise ValueError(f"`{name}` expected a finite number, got {value!r}")
    if bounds is not None:
        ge, gt, le, lt = bounds
        parts = [f">= {ge}" if ge is not None else "", f"> {gt}" if gt is not None else ""]
        parts += [f"<= {le}" if le is not None else "", f"< {lt}" if lt is not None else ""]
        for v in nums:
            if (
                (ge is not None and v < ge)
                or (gt is not None and v <= gt)
                or (le is not None and v > le)
                or (lt is not None and v >= lt)
            ):
                kind = describe(tp).split(" or None")[0]
                raise ValueError(f"`{name}` expected {kind} {' and '.join(p for p in parts if p)}, got {value!r}")
    return value


def check_arg(
    name: str,
    value: Any,
    tp: Any,
    *,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
) -> Any:
    """Check a function argument as a config field is checked; return it in canonical form.

    >>> check_arg("offset", "1", int | None)
    Traceback (most recent call last):
    ...
    TypeError: `offset` expected an int or None, got str '1'
    """
    return check_value(name, value, tp, (ge, gt, le, lt))


def check_fields(config: Any) -> None:
    """Check (and canonicalise in place) every init field of a config dataclass against its annotation."""
    for f in dataclasses.fields(config):
        if not f.init:
            continue
        tp = field_types(type(config))[f.name]
        value = check_value(f.name, getattr(config, f.name), tp, f.metadata.get(_RANGE))
        object.__setattr__(config, f.name, value)  # frozen dataclasses too


def config_from_dict(cls: type[C], data: Any, *, source: str | None = None) -> C:
    """``cls(**data)`` for a config dataclass, strictly: a mapping with known keys and typed values.

    Parameters
    ----------
    cls : dataclass type
    data : mapping
        Field names to values (JSON lists are accepted for tuples).
    source : str, optional
        Where ``data`` came from (a file's path); it prefixes every error message.
    """
    prefix = f"{source}: " if source else ""
    if not isinstance(data, Mapping):
        raise TypeError(f"{prefix}`config` of {cls.__name__} expected a mapping (JSON object), got {_got(data)}")
    known = set(field_types(cls))
    bad = [k for k in data if not isinstance(k, str)]
    unknown = sorted(set(data) - known - set(bad))
    if bad or unknown:
        raise ValueError(
            f"{prefix}{cls.__name__} got unknown keys {sorted(map(str, bad)) + unknown}; known: {sorted(known)}"
        )
    try:
        return cls(**data)
    except (TypeError, ValueError) as exc:
        if not source:
            raise
        raise type(exc)(f"{prefix}{exc}") from None


def _plain(value: Any) -> Any:
    if isinstance(value, ConfigMixin):
        return value.to_dict()
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, list):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


class ConfigMixin:
    """``__post_init__`` type and range checks, ``to_dict`` (JSON-ready) and a strict ``from_dict``."""

    def __post_init__(self) -> None:
        check_fields(self)

    def to_dict(self) -> dict[str, Any]:
        """The fields as plain JSON values (tuples become lists)."""
        return {f.name: _plain(getattr(self, f.name)) for f in dataclasses.fields(self)}  # type: ignore[arg-type]

    @classmethod
    def from_dict(cls: type[C], data: Mapping[str, Any], *, source: str | None = None) -> C:
        """Build from what :meth:`to_dict` wrote; unknown keys and mistyped values raise, naming the field."""
        return config_from_dict(cls, data, source=source)


def check_quantiles(low: float, high: float) -> None:
    if not 0 <= low < high <= 1:
        raise ValueError(f"`low_quantile`, `high_quantile` expected 0 <= low < high <= 1, got {low}, {high}")


def _accepts_str(tp: Any) -> bool:
    if tp is str or tp is Any:
        return True
    args = typing.get_args(tp)
    if typing.get_origin(tp) is typing.Literal:
        return any(isinstance(a, str) for a in args)
    return any(_accepts_str(a) for a in args) if args and typing.get_origin(tp) not in (tuple, list) else False


def parse_value(text: str, tp: Any) -> Any:
    """The text of a ``KEY=VALUE`` override as a value for annotation ``tp`` (the config then checks it).

    ``null`` / ``none`` is None; a field that takes strings keeps the text as it is (quote it as
    JSON to pass ``"null"``); a tuple field takes a JSON list or comma-separated items; anything
    else is read as a JSON literal, or kept as text for the config to reject with its type.
    """
    if text.strip().lower() in ("null", "none"):
        return None
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin not in (tuple, list) and args and origin is not typing.Literal:  # X | None
        inner = [a for a in args if a is not type(None)]
        if len(inner) == 1:
            return parse_value(text, inner[0])
    if _accepts_str(tp):
        if text.startswith('"'):
            try:
                return json.loads(text)
            except json.JSONDecodeError:
                return text
        return text
    if origin in (tuple, list):
        if text.strip().startswith("["):
            try:
                return json.loads(text)
            except json.JSONDecodeError:
                return text
        item = args[0] if args else Any
        return [parse_value(part.strip(), item) for part in text.split(",")] if text.strip() else []
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text
