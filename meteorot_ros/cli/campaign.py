"""`meteorot campaign CONFIG`: run or resume a Monte Carlo campaign.

Runs every configuration of the campaign file (gas models x interactions x
sizes) with N meteoroids each, appending the results to
DIR/results.parquet/ batch by batch with a progress bar (rate, ETA). A
killed run resumes where it stopped on the next call with the same DIR.
When every meteoroid is done the report (summary.json, table.md/.csv,
figures) is written; see `meteorot report`.

Ctrl-C (SIGINT) or SIGTERM (`kill PID`) stops the run at once: the
workers are killed, and a serial run stops within one compiled call of a
flight (`physics.ejection.CHUNK_STEPS` steps). The batches that were running are discarded, every
finished batch stays checkpointed, and the command says how many meteoroids
are kept and exits with 128 + the signal's number (130, 143). Workers whose
coordinator is killed outright (SIGKILL) exit at once too.
"""

from __future__ import annotations

import contextlib
import signal
import sys
from pathlib import Path

from . import CommandError
from .options import check_option


class Stopped(KeyboardInterrupt):
    """The campaign was stopped by signal `signum`."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextlib.contextmanager
def _stop_on_sigterm():
    """SIGTERM raises `Stopped` in the main thread, as SIGINT raises KeyboardInterrupt."""
    def handler(signum, frame):
        raise Stopped(signum)
    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def register(subparsers):
    parser = subparsers.add_parser(
        "campaign", help="run or resume a Monte Carlo campaign (config/table1.yaml, presets)",
        description=__doc__.split("\n\n", 1)[1] if "\n\n" in __doc__ else None)
    parser.add_argument("config", help="campaign file (YAML), e.g. config/table1.yaml")
    parser.add_argument("--per-config", type=int, default=None, metavar="N",
                        help="meteoroids per configuration (default: the file's per_config)")
    parser.add_argument("--workers", type=int, default=1, metavar="W",
                        help="local worker processes (default 1: in this process)")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="campaign folder (default: out/<campaign name>)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="run on a Dask distributed cluster at ADDRESS "
                             "(e.g. tcp://127.0.0.1:8786) instead of local processes")
    parser.add_argument("--batch-size", type=int, default=None, metavar="B",
                        help="meteoroids per checkpointed batch (default: automatic)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--no-report", action="store_true",
                        help="do not write the report at the end")
    parser.set_defaults(func=run)
    return parser


def _resolve_config(name: str) -> Path:
    path = Path(name)
    if path.is_file():
        return path
    from meteorot_ros.resources import config_directory
    for candidate in (config_directory() / name, config_directory() / f"{name}.yaml"):
        if candidate.is_file():
            return candidate
    raise CommandError(f"campaign file {name}: no such file")


def check_node_ranges(config, source) -> None:
    """The campaign's sizes, density and comet within the ranges of the
    simulator's parameters of the same name (CommandError naming the key)."""
    for k, size in enumerate(config.sizes):
        check_option(f"{source}: sizes[{k}]", size, "size")
    check_option(f"{source}: meteoroid.density", config.density, "density")
    for key, parameter in (("radius", "comet_radius"), ("mass", "comet_mass"),
                           ("perihelion_au", "perihelion_au"),
                           ("semi_major_axis_au", "semi_major_axis_au")):
        check_option(f"{source}: comet.{key}", getattr(config.comet, key), parameter)


def run(args) -> int:
    from meteorot_ros.population.campaign import checkpointed, run_campaign
    from meteorot_ros.population.config_file import load_config

    if args.batch_size is not None and args.batch_size < 1:
        raise CommandError(f"--batch-size must be >= 1, got {args.batch_size!r}")
    check_option("--workers", args.workers, "workers")
    path = _resolve_config(args.config)
    config = load_config(path)
    check_node_ranges(config, path)
    out = Path(args.out) if args.out else Path("out") / config.name
    try:
        with _stop_on_sigterm():
            result = run_campaign(config, out, per_config=args.per_config,
                                  workers=args.workers, scheduler=args.scheduler,
                                  progress=not args.no_progress,
                                  batch_size=args.batch_size, report=not args.no_report)
    except KeyboardInterrupt as stop:
        signum = getattr(stop, "signum", signal.SIGINT)
        kept, wanted = checkpointed(config, out, args.per_config)
        print(f"meteorot campaign: stopped by {signal.Signals(signum).name}: {kept} of "
              f"{wanted} meteoroids checkpointed in {out}; the running batches were "
              f"discarded; rerun the same command to resume", file=sys.stderr)
        return 128 + int(signum)
    done = result.already_done + result.simulated
    print(f"campaign {config.name}: {done}/{result.total} meteoroids in {out} "
          f"({result.simulated} run now on {result.executor}, "
          f"{result.already_done} found, {result.wall_time:.1f} s)")
    if result.report:
        summary = result.report
        print(f"report: {out / 'summary.json'}, {out / 'table.md'}, {out / 'table.csv'}, "
              f"{len([f for f in summary['files'] if f.endswith('.png')])} figures")
        for interaction, fit in summary["fits"].items():
            print(f"  fit {interaction}: xi0 = {fit['xi0']:.4g}, beta = {fit['beta']:.4g} "
                  f"({fit['n_points']} configurations)")
    return 0
