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

Why one module of this size: it is one object, :class:`BeastTokenizer`, with its config and the
constants of its hot path (encode and decode fold normalisation, the spline and quantisation
into a few matrix products, cached per backend and dtype); splitting them would scatter one
computation. The pure math it calls lives elsewhere: the spline and the continuation solver in
:mod:`beast.bspline`, the gripper codec in :mod:`beast.gripper`, normalisation in
:mod:`beast.normalization`.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Literal, TypeVar

import numpy as np
import torch
from numpy.typing import ArrayLike, NDArray

from beast import _arrays as xp
from beast._arrays import Array
from beast._base import TokenizerBase, VLMIdsMixin
from beast._config import ConfigMixin, bounded, check_arg, check_quantiles
from beast.bspline import (
    check_schoenberg_whitney,
    clamped_uniform_knots,
    continuation_operator,
    continue_control_points,
    design_matrix,
    ridge_projection,
)
from beast.errors import NotFittedError
from beast.gripper import (
    SwitchTables,
    decode_sorted,
    decode_switch_ids,
    decode_switch_tokens,
    decode_switches,
    encode_switches,
)
from beast.normalization import RangeNormalizer

F = TypeVar("F", bound=Callable[..., Any])

# Gripper ids decode through tables of what every id gives (False: through their dequantised values, as
# model outputs do; the tests compare the two).
_ID_TABLES = True
# Up to this many (row, gripper) pairs, the gripper DoFs encode to bins in plain Python through tables (measured
# faster than the array calls up to about 16 rows), and up to _DECODE_ROWS they decode from ids in plain Python
# (above it the vectorised bit-mask decode is faster: about 3 us a row against 16 us a call;
# benchmarks/gripper_control_step.py).
_TABLE_ROWS = 16
_DECODE_ROWS = 6

__all__ = ["BeastConfig", "BeastTokenizer", "GripperDataWarning"]


@dataclass(frozen=True)
class BeastConfig(ConfigMixin):
    """Everything that defines a BEAST tokenizer except the fitted statistics.

    Args:
        action_dim: Number of DoF ``D`` per action.
        seq_len: Number of actions ``T`` per chunk (environment steps).
        num_basis: Control points ``N`` per DoF; ``degree + 1 <= N <= T`` (``degree <= N`` with
            ``integrate``).
        degree: B-spline degree ``P`` (4 in the paper: smooth up to the 3rd derivative).
        vocab_size: Quantisation bins per token (256 in the paper).
        gripper_dims: DoF indices (negative allowed) of binary grippers. They are not
            splines: see ``gripper_encoding``; the continuity constraint skips them.
        ridge: Ridge regularisation ``lambda`` of the closed-form fit. The default 1e-6
            shrinks control points by about 1e-7 relative for ``N <= T / 2`` (far below the
            1/255 quantisation step) and keeps configurations with ``N`` close to ``T``,
            where least squares at ``u = t / T`` is rank deficient, well posed. With 0 the
            fit is exact least squares and ``N`` must be determined by the samples.
        normalize: Normalise actions with fitted per-DoF quantiles (paper §4.1). With False
            the actions must already be in ``[-1, 1]`` and encoding works before ``fit``.
        low_quantile, high_quantile: Quantiles mapped to -1 and +1 (gripper dims use min
            and max, so both gripper states map to exactly -1 and +1).
        bounds: Quantisation range of the control points. ``"per_point"`` (default):
            min/max of each control point over the fitted chunks, as the official code.
            ``"unit"``: ``[-1, 1]`` for every point, as the paper implies. See
            docs/tokenizer.md (choices we measured) for the measurement behind the default.
        bounds_margin: With ``"per_point"``, widen each fitted range by this fraction on
            each side, so chunks unseen in ``fit`` are not clamped (docs/tokenizer.md measures
            the held-out error against the coarser step).
        gripper_encoding: ``"switches"`` (default): token 0 is the gripper state at the first
            step, tokens 1..N-1 the times of up to ``N - 1`` state switches (exact switch
            timing to 1/(vocab_size-1) of a chunk). ``"segments"``: a degree-0 spline with
            ``N`` equal segments, as the official code.
        integrate: For delta actions (displacements per step, as teleoperation and LIBERO
            record them). Fit the running sum of each chunk's normalised actions, the path the
            robot takes, instead of the actions themselves, with the path at 0 at ``u = 0``; decode
            returns the steps of the decoded path. The spline has ``N + 1`` control points, the
            first fixed at 0, so a chunk still gives ``N * D`` tokens and ``degree <= N`` is
            enough. It keeps the position the robot reaches, which a spline of the steps loses
            when it smooths a human's jitter away (docs/results/teleop.md measures both).
            Gripper DoFs are encoded as without it. ``init_action``, ``init_velocity``,
            ``init_step``, other ``times``, ``derivative`` and :meth:`~BeastTokenizer.continue_actions`
            do not apply and raise.
    """

    action_dim: int = bounded(ge=1)
    seq_len: int = bounded(ge=1)
    num_basis: int = bounded(ge=1)
    degree: int = bounded(4, ge=0)
    vocab_size: int = bounded(256, ge=2)
    gripper_dims: tuple[int, ...] = ()
    ridge: float = bounded(1e-6, ge=0)
    normalize: bool = True
    low_quantile: float = 0.01
    high_quantile: float = 0.99
    bounds: Literal["per_point", "unit"] = "per_point"
    bounds_margin: float = bounded(0.1, ge=0)
    gripper_encoding: Literal["switches", "segments"] = "switches"
    integrate: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.num_basis + self.integrate < self.degree + 1:
            bound = "degree" if self.integrate else "degree + 1"
            least = self.degree + 1 - self.integrate
            raise ValueError(f"`num_basis` expected >= {bound} = {least}, got {self.num_basis}")
        if self.num_basis > self.seq_len:
            raise ValueError(
                f"`num_basis` expected <= seq_len = {self.seq_len} (T samples cannot determine more "
                f"control points), got {self.num_basis}"
            )
        check_quantiles(self.low_quantile, self.high_quantile)
        dims = []
        for d in self.gripper_dims:
            if not -self.action_dim <= d < self.action_dim:
                raise ValueError(f"`gripper_dims` expected indices in [-{self.action_dim}, {self.action_dim}), got {d}")
            dims.append(d % self.action_dim)
        if len(set(dims)) != len(dims):
            raise ValueError(f"`gripper_dims` expected distinct DoFs, got {tuple(self.gripper_dims)}")
        object.__setattr__(self, "gripper_dims", tuple(sorted(dims)))


@dataclass
class _FittedState:
    normalizer: RangeNormalizer
    control_low: NDArray[np.float64]  # (N, D) normalised units
    control_high: NDArray[np.float64]  # (N, D)

    def to_dict(self) -> dict[str, Any]:
        return {
            "normalizer": self.normalizer.to_dict(),
            "control_low": self.control_low.tolist(),
            "control_high": self.control_high.tolist(),
        }


@dataclass(frozen=True)
class _Constants:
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

    def like(self, x: Array) -> _Constants:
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
        return _Constants(**values)


def _numpy_views(*, integer: bool = False, dtype: bool = False) -> Callable[[F], F]:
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


class BeastTokenizer(VLMIdsMixin, TokenizerBase):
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

    def __init__(
        self,
        action_dim: int,
        seq_len: int,
        num_basis: int,
        *,
        degree: int = 4,
        vocab_size: int = 256,
        gripper_dims: tuple[int, ...] | list[int] = (),
        ridge: float = 1e-6,
        normalize: bool = True,
        low_quantile: float = 0.01,
        high_quantile: float = 0.99,
        bounds: Literal["per_point", "unit"] = "per_point",
        bounds_margin: float = 0.1,
        gripper_encoding: Literal["switches", "segments"] = "switches",
        integrate: bool = False,
    ) -> None:
        config = BeastConfig(
            action_dim=action_dim,
            seq_len=seq_len,
            num_basis=num_basis,
            degree=degree,
            vocab_size=vocab_size,
            gripper_dims=gripper_dims,
            ridge=ridge,
            normalize=normalize,
            low_quantile=low_quantile,
            high_quantile=high_quantile,
            bounds=bounds,
            bounds_margin=bounds_margin,
            gripper_encoding=gripper_encoding,
            integrate=integrate,
        )
        self._setup(config)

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
        basis = design_matrix(self._times, N + config.integrate, P)[:, config.integrate :]  # (T, N)
        if config.ridge == 0 and not config.integrate:
            check_schoenberg_whitney(self._times, N, P)
        # Operators for 0, 1 (position) or 2 (position and velocity) fixed leading points:
        # free = W @ x - G @ fixed, with W (N-k, T) and G (N-k, k).
        self._operators: dict[int, tuple[NDArray, NDArray]] = {}
        self._step_basis: NDArray | None = None
        if config.integrate:
            # The path y_t = x_1 + ... + x_t at u_t is a spline of N + 1 points whose first is 0;
            # a step is the difference of the path at u_t and u_(t-1).
            path = design_matrix(np.concatenate([[0.0], self._times]), N + 1, P)[:, 1:]  # (T+1, N); row 0 is 0
            if config.ridge == 0:
                check_schoenberg_whitney(self._times, N + 1, P)
            W = ridge_projection(path[1:], config.ridge) @ np.tril(np.ones((T, T)))  # (N, T): steps -> points
            self._operators[0] = (W, np.zeros((N, 0)))
            self._step_basis = path[1:] - path[:-1]  # (T, N): points -> steps
        for k in range(0 if config.integrate else min(2 if P >= 1 else 1, N) + 1):
            W = ridge_projection(basis[:, k:], config.ridge) if k < N else np.zeros((0, T))
            self._operators[k] = (W, W @ basis[:, :k])
        # Derivative at u = 0 only involves the first two points: y'(0) = d0 c0 + d1 c1.
        fits_slope = N >= 2 and not config.integrate
        self._start_slope = design_matrix([0.0], N, P, derivative=1)[0, :2] if fits_slope else None
        self._grip = list(config.gripper_dims)
        self._grip_at = _index(self._grip)  # a slice when contiguous: much cheaper to index with
        self._joint = [d for d in range(D) if d not in config.gripper_dims]
        self._joint_at = _index(self._joint)
        self._segment_operator = ridge_projection(design_matrix(self._times, N, 0), config.ridge)
        self._cache = xp.ConstantCache()
        self._fitted: _FittedState | None = None
        self._is_fitted = False
        if not config.normalize:
            unit = _FittedState(RangeNormalizer(-np.ones(D), np.ones(D)), -np.ones((N, D)), np.ones((N, D)))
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

    def _state(self) -> _FittedState:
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
        _warn_if_not_binary(samples, c.gripper_dims)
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
        self._set_state(_FittedState(normalizer, low, high), fitted=True)
        return self

    # ------------------------------------------------------------------ encoding
    @_numpy_views()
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

    @_numpy_views()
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

    def _set_state(self, state: _FittedState, *, fitted: bool) -> None:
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
        self._constants64 = _Constants(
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
        self._converted: dict[tuple, _Constants] = {}
        self._tables: dict[Any, Any] = {}  # per dtype: the gripper decode and encode tables

    def _constants(self, like: Array) -> _Constants:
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
        return [c0, (v * _check_duration(duration) - d0 * c0) / d1]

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

    def _write_gripper_(self, ctrl: Array, x: Array, *, bins: bool) -> None:
        """Overwrite the gripper columns of ``ctrl`` (B, N, D) with the encoding of raw actions ``x`` (B, T, D).

        Normalised values, or with ``bins`` fractional bin indices. The switch codec works on
        NumPy views of CPU tensors: the same elementwise operations at a fraction of torch's
        per-call cost, which dominates at batch 1.
        """
        at = self._grip_at
        if self.config.gripper_encoding == "segments":
            K = self._constants(x)
            g = self._state().normalizer.normalize(x[..., at], self._grip)
            values = self._cache.get(("segments",), g, lambda: self._segment_operator) @ g
        else:
            ctrl, x = xp.numpy_view(ctrl), xp.numpy_view(x)
            K = self._constants(x)
            if bins and not xp.is_tensor(x) and len(x) * len(self._grip) <= _TABLE_ROWS:
                self._write_switch_bins(ctrl, x, K)  # a control step: plain Python, the same values
                return
            # Only the sign of the normalised signal matters, and raw - centre has the same sign.
            values = encode_switches(x[..., at] - K.grip_center, self.config.num_basis, K.midpoints)
        ctrl[..., at] = xp.affine_(values, K.grip_q_scale, K.grip_q_offset) if bins else values

    def _write_switch_bins(self, ctrl: np.ndarray, x: np.ndarray, K: _Constants) -> None:
        """The gripper columns of ``ctrl`` (a few rows) in bins from raw actions ``x``, through tables of every slot's
        bin per switch step.

        The same values, operation for operation, as :func:`~beast.gripper.encode_switches` followed by the
        affine map to bins, which a control step would spend a dozen small array calls on. A state is on
        where ``raw >= centre``: the sign of ``raw - centre`` (IEEE subtraction is 0 only for equal values).
        """
        key = ("switch bins", x.dtype)
        tables = self._tables.get(key)
        if tables is None:
            scale, offset = K.grip_q_scale, K.grip_q_offset  # (N, G)
            level = np.array([-1.0, 1.0], dtype=x.dtype)
            first = (level[:, None] * scale[0] + offset[0]).T.tolist()  # [g][state]
            times = 2 * K.midpoints - 1  # (T-1,) the switch values, as the codec writes them
            switch = (times[None, :, None] * scale[:, None, :] + offset[:, None, :]).transpose(2, 0, 1).tolist()
            unused = (np.ones((), dtype=x.dtype) * scale + offset).T.tolist()  # [g][n]: u = 1
            centre = np.broadcast_to(K.grip_center, (len(self._grip),)).astype(x.dtype).tolist()
            tables = self._tables[key] = (first, switch, unused, centre)
        first, switch, unused, centre = tables
        N = self.config.num_basis
        for b in range(len(x)):
            for g, dof in enumerate(self._grip):
                values, level = x[b, :, dof].tolist(), centre[g]
                state = values[0] >= level
                column, slot = [first[g][state]], 1
                for t, value in enumerate(values[1:]):
                    if (value >= level) != state:
                        if slot == N:
                            break
                        column.append(switch[g][slot][t])
                        slot, state = slot + 1, not state
                ctrl[b, :, dof] = column + unused[g][slot:]

    # ------------------------------------------------------------------ decoding
    @_numpy_views(integer=True, dtype=True)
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
        grip = None
        if self._grip:  # normalised gripper values, on NumPy views of CPU tensors (as in encoding)
            view = xp.numpy_view(tokens)
            on_numpy = not xp.is_tensor(view)
            Kg = self._constants(xp.numpy_view(like)) if on_numpy and xp.is_tensor(like) else K
            g = self._grip_at
            if _ID_TABLES and on_numpy and times is None and not derivative and c.gripper_encoding == "switches":
                # the ids decode through tables: in plain Python for a control step, else vectorised
                tables = self._switch_tables(Kg)
                if len(view) * len(self._grip) <= _DECODE_ROWS:

                    def write(out: np.ndarray) -> None:
                        decode_switch_tokens(view, self._grip, tables, out)
                else:

                    def write(out: np.ndarray) -> None:
                        decode_switch_ids(view, self._grip, tables, out)

                return self._decode(ctrl, None, batch, init_action, init_velocity, times, derivative, duration,
                                    init_step, write_grip=write)  # fmt: skip
            step = Kg.grip_step
            product = view[..., g] * step if xp.is_tensor(view) else np.multiply(view[..., g], step, dtype=step.dtype)
            grip = xp.affine_(product, 1.0, Kg.grip_low)
        return self._decode(ctrl, grip, batch, init_action, init_velocity, times, derivative, duration, init_step)

    def _switch_tables(self, K: _Constants) -> SwitchTables:
        """What every id of the gripper slots decodes to, in ``K``'s dtype (built once per dtype)."""
        dtype = K.grip_step.dtype
        found = self._tables.get(dtype)
        if found is None:
            ids = np.arange(self.config.vocab_size)[None, :, None]
            values = np.multiply(ids, K.grip_step[:, None, :], dtype=dtype)
            values += K.grip_low[:, None, :]  # as decode dequantises: (N, V, G)
            found = self._tables[dtype] = SwitchTables(values, self._times, K.grip_off, K.grip_on)
        return found

    @_numpy_views()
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

    @_numpy_views()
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
        step = _check_init_step(init_step, c.seq_len)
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
        step = _check_init_step(step, c.seq_len)
        if init_action is None:
            raise ValueError("`init_step` needs `init_action` (the last committed action) as well")
        targets = [self._check_vector(init_action, "init_action", batch, ctrl)]
        if init_velocity is not None:
            if c.degree < 1:
                raise ValueError(f"`init_velocity` needs degree >= 1, got degree {c.degree}")
            # d/du: seconds per u is the duration
            targets.append(self._check_vector(init_velocity, "init_velocity", batch, ctrl) * _check_duration(duration))
        A, M = continuation_operator(step / c.seq_len, c.num_basis, c.degree, velocity=init_velocity is not None)
        A_, M_ = (self._cache.get(("continue", step, len(targets), name), ctrl, lambda m=m: m) for name, m in
                  (("A", A), ("M", M)))  # fmt: skip
        j = self._joint_at
        target = (torch.stack if xp.is_tensor(ctrl) else np.stack)(targets, 1)[:, :, j]  # (B, k, J)
        ctrl[:, :, j] = continue_control_points(ctrl[:, :, j], A_, M_, target)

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
            duration = _check_duration(duration)
        u = self._times if times is None else _check_times(times)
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
            xp.numpy_view(out)[..., self._grip_at] = 0 if derivative else self._decode_gripper(grip, u)
        return out.reshape(*batch, len(u), c.action_dim)

    def _basis(self, u: NDArray[np.float64], derivative: int, like: Array) -> Array:
        c = self.config
        if c.integrate:  # the chunk's steps (the only times and derivative it decodes)
            return self._cache.get(("steps",), like, lambda: self._step_basis)
        key = ("basis", u.tobytes(), derivative)
        return self._cache.get(key, like, lambda: design_matrix(u, c.num_basis, c.degree, derivative=derivative))

    def _decode_gripper(self, cg: Array, u: NDArray[np.float64]) -> Array:
        """Raw gripper values (B, U, G) from normalised gripper control values (B, N, G)."""
        if self.config.gripper_encoding == "segments":
            basis = self._cache.get(("seg_basis", u.tobytes()), cg, lambda: design_matrix(u, self.num_basis, 0))
            K = self._constants(cg)
            return basis @ cg * K.grip_half + K.grip_center  # a constant DoF (half 0) decodes to its value
        K = self._constants(cg)
        # the raw values of -1 and +1: no unnormalising pass; the default times are sorted
        decode = decode_sorted if u is self._times else decode_switches
        return decode(cg, u, K.grip_off, K.grip_on)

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
            try:
                normalizer = RangeNormalizer.from_dict(fitted["normalizer"])
                low = np.asarray(fitted["control_low"], dtype=np.float64)
                high = np.asarray(fitted["control_high"], dtype=np.float64)
            except (KeyError, TypeError, ValueError) as exc:
                raise ValueError(f"fitted statistics are corrupt: {exc}") from None
            shape = (config.num_basis, config.action_dim)
            if normalizer.low.shape != (config.action_dim,) or low.shape != shape or high.shape != shape:
                raise ValueError(
                    f"fitted statistics expected normalizer ({config.action_dim},) and bounds {shape}, "
                    f"got {normalizer.low.shape}, {low.shape}, {high.shape}; refit after changing the shape"
                )
            if not (np.isfinite(low).all() and np.isfinite(high).all()) or (high < low).any():
                raise ValueError("fitted control-point bounds expected finite values with high >= low")
            self._set_state(_FittedState(normalizer, low, high), fitted=True)
        return self

    @classmethod
    def _from_description(cls, data: dict[str, Any], folder: Path, **overrides: Any) -> BeastTokenizer:
        return cls.from_dict(data, **overrides)


class GripperDataWarning(UserWarning):
    """A DoF declared a binary gripper (``gripper_dims``) whose fitting data take more than two values."""


def _warn_if_not_binary(samples: np.ndarray, gripper_dims: tuple[int, ...]) -> None:
    """Warn, with the values seen, for each gripper DoF of ``samples`` (S, D) that is not two-valued.

    The switch codec keeps two levels (the DoF's minimum and maximum): a continuous DoF declared
    a gripper decodes as a step function, and its reconstruction error grows by orders of magnitude.
    """
    for d in gripper_dims:
        values = np.unique(samples[:, d])
        if len(values) == 1:
            message = f"gripper DoF {d} never switched in its fitting data (always {values[0]:.6g}): it decodes to " \
                f"{values[0]:.6g} whatever the tokens say; fit on data in which the gripper opens and closes if it " \
                "should ever switch"  # fmt: skip
            warnings.warn(message, GripperDataWarning, stacklevel=3)
        elif len(values) > 2:
            shown = ", ".join(f"{v:.4g}" for v in values[:4])
            message = f"gripper DoF {d} has {len(values)} distinct values in its fitting data ({shown}, ...; " \
                f"range {values[0]:.4g} to {values[-1]:.4g}); a binary gripper DoF is two-valued and is decoded as " \
                "its minimum or maximum: leave it out of `gripper_dims` if it moves continuously"  # fmt: skip
            warnings.warn(message, GripperDataWarning, stacklevel=3)


def _index(dims: list[int]) -> slice | list[int]:
    """``dims`` as a slice when they are consecutive (indexing with a slice is a view, and fast in torch)."""
    if dims and dims == list(range(dims[0], dims[-1] + 1)):
        return slice(dims[0], dims[-1] + 1)
    return dims


def _check_init_step(step: Any, seq_len: int) -> int:
    if isinstance(step, bool) or not isinstance(step, (int, np.integer)) or not 0 <= step < seq_len:
        raise ValueError(f"`init_step` expected an int in [0, seq_len = {seq_len}), got {step!r}")
    return int(step)


def _check_duration(duration: float | None) -> float:
    if duration is None:
        raise ValueError("`duration` (seconds spanned by one chunk, seq_len / control_hz) is required here")
    return check_arg("duration", duration, float, gt=0)


def _check_times(times: ArrayLike) -> NDArray[np.float64]:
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
