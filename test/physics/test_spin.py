"""Final spin state: torque-free motion, LAM/SAM, tumbling (physics spec 6-7)."""

import math

import numpy as np
import pytest

from meteorot_ros.physics import dynamics
from meteorot_ros.physics.ejection import IntegratorSettings
from meteorot_ros.physics.final_state import RotationMode
from meteorot_ros.physics.spin import classify, mean_tumbling_angle, spin_state

INERTIA = np.array([1.0, 2.0, 3.0])


def torque_free(w0, duration, rtol, samples=1):
    """Integrate torque-free rotation with the production integrator (no gas, no gravity)."""
    table = np.zeros((6, 5, 5, 12))
    y = np.zeros(dynamics.STATE_SIZE)
    y[0], y[6] = 2.0, 1.0
    y[10:13] = w0
    dynamics.set_first_integrals(y, INERTIA)
    atol = np.full(dynamics.DYNAMIC_SIZE, rtol)
    speed, log_density = np.full(11, 1.0), np.zeros(11)
    out, t, h, steps = [], 0.0, 1e-3, 0
    f0 = np.empty(dynamics.STATE_SIZE)
    for k in range(1, samples + 1):
        status, t, h, steps, _ = dynamics.integrate_segment(
            y, f0, k == 1, t, h, duration * k / samples, False, steps, 10 ** 9, 1e9, False,
            atol, rtol,
            dynamics.RK_A, dynamics.RK_B, dynamics.RK_C, dynamics.RK_E3, dynamics.RK_E5,
            dynamics.FlightRecord(table, 0, 1.0, 1.0, INERTIA, 0.0, 1.0, 0.0, 1.0, speed,
                                  log_density))
        assert status == dynamics.SEGMENT_END
        out.append(y.copy())
    return np.array(out), steps


@pytest.mark.parametrize("rtol", [IntegratorSettings().rtol, 1e-12])
def test_torque_free_rotor_conserves_energy_and_momentum(rtol):
    """Spec section 6's check, at the production tolerance and at a tight one."""
    w0 = np.array([1.0, 0.5, 2.0])
    period = 2 * math.pi / np.linalg.norm(w0)
    states, _ = torque_free(w0, 1e4 * period, rtol=rtol)
    w = states[-1, 10:13]
    e0, l0 = 0.5 * np.sum(INERTIA * w0 ** 2), np.linalg.norm(INERTIA * w0)
    # the spec asks for < 1e-8; the projection onto the carried E and L keeps
    # them to rounding error (measured: <= 2.2e-16)
    assert abs(0.5 * np.sum(INERTIA * w ** 2) / e0 - 1) < 1e-13
    assert abs(np.linalg.norm(INERTIA * w) / l0 - 1) < 1e-13
    # the comet-frame angular momentum, direction included (attitude integration)
    q = states[-1, 6:10]
    l_comet = spin_state(INERTIA, w, (q[1], q[2], q[3], q[0]), (1, 0, 0)).angular_momentum
    assert np.linalg.norm(l_comet - INERTIA * w0) < 1e-13 * l0


@pytest.mark.parametrize("axis, mode", [(0, RotationMode.PRINCIPAL_LONG),
                                        (2, RotationMode.PRINCIPAL_SHORT)])
def test_principal_axis_rotation(axis, mode):
    w = np.zeros(3)
    w[axis] = 3.0
    state = spin_state(INERTIA, w, (0, 0, 0, 1), (1, 0, 0))
    assert state.mode == mode
    assert state.tumbling_angle == 0.0
    assert state.spin_frequency == pytest.approx(3.0 / (2 * math.pi))
    assert state.dynamic_inertia == pytest.approx(INERTIA[axis])


def test_known_lam_and_sam():
    lam = spin_state(INERTIA, (1.0, 0.1, 0.1), (0, 0, 0, 1), (1, 0, 0))
    sam = spin_state(INERTIA, (0.1, 0.1, 1.0), (0, 0, 0, 1), (1, 0, 0))
    assert lam.mode == RotationMode.LAM and lam.dynamic_inertia == pytest.approx(1.13 / 1.05)
    assert sam.mode == RotationMode.SAM and sam.dynamic_inertia == pytest.approx(9.05 / 3.03)
    assert classify(INERTIA, 1.0 + 1e-9) == RotationMode.PRINCIPAL_LONG


@pytest.mark.parametrize("w0", [(1.0, 0.3, 0.2), (0.2, 0.4, 1.0), (0.6, 0.9, 0.5)],
                         ids=["LAM", "SAM", "near-separatrix"])
def test_tumbling_angle_closed_form_matches_propagation(w0):
    """Euler-Poinsot closed form vs a brute-force time mean of the integrated motion."""
    w0 = np.asarray(w0)
    closed = mean_tumbling_angle(INERTIA, w0)
    states, _ = torque_free(w0, 400.0, rtol=1e-11, samples=40000)
    w = states[:, 10:13]
    lw = w * INERTIA
    cos = np.sum(lw * w, axis=1) / (np.linalg.norm(lw, axis=1) * np.linalg.norm(w, axis=1))
    brute = np.degrees(np.arccos(np.clip(cos, -1, 1))).mean()
    assert closed == pytest.approx(brute, abs=0.15)
    assert 0.0 < closed < 90.0


@pytest.mark.parametrize("w0", [(1.0, 0.3, 0.2), (0.2, 0.4, 1.0), (1e-9, 1.0, 0.0),
                                (0.0, 1.0, 1e-6)],
                         ids=["LAM", "SAM", "1e-9 from the separatrix", "1e-6 from it"])
def test_tumbling_angle_samples_are_converged(w0):
    """The midpoint rule over the smooth periodic integrand: TUMBLING_SAMPLES
    points give what 64 times as many do, to 1e-8 deg, up to the separatrix."""
    from meteorot_ros.physics.spin import TUMBLING_SAMPLES
    w0 = np.asarray(w0)
    assert mean_tumbling_angle(INERTIA, w0) == pytest.approx(
        mean_tumbling_angle(INERTIA, w0, 64 * TUMBLING_SAMPLES), abs=1e-8)


def test_l_flow_angle_and_frame():
    # L along body z; attitude rotating body z onto comet -x (90 deg about y)
    s = math.sqrt(0.5)
    state = spin_state(INERTIA, (0, 0, 1.0), (0.0, -s, 0.0, s), (1, 0, 0))
    assert np.allclose(state.angular_momentum, (-3.0, 0, 0), atol=1e-12)
    assert state.l_flow_angle == pytest.approx(180.0)


def _consistent_state(inertia, w, q_wxyz):
    y = np.zeros(dynamics.STATE_SIZE)
    y[0] = 2.0
    y[6:10] = np.asarray(q_wxyz, float) / np.linalg.norm(q_wxyz)
    y[10:13] = w
    dynamics.set_first_integrals(y, inertia)
    return y


def _integrals(y, inertia):
    """E, |L| and the comet-frame L of y's w and q (computed, not carried)."""
    w, q = y[10:13], y[6:10]
    l_comet = spin_state(inertia, w, (q[1], q[2], q[3], q[0]), (1, 0, 0)).angular_momentum
    return 0.5 * np.sum(inertia * w * w), np.linalg.norm(inertia * w), l_comet


@pytest.mark.parametrize("seed", range(5))
def test_projection_restores_the_carried_integrals(seed):
    """w and q perturbed by 1e-7 come back onto E, |L| and the direction of L,
    with a correction no larger than the perturbation."""
    rng = np.random.default_rng(seed)
    inertia = np.sort(rng.uniform(0.5, 3.0, 3))
    y = _consistent_state(inertia, rng.normal(size=3), rng.normal(size=4))
    e0, l0, lc0 = _integrals(y, inertia)
    perturbed = y.copy()
    perturbed[6:13] *= 1.0 + 1e-7 * rng.normal(size=7)
    projected = perturbed.copy()
    dynamics.project_first_integrals(projected, inertia)
    e, l, lc = _integrals(projected, inertia)
    assert abs(e / e0 - 1) < 1e-14 and abs(l / l0 - 1) < 1e-14
    assert np.linalg.norm(lc - lc0) < 1e-13 * l0
    assert np.linalg.norm(projected[10:13] - y[10:13]) < 3 * np.linalg.norm(perturbed[10:13] - y[10:13])
    assert np.linalg.norm(projected[13:] - y[13:]) == 0.0      # the carried values are the truth


@pytest.mark.parametrize("inertia, w", [
    (np.array([1.0, 2.0, 3.0]), np.array([0.0, 0.0, 2.0])),    # principal axis: constraints coincide
    (np.array([2.0, 2.0, 2.0]), np.array([0.3, -1.0, 0.5])),    # sphere: every w is principal
    (np.array([1.0, 2.0, 3.0]), np.zeros(3)),                    # at rest (the release)
])
def test_projection_in_degenerate_geometry_stays_finite(inertia, w):
    y = _consistent_state(inertia, w, (0.3, 0.1, -0.5, 0.8))
    perturbed = y.copy()
    perturbed[10:13] *= 1.0 + 1e-8
    dynamics.project_first_integrals(perturbed, inertia)
    assert np.all(np.isfinite(perturbed))
    if np.any(w):
        assert np.linalg.norm(inertia * perturbed[10:13]) == pytest.approx(
            np.linalg.norm(inertia * w), rel=1e-14)
    else:
        assert np.array_equal(perturbed[10:13], w)
    assert np.linalg.norm(perturbed[6:10]) == pytest.approx(1.0, rel=1e-15)
