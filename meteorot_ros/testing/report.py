"""The report of a comparison: verdict, human text and JSON (ROS-free).

`DiffReport` gathers what `compare.compare_runs` found; `agree` is the
verdict, `format_text()` the short human report (what matched, what did
not, the worst cases) and `as_dict()` the same as JSON.

May import: the standard library, numpy, `differences`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field



from meteorot_ros.testing.differences import (EXCLUDED_FIELDS, TRAJECTORY_QUANTITIES,
                                              Tolerances, QuantityDiff)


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



# --- the comparison ------------------------------------------------------------------------
