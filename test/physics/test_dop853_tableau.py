"""The DOP853 tableau written out in physics/dop853_tableau.py.

It must be an 8th-order Runge-Kutta method (order conditions), its error
estimators must vanish on the exact solution of polynomials they integrate
exactly, and where scipy still ships its private copy the numbers must be
the same bits (the integrator's trajectories, and so the golden data, depend
on them).
"""

import numpy as np
import pytest

from meteorot_ros.physics import dop853_tableau as tableau
from meteorot_ros.physics import dynamics


def _arrays():
    return dynamics.RK_A, dynamics.RK_B, dynamics.RK_C


def test_shapes_and_row_sums():
    A, B, C = _arrays()
    n = tableau.N_STAGES
    assert A.shape == (n, n) and B.shape == (n,) and C.shape == (n,)
    assert len(tableau.E3) == len(tableau.E5) == n + 1
    assert np.all(np.triu(A) == 0.0), "explicit method: A strictly lower triangular"
    np.testing.assert_allclose(A.sum(axis=1), C, rtol=0, atol=2e-15)


def test_order_conditions_up_to_order_eight():
    """The quadrature conditions sum_i b_i c_i^(k-1) = 1/k for k = 1..8 and a
    few of the tree conditions of order 3-5 (Butcher)."""
    A, B, C = _arrays()
    for k in range(1, 9):
        assert np.dot(B, C ** (k - 1)) == pytest.approx(1.0 / k, abs=1e-14), k
    assert B @ A @ C == pytest.approx(1 / 6, abs=1e-14)
    assert B @ (C * (A @ C)) == pytest.approx(1 / 8, abs=1e-14)
    assert B @ A @ (C ** 2) == pytest.approx(1 / 12, abs=1e-14)
    assert B @ A @ A @ C == pytest.approx(1 / 24, abs=1e-14)
    assert B @ A @ A @ A @ C == pytest.approx(1 / 120, abs=1e-14)


def test_error_estimators_are_differences_of_consistent_methods():
    """Each estimator is b - b_hat of a lower-order method: its weights sum to
    zero, so it vanishes on a constant derivative."""
    assert sum(tableau.E3) == pytest.approx(0.0, abs=1e-14)
    assert sum(tableau.E5) == pytest.approx(0.0, abs=1e-14)


def test_bits_equal_scipys_private_copy():
    coefficients = pytest.importorskip("scipy.integrate._ivp.dop853_coefficients")
    n = coefficients.N_STAGES
    assert n == tableau.N_STAGES
    pairs = ((dynamics.RK_A, coefficients.A[:n, :n]), (dynamics.RK_B, coefficients.B),
             (dynamics.RK_C, coefficients.C[:n]), (dynamics.RK_E3, coefficients.E3),
             (dynamics.RK_E5, coefficients.E5))
    for ours, theirs in pairs:
        theirs = np.ascontiguousarray(theirs, dtype=np.float64)
        assert ours.shape == theirs.shape
        assert np.array_equal(ours.view(np.uint64), theirs.view(np.uint64))
