"""Meteoroid i of the simulator's population, integrated: ROS-free.

The simulator draws and flies meteoroid i with the campaign's own code
(`population.meteoroid`), from (seed, configuration, i) alone, so a
simulator, a set of shard simulators and `meteorot campaign` with the same
seed integrate the same meteoroids. `integrate_member` runs in the
simulator's integrator processes; its `MemberResult` carries the samples
packed in a `SampleTrack`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from meteorot_ros.ros import parameters
from meteorot_ros.shape_library.meshes import decimate_mesh


class SampleTrack:
    """A flight's TrajectorySamples packed into one float64 array (n x 20).

    160 bytes a sample instead of about 1 kB as objects: a 1 cm flight
    sampled at 10 Hz holds about 50,000 samples, and thousands of flights may
    be in flight at once. Indexing gives a TrajectorySample back (the same
    floats, bit for bit)."""

    WIDTH = 20      # t, position 3, velocity 3, attitude 4, angular velocity 3, force 3, torque 3

    def __init__(self):
        self._rows = []
        self.data = np.empty((0, self.WIDTH))

    def append(self, sample) -> None:
        self._rows.append(np.concatenate((
            (sample.t,), sample.position, sample.velocity, sample.attitude,
            sample.angular_velocity, sample.force, sample.torque)))

    def pack(self) -> "SampleTrack":
        if self._rows:
            self.data = np.vstack([self.data, np.array(self._rows)])
            self._rows = []
        return self

    def __len__(self) -> int:
        return len(self.data) + len(self._rows)

    @property
    def times(self):
        return self.pack().data[:, 0]

    def __getitem__(self, k: int):
        from meteorot_ros.physics.ejection import TrajectorySample
        row = self.pack().data[k]
        return TrajectorySample(t=float(row[0]), position=row[1:4], velocity=row[4:7],
                                attitude=row[7:11], angular_velocity=row[11:14],
                                force=row[14:17], torque=row[17:20])

    def __iter__(self):
        return (self[k] for k in range(len(self)))

    def __getstate__(self):
        return {"data": self.pack().data}

    def __setstate__(self, state):
        self._rows, self.data = [], state["data"]


@dataclass
class MemberResult:
    """One integrated meteoroid, as the publisher needs it."""

    index: int
    state: object                       # FinalState
    samples: SampleTrack                # sample_interval apart (plus release and end)
    mass: float
    inertia: tuple
    mesh: tuple                         # decimated (vertices, faces) for the Marker


def validate(values: dict) -> None:
    """Refuse bad values with a message that names the parameter."""
    parameters.check_simulator(values)


# --- the population: meteoroid i from (seed, configuration, i) ----------------------

def campaign_config(params: dict):
    """The simulator's population as a one-configuration campaign (population.config).

    The simulator draws and flies meteoroid i with the campaign's own code
    (`population.meteoroid`): from SeedSequence(seed, spawn_key=(configuration,
    i)), shape first (over the shapes of the chosen sets in the campaign's
    order), then attitude, then release. So a simulator, a shard of
    simulators and `meteorot campaign` with the same seed give the same
    meteoroids.
    """
    from meteorot_ros.population.config import CampaignConfig, GasSpec
    return CampaignConfig(
        name="ros_simulator", seed=int(params["seed"]), per_config=int(params["count"]),
        comet=parameters.comet(params), density=float(params["density"]),
        gas_models=(GasSpec(params["gas_model"]),),
        interactions=(params["interaction"],), sizes=(float(params["size"]),),
        shape_sets=tuple(params["shape_sets"]),
        shapes_directory=params["shapes_directory"] or None,
        shadowing=bool(params["shadowing"]), release_measure=params["release_measure"],
        integrator=tuple(sorted(parameters.integrator_settings(params).items())))


def member_context(params: dict):
    """This process's WorkerContext of the population (`shape`: one mesh for all)."""
    from meteorot_ros.population.meteoroid import worker_context
    shapes = [("custom", Path(params["shape"]))] if params["shape"] else None
    return worker_context(campaign_config(params), shapes)


def integrate_member(params: dict, index: int, heliocentric=None) -> MemberResult:
    """Integrate meteoroid `index` of the population (also in a worker process);
    `heliocentric`: the comet state a host gave (comet_state_source topic)."""
    ctx = member_context(params)
    samples = SampleTrack()
    interval = float(params["sample_interval"])
    flight = ctx.fly(ctx.configurations[0], int(params["configuration"]), int(index),
                     sample_interval=interval if interval > 0.0 else None,
                     on_sample=samples.append if interval > 0.0 else None,
                     heliocentric=heliocentric)
    body = flight.body
    mesh = decimate_mesh(body.vertices, body.faces, int(params["marker_triangles"]))
    return MemberResult(index=int(index), state=flight.state, samples=samples.pack(),
                        mass=float(body.mass), inertia=tuple(float(v) for v in body.inertia),
                        mesh=mesh)


class MemberBody:
    """The few Body attributes conversions need, rebuilt from a MemberResult."""

    def __init__(self, result: MemberResult):
        self.mass = result.mass
        self.inertia = result.inertia
        self.vertices, self.faces = result.mesh


