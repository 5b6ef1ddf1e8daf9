"""Pure B-spline math for BEAST: knots, design matrices, fitting and derivatives.

Everything here is stateless NumPy on float64. :class:`beast.BeastTokenizer` builds
its matrices from these functions once per configuration and then only multiplies.

Conventions
-----------
* ``degree`` is the polynomial degree ``P`` (never "order"); ``num_basis`` is ``N``.
* Knots are clamped uniform on ``[0, 1]``: ``P + 1`` zeros, ``N - P - 1`` uniform interior
  knots, ``P + 1`` ones, so ``M + 1 = N + P + 1`` knots in all (paper §3).
* Degree-0 pieces are left-open, ``k_n < u <= k_{n+1}``, with ``u = 0`` in the first piece.
  For degree >= 1 this choice changes nothing (the basis is continuous), for degree 0 it
  makes the tokenizer's sample times ``u_t = t / T``, ``t = 1..T``, fall exactly one per
  piece when ``N = T`` (action chunking, paper Remark 1). scipy uses right-open pieces; the
  two agree everywhere except at interior knots.

References
----------
C. de Boor, "A Practical Guide to Splines", Springer, 1978 (Cox–de Boor recursion,
derivatives of B-splines).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "check_schoenberg_whitney",
    "clamped_uniform_knots",
    "continuation_operator",
    "continue_control_points",
    "design_matrix",
    "fit_control_points",
    "fit_operators",
    "ridge_projection",
]


def clamped_uniform_knots(num_basis: int, degree: int) -> NDArray[np.float64]:
    """Clamped uniform knot vector on ``[0, 1]``.

    Parameters
    ----------
    num_basis : int
        Number of basis functions (control points) ``N``, at least ``degree + 1``.
    degree : int
        Polynomial degree ``P >= 0``.

    Returns
    -------
    knots : ndarray, shape (N + P + 1,)
        ``P + 1`` zeros, ``N - P - 1`` uniform interior knots, ``P + 1`` ones.

    Raises
    ------
    ValueError
        If ``degree < 0`` or ``num_basis < degree + 1``.

    Examples
    --------
    >>> clamped_uniform_knots(5, 2)
    array([0.        , 0.        , 0.        , 0.33333333, 0.66666667,
           1.        , 1.        , 1.        ])
    """
    if degree < 0:
        raise ValueError(f"`degree` expected an integer >= 0, got {degree}")
    if num_basis < degree + 1:
        raise ValueError(f"`num_basis` expected >= degree + 1 = {degree + 1} for degree {degree}, got {num_basis}")
    # j / M by division (not linspace) so that a sample t / T that equals a knot in exact
    # arithmetic equals it in floating point too (division is correctly rounded).
    pieces = num_basis - degree
    interior = np.arange(1, pieces, dtype=np.float64) / pieces
    return np.concatenate([np.zeros(degree + 1), interior, np.ones(degree + 1)])


def _safe_inverse(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """``1 / x`` with ``1 / 0 := 0``: the Cox–de Boor convention for repeated knots."""
    out = np.zeros_like(x)
    np.divide(1.0, x, out=out, where=x > 0)
    return out


def _cox_de_boor(u: NDArray[np.float64], knots: NDArray[np.float64], degree: int) -> NDArray[np.float64]:
    """All ``len(knots) - degree - 1`` basis functions of ``degree`` at ``u``, shape (U, n)."""
    num_intervals = len(knots) - 1
    lo, hi = knots[:-1], knots[1:]
    col = u[:, None]
    basis = ((lo < col) & (col <= hi)).astype(np.float64)  # (U, M) left-open pieces
    # u = 0 belongs to the first non-empty piece (the clamped start).
    first = int(np.argmax(hi > lo)) if num_intervals else 0
    basis[u <= knots[0], :] = 0.0
    basis[u <= knots[0], first] = 1.0
    for q in range(1, degree + 1):
        n = num_intervals - q
        left = (col - knots[:n]) * _safe_inverse(knots[q : q + n] - knots[:n])
        right = (knots[q + 1 : q + 1 + n] - col) * _safe_inverse(knots[q + 1 : q + 1 + n] - knots[1 : 1 + n])
        basis = left * basis[:, :n] + right * basis[:, 1 : n + 1]
    return basis


def design_matrix(
    u: ArrayLike,
    num_basis: int,
    degree: int,
    *,
    derivative: int = 0,
) -> NDArray[np.float64]:
    """Clamped uniform B-spline basis (or its derivative) at the parameters ``u``.

    Parameters
    ----------
    u : array_like, shape (U,)
        Spline parameters in ``[0, 1]``.
    num_basis : int
        Number of basis functions ``N >= degree + 1``.
    degree : int
        Polynomial degree ``P >= 0``.
    derivative : int, optional
        Order ``r >= 0`` of the derivative with respect to ``u``. Orders above ``P`` give zeros.

    Returns
    -------
    basis : ndarray, shape (U, N)
        ``basis[i, n]`` is ``d^r Phi_n^P / du^r`` at ``u[i]``; a curve is ``basis @ control_points``.

    Raises
    ------
    ValueError
        If ``u`` is not 1-D, not finite or outside ``[0, 1]``, or if the degree, the number of
        basis functions or the derivative order is invalid.

    Notes
    -----
    Derivatives use de Boor's identity, applied ``r`` times from degree ``P - r`` upwards:

    .. math:: \\frac{d}{du}\\Phi_n^q = \\frac{q}{k_{n+q}-k_n}\\Phi_n^{q-1}
              - \\frac{q}{k_{n+q+1}-k_{n+1}}\\Phi_{n+1}^{q-1}

    Examples
    --------
    >>> B = design_matrix([0.0, 0.5, 1.0], num_basis=4, degree=3)
    >>> B.sum(axis=1)  # partition of unity
    array([1., 1., 1.])
    >>> B[0], B[-1]  # clamped: the curve starts at the first and ends at the last control point
    (array([1., 0., 0., 0.]), array([0., 0., 0., 1.]))
    """
    u = np.asarray(u, dtype=np.float64)
    if u.ndim != 1:
        raise ValueError(f"`u` expected a 1-D array of spline parameters, got shape {u.shape}")
    if u.size and (not np.isfinite(u).all() or u.min() < 0.0 or u.max() > 1.0):
        raise ValueError(f"`u` expected finite values in [0, 1], got min {np.nanmin(u):.6g}, max {np.nanmax(u):.6g}")
    if derivative < 0:
        raise ValueError(f"`derivative` expected an integer >= 0, got {derivative}")
    knots = clamped_uniform_knots(num_basis, degree)
    if derivative > degree:
        return np.zeros((u.size, num_basis))
    basis = _cox_de_boor(u, knots, degree - derivative)
    for q in range(degree - derivative + 1, degree + 1):
        n = len(knots) - q - 1
        left = q * _safe_inverse(knots[q : q + n] - knots[:n])
        right = q * _safe_inverse(knots[q + 1 : q + 1 + n] - knots[1 : 1 + n])
        basis = basis[:, :n] * left - basis[:, 1 : n + 1] * right
    return basis


def check_schoenberg_whitney(u: ArrayLike, num_basis: int, degree: int) -> None:
    """Check that least squares at the samples ``u`` determines all control points.

    The Schoenberg–Whitney condition: every basis function must be non-zero at some sample,
    and, more strictly, there must be ``N`` samples that interlace the knots. We test the
    equivalent algebraic statement that the design matrix has full column rank.

    Raises
    ------
    ValueError
        If the ``U x N`` design matrix at ``u`` is rank deficient (for example ``N > U``).
    """
    basis = design_matrix(u, num_basis, degree)
    rank = np.linalg.matrix_rank(basis)
    if rank < num_basis:
        raise ValueError(
            f"`num_basis` = {num_basis} control points of degree {degree} cannot be determined "
            f"from {basis.shape[0]} samples (design matrix rank {rank}); use fewer control points "
            f"or a positive ridge"
        )


def ridge_projection(basis: NDArray[np.float64], ridge: float) -> NDArray[np.float64]:
    """Closed-form ridge regression operator ``(B^T B + ridge I)^{-1} B^T``.

    Parameters
    ----------
    basis : ndarray, shape (U, N)
        Design matrix at the sample times.
    ridge : float
        Regularisation ``lambda >= 0``. With 0 the result is the least-squares pseudo-inverse.

    Returns
    -------
    projection : ndarray, shape (N, U)
        Maps samples ``y`` (shape (U, ...)) to control points ``projection @ y``.
    """
    if ridge < 0:
        raise ValueError(f"`ridge` expected a value >= 0, got {ridge}")
    if ridge == 0:
        return np.linalg.pinv(basis)
    gram = basis.T @ basis + ridge * np.eye(basis.shape[1])
    return np.linalg.solve(gram, basis.T)


def fit_control_points(
    samples: ArrayLike,
    u: ArrayLike,
    num_basis: int,
    degree: int,
    *,
    ridge: float = 0.0,
) -> NDArray[np.float64]:
    """Least-squares control points of a clamped uniform B-spline through ``samples``.

    Parameters
    ----------
    samples : array_like, shape (U,) or (U, K)
        Values at the spline parameters ``u``; each column is fitted independently.
    u : array_like, shape (U,)
        Spline parameters in ``[0, 1]``.
    num_basis, degree : int
        ``N`` and ``P`` of the spline.
    ridge : float, optional
        Ridge regularisation ``lambda >= 0``.

    Returns
    -------
    control_points : ndarray, shape (N,) or (N, K)

    Examples
    --------
    >>> u = np.linspace(0, 1, 20)
    >>> c = fit_control_points(3 * u**2 - u, u, num_basis=5, degree=2)
    >>> bool(np.allclose(design_matrix(u, 5, 2) @ c, 3 * u**2 - u))
    True
    """
    return ridge_projection(design_matrix(u, num_basis, degree), ridge) @ np.asarray(samples, dtype=np.float64)


def fit_operators(
    times: NDArray[np.float64], num_basis: int, degree: int, ridge: float, *, integrate: bool = False
) -> tuple[dict[int, tuple[NDArray[np.float64], NDArray[np.float64]]], NDArray[np.float64] | None]:
    """The closed-form fits of a chunk sampled at ``times`` (T,): ``({k: (W, G)}, step_basis)``.

    ``W`` (N-k, T) and ``G`` (N-k, k) fit the free control points with ``k`` leading ones fixed:
    ``free = W @ x - G @ fixed``, for ``k`` = 0, 1 (position) and 2 (position and velocity,
    ``degree >= 1``). With ``integrate`` the chunk is a sequence of steps whose running sum (the
    path, 0 at ``u = 0``) is the spline of ``N + 1`` points, the first fixed at 0: only ``k = 0``,
    and ``step_basis`` (T, N) maps the points back to the steps (else ``None``). With ``ridge`` 0
    the Schoenberg-Whitney condition is checked.
    """
    T, N, P = len(times), num_basis, degree
    basis = design_matrix(times, N + integrate, P)[:, int(integrate) :]  # (T, N)
    if ridge == 0:
        check_schoenberg_whitney(times, N + integrate, P)
    operators: dict[int, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
    if integrate:
        # The path y_t = x_1 + ... + x_t at u_t is a spline of N + 1 points whose first is 0;
        # a step is the difference of the path at u_t and u_(t-1).
        path = design_matrix(np.concatenate([[0.0], times]), N + 1, P)[:, 1:]  # (T+1, N); row 0 is 0
        W = ridge_projection(path[1:], ridge) @ np.tril(np.ones((T, T)))  # (N, T): steps -> points
        return {0: (W, np.zeros((N, 0)))}, path[1:] - path[:-1]
    for k in range(min(2 if P >= 1 else 1, N) + 1):
        W = ridge_projection(basis[:, k:], ridge) if k < N else np.zeros((0, T))
        operators[k] = (W, W @ basis[:, :k])
    return operators, None


def continuation_operator(
    u: float, num_basis: int, degree: int, *, velocity: bool = False
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The constraints "the curve has this value (and first derivative) at ``u``" and their least-change solution.

    Parameters
    ----------
    u : float
        The spline parameter in ``[0, 1]`` where the constraints hold.
    num_basis, degree : int
        ``N`` and ``P`` of the spline.
    velocity : bool
        Also constrain ``d/du`` (C1), which needs ``degree >= 1``.

    Returns
    -------
    A : ndarray, shape (k, N)
        The rows of the design matrix (and of its derivative) at ``u``: ``A @ P`` are the
        curve's value (and ``d/du``) there, ``k`` = 1 or 2.
    M : ndarray, shape (N, k)
        ``A.T (A A.T)^-1``: ``P + M (c - A P)`` is the control-point matrix closest to ``P``
        (Frobenius norm) whose curve meets ``A P' = c`` (:func:`continue_control_points`).

    Examples
    --------
    >>> A, M = continuation_operator(0.3, 6, 3, velocity=True)
    >>> A.shape, M.shape, bool(np.allclose(A @ M, np.eye(2)))
    ((2, 6), (6, 2), True)
    """
    if velocity and degree < 1:
        raise ValueError(f"`velocity` needs degree >= 1, got degree {degree}")
    at = np.array([float(u)])
    rows = [design_matrix(at, num_basis, degree)[0]]
    if velocity:
        rows.append(design_matrix(at, num_basis, degree, derivative=1)[0])
    A = np.stack(rows)
    return A, A.T @ np.linalg.inv(A @ A.T)


def continue_control_points(control_points: Any, A: Any, M: Any, targets: Any) -> Any:
    """``P + M (c - A P)``: control points (..., N, K) moved the least so that ``A P = c`` (``targets`` (..., k, K)).

    ``A`` and ``M`` from :func:`continuation_operator`, as NumPy arrays or tensors like
    ``control_points`` (the batch dimensions broadcast). Pure: returns a new array.
    """
    return control_points + M @ (targets - A @ control_points)
