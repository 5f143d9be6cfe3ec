#!/usr/bin/env python3
"""How the rotation-averaged far field's switch settings trade accuracy for cost.

Campaign draws (library shapes, M2002-050, diffuse and specular) are flown
with the default integrator (DOP853 to 1.3 Rc, the splitting beyond) and
with method "averaging" under each variant of its settings, in the same
worker. Up to the first averaged stretch both fly the same steps, so the
paired differences are the averaging's own error (and that of the chaos it
starts, where it hands back to the splitting). Per variant: core-s over the
default's, the share of flights that averaged and where they started, and
the quantiles of |E / E_default - 1|, ||L| / |L_default| - 1|, the angle
between the final L vectors, |f / f_default - 1| (f = |w| / 2 pi, which
also depends on the phase along the polhode), and the mean tumbling
difference. Rows go to --json.

    .venv/bin/python bench/averaging_calibration.py --size 0.01 --count 10 \\
        --variant averaging_impulse=0.03 --variant averaging_impulse=0.1,averaging_resonances=2
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from multiprocessing import get_context
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

FIELDS = ("outcome", "spin_frequency", "ejection_velocity", "tumbling_angle", "rotational_energy",
          "angular_momentum_x", "angular_momentum_y", "angular_momentum_z")
_CTX = {}


def _context(size, seed):
    from meteorot_ros.cli.kernel_bench import _config
    from meteorot_ros.population.meteoroid import WorkerContext
    key = (size, seed)
    if key not in _CTX:
        config = _config([size], ["diffuse", "specular"], seed, str(REPO / "shapes"))
        _CTX[key] = config, WorkerContext(config)
    return _CTX[key]


def fly(job):
    """One draw with the default and every variant: its row."""
    from meteorot_ros.physics.ejection import IntegratorSettings, Release, eject
    from meteorot_ros.population.meteoroid import draw_meteoroid
    size, seed, c, i, variants = job
    config, ctx = _context(size, seed)
    conf = ctx.configurations[c]
    d = draw_meteoroid(config.seed, c, i, len(ctx.shapes), ctx.samplers[conf.gas])
    body = ctx.body(d.shape_index, size)
    table = ctx.table(body)
    row = {"configuration": c, "index": i, "shape": body.name, "interaction": conf.interaction}
    methods = {"default": {}, **{f"v{k}": {"method": "averaging", **v}
                                 for k, v in enumerate(variants)}}
    for name, overrides in methods.items():
        diagnostics = {}
        start = time.process_time()
        state = eject(body, config.comet, ctx.gas[conf.gas], conf.interaction,
                      Release(d.r_au, d.true_anomaly), np.array(d.attitude),
                      settings=IntegratorSettings.from_overrides(overrides), table=table,
                      diagnostics=diagnostics)
        row[name] = {"core_s": time.process_time() - start,
                     **{f: getattr(state, f) for f in FIELDS},
                     **{k: v for k, v in diagnostics.items() if k.startswith("averaged")}}
    return row


def _quantiles(x):
    x = np.asarray(x)
    return f"{np.median(x):.1e} / {np.quantile(x, 0.9):.1e} / {x.max():.1e}"


def summary(rows, variants) -> str:
    lines = []
    ok = [r for r in rows if r["default"]["outcome"] == "ejected"]
    base = sum(r["default"]["core_s"] for r in rows)
    for k, variant in enumerate(variants):
        name = f"v{k}"
        pairs = [r for r in ok if r[name]["outcome"] == "ejected"]
        a = lambda r, m: np.array([r[m][f"angular_momentum_{c}"] for c in "xyz"])
        de = [abs(r[name]["rotational_energy"] / r["default"]["rotational_energy"] - 1)
              for r in pairs]
        dl = [abs(np.linalg.norm(a(r, name)) / np.linalg.norm(a(r, "default")) - 1)
              for r in pairs]
        ang = [math.degrees(math.acos(min(1.0, a(r, name) @ a(r, "default")
                                          / np.linalg.norm(a(r, name))
                                          / np.linalg.norm(a(r, "default"))))) for r in pairs]
        df = [abs(r[name]["spin_frequency"] / r["default"]["spin_frequency"] - 1) for r in pairs]
        dt = np.mean([r[name]["tumbling_angle"] - r["default"]["tumbling_angle"] for r in pairs])
        used = [r for r in pairs if r[name]["averaged_stretches"] > 0]
        entry = np.median([r[name]["averaged_from"] for r in used]) if used else math.nan
        cost = sum(r[name]["core_s"] for r in rows) / base
        lines.append(
            f"{json.dumps(variant)}: cost {cost:.3f} x default; averaged {len(used)}/{len(pairs)}"
            f" (median start {entry:.2f} Rc)\n    |dE| {_quantiles(de)}   |d|L|| "
            f"{_quantiles(dl)}   L angle [deg] {_quantiles(ang)}   |df| {_quantiles(df)}"
            f"   (median / 90 % / max); tumbling {dt:+.3f} deg")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", type=float, default=0.01)
    parser.add_argument("--count", type=int, default=10, help="draws per interaction")
    parser.add_argument("--first", type=int, default=0, help="index of the first draw")
    parser.add_argument("--variant", action="append", default=[],
                        help="averaging settings, e.g. averaging_impulse=0.03 (repeatable)")
    parser.add_argument("--seed", type=int, default=2014)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    from meteorot_ros.cli.kernel_bench import parse_variant
    variants = [parse_variant(v) for v in args.variant] or [{}]
    jobs = [(args.size, args.seed, c, i, variants) for i in range(args.first,
                                                                  args.first + args.count)
            for c in range(2)]
    fly(jobs[0][:4] + ([{"max_steps": 200, **v} for v in variants],))     # compile first
    with get_context("spawn").Pool(args.workers) as pool:
        rows = pool.map(fly, jobs, chunksize=1)
    print(f"D = {args.size:g} m, {len(rows)} draws")
    print(summary(rows, variants))
    if args.json:
        Path(args.json).write_text(json.dumps({"variants": variants, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
