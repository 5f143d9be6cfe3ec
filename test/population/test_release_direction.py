"""Release directions on the sunlit hemisphere (issue 13, item 7).

Each meteoroid's radial flight starts at its own seeded point of the sunlit
hemisphere. The direction is drawn from the meteoroid's own generator after
every other draw, so no earlier draw -- and no flight -- changed; the
campaign's results carry it as release_direction_x/y/z, and a results folder
written before those columns existed is never extended.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy import stats

from meteorot_ros.physics.comet import ENCKE
from meteorot_ros.physics.ejection import random_attitude
from meteorot_ros.physics.final_state import FinalState
from meteorot_ros.physics.gas import gas_model
from meteorot_ros.physics.spin import release_rotation, rotate
from meteorot_ros.population.meteoroid import (draw_meteoroid, meteoroid_seed_sequence,
                                               sunlit_direction)
from meteorot_ros.population.orbit import KeplerOrbit, ReleaseSampler


@pytest.fixture(scope="module")
def sampler():
    return ReleaseSampler(KeplerOrbit.of(ENCKE), gas_model("M2002-050"))


def _draws_before_the_direction(seed, configuration, index, n_shapes, sampler):
    """draw_meteoroid as it was before release directions: shape, attitude, release."""
    sequence = meteoroid_seed_sequence(seed, configuration, index)
    rng = np.random.default_rng(sequence)
    shape = int(rng.integers(n_shapes))
    attitude = tuple(float(x) for x in random_attitude(rng))
    r_au, nu = sampler.sample(rng)
    recorded = int(sequence.generate_state(1, np.uint64)[0] >> np.uint64(1))
    return shape, attitude, r_au, nu, recorded


def test_the_direction_changes_no_earlier_draw(sampler):
    for index in range(200):
        draw = draw_meteoroid(7, 2, index, 36, sampler)
        old = _draws_before_the_direction(7, 2, index, 36, sampler)
        assert (draw.shape_index, draw.attitude, draw.r_au, draw.true_anomaly,
                draw.seed) == old                       # bit for bit
        d = np.array(draw.release_direction)
        assert d[0] > 0.0 and abs(np.linalg.norm(d) - 1.0) < 1e-15
    assert draw_meteoroid(7, 2, 5, 36, sampler) == draw_meteoroid(7, 2, 5, 36, sampler)
    assert (draw_meteoroid(7, 2, 5, 36, sampler).release_direction
            != draw_meteoroid(7, 2, 6, 36, sampler).release_direction)


def test_directions_are_insolation_weighted_on_the_sunlit_hemisphere(sampler):
    """Density proportional to cos(solar zenith): the cosine mu = d_x has the
    CDF mu^2, the azimuth about the Sun line is uniform (KS tests)."""
    d = np.array([draw_meteoroid(1, 0, i, 36, sampler).release_direction
                  for i in range(4000)])
    assert np.all(d[:, 0] > 0.0)
    assert stats.kstest(d[:, 0], lambda mu: np.clip(mu, 0, 1) ** 2).pvalue > 1e-3
    # ... and not uniform in area (mu uniform), which this many draws tell apart
    assert stats.kstest(d[:, 0], "uniform").pvalue < 1e-6
    azimuth = np.arctan2(d[:, 2], d[:, 1])
    assert stats.kstest(azimuth, stats.uniform(-math.pi, 2 * math.pi).cdf).pvalue > 1e-3
    # the generator's own draws: the same law
    rng = np.random.default_rng(3)
    mu = [sunlit_direction(rng)[0] for _ in range(4000)]
    assert stats.kstest(mu, lambda x: np.clip(x, 0, 1) ** 2).pvalue > 1e-3


def test_release_rotation_takes_x_onto_the_direction(sampler):
    for index in range(100):
        d = np.array(draw_meteoroid(3, 0, index, 36, sampler).release_direction)
        q = release_rotation(d)
        assert abs(np.linalg.norm(q) - 1.0) < 1e-15
        np.testing.assert_allclose(rotate(q, (1.0, 0.0, 0.0)), d, rtol=0, atol=4e-16)
        # shortest arc: the rotation axis is perpendicular to x and to d
        assert q[0] == 0.0
    np.testing.assert_array_equal(release_rotation((1.0, 0.0, 0.0)), [0.0, 0.0, 0.0, 1.0])
    with pytest.raises(ValueError):
        release_rotation((-1.0, 0.0, 0.0))


def test_turning_a_pose_and_back_is_exact_to_a_few_ulp():
    """A rotation by a general angle is not exact in floating point, so the
    round trip published -> flight frame is checked in ulp: of |r| for the
    position, of 1 for the quaternion (8 at most; measured 7 and 2)."""
    from meteorot_ros.physics.spin import conjugate, quaternion_multiply
    rng = np.random.default_rng(0)
    worst_r = worst_q = 0.0
    for _ in range(5000):
        r = release_rotation(sunlit_direction(rng))
        p = np.array([rng.uniform(3950.0, 1e5), 100 * rng.normal(), 100 * rng.normal()])
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        back = conjugate(r)
        p2 = rotate(back, rotate(r, p))
        q2 = quaternion_multiply(back, quaternion_multiply(r, q))
        worst_r = max(worst_r, float(np.max(np.abs(p2 - p))) / np.spacing(np.linalg.norm(p)))
        worst_q = max(worst_q, float(np.max(np.abs(q2 - q))) / np.spacing(1.0))
    assert worst_r <= 8.0 and worst_q <= 8.0, (worst_r, worst_q)


def test_final_state_fields_and_old_records():
    names = FinalState.field_names()
    assert names[-3:] == ["release_direction_x", "release_direction_y", "release_direction_z"]
    defaults = {f.name: f.default for f in dataclasses.fields(FinalState)
                if f.default is not dataclasses.MISSING}
    assert defaults == {"release_direction_x": 1.0, "release_direction_y": 0.0,
                        "release_direction_z": 0.0}
    row = {f.name: (0 if f.type in ("int", "float") else "x")
           for f in dataclasses.fields(FinalState) if f.name not in defaults}
    row["shadowing"] = True
    old = FinalState.from_row(row)                       # a row written before the fields
    assert old.release_direction == (1.0, 0.0, 0.0)


def test_campaign_rows_carry_the_direction_and_old_folders_are_not_extended(tmp_path):
    import pandas as pd
    from meteorot_ros.population.campaign import run_campaign
    from meteorot_ros.population.config_file import parse_config
    from meteorot_ros.population.meteoroid import worker_context
    from meteorot_ros.population.results_store import RESULTS_SCHEMA, ResultsStore
    from meteorot_ros.shape_library.reference_bodies import perturbed_icosphere_mesh
    shapes = tmp_path / "shapes" / "gravel"
    shapes.mkdir(parents=True)
    perturbed_icosphere_mesh(seed=1, subdivisions=2).export(shapes / "g0.stl")
    raw = {"name": "dirs", "seed": 4, "per_config": 2, "gas_models": ["M2002-050"],
           "interactions": ["diffuse"], "sizes": [0.01],
           "shapes": {"directory": str(tmp_path / "shapes")},
           "integrator": {"rtol": 1e-6, "outer_radius": 3.0},
           "statistics": {"bootstrap": 20}, "table_cache": str(tmp_path / "tables")}
    config = parse_config(raw)
    out = tmp_path / "campaign"
    run_campaign(config, out, progress=False, report=False)
    store = ResultsStore(out)
    assert store.read_manifest()["results_schema"] == RESULTS_SCHEMA == 2
    frame = store.read()
    ctx = worker_context(config)
    for _, row in frame.iterrows():
        draw = draw_meteoroid(4, 0, int(row["index"]), 1, ctx.samplers[config.gas_models[0]])
        assert (row["release_direction_x"], row["release_direction_y"],
                row["release_direction_z"]) == draw.release_direction
    # the flight is the one `eject` gives without a direction: every other field equal
    flight = ctx.fly(ctx.configurations[0], 0, 1)
    from meteorot_ros.physics.ejection import Release, eject
    plain = eject(flight.body, config.comet, ctx.gas[config.gas_models[0]], "diffuse",
                  Release(flight.draw.r_au, flight.draw.true_anomaly),
                  np.array(flight.draw.attitude), shadowing=config.shadowing,
                  settings=ctx.settings, meteoroid_id=flight.draw.meteoroid_id,
                  seed=flight.draw.seed, table=ctx.table(flight.body))
    changed = {k for k, v in plain.as_row().items()
               if not (v == flight.state.as_row()[k] or (v != v and flight.state.as_row()[k]
                                                         != flight.state.as_row()[k]))}
    assert changed <= {"wall_time", "release_direction_x", "release_direction_y",
                       "release_direction_z"}
    # a folder of the previous schema (no results_schema, no direction columns)
    manifest = store.read_manifest()
    del manifest["results_schema"]
    store.write_manifest(manifest)
    for part in store.results.glob("part-*.parquet"):
        pd.read_parquet(part).drop(columns=["release_direction_x", "release_direction_y",
                                            "release_direction_z"]).to_parquet(part)
    with pytest.raises(ValueError, match=r"results of schema 1 .*another --out folder"):
        run_campaign(config, out, per_config=3, progress=False, report=False)
    old = store.read()
    assert FinalState.from_row(old.iloc[0]).release_direction == (1.0, 0.0, 0.0)
