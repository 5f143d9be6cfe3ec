"""Paired re-flights of a committed study's draws under one changed cause.

The 1 mm shortfall study (docs/studies/shortfall.md): meteoroid i of a
configuration of a committed campaign folder (default studies/kernel4/...)
is drawn exactly as the campaign drew it and flown again with one thing
changed -- a variant -- so that each flight is paired with its committed
default flight. Variants:

  default            nothing changed (checks the pairing: equal to the bit)
  rk4:TOL:x          classical RK4, step doubling at tolerance TOL, local
  rk4:TOL:plain      extrapolation on (x) or off (plain), no projection
  table48            direction tables with twice the nodes per face edge
  outer50            the flight ends at 50 Rc instead of 25
  no_gravity         nucleus mass 1 kg (gravity off; the lift-off test too)
  co_rotating        starts co-rotating with the nucleus (P = 11.1 h, spin
                     axis normal to the release direction) instead of at rest
  facets_x4          every mesh subdivided once (4x the facets, same solid)

Rows go to a JSON-lines file as flights finish (a rerun of the same command
resumes it: nothing is lost to an interrupt); `--report` prints the paired
comparison of every variant in the file (`shortfall_report`).

  python bench/shortfall_study.py --study studies/kernel4/table1_mm \
      --gas M2002-050 --interaction diffuse --size 0.001 --count 300 \
      --variant rk4:1e-5:x --out docs/studies/shortfall/rows.jsonl
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import signal
import sys
import time
from multiprocessing import get_context
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

ENCKE_ROTATION_HOURS = 11.1     # 2P/Encke's rotation period (Fernandez et al. 2005)
SUBDIVIDED = Path.home() / ".cache" / "meteorot_ros" / "subdivided_shapes"
FIELDS = ("outcome", "spin_frequency", "ejection_velocity", "tumbling_angle", "l_flow_angle",
          "rotation_mode", "dynamic_inertia", "steps", "flight_time")


def variant_changes(name: str) -> dict:
    """What a variant changes: integrator overrides, comet overrides, extras."""
    if name.startswith("rk4:"):
        _, tolerance, mode = name.split(":")
        if mode not in ("x", "plain"):
            raise SystemExit(f"variant {name!r}: the mode must be x or plain")
        return {"integrator": {"method": "rk4", "rtol": float(tolerance),
                               "local_extrapolation": mode == "x"}}
    known = {"default": {}, "table48": {"integrator": {"table_resolution": 48}},
             "outer50": {"integrator": {"outer_radius": 50.0}},
             "no_gravity": {"comet": {"mass": 1.0}},
             "co_rotating": {"co_rotation_hours": ENCKE_ROTATION_HOURS},
             "facets_x4": {"subdivide": True}}
    if name not in known:
        raise SystemExit(f"unknown variant {name!r} (known: rk4:TOL:x, rk4:TOL:plain, "
                         f"{', '.join(known)})")
    return known[name]


def subdivided_shapes(shapes):
    """[(set, path)] of the library meshes subdivided once (written once, cached)."""
    import trimesh
    out = []
    for shape_set, path in shapes:
        target = SUBDIVIDED / shape_set / path.name
        if not target.exists():
            target.parent.mkdir(parents=True, exist_ok=True)
            mesh = trimesh.load(path, force="mesh", process=False)
            vertices, faces = trimesh.remesh.subdivide(mesh.vertices, mesh.faces)
            trimesh.Trimesh(vertices, faces, process=False).export(target)
        out.append((shape_set, target))
    return out


def _context(study: str, variant: str):
    from meteorot_ros.population.meteoroid import WorkerContext
    from meteorot_ros.population.report import load_campaign
    config, _, _ = load_campaign(study)
    changes = variant_changes(variant)
    if "integrator" in changes:
        config = dataclasses.replace(config, integrator=tuple(
            sorted({**dict(config.integrator), **changes["integrator"]}.items())))
    if "comet" in changes:
        config = dataclasses.replace(config, comet=dataclasses.replace(config.comet,
                                                                       **changes["comet"]))
    shapes = subdivided_shapes(config.shape_paths()) if changes.get("subdivide") else None
    return WorkerContext(config, shapes), changes


def _warm_up(ctx) -> None:
    """Load (or compile) the variant's kernels before any flight is timed."""
    import numpy as np
    from meteorot_ros.physics.ejection import Release, eject
    conf = ctx.configurations[0]
    body = ctx.body(0, conf.size)
    eject(body, ctx.config.comet, ctx.gas[conf.gas], conf.interaction, Release(1.0),
          np.array([0.0, 0.0, 0.0, 1.0]), settings=dataclasses.replace(ctx.settings,
                                                                       max_steps=20),
          table=ctx.table(body))


_WORKER = {}


def _fly(job):
    """One paired flight: (study, variant, c, i) -> its row."""
    import numpy as np
    from meteorot_ros.physics.ejection import Release, eject
    from meteorot_ros.population.meteoroid import draw_meteoroid
    study, variant, c, i = job
    if _WORKER.get("key") != (study, variant):
        _WORKER.update(key=(study, variant), context=_context(study, variant))
        _warm_up(_WORKER["context"][0])
    ctx, changes = _WORKER["context"]
    conf = ctx.configurations[c]
    draw = draw_meteoroid(ctx.config.seed, c, i, len(ctx.shapes), ctx.samplers[conf.gas])
    body = ctx.body(draw.shape_index, conf.size)
    table = ctx.table(body)
    motion = None
    if "co_rotation_hours" in changes:
        rate = 2.0 * math.pi / (changes["co_rotation_hours"] * 3600.0)
        # spin axis +z, release point +x: surface velocity rate Rc along +y
        motion = (np.array([0.0, rate * ctx.config.comet.radius, 0.0]),
                  np.array([0.0, 0.0, rate]))
    diagnostics = {}
    start = time.process_time()
    state = eject(body, ctx.config.comet, ctx.gas[conf.gas], conf.interaction,
                  Release(draw.r_au, draw.true_anomaly), np.array(draw.attitude),
                  shadowing=ctx.config.shadowing, settings=ctx.settings,
                  meteoroid_id=draw.meteoroid_id, seed=draw.seed, table=table,
                  diagnostics=diagnostics, initial_motion=motion)
    return {"variant": variant, "configuration": c, "index": i, "size": conf.size,
            "shape": body.name,
            "core_s": time.process_time() - start,
            **{f: getattr(state, f) for f in FIELDS}, **diagnostics}


def _prepare_table(job):
    """Build (or find cached) the direction table of shape k for a variant."""
    study, variant, _, k, size = job
    if _WORKER.get("key") != (study, variant):
        _WORKER.update(key=(study, variant), context=_context(study, variant))
    ctx, _ = _WORKER["context"]
    ctx.table(ctx.body(k, size))


def configuration_index(study: str, gas: str, interaction: str, size: float) -> int:
    from meteorot_ros.population.report import load_campaign
    config, _, _ = load_campaign(study)
    for conf in config.configurations():
        if (conf.gas.name, conf.interaction) == (gas, interaction) and math.isclose(conf.size,
                                                                                    size):
            return conf.index
    raise SystemExit(f"{study} has no configuration {gas} {interaction} {size} m")


def _done(out: Path, variant: str) -> set:
    if not out.exists():
        return set()
    rows = [json.loads(line) for line in out.read_text().splitlines() if line.strip()]
    return {(r["configuration"], r["index"]) for r in rows if r["variant"] == variant}


def run(args) -> None:
    c = configuration_index(args.study, args.gas, args.interaction, args.size)
    done = _done(args.out, args.variant)
    jobs = [(args.study, args.variant, c, i) for i in range(args.first, args.count)
            if (c, i) not in done]
    print(f"{args.variant}: configuration {c}, {len(jobs)} to fly ({len(done)} in "
          f"{args.out})", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    # SIGTERM ends the pool's workers with it (the with-block terminates them)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    started, core = time.perf_counter(), 0.0
    with get_context("spawn").Pool(args.workers) as pool, args.out.open("a") as sink:
        if jobs and args.variant in ("table48", "facets_x4"):
            # every shape's new table, built once on all workers before the flights
            count = len(_context(args.study, args.variant)[0].shapes)
            pool.map(_prepare_table, [(args.study, args.variant, c, k, args.size)
                                      for k in range(count)], chunksize=1)
            print(f"  {count} direction tables ready, {time.perf_counter() - started:.0f} s",
                  flush=True)
        for k, row in enumerate(pool.imap_unordered(_fly, jobs, chunksize=1), 1):
            sink.write(json.dumps(row) + "\n")
            sink.flush()
            core += row["core_s"]
            if k % max(1, len(jobs) // 20) == 0 or k == len(jobs):
                print(f"  {k}/{len(jobs)} flown, {time.perf_counter() - started:.0f} s, "
                      f"{core / k:.2f} core-s per flight", flush=True)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--study", default=str(ROOT / "studies/kernel4/table1_mm"))
    parser.add_argument("--gas", default="M2002-050")
    parser.add_argument("--interaction", default="diffuse")
    parser.add_argument("--size", type=float, default=0.001)
    parser.add_argument("--count", type=int, default=300, help="meteoroids 0..count-1")
    parser.add_argument("--first", type=int, default=0)
    parser.add_argument("--variant", default="default")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=ROOT / "docs/studies/shortfall/rows.jsonl")
    parser.add_argument("--report", action="store_true",
                        help="print the paired comparison of the rows in --out")
    args = parser.parse_args(argv)
    if args.report:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from shortfall_report import report
        print(report(args.out))
        return
    run(args)


if __name__ == "__main__":
    main()
