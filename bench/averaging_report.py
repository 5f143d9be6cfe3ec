#!/usr/bin/env python3
"""The averaged far field's own error on the paired-test draws.

Input: `bench/bench_kernels.py --json` files of runs that flew method
"averaging" variants and the splitting flown the same way outside the
averaged stretches (the same near field: e.g. `method=splitting,
surface_steps_per_rotation=20` beside today's averaging), on the same draws.
Up to its first averaged stretch an averaging flight takes that flight's
steps exactly, so the difference between the two is the averaging's error
alone. Per size and
averaging variant it prints: the share of flights that averaged; over those
flights the quantiles of |f / f_default - 1| (f = |w| / 2 pi at 25 Rc, which
also carries the phase along the polhode the averaging does not follow), of
|v_ej / v_default - 1|, of the tumbling and L-flow angle differences; and the
issue's paired test with the default as the reference.

    .venv/bin/python bench/averaging_report.py docs/studies/averaging/averaging_*.json \
        --plot docs/studies/averaging/averaging_errors.png

Where a run has no such splitting, the averaging is held against today's
default, with another near field: the difference then holds the chaos of
the surface too, not the averaging alone, and its lines say so.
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


def _get(rows, method, field):
    return np.array([r[method][field] for r in rows])


def _near_field(settings: dict) -> dict:
    return {k: v for k, v in settings.items() if k != "method" and not k.startswith("averaging")}


def partner(data, name) -> tuple:
    """(the splitting flown as averaging variant `name` flies it outside its averaged
    stretches -- the same near field -- or else today's default, True if so).
    Runs that recorded their resolved settings are matched by those."""
    from meteorot_ros.cli.kernel_report import _settings
    mine = _near_field(_settings(name, data))
    for other in data["methods"]:
        settings = _settings(other, data)
        if settings["method"] == "splitting" and _near_field(settings) == mine:
            return other, True
    return next(n for n, s in data["methods"].items() if s == {"method": "splitting"}), False


def averaged_flights(data, name):
    """(partner's name, rows ejected by both, rows of flights that averaged)."""
    default, _ = partner(data, name)
    both = [r for r in data["rows"] if r[default]["outcome"] == "ejected"
            and r[name]["outcome"] == "ejected"]
    return default, both, [r for r in both if r[name].get("averaged_stretches", 0) > 0]


def report(data) -> list[str]:
    from meteorot_ros.cli.kernel_bench import _paired
    lines = []
    for name, settings in data["methods"].items():
        if settings.get("method") != "averaging":
            continue
        rows = data["rows"]
        size = rows[0]["size"]
        default, both, used = averaged_flights(data, name)
        get = _get
        same_near_field = partner(data, name)[1]
        near_field = {} if same_near_field else _near_field(settings)
        df = get(used, name, "spin_frequency") / get(used, default, "spin_frequency") - 1
        dv = get(used, name, "ejection_velocity") / get(used, default, "ejection_velocity") - 1
        dt = get(used, name, "tumbling_angle") - get(used, default, "tumbling_angle")
        dl = get(used, name, "l_flow_angle") - get(used, default, "l_flow_angle")
        start = get(used, name, "averaged_from") if used else np.array([np.nan])
        paired = _paired([{**r, "ref": r[default]} for r in rows], name)
        failed = [k for k, ok in paired["criteria"].items() if not ok]
        ks = paired["ks_p"]
        lines.append(
            (f"(another near field than the default's, {json.dumps(near_field)}: the lines "
             f"below hold its chaos too)\n" if near_field else "") +
            f"D = {size:g} m, {json.dumps(settings)}: {len(used)} of {len(both)} flights "
            f"averaged ({100 * len(used) / len(both):.0f} %), first stretch from a median "
            f"{np.median(start):.1f} Rc (10-90 %: {np.quantile(start, 0.1):.1f}-"
            f"{np.quantile(start, 0.9):.1f})\n"
            f"  averaged flights against {json.dumps(data['methods'][default])}, median / 90 % /"
            f" max: |df/f| "
            f"{_quantiles(df)}; |dv/v| {_quantiles(dv)}; |d tumbling| [deg] {_quantiles(dt)};"
            f" |d L-flow| [deg] {_quantiles(dl)}\n"
            f"  paired test, that as reference (n = {paired['n']}): log10 f "
            f"{paired['mean_log10_f']:+.4f} +- {paired['se_log10_f']:.4f}; v_ej "
            f"{100 * paired['mean_dv']:+.3f} %; tumbling {paired['mean_dtumble']:+.3f} deg; KS p "
            + ", ".join(f"{ks[k]:.2f}" for k in ("spin_frequency", "ejection_velocity",
                                                "tumbling_angle", "l_flow_angle"))
            + "; " + ("met" if not failed else "missed: " + ", ".join(failed)))
    return lines


def plot(datas, out) -> None:
    """Two panels per run's method "averaging" (default settings only): the
    distribution of |f / f_splitting - 1| over the averaged flights (against
    `partner`), and where
    their first averaged stretch began."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    for data in datas:
        name = next((n for n, s in data["methods"].items() if s == {"method": "averaging"}),
                    None)
        if name is None:
            continue
        default, both, used = averaged_flights(data, name)
        size = data["rows"][0]["size"]
        df = np.abs(_get(used, name, "spin_frequency") / _get(used, default, "spin_frequency")
                    - 1)
        df = np.sort(np.maximum(df, 1e-8))
        label = (f"D = {size * 1000:g} mm" if size < 0.01 else f"D = {size * 100:g} cm") + (
            f" ({len(used)} of {len(both)} averaged)")
        left.plot(df, np.arange(1, len(df) + 1) / len(df), label=label)
        start = np.sort(_get(used, name, "averaged_from"))
        right.plot(start, np.arange(1, len(start) + 1) / len(both), label=label)
    left.set(xscale="log", xlabel="|f / f_splitting - 1| at 25 Rc (averaged flights; the "
             "splitting flown with the same near field)",
             ylabel="cumulative fraction", title="the averaging's own error in f")
    right.set(xlabel="z where the first averaged stretch began [Rc]",
              ylabel="fraction of all flights", title="where flights go averaged")
    for axes in (left, right):
        axes.grid(alpha=0.3)
        axes.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)


def main(argv=None) -> int:
    import argparse
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", help="bench/bench_kernels.py --json files")
    parser.add_argument("--plot", default=None, help="write the figure here (PNG)")
    args = parser.parse_args(argv)
    datas = [json.loads(Path(path).read_text()) for path in args.runs]
    for data in datas:
        print("\n".join(report(data)))
    if args.plot:
        plot(datas, args.plot)
        print(f"written: {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
