"""One integrator's reference-study table against another's, on the same draws.

Meteoroid i of configuration c has the same shape, attitude and release in
every campaign of the same seed, so the campaign folder of the newer code is
summarised over the first `prefix` indices of each configuration (the older
run's per_config by default) and each median is compared with the older
code's `summary.json` in units of the combined bootstrap error (1 sigma).
`bench/kernel_comparison.py` prints it (docs/studies/kernel_comparison.md).
"""

from __future__ import annotations

import math

from .errors import CampaignError

COMPARED = ("f_median", "v_median", "tumbling_median")


def _key(summary: dict) -> tuple:
    return summary["gas_model"], summary["interaction"], summary["size"]


def _sigma(new: dict, old: dict, name: str) -> float:
    return (new[name] - old[name]) / math.hypot(new[name + "_err"], old[name + "_err"])


def compare(old_summary: dict, folder, prefix=None) -> tuple[list[str], dict]:
    from . import report
    from .plots import size_label
    old = {_key(c): c for c in old_summary["configurations"]}
    prefix = int(prefix or old_summary["per_config"])
    config, _, results = report.load_campaign(folder)
    same = [s.as_dict() for s in
            report.campaign_summaries(results[results["index"] < prefix], config)]
    everything = [s.as_dict() for s in report.campaign_summaries(results, config)]
    lines = ["| gas model | interaction | D | median f, old [Hz] | median f, new, same draws "
             "[Hz] | difference [σ] | median v_ej old / new [m/s] (σ) | median tumbling old / "
             "new [deg] (σ) | ejected old / new | new, all: median f [Hz] (ejected) |",
             "|" + "---|" * 10]
    sigmas = {name: [] for name in COMPARED}
    for new, full in zip(same, everything):
        if _key(new) not in old:
            raise CampaignError(f"configuration {_key(new)} is not in the older summary "
                                f"(it has {sorted(old)})")
        was = old[_key(new)]
        z = {name: _sigma(new, was, name) for name in COMPARED}
        for name in COMPARED:
            sigmas[name].append(z[name])
        lines.append(
            f"| {new['gas_model']} | {new['interaction']} | {size_label(new['size'])} | "
            f"{was['f_median']:.4g} ± {was['f_median_err']:.2g} | "
            f"{new['f_median']:.4g} ± {new['f_median_err']:.2g} | {z['f_median']:+.1f} | "
            f"{was['v_median']:.4g} / {new['v_median']:.4g} ({z['v_median']:+.1f}) | "
            f"{was['tumbling_median']:.3g} / {new['tumbling_median']:.3g} "
            f"({z['tumbling_median']:+.1f}) | {was['n_ejected']} / {new['n_ejected']} | "
            f"{full['f_median']:.4g} ± {full['f_median_err']:.2g} ({full['n_ejected']}) |")
    return lines, sigmas
