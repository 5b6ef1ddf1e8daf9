"""Input checks and the few operations that differ between NumPy and torch.

Public entry points call the ``check_*`` helpers once; everything behind them trusts its
inputs. Arrays are summarised in messages (shape, min/max, first bad index), never dumped.
"""

from __future__ import annotations

import math
import operator
from collections import OrderedDict
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
import torch

Array = np.ndarray | torch.Tensor


def is_tensor(x: Any) -> bool:
    return isinstance(x, torch.Tensor)


def numpy_view(x: Array) -> Array:
    """A CPU tensor outside autograd as a NumPy array on the same memory (writes show through); anything else as is.

    For small operations NumPy's per-call cost is a fraction of torch's, and the results of
    elementwise float arithmetic are the same bit for bit.
    """
    if isinstance(x, torch.Tensor) and x.device.type == "cpu" and not x.requires_grad:
        return x.numpy()
    return x


# Up to this many elements, a call on CPU tensors runs on NumPy views of them: torch's fixed cost
# of several microseconds an operation would otherwise dominate (a control step is batch 1).
SMALL_CALL = 8192
_NUMPY_FLOATS = {torch.float32: np.float32, torch.float64: np.float64}


def small_cpu_views(primary: Any, *others: Any, integer: bool = False) -> list[Any] | None:
    """NumPy views of a small call's tensors, or None where the call should stay in torch.

    ``primary`` must be a CPU tensor outside autograd with at most :data:`SMALL_CALL`
    elements, of an integer dtype if ``integer`` else float32 / float64 (others go to torch,
    which names the problem); ``others`` may be anything but tensors elsewhere or in autograd.
    """
    if not (isinstance(primary, torch.Tensor) and primary.device.type == "cpu" and not primary.requires_grad):
        return None
    if primary.numel() > SMALL_CALL:
        return None
    if integer:
        if primary.dtype.is_floating_point or primary.dtype.is_complex or primary.dtype == torch.bool:
            return None
    elif primary.dtype not in _NUMPY_FLOATS:
        return None
    views = [primary.numpy()]
    for x in others:
        if isinstance(x, torch.Tensor):
            if x.device.type != "cpu" or x.requires_grad:
                return None
            x = x.numpy()
        views.append(x)
    return views


def numpy_float_dtype(dtype: Any) -> Any:
    """The NumPy dtype of a float32 / float64 torch dtype (None: torch's default); None if it has none."""
    return _NUMPY_FLOATS.get(torch.get_default_dtype() if dtype is None else dtype)


def check_has_data(x: Any, name: str) -> None:
    """Refuse a tensor without data (on PyTorch's ``meta`` device), naming the argument and the device."""
    if is_tensor(x) and x.device.type == "meta":
        raise ValueError(
            f"`{name}` expected a tensor with data (on cpu, cuda, ...), got one on the 'meta' device, which has "
            "shapes only: load or initialise its values first"
        )


def as_float_array(x: Any, name: str) -> Array:
    """Return ``x`` as a floating NumPy array or tensor; lists and integer arrays become float64."""
    if is_tensor(x):
        check_has_data(x, name)
        if not (x.is_floating_point()):
            raise TypeError(f"`{name}` expected a floating-point tensor, got dtype {x.dtype}")
        if x.dtype in (torch.float16, torch.bfloat16):
            raise TypeError(
                f"`{name}` expected float32 or float64, got {x.dtype}; cast with .float() first "
                "(half precision cannot resolve 256 quantization levels reliably)"
            )
        return x
    if isinstance(x, np.ndarray) and x.dtype in (np.float32, np.float64):
        return x
    try:
        arr = np.asarray(x)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"`{name}` expected an array of numbers, got {type(x).__name__}") from exc
    if arr.dtype.kind not in "biuf":
        raise TypeError(f"`{name}` expected an array of numbers, got dtype {arr.dtype}")
    return arr.astype(np.float64)


def check_finite(x: Array, name: str) -> None:
    """Raise ``ValueError`` saying how many values are NaN/inf and where the first one is."""
    # One reduction decides; NaN and inf always reach the sum (a finite overflow only costs
    # the detailed scan below, which then finds nothing).
    if math.isfinite(float((x.detach() if is_tensor(x) else x).sum())):
        return
    bad = ~(torch.isfinite(x) if is_tensor(x) else np.isfinite(x))
    count = int(bad.sum())
    if count == 0:
        return
    first = tuple(int(i) for i in (torch.nonzero(bad)[0] if is_tensor(x) else np.argwhere(bad)[0]))
    raise ValueError(f"`{name}` expected finite values, got {count} NaN or inf (first at index {first})")


def check_trailing_shape(x: Array, name: str, trailing: tuple[int, ...], symbols: str) -> tuple[int, ...]:
    """Check that ``x`` ends in ``trailing``; return its leading (batch) shape."""
    k = len(trailing)
    if x.ndim < k or tuple(x.shape[x.ndim - k :]) != trailing:
        raise ValueError(
            f"`{name}` expected shape (..., {', '.join(map(str, trailing))}) {symbols}, got {tuple(x.shape)}"
        )
    return tuple(x.shape[: x.ndim - k])


def check_int_tokens(tokens: Any, name: str, length: int, vocab_size: int) -> Array:
    """Return integer tokens of shape (..., length) with every value in [0, vocab_size)."""
    if is_tensor(tokens):
        check_has_data(tokens, name)
        if tokens.dtype.is_floating_point or tokens.dtype.is_complex or tokens.dtype == torch.bool:
            raise TypeError(f"`{name}` expected an integer tensor, got dtype {tokens.dtype}")
    else:
        tokens = np.asarray(tokens)
        if tokens.dtype.kind not in "iu":
            raise TypeError(f"`{name}` expected integer tokens, got dtype {tokens.dtype}")
    check_trailing_shape(tokens, name, (length,), "(batch..., num_tokens)")
    if tokens.numel() if is_tensor(tokens) else tokens.size:
        lo, hi = int(tokens.min()), int(tokens.max())
        if lo < 0 or hi >= vocab_size:
            flat = tokens.reshape(-1, length)
            bad = (flat < 0) | (flat >= vocab_size)
            row = int((torch.nonzero(bad.any(1)) if is_tensor(bad) else np.argwhere(bad.any(1)))[0, 0])
            raise ValueError(f"`{name}` expected ints in [0, {vocab_size}), got min {lo}, max {hi} (batch row {row})")
    return tokens


def fit_input(actions: Any, seq_len: int, action_dim: int) -> tuple[np.ndarray, np.ndarray]:
    """Validate training actions; return them as float64 and as a (S, D) table of samples.

    ``actions`` is (B, T, D) chunks or (S, D) consecutive actions with ``S >= seq_len``.
    """
    x = to_numpy64(as_float_array(actions, "actions"))
    if x.ndim == 3 and x.shape[1:] == (seq_len, action_dim) and x.shape[0] > 0:
        samples = x.reshape(-1, action_dim)
    elif x.ndim == 2 and x.shape[1] == action_dim and x.shape[0] >= seq_len:
        samples = x
    else:
        raise ValueError(
            f"`actions` expected shape (B, {seq_len}, {action_dim}) with B >= 1, or (S, {action_dim}) with "
            f"S >= seq_len = {seq_len} consecutive steps, got {x.shape}"
        )
    check_finite(x, "actions")
    return x, samples


# Chunks handled per batch while fitting on a long trajectory, to keep memory flat on large datasets.
FIT_BATCH = 8192


def iter_chunks(x: np.ndarray, seq_len: int, batch: int = FIT_BATCH) -> Iterator[np.ndarray]:
    """Chunks (b, T, D) of ``x``: given chunks (B, T, D), or every window of consecutive rows of (S, D)."""
    if x.ndim == 3:
        for start in range(0, x.shape[0], batch):
            yield x[start : start + batch]
        return
    windows = np.lib.stride_tricks.sliding_window_view(x, seq_len, axis=0)  # (S-T+1, D, T)
    for start in range(0, windows.shape[0], batch):
        yield np.ascontiguousarray(windows[start : start + batch].transpose(0, 2, 1))


def quantize_(x: Array, low: float, high: float, *, floor: bool = False) -> Array:
    """Round half to even (or floor), clip to [low, high] in place (``x`` is scratch); return int64."""
    if is_tensor(x):
        return (x.floor_() if floor else x.round_()).clamp_(low, high).to(torch.int64)
    (np.floor if floor else np.rint)(x, out=x)
    np.clip(x, low, high, out=x)
    return x.astype(np.int64)


def empty_float(like: Array, dtype: Any = None) -> Array:
    """An empty float array on ``like``'s backend and device: ``dtype``, or float64 / torch's default."""
    if is_tensor(like):
        return torch.empty(0, dtype=dtype or torch.get_default_dtype(), device=like.device)
    return np.empty(0, dtype=dtype or np.float64)


def as_float_like(x: Array, dtype: Any = None) -> Array:
    """``x`` (e.g. integer tokens) converted to the float dtype of :func:`empty_float`."""
    target = empty_float(x, dtype)
    return x.to(target.dtype) if is_tensor(x) else x.astype(target.dtype)


def affine_(x: Array, scale: Array | float, offset: Array) -> Array:
    """``x * scale + offset`` in place (``x`` is scratch); returns ``x``."""
    if is_tensor(x):
        return (x if isinstance(scale, float) and scale == 1.0 else x.mul_(scale)).add_(offset)
    if not (isinstance(scale, float) and scale == 1.0):
        x *= scale
    x += offset
    return x


def where(cond: Array, a: Any, b: Any) -> Array:
    return torch.where(cond, a, b) if is_tensor(cond) else np.where(cond, a, b)


def astype_like(x: Array, like: Array) -> Array:
    return x.to(like.dtype) if is_tensor(x) else x.astype(like.dtype)


def cat(parts: list[Array], axis: int) -> Array:
    return torch.cat(parts, dim=axis) if is_tensor(parts[0]) else np.concatenate(parts, axis=axis)


def available_device(name: str, local_rank: int = 0, argument: str = "device") -> torch.device:
    """The torch device ``name`` names ("auto": this process's GPU if there is one, else the CPU), checked usable here.

    A GPU without an index is this process's (``local_rank``). A device this torch build or
    machine lacks raises ``ValueError`` naming ``argument``.
    """
    if name == "auto":
        return torch.device(f"cuda:{local_rank}" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(name)
    except (RuntimeError, TypeError):
        raise ValueError(f"`{argument}` expected 'auto', 'cpu', 'cuda', 'cuda:<index>', ..., got {name!r}") from None
    if device.type == "cuda":
        count = torch.cuda.device_count() if torch.cuda.is_available() else 0
        if count == 0:
            raise ValueError(
                f"`{argument}` {name!r}: no CUDA GPU is usable here (torch {torch.__version__}); use 'cpu'"
            )
        index = local_rank if device.index is None else device.index
        if index >= count:
            raise ValueError(f"`{argument}` {name!r}: GPU {index} asked for, {count} available")
        return torch.device("cuda", index)
    if device.type == "mps" and not torch.backends.mps.is_available():
        raise ValueError(f"`{argument}` {name!r}: this torch build or machine has no MPS device")
    if device.type != "cpu":
        try:
            torch.empty(0, device=device)
        except (RuntimeError, AssertionError) as exc:
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0][:200]
            raise ValueError(f"`{argument}` {name!r} is not usable here: {first}") from None
    return device


def to_numpy64(x: Array) -> np.ndarray:
    return x.detach().cpu().double().numpy() if is_tensor(x) else np.asarray(x, dtype=np.float64)


class ConstantCache:
    """Float64 NumPy constants converted once per (device, dtype) for the inputs that use them."""

    def __init__(self, max_entries: int = 64) -> None:
        self._entries: OrderedDict[tuple, Array] = OrderedDict()
        self._max = max_entries

    def get(self, key: tuple, like: Array, make: Any) -> Array:
        """Return ``make()`` (a float64 ndarray) in the backend, device and float dtype of ``like``."""
        if is_tensor(like):
            dtype = like.dtype if like.is_floating_point() else torch.get_default_dtype()
            full = (key, like.device, dtype)
        else:
            dtype = like.dtype if like.dtype.kind == "f" else np.dtype(np.float64)
            full = (key, None, dtype)
        hit = self._entries.get(full)
        if hit is None:
            value = make()
            hit = torch.as_tensor(value, dtype=dtype, device=like.device) if is_tensor(like) else value.astype(dtype)
            self._entries[full] = hit
            if len(self._entries) > self._max:
                self._entries.popitem(last=False)
        else:
            self._entries.move_to_end(full)
        return hit


# ---------------------------------------------------------------- what FAST users pass (the processors)
def optional_int(value: Any, name: str, minimum: int = 1) -> int | None:
    """``value`` as an int (Python or NumPy integer, or a whole float such as 50.0), or ``None``; else one error."""
    if value is None:
        return None
    if isinstance(value, (bool, np.bool_)):
        raise TypeError(f"`{name}` expected an int >= {minimum}, got {value!r}")
    if isinstance(value, (float, np.floating)) and float(value).is_integer():
        value = int(value)
    try:
        number = operator.index(value)
    except TypeError:
        raise TypeError(f"`{name}` expected an int >= {minimum}, got {type(value).__name__} {value!r:.40}") from None
    if number < minimum:
        raise ValueError(f"`{name}` expected an int >= {minimum}, got {number}")
    return number


def check_finite_as(x: np.ndarray, name: str) -> None:
    bad = ~np.isfinite(x)
    if bad.any():
        first = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"`{name}` expected finite values, got {int(bad.sum())} NaN or inf (first at index {first})")


def to_float64_numpy(x: Any, name: str) -> np.ndarray:
    """``x`` (array, tensor on any device and of any float or int type, nested lists) as a float64 NumPy array."""
    if x is None:
        raise TypeError(f"`{name}` expected an array of numbers, got None")
    if hasattr(x, "detach"):
        check_has_data(x, name)
        x = x.detach().cpu()
        if x.is_floating_point() or x.is_complex():
            x = x.double()  # bfloat16 / float16 have no NumPy type; every value converts exactly
        x = x.numpy()
    if isinstance(x, (str, bytes)):
        raise TypeError(f"`{name}` expected an array of numbers, got {type(x).__name__}")
    try:
        out = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        kind = f"a ragged or non-numeric {type(x).__name__}" if isinstance(x, (list, tuple, np.ndarray)) else \
            type(x).__name__  # fmt: skip
        raise TypeError(f"`{name}` expected an array of numbers, got {kind}") from None
    if np.iscomplexobj(x if isinstance(x, np.ndarray) else out):
        raise TypeError(f"`{name}` expected real numbers, got complex values")
    return out


def _scalar_like(x: Any) -> bool:
    """A single number: a Python or NumPy number, or a 0-d array or tensor."""
    if isinstance(x, (bool, np.bool_)):
        return False
    if isinstance(x, (int, float, np.integer, np.floating)):
        return True
    return (isinstance(x, np.ndarray) or hasattr(x, "detach")) and getattr(x, "ndim", None) == 0


def _row_like(x: Any) -> bool:
    """One token row: a list or tuple, or an array or tensor with at least one axis."""
    if isinstance(x, (list, tuple)):
        return True
    return (isinstance(x, np.ndarray) or hasattr(x, "detach")) and getattr(x, "ndim", 0) >= 1


def _row_values(row: Any) -> np.ndarray | None:
    """A row's ids as a flat float64 array, or ``None`` when they are not numbers."""
    if hasattr(row, "detach"):
        row = row.detach().cpu()
        row = (row.double() if row.is_floating_point() else row).numpy()
    try:
        values = np.asarray(row, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        return None
    return values


def token_rows(tokens: Any, name: str = "tokens") -> list[np.ndarray | None]:
    """The rows of a token batch as FAST users pass it, one flat float64 array each (``None``: not numbers).

    Accepted, with the number of rows they mean: a 2-D array or tensor (B, L) -> B; a 1-D one,
    a list of numbers -> 1; a list or tuple of rows (lists, arrays, tensors, of any lengths) or a
    ragged object array -> one per element; an empty list, tuple or (0, L) array -> 0. Anything
    else (``None``, a string, a number, a 3-D array, rows mixed with numbers) raises one
    ``TypeError`` / ``ValueError`` naming ``name``.
    """
    expected = "token lists: (B, L) or (L,) integers, or a list of B rows"
    if tokens is None or isinstance(tokens, (str, bytes, dict)) or _scalar_like(tokens):
        raise TypeError(f"`{name}` expected {expected}, got {type(tokens).__name__} {tokens!r:.40}")
    if hasattr(tokens, "detach"):
        tokens = tokens.detach().cpu()
        tokens = (tokens.double() if tokens.is_floating_point() else tokens).numpy()
    if isinstance(tokens, np.ndarray) and tokens.dtype != object:
        if tokens.dtype.kind not in "iufb":
            raise TypeError(f"`{name}` expected {expected}, got an array of dtype {tokens.dtype}")
        if tokens.ndim not in (1, 2):
            raise ValueError(f"`{name}` expected {expected}, got shape {tokens.shape}")
        tokens = tokens[None] if tokens.ndim == 1 else tokens
        return [row.astype(np.float64) for row in tokens]
    if isinstance(tokens, np.ndarray):  # an object array: ragged rows (1-D), or one row of boxed numbers
        if tokens.ndim != 1:
            raise ValueError(f"`{name}` expected {expected}, got an object array of shape {tokens.shape}")
        tokens = list(tokens)
    if not isinstance(tokens, Sequence):
        raise TypeError(f"`{name}` expected {expected}, got {type(tokens).__name__}")
    items = list(tokens)
    if all(_scalar_like(t) for t in items):
        return [_row_values(items)] if items else []
    if all(_row_like(t) for t in items):
        return [_row_values(t) for t in items]
    kinds = sorted({type(t).__name__ for t in items})
    if not all(_scalar_like(t) or _row_like(t) for t in items):
        raise TypeError(f"`{name}` expected {expected}, got a {type(tokens).__name__} of {', '.join(kinds)}")
    raise ValueError(f"`{name}` expected {expected}, got a {type(tokens).__name__} mixing {', '.join(kinds)}")
