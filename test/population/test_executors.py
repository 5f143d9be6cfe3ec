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


NAPPER = textwrap.dedent("""
    import os, time
    from pathlib import Path

    def nap(marker, seconds):
        Path(marker).write_text(str(os.getpid()))
        time.sleep(seconds)
""")


def test_an_interrupt_stops_running_tasks_at_once(tmp_path):
    # two tasks that would run for an hour are in flight when the consumer
    # is interrupted: neither leaving the pool nor the interpreter's exit
    # (concurrent.futures joins its workers at exit) may wait for them. Their
    # start is read (each writes a marker), not assumed after a sleep; the
    # subprocess timeout only bounds a hang: waiting for the tasks would take
    # an hour, far beyond it on any machine
    (tmp_path / "napper.py").write_text(NAPPER)
    script = textwrap.dedent("""
        import sys, time
        from pathlib import Path
        from napper import nap
        from meteorot_ros.population.executors import bounded_pool
        if __name__ == "__main__":
            markers = [Path(sys.argv[1]) / f"task-{k}" for k in range(4)]
            tasks = [(k, (str(m), 3600.0 if k else 0.0)) for k, m in enumerate(markers)]
            pool = bounded_pool(nap, tasks, 2, in_flight=3, ordered=False)
            assert next(pool) == (0, None)
            while not (markers[1].is_file() and markers[2].is_file()):
                time.sleep(0.02)                  # until the two long tasks are running
            try:
                pool.throw(KeyboardInterrupt)
            except KeyboardInterrupt:
                print("interrupted", flush=True)
    """)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(tmp_path), str(REPO), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, "-c", script, str(tmp_path)], env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and "interrupted" in done.stdout, done.stderr
