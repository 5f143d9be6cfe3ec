"""The integrators' paired test over stored kernel-bench runs, as one markdown table.

Each input is a `bench/bench_kernels.py --json` file, or a file of more
variants flown later on the same draws (the same keys: methods, yardstick,
rows). Methods are matched by their settings, rows by (size, configuration,
index). Per size and method: the mean over flights of core-s per ejection
over the frozen yardstick measured in the run that timed it (so runs on
machines of different speed pool), the speed-up over the
default DOP853 as a ratio of those ratios, and the paired test against the
reference (`kernel_bench.criteria`). `bench/kernel_accuracy_report.py` runs it.
"""

from __future__ import annotations

import json
from pathlib import Path

from .kernel_bench import GOALS, _paired

# the goals in core-s hold on the machine whose yardstick read 0.174 core-s
GOAL_YARDSTICK = 0.174


def _label(name, settings) -> str:
    """A method's key across runs: its settings, numbers as floats (a variant on
    the command line gives 20 where a resolved record gives 20.0)."""
    if name in ("ref", "dop853"):
        return name
    return json.dumps({k: float(v) if isinstance(v, (int, float)) and not isinstance(v, bool)
                       else v for k, v in settings.items()}, sort_keys=True)


def _settings(name, data) -> dict:
    """A method's settings, every one by name: those the run resolved when it
    recorded them ("resolved"), else its overrides on this version's defaults,
    read as they were flown: "ref" and "dop853" are DOP853 all the way (runs
    made while that was the default recorded them without the method), and the
    averaging flew DOP853 inside splitting_radius before it flew the splitting
    from the surface by default."""
    from meteorot_ros.physics.ejection import IntegratorSettings
    if "resolved" in data:
        return dict(data["resolved"][name])
    overrides = dict(data["methods"][name])
    if name in ("ref", "dop853"):
        overrides = {"method": "dop853", **overrides}
    if overrides.get("method") == "averaging":
        overrides.setdefault("surface_steps_per_rotation", 0.0)
    return IntegratorSettings.from_overrides(overrides).resolved()


def _draws(data) -> tuple:
    """Which draws a run's (configuration, index) pairs name: its seed (runs that
    did not record one drew with 2014) and sizes (the configuration list is gas
    model x interaction x size)."""
    return (data.get("seed", 2014),) + tuple(sorted({row["size"] for row in data["rows"]}))


def merge(paths):
    """rows keyed by (size, draws, configuration, index), methods by their settings;
    each flight's cost also over the yardstick of the run that timed it."""
    rows, methods = {}, {}
    for path in paths:
        data = json.loads(Path(path).read_text())
        yard = sum(data["yardstick"]) / len(data["yardstick"])
        resolved = {n: _settings(n, data) for n in data["methods"]}
        labels = {n: _label(n, resolved[n]) for n in data["methods"]}
        for name, label in labels.items():
            methods.setdefault(label, {"settings": resolved[name]})
        for row in data["rows"]:
            key = (row["size"], _draws(data), row["configuration"], row["index"])
            # (a flight of a method this run did not record, e.g. the reference
            # it was paired with, is a dict too, and is left to its own run)
            merged = rows.setdefault(key, {k: v for k, v in row.items()
                                           if k not in labels and not isinstance(v, dict)})
            for name, label in labels.items():
                if name in row and label not in merged:
                    merged[label] = {**row[name], "over_yardstick": row[name]["core_s"] / yard}
    return list(rows.values()), methods


def describe(settings: dict) -> str:
    """A method in words: steps per rotation inside / beyond the switch radius (the
    settings a run recorded, on this version's defaults)."""
    from meteorot_ros.physics.ejection import IntegratorSettings
    resolved = IntegratorSettings.from_overrides(settings)
    if resolved.method == "dop853":
        return f"DOP853 rtol {resolved.rtol:g}"
    r, n = resolved.splitting_radius, resolved.steps_per_rotation
    surface = resolved.surface_steps_per_rotation
    if surface > 0:
        text = f"graded splitting: {surface:g} per rotation inside {r:g} Rc, {n:g} beyond"
    elif r <= 1.0:
        text = f"splitting from the surface, {n:g} per rotation"
    else:
        text = f"DOP853 to {r:g} Rc, splitting beyond, {n:g} per rotation"
    if resolved.method == "averaging":
        text += (f"; averaged beyond {resolved.averaging_radius:g} Rc where eps < "
                 f"{resolved.averaging_impulse:g} (resonances to order "
                 f"{resolved.averaging_resonances}, separatrix x{resolved.averaging_separatrix:g})")
    return text


def table(rows, methods) -> str:
    out = ["| D | method | n (ejected by both) | core-s per ejection over the yardstick "
           "| speed-up over DOP853 1e-6 "
           "| mean log10(f / f_ref) | v_ej: mean (median) | tumbling [deg] | KS p: f, v, tumbling, "
           "L-flow | paired test |", "|" + "---|" * 10]
    for size in sorted({r["size"] for r in rows}):
        sub = [r for r in rows if r["size"] == size]
        for name, m in methods.items():
            have = [r for r in sub if name in r]
            if not have:
                continue
            ratio = sum(r[name]["over_yardstick"] for r in have) / len(have)
            # DOP853 at rtol 1e-6 on the same flights, where the runs flew it
            old = [r["dop853"]["over_yardstick"] for r in have if "dop853" in r]
            speed_up = (f"{sum(old) / len(old) / ratio:.2f}x" if len(old) == len(have)
                        else "not flown")
            p = {} if name == "ref" else _paired(have, name)
            cells = [f"{size * 1000:g} mm" if size < 0.01 else f"{size * 100:g} cm",
                     describe(m["settings"]),
                     f"{len(have)} ({p.get('n', len(have))})",
                     f"{ratio:.4f} (goal {GOALS[size] / GOAL_YARDSTICK:.4f})",
                     speed_up]
            if name == "ref":
                out.append("| " + " | ".join(cells + ["reference"] + [""] * 4) + " |")
                continue
            ks = p["ks_p"]
            failed = [k for k, ok in p["criteria"].items() if not ok]
            cells += [f"{p['mean_log10_f']:+.4f} +- {p['se_log10_f']:.4f}",
                      f"{100 * p['mean_dv']:+.2f} +- {100 * p['se_dv']:.2f} % "
                      f"({100 * p['median_dv']:+.3f} %)",
                      f"{p['mean_dtumble']:+.2f} +- {p['se_dtumble']:.2f}",
                      ", ".join(f"{ks[k]:.2f}" for k in ("spin_frequency", "ejection_velocity",
                                                        "tumbling_angle", "l_flow_angle")),
                      "met" if not failed else "missed: " + ", ".join(failed)]
            out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)
