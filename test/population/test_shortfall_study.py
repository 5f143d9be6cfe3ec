"""The paired re-flights of the shortfall study (bench/shortfall_study.py) pair what they say.

A variant's flight of meteoroid (c, i) is compared with the committed
study's flight of (c, i): the unchanged variant must fly the committed
flight again to the bit, and the paired statistics must be those of the
rows they are given.
"""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


def _bench(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "bench" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


study = _bench("shortfall_study")
report = _bench("shortfall_report")


def test_the_unchanged_variant_flies_the_committed_flight_again():
    folder = str(ROOT / "studies/kernel4/table1_mm")
    c = study.configuration_index(folder, "M2002-050", "diffuse", 0.001)
    row = study._fly((folder, "default", c, 0))
    committed = report.committed_rows(0.001, c, [0])[0]
    for name in ("spin_frequency", "ejection_velocity", "l_flow_angle", "steps", "flight_time"):
        assert row[name] == committed[name], name
    # the same final state; its tumbling angle is a midpoint sum over the
    # polhode, taken at 4,096 points when the study ran and at
    # spin.TUMBLING_SAMPLES (256) now: the same to rounding
    assert row["tumbling_angle"] == pytest.approx(committed["tumbling_angle"], rel=1e-12)
    assert row["shape"] == committed["shape_name"]
    assert abs(row["energy_drift"]) < 1e-12         # the default projects onto E and L


def test_variants_name_what_they_change():
    assert study.variant_changes("rk4:1e-5:plain") == {
        "integrator": {"method": "rk4", "rtol": 1e-5, "local_extrapolation": False}}
    assert study.variant_changes("outer50") == {"integrator": {"outer_radius": 50.0}}
    with pytest.raises(SystemExit, match="unknown variant 'rk5'"):
        study.variant_changes("rk5")
    with pytest.raises(SystemExit, match="the mode must be x or plain"):
        study.variant_changes("rk4:1e-5:y")


def _row(i, f, tumbling, mode="SAM", outcome="ejected", **extra):
    return {"index": i, "variant": "v", "outcome": outcome, "spin_frequency": f,
            "tumbling_angle": tumbling, "ejection_velocity": 10.0 + i, "rotation_mode": mode,
            "core_s": 1.0, "inertia_1": 1.0, "inertia_2": 1.6, "inertia_3": 2.1,
            "dynamic_inertia": 1.8, **extra}


def test_paired_statistics_are_those_of_the_rows():
    rng = np.random.default_rng(1)
    f = rng.lognormal(3.0, 1.0, 200)
    tumbling = rng.uniform(2.0, 20.0, 200)
    default = {i: _row(i, f[i], tumbling[i]) for i in range(200)}
    variant = [_row(i, 2.0 * f[i], tumbling[i] + 1.5, mode="LAM" if i < 50 else "SAM",
                    energy_drift=1e-3, angular_momentum_drift=5e-4, rotations=1e4)
               for i in range(200)]
    variant.append(_row(200, 1.0, 1.0))                    # no committed flight: unpaired
    variant[7]["outcome"] = "fell_back"                    # not ejected: unpaired
    p = report.paired(variant, default)
    assert p["n"] == 199 and p["n_flown"] == 201
    for name in ("f_low", "f_median", "f_high"):
        assert p[name]["ratio"] == pytest.approx(2.0) and p[name]["ratio_err"] < 1e-9
    assert p["tumbling"]["shift"] == pytest.approx(1.5) and p["tumbling"]["shift_err"] < 1e-9
    assert p["lam"]["new"] == pytest.approx(49 / 199) and p["lam"]["old"] == 0.0
    assert p["mean_log10_f"] == pytest.approx(math.log10(2.0))
    assert p["drift"]["energy_per_rotation_median"] == pytest.approx(1e-7)
    # the drift's own effect on f: E up 0.1 % -> f / sqrt(1.001) without it
    assert p["drift_effect"]["f_median"]["ratio"] == pytest.approx(math.sqrt(1.001))
    assert p["drift_effect"]["n"] == 199
    # the bounds are the 2.275 % and 97.725 % quantiles of the paired flights
    paired_f = np.delete(f, 7)
    assert p["f_high"]["old"] == pytest.approx(np.quantile(paired_f, 0.97725))


def test_the_tumbling_definitions_agree_where_they_must():
    from meteorot_ros.physics.spin import mean_tumbling_angle
    definitions = _bench("tumbling_definitions")
    inertia = np.array([1.0, 1.6, 2.1])
    for w in ([0.2, 0.3, 1.0], [1.0, 0.2, 0.3], [0.02, 0.01, 1.0]):
        mean_lw, final, nutation = definitions.angles(inertia, np.array(w), 512)
        assert mean_lw == pytest.approx(mean_tumbling_angle(inertia, np.array(w)), abs=0.02)
        assert 0.0 < final < 90.0 and mean_lw < nutation < 90.0
    # the nutation angle's time mean, against Euler's equations integrated directly
    from scipy.integrate import solve_ivp
    w0 = np.array([0.3, 0.2, 1.0])

    def euler(t, w):
        i1, i2, i3 = inertia
        return [(i2 - i3) * w[1] * w[2] / i1, (i3 - i1) * w[2] * w[0] / i2,
                (i1 - i2) * w[0] * w[1] / i3]
    times = np.linspace(0.0, 2000.0, 200001)
    w = solve_ivp(euler, (0.0, 2000.0), w0, t_eval=times, rtol=1e-11, atol=1e-12).y.T
    l = w * inertia
    direct = np.degrees(np.arccos(np.abs(l[:, 2]) / np.linalg.norm(l, axis=1))).mean()
    assert definitions.angles(inertia, w0, 512)[2] == pytest.approx(direct, abs=0.05)


def test_the_drift_free_spin_is_the_carried_polhode():
    from meteorot_ros.physics.spin import mean_tumbling_angle
    inertia = np.array([1.0, 1.6, 2.1])
    w = np.array([0.3, 0.2, 1.0])
    l_body = inertia * w
    dynamic = float(l_body @ l_body) / float(w @ l_body)
    committed = {"inertia_1": 1.0, "inertia_2": 1.6, "inertia_3": 2.1}
    tumbling = mean_tumbling_angle(inertia, w)
    rows = [{"spin_frequency": 10.0, "tumbling_angle": tumbling, "dynamic_inertia": dynamic,
             "energy_drift": e, "angular_momentum_drift": l} for e, l in
            ((0.0, 0.0), (0.21, 0.1), (math.nan, 0.0), (-1.5, 0.0))]
    mask, f, t = report.drift_free(rows, [committed] * 4)
    assert mask.tolist() == [True, True, False, False]
    # no drift: nothing changes; E up 21 % and |L| up 10 %: Id (so the tumbling) unchanged
    assert f[0] == 10.0 and f[1] == pytest.approx(10.0 / 1.1)
    assert t[0] == pytest.approx(tumbling, abs=0.01) and t[1] == pytest.approx(tumbling, abs=0.01)
