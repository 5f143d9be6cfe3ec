#!/usr/bin/env python3
"""How weak the torque is where the splitting kernel takes over.

For the first N draws per interaction (library shapes, M2002-050), DOP853
flies to z = R Rc for each R given; at that state it prints the quantiles of
eps = |M| T_rot / |L|, the angular impulse of the gas torque over one
rotation (T_rot = 2 pi / |w|) relative to |L|: the spin's relative change
per rotation. A splitting with N steps per rotation samples the torque N
times per rotation; eps says how much each rotation's torque can still turn
or spin the body.

    .venv/bin/python bench/switch_criterion.py 0.01 10 1.0 1.1 1.3 2 5
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def main(argv) -> int:
    from meteorot_ros.cli.kernel_bench import _config
    from meteorot_ros.physics import dynamics
    from meteorot_ros.physics.ejection import IntegratorSettings, Release, eject, flight_parameters
    from meteorot_ros.population.meteoroid import WorkerContext, draw_meteoroid
    sys.path.insert(0, str(REPO / "bench"))
    from far_field_error import state_vector
    size, count, radii = float(argv[0]), int(argv[1]), [float(r) for r in argv[2:]]
    config = _config([size], ["diffuse", "specular"], 2014, str(REPO / "shapes"))
    ctx = WorkerContext(config)
    for radius in radii:
        eps = []
        for c, conf in enumerate(ctx.configurations):
            for i in range(count):
                d = draw_meteoroid(config.seed, c, i, len(ctx.shapes), ctx.samplers[conf.gas])
                body = ctx.body(d.shape_index, size)
                release = Release(d.r_au, d.true_anomaly)
                if radius <= 1.0:       # at lift-off: one step's worth of flight
                    settings = IntegratorSettings(outer_radius=1.0 + 1e-6)
                else:
                    settings = IntegratorSettings(outer_radius=radius)
                final = eject(body, config.comet, ctx.gas[conf.gas], conf.interaction,
                              release, np.array(d.attitude), table=ctx.table(body),
                              settings=settings)
                if final.outcome != "ejected":
                    continue
                params = flight_parameters(body, config.comet, ctx.gas[conf.gas],
                                           conf.interaction, release, ctx.table(body))
                y = state_vector(final, params.inertia)
                wrench = np.empty(6)
                dynamics.body_wrench(y, params, wrench)
                w = y[10:13]
                l = np.linalg.norm(params.inertia * w)
                eps.append(np.linalg.norm(wrench[3:]) * 2 * math.pi / np.linalg.norm(w) / l)
        q = np.quantile(eps, [0.1, 0.5, 0.9])
        print(f"D = {size} m, z = {radius:g} Rc, {len(eps)} flights: eps = |M| T_rot / |L| "
              f"10/50/90 % = {q[0]:.2g} / {q[1]:.2g} / {q[2]:.2g}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
