"""The switch encoding of binary grippers: a gripper chunk as its first state and its switch times.

A binary gripper signal (normalised to -1 / +1) over ``T`` steps becomes ``N`` values in
``[-1, 1]``: value 0 is the state at the first step, values ``1..N-1`` the spline parameters of
up to ``N - 1`` state switches (``2 u - 1``; ``+1``, i.e. ``u = 1``, when there are fewer), each at
the midpoint between the two steps where the state changes. Decoding counts the switches before
each requested time. Signals with at most ``N - 1`` switches per chunk come back exactly.
Both functions are pure and work on NumPy arrays and torch tensors alike.
"""

from __future__ import annotations

from beast import _arrays as xp
from beast._arrays import Array

__all__ = ["decode_switches", "encode_switches"]


def encode_switches(signal: Array, ranks: Array, midpoints: Array) -> Array:
    """Switch values (B, N, G) of normalised gripper signals (B, T, G).

    ``ranks``: ``1..N-1`` as floats, (N-1,); ``midpoints``: spline parameters between
    consecutive steps, ``(t + 0.5) / T`` for ``t = 1..T-1``, (T-1,); both in the backend and
    dtype of ``signal``.
    """
    state = signal >= 0
    level = xp.astype_like(state[:, :1], signal) * 2 - 1  # (B, 1, G) state at the first step
    if ranks.shape[0] == 0:
        return level
    flips = state[:, 1:] != state[:, :-1]  # (B, T-1, G): switch between steps t and t+1
    rank = flips.cumsum(1)  # the k-th switch has rank k
    nth = flips[..., None] & (xp.astype_like(rank, signal)[..., None] == ranks)  # (B, T-1, G, N-1)
    tau = (xp.astype_like(nth, signal) * midpoints[:, None, None]).sum(1)  # (B, G, N-1)
    tau = xp.where(nth.any(1), tau, 1.0)  # no such switch: u = 1
    return xp.cat([level, (2 * tau - 1).swapaxes(1, 2)], axis=1)


def decode_switches(values: Array, times: Array) -> Array:
    """Normalised gripper signals (B, U, G), exactly -1 or +1, at spline parameters ``times`` (U,).

    ``values``: switch values (B, N, G) from :func:`encode_switches` (or a model's output: any
    values in [-1, 1] decode).
    """
    level = xp.astype_like(values[:, :1] >= 0, values) * 2 - 1  # (B, 1, G)
    tau = (values[:, 1:] + 1) / 2  # (B, N-1, G)
    count = (times[None, :, None, None] > tau[:, None]).sum(2)  # (B, U, G) switches before each time
    return level * (1 - 2 * xp.astype_like(count % 2, values))
