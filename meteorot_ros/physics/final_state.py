"""Final spin state of one meteoroid (physics spec section 7) as plain data.

`FinalState` is what crosses every boundary: the campaign's results table,
the ROS final-state message, the bag reader and the statistics all speak
it. Its fields are flat floats, ints and strings so that it maps one to one
onto a table row (`as_row` / `from_row`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from enum import Enum


class Outcome(str, Enum):
    """How a flight ended (physics spec section 6)."""

    EJECTED = "ejected"          # reached the outer boundary (25 Rc)
    FELL_BACK = "fell_back"      # z < Rc after lift-off
    NO_LIFTOFF = "no_liftoff"    # gravity beat the initial radial gas force
    STEP_LIMIT = "step_limit"    # configured maximum number of steps hit
    TIME_LIMIT = "time_limit"    # configured maximum flight time hit
    FAILED = "failed"            # the integrator could not continue (NaN, h underflow)


class RotationMode(str, Enum):
    """Rotation mode from the dynamic inertia Id = |L|^2 / (2E)."""

    LAM = "LAM"                  # long-axis mode, I1 < Id < I2
    SAM = "SAM"                  # short-axis mode, I2 < Id < I3
    PRINCIPAL_LONG = "principal_long"    # Id within tolerance of I1
    PRINCIPAL_SHORT = "principal_short"  # Id within tolerance of I3
    NONE = "none"                # no rotation (w = 0) or no flight


@dataclass(frozen=True)
class FinalState:
    """Every section-7 quantity plus bookkeeping, for one meteoroid.

    Vectors are stored as components (``_x``, ``_y``, ``_z``) so that a row
    of the results table is flat. Angles are in degrees, everything else SI.
    Quantities that do not exist for an outcome (for example the spin of a
    meteoroid that never lifted off) are NaN, never a made-up zero.
    """

    # bookkeeping
    meteoroid_id: int
    seed: int
    shape_set: str
    shape_name: str
    shape_hash: str
    size: float                   # D, equal-volume diameter [m]
    density: float                # rho_m [kg m^-3]
    mass: float                   # [kg]
    inertia_1: float              # principal moments I1 <= I2 <= I3 [kg m^2]
    inertia_2: float
    inertia_3: float
    gas_model: str
    interaction: str              # "specular" | "diffuse"
    shadowing: bool
    release_r_au: float           # heliocentric distance at release [AU]
    release_true_anomaly: float   # [deg]
    outcome: str                  # Outcome value
    steps: int
    wall_time: float              # [s] of CPU wall clock spent integrating

    # flight
    flight_time: float            # [s] simulation time from release
    final_z: float                # distance from the nucleus centre at the end [m]
    position_x: float             # comet frame [m]
    position_y: float
    position_z: float
    velocity_x: float             # comet frame [m s^-1]
    velocity_y: float
    velocity_z: float
    attitude_x: float             # unit quaternion body -> comet, ROS order
    attitude_y: float
    attitude_z: float
    attitude_w: float
    angular_velocity_x: float     # body frame [rad s^-1]
    angular_velocity_y: float
    angular_velocity_z: float

    # section 7 derived quantities
    ejection_velocity: float      # v_ej = |v| [m s^-1]
    spin_frequency: float         # f = |w| / 2 pi [Hz]
    angular_momentum_x: float     # L = R (I w), comet frame [kg m^2 s^-1]
    angular_momentum_y: float
    angular_momentum_z: float
    l_flow_angle: float           # angle(L, e) at the end [deg]
    rotational_energy: float      # E = w.Iw / 2 [J]
    dynamic_inertia: float        # Id = |L|^2 / (2E) [kg m^2]
    rotation_mode: str            # RotationMode value
    tumbling_angle: float         # mean angle(L, w) over torque-free motion [deg]
    energy_ratio: float           # E_rot / (m v^2 / 2)
    tensile_stress: float         # (pi^2/2) rho_m D^2 f^2 [Pa]

    # where on the sunlit hemisphere the flight starts (unit vector, comet
    # frame, Sun along +x). The flight itself -- every vector above -- is
    # integrated and recorded along +x (the release frame); the published
    # poses are that flight turned by `spin.release_rotation` of this
    # direction. The default, +x, is a flight released at the subsolar point
    # (`eject` alone; records made before the field existed).
    release_direction_x: float = 1.0
    release_direction_y: float = 0.0
    release_direction_z: float = 0.0

    @property
    def release_direction(self) -> tuple:
        return (self.release_direction_x, self.release_direction_y, self.release_direction_z)

    @property
    def ejected(self) -> bool:
        return self.outcome == Outcome.EJECTED.value

    def as_row(self) -> dict:
        """The flat record (field name -> value), e.g. for a results table."""
        return dataclasses.asdict(self)

    @classmethod
    def from_row(cls, row) -> "FinalState":
        """Inverse of `as_row`; accepts any mapping with the field names (a field
        with a default may be missing: a record made before it existed)."""
        values = {}
        for field in dataclasses.fields(cls):
            if field.default is not dataclasses.MISSING and field.name not in row:
                continue
            value = row[field.name]
            if field.type in ("int",):
                value = int(value)
            elif field.type in ("float",):
                value = float(value)
            elif field.type in ("bool",):
                value = bool(value)
            else:
                value = str(value)
            values[field.name] = value
        return cls(**values)

    @classmethod
    def field_names(cls) -> list[str]:
        return [field.name for field in dataclasses.fields(cls)]


def angle_between_deg(a, b) -> float:
    """Angle between two 3-vectors in degrees (NaN if either is zero)."""
    na = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    nb = math.sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2])
    if na == 0.0 or nb == 0.0:
        return math.nan
    c = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) / (na * nb)
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))
