"""`meteorot bench --kernels`: old against new integrator on campaign draws.

Meteoroid i of each configuration (library shapes, M2002-050, the sizes and
interactions asked for) is drawn as a campaign draws it (`draw_meteoroid`:
shape, attitude, release), then flown in the same process, one method after
the other: the reference (DOP853 at rtol 1e-7), DOP853 at rtol 1e-6 (the
default before kernel 4) and each variant (overrides of today's default).
Per size: mean core-s per ejection (process CPU time) and its ratio to the
frozen yardstick (`benchmark.baseline_cost`, measured in each worker at its
start and after every YARDSTICK_EVERY draws); paired accuracy against the
reference: mean log10(f / f_ref) with its standard error, v_ej and
tumbling-angle differences, two-sample KS p for f, v_ej, tumbling and
L-flow angle. `bench/bench_kernels.py` is the script with every option.
"""

from __future__ import annotations

import json
import math
import time
from multiprocessing import get_context

from ..resources import shapes_directory

FIELDS = ("outcome", "spin_frequency", "ejection_velocity", "tumbling_angle", "l_flow_angle",
          "steps")
WARM_UP = {"max_steps": 200, "splitting_radius": 1.0}      # both kernels run in 200 steps
# (the averaging kernels are compiled by `AveragingLeg` before every such flight)
GOALS = {0.001: 0.28, 0.01: 0.04, 0.1: 0.01}      # the speed goals: mean core-s per ejection
# the yardstick is measured at a worker's start and after every YARDSTICK_EVERY
# draws, so that its mean sees the machine as the flights saw it: measured at
# the start and end only, it read 0.21-0.32 core-s within one run of two workers
YARDSTICK_EVERY = 10


def _config(sizes, interactions, seed, shapes):
    from meteorot_ros.population.config_file import parse_config
    raw = {"name": "bench_kernels", "seed": seed, "per_config": 1,
           "gas_models": ["M2002-050"], "interactions": list(interactions),
           "sizes": list(sizes), "shapes": {"directory": str(shapes)},
           "statistics": {"bootstrap": 0}}
    return parse_config(raw, "bench_kernels")


def _yardstick(ctx):
    from meteorot_ros.benchmark import baseline_cost
    body = ctx.body(0, 0.01)
    return baseline_cost(body, ctx.table(body))


def _work(job):
    """Fly the (configuration, index) pairs of `job` with every method; rows + yardstick."""
    from meteorot_ros.physics.ejection import IntegratorSettings
    from meteorot_ros.population.meteoroid import WorkerContext
    raw, pairs, methods = job
    config = _config(*raw)
    ctx = WorkerContext(config)
    settings = {name: IntegratorSettings.from_overrides(o) for name, o in methods.items()}
    for c, i in pairs[:1]:      # warm-up: kernels loaded (or compiled), not timed
        _fly(config, ctx, c, i, {n: IntegratorSettings.from_overrides({**o, **WARM_UP})
                                 for n, o in methods.items()})
    yard = [_yardstick(ctx)]
    rows = []
    for k, (c, i) in enumerate(pairs, 1):
        rows.append(_fly(config, ctx, c, i, settings))
        if k % YARDSTICK_EVERY == 0 or k == len(pairs):
            yard.append(_yardstick(ctx))
    return rows, yard


def _fly(config, ctx, c, i, settings):
    """Meteoroid (c, i) as a campaign draws it, flown with every settings; its row."""
    from meteorot_ros.physics.ejection import Release, eject
    from meteorot_ros.population.meteoroid import draw_meteoroid
    import numpy as np
    conf = ctx.configurations[c]
    draw = draw_meteoroid(config.seed, c, i, len(ctx.shapes), ctx.samplers[conf.gas])
    body = ctx.body(draw.shape_index, conf.size)
    table = ctx.table(body)
    row = {"configuration": c, "index": i, "size": conf.size,
           "interaction": conf.interaction, "shape": body.name}
    for name, s in settings.items():
        diagnostics = {}
        start = time.process_time()
        state = eject(body, config.comet, ctx.gas[conf.gas], conf.interaction,
                      Release(draw.r_au, draw.true_anomaly), np.array(draw.attitude),
                      settings=s, table=table, diagnostics=diagnostics)
        row[name] = {"core_s": time.process_time() - start,
                     **{f: getattr(state, f) for f in FIELDS},
                     **{k: v for k, v in diagnostics.items() if k.startswith("averaged")}}
    return row


def _paired(rows, name):
    import numpy as np
    from scipy.stats import ks_2samp
    ok = [r for r in rows if r["ref"]["outcome"] == "ejected" and r[name]["outcome"] == "ejected"]
    if len(ok) < 2:
        return {"n": len(ok)}
    get = lambda m, f: np.array([r[m][f] for r in ok])
    lf = np.log10(get(name, "spin_frequency") / get("ref", "spin_frequency"))
    dv = get(name, "ejection_velocity") / get("ref", "ejection_velocity") - 1.0
    dt = get(name, "tumbling_angle") - get("ref", "tumbling_angle")
    ks = {f: float(ks_2samp(get(name, f), get("ref", f)).pvalue)
          for f in ("spin_frequency", "ejection_velocity", "tumbling_angle", "l_flow_angle")}
    se = lambda x: float(x.std(ddof=1) / math.sqrt(len(x)))
    paired = {"n": len(ok), "mean_log10_f": float(lf.mean()), "se_log10_f": se(lf),
              "median_abs_log10_f": float(np.median(np.abs(lf))),
              "mean_dv": float(dv.mean()), "se_dv": se(dv), "median_dv": float(np.median(dv)),
              "max_abs_dv": float(np.abs(dv).max()),
              "mean_dtumble": float(dt.mean()), "se_dtumble": se(dt),
              "mean_abs_dtumble": float(np.abs(dt).mean()), "ks_p": ks}
    paired["criteria"] = criteria(paired)
    return paired


# the paired population test of a new integrator against the reference
BOUNDS = {"log10_f": 0.02, "log10_f_se": 3.0, "dv": 0.005, "dtumble": 0.3, "ks_p": 0.01}


def criteria(paired: dict) -> dict:
    """Each bound of the paired test, met (True) or not: mean log10(f / f_ref) within
    3 standard errors of zero and under 0.02 in size; mean v_ej / v_ref - 1 within
    0.5 %; mean tumbling difference within 0.3 deg; every KS p above 0.01."""
    m, se = paired["mean_log10_f"], paired["se_log10_f"]
    return {"log10_f": bool(abs(m) <= BOUNDS["log10_f_se"] * se and abs(m) < BOUNDS["log10_f"]),
            "v_ej": bool(abs(paired["mean_dv"]) <= BOUNDS["dv"]),
            "tumbling": bool(abs(paired["mean_dtumble"]) <= BOUNDS["dtumble"]),
            "ks": bool(min(paired["ks_p"].values()) > BOUNDS["ks_p"])}


def summarise(rows, methods, yardstick):
    out = []
    for size in sorted({r["size"] for r in rows}):
        sub = [r for r in rows if r["size"] == size]
        line = {"size": size, "n": len(sub), "methods": {}}
        for name in methods:
            cost = sum(r[name]["core_s"] for r in sub) / len(sub)
            averaged = [r for r in sub if r[name].get("averaged_stretches", 0) > 0]
            line["methods"][name] = {"mean_core_s": cost, "over_yardstick": cost / yardstick,
                                     "mean_steps": sum(r[name]["steps"] for r in sub) / len(sub),
                                     "averaged_share": len(averaged) / len(sub),
                                     **({} if name == "ref" else {"paired": _paired(sub, name)})}
        out.append(line)
    return out


def format_summary(summary, yardstick, methods):
    lines = [f"yardstick (1e6 first-release rhs): {yardstick:.3f} core-s (same run)"]
    for line in summary:
        size = line["size"]
        lines.append(f"\nD = {size:g} m, {line['n']} meteoroids "
                     f"(goal {GOALS.get(size, math.nan)} core-s per ejection)")
        for name in methods:
            m = line["methods"][name]
            text = (f"  {name:>10}: {m['mean_core_s']:.4f} core-s/ejection "
                    f"({m['over_yardstick']:.4f} x yardstick), {m['mean_steps']:.0f} steps")
            if m.get("averaged_share"):
                text += f", {100 * m['averaged_share']:.0f} % of flights averaged"
            p = m.get("paired")
            if p and p["n"] >= 2:
                ks = p["ks_p"]
                text += (f"\n              vs ref (n={p['n']}): log10 f {p['mean_log10_f']:+.4f}"
                         f" +- {p['se_log10_f']:.4f} (median |.| {p['median_abs_log10_f']:.4f});"
                         f" v_ej {100 * p['mean_dv']:+.3f} % (max {100 * p['max_abs_dv']:.3f} %);"
                         f" tumbling {p['mean_dtumble']:+.2f} deg (mean |.| "
                         f"{p['mean_abs_dtumble']:.2f}); KS p f {ks['spin_frequency']:.2f}"
                         f" v {ks['ejection_velocity']:.2f} tumbling {ks['tumbling_angle']:.2f}"
                         f" L-flow {ks['l_flow_angle']:.2f}")
                failed = [k for k, ok in p["criteria"].items() if not ok]
                text += ("\n              paired test: "
                         + (f"missed on {', '.join(failed)}" if failed else "met"))
            lines.append(text)
    return "\n".join(lines)


def parse_variant(text: str) -> dict:
    """'splitting_radius=1.3,steps_per_rotation=8' -> splitting overrides."""
    overrides = {}
    for item in filter(None, text.split(",")):
        key, value = (part.strip() for part in item.split("="))
        try:
            overrides[key] = int(value) if value.lstrip("-").isdigit() else float(value)
        except ValueError:
            overrides[key] = value          # a name, e.g. method=averaging
    return overrides


def attach_reference(rows, stored_rows):
    """Give each row the "ref" flight of the same draw in a stored run (the same
    sizes, seed and interactions: configuration and index name the same draw);
    ValueError if a draw is missing there or its shape differs."""
    stored = {(r["configuration"], r["index"]): r for r in stored_rows}
    for row in rows:
        old = stored.get((row["configuration"], row["index"]))
        if old is None or old["shape"] != row["shape"] or old["size"] != row["size"]:
            raise ValueError(f"the stored reference has no flight of draw "
                             f"{row['configuration']}/{row['index']} ({row['shape']}, "
                             f"D = {row['size']:g} m)")
        row["ref"] = old["ref"]


def run(counts: dict, interactions=("diffuse", "specular"), variants=(None,), ref_rtol=1e-7,
        workers=2, seed=2014, shapes=None, reference=None, dop853=True) -> dict:
    """Fly counts[size] draws per interaction with the reference, DOP853 at rtol
    1e-6 (the default before kernel 4; not with dop853=False) and each variant
    (overrides of the default, "splitting"); the figures as a dict
    (`format_summary` prints them). With `reference` (the rows of an earlier run
    on the same draws) neither the reference nor DOP853 at rtol 1e-6 is flown:
    each draw is paired with that run's reference flight."""
    sizes = sorted(counts)
    methods = {} if reference is not None else {"ref": {"method": "dop853", "rtol": ref_rtol}}
    if reference is None and dop853:
        methods["dop853"] = {"method": "dop853"}
    for k, variant in enumerate(variants):
        methods[f"split{k}"] = {"method": "splitting", **(variant or {})}
    raw = (sizes, list(interactions), seed, str(shapes or shapes_directory()))
    config = _config(*raw)
    pairs = [(c, i) for c, conf in enumerate(config.configurations())
             for i in range(counts[conf.size])]
    pairs.sort(key=lambda p: config.configurations()[p[0]].size)      # 1 mm first
    jobs = [(raw, pairs[w::workers], methods) for w in range(workers)]
    # compile (numba's disk cache) and build the tables once before the workers start
    _work((raw, pairs[:1], methods))
    t0 = time.perf_counter()
    with get_context("spawn").Pool(workers) as pool:
        results = pool.map(_work, jobs)
    rows = [r for rs, _ in results for r in rs]
    if reference is not None:
        attach_reference(rows, reference)
    yard = [y for _, ys in results for y in ys]
    yardstick = sum(yard) / len(yard)
    from meteorot_ros.physics.ejection import IntegratorSettings
    resolved = {name: IntegratorSettings.from_overrides(o).resolved()
                for name, o in methods.items()}
    return {"methods": methods, "resolved": resolved, "seed": seed, "yardstick": yard,
            "mean_yardstick": yardstick,
            "wall_s": time.perf_counter() - t0, "workers": workers,
            "summary": summarise(rows, methods, yardstick), "rows": rows}


def format_result(result: dict) -> str:
    head = (f"methods: {json.dumps(result['methods'])}\n{len(result['rows'])} draws on "
            f"{result['workers']} workers in {result['wall_s']:.0f} s; yardstick spread "
            f"{min(result['yardstick']):.3f}-{max(result['yardstick']):.3f} core-s")
    return head + "\n" + format_summary(result["summary"], result["mean_yardstick"],
                                        result["methods"])
