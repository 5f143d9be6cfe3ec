"""Helpers of the ROS tests (imported by conftest.py and the test modules).

Every process these tests start runs
- inside a private network namespace with only `lo` up (`unshare --net`),
  when the host allows it; otherwise with the loopback/SHM-only Fast DDS
  profile (both: `meteorot_ros.ros.dds`);
- with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a fresh ROS_DOMAIN_ID
  claimed for this test session (`meteorot run` claims its own per run).
The pytest process itself never joins DDS.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from meteorot_ros.ros import dds  # noqa: E402

HERE = Path(__file__).resolve().parent
DATA = ROOT / "test" / "data"

# the small, fast, seeded population of these tests (1 cm, M2002-050,
# diffuse, at the default integrator tolerance, pinned so that the golden
# data does not move with a change of the default)
TEST_SETTINGS = {
    "simulator.gas_model": "M2002-050",
    "simulator.interaction": "diffuse",
    "simulator.size": "0.01",
    "simulator.rtol": "1.0e-6",
    "simulator.sample_interval": "120.0",
    "simulator.markers": "true",
    "simulator.marker_triangles": "120",
    "simulator.workers": "1",
    "statistics.n_bootstrap": "200",
    "statistics.summary_period": "0.5",
    # bag log times in wall time, as the replay tests' timing expects (a run's
    # default is simulation time: test_comets.py checks it)
    "statistics.use_sim_time": "false",
}
TEST_SEED = 7
TEST_COUNT = 4


def wrap(command):
    """`command` inside a private network namespace when available."""
    command = [str(c) for c in command]
    return dds.netns_command(command) if dds.netns_available() else command


def run_isolated(command, env, *, timeout=180, check=True, cwd=None):
    result = subprocess.run(wrap(command), env=env, capture_output=True, text=True,
                            timeout=timeout, cwd=cwd or ROOT)
    if check and result.returncode != 0:
        raise AssertionError(f"{' '.join(map(str, command))} -> {result.returncode}\n"
                             f"stdout:\n{result.stdout[-4000:]}\nstderr:\n{result.stderr[-4000:]}")
    return result


def meteorot_run_command(out: Path, rock: Path, *extra, count=TEST_COUNT, seed=TEST_SEED,
                         timeout=240) -> list:
    """The `meteorot run` command line of the test population into `out`."""
    settings = [f"--set={k}={v}" for k, v in TEST_SETTINGS.items()]
    return [str(c) for c in (
        sys.executable, HERE / "cli_main.py", "run", "--output", out, "--count", count,
        "--seed", seed, f"--set=simulator.shape={rock}", *settings, "--no-plots", "--quiet",
        "--timeout", timeout - 20, *extra)]


def meteorot_run(out: Path, env, rock: Path, *extra, count=TEST_COUNT, seed=TEST_SEED,
                 timeout=240):
    """`meteorot run` of the test population into `out`; the CompletedProcess."""
    command = meteorot_run_command(out, rock, *extra, count=count, seed=seed, timeout=timeout)
    return run_isolated(command, env, timeout=timeout)


def load_summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def same(a, b) -> bool:
    """Equality of summaries and records, with NaN equal to NaN."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b
