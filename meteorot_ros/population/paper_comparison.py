"""The reference study against the paper's Table 1 (Capek 2014).

What the paper states, quoted as targets (never fitted to):
- the one row it gives in full, M2002-050 diffuse (`PAPER_M2002_050_DIFFUSE`);
- over all 18 configurations, the 2 sigma bounds at 0.10-0.18 x f and
  7.3-13.6 x f (`PAPER_LOW_BOUND`, `PAPER_HIGH_BOUND`);
- the median tumbling (mean angle between L and w), pooled: 12.3 deg;
- "Median frequencies determined separately for each shape set are almost
  the same. The difference between largest and smallest values is lower
  than 30 %": each set's median over its configuration's within 0.87-1.15.

`compare` computes our side from campaign folders (results.parquet and
campaign.json) and the shipped manifest's windmill asymmetries;
`markdown` writes it side by side (`meteorot paper`). Every median has a
bootstrap error; set ratios are bootstrapped by resampling the meteoroids of
every configuration (the configuration medians are recomputed in each
resample).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy.stats import spearmanr

# D: (median f, f at -2 sigma, f at +2 sigma [Hz], median v_ej [m/s], xi, Delta f [%])
PAPER_M2002_050_DIFFUSE = {
    0.001: (70.92, 6.74, 962.90, 101.93, 4.37e-4, 27.0),
    0.01: (2.89, 0.31, 31.84, 31.14, 5.83e-4, 26.0),
    0.1: (0.16, 0.02, 1.18, 11.82, 8.56e-4, 16.0),
}
PAPER_LOW_BOUND = (0.10, 0.18)        # f(-2 sigma) / f, range over the 18 configurations
PAPER_HIGH_BOUND = (7.3, 13.6)        # f(+2 sigma) / f
PAPER_TUMBLING_MEDIAN = 12.3          # deg, pooled
SET_RATIO_LIMITS = (0.87, 1.15)       # a spread under 30 %
ROW_TOLERANCE = 0.15                  # f, v_ej and xi of the full row agree within 15 %
TUMBLING_DRIVERS = ("b_over_a", "c_over_a", "convexity", "windmill")


def ejected(frame: pd.DataFrame) -> pd.DataFrame:
    out = frame[frame["outcome"] == "ejected"].copy()
    out["cfg"] = list(zip(out["gas_model"], out["interaction"], out["size"]))
    return out


def _ratios(frame: pd.DataFrame, rng=None) -> pd.DataFrame:
    """f over its configuration's median (one bootstrap resample if rng)."""
    parts = []
    for _, group in frame.groupby("cfg", sort=True):
        if rng is not None:
            group = group.iloc[rng.integers(0, len(group), len(group))]
        parts.append(group.assign(ratio=group["spin_frequency"] / group["spin_frequency"].median()))
    return pd.concat(parts)


def set_ratios(frame: pd.DataFrame, n_bootstrap: int = 1000, seed: int = 0) -> dict:
    """{set: (pooled median of f / f_cfg, bootstrap error, count)}.

    Each resample draws every configuration's meteoroids with replacement
    (configurations in sorted order, one `rng.integers` call each, the same
    draws as resampling `_ratios`), on numpy arrays: 1000 resamples of 6,000
    meteoroids take seconds."""
    frame = ejected(frame)
    groups = [(g["spin_frequency"].to_numpy(dtype=float), g["shape_set"].to_numpy())
              for _, g in frame.groupby("cfg", sort=True)]
    names = sorted(frame["shape_set"].unique())

    def medians(pairs):
        ratios = np.concatenate([f / np.median(f) for f, _ in pairs])
        sets = np.concatenate([s for _, s in pairs])
        return [float(np.median(ratios[sets == name])) for name in names]

    point = medians(groups)
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(n_bootstrap):
        picks = [rng.integers(0, len(f), len(f)) for f, _ in groups]
        draws.append(medians([(f[i], s[i]) for (f, s), i in zip(groups, picks)]))
    draws = np.array(draws).reshape(-1, len(names))
    counts = frame.groupby("shape_set").size()
    return {name: (point[k], float(np.std(draws[:, k], ddof=1)), int(counts[name]))
            for k, name in enumerate(names)}


def shape_ratios(frame: pd.DataFrame, windmill: dict, others: dict | None = None) -> dict:
    """Per shape the pooled median f / f_cfg per interaction, and the Spearman
    rank correlation of that with the shape's windmill asymmetry (same
    interaction, shadowed) over the 36 shapes; `others` ({name: {shape:
    value}}) adds the same correlation for other shape properties."""
    frame = _ratios(ejected(frame))
    out = {}
    for interaction, group in frame.groupby("interaction"):
        medians = group.groupby("shape_name")["ratio"].median()
        w = np.array([windmill[name][f"{interaction}_shadowed"] for name in medians.index])
        rho, p = spearmanr(w, medians.to_numpy())
        out[interaction] = {"spearman": float(rho), "p_value": float(p),
                            "shapes": {name: (float(medians[name]), float(wv))
                                       for name, wv in zip(medians.index, w)},
                            "others": {}}
        for label, values in (others or {}).items():
            x = np.array([values[name] for name in medians.index], dtype=float)
            rho, p = spearmanr(x, medians.to_numpy())
            out[interaction]["others"][label] = (float(rho), float(p))
    return out


def row_comparison(summaries) -> list[dict]:
    """Our M2002-050 diffuse row beside the paper's, with the ratios."""
    rows = []
    for s in sorted(summaries, key=lambda s: s.size):
        if (s.gas_model, s.interaction) != ("M2002-050", "diffuse"):
            continue
        paper = PAPER_M2002_050_DIFFUSE.get(round(s.size, 6))
        if paper is None:
            continue
        f, low, high, v, xi, delta = paper
        rows.append({"size": s.size, "paper": {"f": f, "f_low": low, "f_high": high,
                                               "v_ej": v, "xi": xi, "delta_f": delta},
                     "ours": {"f": (s.f_median, s.f_median_err), "f_low": s.f_low,
                              "f_high": s.f_high, "v_ej": (s.v_median, s.v_median_err),
                              "xi": (s.xi, s.xi_err), "delta_f": (s.delta_f, s.delta_f_err)},
                     "ratio": {"f": s.f_median / f, "v_ej": s.v_median / v, "xi": s.xi / xi}})
    return rows


def bounds(summaries) -> dict:
    low = [s.f_low / s.f_median for s in summaries]
    high = [s.f_high / s.f_median for s in summaries]
    return {"low": (min(low), max(low)), "high": (min(high), max(high)),
            "paper_low": PAPER_LOW_BOUND, "paper_high": PAPER_HIGH_BOUND,
            "per_configuration": [(s.gas_model, s.interaction, s.size, lo, hi)
                                  for s, lo, hi in zip(summaries, low, high)]}


def tumbling(frame: pd.DataFrame, records: dict, n_bootstrap: int = 1000, seed: int = 0,
             unshadowed: pd.DataFrame | None = None) -> dict:
    """Pooled median tumbling angle with its error, per set, and what drives it:
    the Spearman correlation of each meteoroid's tumbling with its shape's axis
    ratios, convexity and windmill asymmetry; with `unshadowed` (the same
    meteoroids without self-shadowing) the paired shift of the median."""
    frame = ejected(frame)
    values = frame["tumbling_angle"].to_numpy()
    rng = np.random.default_rng(seed)
    boot = [np.median(values[rng.integers(0, len(values), len(values))])
            for _ in range(n_bootstrap)]
    drivers = {}
    for name in TUMBLING_DRIVERS:
        x = np.array([records[s][name] for s in frame["shape_name"]], dtype=float)
        if np.ptp(x) == 0.0:                   # a constant drives nothing: no correlation
            drivers[name] = (math.nan, math.nan)
            continue
        rho, p = spearmanr(x, values)
        drivers[name] = (float(rho), float(p))
    ca = np.array([records[s]["c_over_a"] for s in frame["shape_name"]], dtype=float)
    terciles = np.quantile(ca, [1 / 3, 2 / 3])
    bins = np.digitize(ca, terciles)
    by_ca = [(float(ca[bins == k].min()), float(ca[bins == k].max()),
              float(np.median(values[bins == k])), int((bins == k).sum()))
             for k in range(3) if np.any(bins == k)]
    out = {"median": float(np.median(values)), "median_err": float(np.std(boot, ddof=1)),
           "by_c_over_a": by_ca,
           "paper": PAPER_TUMBLING_MEDIAN, "n": int(len(values)),
           "per_set": frame.groupby("shape_set")["tumbling_angle"].median().to_dict(),
           "drivers": drivers}
    if unshadowed is not None:
        other = ejected(unshadowed)
        paired = frame.merge(other, on=["configuration", "index"], suffixes=("", "_off"))
        out["shadowing"] = {"n": int(len(paired)),
                            "median_on": float(paired["tumbling_angle"].median()),
                            "median_off": float(paired["tumbling_angle_off"].median()),
                            "mean_difference": float((paired["tumbling_angle"]
                                                      - paired["tumbling_angle_off"]).mean()),
                            "mean_difference_err": float(
                                (paired["tumbling_angle"] - paired["tumbling_angle_off"]).std()
                                / math.sqrt(max(1, len(paired))))}
    return out


def compare(folders, *, unshadowed=None, shapes_dir=None) -> dict:
    """Everything `markdown` writes, from campaign folders (e.g. table1_cm_dm and
    table1_mm) and optionally an unshadowed rerun of some of their configurations."""
    from meteorot_ros.shape_library.library import pooled_standard_spins
    from meteorot_ros.shape_library.sets import read_manifest

    from .report import campaign_summaries, load_campaign
    frames, summaries, n_bootstrap, seed = [], [], 1000, 0
    for folder in folders:
        config, _, results = load_campaign(folder)
        # the configuration index is per campaign: key it by folder as well
        frames.append(results.assign(configuration=[f"{folder}:{c}" for c in
                                                    results["configuration"]]))
        summaries += campaign_summaries(results, config)
        n_bootstrap, seed = config.n_bootstrap, config.bootstrap_seed
    frame = pd.concat(frames, ignore_index=True)
    manifest = read_manifest(shapes_dir)
    records = {r.name: {"b_over_a": r.b_over_a, "c_over_a": r.c_over_a,
                        "convexity": r.convexity, "windmill": r.windmill["diffuse_shadowed"]}
               for r in manifest.shapes}
    pooled = pooled_standard_spins(manifest.directory)     # S4, where the manifest has it
    off = None
    if unshadowed is not None:
        _, _, off = load_campaign(unshadowed)
        off = off.assign(configuration=[f"{folders[0]}:{c}" for c in off["configuration"]])
    return {
        "configurations": len(summaries),
        "meteoroids_ejected": int((frame["outcome"] == "ejected").sum()),
        "row": row_comparison(summaries),
        "sets": set_ratios(frame, n_bootstrap, seed),
        "delta_f": [(s.gas_model, s.interaction, s.size, s.delta_f, s.delta_f_err)
                    for s in summaries],
        "shapes": shape_ratios(
            frame, {r.name: r.windmill for r in manifest.shapes},
            {**({"pooled standard spin (four shadowed runs)": pooled}
                if len(pooled) == len(manifest.shapes) else {}),
             **({"standard spin S": {r.name: r.standard_spin for r in manifest.shapes}}
                if all(r.standard_spin is not None for r in manifest.shapes) else {}),
             "|M| / (|F| D), diffuse": {r.name: r.asymmetry["diffuse_shadowed"]
                                        for r in manifest.shapes},
             "b/a": {r.name: r.b_over_a for r in manifest.shapes},
             "c/a": {r.name: r.c_over_a for r in manifest.shapes},
             "convexity": {r.name: r.convexity for r in manifest.shapes}}),
        "bounds": bounds(summaries),
        "tumbling": tumbling(frame, records, n_bootstrap, seed, off),
    }


def _pm(value, error, digits=3):
    return f"{value:.{digits}g} +- {error:.2g}"


def markdown(result: dict) -> str:
    from .plots import size_label
    lo, hi = SET_RATIO_LIMITS
    lines = ["# The reference study against the paper's Table 1", "",
             f"{result['configurations']} configurations, {result['meteoroids_ejected']} "
             "ejected meteoroids; errors are bootstrap 1 sigma. Written by `meteorot paper` "
             "(population/paper_comparison.py).", "",
             "## M2002-050, diffuse: the row the paper gives in full", "",
             "| D | paper f (2 sigma) [Hz] | ours f (2 sigma) [Hz] | f ratio | paper v_ej | "
             "ours v_ej [m/s] | v ratio | paper xi | ours xi | xi ratio | paper Delta f | "
             "ours Delta f [%] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for row in result["row"]:
        p, o, r = row["paper"], row["ours"], row["ratio"]
        lines.append(
            f"| {size_label(row['size'])} | {p['f']:g} ({p['f_low']:g}-{p['f_high']:g}) | "
            f"{_pm(*o['f'])} ({o['f_low']:.3g}-{o['f_high']:.3g}) | {r['f']:.2f} | "
            f"{p['v_ej']:g} | {_pm(*o['v_ej'])} | {r['v_ej']:.2f} | {p['xi']:.3g} | "
            f"{o['xi'][0]:.3g} +- {o['xi'][1]:.1g} | {r['xi']:.2f} | {p['delta_f']:g} % | "
            f"{o['delta_f'][0]:.0f} +- {o['delta_f'][1]:.0f} |")
    within = [abs(r["ratio"][k] - 1.0) <= ROW_TOLERANCE for r in result["row"]
              for k in ("f", "v_ej", "xi")]
    lines += ["", f"Within {ROW_TOLERANCE:.0%} of the paper: {sum(within)} of {len(within)} "
              "(f, v_ej, xi at each size).", "",
              "## Shape sets: median f over the configuration's median, pooled", "",
              f"The paper: every set within {lo}-{hi} (a spread under 30 %).", "",
              "| set | median f / f_cfg | meteoroids | inside? |", "|---|---|---|---|"]
    for name, (value, error, count) in sorted(result["sets"].items()):
        lines.append(f"| {name} | {_pm(value, error)} | {count} | "
                     f"{'yes' if lo <= value <= hi else 'no'} |")
    lines += ["", "Delta f per configuration (max/min of the set medians - 1; the paper: "
              "under 30 %; at 100 per set, noise alone gives about 25 %):", "",
              "| gas model | interaction | D | Delta f [%] |", "|---|---|---|---|"]
    for gas, interaction, size, value, error in result["delta_f"]:
        lines.append(f"| {gas} | {interaction} | {size_label(size)} | {value:.0f} +- {error:.0f} |")
    lines += ["", "## What predicts a shape's spin", ""]
    for interaction, data in sorted(result["shapes"].items()):
        lines.append(f"- {interaction}: Spearman rank correlation of each shape's windmill "
                     f"asymmetry W ({interaction}, shadowed) with its pooled median f / f_cfg "
                     f"over {len(data['shapes'])} shapes: {data['spearman']:.2f} "
                     f"(p = {data['p_value']:.1g}); other properties: " + ", ".join(
                         f"{label} {rho:+.2f}" for label, (rho, _p) in data["others"].items()))
    b = result["bounds"]
    lines += ["", "## 2 sigma bounds", "",
              f"- lower bound / median f: ours {b['low'][0]:.3f}-{b['low'][1]:.3f}, the paper "
              f"{b['paper_low'][0]}-{b['paper_low'][1]}",
              f"- upper bound / median f: ours {b['high'][0]:.1f}-{b['high'][1]:.1f}, the paper "
              f"{b['paper_high'][0]}-{b['paper_high'][1]}", ""]
    t = result["tumbling"]
    lines += ["## Tumbling", "",
              f"Median tumbling angle (mean angle between L and w), pooled over "
              f"{t['n']} meteoroids: {_pm(t['median'], t['median_err'])} deg; the paper "
              f"{t['paper']} deg. Per set: " + ", ".join(
                  f"{k} {v:.1f}" for k, v in sorted(t["per_set"].items())) + " deg.", "",
              "What drives it (Spearman correlation of each meteoroid's tumbling with its "
              "shape's property):", ""]
    for name, (rho, p) in t["drivers"].items():
        lines.append(f"- {name}: {rho:+.2f} (p = {p:.1g})" if p > 0 else
                     f"- {name}: {rho:+.2f} (p < 1e-300)")
    lines += ["", "Median tumbling by the shape's c/a (terciles of the meteoroids): " + "; ".join(
        f"c/a {lo:.2f}-{hi:.2f}: {med:.1f} deg ({n})" for lo, hi, med, n in t["by_c_over_a"])
        + "."]
    if "shadowing" in t:
        s = t["shadowing"]
        lines += ["", f"Self-shadowing, paired over {s['n']} meteoroids rerun without it: median "
                  f"{s['median_on']:.2f} deg with, {s['median_off']:.2f} deg without; mean "
                  f"difference {_pm(s['mean_difference'], s['mean_difference_err'])} deg."]
    return "\n".join(lines) + "\n"
