"""Run several commands at the same time (inside the test's one network
namespace, so that they share one loopback and can discover each other).

    python scenario_parallel.py '[["cmd", "arg", ...], ...]'

Prints a JSON report: per command its exit status, start and end times
(monotonic, s) and the tails of its stdout and stderr; exit 1 if any failed.
"""

import json
import subprocess
import sys
import time


def main():
    commands = json.loads(sys.argv[1])
    procs = []
    for command in commands:
        procs.append((time.monotonic(), subprocess.Popen(
            command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)))
    report = []
    for started, proc in procs:
        out, err = proc.communicate(timeout=300)
        report.append({"status": proc.returncode, "started": started, "ended": time.monotonic(),
                       "stdout": out[-3000:], "stderr": err[-3000:]})
    print(json.dumps(report))
    sys.exit(1 if any(r["status"] != 0 for r in report) else 0)


if __name__ == "__main__":
    main()
