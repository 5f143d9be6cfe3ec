"""The standard spin-up run: how fast a shape spins when the gas lifts it.

The windmill asymmetry W (windmill.py), on which the library's candidates
are selected, is a rotation average: it misses the pendulum-like spin-up
from rest that flat and elongated shapes get more of. This module measures
the quantity itself in one standard configuration, the **standard spin S**:
the median final spin frequency of the shape over `STANDARD_ATTITUDES` fixed
release attitudes (the same for every shape), each a full ejection by the
core's `ejection.eject` from the surface to 25 Rc, with

    D = 10 cm (the cheapest size, about 0.04 core-s per flight),
    density 1600 kg m^-3, 2P/Encke, gas model M2002-050, diffuse reflection,
    release at r = 0.365 AU (the median release distance of the paper's
    release measure, true anomaly weighted by the gas production),
    no self-shadowing (the table is pure numpy facet sums, no ray casting).

Measured on the shipped library (the reference study flown with DOP853): S ranks
the 36 shapes' pooled median f / f_cfg with Spearman 0.79 (diffuse) and
0.70 (specular), against 0.55 and 0.54 for W; R^2 of the logs 0.77 at
10 cm and 0.63 at 1 cm.
Selecting the library on S instead of W was tried and measured worse
(docs/studies/shape_selection_experiment.md: the S-selected sets agree at 10 cm
diffuse, the standard run's own conditions, and drift apart under specular
reflection and at 1 cm), so S is recorded for every shape in the manifest
and on the contact sheet, not selected on.

The integrator is part of the definition: DOP853 at rtol 1e-6 all the way
(`STANDARD_INTEGRATOR`, the integrator the library was chosen with and
every recorded run was measured with), not the default splitting, so
the manifest's numbers stay the runs' numbers whatever the default becomes.
The run is deterministic: fixed attitudes, a fixed release and DOP853 with
fixed-order arithmetic give the same number on the same build; a flight is
chaotic, so a different compiler or CPU may change a few flights in the
last bits, which moves the median far less than its sampling error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from meteorot_ros.physics.body import Body

STANDARD_SIZE = 0.1             # D [m]
STANDARD_DENSITY = 1600.0       # [kg m^-3]
STANDARD_GAS_MODEL = "M2002-050"
STANDARD_INTERACTION = "diffuse"
STANDARD_RELEASE_AU = 0.365
STANDARD_ATTITUDES = 96
STANDARD_SEED = 20141
STANDARD_INTEGRATOR = {"method": "dop853", "rtol": 1e-6}   # IntegratorSettings overrides

STANDARD_SPIN_DEFINITION = (
    "median spin frequency [Hz] over fixed release attitudes of one standard ejection "
    "(10 cm, M2002-050, diffuse, 0.365 AU, no self-shadowing; "
    "shape_library/standard_spin.py): a measured predictor of the shape's spin, "
    "recorded, not selected on")


@dataclass(frozen=True)
class StandardRun:
    """One shadowed standard run: a size, an interaction, a number of fixed
    attitudes (the first `attitudes` of `standard_attitudes`), and its weight
    in the pooled standard spin (its share of the study's configurations)."""

    name: str
    size: float          # D [m]
    interaction: str
    attitudes: int
    weight: float


# The study's 18 configurations: 6 at 10 cm, and 12 at 1 cm or 1 mm, which the
# 1 cm runs stand for (a 1 mm flight costs 8x a 1 cm one). Shadowed, as the study.
STANDARD_RUNS = (
    StandardRun("diffuse_10cm", 0.1, "diffuse", 96, 1.0 / 6.0),
    StandardRun("specular_10cm", 0.1, "specular", 96, 1.0 / 6.0),
    StandardRun("diffuse_1cm", 0.01, "diffuse", 24, 1.0 / 3.0),
    StandardRun("specular_1cm", 0.01, "specular", 24, 1.0 / 3.0),
)

def standard_attitudes(count: int = STANDARD_ATTITUDES, seed: int = STANDARD_SEED) -> np.ndarray:
    """(count, 4) release attitudes (x, y, z, w), uniform on SO(3), the same for every shape."""
    from meteorot_ros.physics.ejection import random_attitude
    if not (isinstance(count, (int, np.integer)) and count >= 1):
        raise ValueError(f"attitude count must be a positive integer, got {count!r}")
    rng = np.random.default_rng(int(seed))
    return np.array([random_attitude(rng) for _ in range(int(count))])


def _final_spins(sized: Body, interaction: str, attitudes, table) -> np.ndarray:
    """Final spin frequencies [Hz] of the standard release, one ejection per
    attitude with `table` (its shadowing is the flights'); NaN where not ejected."""
    from meteorot_ros.physics.comet import ENCKE
    from meteorot_ros.physics.ejection import IntegratorSettings, Release, eject
    from meteorot_ros.physics.final_state import Outcome
    from meteorot_ros.physics.gas import gas_model

    gas = gas_model(STANDARD_GAS_MODEL)
    release = Release(STANDARD_RELEASE_AU)
    settings = IntegratorSettings.from_overrides(STANDARD_INTEGRATOR)
    out = np.empty(len(attitudes))
    for i, attitude in enumerate(attitudes):
        state = eject(sized, ENCKE, gas, interaction, release, attitude,
                      shadowing=table.shadowing, table=table, settings=settings)
        out[i] = state.spin_frequency if state.outcome == Outcome.EJECTED.value else math.nan
    return out


def standard_spin_frequencies(body: Body, attitudes: np.ndarray | None = None) -> np.ndarray:
    """Final spin frequencies [Hz] of the standard run, one per attitude (NaN if not ejected)."""
    from meteorot_ros.physics.drag import DirectionTable

    if attitudes is None:
        attitudes = standard_attitudes()
    sized = body.at_size(STANDARD_SIZE, STANDARD_DENSITY)
    table = DirectionTable.build(sized, shadowing=False)
    return _final_spins(sized, STANDARD_INTERACTION, attitudes, table)


def standard_spin(body: Body, attitudes: np.ndarray | None = None) -> float:
    """The shape's standard spin frequency [Hz]: the median over the standard attitudes.

    Raises if any flight of the standard run fails to leave the nucleus (a
    10 cm body at 0.365 AU always lifts off; a failure means a broken shape).
    """
    frequencies = standard_spin_frequencies(body, attitudes)
    if not np.all(np.isfinite(frequencies)):
        bad = int(np.sum(~np.isfinite(frequencies)))
        raise RuntimeError(f"standard spin-up run of {body.name!r}: {bad} of "
                           f"{len(frequencies)} flights were not ejected")
    return float(np.median(frequencies))


def standard_run_frequencies(body: Body, run: StandardRun, table) -> np.ndarray:
    """Final spin frequencies [Hz] of one shadowed standard run (NaN: not ejected).

    `table` is the body's shadowed direction table (size-free, so one table
    serves every run)."""
    if not (table.shadowing and table.content_hash == body.content_hash):
        raise ValueError(f"standard run {run.name!r} of {body.name!r} needs the body's own "
                         "shadowed direction table")
    return _final_spins(body.at_size(run.size, STANDARD_DENSITY), run.interaction,
                        standard_attitudes()[:run.attitudes], table)


def standard_spins(body: Body, table, runs=STANDARD_RUNS) -> dict[str, float]:
    """{run name: median final spin frequency [Hz]} of the shadowed standard runs.

    Raises if a flight fails to leave the nucleus (at 0.365 AU every library
    size lifts off; a failure means a broken shape)."""
    spins = {}
    for run in runs:
        frequencies = standard_run_frequencies(body, run, table)
        if not np.all(np.isfinite(frequencies)):
            bad = int(np.sum(~np.isfinite(frequencies)))
            raise RuntimeError(f"standard run {run.name!r} of {body.name!r}: {bad} of "
                               f"{len(frequencies)} flights were not ejected")
        spins[run.name] = float(np.median(frequencies))
    return spins


def pooled_standard_spin(spins: dict[str, float], runs=STANDARD_RUNS) -> float:
    """The pooled standard spin [Hz]: the weighted geometric mean of the runs' medians."""
    missing = [run.name for run in runs if run.name not in spins]
    if missing:
        raise ValueError(f"pooled standard spin needs every run; missing {missing}")
    values = np.array([spins[run.name] for run in runs], dtype=float)
    if not np.all(np.isfinite(values) & (values > 0.0)):
        raise ValueError(f"standard spins must be positive and finite, got {spins!r}")
    weights = np.array([run.weight for run in runs])
    return float(np.exp(np.sum(weights * np.log(values)) / np.sum(weights)))
