"""population/executors.py: the one bounded process pool."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from meteorot_ros.population.executors import bounded_pool

REPO = Path(__file__).resolve().parents[2]


def _nap(seconds: float) -> float:
    time.sleep(seconds)
    return seconds


def test_results_come_in_task_order_when_ordered():
    tasks = [(k, (0.01 * (3 - k),)) for k in range(4)]
    got = list(bounded_pool(_nap, tasks, 2, in_flight=3, ordered=True))
    assert [k for k, _ in got] == [0, 1, 2, 3]
    assert sorted(r for _, r in got) == sorted(a[0] for _, a in tasks)


def test_an_interrupt_stops_running_tasks_at_once():
    # two tasks that would run for a minute are in flight when the consumer
    # is interrupted: neither leaving the pool nor the interpreter's exit
    # (concurrent.futures joins its workers at exit) may wait for them
    script = textwrap.dedent("""
        import time
        from meteorot_ros.population.executors import bounded_pool
        if __name__ == "__main__":
            tasks = [(0, (0.0,)), (1, (60.0,)), (2, (60.0,)), (3, (60.0,))]
            pool = bounded_pool(time.sleep, tasks, 2, in_flight=3, ordered=False)
            assert next(pool) == (0, None)
            time.sleep(0.5)                       # the two long tasks are running
            try:
                pool.throw(KeyboardInterrupt)
            except KeyboardInterrupt:
                print("interrupted", flush=True)
    """)
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    started = time.monotonic()
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0 and "interrupted" in done.stdout, done.stderr
    assert time.monotonic() - started < 30.0
