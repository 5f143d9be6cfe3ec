"""Halving the integrator tolerance moves the population's median spin
frequency by less than its statistical error (physics spec section 6).

The spec asks for "far less". Individual flights are chaotic -- the spin-up
depends on the attitude history, and a different step sequence gives a
different history -- so the two populations are nearly independent samples
of one distribution (at 10 cm only 12 % of the pairs agree within 1 % in f),
and their medians differ by about one standard error of the median, not by a
vanishing amount. Comparing the shift with one population's error, as the
first version of this test did, is then a coin toss: with 48 meteoroids it
gave 0.35 and 0.18 of the error at rtol 1e-7, and 2.6 at 1e-6.

So the test asks two things that a systematic tolerance effect would fail:
the two medians agree within twice their combined bootstrap error, and the
paired shift (the mean of log10 f_coarse / f_fine over the same meteoroids)
is within three of its standard errors of zero. Measured on 400 meteoroids at
10 cm (M2002-050, diffuse): the paired shift against rtol 1e-7 is
-0.009 +- 0.014 dex at 1e-6, +0.004 +- 0.015 at 5e-7 and +0.015 +- 0.015 at
1e-5. Kernel 4's default, the splitting beyond 1.3 Rc, is halved as rtol
(inside 1.3 Rc) and the step per rotation (10 instead of 5 beyond).
"""

import math

import numpy as np
import pytest

from meteorot_ros.physics.body import load_body
from meteorot_ros.physics.comet import ENCKE
from meteorot_ros.physics.drag import DirectionTable
from meteorot_ros.physics.ejection import IntegratorSettings, Release, eject, random_attitude
from meteorot_ros.physics.gas import gas_model
from meteorot_ros.shape_library.sets import shape_sets
from meteorot_ros.population.statistics import bootstrap_error

POPULATION = 96


def _halved(method: str) -> tuple:
    """A method's default settings and the same with its tolerance halved: rtol
    for DOP853; rtol (inside 1.3 Rc) and the step per rotation for the splitting."""
    coarse = IntegratorSettings(method=method)
    finer = {"rtol": coarse.rtol / 2}
    if method == "splitting":
        finer["steps_per_rotation"] = 2 * coarse.steps_per_rotation
    return coarse, IntegratorSettings.from_overrides({"method": method, **finer})


@pytest.mark.slow
@pytest.mark.parametrize("method", ["splitting", "dop853"])
def test_halving_the_tolerance_keeps_the_median_spin_frequency(method):
    paths = [p for paths in shape_sets().values() for p in paths]
    gas = gas_model("M2002-050")
    bodies = {}
    tolerances = _halved(method)
    pairs = []
    for i in range(POPULATION):
        rng = np.random.default_rng([2024, i])
        path = paths[int(rng.integers(len(paths)))]
        if path not in bodies:
            body = load_body(path, 0.1)
            bodies[path] = (body, DirectionTable.for_body(body, True))
        body, table = bodies[path]
        attitude = random_attitude(rng)
        r_au = float(rng.uniform(0.4, 1.5))
        states = [eject(body, ENCKE, gas, "diffuse", Release(r_au), attitude, table=table,
                        settings=settings) for settings in tolerances]
        if states[0].ejected and states[1].ejected:
            pairs.append([s.spin_frequency for s in states])
    coarse, fine = np.array(pairs).T
    assert len(pairs) >= 0.9 * POPULATION
    error = math.hypot(bootstrap_error(fine, np.median, seed=0),
                       bootstrap_error(coarse, np.median, seed=0))
    shift = abs(np.median(coarse) - np.median(fine))
    assert shift < 2 * error, (shift, error)
    paired = np.log10(coarse / fine)
    paired_error = paired.std(ddof=1) / math.sqrt(len(paired))
    assert abs(paired.mean()) < 3 * paired_error, (paired.mean(), paired_error)
