"""The opt-in splitting integrator (physics/splitting.py): analytic cases, order,
conservation, reproducibility, and that the default method is untouched."""

import math

import numpy as np
import pytest
from scipy.special import ellipj

from meteorot_ros.physics import dynamics, splitting
from meteorot_ros.physics.body import body_from_mesh
from meteorot_ros.physics.comet import ENCKE
from meteorot_ros.physics.ejection import IntegratorSettings, Release, eject, random_attitude
from meteorot_ros.physics.gas import gas_model
from meteorot_ros.physics.spin import torque_free_amplitudes
from meteorot_ros.shape_library.reference_bodies import perturbed_icosphere_mesh

INERTIA = np.array([1.0, 2.0, 3.5])


def constant_parameters(torque=(0.0, 0.0, 0.0), n=4):
    """Flight parameters with a direction table that is constant (bicubic: exact):
    zero force, the given torque per unit pressure; no gravity; D = 1 m."""
    table = np.zeros((6, n + 3, n + 3, 6))
    table[..., 3:6] = torque
    u_max, speed, log_density = gas_model("M2002-050").kernel_profile()
    return dynamics.FlightRecord(
        table=table, column=0, size=1.0, mass=1.0, inertia=INERTIA, mu=0.0,
        nucleus_radius=ENCKE.radius, production_flux=1.0 / (580.0 ** 2), u_max=float(u_max),
        speed=speed, log_density=log_density)


def state(w, q=(1.0, 0.0, 0.0, 0.0)):
    y = np.zeros(dynamics.STATE_SIZE)
    y[0] = 2.0 * ENCKE.radius
    y[6:10] = q
    y[10:13] = w
    dynamics.set_first_integrals(y, INERTIA)
    return y


def fly(y, params, t_stop, steps_per_rotation):
    cache = np.empty(splitting.CACHE_SIZE)
    status, t, steps, _ = splitting.split_segment(
        y, cache, True, 0.0, t_stop, False, 0, 10 ** 9, 1e12, True, float(steps_per_rotation),
        0.0, 0.0, params)
    assert status == dynamics.SEGMENT_END and t == t_stop
    return steps


def exact_sam(w0_1, w0_3, t):
    """Euler-Poinsot solution from w(0) = (w1, 0, w3) in SAM: (A1 cn, A2 sn, A3 dn)(lambda t)."""
    i1, i2, i3 = INERTIA
    l_body = INERTIA * np.array([w0_1, 0.0, w0_3])
    l = float(np.linalg.norm(l_body))
    energy = 0.5 * float(np.dot(l_body, [w0_1, 0.0, w0_3]))
    amplitudes, dn_axis, m, _ = torque_free_amplitudes(INERTIA, l, energy)
    assert dn_axis == 2
    rate = math.sqrt((i3 - i2) * (l * l - 2 * energy * i1) / (i1 * i2 * i3))
    sn, cn, dn, _ = ellipj(rate * t, m)
    return amplitudes * np.array([cn, sn, dn])


def dop853_attitude(y, params, t_stop):
    """The same torque-free flight with the compiled DOP853 at rtol 1e-12."""
    y = y.copy()
    atol = np.full(dynamics.DYNAMIC_SIZE, 1e-12)
    status, *_ = dynamics.integrate_segment(
        y, np.empty(dynamics.STATE_SIZE), True, 0.0, 1e-3, t_stop, False, 0, 10 ** 9, 1e12,
        True, atol, 1e-12, dynamics.RK_A, dynamics.RK_B, dynamics.RK_C, dynamics.RK_E3,
        dynamics.RK_E5, params)
    assert status == dynamics.SEGMENT_END
    return y[6:10]


def test_torque_free_rotor_follows_the_exact_solution_at_second_order():
    params = constant_parameters()
    exact_q = dop853_attitude(state((2.0, 0.0, 3.0)), params, 20.0)
    w_errors, q_errors = [], []
    for n in (16, 32, 64, 128):
        y = state((2.0, 0.0, 3.0))
        fly(y, params, 20.0, n)
        w_errors.append(np.linalg.norm(y[10:13] - exact_sam(2.0, 3.0, 20.0)))
        q_errors.append(min(np.linalg.norm(y[6:10] - exact_q), np.linalg.norm(y[6:10] + exact_q)))
    for errors in (w_errors, q_errors):
        orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
        assert np.all((orders > 1.6) & (orders < 2.4)), (errors, orders)
    # 11 rotations, 64 steps each (measured: 0.048 in w of |w| = 3.6, and 0.06 in q)
    assert w_errors[2] < 0.07 and q_errors[2] < 0.09


def test_torque_free_conservation_at_rounding_level_over_1e4_rotations():
    params = constant_parameters()
    y = state((2.0, 0.7, 3.0), q=(0.6, 0.0, 0.8, 0.0))
    e0, l0 = y[13], y[14:17].copy()
    period = 2 * math.pi / np.linalg.norm(y[10:13])
    steps = fly(y, params, 1e4 * period, 16)
    assert steps > 1e5
    w = y[10:13]
    energy = 0.5 * float(np.dot(w, INERTIA * w))
    x, yq, z, s = y[7], y[8], y[9], y[6]
    from meteorot_ros.physics.spin import rotate
    l_comet = rotate((x, yq, z, s), INERTIA * w)
    assert abs(energy / e0 - 1) < 1e-12
    assert abs(np.linalg.norm(l_comet) / np.linalg.norm(l0) - 1) < 1e-12
    assert np.linalg.norm(l_comet - l0) / np.linalg.norm(l0) < 1e-12


def pressure(params, y):
    rho, v_gas = dynamics.gas_state(np.linalg.norm(y[0:3]), params)
    return rho * v_gas ** 2                  # the body stays at rest: u = v_gas


def test_constant_torque_about_a_principal_axis_is_exact_in_w():
    params = constant_parameters((0.0, 0.0, 1.0))
    y = state((0.0, 0.0, 1.0))
    torque = pressure(params, y)
    fly(y, params, 10.0, 24)
    assert y[12] == pytest.approx(1.0 + torque * 10.0 / INERTIA[2], rel=1e-12)
    assert abs(y[10]) < 1e-12 and abs(y[11]) < 1e-12
    assert y[13] == pytest.approx(0.5 * INERTIA[2] * y[12] ** 2, rel=1e-12)
    assert y[16] == pytest.approx(INERTIA[2] * y[12], rel=1e-12)


def test_constant_torque_attitude_converges_at_second_order():
    params = constant_parameters((0.0, 0.0, 1.0))
    torque = pressure(params, state((0.0, 0.0, 1.0)))
    errors = []
    for n in (12, 24, 48):
        y = state((0.0, 0.0, 1.0))
        fly(y, params, 10.0, n)
        angle = 1.0 * 10.0 + 0.5 * torque / INERTIA[2] * 100.0
        exact = np.array([math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)])
        errors.append(np.linalg.norm(y[6:10] - exact))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 1.8) & (orders < 2.3)), (errors, orders)


@pytest.fixture(scope="module")
def rock():
    return body_from_mesh(perturbed_icosphere_mesh(), 0.1, name="rock", shape_set="generated")


def without_wall_time(final):
    row = final.as_row()
    del row["wall_time"]
    return row


SPLIT = IntegratorSettings(method="splitting")
# splitting from the surface: 10 steps per rotation inside 1.3 Rc, 5 beyond
GRADED = IntegratorSettings(method="splitting", surface_steps_per_rotation=10.0)


@pytest.mark.parametrize("settings", [SPLIT, GRADED], ids=["from-1.3-Rc", "graded"])
def test_splitting_flight_is_reproducible_and_sampling_does_not_perturb_it(rock, settings):
    gas = gas_model("M2002-050")
    attitude = random_attitude(np.random.default_rng(3))
    runs = [eject(rock, ENCKE, gas, "diffuse", Release(1.0), attitude, settings=settings)
            for _ in range(2)]
    assert runs[0].outcome == "ejected"
    assert without_wall_time(runs[0]) == without_wall_time(runs[1])
    samples = []
    sampled = eject(rock, ENCKE, gas, "diffuse", Release(1.0), attitude, settings=settings,
                    sample_interval=200.0, on_sample=samples.append)
    assert without_wall_time(sampled) == without_wall_time(runs[0])
    assert len(samples) > 5
    assert sampled.final_z == pytest.approx(25 * ENCKE.radius, rel=1e-9)


@pytest.mark.parametrize("radius", [1.0, 2.0], ids=["throughout", "from-2-Rc"])
def test_radial_sphere_matches_1d_quadrature(radius):
    from test_ejection import radial_quadrature, sphere
    body, gas = sphere(0.01), gas_model("M2002-050")
    final = eject(body, ENCKE, gas, "diffuse", Release(1.0),
                  random_attitude(np.random.default_rng(3)), shadowing=False,
                  settings=IntegratorSettings(method="splitting", splitting_radius=radius))
    assert final.outcome == "ejected"
    speed, flight_time = radial_quadrature(body, ENCKE, gas, 1.0, "diffuse")
    assert final.ejection_velocity == pytest.approx(speed, rel=5e-3)
    assert final.flight_time == pytest.approx(flight_time, rel=5e-3)
    assert final.final_z == pytest.approx(25 * ENCKE.radius, rel=1e-9)


def test_surface_steps_per_rotation_applies_inside_splitting_radius_only(rock):
    """Graded splitting flies from the surface: with equal step counts inside and
    beyond the radius it is the splitting from 1 Rc, bit for bit, up to the
    radius, where it stops on it (located, as the DOP853 leg's switch is) and
    goes on; a finer count inside changes the flight; the count inside is the
    one used near the surface (a flight with the fine count everywhere takes the
    same first steps)."""
    gas = gas_model("M2002-050")
    attitude = random_attitude(np.random.default_rng(5))

    def fly(**overrides):
        return eject(rock, ENCKE, gas, "diffuse", Release(1.0), attitude,
                     settings=IntegratorSettings(method="splitting", **overrides))
    throughout = fly(splitting_radius=1.0)
    up_to = dict(outer_radius=1.3)
    assert without_wall_time(fly(splitting_radius=1.3, surface_steps_per_rotation=5.0, **up_to)
                             ) == without_wall_time(fly(splitting_radius=1.0, **up_to))
    same = fly(splitting_radius=1.3, surface_steps_per_rotation=5.0)
    assert same.outcome == throughout.outcome == "ejected"
    assert same.final_z == pytest.approx(throughout.final_z, rel=1e-10)
    graded = fly(splitting_radius=1.3, surface_steps_per_rotation=10.0)
    assert graded.outcome == "ejected"
    assert graded.spin_frequency != throughout.spin_frequency
    inside = dict(outer_radius=1.2, splitting_radius=1.0, steps_per_rotation=10.0)
    assert without_wall_time(fly(**{**inside, "splitting_radius": 1.3,
                                    "surface_steps_per_rotation": 10.0, "steps_per_rotation": 5.0})
                             ) == without_wall_time(fly(**inside))


def test_the_step_count_beyond_the_near_radius_is_the_far_one():
    """split_segment from 2 Rc: a near radius of 1.3 Rc with 50 steps per rotation
    inside it leaves the flight at 5 steps per rotation, bit for bit; a near
    radius beyond the start makes it take 50 (10x the steps)."""
    params = constant_parameters(torque=(0.0, 0.0, 1e-9))

    def run(near_radius, near_steps):
        y = state((0.0, 0.3, 1.0))
        cache = np.empty(splitting.CACHE_SIZE)
        status, t, steps, _ = splitting.split_segment(
            y, cache, True, 0.0, 200.0, False, 0, 10 ** 9, 1e12, True, 5.0, near_radius,
            near_steps, params)
        assert status == dynamics.SEGMENT_END and t == 200.0
        return y, steps
    far, far_steps = run(0.0, 0.0)
    y, steps = run(1.3 * ENCKE.radius, 50.0)
    assert steps == far_steps and np.array_equal(y, far)
    _, near_steps = run(3.0 * ENCKE.radius, 50.0)
    assert near_steps == pytest.approx(10 * far_steps, rel=0.01)


def test_splitting_flights_are_close_to_dop853(rock):
    """Flights are chaotic (one flight's f moves by a factor 2 between DOP853 at
    rtol 1e-6 and 1e-7 on library shapes), so this compares 8 paired attitudes
    loosely; the population test is bench_kernels."""
    gas = gas_model("M2002-050")
    rng = np.random.default_rng(3)
    speeds, spins = [], []
    for _ in range(8):
        attitude = random_attitude(rng)
        ref = eject(rock, ENCKE, gas, "diffuse", Release(1.0), attitude,
                    settings=IntegratorSettings(method="dop853"))
        new = eject(rock, ENCKE, gas, "diffuse", Release(1.0), attitude, settings=SPLIT)
        speeds.append(new.ejection_velocity / ref.ejection_velocity)
        spins.append(math.log10(new.spin_frequency / ref.spin_frequency))
    assert abs(np.mean(speeds) - 1.0) < 0.02 and max(abs(np.array(speeds) - 1.0)) < 0.05
    assert abs(np.mean(spins)) < 0.2, spins


def test_default_method_is_the_splitting_and_settings_are_checked():
    """The default since kernel 4: DOP853 to 1.3 Rc, the splitting beyond at 5 steps per
    rotation (issue 12's paired test on 600-1,200 pairs per size); DOP853 all the
    way stays available by name."""
    default = IntegratorSettings()
    assert (default.method, default.splitting_radius, default.steps_per_rotation,
            default.surface_steps_per_rotation) == ("splitting", 1.3, 5.0, 0.0)
    assert default.resolved()["method"] == "splitting" and dynamics.KERNEL_VERSION == 5
    assert IntegratorSettings.from_overrides({"method": "dop853"}).method == "dop853"
    with pytest.raises(ValueError, match="method"):
        IntegratorSettings(method="rk45")
    with pytest.raises(ValueError, match="steps_per_rotation"):
        IntegratorSettings(method="splitting", steps_per_rotation=0.5)
    assert IntegratorSettings().surface_steps_per_rotation == 0.0
    for bad in (0.5, -2.0, math.nan):
        with pytest.raises(ValueError, match=f"surface_steps_per_rotation.*{bad!r}"):
            IntegratorSettings(method="splitting", surface_steps_per_rotation=bad)


def test_step_and_time_limits_are_reported_by_the_splitting_kernel():
    from test_ejection import sphere
    body, gas = sphere(0.01), gas_model("M2002-050")
    split = dict(method="splitting", splitting_radius=1.0)
    by_steps = eject(body, ENCKE, gas, "diffuse", Release(1.0), (0, 0, 0, 1), shadowing=False,
                     settings=IntegratorSettings(max_steps=50, **split))
    assert by_steps.outcome == "step_limit" and by_steps.steps == 50
    by_time = eject(body, ENCKE, gas, "diffuse", Release(1.0), (0, 0, 0, 1), shadowing=False,
                    settings=IntegratorSettings(max_time=100.0, **split))
    assert by_time.outcome == "time_limit" and by_time.flight_time == 100.0
