#!/usr/bin/env python3
"""Parallel efficiency of `meteorot campaign` on W workers (a benchmark, not a test).

Runs the same campaign three times into fresh folders -- in-process (the
serial executor), on 1 worker process and on W worker processes -- after a
warm-up that builds the drag direction tables of every shape drawn, and
reports

    efficiency = T(serial) / (W T(W processes))        (end to end)
    efficiency = T(1 process) / (W T(W processes))     (same start-up costs)
    CPU-time efficiency = CPU(1 process) / CPU(W processes)

The wall-clock figures need W otherwise idle cores: the script prints the
share of the W cores its workers actually got, and the load average.

It also checks that the W-process results equal the serial ones bit for
bit (all columns but wall_time). By default the campaign is one
configuration (M2002-050, diffuse, D = 1 cm) on 2P/Encke over a generated
library of 3 x 4 rough rocks; --shapes uses another library (e.g. shapes/).

    .venv/bin/python bench/bench_campaign.py --workers 2 --per-config 48
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def generated_library(root: Path, per_set: int, subdivisions: int) -> Path:
    from meteorot_ros.shape_library.reference_bodies import perturbed_icosphere_mesh
    for k, name in enumerate(("clay", "fragments", "gravel")):
        (root / name).mkdir(parents=True, exist_ok=True)
        for j in range(per_set):
            perturbed_icosphere_mesh(seed=100 * k + j, subdivisions=subdivisions,
                                     roughness=0.2).export(root / name / f"{name}{j:02d}.stl")
    return root


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--per-config", type=int, default=48)
    parser.add_argument("--size", type=float, default=0.01, help="D [m]")
    parser.add_argument("--gas-model", default="M2002-050")
    parser.add_argument("--interaction", default="diffuse")
    parser.add_argument("--rtol", type=float, default=1e-8,
                        help="integrator tolerance (default 1e-8: ~1 s per ejection)")
    parser.add_argument("--shapes", default=None, help="shape library (default: generated)")
    parser.add_argument("--subdivisions", type=int, default=3,
                        help="icosphere subdivisions of the generated rocks (3: 1280 facets)")
    parser.add_argument("--batch-size", type=int, default=2)
    parser.add_argument("--json", default=None, help="also write the figures to this file")
    args = parser.parse_args(argv)

    from meteorot_ros.population.campaign import run_campaign
    from meteorot_ros.population.config_file import parse_config
    from meteorot_ros.population.meteoroid import WorkerContext
    from meteorot_ros.population.results_store import ResultsStore

    work = Path(tempfile.mkdtemp(prefix="bench_campaign_"))
    try:
        shapes = Path(args.shapes) if args.shapes else generated_library(
            work / "shapes", 4, args.subdivisions)
        raw = {
            "name": "bench", "seed": 4242, "per_config": args.per_config,
            "gas_models": [args.gas_model], "interactions": [args.interaction],
            "sizes": [args.size], "shapes": {"directory": str(shapes)},
            "integrator": {"rtol": args.rtol}, "statistics": {"bootstrap": 0},
            "table_cache": str(work / "tables"),
        }
        config = parse_config(raw, "bench")
        # warm-up: build (and cache on disk) the direction table of every shape
        t0 = time.perf_counter()
        ctx = WorkerContext(config)
        for k in range(len(ctx.shapes)):
            ctx.table(ctx.body(k, args.size))
        warm = time.perf_counter() - t0
        run_campaign(config, work / "jit", per_config=1, progress=False, report=False)
        print(f"warm-up: {len(ctx.shapes)} direction tables + JIT in {warm:.1f} s")

        def timed(label, **kwargs):
            out = work / label
            t = time.perf_counter()
            run = run_campaign(config, out, progress=False, report=False,
                                  batch_size=args.batch_size, **kwargs)
            elapsed = time.perf_counter() - t
            frame = ResultsStore(out).read()
            print(f"{label:>12}: {run.simulated} meteoroids in {elapsed:7.2f} s "
                  f"({run.simulated / elapsed:.3f} /s; integration "
                  f"{frame['wall_time'].sum():.1f} s CPU)")
            return elapsed, frame.drop(columns="wall_time")

        t_serial, serial = timed("serial")
        # W = 1 in a process pool: the same start-up (spawn, imports, tables) as W > 1
        t_one, _, cpu_one = _timed_pool(config, work / "one_process", args.batch_size, 1)
        t_many, many, cpu_many = _timed_pool(config, work / f"{args.workers}_processes",
                                             args.batch_size, args.workers)
        identical = serial.equals(many)
        figures = {
            "workers": args.workers, "meteoroids": args.per_config,
            "t_serial_s": t_serial, "t_one_process_s": t_one, "t_workers_s": t_many,
            "efficiency_vs_serial": t_serial / (args.workers * t_many),
            "efficiency_vs_one_process": t_one / (args.workers * t_many),
            # the same work's CPU seconds on 1 and on W processes: < 1 means parallel
            # overhead; wall-clock efficiency below it means the cores were shared
            "cpu_efficiency": cpu_one / cpu_many,
            "worker_cpu_share": cpu_many / (args.workers * t_many),
            "identical_results": bool(identical), "cpu_count": os.cpu_count(),
            "load_average": os.getloadavg(),
        }
        print(f"parallel efficiency on {args.workers} workers: "
              f"{100 * figures['efficiency_vs_serial']:.1f} % against the serial run, "
              f"{100 * figures['efficiency_vs_one_process']:.1f} % against 1 worker process; "
              f"CPU-time efficiency {100 * figures['cpu_efficiency']:.1f} % (workers got "
              f"{100 * figures['worker_cpu_share']:.0f} % of {args.workers} cores); "
              f"results identical to serial: {identical}; load average "
              f"{', '.join(f'{x:.2f}' for x in figures['load_average'])} on "
              f"{os.cpu_count()} CPUs")
        if args.json:
            Path(args.json).write_text(json.dumps(figures, indent=2) + "\n")
        return 0 if identical else 1
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _timed_pool(config, out, batch_size, workers):
    from meteorot_ros.population.campaign import plan_batches
    from meteorot_ros.population.executors import execute_processes
    from meteorot_ros.population.results_store import ResultsStore
    import resource
    label = out.name
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    # workers=1 would pick the serial executor: call the process executor directly
    store = ResultsStore(out)
    batches = plan_batches(config, config.per_config, {}, batch_size)
    store.write_manifest({"name": config.name, "fingerprint": config.fingerprint(),
                          "per_config": config.per_config, "config": config.as_dict()})
    execute_processes(config, batches, workers, store.write_batch)
    elapsed = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    frame = store.read()
    # CPU share: how much of W cores the workers actually got (others' load shows here)
    print(f"{label:>12}: {len(frame)} meteoroids in {elapsed:7.2f} s "
          f"({len(frame) / elapsed:.3f} /s; integration {frame['wall_time'].sum():.1f} s; "
          f"workers' CPU {cpu:.1f} s = {100 * cpu / (workers * elapsed):.0f} % of {workers} "
          f"core(s))")
    return elapsed, frame.drop(columns="wall_time"), cpu


if __name__ == "__main__":
    sys.exit(main())
