"""What a comparison of two runs finds, as plain data (ROS-free).

The tolerances (`Tolerance`, `Tolerances`), one run's data (`RunData`) and
each kind of difference: a final-state field (`FieldDifference`), a
meteoroid (`MeteoroidDiff`), a trajectory (`QuantityDiff`,
`TrajectoryDiff`), a population statistic (`StatisticDiff`), a KS test
(`KSResult`), a topic (`TopicDiff`). `compare` fills them in, `report`
writes them out.

May import: the standard library, numpy, `meteorot_ros.physics`.
"""

from __future__ import annotations

import dataclasses
import math
import struct
from dataclasses import dataclass

import numpy as np

from meteorot_ros.physics.final_state import FinalState

#: final-state fields that are not compared, and why
EXCLUDED_FIELDS = {"wall_time": "CPU wall clock spent integrating: not reproducible"}

#: trajectory quantity -> (columns of the sample array)
TRAJECTORY_QUANTITIES = {
    "position": slice(0, 3), "orientation": slice(3, 7),
    "linear_velocity": slice(7, 10), "angular_velocity": slice(10, 13),
    "force": slice(13, 16), "torque": slice(16, 19),
}
TRAJECTORY_COLUMNS = 19
#: trajectory quantities by the message part they come from
TRAJECTORY_GROUPS = {"pose": ("position", "orientation"),
                     "twist": ("linear_velocity", "angular_velocity"),
                     "wrench": ("force", "torque")}

KS_QUANTITIES = {"f": "spin_frequency", "v_ej": "ejection_velocity",
                 "tumbling_angle": "tumbling_angle"}


# --- tolerances --------------------------------------------------------------------

@dataclass(frozen=True)
class Tolerance:
    """|candidate - reference| <= atol + rtol |reference|; (0, 0) is bit for bit."""

    atol: float = 0.0
    rtol: float = 0.0

    def __post_init__(self):
        for name in ("atol", "rtol"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"tolerance {name} must be a finite number >= 0, got {value!r}")

    @property
    def exact(self) -> bool:
        return self.atol == 0.0 and self.rtol == 0.0

    def within(self, reference: float, candidate: float) -> bool:
        if self.exact:
            return _same_bits(reference, candidate)
        if math.isnan(reference) or math.isnan(candidate):
            return math.isnan(reference) and math.isnan(candidate)
        if math.isinf(reference) or math.isinf(candidate):
            return reference == candidate
        return abs(candidate - reference) <= self.atol + self.rtol * abs(reference)

    def as_dict(self) -> dict:
        return {"atol": self.atol, "rtol": self.rtol}


@dataclass(frozen=True)
class Tolerances:
    """A default tolerance and per-name overrides (a FinalState field, a
    trajectory quantity of TRAJECTORY_QUANTITIES, or a group pose/twist/wrench)."""

    default: Tolerance = Tolerance()
    overrides: tuple = ()            # ((name, Tolerance), ...)

    def __post_init__(self):
        known = set(FinalState.field_names()) | set(TRAJECTORY_QUANTITIES) | set(TRAJECTORY_GROUPS)
        for name, _ in self.overrides:
            if name not in known:
                raise ValueError(f"tolerance for {name!r}: not a final-state field nor one of "
                                 f"{', '.join(sorted(TRAJECTORY_GROUPS))}, "
                                 f"{', '.join(TRAJECTORY_QUANTITIES)}")

    def of(self, name: str) -> Tolerance:
        table = dict(self.overrides)
        if name in table:
            return table[name]
        for group, members in TRAJECTORY_GROUPS.items():
            if name in members and group in table:
                return table[group]
        return self.default

    @property
    def exact(self) -> bool:
        return self.default.exact and all(t.exact for _, t in self.overrides)

    def as_dict(self) -> dict:
        return {"default": self.default.as_dict(),
                **{name: t.as_dict() for name, t in self.overrides}}


def _same_bits(a, b) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        a, b = float(a), float(b)
        if math.isnan(a) and math.isnan(b):
            return True
        return struct.pack("<d", a) == struct.pack("<d", b)
    return a == b


# --- the data compared --------------------------------------------------------------

@dataclass
class RunData:
    """One side of a comparison, as `sources.load_run` reads it."""

    path: str
    kind: str                                     # "bag" | "campaign"
    final_states: dict                            # meteoroid id -> FinalState
    trajectories: dict | None = None              # id -> (stamps ns int64 [n], samples [n, 19])
    topics: dict | None = None                    # topic -> (msgtype, count); None: not a bag
    payloads: dict | None = None                  # topic -> [(log_time_ns, bytes)] when loaded
    n_bootstrap: int = 1000


# --- results ---------------------------------------------------------------------------

@dataclass(frozen=True)
class FieldDifference:
    name: str
    reference: object
    candidate: object

    @property
    def abs_diff(self) -> float:
        try:
            return abs(float(self.candidate) - float(self.reference))
        except (TypeError, ValueError):
            return math.nan

    @property
    def rel_diff(self) -> float:
        try:
            ref = float(self.reference)
            return self.abs_diff / abs(ref) if ref != 0 else math.inf
        except (TypeError, ValueError):
            return math.nan

    def as_dict(self) -> dict:
        return {"field": self.name, "reference": _jsonable(self.reference),
                "candidate": _jsonable(self.candidate),
                "abs_diff": _jsonable(self.abs_diff), "rel_diff": _jsonable(self.rel_diff)}


@dataclass(frozen=True)
class MeteoroidDiff:
    meteoroid_id: int
    differences: tuple                           # FieldDifference, beyond tolerance

    @property
    def agree(self) -> bool:
        return not self.differences

    @property
    def worst_rel(self) -> float:
        values = [d.rel_diff for d in self.differences if not math.isnan(d.rel_diff)]
        return max(values) if values else (math.inf if self.differences else 0.0)

    def as_dict(self) -> dict:
        return {"id": self.meteoroid_id, "agree": self.agree,
                "differences": [d.as_dict() for d in self.differences]}


@dataclass(frozen=True)
class QuantityDiff:
    max_abs: float                               # largest component difference
    rms: float                                   # RMS over samples of |difference| (norm)

    def as_dict(self) -> dict:
        return {"max_abs": _jsonable(self.max_abs), "rms": _jsonable(self.rms)}


@dataclass(frozen=True)
class TrajectoryDiff:
    meteoroid_id: int
    n_reference: int
    n_candidate: int
    n_matched: int
    quantities: dict                             # name -> QuantityDiff (matched samples)
    first_divergence_ns: int | None              # first stamp beyond tolerance / unmatched
    first_divergence_what: str = ""

    @property
    def agree(self) -> bool:
        return self.first_divergence_ns is None

    def as_dict(self) -> dict:
        return {"id": self.meteoroid_id, "agree": self.agree,
                "samples": {"reference": self.n_reference, "candidate": self.n_candidate,
                            "matched": self.n_matched},
                "quantities": {k: q.as_dict() for k, q in self.quantities.items()},
                "first_divergence_stamp_ns": self.first_divergence_ns,
                "first_divergence_stamp_s": (None if self.first_divergence_ns is None
                                             else self.first_divergence_ns * 1e-9),
                "first_divergence": self.first_divergence_what}


@dataclass(frozen=True)
class StatisticDiff:
    configuration: str
    name: str
    reference: float
    reference_err: float
    candidate: float
    candidate_err: float

    @property
    def z(self) -> float:
        """|difference| in combined bootstrap errors (nan without errors)."""
        a, b = self.reference, self.candidate
        if math.isnan(a) and math.isnan(b):
            return 0.0
        sigma = math.hypot(self.reference_err, self.candidate_err)
        if not math.isfinite(sigma):
            return math.nan
        if sigma == 0.0:
            return 0.0 if a == b else math.inf
        return abs(b - a) / sigma

    def as_dict(self) -> dict:
        return {"configuration": self.configuration, "statistic": self.name,
                "reference": _jsonable(self.reference),
                "reference_err": _jsonable(self.reference_err),
                "candidate": _jsonable(self.candidate),
                "candidate_err": _jsonable(self.candidate_err), "z": _jsonable(self.z)}


@dataclass(frozen=True)
class KSResult:
    quantity: str
    n_reference: int
    n_candidate: int
    statistic: float
    p_value: float

    def as_dict(self) -> dict:
        return {"quantity": self.quantity, "n_reference": self.n_reference,
                "n_candidate": self.n_candidate, "statistic": _jsonable(self.statistic),
                "p_value": _jsonable(self.p_value)}


@dataclass(frozen=True)
class TopicDiff:
    topic: str
    reference_count: int
    candidate_count: int
    payloads_compared: bool = False
    payloads_differing: int = 0                  # positions whose bytes differ
    first_differing_index: int | None = None

    @property
    def agree(self) -> bool:
        return (self.reference_count == self.candidate_count
                and (not self.payloads_compared or self.payloads_differing == 0))

    def as_dict(self) -> dict:
        return dataclasses.asdict(self) | {"agree": self.agree}

def _jsonable(value):
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return value
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        return _jsonable(float(value))
    return value
