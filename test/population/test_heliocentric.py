"""Releases from a host's heliocentric comet state (population.heliocentric)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from meteorot_ros.physics.comet import ENCKE
from meteorot_ros.population.heliocentric import HeliocentricState
from meteorot_ros.population.meteoroid import sunlit_direction
from meteorot_ros.population.orbit import AU, GM_SUN, KeplerOrbit

# an axis-free direction and a speed of 30 km/s, as a host would give them
DIRECTION = np.array([0.48, -0.6, 0.64]) / np.linalg.norm([0.48, -0.6, 0.64])


def _state_on(orbit: KeplerOrbit, nu: float, turn: np.ndarray) -> HeliocentricState:
    """Position and velocity at true anomaly nu [rad] of `orbit`, turned by `turn`."""
    a, e = orbit.semi_major_axis_au * AU, orbit.eccentricity
    p = a * (1.0 - e * e)
    r = p / (1.0 + e * math.cos(nu))
    position = r * np.array([math.cos(nu), math.sin(nu), 0.0])
    velocity = math.sqrt(GM_SUN / p) * np.array([-math.sin(nu), e + math.cos(nu), 0.0])
    return HeliocentricState(tuple(turn @ position), tuple(turn @ velocity))


def _turn() -> np.ndarray:
    q, _ = np.linalg.qr(np.array([[0.3, -1.2, 0.5], [0.9, 0.2, -0.4], [0.1, 0.7, 1.1]]))
    return q if np.linalg.det(q) > 0 else -q


def test_distance_and_sun_direction_are_the_state_s():
    state = HeliocentricState(tuple(0.5 * AU * DIRECTION), tuple(3.0e4 * DIRECTION[::-1]))
    assert state.r_au == pytest.approx(0.5, rel=1e-15)
    assert np.allclose(state.sun_direction, -DIRECTION, rtol=0, atol=1e-15)


@pytest.mark.parametrize("nu_deg", [0.0, 35.0, 120.0, -35.0, -150.0])
def test_true_anomaly_is_the_osculating_one(nu_deg):
    state = _state_on(KeplerOrbit.of(ENCKE), math.radians(nu_deg), _turn())
    assert state.true_anomaly_deg() == pytest.approx(nu_deg, abs=1e-7)
    r = KeplerOrbit.of(ENCKE).semi_major_axis_au * (1 - KeplerOrbit.of(ENCKE).eccentricity ** 2)
    assert state.r_au == pytest.approx(r / (1 + KeplerOrbit.of(ENCKE).eccentricity
                                            * math.cos(math.radians(nu_deg))), rel=1e-12)


def test_a_circular_state_has_true_anomaly_zero():
    r = 0.5 * AU
    state = HeliocentricState((r, 0.0, 0.0), (0.0, math.sqrt(GM_SUN / r), 0.0))
    assert state.true_anomaly_deg() == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("sun", [DIRECTION, -DIRECTION, np.array([1.0, 0, 0]),
                                 np.array([-1.0, 0, 0]), np.array([0, 0, 1.0])])
def test_release_directions_lie_on_the_lit_hemisphere_at_their_drawn_zenith(sun):
    """A drawn direction d (Sun along +x) keeps its angle to the Sun: d_x =
    cos(solar zenith) in the host's frame too, and stays a unit vector."""
    state = HeliocentricState(tuple(-0.7 * AU * sun), (0.0, 0.0, 0.0))
    rng = np.random.default_rng(4)
    for _ in range(200):
        drawn = sunlit_direction(rng)
        out = np.array(state.release_direction(drawn))
        assert np.linalg.norm(out) == pytest.approx(1.0, abs=1e-14)
        assert out @ np.array(state.sun_direction) == pytest.approx(drawn[0], abs=1e-14)
    assert np.allclose(state.release_direction((1.0, 0.0, 0.0)), state.sun_direction,
                       atol=1e-15)


@pytest.mark.parametrize("position, velocity, match", [
    ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), "cannot sit in the Sun"),
    ((1.0, math.nan, 0.0), (1.0, 0.0, 0.0), "position"),
    ((1.0, 0.0, 0.0), (1.0, 0.0), "velocity"),
])
def test_impossible_states_are_refused(position, velocity, match):
    with pytest.raises(ValueError, match=match):
        HeliocentricState(position, velocity)
