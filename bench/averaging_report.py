#!/usr/bin/env python3
"""The averaged far field's own error on the paired-test draws.

Input: `bench/bench_kernels.py --json` files of runs that flew today's
default ("splitting", variant "") and method "averaging" variants on the
same draws (paired with a stored reference, `--reference`). Up to its first
averaged stretch an averaging flight takes the default's steps exactly, so
the difference between the two is the averaging's error alone. Per size and
averaging variant it prints: the share of flights that averaged; over those
flights the quantiles of |f / f_default - 1| (f = |w| / 2 pi at 25 Rc, which
also carries the phase along the polhode the averaging does not follow), of
|v_ej / v_default - 1|, of the tumbling and L-flow angle differences; and the
issue's paired test with the default as the reference.

    .venv/bin/python bench/averaging_report.py docs/studies/averaging/averaging_*.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def _quantiles(x) -> str:
    x = np.abs(np.asarray(x))
    if not len(x):
        return "-"
    return " / ".join(f"{v:.2g}" for v in (np.median(x), np.quantile(x, 0.9), x.max()))


def report(data) -> list[str]:
    from meteorot_ros.cli.kernel_bench import _paired
    methods = data["methods"]
    default = next(n for n, s in methods.items() if s == {"method": "splitting"})
    lines = []
    for name, settings in methods.items():
        if settings.get("method") != "averaging":
            continue
        rows = [r for r in data["rows"]]
        size = rows[0]["size"]
        both = [r for r in rows if r[default]["outcome"] == "ejected"
                and r[name]["outcome"] == "ejected"]
        used = [r for r in both if r[name].get("averaged_stretches", 0) > 0]
        get = lambda rs, m, f: np.array([r[m][f] for r in rs])
        df = get(used, name, "spin_frequency") / get(used, default, "spin_frequency") - 1
        dv = get(used, name, "ejection_velocity") / get(used, default, "ejection_velocity") - 1
        dt = get(used, name, "tumbling_angle") - get(used, default, "tumbling_angle")
        dl = get(used, name, "l_flow_angle") - get(used, default, "l_flow_angle")
        start = get(used, name, "averaged_from") if used else np.array([np.nan])
        paired = _paired([{**r, "ref": r[default]} for r in rows], name)
        failed = [k for k, ok in paired["criteria"].items() if not ok]
        ks = paired["ks_p"]
        lines.append(
            f"D = {size:g} m, {json.dumps(settings)}: {len(used)} of {len(both)} flights "
            f"averaged ({100 * len(used) / len(both):.0f} %), first stretch from a median "
            f"{np.median(start):.1f} Rc (10-90 %: {np.quantile(start, 0.1):.1f}-"
            f"{np.quantile(start, 0.9):.1f})\n"
            f"  averaged flights against the default, median / 90 % / max: |df/f| "
            f"{_quantiles(df)}; |dv/v| {_quantiles(dv)}; |d tumbling| [deg] {_quantiles(dt)};"
            f" |d L-flow| [deg] {_quantiles(dl)}\n"
            f"  paired test, the default as reference (n = {paired['n']}): log10 f "
            f"{paired['mean_log10_f']:+.4f} +- {paired['se_log10_f']:.4f}; v_ej "
            f"{100 * paired['mean_dv']:+.3f} %; tumbling {paired['mean_dtumble']:+.3f} deg; KS p "
            + ", ".join(f"{ks[k]:.2f}" for k in ("spin_frequency", "ejection_velocity",
                                                "tumbling_angle", "l_flow_angle"))
            + "; " + ("met" if not failed else "missed: " + ", ".join(failed)))
    return lines


def main(argv=None) -> int:
    paths = argv if argv is not None else sys.argv[1:]
    if not paths:
        print(__doc__, file=sys.stderr)
        return 2
    for path in paths:
        print("\n".join(report(json.loads(Path(path).read_text()))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
