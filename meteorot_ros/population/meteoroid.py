"""One meteoroid of a population: its random draws, and its simulation.

Randomness. Meteoroid i of configuration c draws everything from its own
generator, `numpy.random.default_rng(SeedSequence(seed, spawn_key=(c, i)))`,
in a fixed order: the shape (uniform over all shapes of the chosen sets,
sorted by set and file name), the attitude (`ejection.random_attitude`), the
release point (`orbit.ReleaseSampler`, production-weighted on the comet's
orbit), and last the release direction on the sunlit hemisphere
(`sunlit_direction`; drawn after the others, so adding it changed none of
them nor any flight: it only turns the published flight). Results therefore never depend on which worker ran what, on the
batch size or on the executor -- nor on whether a campaign or the ROS
simulator node (which uses this same `WorkerContext`) ran it.

A `WorkerContext` caches per process: the gas models and release samplers
per configuration, each Body per (shape, size) and each drag direction table
per shape (`drag.DirectionTable.for_body`, also cached on disk).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .config import ID_STRIDE, CampaignConfig, Configuration


@dataclass(frozen=True)
class MeteoroidDraw:
    """Everything random about meteoroid (c, i), drawn from its own generator."""

    configuration: int
    index: int
    shape_index: int
    attitude: tuple                 # (x, y, z, w)
    r_au: float
    true_anomaly: float             # [deg]
    seed: int                       # 63-bit integer recorded in the FinalState
    release_direction: tuple = (1.0, 0.0, 0.0)   # unit vector, comet frame (Sun: +x)

    @property
    def meteoroid_id(self) -> int:
        return self.configuration * ID_STRIDE + self.index


def meteoroid_seed_sequence(seed: int, configuration: int, index: int) -> np.random.SeedSequence:
    return np.random.SeedSequence(int(seed), spawn_key=(int(configuration), int(index)))


def sunlit_direction(rng: np.random.Generator) -> tuple:
    """A release direction on the sunlit hemisphere (Sun along +x of `comet`).

    Weighted by the insolation: the density on the hemisphere is
    proportional to cos(solar zenith) = d_x, since the local production of
    sublimating gas, and with it the meteoroids it lifts, scales with the
    absorbed sunlight. So cos(zenith) = sqrt(u) (its CDF is mu^2), azimuth
    uniform; two uniform draws, u first.
    """
    mu = math.sqrt(float(rng.random()))
    phi = 2.0 * math.pi * float(rng.random())
    s = math.sqrt(max(0.0, 1.0 - mu * mu))
    return (mu, s * math.cos(phi), s * math.sin(phi))


def draw_shape_index(seed: int, configuration: int, index: int, n_shapes: int) -> int:
    """The shape index of meteoroid (configuration, index): its generator's first
    draw, as in `draw_meteoroid` (a test checks they agree); cheap, for
    preparing the direction tables a population will need."""
    rng = np.random.default_rng(meteoroid_seed_sequence(seed, configuration, index))
    return int(rng.integers(n_shapes))


def draw_meteoroid(seed: int, configuration: int, index: int, n_shapes: int,
                   sampler) -> MeteoroidDraw:
    """Shape index, attitude and release of meteoroid `index` of `configuration`."""
    from meteorot_ros.physics.ejection import random_attitude
    sequence = meteoroid_seed_sequence(seed, configuration, index)
    rng = np.random.default_rng(sequence)
    shape_index = int(rng.integers(n_shapes))
    attitude = tuple(float(x) for x in random_attitude(rng))
    r_au, nu = sampler.sample(rng)
    recorded = int(sequence.generate_state(1, np.uint64)[0] >> np.uint64(1))
    direction = sunlit_direction(rng)           # after every other draw
    return MeteoroidDraw(configuration, index, shape_index, attitude, r_au, nu, recorded,
                         direction)


@dataclass(frozen=True)
class Flight:
    """One simulated meteoroid: its draws, its body and its final state."""

    draw: MeteoroidDraw
    body: object                    # body.Body
    state: object                   # final_state.FinalState


class WorkerContext:
    """Per-process caches for one campaign: gas models, samplers, bodies, tables.

    `shapes` replaces the campaign's shape library ([(set, path)] in draw
    order; the simulator node's single-mesh mode).
    """

    def __init__(self, config: CampaignConfig, shapes: list[tuple[str, Path]] | None = None):
        from .orbit import KeplerOrbit, ReleaseSampler
        self.config = config
        self.configurations = config.configurations()
        self.shapes = config.shape_paths() if shapes is None else list(shapes)
        self.settings = config.settings()
        self.gas = {g: g.build() for g in config.gas_models}
        orbit = KeplerOrbit.of(config.comet)
        self.samplers = {g: ReleaseSampler(orbit, model, measure=config.release_measure)
                         for g, model in self.gas.items()}
        self._bodies = {}
        self._tables = {}

    def body(self, shape_index: int, size: float):
        key = (shape_index, size)
        if key not in self._bodies:
            from meteorot_ros.physics.body import load_body
            shape_set, path = self.shapes[shape_index]
            self._bodies[key] = load_body(path, size, self.config.density, shape_set=shape_set)
        return self._bodies[key]

    def table(self, body):
        from meteorot_ros.physics.drag import DirectionTable
        from meteorot_ros.resources import table_search_folders
        key = (body.content_hash, self.config.shadowing, self.settings.table_resolution)
        if key not in self._tables:
            self._tables[key] = DirectionTable.for_body(
                body, self.config.shadowing, self.config.table_cache,
                self.settings.table_resolution, search=table_search_folders())
        return self._tables[key]

    def fly(self, conf: Configuration, configuration: int, index: int, *,
            sample_interval: float | None = None, on_sample=None,
            heliocentric=None) -> Flight:
        """Meteoroid `index` of `conf`, drawn as meteoroid (configuration, index).

        `heliocentric` (a `heliocentric.HeliocentricState`): released at that
        comet state's distance, its direction turned onto that state's Sun
        (`HeliocentricState.release_direction`), instead of the orbit draw's."""
        from meteorot_ros.physics.ejection import Release, eject
        draw = draw_meteoroid(self.config.seed, configuration, index, len(self.shapes),
                              self.samplers[conf.gas])
        if heliocentric is not None:
            draw = dataclasses.replace(
                draw, r_au=heliocentric.r_au, true_anomaly=heliocentric.true_anomaly_deg(),
                release_direction=heliocentric.release_direction(draw.release_direction))
        body = self.body(draw.shape_index, conf.size)
        state = eject(body, self.config.comet, self.gas[conf.gas], conf.interaction,
                      Release(draw.r_au, draw.true_anomaly), np.array(draw.attitude),
                      shadowing=self.config.shadowing, settings=self.settings,
                      meteoroid_id=draw.meteoroid_id, seed=draw.seed, table=self.table(body),
                      sample_interval=sample_interval, on_sample=on_sample)
        dx, dy, dz = draw.release_direction
        state = dataclasses.replace(state, release_direction_x=dx, release_direction_y=dy,
                                    release_direction_z=dz)
        return Flight(draw, body, state)

    def simulate(self, configuration: int, index: int) -> dict:
        """Meteoroid (configuration, index) end to end -> its results row."""
        flight = self.fly(self.configurations[configuration], configuration, index)
        row = flight.state.as_row()
        row["configuration"] = configuration
        row["index"] = index
        return row


_CONTEXTS: dict[str, WorkerContext] = {}


def worker_context(config: CampaignConfig, shapes: list[tuple[str, Path]] | None = None
                   ) -> WorkerContext:
    """This process's WorkerContext of `config` (one campaign at a time per process)."""
    key = json.dumps([config.as_dict(), None if shapes is None else
                      [[s, str(p)] for s, p in shapes]], sort_keys=True)
    if key not in _CONTEXTS:
        _CONTEXTS.clear()
        _CONTEXTS[key] = WorkerContext(config, shapes)
    return _CONTEXTS[key]


def run_batch(config: CampaignConfig, configuration: int, indices) -> list[dict]:
    """The rows of meteoroids `indices` of `configuration` (a worker's unit of work)."""
    ctx = worker_context(config)
    return [ctx.simulate(configuration, int(i)) for i in indices]
