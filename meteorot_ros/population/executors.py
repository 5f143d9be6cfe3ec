"""Where a campaign's batches run: in this process, a local process pool, Dask.

Every executor calls `on_done(batch, rows)` in the coordinating process for
each finished batch; only the coordinator writes results. `bounded_pool`
is the one local process pool of the package (the campaign and the ROS
simulator node both use it): spawned workers (never forked: a DDS
participant must not be copied), a bounded number of tasks in flight,
pending work cancelled when the consumer stops early or fails, and workers
that exit by themselves when the process that started them is gone (killed
by SIGKILL, or by a signal it does not handle), instead of finishing a
batch nobody will store.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections import deque

from .config import CampaignConfig
from .meteoroid import run_batch, worker_context


PARENT_POLL = 0.5       # s: how often a worker looks whether its parent still lives
PR_SET_PDEATHSIG = 1    # linux/prctl.h


def _die_with_parent() -> bool:
    """Ask Linux to SIGKILL this process when its parent dies; False elsewhere.

    This works while a compiled kernel holds the GIL for a whole flight,
    which the polling thread of `_watch_parent` cannot interrupt. (Linux
    sends it when the thread that started the worker ends: `bounded_pool`
    starts its workers in the thread that consumes it, which outlives them.)
    """
    if not sys.platform.startswith("linux"):
        return False
    import ctypes
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch_parent(parent: int) -> None:
    """Exit this worker process soon after process `parent` is gone.

    A dead parent's children are re-parented, so os.getppid() changes. The
    worker's running task is abandoned: its results could no longer be
    stored, and a resumed campaign reruns it. (Checked between bytecodes, so
    once the running compiled call of at most `ejection.CHUNK_STEPS` steps
    returns: the fallback where `_die_with_parent` is not available, and a
    check that the parent did not die before it was set.)
    """
    while os.getppid() == parent:
        time.sleep(PARENT_POLL)
    os._exit(1)


def _start_worker(parent: int, initializer, initargs) -> None:
    # SIGINT and SIGTERM (a Ctrl-C or a `kill` of the process group) are the
    # coordinator's to handle: it stops the workers itself (SIGKILL below),
    # so a worker never dies half-way and turns the stop into a broken pool
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    _die_with_parent()
    threading.Thread(target=_watch_parent, args=(parent,), name="meteorot-parent-watch",
                     daemon=True).start()
    if initializer is not None:
        initializer(*initargs)


def bounded_pool(function, tasks, workers: int, *, in_flight: int, ordered: bool,
                 initializer=None, initargs=()):
    """Yield (key, function(*args)) for the (key, args) of `tasks` on `workers` processes.

    At most `in_flight` tasks are submitted ahead of the consumer. `ordered`:
    results come in task order (else as they complete). When the consumer
    stops (an exception, or closing the generator) the workers are killed:
    running tasks are abandoned, tasks not started never run. Each worker
    exits by itself once this process is gone.
    """
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    context = multiprocessing.get_context("spawn")
    todo = iter(tasks)
    pending = deque()                    # (future, key), in submission order
    with ProcessPoolExecutor(max_workers=workers, mp_context=context,
                             initializer=_start_worker,
                             initargs=(os.getpid(), initializer, initargs)) as pool:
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
            # A running task cannot be cancelled, and leaving the `with` waits
            # for it (a 1 mm batch runs for minutes): kill the worker processes
            # (they ignore SIGTERM), so an interrupt ends the run now. Their
            # results were not yet checkpointed, so a resume reruns them.
            # (concurrent.futures has no public way to stop its workers before
            # Python 3.14.) The pool then fails every pending future itself;
            # cancelling them too would make its manager thread raise
            # InvalidStateError on the cancelled ones.
            processes = list((getattr(pool, "_processes", None) or {}).values())
            for process in processes:
                process.kill()
            if not processes:
                for future, _ in pending:
                    future.cancel()
            pool.shutdown(wait=False, cancel_futures=not processes)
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
