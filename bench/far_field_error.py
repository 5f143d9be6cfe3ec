#!/usr/bin/env python3
"""Error of the splitting integrator where it is used, without the chaos of the surface.

Campaign draws (library shapes, M2002-050) are flown with the default DOP853
to z0 (--start, in Rc); from that common state the rest of the flight, to
25 Rc, is flown once with DOP853 at rtol 1e-9 (the reference) and once per
steps_per_rotation N with the splitting kernel. Beyond a few Rc the motion is
regular, so the paired differences measure the method's error, not chaos.
Prints, per N: median and largest |f / f_ref - 1|, |v / v_ref - 1|, the change
of the tumbling angle, the angle between the final L vectors, and core-s
of each leg as ratios to the DOP853 default leg.

    .venv/bin/python bench/far_field_error.py --size 0.01 --count 6 --start 1.3
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def state_vector(final, inertia):
    from meteorot_ros.physics import dynamics
    y = np.zeros(dynamics.STATE_SIZE)
    y[0:3] = final.position_x, final.position_y, final.position_z
    y[3:6] = final.velocity_x, final.velocity_y, final.velocity_z
    y[6:10] = final.attitude_w, final.attitude_x, final.attitude_y, final.attitude_z
    y[10:13] = final.angular_velocity_x, final.angular_velocity_y, final.angular_velocity_z
    dynamics.set_first_integrals(y, inertia)
    return y


def leg_dop853(y, params, outer, rtol):
    from meteorot_ros.physics import dynamics
    atol = np.concatenate([np.full(3, params.nucleus_radius * rtol), np.full(10, rtol)])
    status, t, _, steps, _ = dynamics.integrate_segment(
        y, np.empty(dynamics.STATE_SIZE), True, 0.0, 1e-3, 1e9, True, 0, 10 ** 10, outer,
        True, atol, rtol, dynamics.RK_A, dynamics.RK_B, dynamics.RK_C, dynamics.RK_E3,
        dynamics.RK_E5, params)
    assert status == dynamics.REACHED_OUTER, status
    return steps


def leg_split(y, params, outer, n):
    from meteorot_ros.physics import dynamics, splitting
    status, t, steps, _ = splitting.split_segment(
        y, np.empty(splitting.CACHE_SIZE), True, 0.0, 1e9, True, 0, 10 ** 10, outer, True,
        float(n), 0.0, 0.0, params)
    assert status == dynamics.REACHED_OUTER, status
    return steps


def summary(y, inertia):
    from meteorot_ros.physics.spin import spin_state
    q = (y[7], y[8], y[9], y[6])
    s = spin_state(inertia, y[10:13], q, y[0:3] / np.linalg.norm(y[0:3]))
    return s.spin_frequency, float(np.linalg.norm(y[3:6])), s.tumbling_angle, s.angular_momentum


def main(argv=None) -> int:
    from meteorot_ros.physics.ejection import IntegratorSettings, Release, eject, flight_parameters
    from meteorot_ros.population.meteoroid import WorkerContext, draw_meteoroid
    from meteorot_ros.cli.kernel_bench import _config
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", type=float, default=0.01)
    parser.add_argument("--count", type=int, default=6)
    parser.add_argument("--start", type=float, default=1.3, help="z0 [Rc]")
    parser.add_argument("--n", type=float, nargs="+", default=[4, 5, 8, 12, 16])
    parser.add_argument("--interaction", default="diffuse")
    args = parser.parse_args(argv)
    config = _config([args.size], [args.interaction], 2014, REPO / "shapes")
    ctx = WorkerContext(config)
    conf = ctx.configurations[0]
    rows = {n: [] for n in args.n}
    for i in range(args.count):
        draw = draw_meteoroid(config.seed, 0, i, len(ctx.shapes), ctx.samplers[conf.gas])
        body = ctx.body(draw.shape_index, conf.size)
        release = Release(draw.r_au, draw.true_anomaly)
        first = eject(body, config.comet, ctx.gas[conf.gas], conf.interaction, release,
                      np.array(draw.attitude), table=ctx.table(body),
                      settings=IntegratorSettings(outer_radius=args.start))
        if first.outcome != "ejected":
            continue
        params = flight_parameters(body, config.comet, ctx.gas[conf.gas], conf.interaction,
                                   release, ctx.table(body))
        y0 = state_vector(first, params.inertia)
        outer = 25.0 * config.comet.radius
        y_ref = y0.copy()
        leg_dop853(y_ref, params, outer, 1e-9)
        f_ref, v_ref, tb_ref, l_ref = summary(y_ref, params.inertia)
        y_def = y0.copy()
        t = time.process_time()
        steps_def = leg_dop853(y_def, params, outer, 1e-6)
        c_def = time.process_time() - t
        f, v, tb, l = summary(y_def, params.inertia)
        line = [f"{i}: f_ref {f_ref:.4g} Hz; dop853 1e-6: df {f / f_ref - 1:+.1e} "
                f"({steps_def} steps)"]
        for n in args.n:
            y = y0.copy()
            t = time.process_time()
            steps = leg_split(y, params, outer, n)
            cost = time.process_time() - t
            f, v, tb, l = summary(y, params.inertia)
            dl = math.degrees(math.acos(min(1.0, np.dot(l, l_ref) / np.linalg.norm(l)
                                            / np.linalg.norm(l_ref))))
            rows[n].append((f / f_ref - 1, v / v_ref - 1, tb - tb_ref, dl, cost / c_def))
            line.append(f"N={n:g}: df {f / f_ref - 1:+.1e} dL {dl:.2f} deg cost {cost / c_def:.3f} "
                        f"({steps} steps)")
        print("; ".join(line), flush=True)
    print(f"\nD = {args.size} m, from {args.start} Rc, {args.interaction}: per N, median / max "
          f"|df/f|, |dv/v|, |d tumbling| [deg], L angle [deg]; cost vs DOP853 rtol 1e-6")
    for n, r in rows.items():
        a = np.abs(np.array(r))
        if len(a):
            print(f"  N = {n:>4g}: f {np.median(a[:, 0]):.1e} / {a[:, 0].max():.1e}; v "
                  f"{np.median(a[:, 1]):.1e} / {a[:, 1].max():.1e}; tumbling "
                  f"{np.median(a[:, 2]):.3f} / {a[:, 2].max():.3f}; L {np.median(a[:, 3]):.3f}"
                  f" / {a[:, 3].max():.3f}; cost x{np.mean(a[:, 4]):.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
