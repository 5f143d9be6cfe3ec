"""Where a campaign's batches run: in this process, a local process pool, Dask.

Every executor calls `on_done(batch, rows)` in the coordinating process for
each finished batch; only the coordinator writes results. `bounded_pool`
is the one local process pool of the package (the campaign and the ROS
simulator node both use it): spawned workers (never forked: a DDS
participant must not be copied), a bounded number of tasks in flight, and
pending work cancelled when the consumer stops early or fails.
"""

from __future__ import annotations

import sys
from collections import deque

from .config import CampaignConfig
from .meteoroid import run_batch, worker_context


def bounded_pool(function, tasks, workers: int, *, in_flight: int, ordered: bool,
                 initializer=None, initargs=()):
    """Yield (key, function(*args)) for the (key, args) of `tasks` on `workers` processes.

    At most `in_flight` tasks are submitted ahead of the consumer. `ordered`:
    results come in task order (else as they complete). Tasks not started
    when the consumer stops (an exception, or closing the generator) are
    cancelled.
    """
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    context = multiprocessing.get_context("spawn")
    todo = iter(tasks)
    pending = deque()                    # (future, key), in submission order
    with ProcessPoolExecutor(max_workers=workers, mp_context=context,
                             initializer=initializer, initargs=initargs) as pool:
        def fill():
            while len(pending) < in_flight:
                item = next(todo, None)
                if item is None:
                    return
                key, args = item
                pending.append((pool.submit(function, *args), key))
        try:
            fill()
            while pending:
                if ordered:
                    future, key = pending.popleft()
                    result = future.result()
                    fill()
                    yield key, result
                    continue
                finished, _ = wait([f for f, _ in pending], return_when=FIRST_COMPLETED)
                done = [(f, k) for f, k in pending if f in finished]
                for entry in done:
                    pending.remove(entry)
                for future, key in done:
                    yield key, future.result()
                fill()
        except BaseException:
            for future, _ in pending:
                future.cancel()
            # A running task cannot be cancelled, and leaving the `with` waits
            # for it (a 1 mm batch runs for minutes): stop the worker processes,
            # so an interrupt ends the run now. Their results were not yet
            # checkpointed, so a resume reruns them. (concurrent.futures has
            # no public way to stop its workers before Python 3.14.)
            for process in list((getattr(pool, "_processes", None) or {}).values()):
                process.terminate()
            pool.shutdown(wait=False, cancel_futures=True)
            raise


# --- the campaign's executors ------------------------------------------------------------

def execute_serial(config: CampaignConfig, batches, on_done) -> None:
    for batch in batches:
        on_done(batch, run_batch(config, batch.configuration, list(batch.indices)))


_WORKER_CONFIG: CampaignConfig | None = None


def _init_worker(config: CampaignConfig, path: list[str]):
    global _WORKER_CONFIG
    for entry in reversed(path):
        if entry not in sys.path:
            sys.path.insert(0, entry)
    _WORKER_CONFIG = config
    worker_context(config)           # load samplers before the first task


def _run_batch_task(configuration, indices):
    return run_batch(_WORKER_CONFIG, configuration, indices)


def execute_processes(config: CampaignConfig, batches, workers: int, on_done) -> None:
    """`workers` local processes; a bounded number of batches in flight."""
    tasks = ((batch, (batch.configuration, list(batch.indices))) for batch in batches)
    for batch, rows in bounded_pool(_run_batch_task, tasks, workers, in_flight=4 * workers,
                                    ordered=False, initializer=_init_worker,
                                    initargs=(config, list(sys.path))):
        on_done(batch, rows)


def execute_dask(config: CampaignConfig, batches, address: str, on_done) -> None:
    """A Dask distributed cluster at `address` (tcp://host:port)."""
    import uuid
    from distributed import Client, as_completed
    token = uuid.uuid4().hex[:12]
    with Client(address, timeout="30s") as client:
        remote_config = client.scatter(config, broadcast=True)
        futures = {}
        for batch in batches:
            future = client.submit(run_batch, remote_config, batch.configuration,
                                   list(batch.indices), pure=False,
                                   key=f"meteorot-{config.name}-{batch.filename}-{token}")
            futures[future] = batch
        try:
            for future in as_completed(futures):
                on_done(futures[future], future.result())
        except BaseException:
            client.cancel(list(futures))
            raise
