"""The opt-in step-doubling RK4 (the paper's kind of integrator): order, drift, flights."""

import dataclasses
import math

import numpy as np
import pytest

from meteorot_ros.physics import step_doubling
from meteorot_ros.physics.comet import ENCKE
from meteorot_ros.physics.dynamics import STATE_SIZE, FlightRecord, rhs, set_first_integrals
from meteorot_ros.physics.ejection import IntegratorSettings, Release, eject, random_attitude
from meteorot_ros.physics.errors import PhysicsInputError
from meteorot_ros.physics.final_state import Outcome
from meteorot_ros.physics.gas import gas_model

ROTOR = np.array([1.0, 1.6, 2.1])        # the asymmetric free rotor
W0 = np.array([1.0, 0.2, 0.3])            # long-axis mode (Id < I2)


def _free_args(inertia):
    table = np.zeros((6, 5, 5, 6))
    profile = np.zeros(2)
    return FlightRecord(table, 0, 1.0, 1.0, np.ascontiguousarray(inertia), 0.0, 1.0, 0.0, 1.0,
                        profile, profile)


def _rotor_state(w0, inertia=ROTOR):
    y = np.zeros(STATE_SIZE)
    y[0] = 1.0
    y[6] = 1.0
    y[10:13] = w0
    set_first_integrals(y, inertia)
    return y


def _fixed_steps(y, h, count, args):
    """`count` classical RK4 steps of length h (no error control)."""
    n = y.shape[0]
    k2, k3, k4, scratch, f0, out = (np.empty(n) for _ in range(6))
    for _ in range(count):
        rhs(y, args, f0)
        step_doubling.rk4_step(y, f0, h, k2, k3, k4, scratch, out, args)
        y = out.copy()
    return y


def test_the_classical_step_is_fourth_order_on_the_free_rotor():
    args = _free_args(ROTOR)
    y0 = _rotor_state(W0)
    reference = _fixed_steps(y0.copy(), 1e-3, 4000, args)       # t = 4 s, error ~1e-15
    errors = [np.abs(_fixed_steps(y0.copy(), h, round(4.0 / h), args)[10:13]
                     - reference[10:13]).max() for h in (0.1, 0.05)]
    assert errors[0] / errors[1] == pytest.approx(16.0, rel=0.15)


def test_step_doubling_estimates_the_error_of_the_two_half_steps():
    # Richardson: the half steps err by Delta / 15 to leading order, so the
    # extrapolated result is closer to the exact flow than either
    args = _free_args(ROTOR)
    y = _rotor_state(W0)
    f0 = np.empty(STATE_SIZE)
    rhs(y, args, f0)
    work = np.empty((6, STATE_SIZE))
    plain, extrapolated = np.empty(STATE_SIZE), np.empty(STATE_SIZE)
    h = 0.2
    err = step_doubling.doubled_step(y, f0, h, False, work, plain, args)
    step_doubling.doubled_step(y, f0, h, True, work, extrapolated, args)
    exact = _fixed_steps(y.copy(), h / 200, 200, args)
    assert err > 0.0
    true_plain = np.abs(plain[10:13] - exact[10:13]).max()
    true_extrapolated = np.abs(extrapolated[10:13] - exact[10:13]).max()
    delta = np.abs(extrapolated[10:13] - plain[10:13]).max()      # = |Delta| / 15
    assert true_plain == pytest.approx(delta, rel=0.2)
    assert true_extrapolated < 0.1 * true_plain


@pytest.mark.parametrize("extrapolate, sign", [(False, -1.0), (True, 1.0)])
def test_free_rotor_energy_drifts_with_the_variant_sign_and_the_tolerance(extrapolate, sign):
    # nothing is projected: without extrapolation E and |L| fall, with it they
    # grow; plain drift scales as tol^(4/5) (h^4 over the steps), extrapolated
    # as tol (h^5), at fixed rotations (docs/studies/shortfall.md has the figures)
    drifts = [step_doubling.free_rotor_drift(ROTOR, W0, 2000.0, tol, extrapolate)
              for tol in (1e-5, 1e-6)]
    for d in drifts:
        assert sign * d["energy_drift"] > 0.0 and sign * d["angular_momentum_drift"] > 0.0
        assert d["rotations"] == pytest.approx(2000.0, rel=0.02)
    ratio = drifts[0]["energy_drift"] / drifts[1]["energy_drift"]
    expected = 10.0 ** (0.8 if not extrapolate else 1.0)
    assert expected / 2.0 < ratio < expected * 2.0
    # rkqc's step control: ~11 right-hand sides per attempt, tens of steps per rotation
    assert 10 < drifts[0]["steps"] / drifts[0]["rotations"] < 40


def test_without_torque_the_carried_integrals_stay_and_the_flight_counts_them():
    args = _free_args(ROTOR)
    y = _rotor_state(W0)
    carried = y[13:17].copy()
    f0 = np.empty(STATE_SIZE)
    counters = np.zeros(step_doubling.DIAGNOSTICS_SIZE)
    status, t, _, steps, _ = step_doubling.rk4_segment(
        y, f0, True, 0.0, 1e-3, 50.0, False, 0, 10**6, math.inf, True, 1e-6, True,
        counters, args)
    assert status == step_doubling.SEGMENT_END and t == 50.0 and steps > 100
    assert np.array_equal(y[13:17], carried)
    assert abs(np.linalg.norm(y[6:10]) - 1.0) < 1e-15        # renormalised quaternion
    assert counters[0] == pytest.approx(50.0 * np.linalg.norm(W0) / (2 * math.pi), rel=0.02)


@pytest.fixture(scope="module")
def rock():
    from meteorot_ros.physics.body import body_from_mesh
    from meteorot_ros.shape_library.reference_bodies import perturbed_icosphere_mesh
    return body_from_mesh(perturbed_icosphere_mesh(), 0.1, name="rock")


def test_a_tight_rk4_flight_agrees_with_tight_dop853(rock):
    gas = gas_model("M2002-050")
    attitude = random_attitude(np.random.default_rng(11))
    base = IntegratorSettings(outer_radius=1.5, max_time=1e5)
    flights = {}
    for name, settings in (("dop853", dataclasses.replace(base, method="dop853", rtol=1e-11)),
                           ("rk4", dataclasses.replace(base, method="rk4", rtol=1e-9))):
        diagnostics = {}
        flights[name] = eject(rock, ENCKE, gas, "diffuse", Release(1.0), attitude,
                              settings=settings, diagnostics=diagnostics)
        flights[name + "_diagnostics"] = diagnostics
    a, b = flights["dop853"], flights["rk4"]
    assert a.outcome == b.outcome == Outcome.EJECTED.value
    assert b.ejection_velocity == pytest.approx(a.ejection_velocity, rel=1e-7)
    assert b.spin_frequency == pytest.approx(a.spin_frequency, rel=1e-5)
    assert b.flight_time == pytest.approx(a.flight_time, rel=1e-7)
    d = flights["rk4_diagnostics"]
    assert d["rotations"] > 1.0 and abs(d["energy_drift"]) < 1e-7
    assert abs(flights["dop853_diagnostics"]["energy_drift"]) < 1e-12   # projected


def test_rk4_settings_are_checked_and_kept_out_of_other_fingerprints():
    assert IntegratorSettings(method="rk4").resolved()["local_extrapolation"] is True
    assert "local_extrapolation" not in IntegratorSettings().resolved()
    assert "local_extrapolation" not in IntegratorSettings(method="dop853").resolved()
    with pytest.raises(PhysicsInputError, match="local_extrapolation.*'yes'"):
        IntegratorSettings.from_overrides({"method": "rk4", "local_extrapolation": "yes"})
    with pytest.raises(PhysicsInputError, match="method must be one of dop853, splitting, rk4"):
        IntegratorSettings(method="rk45")
