"""Kepler orbit of the comet and production-weighted release sampling.

Physics spec section 3. The comet moves on a bound Kepler ellipse
(perihelion q, semi-major axis a, e = 1 - q/a); Kepler's equation
M = E - e sin E gives the heliocentric distance r = a (1 - e cos E) and the
true anomaly nu at any time. A meteoroid's release point is restricted to
where the gas model produces gas (r < r_s) and weighted by the production
rate Phi(r) of that model, and drawn in one of two measures (the spec's two
readings of the paper's "position on the orbit was randomly selected"):

* `time`: the epoch is uniform in time. Since dt is proportional to
  dM = (1 - e cos E) dE = (r / a) dE, the release density over the
  eccentric anomaly is p(E) ~ Phi(r(E)) r(E);
* `true_anomaly`: the position is uniform in true anomaly. Since
  dnu = (b / r) dE (b = a sqrt(1 - e^2)), p(E) ~ Phi(r(E)) / r(E);

both for 0 <= |E| <= E_s, r(E_s) = min(r_s, Q).

`ReleaseSampler` tabulates that density on a fine grid (`GRID_CELLS` cells in
E over the outbound half, the inbound half is its mirror), treats it as
piecewise linear and inverts its cumulative integral exactly, cell by cell.
It calls only `gas_model.production_flux`, so every gas model, the user's
included, is sampled the same way.

For the energy-balance flux of spec section 4, Phi ~ 1/r^2 - 1/r_s^2, the
cumulative distribution of r has a closed form in both measures
(`energy_balance_cdf`), F(r) = G(E(r)) / G(E_s). In time, with
int dE / r = nu / b and int r dE = a M,

    G(E) = nu(E) / b - a M(E) / r_s^2;

in true anomaly, with r = p / (1 + e cos nu), p = a (1 - e^2),

    G(nu) = [nu + 2 e sin nu + e^2 (nu / 2 + sin(2 nu) / 4)] / p^2 - nu / r_s^2.

which the KS test of the sampler uses as an independent reference;
`release_distance_cdf` integrates any production flux by quadrature.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import integrate

from .errors import CampaignError

AU = 1.495978707e11                  # [m]
GM_SUN = 1.32712440018e20            # [m^3 s^-2]
SECONDS_PER_YEAR = 365.25 * 86400.0  # Julian year [s]
GRID_CELLS = 1 << 15                 # cells of the release table in E over [0, E_s]
RELEASE_MEASURES = ("time", "true_anomaly")   # see the module docstring
DEFAULT_RELEASE_MEASURE = "time"


def check_release_measure(measure) -> str:
    """The one validator of a release measure name; CampaignError naming it."""
    if measure not in RELEASE_MEASURES:
        raise CampaignError(f"unknown release measure {measure!r} "
                            f"(choose from {', '.join(RELEASE_MEASURES)})")
    return measure


@dataclass(frozen=True)
class KeplerOrbit:
    """A bound heliocentric Kepler ellipse, perihelion at t = 0."""

    perihelion_au: float              # q [AU]
    semi_major_axis_au: float         # a [AU]

    def __post_init__(self):
        q, a = self.perihelion_au, self.semi_major_axis_au
        for name, value in (("perihelion_au", q), ("semi_major_axis_au", a)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise CampaignError(f"orbit: {name} must be positive and finite, got {value!r}")
        if not q < a:
            raise CampaignError(f"orbit: perihelion_au {q!r} must be below semi_major_axis_au "
                                f"{a!r} (bound ellipse)")

    @classmethod
    def of(cls, comet) -> "KeplerOrbit":
        """The orbit of a `Comet` (anything with perihelion_au, semi_major_axis_au)."""
        return cls(float(comet.perihelion_au), float(comet.semi_major_axis_au))

    # -- elements -------------------------------------------------------------
    @property
    def eccentricity(self) -> float:
        return 1.0 - self.perihelion_au / self.semi_major_axis_au

    @property
    def aphelion_au(self) -> float:
        return self.semi_major_axis_au * (1.0 + self.eccentricity)

    @property
    def period(self) -> float:
        """Orbital period [s]."""
        a = self.semi_major_axis_au * AU
        return 2.0 * math.pi * math.sqrt(a ** 3 / GM_SUN)

    @property
    def mean_motion(self) -> float:
        """n = 2 pi / T [rad s^-1]."""
        return 2.0 * math.pi / self.period

    # -- anomalies --------------------------------------------------------------
    def eccentric_anomaly(self, mean_anomaly):
        """Solve Kepler's equation M = E - e sin E for E (radians, arrays accepted).

        Newton's method from E0 = M + e sin M (plus a bisection safeguard);
        converges to machine precision for every 0 <= e < 1.
        """
        e = self.eccentricity
        m = np.asarray(mean_anomaly, dtype=float)
        # reduce to [-pi, pi) and remember the number of turns
        turns = np.floor((m + math.pi) / (2.0 * math.pi))
        mr = m - 2.0 * math.pi * turns
        ecc = mr + e * np.sin(mr)
        # the root lies in [M, pi] for M >= 0 and in [-pi, M] for M < 0
        lo = np.where(mr >= 0.0, mr, -math.pi)
        hi = np.where(mr >= 0.0, math.pi, mr)
        for _ in range(60):
            f = ecc - e * np.sin(ecc) - mr
            fp = 1.0 - e * np.cos(ecc)
            lo = np.where(f < 0.0, ecc, lo)
            hi = np.where(f > 0.0, ecc, hi)
            step = f / fp
            new = ecc - step
            outside = (new <= lo) | (new >= hi)
            new = np.where(outside, 0.5 * (lo + hi), new)
            if np.all(np.abs(new - ecc) <= 4e-16 * np.maximum(1.0, np.abs(new))):
                ecc = new
                break
            ecc = new
        ecc = ecc + 2.0 * math.pi * turns
        return float(ecc) if ecc.ndim == 0 else ecc

    def radius_au(self, eccentric_anomaly):
        """r = a (1 - e cos E) [AU]."""
        e_anom = np.asarray(eccentric_anomaly, dtype=float)
        r = self.semi_major_axis_au * (1.0 - self.eccentricity * np.cos(e_anom))
        return float(r) if r.ndim == 0 else r

    def true_anomaly(self, eccentric_anomaly):
        """nu [rad] from E, in the same half-turn (E and nu share their sign)."""
        e = self.eccentricity
        e_anom = np.asarray(eccentric_anomaly, dtype=float)
        nu = 2.0 * np.arctan2(math.sqrt(1.0 + e) * np.sin(0.5 * e_anom),
                              math.sqrt(1.0 - e) * np.cos(0.5 * e_anom))
        return float(nu) if nu.ndim == 0 else nu

    def eccentric_anomaly_at_radius(self, r_au):
        """E in [0, pi] with r(E) = r (outbound branch)."""
        r = np.asarray(r_au, dtype=float)
        c = (1.0 - r / self.semi_major_axis_au) / self.eccentricity
        e_anom = np.arccos(np.clip(c, -1.0, 1.0))
        return float(e_anom) if e_anom.ndim == 0 else e_anom

    # -- r(t) ----------------------------------------------------------------------
    def position_at(self, t):
        """(r [AU], true anomaly [rad]) at time t [s] after perihelion."""
        e_anom = self.eccentric_anomaly(self.mean_motion * np.asarray(t, dtype=float))
        return self.radius_au(e_anom), self.true_anomaly(e_anom)

    def radius_at(self, t):
        """r(t) [AU] at time t [s] after perihelion (Kepler's equation)."""
        return self.position_at(t)[0]


def _flux(gas_model, r_au: np.ndarray) -> np.ndarray:
    """Phi(r) on an array, for models whose production_flux takes scalars only."""
    try:
        phi = np.asarray(gas_model.production_flux(r_au), dtype=float)
        if phi.shape == np.shape(r_au):
            return phi
    except (TypeError, ValueError):
        pass
    return np.array([float(gas_model.production_flux(float(r))) for r in np.ravel(r_au)])


def _sublimation_eccentric_anomaly(orbit: KeplerOrbit, r_s: float) -> float:
    """E_s: where the outbound orbit crosses r_s (pi if the whole orbit is active)."""
    if not r_s > orbit.perihelion_au:
        raise CampaignError(
            f"the gas model produces no gas anywhere on the orbit: its sublimation limit "
            f"r_s = {r_s!r} AU is inside the perihelion q = {orbit.perihelion_au!r} AU")
    if r_s >= orbit.aphelion_au:
        return math.pi
    return float(orbit.eccentric_anomaly_at_radius(r_s))


class ReleaseSampler:
    """Release points on the orbit, weighted by Phi(r), r < r_s, uniform in
    time or in true anomaly (`measure`, see the module docstring).

    `sample(rng)` returns (r [AU], true anomaly [deg]); the true anomaly is
    negative before perihelion (inbound) and positive after it. One call
    consumes exactly one `rng.random()` draw.
    """

    def __init__(self, orbit: KeplerOrbit, gas_model, cells: int = GRID_CELLS,
                 measure: str = DEFAULT_RELEASE_MEASURE):
        self.measure = check_release_measure(measure)
        self.orbit = orbit
        self.gas_model_name = getattr(gas_model, "name", str(gas_model))
        r_s = float(gas_model.sublimation_limit_au)
        self.sublimation_limit_au = r_s
        self.max_eccentric_anomaly = _sublimation_eccentric_anomaly(orbit, r_s)
        grid = np.linspace(0.0, self.max_eccentric_anomaly, int(cells) + 1)
        r = orbit.radius_au(grid)
        # ~ Phi(r) dt/dE (time) or Phi(r) dnu/dE (true anomaly), constants dropped
        density = _flux(gas_model, r) * (r if measure == "time" else 1.0 / r)
        density = np.where(r < r_s, np.maximum(density, 0.0), 0.0)
        if not np.any(density > 0.0) or not np.all(np.isfinite(density)):
            raise CampaignError(f"gas model {self.gas_model_name}: production flux is zero or "
                                f"not finite everywhere on the orbit with r < r_s")
        h = np.diff(grid)
        mass = 0.5 * (density[:-1] + density[1:]) * h
        cdf = np.concatenate(([0.0], np.cumsum(mass)))
        self._grid = grid
        self._density = density / cdf[-1]
        self._cdf = cdf / cdf[-1]

    def eccentric_anomaly(self, u):
        """Invert the tabulated CDF over [0, E_s] at probabilities u in [0, 1]."""
        u = np.asarray(u, dtype=float)
        k = np.clip(np.searchsorted(self._cdf, u, side="right") - 1, 0, len(self._grid) - 2)
        e0, h = self._grid[k], self._grid[k + 1] - self._grid[k]
        w0, w1 = self._density[k], self._density[k + 1]
        d = np.maximum(u - self._cdf[k], 0.0)
        # piecewise-linear density: solve w0 x + (w1 - w0) x^2 / (2 h) = d for x in [0, h]
        a = (w1 - w0) / (2.0 * h)
        disc = np.maximum(w0 * w0 + 4.0 * a * d, 0.0)
        denom = w0 + np.sqrt(disc)
        x = np.where(denom > 0.0, 2.0 * d / np.where(denom > 0.0, denom, 1.0), 0.0)
        # strictly inside [0, E_s): r(E_s) = r_s produces no gas
        return np.minimum(e0 + np.clip(x, 0.0, h), self.max_eccentric_anomaly * (1.0 - 1e-12))

    def sample_many(self, rng, n: int):
        """n releases: arrays (r [AU], true anomaly [deg])."""
        s = 2.0 * rng.random(int(n)) - 1.0         # sign: before / after perihelion
        e_anom = np.copysign(self.eccentric_anomaly(np.abs(s)), s)
        r = self.orbit.radius_au(e_anom)
        return np.asarray(r, dtype=float), np.degrees(self.orbit.true_anomaly(e_anom))

    def sample(self, rng):
        """One release: (r [AU], true anomaly [deg])."""
        r, nu = self.sample_many(rng, 1)
        return float(r[0]), float(nu[0])


def energy_balance_cdf(r_au, orbit: KeplerOrbit, sublimation_limit_au: float,
                       measure: str = DEFAULT_RELEASE_MEASURE):
    """Closed-form CDF of the release distance for Phi ~ 1/r^2 - 1/r_s^2.

    The same for every gas model of spec section 4 (the active fraction and
    the constants S, H cancel); 0 below q, 1 at and beyond min(r_s, Q).
    """
    check_release_measure(measure)
    r_s = float(sublimation_limit_au)
    e = orbit.eccentricity
    a = orbit.semi_major_axis_au
    b = a * math.sqrt(1.0 - e * e)
    p = a * (1.0 - e * e)

    def g(e_anom):
        nu = orbit.true_anomaly(e_anom)
        if measure == "true_anomaly":
            return ((nu + 2.0 * e * np.sin(nu) + e * e * (nu / 2.0 + np.sin(2.0 * nu) / 4.0))
                    / (p * p) - nu / (r_s * r_s))
        mean = e_anom - e * np.sin(e_anom)
        return nu / b - a * mean / (r_s * r_s)

    e_s = _sublimation_eccentric_anomaly(orbit, r_s)
    r = np.asarray(r_au, dtype=float)
    r_max = orbit.radius_au(e_s)
    e_anom = orbit.eccentric_anomaly_at_radius(np.clip(r, orbit.perihelion_au, r_max))
    cdf = np.clip(g(e_anom) / g(e_s), 0.0, 1.0)
    cdf = np.where(r >= r_max, 1.0, np.where(r <= orbit.perihelion_au, 0.0, cdf))
    return float(cdf) if cdf.ndim == 0 else cdf


def release_distance_cdf(r_au, orbit: KeplerOrbit, gas_model,
                         measure: str = DEFAULT_RELEASE_MEASURE):
    """CDF of the release distance for any gas model, by adaptive quadrature."""
    check_release_measure(measure)
    r_s = float(gas_model.sublimation_limit_au)
    e_s = _sublimation_eccentric_anomaly(orbit, r_s)

    def density(e_anom):
        r = orbit.radius_au(e_anom)
        if r >= r_s:
            return 0.0
        return float(_flux(gas_model, np.array([r]))[0]) * (r if measure == "time" else 1.0 / r)

    total = integrate.quad(density, 0.0, e_s, limit=200, epsabs=0.0, epsrel=1e-12)[0]
    values = []
    for r in np.atleast_1d(np.asarray(r_au, dtype=float)):
        if r <= orbit.perihelion_au:
            values.append(0.0)
            continue
        upper = min(float(orbit.eccentric_anomaly_at_radius(min(r, orbit.aphelion_au))), e_s)
        part = integrate.quad(density, 0.0, upper, limit=200, epsabs=0.0, epsrel=1e-12)[0]
        values.append(min(1.0, part / total))
    out = np.array(values)
    return float(out[0]) if np.ndim(r_au) == 0 else out
