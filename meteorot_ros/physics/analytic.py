"""The closed-form quick estimator (physics spec section 8).

For a sphere of mass m and size D in a radial gas force F_gas = A / z^2
against the nucleus's gravity, starting at rest on the surface (z = Rc):

    v(z) = sqrt( 2 (A/m - G Mc) (1/Rc - 1/z) )

and with a torque xi D F_gas about a fixed principal axis and a moment of
inertia m D^2 / 10, the spin frequency grows in proportion to the speed:

    f = 5 xi v / (pi D) * (1 - G Mc m / A)^-1

Conversely a population defines xi = (pi / 5) D median(f) / median(v_ej).
"""

from __future__ import annotations

import math

from .comet import Comet
from .drag import check_interaction
from .errors import PhysicsInputError
from .gas import GasModel

# force on a sphere per rho u^2 pi R^2 (physics spec section 5)
SPHERE_DRAG_FACTOR = {"specular": 1.0, "diffuse": 13.0 / 9.0}


def _positive(name: str, value) -> float:
    if not (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value) and value > 0.0):
        raise PhysicsInputError(f"{name} must be positive and finite, got {value!r}")
    return float(value)


def sphere_mass(size: float, density: float) -> float:
    return density * math.pi * size ** 3 / 6.0


def gas_force_constant(size: float, comet: Comet, gas_model: GasModel, r_au: float,
                       interaction: str = "diffuse") -> float:
    """A in F_gas = A / z^2 for a sphere at rest in a constant-speed outflow.

    A = k Phi(r) v_gas pi R^2 Rc^2 with k = 1 (specular) or 13/9 (diffuse);
    exact for M2002-type models when the meteoroid's speed is negligible
    against v_gas (u = v_gas), and with v_gas taken at the surface otherwise.
    """
    check_interaction(interaction)
    _positive("size", size)
    gas_model.check_release_distance(r_au)
    rho_surface, v_surface = gas_model.state(comet.radius, r_au, comet)
    radius = size / 2.0
    return (SPHERE_DRAG_FACTOR[interaction] * rho_surface * v_surface ** 2
            * math.pi * radius ** 2 * comet.radius ** 2)


def ejection_speed(force_constant: float, mass: float, comet: Comet, z: float) -> float:
    """v(z) of a sphere released at rest on the surface; NaN if it cannot lift off."""
    _positive("force constant A", force_constant)
    _positive("mass", mass)
    excess = force_constant / mass - comet.mu
    if excess <= 0.0:
        return math.nan
    return math.sqrt(2.0 * excess * (1.0 / comet.radius - 1.0 / z))


def gravity_factor(force_constant: float, mass: float, comet: Comet) -> float:
    """(1 - G Mc m / A)^-1."""
    return 1.0 / (1.0 - comet.mu * mass / force_constant)


def spin_frequency(xi: float, speed: float, size: float, factor: float = 1.0) -> float:
    """f = 5 xi v / (pi D) * factor, with factor = (1 - G Mc m / A)^-1."""
    return 5.0 * xi * speed / (math.pi * size) * factor


def gravity_factor_from_speed(speed: float, comet: Comet, z: float) -> float:
    """(1 - G Mc m / A)^-1 inferred from the speed reached at z (v(z) inverted)."""
    _positive("speed", speed)
    excess = speed ** 2 / (2.0 * (1.0 / comet.radius - 1.0 / z))      # A/m - G Mc
    return (excess + comet.mu) / excess


def asymmetry_from_medians(size: float, median_frequency: float, median_speed: float) -> float:
    """xi = (pi / 5) D median(f) / median(v_ej), the population's effective asymmetry."""
    return math.pi / 5.0 * size * median_frequency / median_speed
