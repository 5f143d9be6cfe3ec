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
(FinalState), `meteorot_ros.population.statistics` and this package's
`differences` and `report`. Never rclpy, never a
ROS message package, never the cli.
"""

from __future__ import annotations

import math

import numpy as np

from meteorot_ros.physics.final_state import FinalState

from meteorot_ros.testing.differences import (EXCLUDED_FIELDS, TRAJECTORY_QUANTITIES,
                                              TRAJECTORY_COLUMNS, KS_QUANTITIES, Tolerance,
                                              Tolerances, RunData, FieldDifference,
                                              MeteoroidDiff, QuantityDiff, TrajectoryDiff,
                                              StatisticDiff, KSResult, TopicDiff)
from meteorot_ros.testing.report import DiffReport, _v

__all__ = [
    "EXCLUDED_FIELDS", "TRAJECTORY_QUANTITIES", "Tolerance", "Tolerances", "RunData",
    "FieldDifference", "MeteoroidDiff", "QuantityDiff", "TrajectoryDiff", "StatisticDiff",
    "KSResult", "TopicDiff", "DiffReport", "compare_runs",
]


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


def compare_topics(reference: RunData, candidate: RunData, skip=("meteorot/summary",)):
    """Counts (and payloads) per recorded topic; `skip`: interface names, any namespace."""
    from meteorot_ros.ros.topics import interface_name
    if reference.topics is None or candidate.topics is None:
        return None
    out = []
    for topic in sorted(set(reference.topics) & set(candidate.topics)):
        if (interface_name(topic) or topic) in skip:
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
