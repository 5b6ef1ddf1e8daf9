"""The B-spline math against scipy.interpolate as an independent reference."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.interpolate import BSpline, make_lsq_spline

from beast.bspline import (
    check_schoenberg_whitney,
    clamped_uniform_knots,
    design_matrix,
    fit_control_points,
    ridge_projection,
)

CASES = [(p, n) for p in range(6) for n in sorted({p + 1, p + 2, p + 5, 12})]


def _off_knot_points(num_basis: int, degree: int, rng: np.random.Generator) -> np.ndarray:
    knots = clamped_uniform_knots(num_basis, degree)
    u = rng.uniform(0, 1, 300)
    return u[np.min(np.abs(u[:, None] - knots[None]), axis=1) > 1e-9]


@pytest.mark.parametrize(("degree", "num_basis"), CASES)
def test_basis_matches_scipy(degree, num_basis):
    rng = np.random.default_rng(degree * 100 + num_basis)
    knots = clamped_uniform_knots(num_basis, degree)
    # Degree-0 pieces differ from scipy only at interior knots (left- vs right-open); avoid them.
    u = np.concatenate([_off_knot_points(num_basis, degree, rng), [0.0] if degree else []])
    ours = design_matrix(u, num_basis, degree)
    ref = BSpline.design_matrix(u, knots, degree).toarray()
    np.testing.assert_allclose(ours, ref, atol=1e-13)


@pytest.mark.parametrize(("degree", "num_basis"), [c for c in CASES if c[0] > 0])
def test_derivatives_match_scipy(degree, num_basis):
    rng = np.random.default_rng(degree + 7 * num_basis)
    knots = clamped_uniform_knots(num_basis, degree)
    u = _off_knot_points(num_basis, degree, rng)
    for r in range(1, degree + 1):
        ours = design_matrix(u, num_basis, degree, derivative=r)
        ref = np.stack([BSpline(knots, np.eye(num_basis)[i], degree).derivative(r)(u) for i in range(num_basis)], 1)
        np.testing.assert_allclose(ours, ref, rtol=1e-10, atol=1e-8 * np.abs(ref).max())
    assert not design_matrix(u, num_basis, degree, derivative=degree + 1).any()


def test_knots_are_clamped_uniform():
    knots = clamped_uniform_knots(7, 3)
    assert len(knots) == 7 + 3 + 1
    np.testing.assert_array_equal(knots[:4], 0)
    np.testing.assert_array_equal(knots[-4:], 1)
    np.testing.assert_allclose(np.diff(knots[3:-3]), 1 / 4)


@given(
    degree=st.integers(0, 5),
    extra=st.integers(0, 10),
    u=st.lists(st.floats(0, 1), min_size=1, max_size=30),
)
def test_partition_of_unity_and_clamped_ends(degree, extra, u):
    num_basis = degree + 1 + extra
    basis = design_matrix(np.array(u), num_basis, degree)
    assert (basis >= -1e-15).all()
    np.testing.assert_allclose(basis.sum(1), 1.0, atol=1e-12)
    ends = design_matrix([0.0, 1.0], num_basis, degree)
    np.testing.assert_array_equal(ends[0], np.eye(num_basis)[0])
    np.testing.assert_array_equal(ends[1], np.eye(num_basis)[-1])


@given(degree=st.integers(1, 5), extra=st.integers(0, 6), seed=st.integers(0, 2**16))
def test_derivative_against_finite_differences(degree, extra, seed):
    num_basis = degree + 1 + extra
    rng = np.random.default_rng(seed)
    c = rng.normal(size=num_basis)
    u = rng.uniform(0.01, 0.99, 10)
    h = 1e-6
    fd = (design_matrix(u + h, num_basis, degree) @ c - design_matrix(u - h, num_basis, degree) @ c) / (2 * h)
    exact = design_matrix(u, num_basis, degree, derivative=1) @ c
    # Finite differences straddling a knot see two polynomial pieces; the first derivative is
    # still continuous there for degree >= 2, only degree 1 jumps.
    if degree == 1:
        knots = clamped_uniform_knots(num_basis, degree)
        keep = np.min(np.abs(u[:, None] - knots[None]), axis=1) > 2 * h
        fd, exact = fd[keep], exact[keep]
    np.testing.assert_allclose(fd, exact, rtol=1e-5, atol=1e-5 * (1 + np.abs(c).max() * num_basis))


def test_least_squares_matches_scipy_make_lsq_spline():
    rng = np.random.default_rng(0)
    u = np.arange(1, 51) / 50
    y = np.sin(5 * u) + 0.1 * rng.normal(size=50)
    knots = clamped_uniform_knots(10, 4)
    ref = make_lsq_spline(u, y, knots, k=4)
    ours = fit_control_points(y, u, 10, 4)
    np.testing.assert_allclose(ours, ref.c, atol=1e-10)


def test_polynomials_up_to_the_degree_are_reproduced():
    u = np.linspace(0, 1, 40)
    for degree in range(6):
        y = np.polyval(np.arange(1, degree + 2), u)
        c = fit_control_points(y, u, degree + 4, degree)
        np.testing.assert_allclose(design_matrix(u, degree + 4, degree) @ c, y, atol=1e-9)


def test_ridge_shrinks_and_zero_ridge_is_least_squares():
    basis = design_matrix(np.linspace(0, 1, 30), 6, 3)
    np.testing.assert_allclose(ridge_projection(basis, 0.0), np.linalg.pinv(basis), atol=1e-12)
    y = np.ones(30)
    assert np.linalg.norm(ridge_projection(basis, 10.0) @ y) < np.linalg.norm(ridge_projection(basis, 0.0) @ y)
    with pytest.raises(ValueError, match="ridge"):
        ridge_projection(basis, -1.0)


def test_invalid_arguments_raise():
    with pytest.raises(ValueError, match="num_basis"):
        clamped_uniform_knots(3, 3)
    with pytest.raises(ValueError, match="degree"):
        clamped_uniform_knots(3, -1)
    with pytest.raises(ValueError, match=r"`u` expected finite values in \[0, 1\]"):
        design_matrix([0.5, 1.5], 5, 3)
    with pytest.raises(ValueError, match="1-D"):
        design_matrix(np.zeros((2, 2)), 5, 3)
    with pytest.raises(ValueError, match="rank"):
        check_schoenberg_whitney([0.2, 0.5, 0.9], 5, 3)
    check_schoenberg_whitney(np.linspace(0, 1, 20), 8, 3)


@given(
    st.integers(5, 12), st.integers(2, 4), st.floats(0.0, 1.0), st.booleans(), st.integers(1, 3), st.integers(0, 10**6)
)
def test_continuation_is_the_constrained_least_squares_solution(num_basis, degree, u, velocity, dofs, seed):
    """P + M (c - A P) equals the direct solve of min ||P' - P||^2 subject to A P' = c (the KKT system).

    Degree >= 2: the first derivative is continuous at the knots, so scipy's and ours agree everywhere.
    """
    from beast.bspline import continuation_operator, continue_control_points

    rng = np.random.default_rng(seed)
    A, M = continuation_operator(u, num_basis, degree, velocity=velocity)
    P, c = rng.normal(size=(num_basis, dofs)), rng.normal(size=(len(A), dofs))
    kkt = np.block([[np.eye(num_basis), A.T], [A, np.zeros((len(A), len(A)))]])
    direct = np.linalg.solve(kkt, np.concatenate([P, c]))[:num_basis]
    moved = continue_control_points(P, A, M, c)
    np.testing.assert_allclose(moved, direct, rtol=0, atol=1e-8 * (1 + np.abs(direct).max()))
    np.testing.assert_allclose(A @ moved, c, rtol=0, atol=1e-8 * (1 + np.abs(c).max()))
    knots = clamped_uniform_knots(num_basis, degree)  # the constraint rows are scipy's curve and derivative at u
    spline = BSpline(knots, moved, degree)
    np.testing.assert_allclose(spline(u), c[0], rtol=0, atol=1e-8 * (1 + np.abs(c).max()))
    if velocity:
        np.testing.assert_allclose(spline.derivative()(u), c[1], rtol=0, atol=1e-7 * (1 + np.abs(c).max()))
