"""Smooth multi-DoF action chunks with optional binary grippers, for demos, tests and benchmarks."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = ["smooth_chunks"]


def smooth_chunks(
    num_chunks: int,
    seq_len: int,
    action_dim: int,
    *,
    seed: int = 0,
    num_sines: int = 3,
    span: float = 1.0,
    gripper_dims: Sequence[int] = (),
) -> NDArray[np.float64]:
    """Sums of random sines per DoF, in ``[-1, 1]``, and square-wave grippers.

    Each DoF is ``mean_k amp_k sin(2 pi f_k t + phase_k)`` with ``amp ~ U(-1, 1)``,
    ``f ~ U(0.2, 1.5)`` cycles per chunk and ``phase ~ U(0, 2 pi)``, sampled at
    ``t = linspace(0, span, seq_len)``. Each gripper DoF is ``+1`` where
    ``sin(2 pi g t + gphase) >= 0`` and ``-1`` elsewhere, ``g ~ U(0.25, 1)``, so a chunk holds
    zero, one or two switches. With ``span = 1`` and one gripper these are the same draws in
    the same order as the synthetic chunks we used to measure the official BEAST code, so
    figures measured on it compare one to one.

    Parameters
    ----------
    num_chunks, seq_len, action_dim : int
        Output shape ``(B, T, D)``.
    seed : int
        Seed of ``numpy.random.default_rng``.
    num_sines : int
        Sines per DoF ``K``.
    span : float
        Chunk lengths covered by the ``seq_len`` samples; ``span = 3`` with ``3 * T`` samples
        gives one signal that cuts into three consecutive chunks with the same statistics.
    gripper_dims : sequence of int
        DoFs replaced by binary grippers (all share one square wave per chunk).

    Returns
    -------
    chunks : ndarray, shape (num_chunks, seq_len, action_dim), float64

    Examples
    --------
    >>> smooth_chunks(1000, 50, 7)[0, 0, :3].round(6)
    array([0.105578, 0.045947, 0.009797])
    """
    rng = np.random.default_rng(seed)
    shape = (num_chunks, action_dim, num_sines)
    amp = rng.uniform(-1, 1, shape)
    freq = rng.uniform(0.2, 1.5, shape)
    phase = rng.uniform(0, 2 * np.pi, shape)
    t = np.linspace(0, span, seq_len)[None, :, None, None]
    x = (amp[:, None] * np.sin(2 * np.pi * freq[:, None] * t + phase[:, None])).sum(-1) / num_sines
    if len(gripper_dims):
        gfreq = rng.uniform(0.25, 1.0, (num_chunks,))
        gphase = rng.uniform(0, 2 * np.pi, (num_chunks,))
        wave = np.sin(2 * np.pi * gfreq[:, None] * t[..., 0, 0] + gphase[:, None])
        x[..., list(gripper_dims)] = np.where(wave >= 0, 1.0, -1.0)[..., None]
    return x
