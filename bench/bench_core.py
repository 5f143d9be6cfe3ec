"""Benchmark of the physics core: `meteorot bench` as a script.

    .venv/bin/python bench/bench_core.py [--count N] [--library-shapes N] [--out bench.json]

Prints ejections per core-second for D = 1 mm, 1 cm, 10 cm at r = 0.33 and
1 AU (M2002-050, diffuse, shadowing on) on the generated rock and on library
shapes, each also as a ratio against a baseline measured in the same process
(a frozen copy of the first release's right-hand side), and the cost of one
force/torque evaluation (direct facet sum vs direction table).
"""

import sys

from meteorot_ros.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
