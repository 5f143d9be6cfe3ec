#!/usr/bin/env python3
"""Two campaigns of the same draws, flown by different integrators, meteoroid by meteoroid.

Campaigns with the same file but for `integrator:` (the same seed, so
meteoroid i of configuration c is the same shape, attitude and release in
both) are joined on (configuration, index); per configuration and pooled per
size it prints issue 12's paired test of the candidate against the
reference campaign (`kernel_bench.criteria`: mean log10(f / f_ref) with its
standard error, v_ej, the tumbling difference, KS p for f, v_ej, tumbling and
L-flow angle). With thousands of pairs per size this resolves what 400 cannot: a
systematic shift of a tenth of a degree in tumbling.

    .venv/bin/python bench/paired_campaigns.py studies/kernel4/table1_cm_dm out/table1_cm_dm_averaging
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

FIELDS = ("outcome", "spin_frequency", "ejection_velocity", "tumbling_angle", "l_flow_angle")


def _size(d: float) -> str:
    return f"{1000 * d:g} mm" if d < 0.01 else f"{100 * d:g} cm"


def _rows(reference, candidate):
    """{"ref": ..., "cand": ...} per meteoroid both campaigns flew."""
    import pandas as pd
    a = pd.read_parquet(Path(reference) / "results.parquet")
    b = pd.read_parquet(Path(candidate) / "results.parquet")
    keys = ["configuration", "index"]
    both = a.merge(b, on=keys, suffixes=("_a", "_b"))
    same = (both["shape_hash_a"] == both["shape_hash_b"]) & (both["size_a"] == both["size_b"])
    if not same.all():
        raise SystemExit(f"{(~same).sum()} meteoroids differ in shape or size: not the same draws")
    out = []
    for _, r in both.iterrows():
        out.append({"configuration": int(r["configuration"]), "size": float(r["size_a"]),
                    "label": f"{r['gas_model_a']} {r['interaction_a']} {_size(r['size_a'])}",
                    "ref": {f: r[f + "_a"] for f in FIELDS},
                    "cand": {f: r[f + "_b"] for f in FIELDS}})
    return out


def _line(label, rows):
    from meteorot_ros.cli.kernel_bench import _paired
    p = _paired(rows, "cand")
    failed = [k for k, ok in p["criteria"].items() if not ok]
    ks = p["ks_p"]
    return (f"| {label} | {p['n']} | {p['mean_log10_f']:+.4f} +- {p['se_log10_f']:.4f} | "
            f"{100 * p['mean_dv']:+.2f} +- {100 * p['se_dv']:.2f} % | "
            f"{p['mean_dtumble']:+.2f} +- {p['se_dtumble']:.2f} | "
            + ", ".join(f"{ks[k]:.2f}" for k in ("spin_frequency", "ejection_velocity",
                                                  "tumbling_angle", "l_flow_angle"))
            + " | " + ("met" if not failed else "missed: " + ", ".join(failed)) + " |")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("reference", help="campaign folder of the reference integrator")
    parser.add_argument("candidate", help="campaign folder of the same draws, another integrator")
    args = parser.parse_args(argv)
    rows = _rows(args.reference, args.candidate)
    print("| configuration | n | mean log10(f / f_ref) | v_ej | tumbling [deg] | "
          "KS p: f, v, tumbling, L-flow | paired test |\n" + "|---" * 7 + "|")
    for c in sorted({r["configuration"] for r in rows}):
        sub = [r for r in rows if r["configuration"] == c]
        print(_line(sub[0]["label"], sub))
    for size in sorted({r["size"] for r in rows}):
        print(_line(f"**all {_size(size)}**", [r for r in rows if r["size"] == size]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
