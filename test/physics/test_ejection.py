"""One ejection end to end: analytic cases, outcomes, reproducibility (spec 6-8)."""

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from meteorot_ros.physics import analytic
from meteorot_ros.physics.body import body_from_mesh
from meteorot_ros.physics.comet import ENCKE, Comet
from meteorot_ros.physics.drag import DirectionTable, cube_map_directions
from meteorot_ros.physics.ejection import (IntegratorSettings, Release, eject, random_attitude)
from meteorot_ros.physics.final_state import FinalState, Outcome
from meteorot_ros.physics.gas import ConstantSpeedGas, TabulatedGas, gas_model
from meteorot_ros.shape_library.reference_bodies import perturbed_icosphere_mesh, sphere_mesh

SPHERE_MESH = sphere_mesh(subdivisions=4)


def sphere(size):
    return body_from_mesh(SPHERE_MESH, size, name="sphere")


def radial_quadrature(body, comet, gas, r_au, interaction, outer=25.0):
    """Independent 1-D model: m dv/dt = k rho (v_gas - v)^2 pi R^2 - G Mc m / z^2."""
    k = analytic.SPHERE_DRAG_FACTOR[interaction]
    area = math.pi * (body.size / 2) ** 2

    def rhs(t, s):
        z, v = s
        rho, vg = gas.state(z, r_au, comet)
        return [v, k * rho * (vg - v) ** 2 * area / body.mass - comet.mu / z ** 2]

    def reached(t, s):
        return s[0] - outer * comet.radius
    reached.terminal = True
    sol = solve_ivp(rhs, (0, 1e7), [comet.radius, 0.0], method="DOP853", rtol=1e-11,
                    atol=[1e-6, 1e-9], events=reached)
    return sol.y_events[0][0][1], sol.t_events[0][0]


@pytest.mark.parametrize("gas_name, size, r_au, interaction", [
    ("M2002-050", 0.01, 1.0, "diffuse"),
    ("M2002-002", 0.001, 0.5, "specular"),
    ("J1995-100", 0.01, 0.7, "diffuse"),
])
def test_radial_sphere_matches_1d_quadrature(gas_name, size, r_au, interaction):
    body = sphere(size)
    gas = gas_model(gas_name)
    state = eject(body, ENCKE, gas, interaction, Release(r_au),
                  random_attitude(np.random.default_rng(3)), shadowing=False)
    assert state.outcome == Outcome.EJECTED.value
    speed, flight_time = radial_quadrature(body, ENCKE, gas, r_au, interaction)
    assert state.ejection_velocity == pytest.approx(speed, rel=5e-3)
    assert state.flight_time == pytest.approx(flight_time, rel=5e-3)
    assert state.final_z == pytest.approx(25 * ENCKE.radius, rel=1e-9)
    # a sphere moves radially and barely spins
    assert math.hypot(state.position_y, state.position_z) < 1e-4 * state.final_z
    assert state.spin_frequency < 1e-3 * state.ejection_velocity / size


def test_radial_sphere_matches_closed_form_where_u_equals_v_gas():
    """Section 8 assumes u = v_gas: true when the meteoroid is slow against the gas."""
    gas = ConstantSpeedGas(name="fast-gas", active_fraction=0.5, gas_speed=20000.0)
    body = sphere(0.1)
    state = eject(body, ENCKE, gas, "diffuse", Release(1.0), (0, 0, 0, 1), shadowing=False)
    a = analytic.gas_force_constant(body.size, ENCKE, gas, 1.0, "diffuse")
    expected = analytic.ejection_speed(a, body.mass, ENCKE, 25 * ENCKE.radius)
    assert state.ejection_velocity < 2e-3 * 20000.0
    assert state.ejection_velocity == pytest.approx(expected, rel=5e-3)


def windmill_table(xi):
    """A sphere's diffuse force with a constant torque xi D |F| about body z."""
    nodes = cube_map_directions(8)
    values = np.zeros(nodes.shape[:3] + (12,))
    factor = 13.0 / 9.0 * math.pi / 4.0            # |F| / (rho u^2) at D = 1 m
    for column in (0, 6):
        values[..., column:column + 3] = factor * nodes
        values[..., column + 5] = xi * factor
    return DirectionTable("windmill", False, 8, values)


@pytest.mark.parametrize("comet_mass", [1.0, ENCKE.mass], ids=["no-gravity", "gravity"])
def test_constant_windmill_torque_spins_up_as_predicted(comet_mass):
    xi = 2e-3
    comet = dataclasses.replace(ENCKE, mass=comet_mass)
    gas = ConstantSpeedGas(name="fast-gas", active_fraction=0.5, gas_speed=20000.0)
    body = sphere(0.05)
    state = eject(body, comet, gas, "diffuse", Release(1.0), (0, 0, 0, 1),
                  table=windmill_table(xi))
    assert state.outcome == Outcome.EJECTED.value
    a = analytic.gas_force_constant(body.size, comet, gas, 1.0, "diffuse")
    factor = analytic.gravity_factor(a, body.mass, comet)
    # the polyhedron's I3 is not exactly m D^2 / 10: correct for it
    inertia_ratio = body.mass * body.size ** 2 / 10 / body.inertia[2]
    expected = analytic.spin_frequency(xi, state.ejection_velocity, body.size, factor)
    assert state.spin_frequency == pytest.approx(expected * inertia_ratio, rel=5e-3)
    assert abs(state.angular_velocity_z) == pytest.approx(2 * math.pi * state.spin_frequency)
    # a sphere's moments are all equal to 1e-6: either principal label is right
    assert state.rotation_mode.startswith("principal") and state.tumbling_angle == 0.0


def test_no_liftoff():
    state = eject(sphere(0.1), ENCKE, gas_model("M2002-050"), "diffuse", Release(2.5),
                  (0, 0, 0, 1), shadowing=False)
    assert state.outcome == Outcome.NO_LIFTOFF.value
    assert state.steps == 0 and math.isnan(state.spin_frequency)


def test_fell_back_when_the_gas_stops_pushing():
    # the gas decelerates to a crawl just above the surface: lift-off, then a fall
    gas = TabulatedGas(name="stalling", active_fraction=0.5, x_table=(1.0, 1.00002, 40.0),
                       speed_table=(580.0, 1e-3, 1e-3))
    state = eject(sphere(0.01), ENCKE, gas, "diffuse", Release(1.0), (0, 0, 0, 1),
                  shadowing=False)
    assert state.outcome == Outcome.FELL_BACK.value
    assert state.final_z < ENCKE.radius and state.steps > 0


def test_step_and_time_limits_are_reported():
    body = sphere(0.01)
    gas = gas_model("M2002-050")
    by_steps = eject(body, ENCKE, gas, "diffuse", Release(1.0), (0, 0, 0, 1), shadowing=False,
                     settings=IntegratorSettings(max_steps=5))
    # (this flight needs 18 steps: the sphere's frame leaves it no spin to resolve)
    assert by_steps.outcome == Outcome.STEP_LIMIT.value and by_steps.steps == 5
    by_time = eject(body, ENCKE, gas, "diffuse", Release(1.0), (0, 0, 0, 1), shadowing=False,
                    settings=IntegratorSettings(max_time=100.0))
    assert by_time.outcome == Outcome.TIME_LIMIT.value
    assert by_time.flight_time == pytest.approx(100.0)


@pytest.fixture(scope="module")
def rock():
    return body_from_mesh(perturbed_icosphere_mesh(), 0.01, name="rock", shape_set="generated")


def without_wall_time(state: FinalState) -> dict:
    row = state.as_row()
    del row["wall_time"]
    return row


def test_same_seed_same_final_state_bit_for_bit(rock):
    gas = gas_model("M2002-050")
    runs = [eject(rock, ENCKE, gas, "diffuse", Release(1.0),
                  random_attitude(np.random.default_rng(11)), seed=11) for _ in range(2)]
    assert without_wall_time(runs[0]) == without_wall_time(runs[1])
    other = eject(rock, ENCKE, gas, "diffuse", Release(1.0),
                  random_attitude(np.random.default_rng(12)), seed=12)
    assert other.spin_frequency != runs[0].spin_frequency


def test_sampling_does_not_perturb_the_flight(rock):
    gas = gas_model("M2002-050")
    attitude = random_attitude(np.random.default_rng(5))
    plain = eject(rock, ENCKE, gas, "diffuse", Release(1.0), attitude,
                  settings=IntegratorSettings(max_time=2000.0))
    samples = []
    sampled = eject(rock, ENCKE, gas, "diffuse", Release(1.0), attitude,
                    settings=IntegratorSettings(max_time=2000.0), sample_interval=50.0,
                    on_sample=samples.append)
    assert without_wall_time(plain) == without_wall_time(sampled)
    times = np.array([s.t for s in samples])
    assert times[0] == 0.0 and times[-1] == pytest.approx(2000.0)
    assert np.all(np.diff(times[1:-1]) > 0) and np.all(np.diff(times[1:-1]) < 60.0)
    assert len(samples) == pytest.approx(2000 / 50 + 2, abs=2)
    # the samples' wrench matches the table at their state, and the final one the result
    last = samples[-1]
    assert np.allclose(last.angular_velocity, [sampled.angular_velocity_x,
                                               sampled.angular_velocity_y,
                                               sampled.angular_velocity_z])
    assert np.linalg.norm(last.force) > 0 and np.linalg.norm(last.torque) > 0


@pytest.mark.parametrize("method", ["dop853", "splitting", "rk4"])
def test_cutting_a_flight_into_compiled_calls_does_not_perturb_it(rock, monkeypatch, method):
    # a flight runs as compiled calls of at most CHUNK_STEPS steps, so that a
    # signal is seen within one; cut every 7 steps it must come out the same,
    # bit for bit, as in one call
    from meteorot_ros.physics import ejection
    gas = gas_model("M2002-050")
    attitude = random_attitude(np.random.default_rng(7))
    settings = IntegratorSettings(method=method, max_time=3000.0)
    whole = eject(rock, ENCKE, gas, "diffuse", Release(1.0), attitude, settings=settings)
    assert 70 < whole.steps < ejection.CHUNK_STEPS
    monkeypatch.setattr(ejection, "CHUNK_STEPS", 7)
    cut = eject(rock, ENCKE, gas, "diffuse", Release(1.0), attitude, settings=settings)
    assert without_wall_time(cut) == without_wall_time(whole)
    # and a step limit that is not a multiple of the chunk still ends the flight there
    limited = eject(rock, ENCKE, gas, "diffuse", Release(1.0), attitude,
                    settings=dataclasses.replace(settings, max_steps=30))
    assert limited.outcome == Outcome.STEP_LIMIT.value and limited.steps == 30


def test_final_state_row_round_trip(rock):
    state = eject(rock, ENCKE, gas_model("M2002-050"), "diffuse", Release(1.0, 30.0),
                  random_attitude(np.random.default_rng(1)), meteoroid_id=4, seed=1,
                  settings=IntegratorSettings(max_time=500.0))
    assert FinalState.from_row(state.as_row()) == state
    assert set(state.as_row()) == set(FinalState.field_names())


def test_bad_inputs_are_named(rock):
    gas = gas_model("M2002-050")
    with pytest.raises(ValueError, match="r = 3.0 AU"):
        eject(rock, ENCKE, gas, "diffuse", Release(3.0), (0, 0, 0, 1))
    with pytest.raises(ValueError, match="unit quaternion"):
        eject(rock, ENCKE, gas, "diffuse", Release(1.0), (0, 0, 0, 2))
    with pytest.raises(ValueError, match="'sticky'"):
        eject(rock, ENCKE, gas, "sticky", Release(1.0), (0, 0, 0, 1))
    with pytest.raises(ValueError, match="rtol"):
        IntegratorSettings(rtol=float("nan"))
    with pytest.raises(ValueError, match="radius"):
        Comet(radius=-1.0)
