"""Releases from a comet's heliocentric state given by a host, not drawn on its orbit.

A host that flies its own comet (a spacecraft simulation) knows where the
comet is: its position and velocity in a heliocentric inertial frame (the Sun
at the origin, metres and m/s). A release then takes its heliocentric
distance from that state instead of the orbit draw, and its direction on the
hemisphere lit from the Sun's direction in that frame: the flight's
comet-frame axes stay parallel to the host's frame, and the draw's
direction (Sun along +x, `meteoroid.sunlit_direction`) is turned from +x onto
the Sun's direction. Every other draw (shape, attitude, the seed) is the
meteoroid's own, as on the orbit.

The true anomaly recorded with the release is the osculating one of the
state (a Kepler ellipse about the Sun); the gas models depend on the
distance alone. ROS-free.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from meteorot_ros.physics.spin import release_rotation, rotate
from meteorot_ros.population.orbit import AU, GM_SUN

__all__ = ["HeliocentricState"]


@dataclass(frozen=True)
class HeliocentricState:
    """The comet centre's heliocentric position [m] and velocity [m s^-1]."""

    position: tuple
    velocity: tuple

    def __post_init__(self):
        for name in ("position", "velocity"):
            value = tuple(float(v) for v in getattr(self, name))
            if len(value) != 3 or not all(math.isfinite(v) for v in value):
                raise ValueError(f"comet state {name} {getattr(self, name)!r}: three finite "
                                 f"numbers required")
            object.__setattr__(self, name, value)
        if not math.hypot(*self.position) > 0.0:
            raise ValueError("comet state position (0, 0, 0): the comet cannot sit in the Sun")

    @property
    def r_au(self) -> float:
        """Heliocentric distance [AU]."""
        return math.hypot(*self.position) / AU

    @property
    def sun_direction(self) -> tuple:
        """Unit vector from the comet towards the Sun, in the host's frame."""
        r = math.hypot(*self.position)
        return tuple(-p / r for p in self.position)

    def true_anomaly_deg(self) -> float:
        """The osculating true anomaly [deg] (0 at perihelion, negative inbound;
        0 for a circular state, where it is undefined; 0 or 180 for radial motion)."""
        r, v = np.array(self.position), np.array(self.velocity)
        rn = float(np.linalg.norm(r))
        e_vec = ((v @ v - GM_SUN / rn) * r - (r @ v) * v) / GM_SUN
        e = float(np.linalg.norm(e_vec))
        if e < 1e-12:
            return 0.0
        h = np.cross(r, v)
        hn = float(np.linalg.norm(h))
        if hn == 0.0:                   # radial motion: at or opposite the periapsis direction
            return 0.0 if float(e_vec @ r) >= 0.0 else 180.0
        # the angle from the eccentricity vector to r, signed about h
        return math.degrees(math.atan2(float(np.cross(e_vec, r) @ h) / hn, float(e_vec @ r)))

    def release_direction(self, drawn) -> tuple:
        """A drawn release direction (Sun along +x) in the host's frame: turned
        from +x onto the Sun's direction (by the shortest arc; half a turn about
        z where the Sun lies along -x)."""
        sun = self.sun_direction
        if sun[0] < -1.0 + 1e-12:
            q = (0.0, 0.0, 1.0, 0.0)
        else:
            q = release_rotation(sun)
        return tuple(float(c) for c in rotate(q, drawn))
