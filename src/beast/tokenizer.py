"""BEAST: B-spline Encoded Action Sequence Tokenizer (Zhou et al., NeurIPS 2025).

A chunk of ``T`` actions with ``D`` degrees of freedom is normalised per DoF, fitted in
closed form by ``N`` control points of a clamped uniform B-spline per DoF, and quantised
uniformly into ``vocab_size`` bins. Tokens are interleaved (token ``k * D + d`` is control
point ``k`` of DoF ``d``), so every chunk gives exactly ``N * D`` tokens.

Time convention
---------------
Step ``t = 1..T`` of a chunk sits at spline parameter ``u_t = t / T`` (the paper's mapping),
so ``u = 0`` is one control period *before* the chunk's first action: the time of the last
executed action. A clamped spline starts at its first control point, so fixing that point to
the last executed action (``init_action``) makes the new chunk continue from where the robot
is, without repeating that action and without a jump. ``u = 1`` is the chunk's last action.
A chunk therefore spans ``duration = T / control_hz`` seconds of ``u``.

The rest lives by concern: the settings in :mod:`beast.tokenizer_config`, the spline math in
:mod:`beast.bspline`, the gripper columns and their codec in :mod:`beast.gripper`, continuing
executed actions in :mod:`beast._continuation`, the fitted state and hot-path constants in
:mod:`beast._tokenizer_state`, normalisation in :mod:`beast.normalization`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from beast import _arrays as xp
from beast._arrays import Array
from beast._base import TokenizerBase, VLMIdsMixin
from beast._continuation import ContinuationMixin
from beast._tokenizer_state import (
    Constants,
    FittedState,
    check_duration,
    check_times,
    index_of,
    numpy_views,
)
from beast.bspline import (
    clamped_uniform_knots,
    design_matrix,
    fit_operators,
    ridge_projection,
)
from beast.errors import NotFittedError
from beast.gripper import GripperColumns, GripperDataWarning, warn_if_not_binary
from beast.normalization import RangeNormalizer
from beast.tokenizer_config import BeastConfig

__all__ = ["BeastConfig", "BeastTokenizer", "GripperDataWarning"]


class BeastTokenizer(ContinuationMixin, VLMIdsMixin, TokenizerBase):
    """B-spline action tokenizer: ``(..., T, D)`` actions to ``(..., N*D)`` tokens and back.

    Parameters
    ----------
    action_dim, seq_len, num_basis
        ``D``, ``T`` and ``N``: see :class:`BeastConfig`.
    degree, vocab_size, gripper_dims, ridge, normalize, low_quantile, high_quantile, bounds, \
bounds_margin, gripper_encoding, integrate
        Keyword-only; every other field of :class:`BeastConfig`, with its default.

    Notes
    -----
    Inputs may be NumPy arrays (returned as NumPy) or torch tensors (returned as tensors on
    the same device and with the same float dtype); float32 and float64 both work and any
    leading batch shape is allowed, including none. Encoding is one matmul with the
    precomputed ridge operator ``(Phi^T Phi + lambda I)^{-1} Phi^T``, decoding one matmul
    with the basis at the requested times (cached per set of times). See the module
    docstring for the time convention.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0, 1, 50)[None, :, None]
    >>> chunks = np.concatenate([np.sin(2 * np.pi * (t + p)) for p in np.linspace(0, 1, 32)])
    >>> tok = BeastTokenizer(action_dim=1, seq_len=50, num_basis=10).fit(chunks)
    >>> tokens = tok.encode(chunks[0])
    >>> tokens.shape, tokens.dtype
    ((10,), dtype('int64'))
    >>> bool(np.abs(tok.decode(tokens) - chunks[0]).max() < 0.01)
    True
    """

    config_class = BeastConfig

    def __init__(self, action_dim: int, seq_len: int, num_basis: int, **options: Any) -> None:
        # the defaults, types and bounds of every option are BeastConfig's (one place)
        self._setup(BeastConfig(action_dim=action_dim, seq_len=seq_len, num_basis=num_basis, **options))

    @classmethod
    def from_config(cls, config: BeastConfig) -> BeastTokenizer:
        """Build an unfitted tokenizer from a :class:`BeastConfig`."""
        self = cls.__new__(cls)
        self._setup(config)
        return self

    def _setup(self, config: BeastConfig) -> None:
        self.config = config
        T, N, P, D = config.seq_len, config.num_basis, config.degree, config.action_dim
        self._times = np.arange(1, T + 1, dtype=np.float64) / T
        # free = W @ x - G @ fixed for 0, 1 or 2 fixed leading points; with integrate, the running sum's fit
        self._operators, self._step_basis = fit_operators(self._times, N, P, config.ridge, integrate=config.integrate)
        # Derivative at u = 0 only involves the first two points: y'(0) = d0 c0 + d1 c1.
        fits_slope = N >= 2 and not config.integrate
        self._start_slope = design_matrix([0.0], N, P, derivative=1)[0, :2] if fits_slope else None
        self._grip = list(config.gripper_dims)
        self._grip_at = index_of(self._grip)  # a slice when contiguous: much cheaper to index with
        self._joint = [d for d in range(D) if d not in config.gripper_dims]
        self._joint_at = index_of(self._joint)
        self._segment_operator = ridge_projection(design_matrix(self._times, N, 0), config.ridge)
        self._gripper = GripperColumns(self._grip, self._grip_at, N, config.vocab_size, self._times,
                                       config.gripper_encoding, self._segment_operator)  # fmt: skip
        self._cache = xp.ConstantCache()
        self._fitted: FittedState | None = None
        self._is_fitted = False
        if not config.normalize:
            unit = FittedState(RangeNormalizer(-np.ones(D), np.ones(D)), -np.ones((N, D)), np.ones((N, D)))
            self._set_state(unit, fitted=False)

    # ------------------------------------------------------------------ properties
    @property
    def num_basis(self) -> int:
        return self.config.num_basis

    @property
    def degree(self) -> int:
        return self.config.degree

    @property
    def gripper_dims(self) -> tuple[int, ...]:
        return self.config.gripper_dims

    @property
    def num_tokens(self) -> int:
        """Tokens per chunk, ``N * D`` (always the same)."""
        return self.config.num_basis * self.config.action_dim

    @property
    def fixed_num_tokens(self) -> int:
        """Tokens per chunk, ``N * D`` (the :class:`beast.ActionTokenizer` name for :attr:`num_tokens`)."""
        return self.num_tokens

    def token_lengths(self, tokens: ArrayLike | Array) -> np.ndarray:
        """Tokens of each encoded chunk: ``N * D`` for every row of ``tokens`` (..., N * D)."""
        return np.full(np.shape(tokens)[:-1], self.num_tokens, dtype=np.int64)

    @property
    def times(self) -> NDArray[np.float64]:
        """Spline parameters ``u_t = t / T`` of the chunk's steps ``t = 1..T``, shape (T,)."""
        return self._times.copy()

    @property
    def knots(self) -> NDArray[np.float64]:
        """Clamped uniform knot vector, shape (N + P + 1,) (N + P + 2 with ``integrate``: its path has N + 1 points)."""
        return clamped_uniform_knots(self.config.num_basis + self.config.integrate, self.config.degree)

    @property
    def normalizer(self) -> RangeNormalizer:
        """The per-DoF normaliser (identity on ``[-1, 1]`` when ``normalize=False``)."""
        return self._state().normalizer

    @property
    def control_bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Quantisation range ``(low, high)`` of each control point, each shape (N, D), normalised units."""
        state = self._state()
        return state.control_low.copy(), state.control_high.copy()

    def _state(self) -> FittedState:
        if self._fitted is None:
            raise NotFittedError(
                "this BeastTokenizer has no normalisation statistics: call fit() first "
                "(or build it with normalize=False for actions already in [-1, 1])"
            )
        return self._fitted

    def __repr__(self) -> str:
        c = self.config
        return (
            f"BeastTokenizer(action_dim={c.action_dim}, seq_len={c.seq_len}, num_basis={c.num_basis}, "
            f"degree={c.degree}, vocab_size={c.vocab_size}, gripper_dims={c.gripper_dims}, "
            + ("integrate=True, " if c.integrate else "")
            + f"fitted={self.is_fitted})"
        )

    # ------------------------------------------------------------------ fitting
    def fit(self, actions: ArrayLike | Array) -> BeastTokenizer:
        """Fit normalisation quantiles and control-point bounds on raw actions, in place.

        Parameters
        ----------
        actions : ndarray or Tensor, shape (B, T, D) or (S, D)
            Raw actions. ``(B, T, D)``: chunks of ``seq_len`` steps. ``(S, D)``: consecutive
            actions (one trajectory, or episodes laid end to end); the quantiles use every
            row, and per-point bounds use every window of ``seq_len`` consecutive rows.

        Returns
        -------
        self : BeastTokenizer
        """
        c = self.config
        x, samples = xp.fit_input(actions, c.seq_len, c.action_dim)
        warn_if_not_binary(samples, c.gripper_dims)
        if c.normalize:
            low_q = np.full(c.action_dim, c.low_quantile)
            high_q = np.full(c.action_dim, c.high_quantile)
            low_q[self._grip], high_q[self._grip] = 0.0, 1.0
            normalizer = RangeNormalizer.fit(samples, low_q, high_q)
        else:
            normalizer = RangeNormalizer(-np.ones(c.action_dim), np.ones(c.action_dim))
        N, D = c.num_basis, c.action_dim
        low, high = -np.ones((N, D)), np.ones((N, D))
        if c.bounds == "per_point":
            low[:, self._joint], high[:, self._joint] = np.inf, -np.inf
            for chunk in xp.iter_chunks(x, c.seq_len):
                ctrl = self._operators[0][0] @ normalizer.normalize(chunk)[..., self._joint]  # (b, N, J)
                low[:, self._joint] = np.minimum(low[:, self._joint], ctrl.min(0))
                high[:, self._joint] = np.maximum(high[:, self._joint], ctrl.max(0))
            if not c.integrate:  # the first point may be fixed to any executed action: cover the data range too
                norm_samples = normalizer.normalize(samples)[:, self._joint]
                low[0, self._joint] = np.minimum(low[0, self._joint], norm_samples.min(0))
                high[0, self._joint] = np.maximum(high[0, self._joint], norm_samples.max(0))
            pad = c.bounds_margin * (high - low)
            low[:, self._joint] -= pad[:, self._joint]
            high[:, self._joint] += pad[:, self._joint]
        self._set_state(FittedState(normalizer, low, high), fitted=True)
        return self

    # ------------------------------------------------------------------ encoding
    @numpy_views()
    def encode_continuous(
        self,
        actions: ArrayLike | Array,
        init_action: ArrayLike | Array | None = None,
        *,
        init_velocity: ArrayLike | Array | None = None,
        duration: float | None = None,
    ) -> Array:
        """Fit control points (continuous BEAST tokens) to raw action chunks.

        Parameters
        ----------
        actions : ndarray or Tensor, shape (..., T, D)
            Raw actions; ``T = seq_len`` steps at ``u = t / T``.
        init_action : ndarray or Tensor, shape (..., D) or (D,), optional
            Last executed action (raw units), at ``u = 0``. The first control point of every
            non-gripper DoF is fixed to it and the others are fitted to the residual (§4.2).
        init_velocity : ndarray or Tensor, shape (..., D) or (D,), optional
            Velocity at ``u = 0`` in raw units per second; fixes the second control point
            too, so velocity is continuous across chunks (C1). Needs ``init_action``,
            ``duration`` and ``degree >= 1``.
        duration : float, optional
            Seconds spanned by ``u`` in ``[0, 1]``, i.e. ``seq_len / control_hz``.

        Returns
        -------
        control_points : same type as ``actions``, shape (..., N, D)
            Normalised units; gripper DoFs hold their ``gripper_encoding`` values in [-1, 1].
        """
        ctrl, batch = self._encode(actions, init_action, init_velocity, duration, to_bins=False)
        return ctrl.reshape(*batch, self.num_basis, self.action_dim)

    @numpy_views()
    def encode(
        self,
        actions: ArrayLike | Array,
        init_action: ArrayLike | Array | None = None,
        *,
        init_velocity: ArrayLike | Array | None = None,
        duration: float | None = None,
    ) -> Array:
        """Tokenize raw action chunks.

        Parameters
        ----------
        actions, init_action, init_velocity, duration
            As in :meth:`encode_continuous`.

        Returns
        -------
        tokens : ndarray or Tensor of int64, shape (..., N * D), values in [0, vocab_size)
            Token ``k * D + d`` is control point ``k`` of DoF ``d``. Control points outside
            the fitted bounds are clamped to the first or last bin.
        """
        bins, batch = self._encode(actions, init_action, init_velocity, duration, to_bins=True)
        return xp.quantize_(bins, 0, self.vocab_size - 1).reshape(*batch, self.num_tokens)

    __call__ = encode

    def _set_state(self, state: FittedState, *, fitted: bool) -> None:
        """Install fitted statistics and the constants derived from them (float64 NumPy)."""
        self._fitted, self._is_fitted = state, fitted
        self._cache = xp.ConstantCache()
        c = self.config
        half = state.normalizer.scale
        center = state.normalizer.unnormalize(np.zeros(c.action_dim))
        step = np.maximum(state.control_high - state.control_low, 1e-12) / (c.vocab_size - 1)
        # bins = ctrl * q_scale + q_offset maps normalised control points to bin indices.
        q_scale, q_offset = 1.0 / step, -state.control_low / step
        # Normalisation is per DoF and the fit is per time step, so they commute: fit the raw
        # chunk, then normalise its few control points (W @ 1 carries the centre).
        ops = [self._operators[k] for k in sorted(self._operators)]
        offset = tuple(-W.sum(1)[:, None] * center / half for W, _ in ops)  # (N-k, D)
        g = self._grip
        grip_half = (state.normalizer.high[g] - state.normalizer.low[g]) / 2
        self._constants64 = Constants(
            W=tuple(W for W, _ in ops),
            G=tuple(G for _, G in ops),
            offset=offset,
            inv_half=1.0 / half,
            q_scale=q_scale,
            q_offset=q_offset,
            bins_scale0=q_scale / half,
            bins_offset0=offset[0] * q_scale + q_offset,
            dequant_scale=half * step,  # raw control points from bins
            dequant_offset=state.control_low * half + center,
            grip_step=step[:, g],
            grip_low=state.control_low[:, g],
            grip_q_scale=q_scale[:, g],
            grip_q_offset=q_offset[:, g],
            grip_center=center[g],
            # The gripper's own half range: 0 for a DoF that never switched in the fitting data (the
            # normaliser keeps scale 1 there), so both levels are its one value and it decodes exactly.
            grip_half=grip_half,
            grip_off=center[g] - grip_half,
            grip_on=center[g] + grip_half,
            midpoints=(np.arange(1, c.seq_len) + 0.5) / c.seq_len,
            # Raw points c = h c~ + centre give S c = h S c~ + (S 1) centre; a step needs h S c~ + centre.
            step_centre=(1 - self._step_basis.sum(1))[:, None] * center if c.integrate else np.zeros((1, 1)),
        )
        self._converted: dict[tuple, Constants] = {}
        self._gripper.clear()  # its tables hold the old constants

    def _constants(self, like: Array) -> Constants:
        """The fitted constants in the backend, device and float dtype of ``like`` (converted once)."""
        if self._fitted is None:
            self._state()  # raises NotFittedError
        key = (like.device, like.dtype) if xp.is_tensor(like) else (None, like.dtype)
        found = self._converted.get(key)
        if found is None:
            found = self._converted[key] = self._constants64.like(like)
        return found

    def _encode(
        self, actions: Any, init_action: Any, init_velocity: Any, duration: float | None, *, to_bins: bool
    ) -> tuple[Array, tuple[int, ...]]:
        """Normalised control points (B, N, D), or with ``to_bins`` their fractional bin indices."""
        c = self.config
        normalizer = self._state().normalizer
        x = xp.as_float_array(actions, "actions")
        batch = xp.check_trailing_shape(x, "actions", (c.seq_len, c.action_dim), "(batch..., seq_len, action_dim)")
        xp.check_finite(x, "actions")
        x = x.reshape(-1, c.seq_len, c.action_dim)  # (B, T, D) raw
        fixed = [normalizer.normalize(f) for f in self._fixed_raw(x, batch, init_action, init_velocity, duration)]
        k = len(fixed)
        K = self._constants(x)
        ctrl = K.W[k] @ x  # (B, N-k, D) raw
        if to_bins and not fixed:
            # Hot path: normalisation and quantisation folded into one affine map; gripper DoFs
            # (whose columns of the fit are discarded) are then written in bin units.
            ctrl = xp.affine_(ctrl, K.bins_scale0, K.bins_offset0)
            if self._grip:
                self._write_gripper_(ctrl, x, bins=True)
            return ctrl, batch
        ctrl = xp.affine_(ctrl, K.inv_half, K.offset[k])
        if fixed:
            anchor = xp.cat([f[:, None, :] for f in fixed], axis=1)  # (B, k, D)
            ctrl = xp.cat([anchor, ctrl - K.G[k] @ anchor], axis=1)  # (B, N, D)
        if self._grip:
            self._write_gripper_(ctrl, x, bins=False)
        if to_bins:
            ctrl = xp.affine_(ctrl, K.q_scale, K.q_offset)
        return ctrl, batch

    def _write_gripper_(self, ctrl: Array, x: Array, *, bins: bool) -> None:
        """Overwrite the gripper columns of ``ctrl`` (B, N, D) with the encoding of raw actions ``x`` (B, T, D)."""
        K = self._constants(xp.numpy_view(x) if self.config.gripper_encoding == "switches" else x)
        normalized = lambda: self._state().normalizer.normalize(x[..., self._grip_at], self._grip)  # noqa: E731
        self._gripper.write(ctrl, x, K, normalized, self._cache, bins=bins)

    # ------------------------------------------------------------------ decoding
    @numpy_views(integer=True, dtype=True)
    def decode(
        self,
        tokens: ArrayLike | Array,
        init_action: ArrayLike | Array | None = None,
        *,
        init_velocity: ArrayLike | Array | None = None,
        times: ArrayLike | None = None,
        derivative: int = 0,
        duration: float | None = None,
        dtype: Any = None,
        init_step: int = 0,
    ) -> Array:
        """Actions (or their time derivatives) from tokens.

        Every integer token sequence of length ``N * D`` with values in ``[0, vocab_size)``
        decodes: model output never makes this fail.

        Parameters
        ----------
        tokens : ndarray or Tensor of ints, shape (..., N * D)
        init_action : ndarray or Tensor, shape (..., D) or (D,), optional
            Last executed action (raw units). Overrides the first control point of every
            non-gripper DoF, so the curve at ``u = 0`` equals it exactly.
        init_velocity : ndarray or Tensor, shape (..., D) or (D,), optional
            Raw units per second at ``u = 0``; overrides the second control point (C1).
        times : array_like, shape (U,), optional
            Spline parameters in ``[0, 1]`` to evaluate; default :attr:`times`. Any rate
            works: ``np.arange(1, 1001) / 1000`` resamples a chunk at 1000 points.
        derivative : int, optional
            0: positions (raw units); 1: velocity; 2: acceleration, ... in raw units per
            second**derivative. Gripper DoFs are piecewise constant and give 0.
        duration : float, optional
            Seconds spanned by ``u`` in ``[0, 1]`` (``seq_len / control_hz``); needed when
            ``derivative > 0`` or ``init_velocity`` is given.
        dtype : optional
            Float dtype of the result; default float64 for NumPy and torch's default dtype
            for tensors.
        init_step : int, optional
            The chunk step ``d`` (``0 <= d < seq_len``) at which ``init_action`` (and
            ``init_velocity``) hold: 0 is ``u = 0``, the last action executed before the chunk;
            ``d > 0`` is the chunk's ``d``-th action (``u = d / T``), the last one committed when
            the chunk takes over after ``d`` steps of inference delay. The non-gripper control
            points then move by the least change (in the least-squares sense, closed form) that
            makes the curve pass through ``init_action`` with velocity ``init_velocity`` at
            ``u = d / T`` (see :meth:`continue_actions`).

        Returns
        -------
        actions : ndarray or Tensor (like ``tokens``), shape (..., U, D)
        """
        c = self.config
        tokens = xp.check_int_tokens(tokens, "tokens", self.num_tokens, c.vocab_size)
        batch = tuple(tokens.shape[:-1])
        tokens = tokens.reshape(-1, c.num_basis, c.action_dim)  # (B, N, D) bins
        like = xp.empty_float(tokens, dtype)
        K = self._constants(like)
        scale, offset = K.dequant_scale, K.dequant_offset
        # (B, N, D) raw; the product converts the ints in the same pass
        product = tokens * scale if xp.is_tensor(tokens) else np.multiply(tokens, scale, dtype=like.dtype)
        ctrl = xp.affine_(product, 1.0, offset)
        grip = write = None
        if self._grip:  # the gripper slots, on NumPy views of CPU tensors (as in encoding)
            view = xp.numpy_view(tokens)
            Kg = self._constants(xp.numpy_view(like)) if not xp.is_tensor(view) and xp.is_tensor(like) else K
            grip, write = self._gripper.from_tokens(view, Kg, default_times=times is None and not derivative)
        return self._decode(ctrl, grip, batch, init_action, init_velocity, times, derivative, duration, init_step,
                            write_grip=write)  # fmt: skip

    @numpy_views()
    def decode_continuous(
        self,
        control_points: ArrayLike | Array,
        init_action: ArrayLike | Array | None = None,
        *,
        init_velocity: ArrayLike | Array | None = None,
        times: ArrayLike | None = None,
        derivative: int = 0,
        duration: float | None = None,
        init_step: int = 0,
    ) -> Array:
        """Actions (or derivatives) from continuous tokens of shape (..., N, D), normalised units.

        The arguments after ``control_points`` are those of :meth:`decode`; the result has
        the type, device and dtype of ``control_points`` and shape (..., U, D).
        """
        c = self.config
        ctrl = xp.as_float_array(control_points, "control_points")
        batch = xp.check_trailing_shape(
            ctrl, "control_points", (c.num_basis, c.action_dim), "(batch..., num_basis, action_dim)"
        )
        xp.check_finite(ctrl, "control_points")
        ctrl = ctrl.reshape(-1, c.num_basis, c.action_dim)  # (B, N, D) normalised
        normalizer = self._state().normalizer
        grip = ctrl[..., self._grip_at] if self._grip else None
        return self._decode(
            normalizer.unnormalize(ctrl), grip, batch, init_action, init_velocity, times, derivative, duration,
            init_step,
        )  # fmt: skip

    def _decode(
        self,
        ctrl: Array,
        grip: Array | None,
        batch: tuple[int, ...],
        init_action: Any,
        init_velocity: Any,
        times: ArrayLike | None,
        derivative: int,
        duration: float | None,
        init_step: int = 0,
        *,
        write_grip: Callable[[np.ndarray], None] | None = None,
    ) -> Array:
        """Evaluate raw control points ``ctrl`` (B, N, D), a fresh array this may modify.

        Raw control points suffice: by the partition of unity, unnormalising the curve and
        unnormalising its control points are the same. ``grip`` holds the gripper DoFs'
        normalised control values (B, N, G); or ``write_grip`` writes their decoded values into the NumPy view
        of the output (B, T, D).
        """
        c = self.config
        if isinstance(derivative, bool) or not isinstance(derivative, (int, np.integer)) or derivative < 0:
            raise ValueError(f"`derivative` expected an int >= 0, got {derivative!r}")
        if derivative > 0:
            duration = check_duration(duration)
        u = self._times if times is None else check_times(times)
        if c.integrate and (derivative or times is not None or init_step):
            raise ValueError(
                "`times`, `derivative` and `init_step` do not apply to a tokenizer with integrate=True (it decodes the "
                f"{c.seq_len} steps of a chunk's path); leave them out"
            )
        if init_step:  # the committed action (and velocity) hold at chunk step init_step: least change to ctrl
            self._continue_at_(ctrl, batch, init_action, init_velocity, init_step, duration)
            fixed = []
        else:
            fixed = self._fixed_raw(ctrl, batch, init_action, init_velocity, duration)
        for k, value in enumerate(fixed):
            ctrl[:, k, self._joint_at] = value[:, self._joint_at]
        basis = self._basis(u, derivative, ctrl)  # (U, N)
        if derivative:
            out = (basis @ ctrl) / duration**derivative
        elif fixed:
            # y(u) = c0 + Phi(u) @ (c - c0), and Phi(0) @ (c - c0) is an exact 0: the curve
            # returns init_action bit for bit at u = 0.
            out = fixed[0][:, None, :] + basis @ (ctrl - ctrl[:, :1])
        else:
            out = basis @ ctrl  # (B, U, D)
            if c.integrate:
                out += self._constants(out).step_centre
        if write_grip is not None:
            write_grip(xp.numpy_view(out))
        elif grip is not None:
            # Piecewise constant: zero derivative away from the switches.
            values = 0 if derivative else self._gripper.decode(grip, u, self._constants(grip), self._cache)
            xp.numpy_view(out)[..., self._grip_at] = values
        return out.reshape(*batch, len(u), c.action_dim)

    def _basis(self, u: NDArray[np.float64], derivative: int, like: Array) -> Array:
        c = self.config
        if c.integrate:  # the chunk's steps (the only times and derivative it decodes)
            return self._cache.get(("steps",), like, lambda: self._step_basis)
        key = ("basis", u.tobytes(), derivative)
        return self._cache.get(key, like, lambda: design_matrix(u, c.num_basis, c.degree, derivative=derivative))

    # ------------------------------------------------------------------ VLM vocabularies
    # ------------------------------------------------------------------ persistence
    def _fitted_dict(self) -> dict[str, Any]:
        return self._fitted.to_dict()

    def _save_files(self, directory: Path) -> None:
        """A fitted tokenizer's folder is a processor folder too: ``AutoProcessor`` loads what it writes."""
        if self.is_fitted:
            from beast.hub import write_processor_files

            write_processor_files(directory, "BeastProcessor")

    def _save_for_hub(self, folder: Path, fit_report: dict[str, Any] | None) -> None:
        """What :meth:`save_pretrained` writes, and a model card (``README.md``)."""
        from beast.hub import tokenizer_card

        self.save_pretrained(folder)
        (folder / "README.md").write_text(tokenizer_card(self, fit_report))

    @classmethod
    def from_dict(cls, data: dict[str, Any], **overrides: Any) -> BeastTokenizer:
        """Rebuild a tokenizer from :meth:`to_dict`; ``overrides`` replace config fields."""
        self = cls.from_config(cls._config_from_description(data, overrides))
        config = self.config
        fitted = data.get("fitted")
        if fitted is not None:
            self._set_state(FittedState.from_dict(fitted, config.num_basis, config.action_dim), fitted=True)
        return self

    @classmethod
    def _from_description(cls, data: dict[str, Any], folder: Path, **overrides: Any) -> BeastTokenizer:
        return cls.from_dict(data, **overrides)
