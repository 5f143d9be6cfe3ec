"""Stopping `meteorot campaign` with a signal (population/executors, cli/campaign).

A real campaign runs in its own process group with 2 workers: 1 cm
meteoroids that finish in a second or two and 1 mm meteoroids whose flights
(to 100 Rc at rtol 1e-8: each one compiled call that holds the GIL) run for
far longer than the test waits (without the workers' parent-death signal
they outlived a killed coordinator by 13 s here). A serial run is
signalled in the middle of a 1 mm flight to 300 Rc (without the chunked
compiled calls of `physics.ejection` it stopped only after 24 s). Once some 1 cm
batches are checkpointed, the coordinator (or its whole group) is signalled.
What must hold: the command ends within seconds, not after the running
flights; it says how many meteoroids are checkpointed, and that number is
what the folder holds; no worker outlives it; the folder resumes.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml

from meteorot_ros.population.campaign import run_campaign
from meteorot_ros.population.config_file import load_config
from meteorot_ros.population.results_store import RESULTS_DIR

REPO = Path(__file__).resolve().parents[2]
STOP_WITHIN = 15.0      # s from the signal to the command's exit (a 1 mm flight: minutes)


@pytest.fixture(scope="module")
def signal_library(tmp_path_factory, write_library):
    """One shape per set (seeds 0, 1, 2), and a table cache of its own."""
    root = write_library(tmp_path_factory.mktemp("signal-shapes"), [(0,), (1,), (2,)])
    return root, tmp_path_factory.mktemp("signal-tables")


def _campaign_file(library, sizes, outer_radius=100.0, rtol=1e-8) -> Path:
    root, tables = library
    raw = {
        "name": "signals", "seed": 5, "per_config": 40,
        "gas_models": ["M2002-050"], "interactions": ["diffuse"],
        "sizes": sizes, "shapes": {"directory": str(root)},
        # DOP853 all the way: flights long enough to be caught mid-flight
        "integrator": {"method": "dop853", "rtol": rtol, "outer_radius": outer_radius},
        "table_cache": str(tables),
    }
    path = root / f"signals-{len(sizes)}-{outer_radius:g}-{rtol:g}.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


@pytest.fixture(scope="module")
def campaign_file(signal_library):
    """1 cm and 1 mm: finished batches while long flights run."""
    return _campaign_file(signal_library, [0.01, 0.001])


def _workers(pid: int) -> list[int]:
    """The multiprocessing workers among the children of process `pid`."""
    found = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            children = (task / "children").read_text().split()
        except OSError:
            continue
        for child in map(int, children):
            try:
                command = Path(f"/proc/{child}/cmdline").read_bytes()
            except OSError:
                continue
            if b"multiprocessing" in command and b"resource_tracker" not in command:
                found.append(child)
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _start(campaign_file, out, workers=2):
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    # a shell's background job starts with SIGINT ignored: give the campaign
    # the default, as a terminal does
    return subprocess.Popen(
        [sys.executable, "-m", "meteorot_ros.cli", "campaign", str(campaign_file),
         "--workers", str(workers), "--batch-size", "1", "--no-progress", "--out", str(out)],
        env=env, cwd=REPO, start_new_session=True, stderr=subprocess.PIPE,
        stdout=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _wait_for_parts(proc, out, count: int, workers_wanted=2) -> list[int]:
    """Wait until `count` part files exist and the workers run; their pids."""
    results = out / RESULTS_DIR
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        workers = _workers(proc.pid)
        if len(workers) == workers_wanted and results.is_dir() and \
                len(list(results.glob("part-*.parquet"))) >= count:
            return workers
        time.sleep(0.05)
    proc.kill()
    raise AssertionError(f"the campaign did not get going: {proc.communicate()}")


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _wait_gone(pids, within: float) -> list[int]:
    deadline = time.monotonic() + within
    while time.monotonic() < deadline and any(map(_alive, pids)):
        time.sleep(0.05)
    return [p for p in pids if _alive(p)]


@pytest.mark.parametrize("signum, whole_group, workers", [
    (signal.SIGTERM, False, 2),       # kill PID
    (signal.SIGTERM, True, 2),        # a service manager stopping the group
    (signal.SIGINT, True, 2),         # Ctrl-C in a terminal
    (signal.SIGINT, True, 1),         # a serial run: in the middle of a 1 mm flight
])
def test_a_signal_stops_the_campaign_at_once_and_keeps_every_finished_batch(
        signal_library, campaign_file, tmp_path, signum, whole_group, workers):
    out = tmp_path / "run"
    if workers == 1:
        # 1 mm to 300 Rc: the first flight takes about 28 CPU-seconds here;
        # signalled 8 CPU-seconds after the start (about 4 into the flight),
        # the run stops within one chunk of compiled steps, not at its end
        campaign_file = _campaign_file(signal_library, [0.001], 300.0)
    proc = _start(campaign_file, out, workers=workers)
    try:
        if workers > 1:
            pids = _wait_for_parts(proc, out, 3)
        else:
            pids = []
            while proc.poll() is None and _cpu_seconds(proc.pid) < 8.0:
                time.sleep(0.05)
        signalled = time.monotonic()
        if whole_group:
            os.killpg(proc.pid, signum)
        else:
            os.kill(proc.pid, signum)
        stdout, stderr = proc.communicate(timeout=120)
        took = time.monotonic() - signalled
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 128 + signum, stderr
    assert took < STOP_WITHIN, f"took {took:.1f} s to stop"
    assert not _wait_gone(pids, 30.0), "a worker outlived the campaign"   # bounds a hang
    assert "Traceback" not in stderr, stderr
    parts = sorted((out / RESULTS_DIR).glob("part-*.parquet"))
    name = signal.Signals(signum).name
    wanted = 80 if workers > 1 else 40
    assert f"stopped by {name}: {len(parts)} of {wanted} meteoroids checkpointed in {out}" \
        in stderr
    assert "rerun the same command to resume" in stderr
    assert (3 if workers > 1 else 0) <= len(parts) < wanted
    assert all(len(pd.read_parquet(p)) == 1 for p in parts)
    # the lock is free and the folder is this campaign's: a resume plans the rest
    again = run_campaign(load_config(campaign_file), out, batch_size=1, progress=False,
                         report=False, stop_after_batches=0)
    assert again.already_done == len(parts) and again.simulated == 0


def test_workers_exit_at_once_when_their_coordinator_is_killed(signal_library, tmp_path):
    # SIGKILL cannot be handled. The workers are killed while they fly 1 mm
    # meteoroids to 1000 Rc at rtol 1e-10 (each flight minutes of CPU here, so
    # whatever the machine's speed they are in the middle of a flight, not
    # between batches, once both have used 8 CPU-s): they must not go on
    # computing batches nobody will store. (Which mechanism ends them is the
    # next test's business: a flight's compiled calls are short chunks, so the
    # parent watch alone would do here.)
    out = tmp_path / "run"
    proc = _start(_campaign_file(signal_library, [0.001], 1000.0, rtol=1e-10), out)
    try:
        deadline = time.monotonic() + 300
        workers = []
        while time.monotonic() < deadline and proc.poll() is None:
            workers = _workers(proc.pid)
            if len(workers) == 2 and min(map(_cpu_seconds, workers)) > 8.0:
                break
            time.sleep(0.1)
        assert len(workers) == 2 and proc.poll() is None, proc.communicate()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)      # not communicate(): the workers hold its pipes open
        assert not _wait_gone(workers, 5.0), "a worker outlived its killed coordinator"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        for pid in _workers(proc.pid):
            os.kill(pid, signal.SIGKILL)
    assert proc.returncode == -signal.SIGKILL


# a task that holds the GIL in a compiled call which never returns (pause(2)
# through ctypes.PyDLL, which keeps the GIL), after writing its pid to `marker`:
# no Python code of the worker, its parent watch included, can run again, so
# only the parent-death signal can end it
_GIL_HOLDER = textwrap.dedent("""
    import ctypes, os
    from pathlib import Path

    def hold_the_gil_forever(marker):
        Path(marker).write_text(str(os.getpid()))
        ctypes.PyDLL(None).pause()
""")

_COORDINATOR = textwrap.dedent("""
    import sys
    from gil_holder import hold_the_gil_forever
    from meteorot_ros.population.executors import bounded_pool
    if __name__ == "__main__":
        markers = sys.argv[1:]
        tasks = ((k, (marker,)) for k, marker in enumerate(markers))
        for _ in bounded_pool(hold_the_gil_forever, tasks, len(markers),
                              in_flight=len(markers), ordered=False):
            pass
""")


def test_a_worker_stuck_in_a_compiled_call_dies_with_its_killed_coordinator(tmp_path):
    # The precondition is read, not assumed: each worker wrote its marker and
    # then entered a call that, by construction, never gives the GIL back on
    # any machine. With the parent-death signal disabled
    # (executors._die_with_parent) this test fails: the workers live on.
    (tmp_path / "gil_holder.py").write_text(_GIL_HOLDER)
    markers = [tmp_path / f"worker-{k}.pid" for k in range(2)]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(tmp_path), str(REPO), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen([sys.executable, "-c", _COORDINATOR, *map(str, markers)],
                            env=env, cwd=tmp_path, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    pids = []
    try:
        deadline = time.monotonic() + 300          # bounds a hang, nothing else
        while time.monotonic() < deadline and proc.poll() is None and \
                not all(m.is_file() and m.read_text() for m in markers):
            time.sleep(0.05)
        assert proc.poll() is None, proc.communicate()
        pids = [int(m.read_text()) for m in markers]
        assert sorted(pids) == sorted(_workers(proc.pid))   # the workers, in the call
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)
        assert not _wait_gone(pids, 5.0), "a worker outlived its killed coordinator"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        for pid in pids:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
    assert proc.returncode == -signal.SIGKILL
