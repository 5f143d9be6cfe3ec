"""`meteorot run`'s two stages, each with its own progress bar (tqdm).

1. `prepare_tables`: the direction table of every shape the population draws,
   found (shipped with the package in tables/, or in the cache) or built now.
2. `Progress`: the simulation, meteoroid by meteoroid, fed by the simulators'
   log lines (or the composed nodes).
"""

from __future__ import annotations

import re
import sys
import threading
import time
from pathlib import Path


def prepare_tables(sim: dict, *, quiet: bool = False) -> dict:
    """Stage 1 of a run: the direction table of every shape the population draws,
    found (shipped with the package, or cached) or built now on `workers`
    processes, with a progress bar; the simulators then only load them."""
    from tqdm import tqdm

    from meteorot_ros.population import tables
    from meteorot_ros.resources import table_search_folders
    from meteorot_ros.ros.simulator_node import campaign_config
    config = campaign_config(sim)
    shapes = [("custom", Path(sim["shape"]))] if sim["shape"] else config.shape_paths()
    indices = tables.needed_shapes(config.seed, int(sim["configuration"]),
                                   int(sim["first_index"]), int(sim["count"]), len(shapes))
    started = time.monotonic()
    with tqdm(total=len(indices), desc="  direction tables", unit="shape", disable=quiet,
              file=sys.stdout, dynamic_ncols=True) as bar:
        def on_table(name, source):
            bar.set_postfix_str(f"{name}: {source}", refresh=False)
            bar.update(1)
        try:
            counts = tables.prepare(
                shapes, indices, size=float(sim["size"]), density=config.density,
                shadowing=config.shadowing, resolution=config.settings().table_resolution,
                cache_dir=config.table_cache, search=table_search_folders(),
                workers=max(1, int(sim["workers"])), on_table=on_table)
        except ValueError as exc:      # a mesh that is no closed body, say
            from meteorot_ros.cli import CommandError, user_error_types
            if not isinstance(exc, user_error_types()):
                raise                  # a fault of the code, not of the parameters
            raise CommandError(f"parameters simulator.shape_sets / shapes_directory / "
                               f"shape: {exc}") from None
        bar.set_postfix_str(", ".join(f"{k} {v}" for k, v in counts.items() if v))
    if not quiet:
        print(f"  direction tables of {len(indices)} shapes ready after "
              f"{time.monotonic() - started:.1f} s "
              f"({', '.join(f'{v} {k}' for k, v in counts.items() if v)})", flush=True)
    return counts


class Progress:
    """The simulation stage's progress bar, fed by the simulators' logs (or the
    composed nodes): meteoroids done, outcomes, rate and time left."""

    PATTERN = re.compile(r"meteoroid (\d+): (\w+),.*\[(\d+)/(\d+)\]")

    def __init__(self, total: int, quiet: bool):
        from tqdm import tqdm
        self.total = total
        self.quiet = quiet
        self.done = 0
        self.outcomes = {}
        self._lock = threading.Lock()
        self._bar = tqdm(total=total, desc="  simulating", unit="meteoroid", disable=quiet,
                         file=sys.stdout, dynamic_ncols=True)

    def record(self, outcome: str):
        with self._lock:
            self.done += 1
            self.outcomes[outcome] = self.outcomes.get(outcome, 0) + 1
            self._bar.set_postfix_str(", ".join(f"{k} {v}" for k, v in
                                                sorted(self.outcomes.items())), refresh=False)
            self._bar.update(1)

    def finish(self):
        self._bar.close()
