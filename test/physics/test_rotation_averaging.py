"""The rotation-averaged far field (physics/rotation_averaging.py and torque_free.py,
method "averaging"):
the elliptic functions, the torus quadrature against the exact mean of a constant
torque and against a brute-force time average of the free rotor, the switch
conditions, the rebuilt full state, and whole flights."""

import math

import numpy as np
import pytest
from scipy.special import ellipj, ellipk

from meteorot_ros.physics import dynamics, rotation_averaging, splitting, torque_free
from meteorot_ros.physics.ejection import SURFACE_STEPS, IntegratorSettings, Release, eject
from meteorot_ros.physics.errors import PhysicsInputError
from meteorot_ros.physics.spin import rotate
from test_splitting import INERTIA, constant_parameters, state

ANGLES = torque_free.precession_angles(rotation_averaging.PRECESSION_SAMPLES)


def slow(y):
    s = np.empty(rotation_averaging.SLOW_SIZE)
    rotation_averaging.slow_state(y, s)
    return s


def rates_of(y, params, points=rotation_averaging.POLHODE_SAMPLES, angles=ANGLES):
    rates = np.empty(rotation_averaging.RATES_SIZE)
    info = np.empty(rotation_averaging.INFO_SIZE)
    rotation_averaging.averaged_rates(slow(y), torque_free.dn_sign(y, params.inertia),
                                      np.empty((points, 3)), angles, params, rates, info)
    return rates, info


@pytest.mark.parametrize("m", [0.0, 0.3, 0.9, 0.999])
def test_jacobi_functions_match_scipy(m):
    for u in (0.0, 0.4, 1.7, -2.3, 5.0):
        sn, cn, dn, quarter = torque_free.jacobi(u, m)
        expected = ellipj(u, m)
        assert np.allclose((sn, cn, dn), expected[:3], atol=1e-13)
        assert quarter == pytest.approx(float(ellipk(m)), rel=1e-13)


@pytest.mark.parametrize("w", [(0.3, 0.1, 1.0), (1.0, 0.2, 0.2)], ids=["SAM", "LAM"])
def test_polhode_points_lie_on_the_torque_free_motion(w):
    y = state(w)
    l = float(np.linalg.norm(INERTIA * y[10:13]))
    energy = y[13]
    points = np.empty((24, 3))
    sign = torque_free.dn_sign(y, INERTIA)
    period, sam = torque_free.polhode_points(INERTIA, l, energy, sign, points)
    assert sam == (l * l >= 2 * energy * INERTIA[1])
    assert np.allclose(np.linalg.norm(points * INERTIA, axis=1), l, rtol=1e-12)
    assert np.allclose(0.5 * np.sum(points * points * INERTIA, axis=1), energy, rtol=1e-12)
    dn_axis = 2 if sam else 0
    assert np.all(np.sign(points[:, dn_axis]) == sign)
    # the period: the free rotor (splitting, fine steps) comes back to w after it
    yy = y.copy()
    n = 20000
    for _ in range(n):
        splitting.free_rotor(yy, period / n, INERTIA, np.empty(3), np.empty(4))
    assert np.allclose(yy[10:13], y[10:13], atol=1e-6 * np.linalg.norm(w))


@pytest.mark.parametrize("w", [(0.3, 0.1, 1.0), (1.0, 0.2, 0.2)], ids=["SAM", "LAM"])
def test_constant_body_torque_averages_to_its_mean_along_l(w):
    """A constant body-frame torque M: only its part along the body axis the
    spin turns about survives the torus average, along L, with the time mean
    of dn over a period, pi / (2 K(m)): <M_comet> = L/|L| I_a A_a s pi/(2K) M_a / |L|,
    <w . M> = s A_a pi / (2K) M_a (a the dn axis, A_a its amplitude, s its sign)."""
    torque = np.array([0.2, -0.5, 0.7])
    params = constant_parameters(torque=torque)
    y = state(w, q=(0.8, 0.36, 0.48, 0.0))
    rates, _ = rates_of(y, params)
    l_body = INERTIA * y[10:13]
    l = float(np.linalg.norm(l_body))
    energy = y[13]
    from meteorot_ros.physics.spin import torque_free_amplitudes
    amplitudes, a, m, quarter = torque_free_amplitudes(INERTIA, l, energy)
    sign = math.copysign(1.0, y[10 + a])
    z = 2.0 * params.nucleus_radius
    rho, v_gas = dynamics.gas_state(z, params)
    pressure = rho * v_gas * v_gas            # at rest: u = v_gas
    mean_w = sign * amplitudes[a] * math.pi / (2.0 * quarter)
    l_comet = y[14:17]
    expected = pressure * INERTIA[a] * mean_w * torque[a] / l * l_comet / l
    assert np.allclose(rates[6:9], expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())
    assert rates[9] == pytest.approx(pressure * mean_w * torque[a], rel=1e-9)
    assert np.allclose(rates[3:6], 0.0)       # no force, no gravity
    assert np.array_equal(rates[0:3], y[3:6])


def test_averaged_torque_matches_a_time_average_of_the_free_rotor(library_flight_state):
    """A library body at 4 Rc, the torque sampled along the torque-free motion for
    2,000 rotations at fixed position and velocity: the same mean as the torus
    quadrature, away from resonances (the state is chosen with a detuning
    |k nu - j| > 0.1 for k <= 2)."""
    y, params = library_flight_state
    rates, info = rates_of(y, params)
    nu = info[5]
    assert min(abs(nu - round(nu)), abs(2 * nu - round(2 * nu))) > 0.1, nu
    yy = y.copy()
    rotations = 2000
    steps = 40
    h = 2 * math.pi / np.linalg.norm(yy[10:13]) / steps
    wrench = np.empty(6)
    torque = np.zeros(3)
    power = 0.0
    count = rotations * steps
    for _ in range(count):
        dynamics.body_wrench(yy, params, wrench)
        q = yy[6:10]
        torque += rotate(np.array([q[1], q[2], q[3], q[0]]), wrench[3:])
        power += float(yy[10:13] @ wrench[3:])
        splitting.free_rotor(yy, h, params.inertia, np.empty(3), np.empty(4))
    torque /= count
    power /= count
    assert np.linalg.norm(rates[6:9] - torque) < 0.03 * np.linalg.norm(torque)
    assert rates[9] == pytest.approx(power, rel=0.05)


def test_switch_impulse_grows_near_a_resonance():
    info = np.array([1e-3, 0.3, 0.5, 20.0, 1.0, 1.37])
    away = rotation_averaging.switch_impulse(info, 2)
    info[5] = 2.0 + 1e-4
    near = rotation_averaging.switch_impulse(info, 2)
    assert away == pytest.approx(1e-3 * 0.5 / 0.26)          # 2 nu - 3 = -0.26
    assert near == pytest.approx(1e-3 * 0.5 / 1e-4, rel=1e-6)
    assert rotation_averaging.switch_impulse(info, 0) == pytest.approx(1e-3 * 0.5)
    limits = np.array([0.01, 3.0, 2.0])
    info[5] = 1.37
    assert rotation_averaging.holds(info, limits)
    info[1] = 3.0 * 1e-3 * 0.5 * 0.99                       # too close to the separatrix
    assert not rotation_averaging.holds(info, limits)


def test_reconstruct_sets_the_slow_state_exactly():
    params = constant_parameters()
    y = state((0.3, 0.1, 1.0), q=(0.8, 0.36, 0.48, 0.0))
    s = slow(y)
    s[0:6] = 3.0 * params.nucleus_radius, 1.0, 2.0, 5.0, 0.1, 0.2
    s[6:9] *= np.array([1.01, 0.97, 1.02])        # L turned and grown a little
    s[9] *= 1.015
    rotation_averaging.reconstruct(y, s, 1.0, np.empty((24, 3)), INERTIA)
    w = y[10:13]
    q = y[6:10]
    assert np.array_equal(y[0:6], s[0:6])
    assert 0.5 * float(w @ (INERTIA * w)) == pytest.approx(s[9], rel=1e-12)
    assert np.allclose(rotate(np.array([q[1], q[2], q[3], q[0]]), INERTIA * w), s[6:9],
                       rtol=1e-12, atol=1e-12 * np.linalg.norm(s[6:9]))
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)
    assert y[13] == s[9] and np.array_equal(y[14:17], s[6:9])


def test_averaging_settings_are_validated_and_kept_out_of_other_fingerprints():
    with pytest.raises(PhysicsInputError, match="averaging_resonances.*2.5"):
        IntegratorSettings(method="averaging", averaging_resonances=2.5)
    with pytest.raises(PhysicsInputError, match="averaging_impulse"):
        IntegratorSettings(method="averaging", averaging_impulse=0.0)
    assert not any(k.startswith("averaging") for k in IntegratorSettings().resolved())
    resolved = IntegratorSettings(method="averaging").resolved()
    assert {"averaging_radius", "averaging_impulse", "averaging_separatrix",
            "averaging_resonances", "averaging_step"} <= set(resolved)


def test_the_averaging_flies_the_splitting_from_the_surface_unless_told_otherwise():
    """Its default near field is the splitting (SURFACE_STEPS steps per rotation);
    0 asks for DOP853 inside splitting_radius, as every other method's default.
    The fingerprint holds the value flown."""
    assert IntegratorSettings(method="averaging").resolved()[
        "surface_steps_per_rotation"] == SURFACE_STEPS["averaging"] > 0
    assert IntegratorSettings(method="averaging", surface_steps_per_rotation=0.0).resolved()[
        "surface_steps_per_rotation"] == 0.0
    for method in ("splitting", "dop853", "rk4"):
        assert IntegratorSettings(method=method).surface_steps_per_rotation == 0.0
    assert IntegratorSettings.from_overrides(
        {"method": "averaging", "surface_steps_per_rotation": 10}).surface_steps_per_rotation == 10


@pytest.fixture(scope="module")
def library_flight(request):
    """A library 1 cm body of the campaign draws and its flight settings."""
    from meteorot_ros.cli.kernel_bench import _config
    from meteorot_ros.population.meteoroid import WorkerContext, draw_meteoroid
    from meteorot_ros.resources import shapes_directory
    config = _config([0.01], ["diffuse", "specular"], 2014, str(shapes_directory()))
    ctx = WorkerContext(config)
    conf = ctx.configurations[1]
    draw = draw_meteoroid(config.seed, 1, 4, len(ctx.shapes), ctx.samplers[conf.gas])
    body = ctx.body(draw.shape_index, 0.01)
    return dict(body=body, comet=config.comet, gas_model=ctx.gas[conf.gas],
                interaction=conf.interaction, release=Release(draw.r_au, draw.true_anomaly),
                attitude=np.array(draw.attitude), table=ctx.table(body))


@pytest.fixture(scope="module")
def library_flight_state(library_flight):
    from meteorot_ros.physics.ejection import flight_parameters
    f = library_flight
    final = eject(**f, settings=IntegratorSettings(outer_radius=4.0))
    params = flight_parameters(f["body"], f["comet"], f["gas_model"], f["interaction"],
                               f["release"], f["table"])
    y = np.zeros(dynamics.STATE_SIZE)
    y[0:3] = final.position_x, final.position_y, final.position_z
    y[3:6] = final.velocity_x, final.velocity_y, final.velocity_z
    y[6:10] = final.attitude_w, final.attitude_x, final.attitude_y, final.attitude_z
    y[10:13] = (final.angular_velocity_x, final.angular_velocity_y,
                final.angular_velocity_z)
    dynamics.set_first_integrals(y, params.inertia)
    return y, params


def test_an_averaged_flight_agrees_with_the_splitting_and_repeats_bit_for_bit(library_flight):
    """Against the splitting flown as the averaging flies it from the surface: the
    same steps up to the first averaged stretch, E and L within 1 % at the end."""
    split = eject(**library_flight, settings=IntegratorSettings(
        method="splitting", surface_steps_per_rotation=SURFACE_STEPS["averaging"]))
    diagnostics = {}
    averaged = eject(**library_flight, settings=IntegratorSettings(method="averaging"),
                     diagnostics=diagnostics)
    again = eject(**library_flight, settings=IntegratorSettings(method="averaging"))
    assert averaged.outcome == "ejected" and averaged.final_z == pytest.approx(
        25.0 * library_flight["comet"].radius, rel=1e-10)
    assert diagnostics["averaged_stretches"] >= 1
    assert diagnostics["averaged_rotations"] > 1000      # rotations not resolved
    assert averaged.steps < split.steps
    l_split = np.array([split.angular_momentum_x, split.angular_momentum_y,
                        split.angular_momentum_z])
    l_avg = np.array([averaged.angular_momentum_x, averaged.angular_momentum_y,
                      averaged.angular_momentum_z])
    assert averaged.rotational_energy == pytest.approx(split.rotational_energy, rel=0.01)
    assert np.linalg.norm(l_avg - l_split) < 0.01 * np.linalg.norm(l_split)
    assert averaged.ejection_velocity == pytest.approx(split.ejection_velocity, rel=1e-3)
    a, b = averaged.as_row(), again.as_row()
    a.pop("wall_time"), b.pop("wall_time")
    assert a == b


def test_samples_do_not_change_an_averaged_flight(library_flight):
    """Sample times cut averaged stretches short (the simulator streams poses from
    them); the flight goes on from the same slow state and entry spin, so the
    final state is the one of the unsampled flight, bit for bit."""
    settings = IntegratorSettings(method="averaging")
    plain = eject(**library_flight, settings=settings).as_row()
    samples = []
    sampled = eject(**library_flight, settings=settings, sample_interval=200.0,
                    on_sample=samples.append).as_row()
    assert len(samples) > 10
    plain.pop("wall_time"), sampled.pop("wall_time")
    assert sampled == plain
    # the poses of an averaged stretch carry the slow state: z grows steadily
    z = [float(np.linalg.norm(s.position)) for s in samples]
    assert all(b >= a for a, b in zip(z[1:], z[2:]))


def test_first_try_waits_for_the_averaging_radius_not_for_a_speed(library_flight_state):
    """A flight that starts from rest on the surface (the splitting from the
    surface, `surface_steps_per_rotation`) has no speed to time its first try
    by: inside averaging_radius no try is made and the splitting segment stops
    on the radius instead."""
    from meteorot_ros.physics.averaging_leg import AveragingLeg
    _, params = library_flight_state
    leg = AveragingLeg(IntegratorSettings(method="averaging", averaging_radius=2.0), params)
    rest = np.zeros(dynamics.STATE_SIZE)
    rest[0], rest[6] = params.nucleus_radius, 1.0
    outer = 25.0 * params.nucleus_radius
    assert leg.boundary(rest, outer) == pytest.approx(2.0 * params.nucleus_radius)
    assert leg.fly(rest, 0.0, math.inf, True, 0, 100, outer) is None
    assert leg.next_try == 0.0 and leg.stop_for_splitting(0.0, 5.0, False) == (5.0, False)
    on_radius = rest.copy()
    on_radius[0] = 2.0 * params.nucleus_radius * (1.0 - 1e-11)    # a located crossing
    assert leg.boundary(on_radius, outer) == outer
    inactive = AveragingLeg(IntegratorSettings(), params)
    assert inactive.boundary(rest, outer) == outer


def test_an_averaged_flight_from_the_surface_averages_as_early(library_flight):
    """With the splitting from the surface the averaged stretch starts near the
    radius where it does with DOP853 inside 1.3 Rc, not at the first chunk's end
    (11 Rc for this flight, 100,017 steps, before the first try was made on the
    radius; 229,225 without averaging)."""
    graded = dict(method="averaging", surface_steps_per_rotation=10)
    diagnostics = {}
    averaged = eject(**library_flight, settings=IntegratorSettings(**graded),
                     diagnostics=diagnostics)
    split = eject(**library_flight, settings=IntegratorSettings(
        method="splitting", surface_steps_per_rotation=10))
    assert averaged.outcome == "ejected" and diagnostics["averaged_stretches"] >= 1
    assert diagnostics["averaged_from"] < 6.0
    assert averaged.steps < 0.25 * split.steps
    assert averaged.spin_frequency == pytest.approx(split.spin_frequency, rel=0.02)
