"""Kepler orbit and production-weighted release sampling (spec section 3)."""

import math
from dataclasses import dataclass

import numpy as np
import pytest
from scipy import stats

from meteorot_ros.physics.comet import ENCKE, Comet
from meteorot_ros.physics.gas import GAS_MODEL_NAMES, gas_model
from meteorot_ros.population.orbit import (SECONDS_PER_YEAR, KeplerOrbit, ReleaseSampler,
                                     energy_balance_cdf, release_distance_cdf)

ENCKE_ORBIT = KeplerOrbit.of(ENCKE)


def test_elements_and_period():
    assert ENCKE_ORBIT.eccentricity == pytest.approx(1 - 0.33 / 2.2178)
    assert ENCKE_ORBIT.aphelion_au == pytest.approx(2 * 2.2178 - 0.33)
    # Kepler's third law: T [yr] = a^1.5 (a in AU), to the Sun's mass
    assert ENCKE_ORBIT.period / SECONDS_PER_YEAR == pytest.approx(2.2178 ** 1.5, rel=1e-4)


@pytest.mark.parametrize("e", [0.0, 0.3, 0.85, 0.99, 0.9999])
def test_kepler_equation_solved(e):
    orbit = KeplerOrbit(1.0 - e if e > 0 else 0.999999, 1.0)
    m = np.linspace(-20.0, 20.0, 20001)
    ecc = orbit.eccentric_anomaly(m)
    assert np.max(np.abs(ecc - orbit.eccentricity * np.sin(ecc) - m)) < 1e-12


def test_r_of_t():
    o = ENCKE_ORBIT
    assert o.radius_at(0.0) == pytest.approx(o.perihelion_au)
    assert o.radius_at(o.period / 2) == pytest.approx(o.aphelion_au)
    assert o.radius_at(1.3 * o.period) == pytest.approx(o.radius_at(0.3 * o.period))
    t = np.linspace(-o.period / 2, o.period / 2, 101)
    r, nu = o.position_at(t)
    # the conic equation r = a (1 - e^2) / (1 + e cos nu)
    e, a = o.eccentricity, o.semi_major_axis_au
    assert np.allclose(r, a * (1 - e * e) / (1 + e * np.cos(nu)), rtol=1e-12)
    assert np.all(np.sign(nu[t != 0]) == np.sign(t[t != 0]))   # inbound: nu < 0
    # Kepler's second law: dnu/dt = n a^2 sqrt(1 - e^2) / r^2
    h = 1.0
    for ti in (0.0, 0.1 * o.period, -0.37 * o.period):
        (r0, _), (_, n1), (_, n0) = o.position_at(ti), o.position_at(ti + h), \
            o.position_at(ti - h)
        rate = (n1 - n0) / (2 * h)
        assert rate == pytest.approx(o.mean_motion * a * a * math.sqrt(1 - e * e) / r0 ** 2,
                                     rel=1e-6)


def test_closed_form_cdf_matches_quadrature():
    g = gas_model("M2002-050")
    r = np.linspace(0.34, 2.99, 9)
    assert np.allclose(energy_balance_cdf(r, ENCKE_ORBIT, 3.0),
                       release_distance_cdf(r, ENCKE_ORBIT, g), atol=1e-9)
    assert energy_balance_cdf(0.33, ENCKE_ORBIT, 3.0) == 0.0
    assert energy_balance_cdf(3.0, ENCKE_ORBIT, 3.0) == 1.0


@pytest.mark.parametrize("name", GAS_MODEL_NAMES)
def test_release_distances_match_production_weighted_orbit(name):
    """KS test of the sampled r against the analytic CDF, for every gas model."""
    g = gas_model(name)
    sampler = ReleaseSampler(ENCKE_ORBIT, g)
    rng = np.random.default_rng(20140101)
    r, nu = sampler.sample_many(rng, 20000)
    assert np.all(r >= ENCKE_ORBIT.perihelion_au - 1e-12)
    assert np.all(r < g.sublimation_limit_au)
    result = stats.kstest(r, lambda x: energy_balance_cdf(x, ENCKE_ORBIT,
                                                          g.sublimation_limit_au))
    assert result.pvalue > 0.01, result
    # a time-uniform-only (unweighted) sampler would be rejected by the same test:
    assert stats.kstest(r, lambda x: _time_only_cdf(x, g.sublimation_limit_au)).pvalue < 1e-6
    # before and after perihelion alike, and r consistent with nu
    assert abs(np.mean(nu < 0) - 0.5) < 0.02
    e, a = ENCKE_ORBIT.eccentricity, ENCKE_ORBIT.semi_major_axis_au
    assert np.allclose(r, a * (1 - e * e) / (1 + e * np.cos(np.radians(nu))), rtol=1e-10)


def _time_only_cdf(r, r_s):
    o = ENCKE_ORBIT
    e_s = o.eccentric_anomaly_at_radius(r_s)
    ecc = o.eccentric_anomaly_at_radius(np.clip(r, o.perihelion_au, r_s))
    return (ecc - o.eccentricity * np.sin(ecc)) / (e_s - o.eccentricity * np.sin(e_s))


@dataclass
class FlatGas:
    """A user model with constant production inside r_s: the release is uniform in time."""

    name: str = "flat"
    sublimation_limit_au: float = 2.0

    def production_flux(self, r_au):
        return 1e-4 if r_au < self.sublimation_limit_au else 0.0   # scalars only


def test_uniform_in_time_for_a_flat_model():
    o = ENCKE_ORBIT
    sampler = ReleaseSampler(o, FlatGas())
    r, nu = sampler.sample_many(np.random.default_rng(1), 5000)
    ecc = 2 * np.arctan(np.sqrt((1 - o.eccentricity) / (1 + o.eccentricity))
                        * np.tan(np.radians(nu) / 2))
    mean = ecc - o.eccentricity * np.sin(ecc)
    e_s = o.eccentric_anomaly_at_radius(2.0)
    m_s = e_s - o.eccentricity * np.sin(e_s)
    assert np.all(r < 2.0)
    assert stats.kstest(mean, stats.uniform(-m_s, 2 * m_s).cdf).pvalue > 0.01
    assert np.allclose(release_distance_cdf([2.0], o, FlatGas()), 1.0)


def test_other_comets_and_whole_orbit_active():
    tt = KeplerOrbit.of(Comet("55P/Tempel-Tuttle", 1800.0, 1.2e13, 0.976, 10.33))
    sampler = ReleaseSampler(tt, gas_model("J1995-100"))
    r, _ = sampler.sample_many(np.random.default_rng(2), 4000)
    assert stats.kstest(r, lambda x: energy_balance_cdf(x, tt, 3.0)).pvalue > 0.01
    # r_s beyond aphelion: the whole orbit produces gas
    near = KeplerOrbit(0.5, 1.0)
    s = ReleaseSampler(near, gas_model("M2002-050"))
    assert s.max_eccentric_anomaly == pytest.approx(math.pi)
    r, _ = s.sample_many(np.random.default_rng(3), 4000)
    assert stats.kstest(r, lambda x: energy_balance_cdf(x, near, 3.0)).pvalue > 0.01


def test_sampling_is_deterministic_and_validated():
    s = ReleaseSampler(ENCKE_ORBIT, gas_model("M2002-002"))
    a = s.sample(np.random.default_rng(9))
    b = s.sample(np.random.default_rng(9))
    assert a == b and isinstance(a[0], float)
    with pytest.raises(ValueError, match="no gas anywhere"):
        ReleaseSampler(ENCKE_ORBIT, gas_model("M2002-050", sublimation_limit_au=0.2))
    with pytest.raises(ValueError, match="perihelion_au"):
        KeplerOrbit(3.0, 2.0)


@pytest.mark.parametrize("name", GAS_MODEL_NAMES)
def test_true_anomaly_release_matches_its_closed_form(name):
    """The paper's reading (uniform in true anomaly, weighted by Phi): KS test
    against the closed form, which the time measure's sample fails."""
    g = gas_model(name)
    sampler = ReleaseSampler(ENCKE_ORBIT, g, measure="true_anomaly")
    r, nu = sampler.sample_many(np.random.default_rng(20140101), 20000)
    assert np.all(r >= ENCKE_ORBIT.perihelion_au - 1e-12) and np.all(r < g.sublimation_limit_au)
    cdf = lambda x, m: energy_balance_cdf(x, ENCKE_ORBIT, g.sublimation_limit_au, m)  # noqa: E731
    assert stats.kstest(r, lambda x: cdf(x, "true_anomaly")).pvalue > 0.01
    assert stats.kstest(r, lambda x: cdf(x, "time")).pvalue < 1e-6
    # the spec's medians: about 0.37 AU in true anomaly, 0.48 AU in time
    assert np.median(r) == pytest.approx(0.365, abs=0.01)
    r_time, _ = ReleaseSampler(ENCKE_ORBIT, g).sample_many(np.random.default_rng(7), 20000)
    assert np.median(r_time) == pytest.approx(0.48, abs=0.01)


def test_true_anomaly_closed_form_matches_quadrature():
    g = gas_model("J1995-100")
    r = np.linspace(0.34, 2.99, 9)
    assert np.allclose(energy_balance_cdf(r, ENCKE_ORBIT, 3.0, "true_anomaly"),
                       release_distance_cdf(r, ENCKE_ORBIT, g, "true_anomaly"), atol=1e-9)


def test_uniform_in_true_anomaly_for_a_flat_model():
    sampler = ReleaseSampler(ENCKE_ORBIT, FlatGas(), measure="true_anomaly")
    r, nu = sampler.sample_many(np.random.default_rng(1), 5000)
    nu_s = math.degrees(ENCKE_ORBIT.true_anomaly(ENCKE_ORBIT.eccentric_anomaly_at_radius(2.0)))
    assert np.all(r < 2.0)
    assert stats.kstest(nu, stats.uniform(-nu_s, 2 * nu_s).cdf).pvalue > 0.01


def test_unknown_release_measure_is_refused():
    with pytest.raises(ValueError, match="unknown release measure 'orbit'"):
        ReleaseSampler(ENCKE_ORBIT, gas_model("M2002-050"), measure="orbit")
