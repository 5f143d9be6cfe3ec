"""Regression testing with bags: compare two recorded runs.

The API behind `meteorot bag-diff`, for users' own test suites::

    from meteorot_ros.testing import assert_bags_match, bag_diff

    def test_my_build_reproduces_the_reference(tmp_path):
        ...  # meteorot run --output tmp_path/run ... (same parameters as the reference)
        assert_bags_match("test/data/golden_bag", tmp_path / "run" / "bag")

    def test_other_seed_same_population():
        report = bag_diff("ref/bag", "other_seed/bag", population=True)
        assert report.agree, report.format_text()

Modules:

- `compare` (ROS-free): the data types (`Tolerance`, `RunData`,
  `DiffReport`, ...) and the comparison itself; imports only numpy, scipy,
  `meteorot_ros.physics` and `meteorot_ros.population.statistics`.
- `sources`: reads a bag (decoding the messages with rclpy's serialization
  and `meteorot_ros.ros.conversions`, as the statistics node does) or a
  campaign results folder into a `RunData`.

This package never imports the cli; the cli (`cli/bag_diff.py`) imports it.
Importing this package itself does not import rclpy (only `bag_diff` /
`assert_bags_match` on a bag do, when called).
"""

from __future__ import annotations

from meteorot_ros.testing.compare import (  # noqa: F401
    DiffReport, EXCLUDED_FIELDS, RunData, Tolerance, Tolerances, compare_runs)

__all__ = ["BagDiffInputError", "DiffReport", "EXCLUDED_FIELDS", "RunData", "Tolerance",
           "Tolerances", "assert_bags_match", "bag_diff", "compare_runs", "tolerances"]


def __getattr__(name):
    if name == "BagDiffInputError":
        from meteorot_ros.testing.sources import BagDiffInputError
        return BagDiffInputError
    raise AttributeError(name)


def tolerances(atol: float = 0.0, rtol: float = 0.0, **fields) -> Tolerances:
    """Tolerances from a default (atol, rtol) and per-name overrides, each
    a number (an absolute tolerance) or an (atol, rtol) pair::

        tolerances(rtol=1e-12, spin_frequency=(0, 1e-6), pose=1e-9)
    """
    overrides = []
    for name, value in fields.items():
        if isinstance(value, Tolerance):
            overrides.append((name, value))
        elif isinstance(value, (tuple, list)):
            overrides.append((name, Tolerance(float(value[0]), float(value[1]))))
        else:
            overrides.append((name, Tolerance(float(value), 0.0)))
    return Tolerances(Tolerance(float(atol), float(rtol)), tuple(overrides))


def bag_diff(reference, candidate, *, tolerance: Tolerances | None = None,
             population: bool = False, payloads: bool = False, z_max: float = 3.0,
             alpha: float = 0.01, n_bootstrap: int | None = None) -> DiffReport:
    """Compare two runs (each a bag folder, a .mcap file or a campaign
    results folder); the `DiffReport`. Raises `BagDiffInputError` (a
    ValueError) when a side cannot be read, or when two bags record
    different topics."""
    from meteorot_ros.testing.sources import BagDiffInputError, load_run
    ref = load_run(reference, payloads=payloads)
    cand = load_run(candidate, payloads=payloads)
    if ref.topics is not None and cand.topics is not None and ref.topics.keys() != cand.topics.keys():
        only_r = sorted(set(ref.topics) - set(cand.topics))
        only_c = sorted(set(cand.topics) - set(ref.topics))
        raise BagDiffInputError(
            f"the bags record different topics: only in {reference}: {', '.join(only_r) or '-'}; "
            f"only in {candidate}: {', '.join(only_c) or '-'}")
    if ref.topics is not None and cand.topics is not None:
        types = [t for t in ref.topics if ref.topics[t][0] != cand.topics[t][0]]
        if types:
            raise BagDiffInputError(f"topic {types[0]} has type {ref.topics[types[0]][0]} in "
                                    f"{reference} but {cand.topics[types[0]][0]} in {candidate}")
    if payloads and (ref.payloads is None or cand.payloads is None):
        raise BagDiffInputError("payload comparison needs two bags")
    return compare_runs(ref, cand, tolerances=tolerance, population=population, z_max=z_max,
                        alpha=alpha, n_bootstrap=n_bootstrap)


def assert_bags_match(reference, candidate, **options) -> DiffReport:
    """`bag_diff(reference, candidate, **options)`; AssertionError with the
    report when the runs differ. Returns the report when they agree."""
    report = bag_diff(reference, candidate, **options)
    if not report.agree:
        raise AssertionError("the runs differ:\n" + report.format_text())
    return report
