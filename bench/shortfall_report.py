"""The paired comparison of `shortfall_study.py`'s rows with the committed flights.

For each variant in a rows file: the meteoroids both it and the committed
default flight ejected, and on them, variant against default, the ratio of
the median spin frequency f and of its 2-sigma bounds (the 2.275 % and
97.725 % quantiles), the shift of the median tumbling angle, the ratio of
the median ejection speed, the long-axis-mode share, and the integrator's
drift (E(w) / E_carried - 1 and |I w| / |L_carried| - 1 at 25 Rc, whole and
per rotation flown). Errors are 1 sigma from a paired bootstrap (the same
resampled meteoroids in both columns). The last row is what the paper's
Table 1 asks of the same configuration relative to our committed study at
2,000 meteoroids (`docs/studies/table1_paper.json`; tumbling: 12.3 deg).

  python bench/shortfall_report.py docs/studies/shortfall/rows_1mm.jsonl [--json OUT] \
      [--plots docs/studies/shortfall]
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

QUANTILES = (0.02275, 0.5, 0.97725)
PAPER_TUMBLING = 12.3                   # deg, the paper's median tumbling angle (every row)
STUDIES = {0.001: ROOT / "studies/kernel4/table1_mm", 0.01: ROOT / "studies/kernel4/table1_cm_dm",
           0.1: ROOT / "studies/kernel4/table1_cm_dm"}
BOOTSTRAP = 2000


def load_rows(path) -> list[dict]:
    return [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]


def committed_rows(size: float, configuration: int, indices) -> dict:
    """{index: committed row} of the study folder that holds `size`."""
    from meteorot_ros.population.report import load_campaign
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, _, frame = load_campaign(STUDIES[size])
    frame = frame[(frame["configuration"] == configuration) & frame["index"].isin(list(indices))]
    return {int(r["index"]): r for r in frame.to_dict("records")}


def _statistics(f, tumbling, v, lam):
    """(b, n) resampled columns -> dict of (b,) statistics."""
    q = np.quantile(f, QUANTILES, axis=-1)
    return {"f_low": q[0], "f_median": q[1], "f_high": q[2],
            "tumbling": np.median(tumbling, axis=-1), "v_ej": np.median(v, axis=-1),
            "lam": np.mean(lam, axis=-1)}


def drift_free(new: list[dict], old: list[dict]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each variant flight's f and tumbling angle with its integrator's drift taken
    out: (mask, f, tumbling). The drift acts in free flight, where the carried
    E and L are exact, so the flight's final polhode is the one with the
    carried E and |L|: f scales as sqrt(E) at a fixed polhode shape, and the
    tumbling angle depends on the inertia and Id = |L|^2 / 2E alone (its
    principal moments are those of the committed flight of the same draw).
    Flights whose carried E ended <= 0 are masked out."""
    from meteorot_ros.physics.spin import mean_tumbling_angle, torque_free_amplitudes
    mask = np.zeros(len(new), dtype=bool)
    f = np.full(len(new), np.nan)
    tumbling = np.full(len(new), np.nan)
    for k, (r, o) in enumerate(zip(new, old)):
        e, l = r["energy_drift"], r["angular_momentum_drift"]
        if not (math.isfinite(e) and math.isfinite(l) and e > -1.0 and l > -1.0):
            continue
        inertia = np.array([o["inertia_1"], o["inertia_2"], o["inertia_3"]])
        mask[k] = True
        f[k] = r["spin_frequency"] / math.sqrt(1.0 + e)
        # a state on the polhode of Id_carried = Id (1 + dL)^-2 (1 + dE), unit |L|
        dynamic = r["dynamic_inertia"] * (1.0 + e) / (1.0 + l) ** 2
        if not inertia[0] < dynamic < inertia[2]:
            tumbling[k] = 0.0                   # principal-axis rotation
            continue
        amplitudes, dn_axis, _, _ = torque_free_amplitudes(inertia, 1.0, 0.5 / dynamic)
        w = np.zeros(3)
        w[dn_axis] = amplitudes[dn_axis]        # tau = 0: sn = 0, cn = dn = 1
        w[2 - dn_axis] = amplitudes[2 - dn_axis]
        tumbling[k] = mean_tumbling_angle(inertia, w)
    return mask, f, tumbling


def _drift_effect(new, old, picks_seed: int) -> dict:
    """Raw over drift-free statistics of the same variant flights (paired, so precise)."""
    mask, f_free, t_free = drift_free(new, old)
    if mask.sum() < 10:
        return {}
    f = np.array([r["spin_frequency"] for r in new])[mask]
    t = np.array([r["tumbling_angle"] for r in new])[mask]
    f_free, t_free = f_free[mask], t_free[mask]
    picks = np.random.default_rng(picks_seed).integers(f.size, size=(BOOTSTRAP, f.size))
    out = {"n": int(mask.sum())}
    for name, q in (("f_low", QUANTILES[0]), ("f_median", QUANTILES[1]), ("f_high", QUANTILES[2])):
        ratio = np.quantile(f, q) / np.quantile(f_free, q)
        boot = np.quantile(f[picks], q, axis=1) / np.quantile(f_free[picks], q, axis=1)
        out[name] = {"ratio": float(ratio), "ratio_err": float(np.std(boot, ddof=1))}
    shift = np.median(t) - np.median(t_free)
    boot = np.median(t[picks], axis=1) - np.median(t_free[picks], axis=1)
    out["tumbling"] = {"shift": float(shift), "shift_err": float(np.std(boot, ddof=1))}
    return out


def paired(variant: list[dict], default: dict, seed: int = 0) -> dict:
    """The paired comparison of one variant's rows with their default flights."""
    pairs = [(r, default[r["index"]]) for r in variant
             if r["index"] in default and r["outcome"] == "ejected"
             and default[r["index"]]["outcome"] == "ejected"]
    out = {"n": len(pairs), "n_flown": len(variant),
           "n_ejected": sum(r["outcome"] == "ejected" for r in variant),
           "mean_core_s": float(np.mean([r["core_s"] for r in variant]))}
    if len(pairs) < 10:
        return out
    column = lambda rows, name: np.array([float(r[name]) for r in rows])
    new, old = [p[0] for p in pairs], [p[1] for p in pairs]
    cols = {side: (column(rows, "spin_frequency"), column(rows, "tumbling_angle"),
                   column(rows, "ejection_velocity"),
                   np.array([r["rotation_mode"] == "LAM" for r in rows], dtype=float))
            for side, rows in (("new", new), ("old", old))}
    rng = np.random.default_rng(seed)
    picks = rng.integers(len(pairs), size=(BOOTSTRAP, len(pairs)))
    point = {side: _statistics(*(c[None, :] for c in cols[side])) for side in cols}
    boot = {side: _statistics(*(c[picks] for c in cols[side])) for side in cols}
    for name in ("f_low", "f_median", "f_high", "v_ej"):
        ratio = point["new"][name][0] / point["old"][name][0]
        spread = np.std(boot["new"][name] / boot["old"][name], ddof=1)
        out[name] = {"new": float(point["new"][name][0]), "old": float(point["old"][name][0]),
                     "ratio": float(ratio), "ratio_err": float(spread)}
    for name in ("tumbling", "lam"):
        shift = point["new"][name][0] - point["old"][name][0]
        spread = np.std(boot["new"][name] - boot["old"][name], ddof=1)
        out[name] = {"new": float(point["new"][name][0]), "old": float(point["old"][name][0]),
                     "shift": float(shift), "shift_err": float(spread)}
    lf = np.log10(cols["new"][0] / cols["old"][0])
    out["mean_log10_f"] = float(lf.mean())
    out["se_log10_f"] = float(lf.std(ddof=1) / math.sqrt(len(lf)))
    out["median_abs_log10_f"] = float(np.median(np.abs(lf)))
    if "energy_drift" in new[0] and "rotations" in new[0] and new[0]["rotations"] > 0:
        out["drift_effect"] = _drift_effect(new, old, seed + 1)
        e = column(new, "energy_drift")
        l = column(new, "angular_momentum_drift")
        turns = column(new, "rotations")
        # E_carried, itself integrated, can end <= 0 at a loose tolerance: drift undefined
        out["drift"] = {"energy_median": float(np.nanmedian(e)),
                        "energy_p90_abs": float(np.nanquantile(np.abs(e), 0.9)),
                        "energy_undefined": int(np.sum(~np.isfinite(e))),
                        "angular_momentum_median": float(np.nanmedian(l)),
                        "energy_per_rotation_median": float(np.nanmedian(e / turns)),
                        "angular_momentum_per_rotation_median": float(np.nanmedian(l / turns)),
                        "rotations_median": float(np.median(turns))}
    return out


def paper_target(size: float) -> dict:
    """What the paper's row asks relative to our committed study's row."""
    table = json.loads((ROOT / "docs/studies/table1_paper.json").read_text())
    row = next(r for r in table["row"] if math.isclose(r["size"], size))
    paper, ours = row["paper"], row["ours"]
    return {"f_median": paper["f"] / ours["f"][0], "f_low": paper["f_low"] / ours["f_low"],
            "f_high": paper["f_high"] / ours["f_high"], "v_ej": paper["v_ej"] / ours["v_ej"][0]}


def report_data(path) -> dict:
    rows = load_rows(path)
    if not rows:
        raise SystemExit(f"{path}: no rows")
    size = rows[0]["size"]
    configuration = rows[0]["configuration"]
    default = committed_rows(size, configuration, {r["index"] for r in rows})
    variants = sorted({r["variant"] for r in rows}, key=lambda v: (not v.startswith("rk4"), v))
    return {"size": size, "configuration": configuration, "paper_target": paper_target(size),
            "variants": {v: paired([r for r in rows if r["variant"] == v], default)
                         for v in variants}}


def _ratio(entry):
    return f"{entry['ratio']:.3f} ± {entry['ratio_err']:.3f}"


def format_report(data: dict) -> str:
    """Two markdown tables: the distributions' shifts, then drift and cost."""
    size = data["size"]
    lines = [f"D = {size:g} m, configuration {data['configuration']} of {STUDIES[size].name}: "
             "each variant against the committed default flights of the same draws",
             "", "| variant | pairs | median f, new / default | f low (2.3 %), new / default "
             "| f high (97.7 %), new / default | median tumbling [deg], new − default "
             "| median v_ej, new / default | LAM share, new (default) |",
             "|" + "---|" * 8]
    for name, p in data["variants"].items():
        if "f_median" not in p:
            lines.append(f"| {name} | {p['n']} | (too few) | | | | | |")
            continue
        t, lam = p["tumbling"], p["lam"]
        lines.append(
            f"| {name} | {p['n']} | {_ratio(p['f_median'])} | {_ratio(p['f_low'])} | "
            f"{_ratio(p['f_high'])} | {t['new']:.2f} − {t['old']:.2f} = {t['shift']:+.2f} ± "
            f"{t['shift_err']:.2f} | {_ratio(p['v_ej'])} | {lam['new']:.2f} ({lam['old']:.2f}) |")
    target = data["paper_target"]
    lines.append(f"| the paper / our 2,000-meteoroid study | | {target['f_median']:.3f} | "
                 f"{target['f_low']:.3f} | {target['f_high']:.3f} | 12.3 − 8.28 = +4.0 | "
                 f"{target['v_ej']:.3f} | |")
    lines += ["", "| variant | median ΔE/E at 25 Rc | p90 of abs(ΔE/E) | median Δ|L|/|L| "
              "| median ΔE/E per rotation | median Δ|L|/|L| per rotation | median rotations "
              "| core-s per flight |", "|" + "---|" * 8]
    for name, p in data["variants"].items():
        d = p.get("drift")
        if not d:
            lines.append(f"| {name} | 0 (projected) | | | | | | {p['mean_core_s']:.2f} |")
            continue
        undefined = (f" ({d['energy_undefined']} with E_carried <= 0 left out)"
                     if d["energy_undefined"] else "")
        lines.append(f"| {name} | {d['energy_median']:+.1e}{undefined} | "
                     f"{d['energy_p90_abs']:.1e} | "
                     f"{d['angular_momentum_median']:+.1e} | "
                     f"{d['energy_per_rotation_median']:+.1e} | "
                     f"{d['angular_momentum_per_rotation_median']:+.1e} | "
                     f"{d['rotations_median']:.3g} | {p['mean_core_s']:.2f} |")
    effects = {name: p["drift_effect"] for name, p in data["variants"].items()
               if p.get("drift_effect")}
    if effects:
        lines += ["", "The drift's own effect: each variant flight against itself with the "
                  "drift taken out (`drift_free`), so chaos cancels:", "",
                  "| variant | flights | median f, raw / drift-free | f low | f high "
                  "| median tumbling [deg], raw − drift-free |", "|" + "---|" * 6]
        for name, d in effects.items():
            t = d["tumbling"]
            lines.append(f"| {name} | {d['n']} | {_ratio(d['f_median'])} | {_ratio(d['f_low'])} | "
                         f"{_ratio(d['f_high'])} | {t['shift']:+.3f} ± {t['shift_err']:.3f} |")
    return "\n".join(lines)


def plot(path, folder: Path) -> list[Path]:
    """Cumulative distributions of f and of the tumbling angle, every variant
    beside the committed default flights of the same draws (one file each)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = load_rows(path)
    size = rows[0]["size"]
    default = committed_rows(size, rows[0]["configuration"], {r["index"] for r in rows})
    variants = sorted({r["variant"] for r in rows}, key=lambda v: (not v.startswith("rk4"), v))
    label = f"{size * 1000:g}mm" if size < 0.01 else f"{size * 100:g}cm"
    groups = {"rk4": [v for v in variants if v.startswith("rk4")],
              "causes": [v for v in variants if not v.startswith("rk4")]}
    written = []
    for (field, xlabel, log), (group, names) in itertools.product(
            (("spin_frequency", "spin frequency f [Hz]", True),
             ("tumbling_angle", "tumbling angle [deg]", False)), groups.items()):
        if not names:
            continue
        fig, ax = plt.subplots(figsize=(7, 4.5))
        indices = {r["index"] for r in rows if r["variant"] in names}
        committed = np.sort([float(r[field]) for i, r in default.items()
                             if i in indices and r["outcome"] == "ejected"])
        ax.plot(committed, np.arange(1, committed.size + 1) / committed.size, "k-", lw=2.5,
                label=f"default (committed), n = {committed.size}")
        for name in names:
            x = np.sort([float(r[field]) for r in rows
                         if r["variant"] == name and r["outcome"] == "ejected"])
            ax.plot(x, np.arange(1, x.size + 1) / x.size, lw=1.2, label=f"{name}, n = {x.size}")
        if log:
            ax.set_xscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("cumulative fraction")
        ax.set_title(f"M2002-050 diffuse, D = {size:g} m: the same draws, one cause changed")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
        out = folder / f"{field}_{label}_{group}.png"
        fig.tight_layout()
        fig.savefig(out, dpi=110)
        plt.close(fig)
        written.append(out)
    return written


def summary_tables(paths) -> str:
    """The two tables of docs/studies/shortfall.md from several rows files: every
    rk4 variant (re-flown and drift alone), then the other causes."""
    rk4 = ["| D | variant | pairs | re-flown: median f | f high | median tumbling [deg] "
           "| drift alone: median f | f high | median tumbling [deg] | median ΔE/E, "
           "Δ|L|/|L| per rotation | core-s per flight |", "|" + "---|" * 11]
    causes = ["| variant | pairs | median f, new / default | f low | f high "
              "| median tumbling [deg], new − default | median v_ej | core-s per flight |",
              "|" + "---|" * 8]
    for path in paths:
        data = report_data(path)
        size = f"{data['size'] * 1000:g} mm" if data["size"] < 0.01 else \
            f"{data['size'] * 100:g} cm"
        for name, p in data["variants"].items():
            if "f_median" not in p:
                continue
            t = p["tumbling"]
            shift = f"{t['shift']:+.2f} ± {t['shift_err']:.2f}"
            if name.startswith("rk4"):
                d, e = p["drift"], p["drift_effect"]
                rk4.append(f"| {size} | {name} | {p['n']} | {_ratio(p['f_median'])} | "
                           f"{_ratio(p['f_high'])} | {shift} | {_ratio(e['f_median'])} | "
                           f"{_ratio(e['f_high'])} | {e['tumbling']['shift']:+.2f} ± "
                           f"{e['tumbling']['shift_err']:.2f} | "
                           f"{d['energy_per_rotation_median']:+.1e}, "
                           f"{d['angular_momentum_per_rotation_median']:+.1e} | "
                           f"{p['mean_core_s']:.2f} |")
            else:
                causes.append(f"| {name} | {p['n']} | {_ratio(p['f_median'])} | "
                              f"{_ratio(p['f_low'])} | {_ratio(p['f_high'])} | {shift} | "
                              f"{_ratio(p['v_ej'])} | {p['mean_core_s']:.2f} |")
    return "\n".join(rk4) + "\n\n" + "\n".join(causes)


def report(path) -> str:
    return format_report(report_data(path))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("rows", type=Path, nargs="+")
    parser.add_argument("--summary", action="store_true",
                        help="print the summary tables of all the rows files")
    parser.add_argument("--json", type=Path, help="also write the figures as JSON here")
    parser.add_argument("--plots", type=Path, help="also draw the distributions in this folder")
    parser.add_argument("--markdown", type=Path, help="also write the tables to this file")
    args = parser.parse_args(argv)
    if args.summary:
        print(summary_tables(args.rows))
        return
    if len(args.rows) > 1:
        parser.error("one rows file at a time, except with --summary")
    args.rows = args.rows[0]
    data = report_data(args.rows)
    if args.markdown:
        command = " ".join(["python bench/shortfall_report.py", *(argv or sys.argv[1:])])
        args.markdown.write_text(f"# Shortfall study, D = {data['size']:g} m\n\nMade by `{command}`"
                                 f" (docs/studies/shortfall.md explains it).\n\n"
                                 + format_report(data) + "\n")
    if args.json:
        args.json.write_text(json.dumps(data, indent=1) + "\n")
    if args.plots:
        args.plots.mkdir(parents=True, exist_ok=True)
        for path in plot(args.rows, args.plots):
            print(f"wrote {path}")
    print(format_report(data))


if __name__ == "__main__":
    main()
