"""Gas ejection models (physics spec section 4)."""

import math

import numpy as np
import pytest

from meteorot_ros.physics import dynamics
from meteorot_ros.physics.comet import ENCKE
from meteorot_ros.physics.gas import GAS_MODEL_NAMES, gas_model


def test_production_flux_energy_balance():
    gas = gas_model("M2002-050")
    expected = 1361.0 / (4 * 0.5 * 2.83e6) * (1.0 - 1.0 / 9.0)
    assert gas.production_flux(1.0) == pytest.approx(expected, rel=1e-12)
    assert gas.production_flux(3.0) == 0.0 and gas.production_flux(4.0) == 0.0
    # the narrow jet is 25 times stronger
    assert gas_model("M2002-002").production_flux(1.0) == pytest.approx(25 * expected)


def test_m2002_density_falls_as_inverse_square():
    gas = gas_model("M2002-050")
    rho1, v1 = gas.state(ENCKE.radius, 1.0, ENCKE)
    rho5, v5 = gas.state(5 * ENCKE.radius, 1.0, ENCKE)
    assert v1 == v5 == 580.0
    assert rho1 == pytest.approx(gas.production_flux(1.0) / 580.0)
    assert rho5 == pytest.approx(rho1 / 25.0)


def test_j1995_sonic_at_surface_and_terminal_speed():
    gas = gas_model("J1995-100")
    assert gas.mach(1.0)[0] == 1.0
    c0 = math.sqrt(4 / 3 * 1.380649e-23 * 200 / (18.015 * 1.66053906660e-27))
    assert gas.speed(np.array([1.0]))[0] == pytest.approx(c0, rel=1e-12)
    terminal = c0 * math.sqrt(7.0)
    assert gas.terminal_speed == pytest.approx(terminal) and 900 < terminal < 960
    speeds = gas.speed(np.array([1.001, 1.1, 2.0, 25.0, 1e4, 1e7]))
    assert np.all(np.diff(speeds) > 0)                  # accelerates monotonically
    gaps = terminal - speeds
    assert np.all(gaps > 0) and np.all(np.diff(gaps) < 0)   # approaches from below
    assert speeds[3] == pytest.approx(terminal, rel=0.05)   # nearly there at 25 Rc
    assert speeds[-1] == pytest.approx(terminal, rel=1e-5)
    # the Mach number solves the area relation
    x = np.array([1.5, 3.0, 25.0])
    assert np.allclose(gas.area_ratio(gas.mach(x)), x ** 2, rtol=1e-12)


@pytest.mark.parametrize("name", GAS_MODEL_NAMES)
def test_mass_flux_conserved_along_z(name):
    gas = gas_model(name)
    z = ENCKE.radius * np.array([1.0, 1.01, 1.5, 3.0, 10.0, 25.0])
    rho, v = gas.state(z, 0.6, ENCKE)
    flux = rho * v * z ** 2
    assert np.allclose(flux, gas.production_flux(0.6) * ENCKE.radius ** 2, rtol=1e-12)


@pytest.mark.parametrize("name", GAS_MODEL_NAMES)
def test_compiled_profile_matches_the_model(name):
    gas = gas_model(name)
    u_max, speed, log_density = gas.kernel_profile()
    phi = gas.production_flux(0.5)
    flight = dynamics.FlightRecord(np.zeros((6, 5, 5, 6)), 0, 1.0, 1.0, np.ones(3), 0.0,
                                   ENCKE.radius, phi, u_max, speed, log_density)
    for x in (1.0, 1.0003, 1.02, 1.7, 7.3, 24.9):
        rho, v = dynamics.gas_state(x * ENCKE.radius, flight)
        rho_ref, v_ref = gas.state(x * ENCKE.radius, 0.5, ENCKE)
        assert v == pytest.approx(v_ref, rel=2e-4)
        assert rho == pytest.approx(rho_ref, rel=2e-4)


def test_bad_inputs_named():
    with pytest.raises(ValueError, match="'M2002-999'"):
        gas_model("M2002-999")
    with pytest.raises(ValueError, match="r = 3.2 AU"):
        gas_model("J1995-100").check_release_distance(3.2)
    with pytest.raises(ValueError, match="active_fraction"):
        gas_model("M2002-050", active_fraction=-1.0)
