"""What a fitted :class:`~beast.BeastTokenizer` holds and how its calls are checked (internal).

:class:`FittedState` is the fitted statistics (saved with the tokenizer); :class:`Constants` the
hot path's constants derived from them, converted once per backend, device and dtype;
:func:`numpy_views` runs small CPU-tensor calls on NumPy views; the ``check_*`` helpers check the
arguments of decoding and continuation.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any, TypeVar

import numpy as np
import torch
from numpy.typing import ArrayLike, NDArray

from beast import _arrays as xp
from beast._arrays import Array
from beast._config import check_arg
from beast.normalization import RangeNormalizer

__all__ = ["Constants", "FittedState", "check_duration", "check_init_step", "check_times", "index_of", "numpy_views"]

F = TypeVar("F", bound=Callable[..., Any])


@dataclass
class FittedState:
    normalizer: RangeNormalizer
    control_low: NDArray[np.float64]  # (N, D) normalised units
    control_high: NDArray[np.float64]  # (N, D)

    def to_dict(self) -> dict[str, Any]:
        return {
            "normalizer": self.normalizer.to_dict(),
            "control_low": self.control_low.tolist(),
            "control_high": self.control_high.tolist(),
        }

    @classmethod
    def from_dict(cls, fitted: Any, num_basis: int, action_dim: int) -> FittedState:
        """The state :meth:`to_dict` wrote, checked against the tokenizer's shape (N, D)."""
        try:
            normalizer = RangeNormalizer.from_dict(fitted["normalizer"])
            low = np.asarray(fitted["control_low"], dtype=np.float64)
            high = np.asarray(fitted["control_high"], dtype=np.float64)
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"fitted statistics are corrupt: {exc}") from None
        shape = (num_basis, action_dim)
        if normalizer.low.shape != (action_dim,) or low.shape != shape or high.shape != shape:
            raise ValueError(
                f"fitted statistics expected normalizer ({action_dim},) and bounds {shape}, "
                f"got {normalizer.low.shape}, {low.shape}, {high.shape}; refit after changing the shape"
            )
        if not (np.isfinite(low).all() and np.isfinite(high).all()) or (high < low).any():
            raise ValueError("fitted control-point bounds expected finite values with high >= low")
        return cls(normalizer, low, high)


@dataclass(frozen=True)
class Constants:
    """What encoding and decoding need from the fitted statistics, in one backend, device and float dtype.

    ``W[k]`` (N-k, T), ``G[k]`` (N-k, k) and ``offset[k]`` (N-k, D) fit a chunk with ``k`` fixed
    leading control points; the rest are per-DoF (D,) / per-point (N, D) affine maps between raw
    actions, normalised control points and bins, and the gripper columns of them.
    """

    W: tuple[Array, ...]
    G: tuple[Array, ...]
    offset: tuple[Array, ...]
    inv_half: Array
    q_scale: Array
    q_offset: Array
    bins_scale0: Array
    bins_offset0: Array
    dequant_scale: Array
    dequant_offset: Array
    grip_step: Array
    grip_low: Array
    grip_q_scale: Array
    grip_q_offset: Array
    grip_center: Array  # raw gripper value that normalises to 0
    grip_half: Array  # raw gripper half range: normalised -1 / +1 are centre -/+ half
    grip_off: Array  # raw value of the normalised -1 (centre - half, in this dtype)
    grip_on: Array  # raw value of the normalised +1 (centre + half, in this dtype)
    midpoints: Array  # (T-1,) spline parameters between consecutive steps (gripper switches)
    step_centre: Array  # (T, D) with ``integrate``: what the decoded steps of raw control points lack

    def like(self, x: Array) -> Constants:
        """These constants (float64 NumPy) in the backend, device and float dtype of ``x``."""
        if xp.is_tensor(x):
            import torch

            dtype = x.dtype if x.is_floating_point() else torch.get_default_dtype()

            def convert(a: Any) -> Any:
                return torch.as_tensor(a, dtype=dtype, device=x.device)
        else:
            dtype = x.dtype if x.dtype.kind == "f" else np.dtype(np.float64)

            def convert(a: Any) -> Any:
                return a.astype(dtype)

        values = {}
        for f in fields(self):
            value = getattr(self, f.name)
            values[f.name] = tuple(convert(v) for v in value) if isinstance(value, tuple) else convert(value)
        # exactly what unnormalising -1 and +1 gives in this dtype
        values["grip_off"] = values["grip_center"] - values["grip_half"]
        values["grip_on"] = values["grip_center"] + values["grip_half"]
        return Constants(**values)


def numpy_views(*, integer: bool = False, dtype: bool = False) -> Callable[[F], F]:
    """Run a method's small CPU-tensor calls on NumPy views of its arrays and return a tensor.

    A call whose first array is a CPU tensor of at most :data:`~beast._arrays.SMALL_CALL`
    elements outside autograd (``integer``: of an integer dtype) does the same operations on
    NumPy views, a fraction of torch's per-call cost, and wraps the result with
    ``torch.from_numpy``. ``dtype``: the method takes a ``dtype`` keyword (decode), which becomes
    its NumPy counterpart (torch's default dtype when ``None``); one without it stays in torch.
    """

    def wrap(method: F) -> F:
        @functools.wraps(method)
        def run(self: Any, x: Any, init_action: Any = None, *, init_velocity: Any = None, **kwargs: Any) -> Any:
            for value, name in ((init_action, "init_action"), (init_velocity, "init_velocity")):
                xp.check_has_data(value, name)
            small = xp.small_cpu_views(x, init_action, init_velocity, integer=integer)
            if small is not None and dtype:
                np_dtype = xp.numpy_float_dtype(kwargs.get("dtype"))
                if np_dtype is None:  # a dtype NumPy lacks (bfloat16): torch does it
                    small = None
                else:
                    kwargs = {**kwargs, "dtype": np_dtype}
            if small is not None:
                return torch.from_numpy(method(self, small[0], small[1], init_velocity=small[2], **kwargs))
            return method(self, x, init_action, init_velocity=init_velocity, **kwargs)

        return run  # type: ignore[return-value]

    return wrap


def index_of(dims: list[int]) -> slice | list[int]:
    """``dims`` as a slice when they are consecutive (indexing with a slice is a view, and fast in torch)."""
    if dims and dims == list(range(dims[0], dims[-1] + 1)):
        return slice(dims[0], dims[-1] + 1)
    return dims


def check_init_step(step: Any, seq_len: int) -> int:
    if isinstance(step, bool) or not isinstance(step, (int, np.integer)) or not 0 <= step < seq_len:
        raise ValueError(f"`init_step` expected an int in [0, seq_len = {seq_len}), got {step!r}")
    return int(step)


def check_duration(duration: float | None) -> float:
    if duration is None:
        raise ValueError("`duration` (seconds spanned by one chunk, seq_len / control_hz) is required here")
    return check_arg("duration", duration, float, gt=0)


def check_times(times: ArrayLike) -> NDArray[np.float64]:
    u = np.asarray(xp.to_numpy64(times) if xp.is_tensor(times) else times)
    if u.dtype.kind not in "iuf":
        raise TypeError(f"`times` expected real numbers (spline parameters in [0, 1]), got dtype {u.dtype}")
    u = u.astype(np.float64)
    if u.ndim != 1 or u.size == 0:
        raise ValueError(f"`times` expected a non-empty 1-D array of spline parameters, got shape {u.shape}")
    if not np.isfinite(u).all() or u.min() < 0 or u.max() > 1:
        raise ValueError(
            f"`times` expected finite values in [0, 1], got min {np.nanmin(u):.6g}, max {np.nanmax(u):.6g}"
        )
    return u
