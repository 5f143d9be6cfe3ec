"""population/paper_comparison.py: our study beside the paper's Table 1."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from meteorot_ros.population import paper_comparison as pc
from meteorot_ros.population.statistics import ConfigurationSummary


def _frame(factors, n=400, seed=1):
    """Ejected meteoroids of two configurations whose sets spin at known
    multiples of a log-normal; set, shape and index columns as a campaign's."""
    rng = np.random.default_rng(seed)
    rows = []
    for configuration, (gas, size, scale) in enumerate((("M2002-050", 0.01, 2.0),
                                                        ("J1995-100", 0.1, 0.1))):
        for index in range(n):
            name = ("clay", "fragments", "gravel")[index % 3]
            rows.append({"configuration": configuration, "index": index, "gas_model": gas,
                         "interaction": "diffuse", "size": size, "outcome": "ejected",
                         "shape_set": name, "shape_name": f"{name}_{index % 12 // 3 + 1:02d}",
                         "spin_frequency": scale * factors[name] * np.exp(rng.normal(0, 0.7)),
                         "tumbling_angle": 8.0 + (index % 12), "ejection_velocity": 10.0})
    rows.append(dict(rows[0], outcome="fell_back", spin_frequency=np.nan, index=n + 1))
    return pd.DataFrame(rows)


def test_set_ratios_recover_the_set_factors_with_errors_that_cover_them():
    factors = {"clay": 1.0, "fragments": 1.3, "gravel": 0.8}
    ratios = pc.set_ratios(_frame(factors), n_bootstrap=200, seed=0)
    # pooled median over the configuration's median: the set factor over the
    # factor of the population median (the middle one here, clay)
    for name, factor in factors.items():
        value, error, count = ratios[name]
        assert count in (266, 267, 268) and 0.02 < error < 0.1
        assert abs(value - factor) < 4 * error, (name, value, error)
    assert ratios["fragments"][0] > ratios["clay"][0] > ratios["gravel"][0]


def test_set_ratios_bootstrap_is_resampling_each_configuration():
    # the numpy bootstrap draws exactly what resampling the frame per
    # configuration (pandas, `_ratios(frame, rng)`) draws
    frame = pc.ejected(_frame({"clay": 1.0, "fragments": 1.3, "gravel": 0.8}, n=60))
    rng = np.random.default_rng(4)
    draws = pd.DataFrame([pc._ratios(frame, rng).groupby("shape_set")["ratio"].median()
                          for _ in range(30)])
    point = pc._ratios(frame).groupby("shape_set")["ratio"].median()
    ratios = pc.set_ratios(frame, n_bootstrap=30, seed=4)
    for name in ("clay", "fragments", "gravel"):
        assert ratios[name][0] == point[name]
        assert ratios[name][1] == pytest.approx(draws[name].std(ddof=1), rel=1e-12)


def test_shape_ratios_rank_correlate_with_a_windmill_that_orders_them():
    frame = _frame({"clay": 1.0, "fragments": 1.0, "gravel": 1.0})
    # each shape spins at a multiple of its own (monotone in a made-up W)
    frame["spin_frequency"] *= [int(name[-2:]) for name in frame["shape_name"]]
    windmill = {name: {"diffuse_shadowed": 0.01 * int(name[-2:]) + 0.001 * k}
                for k, name in enumerate(sorted(frame["shape_name"].unique()))}
    result = pc.shape_ratios(frame, windmill)["diffuse"]
    assert len(result["shapes"]) == 12 and result["spearman"] > 0.85


def _summary(gas, interaction, size, f, v, low, high, delta=20.0):
    zero = dict.fromkeys([n for n in ConfigurationSummary.__dataclass_fields__
                          if n not in ("gas_model", "interaction", "size", "set_medians",
                                       "n_bootstrap")], 0.0)
    zero.update(f_median=f, f_median_err=0.1 * f, v_median=v, v_median_err=0.01 * v,
                f_low=low, f_high=high, xi=np.pi / 5 * size * f / v, xi_err=0.0,
                delta_f=delta, delta_f_err=5.0)
    return ConfigurationSummary(gas_model=gas, interaction=interaction, size=size, **zero)


def test_row_comparison_and_bounds_against_the_quoted_paper_values():
    paper = pc.PAPER_M2002_050_DIFFUSE[0.01]
    summaries = [_summary("M2002-050", "diffuse", 0.01, paper[0] * 0.9, paper[3] * 1.1,
                          0.3, 20.0),
                 _summary("M2002-050", "specular", 0.01, 3.0, 25.0, 0.45, 30.0)]
    rows = pc.row_comparison(summaries)
    assert len(rows) == 1 and rows[0]["ratio"]["f"] == pytest.approx(0.9)
    assert rows[0]["ratio"]["v_ej"] == pytest.approx(1.1)
    assert rows[0]["ratio"]["xi"] == pytest.approx(summaries[0].xi / paper[4])
    assert rows[0]["ratio"]["xi"] == pytest.approx(0.9 / 1.1, rel=2e-3)   # the paper rounds xi
    b = pc.bounds(summaries)
    assert b["low"] == pytest.approx((0.3 / (paper[0] * 0.9), 0.15))
    assert b["high"] == pytest.approx((20.0 / (paper[0] * 0.9), 10.0))


def test_tumbling_drivers_and_the_paired_shadowing_shift():
    frame = _frame({"clay": 1.0, "fragments": 1.0, "gravel": 1.0})
    records = {name: {"b_over_a": 1.0 - 0.01 * int(name[-2:]), "c_over_a": 0.5,
                      "convexity": 0.9, "windmill": 0.02}
               for name in frame["shape_name"].unique()}
    off = frame.assign(tumbling_angle=frame["tumbling_angle"] - 1.5)
    result = pc.tumbling(frame, records, n_bootstrap=100, seed=0, unshadowed=off)
    assert result["paper"] == pc.PAPER_TUMBLING_MEDIAN and result["n"] == 800
    assert result["shadowing"]["mean_difference"] == pytest.approx(1.5)
    assert np.isnan(result["drivers"]["c_over_a"][0])        # a constant drives nothing
    assert result["drivers"]["b_over_a"][0] < 0.0            # shape 04 tumbles most here


def test_cli_refuses_a_folder_that_is_no_campaign(tmp_path, capsys):
    from meteorot_ros.cli import main
    assert main(["paper", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"meteorot paper: error: {tmp_path}: not a campaign folder (no campaign.json)"]
