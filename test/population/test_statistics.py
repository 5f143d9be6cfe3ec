"""Population statistics (spec section 9) on hand-computed examples, and the plots."""

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

from meteorot_ros.physics.final_state import FinalState
from meteorot_ros.population import asymmetry_law
from meteorot_ros.population import statistics as st


def make_state(**overrides) -> FinalState:
    """A FinalState with plausible values; any field can be overridden."""
    values = {}
    for f in dataclasses.fields(FinalState):
        if f.type == "int":
            values[f.name] = 0
        elif f.type == "float":
            values[f.name] = 1.0
        elif f.type == "bool":
            values[f.name] = True
        else:
            values[f.name] = ""
    values.update(shape_set="clay", shape_name="c01", shape_hash="x", size=0.01,
                  density=1600.0, gas_model="M2002-050", interaction="specular",
                  outcome="ejected", rotation_mode="SAM")
    values.update(overrides)
    if values["outcome"] != "ejected":
        for name in ("spin_frequency", "ejection_velocity", "tumbling_angle",
                     "l_flow_angle", "energy_ratio", "tensile_stress"):
            values.setdefault(name, math.nan)
            if name not in overrides:
                values[name] = math.nan
        values["rotation_mode"] = overrides.get("rotation_mode", "none")
    return FinalState(**values)


def synthetic_population(n=60, seed=3, sizes=(0.001, 0.01, 0.1),
                         gas_models=("M2002-050", "J1995-100"),
                         interactions=("specular", "diffuse")):
    """Log-normal spin frequencies with a known xi0 = 0.02 (D/1mm)^-0.25 law."""
    rng = np.random.default_rng(seed)
    states = []
    for gas in gas_models:
        for inter in interactions:
            for d in sizes:
                v = 2.0 * (0.01 / d) ** 0.5
                xi = 0.02 * (d / 1e-3) ** -0.25 * (1.3 if inter == "diffuse" else 1.0)
                fmed = 5.0 / math.pi * xi * v / d
                for i in range(n):
                    outcome = "ejected" if i % 10 else "fell_back"
                    f = fmed * math.exp(0.5 * rng.standard_normal())
                    states.append(make_state(
                        gas_model=gas, interaction=inter, size=d, outcome=outcome,
                        shape_set=st.SHAPE_SETS[i % 3], meteoroid_id=i,
                        spin_frequency=f, ejection_velocity=v * (1 + 0.05 * rng.standard_normal()),
                        tumbling_angle=abs(20 * rng.standard_normal()),
                        l_flow_angle=math.degrees(math.acos(rng.uniform(-1, 1))),
                        rotation_mode=("LAM" if i % 4 == 0 else "SAM"),
                        energy_ratio=1e-3, tensile_stress=10.0))
    return states


# -- elementary functions ------------------------------------------------------
def test_quantiles_hand_computed():
    # 0..100: the linear-interpolation quantile at q sits at position 100 q
    assert st.quantiles(np.arange(101.0)) == pytest.approx((2.275, 50.0, 97.725))
    # four values: positions 3 q -> 0.06825 and 2.93175
    low, med, high = st.quantiles([4.0, 1.0, 3.0, 2.0, math.nan])
    assert (low, med, high) == pytest.approx((1.06825, 2.5, 3.93175))
    assert all(math.isnan(v) for v in st.quantiles([math.nan]))


def test_median_delta_f_lam_fraction():
    assert st.median([3.0, 1.0, 2.0, math.nan]) == 2.0
    assert st.delta_f([10.0, 12.0, 15.0]) == pytest.approx(50.0)
    assert st.delta_f([10.0, 10.0, 10.0]) == 0.0
    assert math.isnan(st.delta_f([10.0]))
    assert math.isnan(st.delta_f([10.0, math.nan, 5.0]))
    modes = ["LAM", "SAM", "LAM", "none", "principal_long"]
    assert st.long_axis_fraction(modes) == pytest.approx(0.75)
    assert math.isnan(st.long_axis_fraction(["none"]))


def test_asymmetry_parameter():
    # xi = (pi/5) D f / v = (pi/5) 0.01 * 10 / 2
    assert st.asymmetry_parameter(0.01, 10.0, 2.0) == pytest.approx(math.pi / 5 * 0.05)


def test_bootstrap_error_two_points_and_mean():
    # median of a resample of (0, 1): 0 (p 1/4), 0.5 (p 1/2), 1 (p 1/4) -> std sqrt(1/8)
    err = st.bootstrap_error([0.0, 1.0], n_resamples=20000, seed=5)
    assert err == pytest.approx(math.sqrt(1 / 8), rel=0.02)
    assert st.bootstrap_error([2.0] * 10, n_resamples=100) == 0.0
    x = np.random.default_rng(0).standard_normal(400)
    err_mean = st.bootstrap_error(x, statistic=np.mean, n_resamples=2000, seed=1)
    assert err_mean == pytest.approx(x.std() / math.sqrt(x.size), rel=0.1)
    # seeded: the same seed gives the same error, bit for bit
    assert st.bootstrap_error(x, seed=7, n_resamples=300) == st.bootstrap_error(
        x, seed=7, n_resamples=300)


# -- one configuration -----------------------------------------------------------
def hand_population():
    states = [
        make_state(spin_frequency=1.0, ejection_velocity=1.0, shape_set="clay",
                   tumbling_angle=10.0, l_flow_angle=90.0, rotation_mode="LAM",
                   energy_ratio=0.1, tensile_stress=1.0),
        make_state(spin_frequency=2.0, ejection_velocity=1.0, shape_set="clay",
                   tumbling_angle=20.0, l_flow_angle=60.0, rotation_mode="SAM",
                   energy_ratio=0.2, tensile_stress=2.0),
        make_state(spin_frequency=3.0, ejection_velocity=1.0, shape_set="fragments",
                   tumbling_angle=30.0, l_flow_angle=30.0, rotation_mode="SAM",
                   energy_ratio=0.3, tensile_stress=3.0),
        make_state(spin_frequency=4.0, ejection_velocity=3.0, shape_set="gravel",
                   tumbling_angle=40.0, l_flow_angle=120.0, rotation_mode="principal_long",
                   energy_ratio=0.4, tensile_stress=4.0),
        make_state(outcome="fell_back"),
        make_state(outcome="no_liftoff"),
        make_state(outcome="step_limit"),
    ]
    return states


def test_summarize_hand_computed():
    s = st.summarize(hand_population(), n_bootstrap=200, seed=1)
    assert (s.gas_model, s.interaction, s.size) == ("M2002-050", "specular", 0.01)
    assert (s.n_released, s.n_ejected, s.n_fell_back, s.n_no_liftoff, s.n_step_limit,
            s.n_time_limit, s.n_failed) == (7, 4, 1, 1, 1, 0, 0)
    assert s.f_median == pytest.approx(2.5)
    assert s.f_low == pytest.approx(1.06825)
    assert s.f_high == pytest.approx(3.93175)
    assert s.v_median == pytest.approx(1.0)
    assert s.xi == pytest.approx(math.pi / 5 * 0.01 * 2.5 / 1.0)
    # per-set medians: clay 1.5, fragments 3, gravel 4 -> Delta_f = 4/1.5 - 1
    assert s.set_median("clay") == pytest.approx(1.5)
    assert s.set_median("fragments") == pytest.approx(3.0)
    assert s.set_median("gravel") == pytest.approx(4.0)
    assert s.delta_f == pytest.approx((4 / 1.5 - 1) * 100)
    assert s.tumbling_median == pytest.approx(25.0)
    assert s.l_flow_median == pytest.approx(75.0)
    assert s.lam_fraction == pytest.approx(0.5)     # LAM + principal_long of 4
    assert s.energy_ratio_median == pytest.approx(0.25)
    assert s.stress_median == pytest.approx(2.5)
    for name in ("f_median_err", "v_median_err", "xi_err", "tumbling_median_err",
                 "lam_fraction_err", "l_flow_median_err"):
        assert np.isfinite(getattr(s, name)) and getattr(s, name) >= 0.0
    flat = s.as_dict()
    assert flat["f_median_clay"] == pytest.approx(1.5)
    assert flat["n_ejected_gravel"] == 1
    assert all(not isinstance(v, (dict, list, tuple)) for v in flat.values())


def test_summarize_inputs_agree_and_are_seeded():
    states = hand_population()
    frame = pd.DataFrame([x.as_row() for x in states])
    a = st.summarize(states, n_bootstrap=100, seed=2)
    b = st.summarize(frame, n_bootstrap=100, seed=2)
    c = st.summarize([x.as_row() for x in states], n_bootstrap=100, seed=2)
    assert a == b == c
    # four ejected meteoroids with f = 1, 2, 3, 4: a resample's median spreads over
    # 1..4, so the bootstrap error is positive, and another seed draws other resamples
    assert a.f_median_err > 0.1
    assert st.summarize(states, n_bootstrap=100, seed=3).f_median_err != a.f_median_err


def test_no_ejected_gives_nan_not_zero():
    s = st.summarize([make_state(outcome="no_liftoff")] * 3, n_bootstrap=10)
    assert s.n_released == 3 and s.n_ejected == 0
    assert math.isnan(s.f_median) and math.isnan(s.xi) and math.isnan(s.f_median_err)


def test_summarize_refuses_mixed_configurations():
    with pytest.raises(ValueError, match="exactly one configuration"):
        st.summarize([make_state(), make_state(size=0.1)])


def test_incremental_aggregator_equals_batch():
    states = synthetic_population(n=30)
    agg = st.PopulationStatistics(n_bootstrap=50, seed=4)
    for s in states:
        agg.add(s)
    assert len(agg) == len(states)
    batch = st.summarize_all(states, n_bootstrap=50, seed=4)
    assert agg.summaries() == batch
    key = st.configuration_key(states[0])
    assert key == ("M2002-050", "specular", 0.001)
    assert agg.count(key) == 30
    first = agg.summary(key)
    agg.add(make_state(gas_model=key.gas_model, interaction=key.interaction,
                       size=key.size, spin_frequency=1e9))
    assert agg.summary(key).n_released == first.n_released + 1   # cache refreshed


# -- the xi0 / beta law ---------------------------------------------------------------
def test_fit_recovers_exact_law():
    rows = []
    for inter, xi0, beta in (("specular", 0.02, -0.3), ("diffuse", 0.05, 0.1)):
        for d in (0.001, 0.01, 0.1):
            xi = xi0 * (d / 1e-3) ** beta
            v = 3.0
            f = 5 / math.pi * xi * v / d
            rows.append(st.ConfigurationSummary(
                "M2002-050", inter, d, 10, 10, 0, 0, 0, 0, 0, f, 0, f, 0.01 * f, f, 0, v, 0,
                xi, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    fits = asymmetry_law.fit_asymmetry_law(rows)
    assert fits["specular"].xi0 == pytest.approx(0.02)
    assert fits["specular"].beta == pytest.approx(-0.3)
    assert fits["diffuse"].xi0 == pytest.approx(0.05)
    assert fits["diffuse"].beta == pytest.approx(0.1)
    assert fits["diffuse"].n_points == 3
    dev = asymmetry_law.fit_deviations(rows, fits)
    assert all(abs(r["deviation_percent"]) < 1e-9 for r in dev)


def test_one_size_is_not_fitted_and_says_why():
    from meteorot_ros.population.report import _fit_markdown
    rows = [st.ConfigurationSummary(
        gas, "diffuse", 0.001, 10, 10, 0, 0, 0, 0, 0, f, 0, f, 0.01 * f, f, 0, 80.0, 0,
        4e-4, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
        for gas, f in (("M2002-050", 60.0), ("M2002-002", 200.0), ("J1995-100", 45.0))]
    fits = asymmetry_law.fit_asymmetry_law(rows)
    assert fits["diffuse"].n_points == 3
    assert not fits["diffuse"].fitted
    reason = asymmetry_law.unfitted_reason(rows, "diffuse")
    assert "all 3 configurations are at D = 0.001 m" in reason
    text = _fit_markdown(fits, "This campaign", {"diffuse": reason})
    assert "| diffuse | not fitted | - | 3 | - |" in text
    assert reason in text and "nan" not in text
    assert "1 configuration(s)" in asymmetry_law.unfitted_reason(rows[:1], "diffuse")
    two_sizes = rows[:1] + [dataclasses.replace(rows[1], size=0.01)]
    assert asymmetry_law.fit_asymmetry_law(two_sizes)["diffuse"].fitted


def test_fit_line_hand_computed():
    # points (0,1), (1,2), (2,4): slope 1.5, intercept 5/6, residuals (1/6,-1/3,1/6)
    c0, c1, e0, e1, rms = asymmetry_law.fit_line([0, 1, 2], [1, 2, 4])
    assert c1 == pytest.approx(1.5)
    assert c0 == pytest.approx(5 / 6)
    s2 = (1 / 36 + 1 / 9 + 1 / 36) / 1       # SSR / (n - 2)
    assert e1 == pytest.approx(math.sqrt(s2 / 2))      # Sxx = 2
    assert rms == pytest.approx(math.sqrt((1 / 36 + 1 / 9 + 1 / 36) / 3))


def test_fit_on_synthetic_population():
    summaries = st.summarize_all(synthetic_population(n=90), n_bootstrap=50)
    fits = asymmetry_law.fit_asymmetry_law(summaries)
    assert fits["specular"].beta == pytest.approx(-0.25, abs=0.1)
    assert fits["specular"].xi0 == pytest.approx(0.02, rel=0.25)
    assert fits["diffuse"].xi0 == pytest.approx(0.026, rel=0.25)


# -- plots ---------------------------------------------------------------------------------
def test_plots_render(tmp_path):
    from meteorot_ros.population import plots
    states = synthetic_population(n=60)
    frame = pd.DataFrame([s.as_row() for s in states])
    summaries = st.summarize_all(frame, n_bootstrap=30)
    fits = asymmetry_law.fit_asymmetry_law(summaries)
    paths = plots.render_all(frame, summaries, fits, tmp_path)
    names = sorted(p.name for p in paths)
    assert names == sorted(["log_f_1mm.png", "log_f_1cm.png", "log_f_10cm.png",
                            "tumbling_angle.png", "l_flow_angle.png", "xi_vs_size.png"])
    for p in paths:
        assert p.stat().st_size > 10_000
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert plots.size_label(0.001) == "1 mm"
    assert plots.size_label(0.1) == "10 cm"


def test_sorted_group_median_equals_numpy():
    rng = np.random.default_rng(8)
    values = np.sort(rng.normal(size=(50, 31)), axis=1)
    mask = rng.random((50, 31)) < 0.3
    mask[0] = False                      # a row without members
    got = st._sorted_group_median(values, mask)
    assert math.isnan(got[0])
    for row in range(1, 50):
        assert got[row] == np.median(values[row][mask[row]])
    assert st._sorted_group_median(np.array([1.0, 2.0, 3.0, 4.0]),
                                   np.array([True, False, True, True])) == 3.0
