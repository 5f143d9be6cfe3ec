"""The comet: nucleus (radius, mass) and heliocentric orbit (q, a).

Physics spec sections 2 and 3. The nucleus is a sphere whose rotation and
orbital motion during a meteoroid's flight are neglected; the orbit only sets
the heliocentric distance at release.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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
                raise ValueError(f"comet {self.name}: {field} must be positive and finite, "
                                 f"got {value!r}")
        if self.perihelion_au >= self.semi_major_axis_au:
            raise ValueError(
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
