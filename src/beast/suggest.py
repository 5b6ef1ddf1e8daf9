"""How many control points a dataset needs: the paper's appendix heuristic.

Fit BEAST on a sample of chunks for every candidate ``N``, measure the reconstruction MSE in
normalised units, and take the smallest ``N`` under the threshold (1e-2 in the paper).
"""

from __future__ import annotations

import warnings
from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from beast import _arrays as xp
from beast._arrays import Array
from beast._config import check_arg
from beast.tokenizer import BeastTokenizer

__all__ = ["NumBasisSuggestion", "suggest_num_basis"]


class NumBasisSuggestion(NamedTuple):
    """Result of :func:`suggest_num_basis`: the chosen ``N`` and the MSE of every ``N`` tried."""

    num_basis: int
    mse: dict[int, float]


def suggest_num_basis(
    actions: ArrayLike | Array,
    seq_len: int | None = None,
    *,
    degree: int = 4,
    threshold: float | None = None,
    candidates: list[int] | range | None = None,
    quantized: bool = True,
    metric: Literal["per_step", "integrated"] = "per_step",
    **tokenizer_options: Any,
) -> NumBasisSuggestion:
    """Smallest number of control points whose reconstruction MSE is below ``threshold``.

    The paper's appendix heuristic: fit BEAST on a sample of chunks (100 or more), measure the
    reconstruction MSE in normalised units and take the smallest ``N`` under 1e-2.

    It measures what a spline can represent, not what a policy learns to predict: on smooth
    demonstrations every ``N`` passes and the smallest candidate comes back, a lower bound (on
    ALOHA Insertion a policy needed more control points than it returns: docs/results/aloha.md);
    read the returned ``mse`` and prefer the ``N`` where the quantised error stops falling
    towards the quantisation floor.

    Parameters
    ----------
    actions : ndarray or Tensor, shape (B, T, D) or (S, D)
        Raw chunks, or consecutive actions cut into every window of ``seq_len`` steps.
    seq_len : int, optional
        Steps per chunk; taken from ``actions`` when it is 3-D.
    degree : int
        B-spline degree.
    threshold : float, optional
        MSE bound in normalised units (actions mapped to about ``[-1, 1]``); default 1e-2 for
        ``metric="per_step"`` (the paper's) and 1e-4 for ``"integrated"``.
    candidates : iterable of int, optional
        Values of ``N`` to try; default every ``N`` from ``degree + 1`` (``degree`` with
        ``integrate=True``) to ``seq_len``.
    quantized : bool
        Measure the token round trip (True) or the continuous fit alone (False).
    metric : {"per_step", "integrated"}
        ``"per_step"``: the MSE of every action (the paper's). ``"integrated"``, for delta actions:
        the MSE of the running sum of the errors over the chunk divided by ``T``, over the
        non-gripper DoFs (the drift of the reached position;
        :func:`beast.experiments.compare.chunk_errors`), which human jitter smoothed away hardly
        moves (docs/tokenizer.md, human teleoperation data).
    **tokenizer_options
        Passed to :class:`BeastTokenizer` (``vocab_size``, ``gripper_dims``, ``ridge``, ...).

    Returns
    -------
    NumBasisSuggestion
        ``(num_basis, mse)``; ``mse`` maps every ``N`` tried to its MSE. If no ``N`` meets the
        threshold, ``num_basis`` is the one with the lowest MSE and a warning is issued.
    """
    degree = check_arg("degree", degree, int, ge=0)
    seq_len = check_arg("seq_len", seq_len, int | None, ge=1)
    x = xp.to_numpy64(xp.as_float_array(actions, "actions"))
    xp.check_finite(x, "actions")
    if x.ndim == 3:
        if seq_len is not None and seq_len != x.shape[1]:
            raise ValueError(f"`seq_len` expected {x.shape[1]} to match actions of shape {x.shape}, got {seq_len}")
        seq_len, chunks = x.shape[1], x
    elif x.ndim == 2:
        if seq_len is None:
            raise ValueError("`seq_len` is required when `actions` has shape (S, D)")
        if x.shape[0] < seq_len:
            raise ValueError(f"`actions` expected at least seq_len = {seq_len} rows, got shape {x.shape}")
        chunks = np.concatenate(list(xp.iter_chunks(x, seq_len)))
    else:
        raise ValueError(f"`actions` expected shape (B, T, D) or (S, D), got {x.shape}")
    check_arg("metric", metric, Literal["per_step", "integrated"])
    threshold = 1e-2 if threshold is None and metric == "per_step" else (1e-4 if threshold is None else threshold)
    threshold = check_arg("threshold", threshold, float, gt=0)
    first = degree + (0 if tokenizer_options.get("integrate") else 1)
    candidates = list(range(first, seq_len + 1) if candidates is None else candidates)
    if not candidates:
        raise ValueError("`candidates` expected at least one value")
    mse: dict[int, float] = {}
    for n in sorted(set(candidates)):
        tok = BeastTokenizer(x.shape[-1], seq_len, n, degree=degree, **tokenizer_options).fit(chunks)
        recon = tok.decode(tok.encode(chunks)) if quantized else tok.decode_continuous(tok.encode_continuous(chunks))
        err = tok.normalizer.normalize(recon) - tok.normalizer.normalize(chunks)
        if metric == "integrated":
            joint = [d for d in range(err.shape[-1]) if d not in tok.gripper_dims]
            err = np.cumsum(err[..., joint], axis=1) / seq_len
        mse[n] = float(np.mean(err**2))
    good = [n for n in mse if mse[n] < threshold]
    if good:
        return NumBasisSuggestion(min(good), mse)

    best = min(mse, key=mse.get)
    warnings.warn(
        f"no num_basis in {sorted(mse)} reaches MSE < {threshold}; returning the best, {best} (MSE {mse[best]:.3g})",
        stacklevel=2,
    )
    return NumBasisSuggestion(best, mse)
