"""Gas ejection models (physics spec section 4) behind one small interface.

Every model is spherically symmetric over its active area and conserves mass
along the radial outflow, so it is fully described by

* the production flux at the surface, Phi(r) [kg m^-2 s^-1], a function of
  the heliocentric distance r (energy balance, zero for r >= r_s), and
* the gas speed profile v_gas(x), x = z / Rc, from which the density follows
  as rho_gas(z) = Phi(r) / (x^2 v_gas(x)).

`GasModel.kernel_profile` tabulates v_gas and rho_gas / Phi on a grid that is
uniform in sqrt(ln x), dense near the surface where the adiabatic Mach number
grows like sqrt(x - 1); the compiled integrator interpolates that table.

J1995-100 is a documented *reconstruction* of an adiabatic-outflow model in
the spirit of Jones (1995): steady, spherically symmetric, isentropic flow of
an ideal gas leaving the surface at the local sound speed. It is not a
transcription of Jones's paper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from .comet import Comet
from .errors import PhysicsInputError

SOLAR_CONSTANT = 1361.0           # S at 1 AU [W m^-2]
LATENT_HEAT_WATER = 2.83e6        # H [J kg^-1]
BOLTZMANN = 1.380649e-23          # k [J K^-1]
ATOMIC_MASS = 1.66053906660e-27   # u [kg]
WATER_MOLECULAR_MASS = 18.015     # [u]

PROFILE_POINTS = 4001             # grid size of the tabulated speed profile
PROFILE_MAX_X = 40.0              # outermost tabulated z / Rc


def _check_positive(model: str, name: str, value) -> float:
    if not (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value) and value > 0.0):
        raise PhysicsInputError(f"gas model {model}: {name} must be positive and finite, got "
                                f"{value!r}")
    return float(value)


@dataclass(frozen=True, eq=False)
class GasModel:
    """Base of the gas models: energy-balance production flux + speed profile."""

    name: str
    active_fraction: float                     # alpha
    sublimation_limit_au: float = 3.0          # r_s [AU]
    solar_constant: float = SOLAR_CONSTANT     # S [W m^-2]
    latent_heat: float = LATENT_HEAT_WATER     # H [J kg^-1]
    _profile: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self):
        _check_positive(self.name, "active_fraction", self.active_fraction)
        if self.active_fraction > 1.0:
            raise PhysicsInputError(f"gas model {self.name}: active_fraction must be <= 1, "
                                    f"got {self.active_fraction!r}")
        _check_positive(self.name, "sublimation_limit_au", self.sublimation_limit_au)
        _check_positive(self.name, "solar_constant", self.solar_constant)
        _check_positive(self.name, "latent_heat", self.latent_heat)

    # -- production ---------------------------------------------------------
    def production_flux(self, r_au):
        """Phi(r) [kg m^-2 s^-1]; zero where r >= r_s. Accepts arrays."""
        r = np.asarray(r_au, dtype=float)
        if np.any(~np.isfinite(r)) or np.any(r <= 0.0):
            raise PhysicsInputError(f"heliocentric distance must be positive and finite, got "
                                    f"{r_au!r}")
        phi = (self.solar_constant / (4.0 * self.active_fraction * self.latent_heat)
               * (1.0 / r ** 2 - 1.0 / self.sublimation_limit_au ** 2))
        phi = np.where(r < self.sublimation_limit_au, phi, 0.0)
        return float(phi) if phi.ndim == 0 else phi

    def check_release_distance(self, r_au: float) -> float:
        """Refuse a heliocentric distance where this model produces no gas."""
        if not (isinstance(r_au, (int, float)) and math.isfinite(r_au) and r_au > 0.0):
            raise PhysicsInputError(f"heliocentric distance r must be positive and finite, got "
                                    f"{r_au!r}")
        if r_au >= self.sublimation_limit_au:
            raise PhysicsInputError(
                f"heliocentric distance r = {r_au!r} AU is beyond the sublimation limit "
                f"r_s = {self.sublimation_limit_au!r} AU of gas model {self.name}: no gas")
        return float(r_au)

    # -- flow profile --------------------------------------------------------
    def speed(self, x):
        """v_gas at x = z / Rc >= 1 [m s^-1] (arrays accepted)."""
        raise NotImplementedError

    @property
    def terminal_speed(self) -> float:
        return float(self.speed(np.array([1e6]))[0])

    def state(self, z, r_au: float, comet: Comet):
        """(rho_gas [kg m^-3], v_gas [m s^-1]) at distance z [m] from the centre."""
        x = np.asarray(z, dtype=float) / comet.radius
        v = np.asarray(self.speed(np.maximum(x, 1.0)), dtype=float).reshape(x.shape)
        rho = self.production_flux(r_au) / (x ** 2 * v)
        if x.ndim == 0:
            return float(rho), float(v)
        return rho, v

    def kernel_profile(self):
        """(u_max, v_gas(u), ln(rho/Phi)(u)) on a grid uniform in u = sqrt(ln x).

        Cached per model; the compiled integrator interpolates linearly in u.
        """
        if "table" not in self._profile:
            u = np.linspace(0.0, math.sqrt(math.log(PROFILE_MAX_X)), PROFILE_POINTS)
            x = np.exp(u * u)
            v = np.asarray(self.speed(x), dtype=float)
            log_density_per_flux = -2.0 * np.log(x) - np.log(v)
            self._profile["table"] = (float(u[-1]), np.ascontiguousarray(v),
                                      np.ascontiguousarray(log_density_per_flux))
        return self._profile["table"]


@dataclass(frozen=True, eq=False)
class ConstantSpeedGas(GasModel):
    """M2002-style outflow: constant speed, density falling as z^-2."""

    gas_speed: float = 580.0

    def __post_init__(self):
        super().__post_init__()
        _check_positive(self.name, "gas_speed", self.gas_speed)

    def speed(self, x):
        return np.full(np.shape(x), self.gas_speed, dtype=float)


@dataclass(frozen=True, eq=False)
class AdiabaticGas(GasModel):
    """J1995-style isentropic spherical outflow, sonic at the surface."""

    gamma: float = 4.0 / 3.0
    surface_temperature: float = 200.0          # T0 [K]
    molecular_mass: float = WATER_MOLECULAR_MASS  # [u]

    def __post_init__(self):
        super().__post_init__()
        _check_positive(self.name, "surface_temperature", self.surface_temperature)
        _check_positive(self.name, "molecular_mass", self.molecular_mass)
        if not (isinstance(self.gamma, (int, float)) and 1.0 < self.gamma < 5.0 / 3.0 + 1e-12):
            raise PhysicsInputError(f"gas model {self.name}: gamma must be in (1, 5/3], got "
                                    f"{self.gamma!r}")

    @property
    def sound_speed(self) -> float:
        """c0 = sqrt(gamma k T0 / m) [m s^-1]."""
        return math.sqrt(self.gamma * BOLTZMANN * self.surface_temperature
                         / (self.molecular_mass * ATOMIC_MASS))

    @property
    def terminal_speed(self) -> float:
        return self.sound_speed * math.sqrt((self.gamma + 1.0) / (self.gamma - 1.0))

    def area_ratio(self, mach):
        """(z/Rc)^2 as a function of the Mach number (isentropic nozzle relation)."""
        g = self.gamma
        exponent = (g + 1.0) / (2.0 * (g - 1.0))
        return (1.0 / mach) * ((2.0 + (g - 1.0) * mach * mach) / (g + 1.0)) ** exponent

    def mach(self, x):
        """Supersonic root M >= 1 of (z/Rc)^2 = area_ratio(M), bracketed."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        if np.any(x < 1.0):
            raise PhysicsInputError(f"gas model {self.name}: z/Rc must be >= 1, got {x.min()!r}")
        mach = np.ones_like(x)
        for i, xi in enumerate(x):
            target = xi * xi
            if target == 1.0:
                continue
            upper = 2.0
            while self.area_ratio(upper) < target:
                upper *= 2.0
            mach[i] = brentq(lambda m: self.area_ratio(m) - target, 1.0, upper,
                                    xtol=1e-14, rtol=1e-14, maxiter=200)
        return mach

    def speed(self, x):
        mach = self.mach(x)
        g = self.gamma
        temperature = self.surface_temperature * (g + 1.0) / (2.0 + (g - 1.0) * mach ** 2)
        return mach * np.sqrt(g * BOLTZMANN * temperature
                              / (self.molecular_mass * ATOMIC_MASS))


@dataclass(frozen=True, eq=False)
class TabulatedGas(GasModel):
    """A user-supplied speed profile v_gas(x) (x = z/Rc), mass-conserving density."""

    x_table: tuple = ()
    speed_table: tuple = ()

    def __post_init__(self):
        super().__post_init__()
        x = np.asarray(self.x_table, dtype=float)
        v = np.asarray(self.speed_table, dtype=float)
        if x.ndim != 1 or x.size < 2 or x.shape != v.shape:
            raise PhysicsInputError(f"gas model {self.name}: x_table and speed_table must be "
                                    f"1-D of equal length >= 2")
        if x[0] > 1.0 or np.any(np.diff(x) <= 0.0):
            raise PhysicsInputError(f"gas model {self.name}: x_table must increase from <= 1")
        if np.any(~np.isfinite(v)) or np.any(v <= 0.0):
            raise PhysicsInputError(f"gas model {self.name}: speed_table must be positive, got "
                                    f"{v[~(np.isfinite(v) & (v > 0))][:3].tolist()!r}")

    def speed(self, x):
        return np.interp(x, np.asarray(self.x_table), np.asarray(self.speed_table))


GAS_MODEL_NAMES = ("M2002-050", "M2002-002", "J1995-100")


def check_gas_model(name: str, overrides: dict | None = None) -> str:
    """The one validator of a gas model choice: a known name, valid overridden constants.

    PhysicsInputError (a ValueError) naming the bad value; returns the name.
    """
    if name not in GAS_MODEL_NAMES:
        raise PhysicsInputError(f"unknown gas model {name!r} (choose from "
                                f"{', '.join(GAS_MODEL_NAMES)})")
    if overrides:
        try:
            gas_model(name, **overrides)
        except TypeError as exc:
            raise PhysicsInputError(f"gas model {name}: {exc}") from None
    return name


def gas_model(name: str, **overrides) -> GasModel:
    """The named model of the spec, with any constant overridden."""
    check_gas_model(name)
    if name == "M2002-050":
        return ConstantSpeedGas(name=name, **{"active_fraction": 0.5, **overrides})
    if name == "M2002-002":
        return ConstantSpeedGas(name=name, **{"active_fraction": 0.02, **overrides})
    if name == "J1995-100":
        return AdiabaticGas(name=name, **{"active_fraction": 1.0, **overrides})
    raise AssertionError(f"gas model {name!r} is listed in GAS_MODEL_NAMES but not built here")
