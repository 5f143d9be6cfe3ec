"""The comet: nucleus (radius, mass) and heliocentric orbit (q, a).

Physics spec sections 2 and 3. The nucleus is a sphere whose rotation and
orbital motion during a meteoroid's flight are neglected; the orbit only sets
the heliocentric distance at release.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import PhysicsInputError

GRAVITATIONAL_CONSTANT = 6.674e-11   # G [m^3 kg^-1 s^-2]


@dataclass(frozen=True)
class Comet:
    name: str = "2P/Encke"
    radius: float = 3950.0            # Rc [m]
    mass: float = 9.2e13              # Mc [kg]
    perihelion_au: float = 0.33       # q [AU]
    semi_major_axis_au: float = 2.2178  # a [AU]

    def __post_init__(self):
        for field, value in (("radius", self.radius), ("mass", self.mass),
                             ("perihelion_au", self.perihelion_au),
                             ("semi_major_axis_au", self.semi_major_axis_au)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise PhysicsInputError(f"comet {self.name}: {field} must be positive and finite, "
                                        f"got {value!r}")
        if self.perihelion_au >= self.semi_major_axis_au:
            raise PhysicsInputError(
                f"comet {self.name}: perihelion_au {self.perihelion_au!r} must be below "
                f"semi_major_axis_au {self.semi_major_axis_au!r} (bound elliptic orbit)")

    @property
    def eccentricity(self) -> float:
        return 1.0 - self.perihelion_au / self.semi_major_axis_au

    @property
    def mu(self) -> float:
        """G Mc [m^3 s^-2]."""
        return GRAVITATIONAL_CONSTANT * self.mass


ENCKE = Comet()

# The comets of the campaign configs (config/*.yaml), by preset name: the one
# list that campaign files (`comet: tempel_tuttle`) and the simulator node's
# `comet` parameter choose from.
COMET_PRESETS = {
    "encke": ENCKE,
    "encke_small_nucleus": Comet(name="2P/Encke (small nucleus)", radius=2400.0, mass=5.8e13,
                                 perihelion_au=0.33, semi_major_axis_au=2.2178),
    "tempel_tuttle": Comet(name="55P/Tempel-Tuttle", radius=1800.0, mass=1.2e13,
                           perihelion_au=0.976, semi_major_axis_au=10.33),
}
COMET_FIELDS = ("radius", "mass", "perihelion_au", "semi_major_axis_au")


def comet_from_spec(preset: str = "encke", name: str | None = None, **overrides) -> Comet:
    """The comet of preset `preset` (a key of COMET_PRESETS), with any of
    COMET_FIELDS overridden; PhysicsInputError naming a bad preset, field or value
    (a perihelion beyond the semi-major axis, a negative radius, ...)."""
    key = str(preset).strip().lower()
    if key not in COMET_PRESETS:
        raise PhysicsInputError(f"unknown comet preset {preset!r} (the presets: "
                                f"{', '.join(COMET_PRESETS)})")
    unknown = sorted(set(overrides) - set(COMET_FIELDS))
    if unknown:
        raise PhysicsInputError(f"comet {unknown[0]!r}: not a comet field (the fields: "
                                f"{', '.join(COMET_FIELDS)})")
    base = COMET_PRESETS[key]
    values = {field: getattr(base, field) for field in COMET_FIELDS}
    values.update(overrides)
    return Comet(name=base.name if name is None else str(name), **values)
