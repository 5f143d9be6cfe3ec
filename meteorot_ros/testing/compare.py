"""The comparison of two recorded runs, on plain data (ROS-free).

Input: two `RunData` (final states by meteoroid id, trajectory samples by
meteoroid id and stamp, topic counts, optionally the raw payloads per
topic), built by `sources.load_run` from a bag or a campaign results folder.
Output: one `DiffReport`, whose `agree` is the verdict and whose
`format_text()` / `as_dict()` are the human and the JSON report.

What is compared:

- per meteoroid (matched by `meteoroid_id`): every `FinalState` field except
  `wall_time` (CPU wall clock, never reproducible), bit for bit by default,
  or within |a - b| <= atol + rtol |reference| (`Tolerance`);
- trajectories: odometry and wrench samples matched by (meteoroid, stamp):
  max and RMS of the difference of position, orientation, linear and angular
  velocity, force and torque per meteoroid, and the first stamp at which any
  component leaves the tolerance (or a sample exists on one side only);
- the population: every summary statistic of `population.statistics` with
  its bootstrap error on both sides, the difference in units of the combined
  error, and a two-sample Kolmogorov-Smirnov test on f, v_ej and the
  tumbling angle of the ejected meteoroids;
- topic message counts (bags only), and with `payloads=True` every message
  of every shared topic byte for byte (the summary topic aside).

Verdict: in the default (identity) mode the runs agree when the same
meteoroids are there, every field and every trajectory sample is within the
tolerance and the per-topic counts are equal; with `population=True` they
agree when every statistic is within `z_max` combined errors and no KS test
rejects at `alpha` (the per-meteoroid comparison is then only reported).

May import: the standard library, numpy, scipy, `meteorot_ros.physics`
(FinalState) and `meteorot_ros.population.statistics`. Never rclpy, never a
ROS message package, never the cli.
"""

from __future__ import annotations

import dataclasses
import math
import struct
from dataclasses import dataclass, field

import numpy as np

from meteorot_ros.physics.final_state import FinalState

__all__ = [
    "EXCLUDED_FIELDS", "TRAJECTORY_QUANTITIES", "Tolerance", "Tolerances", "RunData",
    "FieldDifference", "MeteoroidDiff", "QuantityDiff", "TrajectoryDiff", "StatisticDiff",
    "KSResult", "TopicDiff", "DiffReport", "compare_runs",
]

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


@dataclass
class DiffReport:
    reference: str
    candidate: str
    mode: str                                    # "identity" | "population"
    tolerances: Tolerances
    only_reference: tuple = ()                   # meteoroid ids
    only_candidate: tuple = ()
    meteoroids: list = field(default_factory=list)       # MeteoroidDiff, matched ids
    trajectories: list | None = None                     # TrajectoryDiff; None: not compared
    topics: list | None = None                           # TopicDiff; None: not bags
    statistics: list = field(default_factory=list)       # StatisticDiff
    only_configurations: tuple = ()                      # labels on one side only
    ks: list = field(default_factory=list)               # KSResult
    z_max: float = 3.0
    alpha: float = 0.01
    notes: list = field(default_factory=list)

    # -- verdicts of the parts
    @property
    def meteoroids_agree(self) -> bool:
        return (not self.only_reference and not self.only_candidate
                and all(m.agree for m in self.meteoroids))

    @property
    def trajectories_agree(self) -> bool:
        return self.trajectories is None or all(t.agree for t in self.trajectories)

    @property
    def topics_agree(self) -> bool:
        return self.topics is None or all(t.agree for t in self.topics)

    @property
    def population_agrees(self) -> bool:
        stats_ok = all(not (s.z > self.z_max) for s in self.statistics)
        ks_ok = all(not (k.p_value < self.alpha) for k in self.ks)
        return stats_ok and ks_ok and not self.only_configurations

    @property
    def agree(self) -> bool:
        if self.mode == "population":
            return self.population_agrees
        return self.meteoroids_agree and self.trajectories_agree and self.topics_agree

    # -- reports
    def as_dict(self) -> dict:
        return {
            "reference": self.reference, "candidate": self.candidate, "mode": self.mode,
            "agree": self.agree, "tolerances": self.tolerances.as_dict(),
            "excluded_fields": dict(EXCLUDED_FIELDS),
            "meteoroids": {"agree": self.meteoroids_agree,
                           "matched": len(self.meteoroids),
                           "differing": [m.as_dict() for m in self.meteoroids if not m.agree],
                           "only_reference": list(self.only_reference),
                           "only_candidate": list(self.only_candidate)},
            "trajectories": (None if self.trajectories is None else
                             {"agree": self.trajectories_agree,
                              "per_meteoroid": [t.as_dict() for t in self.trajectories]}),
            "topics": (None if self.topics is None else
                       {"agree": self.topics_agree, "per_topic": [t.as_dict() for t in self.topics]}),
            "population": {"agree": self.population_agrees, "z_max": self.z_max,
                           "alpha": self.alpha,
                           "only_configurations": list(self.only_configurations),
                           "statistics": [s.as_dict() for s in self.statistics],
                           "ks": [k.as_dict() for k in self.ks]},
            "notes": list(self.notes),
        }

    def format_text(self, worst: int = 5) -> str:
        lines = [f"bag-diff {self.reference} -> {self.candidate} ({self.mode} mode, "
                 f"tolerance {_tol_text(self.tolerances)})"]
        # meteoroids
        n = len(self.meteoroids)
        bad = sorted((m for m in self.meteoroids if not m.agree), key=lambda m: -m.worst_rel)
        judged = self.mode != "population"
        state = _state(self.meteoroids_agree, judged)
        lines.append(f"final states: {state}: {n - len(bad)} of {n} matched meteoroids identical"
                     f"{'' if self.tolerances.exact else ' within tolerance'}"
                     f" ({', '.join(EXCLUDED_FIELDS)} excluded: not reproducible)")
        if self.only_reference:
            lines.append(f"  only in the reference: {len(self.only_reference)} meteoroid(s) "
                         f"{_ids(self.only_reference)}")
        if self.only_candidate:
            lines.append(f"  only in the candidate: {len(self.only_candidate)} meteoroid(s) "
                         f"{_ids(self.only_candidate)}")
        for m in bad[:worst]:
            names = [d.name for d in m.differences]
            top = max(m.differences, key=lambda d: (d.rel_diff if not math.isnan(d.rel_diff)
                                                    else -1.0))
            lines.append(f"  meteoroid {m.meteoroid_id}: {len(names)} field(s) differ "
                         f"({', '.join(names[:6])}{', ...' if len(names) > 6 else ''}); "
                         f"e.g. {top.name} {_v(top.reference)} -> {_v(top.candidate)}")
        if len(bad) > worst:
            lines.append(f"  ... and {len(bad) - worst} more meteoroid(s)")
        # trajectories
        if self.trajectories is None:
            lines.append("trajectories: not compared (" + ("a campaign folder has none"
                                                           if self.notes else "none") + ")")
        else:
            tbad = [t for t in self.trajectories if not t.agree]
            state = _state(self.trajectories_agree, judged)
            samples = sum(t.n_matched for t in self.trajectories)
            lines.append(f"trajectories: {state}: {len(self.trajectories) - len(tbad)} of "
                         f"{len(self.trajectories)} meteoroids, {samples} samples matched by stamp")
            worst_q = _worst_quantities(self.trajectories)
            if worst_q:
                lines.append("  largest differences: " + ", ".join(
                    f"{q} {v.max_abs:.3g} (rms {v.rms:.3g})" for q, v in worst_q.items()))
            for t in sorted(tbad, key=lambda t: t.first_divergence_ns)[:worst]:
                lines.append(f"  meteoroid {t.meteoroid_id}: first diverges at stamp "
                             f"{t.first_divergence_ns * 1e-9:.9f} s "
                             f"({t.first_divergence_ns} ns): {t.first_divergence_what}")
        # topics
        if self.topics is not None:
            tbad = [t for t in self.topics if not t.agree]
            payloads = any(t.payloads_compared for t in self.topics)
            lines.append(f"topics: {_state(not tbad, judged)}: "
                         f"{len(self.topics) - len(tbad)} of {len(self.topics)} with equal counts"
                         f"{' and byte-identical payloads' if payloads else ''}")
            for t in tbad:
                extra = (f", {t.payloads_differing} payload(s) differ, first at message "
                         f"{t.first_differing_index}" if t.payloads_differing else "")
                lines.append(f"  {t.topic}: {t.reference_count} -> {t.candidate_count}{extra}")
        # population
        state = _state(self.population_agrees, not judged)
        zs = [s for s in self.statistics if not math.isnan(s.z)]
        lines.append(f"population: {state} ({len(self.statistics)} statistics, max "
                     f"{max((s.z for s in zs), default=0.0):.2g} sigma, limit {self.z_max:g}; "
                     f"KS at alpha {self.alpha:g})")
        if self.only_configurations:
            lines.append(f"  configurations on one side only: {', '.join(self.only_configurations)}")
        for s in sorted(zs, key=lambda s: -s.z)[:3]:
            if s.z == 0.0:
                break
            lines.append(f"  {s.name}: {s.reference:.4g} +- {s.reference_err:.2g} -> "
                         f"{s.candidate:.4g} +- {s.candidate_err:.2g} ({s.z:.2g} sigma)")
        if self.ks:
            lines.append("  KS: " + ", ".join(
                f"{k.quantity} D={k.statistic:.3g} p={k.p_value:.3g}" for k in self.ks))
        for note in self.notes:
            lines.append(f"note: {note}")
        lines.append(f"verdict: {'AGREE' if self.agree else 'DIFFER'}")
        return "\n".join(lines)


def _state(agree: bool, judged: bool) -> str:
    if agree:
        return "agree"
    return "DIFFER" if judged else "differ (reported, not judged in this mode)"


def _tol_text(t: Tolerances) -> str:
    if t.exact:
        return "bit for bit"
    parts = [f"atol {t.default.atol:g} rtol {t.default.rtol:g}"]
    parts += [f"{n}: atol {v.atol:g} rtol {v.rtol:g}" for n, v in t.overrides]
    return "; ".join(parts)


def _ids(ids) -> str:
    ids = list(ids)
    return "[" + ", ".join(map(str, ids[:8])) + (", ...]" if len(ids) > 8 else "]")


def _v(value) -> str:
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) and abs(value) < 1e6 else f"{value:.6g}"
    return repr(value)


def _worst_quantities(trajectories) -> dict:
    out = {}
    for name in TRAJECTORY_QUANTITIES:
        values = [t.quantities[name] for t in trajectories if name in t.quantities]
        if values:
            out[name] = QuantityDiff(max(v.max_abs for v in values),
                                     max(v.rms for v in values))
    return {k: v for k, v in out.items() if v.max_abs > 0} if any(
        v.max_abs > 0 for v in out.values()) else {}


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


# --- the comparison ------------------------------------------------------------------------

def compare_final_states(reference: dict, candidate: dict, tolerances: Tolerances):
    """(only-reference ids, only-candidate ids, [MeteoroidDiff] of the common ids)."""
    names = [n for n in FinalState.field_names() if n not in EXCLUDED_FIELDS]
    common = sorted(set(reference) & set(candidate))
    out = []
    for mid in common:
        a, b = reference[mid], candidate[mid]
        diffs = []
        for name in names:
            va, vb = getattr(a, name), getattr(b, name)
            if isinstance(va, float) or isinstance(vb, float):
                ok = tolerances.of(name).within(float(va), float(vb))
            else:
                ok = va == vb
            if not ok:
                diffs.append(FieldDifference(name, va, vb))
        out.append(MeteoroidDiff(mid, tuple(diffs)))
    return (tuple(sorted(set(reference) - set(candidate))),
            tuple(sorted(set(candidate) - set(reference))), out)


def compare_trajectory(mid: int, reference, candidate, tolerances: Tolerances) -> TrajectoryDiff:
    """One meteoroid's samples, matched by stamp."""
    ts_a, xa = reference if reference is not None else (np.zeros(0, np.int64),
                                                        np.zeros((0, TRAJECTORY_COLUMNS)))
    ts_b, xb = candidate if candidate is not None else (np.zeros(0, np.int64),
                                                        np.zeros((0, TRAJECTORY_COLUMNS)))
    common, ia, ib = np.intersect1d(ts_a, ts_b, assume_unique=False, return_indices=True)
    da, db = xa[ia], xb[ib]
    quantities = {}
    first, what = None, ""
    for name, cols in TRAJECTORY_QUANTITIES.items():
        a, b = da[:, cols], db[:, cols]
        diff = np.abs(b - a)
        both_nan = np.isnan(a) & np.isnan(b)
        diff = np.where(both_nan, 0.0, diff)
        if len(common):
            norms = np.sqrt(np.sum(diff ** 2, axis=1))
            quantities[name] = QuantityDiff(float(np.max(diff)), float(np.sqrt(np.mean(norms ** 2))))
        tol = tolerances.of(name)
        if tol.exact:
            bad = ~((a.view(np.uint64) == b.view(np.uint64)) | both_nan)
        else:
            bad = ~((diff <= tol.atol + tol.rtol * np.abs(a)) | both_nan)
        rows = np.flatnonzero(bad.any(axis=1))
        if len(rows):
            stamp = int(common[rows[0]])
            if first is None or stamp < first:
                r = rows[0]
                c = int(np.flatnonzero(bad[r])[0])
                first = stamp
                what = (f"{name}[{c}] {_v(float(a[r, c]))} -> {_v(float(b[r, c]))}")
    only_a = np.setdiff1d(ts_a, ts_b)
    only_b = np.setdiff1d(ts_b, ts_a)
    for side, stamps in (("reference", only_a), ("candidate", only_b)):
        if len(stamps) and (first is None or int(stamps[0]) < first):
            first = int(stamps[0])
            what = f"a sample at this stamp only in the {side}"
    return TrajectoryDiff(mid, len(ts_a), len(ts_b), len(common), quantities, first, what)


def summaries_of(states, n_bootstrap: int, seed: int = 0) -> dict:
    """{configuration label: ConfigurationSummary.as_dict()} of final states."""
    from meteorot_ros.population import statistics
    states = sorted(states, key=lambda s: (s.meteoroid_id, s.seed))
    if not states:
        return {}
    out = {}
    for summary in statistics.summarize_all(states, n_bootstrap=n_bootstrap, seed=seed):
        label = f"{summary.gas_model}/{summary.interaction}/{summary.size:g}"
        out[label] = summary.as_dict()
    return out


def compare_statistics(ref: dict, cand: dict):
    out = []
    for label in sorted(set(ref) & set(cand)):
        a, b = ref[label], cand[label]
        for name in a:
            if name.endswith("_err") or f"{name}_err" not in a or name not in b:
                continue
            out.append(StatisticDiff(label, name, float(a[name]), float(a[f"{name}_err"]),
                                     float(b[name]), float(b.get(f"{name}_err", math.nan))))
    return out, tuple(sorted(set(ref) ^ set(cand)))


def ks_tests(reference_states, candidate_states):
    from scipy import stats
    out = []
    for quantity, name in KS_QUANTITIES.items():
        a = np.array([getattr(s, name) for s in reference_states if s.ejected], float)
        b = np.array([getattr(s, name) for s in candidate_states if s.ejected], float)
        a, b = a[np.isfinite(a)], b[np.isfinite(b)]
        if len(a) == 0 or len(b) == 0:
            out.append(KSResult(quantity, len(a), len(b), math.nan, math.nan))
            continue
        result = stats.ks_2samp(a, b)
        out.append(KSResult(quantity, len(a), len(b), float(result.statistic),
                            float(result.pvalue)))
    return out


def compare_topics(reference: RunData, candidate: RunData, skip=("/meteorot/summary",)):
    if reference.topics is None or candidate.topics is None:
        return None
    out = []
    for topic in sorted(set(reference.topics) & set(candidate.topics)):
        if topic in skip:
            continue
        pa = None if reference.payloads is None else reference.payloads.get(topic)
        pb = None if candidate.payloads is None else candidate.payloads.get(topic)
        if pa is not None and pb is not None:
            differing = [i for i, (x, y) in enumerate(zip(pa, pb)) if x != y]
            n_diff = len(differing) + abs(len(pa) - len(pb))
            first = differing[0] if differing else (min(len(pa), len(pb))
                                                    if len(pa) != len(pb) else None)
            out.append(TopicDiff(topic, reference.topics[topic][1], candidate.topics[topic][1],
                                 True, n_diff, first))
        else:
            out.append(TopicDiff(topic, reference.topics[topic][1], candidate.topics[topic][1]))
    return out


def compare_runs(reference: RunData, candidate: RunData, *,
                 tolerances: Tolerances | None = None, population: bool = False,
                 z_max: float = 3.0, alpha: float = 0.01, n_bootstrap: int | None = None,
                 bootstrap_seed: int = 0) -> DiffReport:
    """The full comparison of two runs (see the module docstring)."""
    tolerances = tolerances or Tolerances()
    if not (z_max > 0):
        raise ValueError(f"z_max must be positive, got {z_max}")
    if not (0 < alpha < 1):
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    report = DiffReport(reference.path, candidate.path, "population" if population else "identity",
                        tolerances, z_max=z_max, alpha=alpha)
    (report.only_reference, report.only_candidate,
     report.meteoroids) = compare_final_states(reference.final_states, candidate.final_states,
                                               tolerances)
    if reference.trajectories is not None and candidate.trajectories is not None:
        ids = sorted(set(reference.trajectories) | set(candidate.trajectories))
        report.trajectories = [compare_trajectory(mid, reference.trajectories.get(mid),
                                                  candidate.trajectories.get(mid), tolerances)
                               for mid in ids]
    else:
        side = reference if reference.trajectories is None else candidate
        report.notes.append(f"{side.path} is a {side.kind} folder: no trajectories compared")
    report.topics = compare_topics(reference, candidate)
    n = n_bootstrap or max(reference.n_bootstrap, candidate.n_bootstrap)
    ref_states = list(reference.final_states.values())
    cand_states = list(candidate.final_states.values())
    report.statistics, report.only_configurations = compare_statistics(
        summaries_of(ref_states, n, bootstrap_seed), summaries_of(cand_states, n, bootstrap_seed))
    report.ks = ks_tests(ref_states, cand_states)
    if population and min(len(ref_states), len(cand_states)) < 20:
        report.notes.append("fewer than 20 meteoroids on a side: the population tests have "
                            "little power")
    return report
