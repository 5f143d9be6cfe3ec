"""The simulator's integrators: its population's MemberResults, integrated ahead.

A thread iterates meteoroids first_index, first_index + 1, ... (`count` 0:
no end), integrated by `workers` spawned processes (never forked: the node
is a DDS participant) through `population.executors.bounded_pool`, or in
this process with one worker, and puts them, in index order, into a bounded
queue that the emitter loop reads without waiting (`peek`, `take`). An
error of the integrators is handed over in the queue and raised by `peek`.
"""

from __future__ import annotations

import itertools
import queue
import threading
import time

from meteorot_ros.ros.population_member import integrate_member


def member_results(params: dict, indices, heliocentric=None):
    """MemberResults of `indices`, in index order. `heliocentric()`, called as
    each integration starts (it may wait), gives the comet state it starts
    from (None: the orbit draw's)."""
    workers = int(params["workers"])
    state = heliocentric or (lambda: None)
    if workers <= 1:
        for index in indices:
            yield integrate_member(params, index, state())
        return
    from meteorot_ros.population.executors import bounded_pool
    tasks = ((index, (params, index, state())) for index in indices)
    for _, result in bounded_pool(integrate_member, tasks, workers, in_flight=2 * workers,
                                  ordered=True):
        yield result


class IntegratorFeed:
    """MemberResults in index order from a started integrator thread."""

    def __init__(self, params: dict, stop: threading.Event, heliocentric=None):
        self.params = params
        self._heliocentric = heliocentric
        self._stop = stop
        self._queue = queue.Queue(maxsize=max(8, 4 * int(params["workers"])))
        self._peeked = None
        self.thread = threading.Thread(target=self._feed, name="integrators", daemon=True)
        self.thread.start()

    def _feed(self) -> None:
        first, count = int(self.params["first_index"]), int(self.params["count"])
        indices = range(first, first + count) if count > 0 else itertools.count(first)
        results = member_results(self.params, indices, self._heliocentric)
        try:
            for result in results:
                while not self._stop.is_set():
                    try:
                        self._queue.put(result, timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if self._stop.is_set():
                    return
        except BaseException as exc:       # handed to the loop, which reports it
            self._queue.put(exc)
        finally:
            results.close()

    def wait_ready(self, timeout: float) -> None:
        """Until the first meteoroid is integrated (or the integrators failed)."""
        deadline = time.monotonic() + timeout
        while self._queue.empty() and self.thread.is_alive() and time.monotonic() < deadline:
            time.sleep(0.02)

    def peek(self):
        """The next MemberResult if integrated by now, else None."""
        if self._peeked is None:
            try:
                self._peeked = self._queue.get_nowait()
            except queue.Empty:
                return None
        if isinstance(self._peeked, BaseException):
            raise self._peeked
        return self._peeked

    def take(self):
        """The MemberResult `peek` returned; the next one is peeked afresh."""
        result, self._peeked = self._peeked, None
        return result

    def join(self, timeout: float) -> None:
        self.thread.join(timeout)
