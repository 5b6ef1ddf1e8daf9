"""Continuing executed actions with a BEAST chunk: the first control points fixed, or the least change (internal).

The part of :class:`~beast.BeastTokenizer` that makes a chunk continue what the robot did: the
leading control points fixed to the last executed action (and velocity) when encoding and
decoding (``init_action``, ``init_velocity``), and the closed-form least change that makes a
decoded chunk pass through a committed action, with its velocity, at a later step
(``init_step``, :meth:`~ContinuationMixin.continue_actions`: real-time chunking). The math is
:func:`beast.bspline.continuation_operator` and :func:`beast.bspline.continue_control_points`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from numpy.typing import ArrayLike, NDArray

from beast import _arrays as xp
from beast._arrays import Array
from beast._tokenizer_state import check_duration, check_init_step, numpy_views
from beast.bspline import continuation_operator, continue_control_points, design_matrix

__all__ = ["ContinuationMixin"]


class ContinuationMixin:
    """The continuation methods of :class:`~beast.BeastTokenizer` (which provides ``config``, the fitted
    constants, the basis and the DoF indices they read)."""

    config: Any
    _cache: Any
    _times: NDArray[np.float64]
    _joint_at: Any
    _grip: list[int]
    _grip_at: Any
    _start_slope: NDArray[np.float64] | None

    @numpy_views()
    def continue_actions(
        self,
        actions: ArrayLike | Array,
        init_action: ArrayLike | Array | None = None,
        *,
        init_velocity: ArrayLike | Array | None = None,
        init_step: int = 0,
        duration: float | None = None,
    ) -> Array:
        """A decoded chunk (..., T, D) made to continue committed actions exactly, with the least change to its splines.

        For real-time chunking: a chunk that takes over ``d = init_step`` steps after it was
        requested must agree with the last committed action (C0) and its velocity (C1) at its
        ``d``-th step (``u = d / T``). With ``P`` the chunk's control points (recovered exactly
        from ``actions``, which lie in the spline's span) and ``A`` the rows of the basis and
        of its derivative at ``u``, the new control points are
        ``P + A.T (A A.T)^-1 (c - A P)`` per DoF: the closest to ``P`` that meet the
        constraints ``c``. Gripper DoFs are left as they are. The arguments are those of
        :meth:`decode` (``init_action`` at ``init_step``; ``init_velocity`` in raw units per
        second, with ``duration``). Batched; NumPy in, NumPy out; a tensor in, a tensor out
        on its device and dtype.

        Returns
        -------
        actions : shape (..., T, D), the corrected chunk at :attr:`times`.
        """
        c = self.config
        if c.integrate:
            raise ValueError("continue_actions does not apply to a tokenizer with integrate=True")
        x = xp.as_float_array(actions, "actions")
        batch = xp.check_trailing_shape(x, "actions", (c.seq_len, c.action_dim), "(batch..., seq_len, action_dim)")
        xp.check_finite(x, "actions")
        if init_action is None:
            raise ValueError("`init_action` (the last committed action) is required")
        flat = x.reshape(-1, c.seq_len, c.action_dim)
        fit = self._cache.get(("fit", c.seq_len), flat, lambda: np.linalg.pinv(self._basis_np(self._times)))  # (N, T)
        ctrl = fit @ flat  # (B, N, D) raw: the chunk lies in the span, so this recovers its control points
        step = check_init_step(init_step, c.seq_len)
        if step == 0:
            fixed = self._fixed_raw(ctrl, batch, init_action, init_velocity, duration)
            for k, value in enumerate(fixed):
                ctrl[:, k, self._joint_at] = value[:, self._joint_at]
        else:
            self._continue_at_(ctrl, batch, init_action, init_velocity, step, duration)
        out = self._basis(self._times, 0, ctrl) @ ctrl
        if self._grip:  # grippers are not splines: as they came
            out[..., self._grip_at] = flat[..., self._grip_at]
        return out.reshape(*batch, c.seq_len, c.action_dim)

    def _basis_np(self, u: NDArray[np.float64], derivative: int = 0) -> NDArray[np.float64]:
        return design_matrix(u, self.config.num_basis, self.config.degree, derivative=derivative)

    def _continue_at_(
        self, ctrl: Array, batch: tuple[int, ...], init_action: Any, init_velocity: Any, step: int, duration: Any
    ) -> None:
        """Move the joint control points of raw ``ctrl`` (B, N, D) in place so the curve meets C0 (/C1) at ``step``."""
        c = self.config
        step = check_init_step(step, c.seq_len)
        if init_action is None:
            raise ValueError("`init_step` needs `init_action` (the last committed action) as well")
        targets = [self._check_vector(init_action, "init_action", batch, ctrl)]
        if init_velocity is not None:
            if c.degree < 1:
                raise ValueError(f"`init_velocity` needs degree >= 1, got degree {c.degree}")
            # d/du: seconds per u is the duration
            targets.append(self._check_vector(init_velocity, "init_velocity", batch, ctrl) * check_duration(duration))
        A, M = continuation_operator(step / c.seq_len, c.num_basis, c.degree, velocity=init_velocity is not None)
        A_, M_ = (self._cache.get(("continue", step, len(targets), name), ctrl, lambda m=m: m) for name, m in
                  (("A", A), ("M", M)))  # fmt: skip
        j = self._joint_at
        target = (torch.stack if xp.is_tensor(ctrl) else np.stack)(targets, 1)[:, :, j]  # (B, k, J)
        ctrl[:, :, j] = continue_control_points(ctrl[:, :, j], A_, M_, target)

    def _fixed_raw(
        self, like: Array, batch: tuple[int, ...], init_action: Any, init_velocity: Any, duration: float | None
    ) -> list[Array]:
        """Fixed leading control points in raw units, each (B, D): ``[c0]`` or ``[c0, c1]``."""
        if self.config.integrate and (init_action is not None or init_velocity is not None):
            raise ValueError(
                "`init_action` / `init_velocity` do not apply to a tokenizer with integrate=True (its path starts "
                "at 0 by construction); leave them out"
            )
        if init_action is None:
            if init_velocity is not None:
                raise ValueError("`init_velocity` needs `init_action` as well")
            return []
        c0 = self._check_vector(init_action, "init_action", batch, like)
        if init_velocity is None:
            return [c0]
        if self.config.degree < 1 or self.config.num_basis < 2:
            raise ValueError(
                f"`init_velocity` needs degree >= 1 and num_basis >= 2, got degree {self.config.degree}, "
                f"num_basis {self.config.num_basis}"
            )
        v = self._check_vector(init_velocity, "init_velocity", batch, like)
        # y'(0) = (d0 c0 + d1 c1) / duration per second; d0 + d1 = 0, so raw and normalised
        # control points obey the same relation.
        d0, d1 = self._start_slope
        return [c0, (v * check_duration(duration) - d0 * c0) / d1]

    def _check_vector(self, value: Any, name: str, batch: tuple[int, ...], like: Array) -> Array:
        """A per-chunk vector of shape batch + (D,) or (D,), as (B, D) in the backend of ``like``."""
        D = self.config.action_dim
        if xp.is_tensor(like):
            import torch

            v = torch.as_tensor(value, dtype=like.dtype, device=like.device)
        else:
            v = xp.as_float_array(value, name)
            if xp.is_tensor(v):
                raise TypeError(f"`{name}` expected a NumPy array like `actions`, got a torch.Tensor")
            v = v.astype(like.dtype)
        if tuple(v.shape) not in ((D,), (*batch, D)):
            raise ValueError(f"`{name}` expected shape {(*batch, D)} or ({D},), got {tuple(v.shape)}")
        xp.check_finite(v, name)
        B = int(np.prod(batch, dtype=np.int64))
        v = v.reshape(-1, D)
        return v.expand(B, D) if xp.is_tensor(v) else np.broadcast_to(v, (B, D))
