"""The switch encoding of binary grippers: a gripper chunk as its first state and its switch times.

A binary gripper signal (normalised to -1 / +1) over ``T`` steps becomes ``N`` values in
``[-1, 1]``: value 0 is the state at the first step, values ``1..N-1`` the spline parameters of
up to ``N - 1`` state switches (``2 u - 1``; ``+1``, i.e. ``u = 1``, when there are fewer), in
increasing order, each at the midpoint between the two steps where the state changes. Signals
with at most ``N - 1`` switches per chunk come back exactly.

Decoding reads the switch times as an encoding writes them: increasing, then ``+1`` for the
unused slots. It stops at the first time that is not below 1 or lower than the one before, and
ignores the rest: a wrong token in an unused slot (most slots of most chunks) then changes
nothing, and a wrong switch time moves or drops that switch instead of adding one (what that
does to the error after a wrong token, measured by ``benchmarks/tokenizer_robustness.py``, is in
docs/tokenizer.md), while clean round trips stay exact.

Both functions are pure, work on NumPy arrays and torch tensors alike, and cost O(B G (T + N))
(a scatter of the switches; runs of constant state between the sorted switch times), not
O(B G T N).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from beast import _arrays as xp
from beast._arrays import Array
from beast.bspline import design_matrix

__all__ = [
    "GripperColumns",
    "GripperDataWarning",
    "SwitchTables",
    "decode_sorted",
    "decode_switch_ids",
    "decode_switch_tokens",
    "decode_switches",
    "encode_switches",
    "warn_if_not_binary",
]

# Up to this many (row, time, switch, gripper) comparisons, decoding compares them all directly (fewer
# operations at batch 1); above it, a histogram and a matmul keep the cost O(B G (N + U)).
_DIRECT_LIMIT = 20_000
# Up to this many (row, gripper) pairs, NumPy encodes and decodes them one at a time.
_ROW_LOOP = 4


def _encode_rows(signal: np.ndarray, num_values: int, midpoints: np.ndarray) -> np.ndarray:
    """:func:`encode_switches` one (row, gripper) at a time: fewer operations for a handful of rows."""
    B, _, G = signal.shape
    out = np.ones((B, num_values, G), dtype=signal.dtype)
    for b in range(B):
        for g in range(G):
            state = signal[b, :, g] >= 0
            out[b, 0, g] = 1.0 if state[0] else -1.0
            switches = np.flatnonzero(state[1:] != state[:-1])[: num_values - 1]
            if len(switches):
                out[b, 1 : 1 + len(switches), g] = 2 * midpoints[switches] - 1
    return out


def _accepted(tau: list[float]) -> int:
    """How many leading switch times are accepted: increasing and below 1."""
    previous, accepted = -np.inf, 0
    for value in tau:
        if not previous <= value < 1:
            break
        previous, accepted = value, accepted + 1
    return accepted


def _decode_rows(values: np.ndarray, times: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """:func:`decode_switches` one (row, gripper) at a time, for sorted ``times``: fewer operations, few rows."""
    B, G = values.shape[0], values.shape[2]
    out = np.empty((B, len(times), G), dtype=values.dtype)
    grid = times.astype(values.dtype, copy=False)
    for b in range(B):
        for g in range(G):
            tau = (values[b, 1:, g] + 1) / 2
            before = np.searchsorted(tau[: _accepted(tau.tolist())], grid, side="left")  # switches with tau < time
            even, odd = (high[g], low[g]) if values[b, 0, g] >= 0 else (low[g], high[g])  # after that many switches
            out[b, :, g] = np.where(before & 1, odd, even)
    return out


def encode_switches(signal: Array, num_values: int, midpoints: Array) -> Array:
    """Switch values (B, N, G) of normalised gripper signals (B, T, G), ``N = num_values``.

    ``signal`` counts as on where it is ``>= 0``. ``midpoints``: the spline parameters between
    consecutive steps, ``(t + 0.5) / T`` for ``t = 1..T-1``, shape (T-1,), in the backend and
    dtype of ``signal``.
    """
    if xp.is_tensor(signal) and not xp.is_tensor(xp.numpy_view(signal)):  # CPU: the same operations in NumPy
        return torch.from_numpy(encode_switches(signal.numpy(), num_values, midpoints.numpy()))
    tensor = xp.is_tensor(signal)
    B, T, G = signal.shape
    if not tensor and B * G <= _ROW_LOOP:
        return _encode_rows(signal, num_values, midpoints)
    state = signal >= 0
    level = xp.astype_like(state[:, :1], signal) * 2 - 1  # (B, 1, G) state at the first step
    if num_values == 1:
        return level
    # Every switch, in (row, gripper, time) order: the switches of one (row, gripper) are
    # consecutive, and a switch's rank is its position minus that of the first of its group.
    flips = (state[:, 1:] != state[:, :-1]).swapaxes(1, 2)  # (B, G, T-1)
    if tensor:
        flat = torch.nonzero(flips.reshape(-1)).flatten()
        out = torch.ones((B, num_values - 1, G), dtype=signal.dtype, device=signal.device)
    else:
        flat = np.flatnonzero(flips)
        out = np.ones((B, num_values - 1, G), dtype=signal.dtype)
    if len(flat):
        group, t = flat // (T - 1), flat % (T - 1)
        position = torch.arange(len(flat), device=flat.device) if tensor else np.arange(len(flat))
        new = xp.cat([group[:1] >= 0, group[1:] != group[:-1]], axis=0)  # the first switch of its group
        start = xp.where(new, position, position[:1] * 0)
        start = torch.cummax(start, 0).values if tensor else np.maximum.accumulate(start)
        rank = position - start
        keep = rank < num_values - 1  # at most N - 1 switches; no switch: u = 1, value +1
        group, t, rank = group[keep], t[keep], rank[keep]
        out[group // G, rank, group % G] = 2 * midpoints[t] - 1
    return xp.cat([level, out], axis=1)


class SwitchTables:
    """What every token id of the switch slots decodes to, per gripper DoF, for :func:`decode_switch_tokens`.

    Built from the switch values of every id, ``values[n, k, g]`` (N, V, G) — what dequantising
    id ``k`` of slot ``n`` gives, in the dtype decoding computes in — the sorted decode ``times``
    (U,) and the values written for the two states, ``low`` and ``high`` (G,): the first state of
    each id (slot 0), the switch time ``(value + 1) / 2`` and the first index of ``times`` after
    it (slots 1..N-1). As Python lists, so that a handful of rows decode in plain Python with the
    same comparisons as :func:`decode_sorted`; and per gripper as one flat table for
    :func:`decode_switch_ids`, ``switches[g]`` (N V, 1 + W) of 64-bit words, slot ``n``'s ids
    from row ``n V`` (slot 0: the first state): the switch time as float64 bits (slot 0: -inf;
    a time not below 1: NaN), then the steps the switch flips as a bit mask of ``W`` words (bit
    ``u`` of the little-endian bytes: step ``u`` is at or after the switch; slot 0: every bit
    for on); and ``byte_values[g]`` (256, 8), the eight values a byte of such a mask writes.
    """

    def __init__(self, values: np.ndarray, times: np.ndarray, low: np.ndarray, high: np.ndarray) -> None:
        self.U = U = len(times)
        self.low, self.high = low, high
        tau = (values[1:] + 1) / 2  # (N-1, V, G)
        first = _first_index(tau.reshape(1, -1, 1), times).reshape(tau.shape) if tau.size else tau.astype(np.intp)
        N1, V, G = tau.shape
        self.on = (values[0] >= 0).T.tolist()  # [g][k]: lists, for a few rows in plain Python
        self.tau = tau.transpose(2, 0, 1).tolist()  # [g][n][k]
        self.first = first.transpose(2, 0, 1).tolist()
        self.levels = list(zip(low.tolist(), high.tolist(), strict=True))  # [g]: (off, on)
        # The vectorised tables, slot 0 (the first state) included: a (row, gripper)'s state at step u is bit u of
        # the XOR of the masks of its first state (every bit when on) and of its accepted switches (the steps at
        # or after each). A switch time not below 1 is stored as NaN, slot 0's as -inf, so that one comparison
        # of consecutive slots, ``tau[n] >= tau[n - 1]``, says whether switch n may follow: a NaN never may.
        words = -(-U // 64)  # 64-bit words a mask takes
        flips = np.arange(U) >= first.transpose(2, 0, 1)[..., None]  # (G, N-1, V, U)
        packed = np.zeros((G, N1 + 1, V, 8 * words), dtype=np.uint8)
        packed[:, 1:, :, : -(-U // 8)] = np.packbits(flips, axis=-1, bitorder="little")
        packed[:, 0] = np.where((values[0] >= 0).T[..., None], 255, 0)  # the first state
        rows = np.concatenate([np.full((1, V, G), -np.inf), np.where(tau < 1, tau, np.nan).astype(np.float64)])
        table = np.empty((G, (N1 + 1) * V, 1 + words), dtype=np.uint64)  # one gather a slot: time, then mask
        table[..., 0] = rows.transpose(2, 0, 1).reshape(G, -1).view(np.uint64)
        table[..., 1:] = packed.reshape(G, (N1 + 1) * V, 8 * words).view(np.uint64)
        self.switches = list(table)  # [g] (N V, 1 + W)
        self.slot_offsets = (np.arange(N1 + 1) * V)[:, None]  # (N, 1) where each slot's ids start
        self.slots = np.arange(N1 + 1)[:, None]
        bits = (np.arange(256)[:, None] >> np.arange(8)) & 1 == 1  # (256, 8), little-endian bit order
        self.byte_values = [np.where(bits, high[g], low[g]) for g in range(G)]


def decode_switch_tokens(tokens: np.ndarray, columns: list[int], tables: SwitchTables, out: np.ndarray) -> np.ndarray:
    """Write the gripper DoFs ``columns`` (G,) of a few rows of token ids (B, N, D) into ``out`` (B, U, D).

    The values of :func:`decode_sorted` through ``tables`` (``tables.low`` / ``high`` for the two
    states), in plain Python, in place: each run of constant state is one slice assignment. For
    a control step (batch 1) this costs a fraction of the NumPy path's many small calls. Returns
    ``out``.
    """
    U = tables.U
    for b in range(len(tokens)):
        for g, column in enumerate(columns):
            ids = tokens[b, :, column].tolist()
            target = out[b, :, column]
            state = tables.on[g][ids[0]]
            taus, firsts, level = tables.tau[g], tables.first[g], tables.levels[g]
            previous, start = -np.inf, 0
            for n, k in enumerate(ids[1:]):  # the accepted switches: increasing times below 1
                t = taus[n][k]
                if not previous <= t < 1:
                    break
                previous, end = t, firsts[n][k]
                if end > start:
                    target[start:end] = level[state]
                start, state = end, not state
            if start < U:
                target[start:] = level[state]
    return out


def decode_switch_ids(tokens: np.ndarray, columns: list[int], tables: SwitchTables, out: np.ndarray) -> np.ndarray:
    """:func:`decode_switch_tokens` for many rows, vectorised: the same values, written into ``out`` (B, U, D).

    Per gripper, in the layout (slot, row) so that every operation runs along contiguous rows:
    each id's switch time and flip mask come from one gather of ``tables.switches`` (instead of
    dequantising, a floor and a search; ``take`` along axis 0, many times faster than fancy
    indexing for rows); the accepted prefix ends at the first time that is not below 1 or is
    below the one before, as in :func:`decode_sorted`; the state at every step is one bit of the
    XOR of the first state's mask and the accepted switches' masks (XOR acts on the bytes as they
    are, whatever the machine's byte order), and each byte of that word writes eight steps
    through a table. About a dozen NumPy calls a gripper, on N B ids. Returns ``out``.
    """
    B, N = tokens.shape[:2]
    U, width = tables.U, -(-tables.U // 8)
    follows = np.empty((N, B), dtype=bool)  # whether switch n may follow; a last False row ends every prefix
    follows[-1] = False
    for g, column in enumerate(columns):
        at = np.add(tokens[:, :, column].T, tables.slot_offsets, order="C")  # (N, B) into the flat tables
        switches = np.take(tables.switches[g], at, axis=0)  # (N, B, 1 + W): the time (float64 bits), then the mask
        tau = switches[..., 0].view(np.float64)
        np.greater_equal(tau[1:], tau[:-1], out=follows[:-1])
        accepted = tables.slots <= follows.argmin(axis=0)  # (N, B): the first state and the accepted switches
        word = np.bitwise_xor.reduce(switches[..., 1:], axis=0, where=accepted[..., None])  # (B, W)
        steps = np.take(tables.byte_values[g], word.view(np.uint8)[:, :width], axis=0)  # (B, width, 8)
        out[:, :, column] = steps.reshape(B, 8 * width)[:, :U]
    return out


def _first_index(tau: Array, times: np.ndarray) -> Array:
    """For each switch time, the number of ``times`` (sorted, NumPy) at or before it: ``searchsorted(..., "right")``.

    On the uniform grid ``times[i] = (i + 1) / U`` (every chunk decoded at its own steps) the
    index is ``floor(U * tau)`` corrected by one comparison each way: the same integers as a
    binary search, with fewer operations (benchmarks/tokenizer_speed.py times the decoder).
    """
    U = len(times)
    tensor = xp.is_tensor(tau)
    grid = torch.as_tensor(times, dtype=tau.dtype, device=tau.device) if tensor else times.astype(tau.dtype)
    if U and np.array_equal(times, np.arange(1, U + 1) / U):
        lo = -torch.inf if tensor else -np.inf
        ext = (
            torch.cat([grid.new_full((1,), lo), grid, grid.new_full((1,), -lo)])
            if tensor
            else (np.concatenate([[lo], grid, [-lo]]).astype(grid.dtype))
        )  # ext[j] = times[j - 1], ext[j + 1] = times[j]
        j = (tau * U).floor().clip(0, U).long() if tensor else np.clip(np.floor(tau * U), 0, U).astype(np.intp)
        j = j + xp.astype_like(ext[j + 1] <= tau, j)
        return j - xp.astype_like(ext[j] > tau, j)
    if tensor:
        return torch.searchsorted(grid, tau.contiguous(), right=True)
    return np.searchsorted(grid, tau, side="right")


def _ordered_prefix(tau: Array) -> Array:
    """Switch times with every slot from the first one that is ``>= 1`` or below its predecessor set to 1."""
    if tau.shape[1] == 0:
        return tau
    if xp.is_tensor(tau):
        prev = torch.cat([torch.full_like(tau[:, :1], -torch.inf), tau[:, :-1]], dim=1)
        keep = torch.cumprod(((tau < 1) & (tau >= prev)).to(torch.uint8), dim=1).bool()
        return torch.where(keep, tau, torch.ones_like(tau))
    prev = np.concatenate([np.full_like(tau[:, :1], -np.inf), tau[:, :-1]], axis=1)
    keep = np.logical_and.accumulate((tau < 1) & (tau >= prev), axis=1)
    return np.where(keep, tau, 1.0).astype(tau.dtype, copy=False)


def _levels(low: Array | float, high: Array | float, G: int, like: Array) -> tuple[Array, Array]:
    """The two output values as (G,) arrays in the backend, device and dtype of ``like``."""
    if xp.is_tensor(like):
        if not (xp.is_tensor(low) and xp.is_tensor(high) and low.dtype == high.dtype == like.dtype):
            low, high = (torch.as_tensor(v, dtype=like.dtype, device=like.device) for v in (low, high))
        return low.expand(G), high.expand(G)
    if not (isinstance(low, np.ndarray) and isinstance(high, np.ndarray) and low.dtype == high.dtype == like.dtype):
        low, high = (np.asarray(v, dtype=like.dtype) for v in (low, high))
    if low.shape == high.shape == (G,):
        return low, high
    return np.broadcast_to(low, (G,)), np.broadcast_to(high, (G,))


def decode_switches(values: Array, times: np.ndarray, low: Array | float = -1.0, high: Array | float = 1.0) -> Array:
    """Gripper signals (B, U, G), each value exactly ``low`` or ``high``, at spline parameters ``times`` (U,), NumPy.

    ``values``: switch values (B, N, G) from :func:`encode_switches` (or a model's output: any
    values decode). The state at ``u`` is the first state flipped once per switch time ``< u``,
    counting the switch times up to the first that is ``>= 1`` or out of order (see above).
    ``low``, ``high``: the values written for the off and on states, scalars or (G,) in the
    backend of ``values`` (for instance a gripper's raw closed and open positions); by default
    the normalised -1 and +1.
    """
    times = np.asarray(times, dtype=np.float64)
    if len(times) > 1 and not (times[1:] >= times[:-1]).all():  # sort the times, then put them back in order
        order = np.argsort(times, kind="stable")
        inverse = np.empty_like(order)
        inverse[order] = np.arange(len(order))
        return decode_sorted(values, times[order], low, high)[:, inverse]
    return decode_sorted(values, times, low, high)


def decode_sorted(values: Array, times: np.ndarray, low: Array | float = -1.0, high: Array | float = 1.0) -> Array:
    """:func:`decode_switches` for ``times`` known to be sorted (float64 NumPy): skips that check."""
    if xp.is_tensor(values) and not xp.is_tensor(xp.numpy_view(values)):  # CPU: the same operations in NumPy
        as_numpy = [v.numpy() if xp.is_tensor(v) else v for v in (low, high)]
        return torch.from_numpy(decode_sorted(values.numpy(), times, *as_numpy))
    B, N, G = values.shape
    U = len(times)
    tensor = xp.is_tensor(values)
    low, high = _levels(low, high, G, values)
    if not tensor and B * G <= _ROW_LOOP:
        return _decode_rows(values, times, low, high)
    on = values[:, :1] >= 0  # (B, 1, G) the first state
    tau = _ordered_prefix((values[:, 1:] + 1) / 2)  # (B, N-1, G); ignored switches at u = 1 never count
    if B * U * N * G <= _DIRECT_LIMIT:  # small batches: compare every time with every switch
        grid = (
            torch.as_tensor(times, dtype=values.dtype, device=values.device) if tensor else times.astype(values.dtype)
        )
        odd = (grid[None, :, None, None] > tau[:, None]).sum(2) % 2 == 1  # (B, U, G)
        return xp.where(odd != on, high, low)
    # Every switch counts from the first time after it on (times[u] > tau). The accepted switch
    # times are sorted (the rest sit at u = 1, after every time), so their first indices cut each
    # (row, gripper) into N runs of constant state, alternating from the first state.
    first = _first_index(tau, times)  # (B, N-1, G), non-decreasing along the switches
    if tensor:
        zeros = torch.zeros((B, 1, G), dtype=first.dtype, device=first.device)
        lengths = torch.diff(torch.cat([zeros, first, torch.full_like(zeros, U)], dim=1), dim=1)  # (B, N, G)
        flip = torch.arange(N, device=values.device)[None, :, None] % 2 == 1
        runs = torch.where(flip != on, high, low)  # (B, N, G)
        flat = torch.repeat_interleave(runs.transpose(1, 2).reshape(-1), lengths.transpose(1, 2).reshape(-1))
        return flat.view(B, G, U).transpose(1, 2)
    zeros = np.zeros((B, 1, G), dtype=first.dtype)
    lengths = np.diff(np.concatenate([zeros, first, zeros + U], axis=1), axis=1)  # (B, N, G)
    runs = np.where((np.arange(N)[None, :, None] % 2 == 1) != on, high, low)  # (B, N, G)
    flat = np.repeat(runs.transpose(0, 2, 1).ravel(), lengths.transpose(0, 2, 1).ravel())
    return flat.reshape(B, G, U).transpose(0, 2, 1)


class GripperDataWarning(UserWarning):
    """A DoF declared a binary gripper (``gripper_dims``) whose fitting data take more than two values."""


def warn_if_not_binary(samples: np.ndarray, gripper_dims: tuple[int, ...]) -> None:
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


class GripperColumns:
    """The gripper DoFs of a BEAST tokenizer: their columns of the control points, written and read by the codec.

    One object per tokenizer holds what the gripper columns need (which DoFs, ``N``, the encoding,
    the chunk's times) and the tables of the switch codec's fast paths: a control step (a few
    rows) encodes to bins and decodes from ids in plain Python through tables of what every switch
    step and every id gives; larger batches go through the vectorised codec above. The values are
    the same either way (tests/test_gripper.py compares them). The fitted constants ``K`` (the
    tokenizer's, in one backend and dtype) are passed in; :meth:`clear` drops the tables when they
    change.

    Attributes
    ----------
    TABLE_ROWS : int
        Up to this many (row, gripper) pairs encode to bins in plain Python (measured faster than
        the array calls up to about 16 rows; benchmarks/gripper_control_step.py).
    DECODE_ROWS : int
        Up to this many decode from ids in plain Python (above it the vectorised bit-mask decode is
        faster: about 3 us a row against 16 us a call).
    """

    TABLE_ROWS = 16
    DECODE_ROWS = 6

    def __init__(
        self, dims: list[int], at: slice | list[int], num_basis: int, vocab_size: int, times: np.ndarray,
        encoding: str, segment_operator: np.ndarray,
    ) -> None:  # fmt: skip
        self.dims, self.at, self.num_basis, self.vocab_size = list(dims), at, num_basis, vocab_size
        self.times, self.encoding, self.segment_operator = times, encoding, segment_operator
        self._tables: dict[Any, Any] = {}

    def clear(self) -> None:
        """Forget the tables (the fitted constants changed)."""
        self._tables = {}

    # ------------------------------------------------------------------ encoding
    def write(self, ctrl: Array, x: Array, K: Any, normalized: Callable[[], Array], cache: Any, *, bins: bool) -> None:
        """Overwrite the gripper columns of ``ctrl`` (B, N, D) with the encoding of raw actions ``x`` (B, T, D).

        Normalised values, or with ``bins`` fractional bin indices. ``normalized()`` gives the
        gripper columns of ``x`` normalised (the segments encoding reads them); ``K`` holds the
        constants in the dtype of ``x``. The switch codec works on NumPy views of CPU tensors: the
        same elementwise operations at a fraction of torch's per-call cost, which dominates at batch 1.
        """
        at = self.at
        if self.encoding == "segments":
            g = normalized()
            values = cache.get(("segments",), g, lambda: self.segment_operator) @ g
        else:
            ctrl, x = xp.numpy_view(ctrl), xp.numpy_view(x)
            if bins and not xp.is_tensor(x) and len(x) * len(self.dims) <= self.TABLE_ROWS:
                self._write_bins(ctrl, x, K)  # a control step: plain Python, the same values
                return
            # Only the sign of the normalised signal matters, and raw - centre has the same sign.
            values = encode_switches(x[..., at] - K.grip_center, self.num_basis, K.midpoints)
        ctrl[..., at] = xp.affine_(values, K.grip_q_scale, K.grip_q_offset) if bins else values

    def _write_bins(self, ctrl: np.ndarray, x: np.ndarray, K: Any) -> None:
        """The gripper columns of ``ctrl`` (a few rows) in bins from raw actions ``x``, through tables of every
        slot's bin per switch step.

        The same values, operation for operation, as :func:`encode_switches` followed by the affine
        map to bins, which a control step would spend a dozen small array calls on. A state is on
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
            centre = np.broadcast_to(K.grip_center, (len(self.dims),)).astype(x.dtype).tolist()
            tables = self._tables[key] = (first, switch, unused, centre)
        first, switch, unused, centre = tables
        N = self.num_basis
        for b in range(len(x)):
            for g, dof in enumerate(self.dims):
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
    def from_tokens(
        self, view: Array, K: Any, *, default_times: bool
    ) -> tuple[Array | None, Callable[[np.ndarray], None] | None]:
        """The gripper slots of token ids ``view`` (B, N, D): ``(values, None)`` or ``(None, write)``.

        ``values`` are the normalised control values (B, N, G) for :meth:`decode`; ``write(out)``
        instead writes the decoded gripper values into ``out`` (B, T, D) through the id tables (NumPy
        ids decoded at the default times, positions only: a control step's case). ``K`` holds the
        constants in the output's dtype.
        """
        if default_times and not xp.is_tensor(view) and self.encoding == "switches":
            tables = self._switch_tables(K)
            decode = decode_switch_tokens if len(view) * len(self.dims) <= self.DECODE_ROWS else decode_switch_ids

            def write(out: np.ndarray) -> None:
                decode(view, self.dims, tables, out)

            return None, write
        step = K.grip_step
        g = self.at
        product = view[..., g] * step if xp.is_tensor(view) else np.multiply(view[..., g], step, dtype=step.dtype)
        return xp.affine_(product, 1.0, K.grip_low), None

    def _switch_tables(self, K: Any) -> SwitchTables:
        """What every id of the gripper slots decodes to, in ``K``'s dtype (built once per dtype)."""
        dtype = K.grip_step.dtype
        found = self._tables.get(dtype)
        if found is None:
            ids = np.arange(self.vocab_size)[None, :, None]
            values = np.multiply(ids, K.grip_step[:, None, :], dtype=dtype)
            values += K.grip_low[:, None, :]  # as decode dequantises: (N, V, G)
            found = self._tables[dtype] = SwitchTables(values, self.times, K.grip_off, K.grip_on)
        return found

    def decode(self, cg: Array, u: np.ndarray, K: Any, cache: Any) -> Array:
        """Raw gripper values (B, U, G) from normalised gripper control values ``cg`` (B, N, G) at times ``u``."""
        if self.encoding == "segments":
            basis = cache.get(("seg_basis", u.tobytes()), cg, lambda: design_matrix(u, self.num_basis, 0))
            return basis @ cg * K.grip_half + K.grip_center  # a constant DoF (half 0) decodes to its value
        # the raw values of -1 and +1: no unnormalising pass; the default times are sorted
        decode = decode_sorted if u is self.times else decode_switches
        return decode(cg, u, K.grip_off, K.grip_on)
