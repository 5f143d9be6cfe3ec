"""Run (or resume) a Monte Carlo campaign into a folder.

`run_campaign(config, out_dir)` checks the folder against the campaign's
fingerprint (`population.config`), records the configuration and the code
that runs it (`config.code_identity`) in campaign.json, plans the missing
meteoroids in batches, runs them on an executor (`population.executors`:
serial, local processes or Dask) and stores every finished batch as it
comes (`population.results_store`). A
killed run resumes where it stopped: the next call reads which part files
exist and schedules exactly the missing meteoroids, so it loses and
duplicates nothing. Resuming into a folder that holds a different campaign
-- another configuration, shape library, integrator setting (defaults
included) or physics kernel -- is refused, naming what differs; only
`per_config` may grow. When every meteoroid is done the report is written
(`population.report`).

The pieces: `config` (CampaignConfig, fingerprint), `config_file` (reading
and validating campaign files), `meteoroid` (seeds, draws, WorkerContext),
`results_store`, `executors`, and `report`.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from .config import (ID_STRIDE, CampaignConfig, code_identity, fingerprint_differences,
                     fingerprint_digest)
from .errors import CampaignError
from .executors import execute_dask, execute_processes, execute_serial
from .results_store import RESULTS_SCHEMA, Batch, ResultsStore

MAX_BATCH = 16


@dataclass
class CampaignRun:
    """What one `run_campaign` call did."""

    out_dir: Path
    total: int                      # meteoroids wanted (configurations x per_config)
    already_done: int               # found in the folder at the start
    simulated: int                  # run by this call
    batches: int
    wall_time: float                # [s]
    executor: str
    report: dict = field(default_factory=dict)


def plan_batches(config: CampaignConfig, per_config: int, done: dict[int, set],
                 batch_size: int) -> list[Batch]:
    """Contiguous runs of missing meteoroids, at most batch_size each, interleaved."""
    per_conf = []
    for conf in config.configurations():
        have = done.get(conf.index, set())
        runs, start = [], None
        for i in range(per_config + 1):
            missing = i < per_config and i not in have
            if missing and start is None:
                start = i
            if start is not None and (not missing or i - start == batch_size):
                runs.append(Batch(conf.index, start, i))
                start = i if missing else None
        per_conf.append(runs)
    # round-robin over configurations: expensive sizes spread over the run
    out = []
    for k in range(max((len(r) for r in per_conf), default=0)):
        out.extend(r[k] for r in per_conf if k < len(r))
    return out


def count_below(done: dict[int, set], per_config: int) -> int:
    """How many of the meteoroids `done` (configuration -> indices) are below per_config."""
    return sum(len({i for i in indices if i < per_config}) for indices in done.values())


def checkpointed(config: CampaignConfig, out_dir, per_config: int | None = None
                 ) -> tuple[int, int]:
    """(meteoroids checkpointed in out_dir, meteoroids the campaign there wants).

    The wanted number per configuration is the larger of `per_config` (default
    the file's) and the folder's, as `run_campaign` records it.
    """
    store = ResultsStore(out_dir)
    wanted = config.per_config if per_config is None else int(per_config)
    done = {}
    if store.exists():
        wanted = max(wanted, int(store.read_manifest().get("per_config", 0)))
        done = store.completed()
    return count_below(done, wanted), len(config.configurations()) * wanted


def auto_batch_size(missing: int, workers: int) -> int:
    return int(max(1, min(MAX_BATCH, math.ceil(missing / max(1, 8 * workers)))))


def check_resumable(store: ResultsStore, manifest: dict, fingerprint: dict) -> None:
    """Refuse to extend results made under another fingerprint, naming what differs."""
    old = manifest.get("fingerprint", {})
    if old == fingerprint:
        return
    if old.get("kernel") != fingerprint["kernel"]:
        raise CampaignError(
            f"{store.root} holds results of campaign {manifest.get('name')!r} made "
            f"by physics kernel {old.get('kernel', {'dynamics': 1})} (this is "
            f"{fingerprint['kernel']}): their trajectories differ, so they cannot "
            f"be extended; use another --out folder")
    keys = sorted(k for k in set(old) | set(fingerprint) if old.get(k) != fingerprint.get(k))
    details = fingerprint_differences(old, fingerprint)
    hint = ""
    if set(old.get("integrator", {})) < set(fingerprint["integrator"]):
        hint = (" (this folder's campaign.json records only the integrator settings its "
                "file overrode, so the defaults its results were made with are unknown)")
    raise CampaignError(
        f"{store.root} holds campaign {manifest.get('name')!r} with a different "
        f"configuration ({', '.join(keys)} differ): {'; '.join(details)} "
        f"(folder -> this campaign){hint}; use another --out folder")


def check_results_schema(store: ResultsStore, manifest: dict) -> None:
    """Refuse to add rows of another results schema to a folder's part files."""
    schema = int(manifest.get("results_schema", 1))
    if schema != RESULTS_SCHEMA and store.batches():
        raise CampaignError(
            f"{store.root} holds results of schema {schema} (written before the "
            f"release_direction_x/y/z columns existed); this version writes schema "
            f"{RESULTS_SCHEMA}, and one folder never mixes the two: its flights are the "
            f"same, so rerun the campaign into another --out folder (meteorot report "
            f"still reads this one, with release direction +x)")


def _open_manifest(store: ResultsStore, config: CampaignConfig, fingerprint: dict,
                   per_config: int) -> dict:
    """campaign.json for this call: checked against the folder's, then rewritten."""
    if store.exists():
        manifest = store.read_manifest()
        check_resumable(store, manifest, fingerprint)
        check_results_schema(store, manifest)
        manifest["per_config"] = max(int(manifest.get("per_config", 0)), per_config)
    else:
        manifest = {"name": config.name, "fingerprint": fingerprint, "per_config": per_config}
    manifest["fingerprint_sha256"] = fingerprint_digest(fingerprint)
    # which code wrote to the folder: one entry per change of it
    runs = manifest.setdefault("code", [])
    identity = {**code_identity(), "kernel": fingerprint["kernel"]}
    if not runs or runs[-1] != identity:
        runs.append(identity)
    manifest["results_schema"] = RESULTS_SCHEMA
    manifest["config"] = {**config.as_dict(), "per_config": manifest["per_config"]}
    manifest["configurations"] = [
        {"index": c.index, "gas_model": c.gas.name, "interaction": c.interaction,
         "size": c.size} for c in config.configurations()]
    store.write_manifest(manifest)
    return manifest


def _execute(config, batches, workers, scheduler, on_done) -> None:
    if not batches:
        return
    if scheduler:
        execute_dask(config, batches, scheduler, on_done)
    elif workers > 1:
        execute_processes(config, batches, workers, on_done)
    else:
        execute_serial(config, batches, on_done)


def _check_arguments(config: CampaignConfig, per_config, workers) -> tuple[int, int]:
    per_config = config.per_config if per_config is None else int(per_config)
    if not 0 < per_config < ID_STRIDE:
        raise CampaignError(f"--per-config must be in 1..{ID_STRIDE - 1}, got {per_config!r}")
    workers = int(workers)
    if workers < 1:
        raise CampaignError(f"--workers must be >= 1, got {workers!r}")
    return per_config, workers


def run_campaign(config: CampaignConfig, out_dir, *, per_config: int | None = None,
                 workers: int = 1, scheduler: str | None = None, progress: bool = True,
                 batch_size: int | None = None, report: bool = True,
                 stop_after_batches: int | None = None) -> CampaignRun:
    """Run (or resume) a campaign into `out_dir`; write the report at the end.

    `stop_after_batches` ends the call after that many batches (tests, partial runs).
    """
    from tqdm import tqdm

    per_config, workers = _check_arguments(config, per_config, workers)
    store = ResultsStore(out_dir)
    started = time.perf_counter()
    shapes = config.shape_paths()
    if not shapes:
        raise CampaignError(f"campaign {config.name}: the shape library is empty")
    fingerprint = config.fingerprint(shapes)
    with store.lock():
        _open_manifest(store, config, fingerprint, per_config)
        store.clean_temporaries()
        done = store.completed()
        total = len(config.configurations()) * per_config
        already = count_below(done, per_config)
        size = batch_size or config.batch_size or auto_batch_size(total - already, workers)
        batches = plan_batches(config, per_config, done, size)[:stop_after_batches]
        executor = ("dask" if scheduler else "processes" if workers > 1 else "serial")
        bar = tqdm(total=total, initial=already, unit="meteoroid", disable=not progress,
                   desc=config.name, dynamic_ncols=True, smoothing=0.05, file=sys.stderr)
        simulated = 0

        def on_done(batch, rows):
            nonlocal simulated
            store.write_batch(batch, rows)
            simulated += len(rows)
            bar.update(len(rows))

        try:
            _execute(config, batches, workers, scheduler, on_done)
        finally:
            bar.close()
        run = CampaignRun(Path(out_dir), total, already, simulated, len(batches),
                          time.perf_counter() - started, executor)
    if report and already + simulated >= total:
        from .report import write_report     # figures (matplotlib) only when needed
        run.report = write_report(out_dir)
    return run
