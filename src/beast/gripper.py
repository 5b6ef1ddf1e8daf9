"""The switch encoding of binary grippers: a gripper chunk as its first state and its switch times.

A binary gripper signal (normalised to -1 / +1) over ``T`` steps becomes ``N`` values in
``[-1, 1]``: value 0 is the state at the first step, values ``1..N-1`` the spline parameters of
up to ``N - 1`` state switches (``2 u - 1``; ``+1``, i.e. ``u = 1``, when there are fewer), in
increasing order, each at the midpoint between the two steps where the state changes. Signals
with at most ``N - 1`` switches per chunk come back exactly.

Decoding reads the switch times as an encoding writes them: increasing, then ``+1`` for the
unused slots. It stops at the first time that is not below 1 or lower than the one before, and
ignores the rest: a wrong token in an unused slot (most slots of most chunks) then changes
nothing, and a wrong switch time moves or drops that switch instead of adding one. Measured
(``benchmarks/tokenizer_robustness.py``): after one random token substitution per chunk the
gripper error falls from 0.295 (counting every switch) to 0.060, below the official
degree-0 segment encoding's 0.101, while clean round trips stay exact.

Both functions are pure, work on NumPy arrays and torch tensors alike, and cost O(B G (T + N))
(a scatter of the switches; runs of constant state between the sorted switch times), not
O(B G T N).
"""

from __future__ import annotations

import numpy as np
import torch

from beast import _arrays as xp
from beast._arrays import Array

__all__ = ["decode_switches", "encode_switches"]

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
            out[b, 1 : 1 + len(switches), g] = 2 * midpoints[switches] - 1
    return out


def _decode_rows(values: np.ndarray, times: np.ndarray) -> np.ndarray:
    """:func:`decode_switches` one (row, gripper) at a time, for sorted ``times``: fewer operations, few rows."""
    B, G = values.shape[0], values.shape[2]
    out = np.empty((B, len(times), G), dtype=values.dtype)
    grid = times.astype(values.dtype, copy=False)
    for b in range(B):
        for g in range(G):
            tau, previous, accepted = (values[b, 1:, g] + 1) / 2, -np.inf, 0
            for value in tau.tolist():  # the switch times up to the first unused or out-of-order one
                if not previous <= value < 1:
                    break
                previous, accepted = value, accepted + 1
            before = np.searchsorted(tau[:accepted], grid, side="left")  # switches with tau < time
            first = values[b, 0, g] >= 0
            out[b, :, g] = np.where((before & 1).astype(bool) != first, 1.0, -1.0)
    return out


def _on_cpu(x: Array) -> bool:
    """A CPU tensor whose codec runs faster as NumPy on the same memory (no copy either way)."""
    return xp.is_tensor(x) and x.device.type == "cpu" and not x.requires_grad


def encode_switches(signal: Array, num_values: int, midpoints: Array) -> Array:
    """Switch values (B, N, G) of normalised gripper signals (B, T, G), ``N = num_values``.

    ``midpoints``: the spline parameters between consecutive steps, ``(t + 0.5) / T`` for
    ``t = 1..T-1``, shape (T-1,), in the backend and dtype of ``signal``.
    """
    if _on_cpu(signal):  # the same operations, with NumPy's smaller per-call cost
        return torch.from_numpy(encode_switches(signal.numpy(), num_values, midpoints.numpy()))
    if not xp.is_tensor(signal) and signal.shape[0] * signal.shape[2] <= _ROW_LOOP:
        return _encode_rows(signal, num_values, midpoints)
    state = signal >= 0
    level = xp.astype_like(state[:, :1], signal) * 2 - 1  # (B, 1, G) state at the first step
    if num_values == 1:
        return level
    B, T, G = signal.shape
    flips = state[:, 1:] != state[:, :-1]  # (B, T-1, G): a switch between steps t and t+1
    rank = flips.cumsum(1)  # the k-th switch has rank k
    keep = (flips & (rank < num_values)).reshape(-1)
    if xp.is_tensor(signal):
        flat = torch.nonzero(keep).flatten()
        out = torch.ones((B, num_values - 1, G), dtype=signal.dtype, device=signal.device)
    else:
        flat = np.flatnonzero(keep)
        out = np.ones((B, num_values - 1, G), dtype=signal.dtype)
    b, rest = flat // ((T - 1) * G), flat % ((T - 1) * G)
    t, g = rest // G, rest % G
    out[b, rank.reshape(-1)[flat] - 1, g] = 2 * midpoints[t] - 1  # no such switch: u = 1, value +1
    return xp.cat([level, out], axis=1)


def _first_index(tau: Array, times: np.ndarray) -> Array:
    """For each switch time, the number of ``times`` (sorted, NumPy) at or before it: ``searchsorted(..., "right")``.

    On the uniform grid ``times[i] = (i + 1) / U`` (every chunk decoded at its own steps) the
    index is ``floor(U * tau)`` corrected by one comparison each way: the same integers as a
    binary search, about 10x faster.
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


def decode_switches(values: Array, times: np.ndarray) -> Array:
    """Normalised gripper signals (B, U, G), exactly -1 or +1, at spline parameters ``times`` (U,), NumPy.

    ``values``: switch values (B, N, G) from :func:`encode_switches` (or a model's output: any
    values decode). The state at ``u`` is the first state flipped once per switch time ``< u``,
    counting the switch times up to the first that is ``>= 1`` or out of order (see above).
    """
    if _on_cpu(values):  # the same operations, with NumPy's smaller per-call cost
        return torch.from_numpy(decode_switches(values.numpy(), times))
    times = np.asarray(times, dtype=np.float64)
    if len(times) > 1 and not (times[1:] >= times[:-1]).all():  # sort the times, then put them back in order
        order = np.argsort(times, kind="stable")
        inverse = np.empty_like(order)
        inverse[order] = np.arange(len(order))
        return decode_switches(values, times[order])[:, inverse]
    B, N, G = values.shape
    U = len(times)
    tensor = xp.is_tensor(values)
    if not tensor and B * G <= _ROW_LOOP:
        return _decode_rows(values, times)
    tau = _ordered_prefix((values[:, 1:] + 1) / 2)  # (B, N-1, G); ignored switches at u = 1 never count
    if B * U * N * G <= _DIRECT_LIMIT:  # small batches (a control step): compare every time with every switch
        grid = (
            torch.as_tensor(times, dtype=values.dtype, device=values.device) if tensor else times.astype(values.dtype)
        )
        odd = (grid[None, :, None, None] > tau[:, None]).sum(2) % 2 == 1  # (B, U, G)
        return xp.astype_like(odd != (values[:, :1] >= 0), values) * 2 - 1
    # Every switch counts from the first time after it on (times[u] > tau). The accepted switch
    # times are sorted (the rest sit at u = 1, after every time), so their first indices cut each
    # (row, gripper) into N runs of constant state, alternating from the first state.
    first = _first_index(tau, times)  # (B, N-1, G), non-decreasing along the switches
    if tensor:
        zeros = torch.zeros((B, 1, G), dtype=first.dtype, device=first.device)
        lengths = torch.diff(torch.cat([zeros, first, torch.full_like(zeros, U)], dim=1), dim=1)  # (B, N, G)
        level = torch.where(values[:, :1] >= 0, 1.0, -1.0).to(values.dtype)  # (B, 1, G)
        flip = torch.arange(N, device=values.device)[None, :, None] % 2 == 1
        runs = torch.where(flip, -level, level)  # (B, N, G)
        flat = torch.repeat_interleave(runs.transpose(1, 2).reshape(-1), lengths.transpose(1, 2).reshape(-1))
        return flat.view(B, G, U).transpose(1, 2)
    zeros = np.zeros((B, 1, G), dtype=first.dtype)
    lengths = np.diff(np.concatenate([zeros, first, zeros + U], axis=1), axis=1)  # (B, N, G)
    level = np.where(values[:, :1] >= 0, 1.0, -1.0).astype(values.dtype)  # (B, 1, G)
    runs = np.where(np.arange(N)[None, :, None] % 2 == 1, -level, level)  # (B, N, G)
    flat = np.repeat(runs.transpose(0, 2, 1).ravel(), lengths.transpose(0, 2, 1).ravel())
    return flat.reshape(B, G, U).transpose(0, 2, 1)
