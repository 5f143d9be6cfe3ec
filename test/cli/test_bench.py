"""`meteorot bench` and the benchmark module it runs.

A benchmark is measured with the benchmark, never timed in a test; what is
tested here is that it measures what it says: each median is the median of
the costs of the ejections it reports (as its progress callback saw them),
those ejections are the real ones (flown again, they take the same steps to
the same outcomes), the printed ratios are the quotients of the printed
figures, the table errors are the ones the docs give, and bad options are
refused before anything runs.
"""

import functools
import json
import re
import statistics

import numpy as np
import pytest

from meteorot_ros import benchmark, cli


@pytest.fixture(scope="module")
def measured():
    """(result, [(size, r_au, seed, cost)] as the progress callback saw them)."""
    seen = []
    result = benchmark.run_benchmark(count=2, sizes=(0.1,), distances=(1.0,), library_shapes=0,
                                     progress=lambda *costs: seen.append(costs))
    return result, seen


@pytest.fixture(scope="module")
def small_result(measured):
    return measured[0]


def test_each_median_is_that_of_the_ejections_it_reports(measured):
    result, seen = measured
    (row,) = result["ejections"]
    costs = [cost for size, r_au, _, cost in seen if (size, r_au) == (0.1, 1.0)]
    assert [seed for *_, seed, _ in seen] == [0, 1] and all(c > 0 for c in costs)
    assert (row["size"], row["r_au"], row["count"]) == (0.1, 1.0, len(costs))
    assert row["median_core_s"] == statistics.median(costs)


def test_the_ejections_are_the_real_ones(small_result):
    """The same flights, flown here without the benchmark, take the steps and
    reach the outcomes the benchmark reports."""
    from meteorot_ros.physics.body import body_from_mesh
    from meteorot_ros.physics.comet import ENCKE
    from meteorot_ros.physics.drag import DirectionTable
    from meteorot_ros.physics.ejection import Release, eject, random_attitude
    from meteorot_ros.physics.gas import gas_model
    from meteorot_ros.shape_library.reference_bodies import perturbed_icosphere_mesh
    mesh = perturbed_icosphere_mesh()
    table = DirectionTable.for_body(body_from_mesh(mesh, 0.01), shadowing=True)
    body = body_from_mesh(mesh, 0.1, name="perturbed_icosphere")
    states = [eject(body, ENCKE, gas_model("M2002-050"), "diffuse", Release(1.0),
                    random_attitude(np.random.default_rng(seed)), table=table)
              for seed in range(2)]
    (row,) = small_result["ejections"]
    assert row["median_steps"] == statistics.median(s.steps for s in states) > 100
    assert row["outcomes"] == {"ejected": 2} == {
        o: [s.outcome for s in states].count(o) for o in {s.outcome for s in states}}


def _printed(token: str) -> tuple:
    """(value, half its last printed digit): the interval the printed value stands for."""
    from decimal import Decimal
    return float(token), 0.5 * 10.0 ** Decimal(token).as_tuple().exponent


def _quotient_holds(printed, numerator, denominator, scale=1.0):
    """printed (value, half) is scale * n / d for some n and d in their printed intervals."""
    (q, hq), (n, hn), (d, hd) = printed, numerator, denominator
    assert d - hd > 0 and n - hn >= 0
    low, high = scale * (n - hn) / (d + hd), scale * (n + hn) / (d - hd)
    assert low - hq <= q <= high + hq, (q, low, high)


def test_the_printed_ratios_are_quotients_of_the_printed_figures(small_result):
    """Each printed quotient is the quotient of its printed operands, to the
    digits printed (exact interval bounds: a fast machine's small median must
    not turn rounding into a failure)."""
    text = benchmark.format_benchmark(small_result).splitlines()
    baseline = _printed(re.search(r"evaluations \(.*?\) = ([\d.]+) core-s", text[1]).group(1))
    (row_line,) = [line for line in text if line.lstrip().startswith("0.1 ")]
    tokens = re.findall(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?", row_line)
    size, r_au, median, per_core_s, over_baseline, steps = (_printed(t) for t in tokens)
    assert (size[0], r_au[0]) == (0.1, 1.0) and median[0] > 0 and steps[0] > 100
    _quotient_holds(over_baseline, median, baseline)
    _quotient_holds(per_core_s, (1.0, 0.0), median)
    evaluation = re.search(r"direct sum ([\d.]+) us, table \(compiled\) (\d+) ns.*"
                           r"direct/table = (\d+)x", text[4])
    direct_us, table_ns, ratio = (_printed(g) for g in evaluation.groups())
    _quotient_holds(ratio, direct_us, table_ns, scale=1000.0)
    assert ratio[0] > 10                                 # the table is the point of it


def test_table_errors_are_the_documented_ones(small_result):
    # README: torque RMS 0.15 % (diffuse) / 0.012 % (specular), force RMS < 0.01 %
    diffuse, specular = small_result["table_error_diffuse"], small_result["table_error_specular"]
    assert 0.0 < diffuse["torque_rms"] < 0.003
    assert 0.0 < specular["torque_rms"] < 0.0005
    assert diffuse["force_rms"] < 1e-4


def test_format_names_every_row(small_result):
    text = benchmark.format_benchmark(small_result)
    assert "baseline: 1e6 yardstick rhs evaluations" in text
    assert "direct/table =" in text
    assert len([line for line in text.splitlines() if line.lstrip().startswith("0.1 ")]) == 1


def test_cli_writes_the_json_it_prints(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(benchmark, "run_benchmark", functools.partial(
        benchmark.run_benchmark, sizes=(0.1,), distances=(1.0,)))
    out = tmp_path / "bench.json"
    status = cli.main(["bench", "--count", "1", "--library-shapes", "0", "--out", str(out)])
    assert status == 0
    printed = capsys.readouterr()
    data = json.loads(out.read_text())
    assert [row["size"] for row in data["ejections"]] == [0.1]
    assert f"{data['baseline_rhs_1e6_s']:.3f} core-s" in printed.out
    assert "D=0.1 m r=1 AU attitude 0" in printed.err


@pytest.mark.parametrize("args, message", [
    (["--count", "0"], "--count must be >= 1, got 0"),
    (["--library-shapes", "13"], "--library-shapes must be in 0..12, got 13"),
])
def test_cli_refuses_bad_options(args, message, capsys):
    assert cli.main(["bench", *args]) == 2
    assert message in capsys.readouterr().err


def _kernel_rows():
    """Synthetic rows of `kernel_bench`: the reference, the default and one variant."""
    rows = []
    for k in range(6):
        row = {"size": 0.01, "interaction": "diffuse"}
        for name, factor, cost in (("ref", 1.0, 0.4), ("dop853", 1.0 + 0.01 * (k - 2.5), 0.2),
                                   ("split0", 1.1, 0.05)):
            row[name] = {"core_s": cost, "outcome": "ejected", "steps": 1000,
                         "spin_frequency": (1.0 + k) * factor,
                         "ejection_velocity": 10.0 + k, "tumbling_angle": 10.0 + k,
                         "l_flow_angle": 90.0 + k}
        rows.append(row)
    return rows


def test_kernel_bench_figures_are_quotients_and_paired_means():
    import math
    from meteorot_ros.cli import kernel_bench
    methods = {"ref": {}, "dop853": {}, "split0": {"method": "splitting"}}
    (line,) = kernel_bench.summarise(_kernel_rows(), methods, yardstick=0.2)
    split = line["methods"]["split0"]
    assert split["mean_core_s"] == pytest.approx(0.05)
    assert split["over_yardstick"] == pytest.approx(0.25)
    paired = split["paired"]
    assert paired["n"] == 6 and paired["mean_log10_f"] == pytest.approx(math.log10(1.1))
    assert paired["se_log10_f"] == pytest.approx(0.0, abs=1e-12)
    assert paired["mean_dv"] == 0.0 and paired["mean_dtumble"] == 0.0
    assert line["methods"]["dop853"]["paired"]["mean_log10_f"] == pytest.approx(0.0, abs=1e-4)
    # the paired test: a 10 % bias in f (no scatter) misses only the f bound
    assert paired["criteria"] == {"log10_f": False, "v_ej": True, "tumbling": True, "ks": True}
    assert all(line["methods"]["dop853"]["paired"]["criteria"].values())
    text = kernel_bench.format_summary([line], 0.2, methods)
    assert "split0: 0.0500 core-s/ejection (0.2500 x yardstick)" in text
    assert "paired test: missed on log10_f" in text
    assert text.count("paired test: met") == 1
    assert kernel_bench.parse_variant("splitting_radius=1.3,steps_per_rotation=8") == {
        "splitting_radius": 1.3, "steps_per_rotation": 8.0}
    assert kernel_bench.parse_variant("method=averaging,averaging_resonances=2") == {
        "method": "averaging", "averaging_resonances": 2}


def test_a_run_paired_with_a_stored_reference_takes_the_same_draws_only():
    """`reference`: each row gets the stored run's reference flight of the same
    (configuration, index); a draw the stored run lacks, or whose shape differs
    (another seed or size list), is refused by name."""
    from meteorot_ros.cli import kernel_bench
    stored = [{"configuration": 0, "index": 3, "size": 0.01, "shape": "clay_03",
               "ref": {"spin_frequency": 2.0}}]
    rows = [{"configuration": 0, "index": 3, "size": 0.01, "shape": "clay_03"}]
    kernel_bench.attach_reference(rows, stored)
    assert rows[0]["ref"] == {"spin_frequency": 2.0}
    with pytest.raises(ValueError, match="draw 0/4"):
        kernel_bench.attach_reference([{**rows[0], "index": 4}], stored)
    with pytest.raises(ValueError, match="gravel_01"):
        kernel_bench.attach_reference([{**rows[0], "shape": "gravel_01"}], stored)


def test_kernel_report_merges_runs_by_settings_and_times_each_by_its_own_yardstick(tmp_path):
    """A later file of variants on the same draws: its methods join the first run's
    rows (a name reused for other settings stays a separate method), and each
    method's cost is divided by the yardstick of the run that timed it."""
    import json
    from meteorot_ros.cli import kernel_report
    rows = _kernel_rows()
    for k, row in enumerate(rows):
        row.update(configuration=0, index=k)
    first = {"methods": {"ref": {"rtol": 1e-7}, "dop853": {}, "split0": {"method": "splitting"}},
             "yardstick": [0.2, 0.2], "rows": rows}
    later_rows = []
    for row in rows:
        later = {k: v for k, v in row.items() if k != "split0"}
        later["split0"] = {**row["split0"], "core_s": 0.02, "spin_frequency":
                           row["ref"]["spin_frequency"]}
        later_rows.append(later)
    later = {"methods": {**first["methods"], "split0": {"method": "splitting",
                                                        "surface_steps_per_rotation": 10.0}},
             "yardstick": [0.4], "rows": later_rows}
    paths = [tmp_path / "first.json", tmp_path / "later.json"]
    for path, data in zip(paths, (first, later)):
        path.write_text(json.dumps(data))
    merged, methods = kernel_report.merge(paths)
    assert len(merged) == 6 and len(methods) == 4
    graded = [k for k, m in methods.items()
              if m["settings"].get("surface_steps_per_rotation") == 10.0]
    assert len(graded) == 1 and methods[graded[0]]["settings"]["method"] == "splitting"
    assert all(r[graded[0]]["over_yardstick"] == pytest.approx(r[graded[0]]["core_s"] / 0.4)
               for r in merged)
    text = kernel_report.table(merged, methods)
    lines = {line.split(" | ")[1]: line for line in text.splitlines()[2:]}
    assert set(lines) == {"DOP853 rtol 1e-07", "DOP853 rtol 1e-06",
                          "DOP853 to 1.3 Rc, splitting beyond, 5 per rotation",
                          "graded splitting: 10 per rotation inside 1.3 Rc, 5 beyond"}
    # default 0.2 / 0.2 = 1 x yardstick; the graded 0.02 / 0.4 = 0.05: 20x
    graded_line = lines["graded splitting: 10 per rotation inside 1.3 Rc, 5 beyond"]
    assert "| 0.0500 (goal " in graded_line and " 20.00x " in graded_line
    assert graded_line.endswith("| met |")
    assert lines["DOP853 to 1.3 Rc, splitting beyond, 5 per rotation"].endswith(
        "| missed: log10_f |")


def test_kernel_report_reads_an_old_averaging_run_as_it_was_flown(tmp_path):
    """A run that recorded only its overrides flew method averaging with DOP853
    inside splitting_radius (before the surface splitting became its default);
    a run that recorded its resolved settings is read by them."""
    import json
    from meteorot_ros.cli import kernel_report
    from meteorot_ros.physics.ejection import IntegratorSettings
    old = {"methods": {"split0": {"method": "averaging"}}}
    new = {"methods": {"split0": {"method": "averaging"}},
           "resolved": {"split0": IntegratorSettings(method="averaging").resolved()}}
    assert kernel_report._settings("split0", old)["surface_steps_per_rotation"] == 0.0
    assert kernel_report._settings("split0", new)["surface_steps_per_rotation"] == 20.0
    assert "DOP853 to 1.3 Rc" in kernel_report.describe(kernel_report._settings("split0", old))
    assert "graded splitting: 20" in kernel_report.describe(kernel_report._settings("split0", new))
    given = {"methods": {"split0": {"method": "averaging", "surface_steps_per_rotation": 20}}}
    assert kernel_report._label("split0", kernel_report._settings("split0", given)) == \
        kernel_report._label("split0", kernel_report._settings("split0", new))


def test_kernel_report_keeps_runs_of_other_seeds_apart(tmp_path):
    """The same (size, configuration, index) drawn with another seed is another
    meteoroid: its rows pool beside the first run's, not onto them; a run that
    flew no DOP853 at rtol 1e-6 gets no speed-up over it."""
    import json
    from meteorot_ros.cli import kernel_report
    rows = _kernel_rows()
    for k, row in enumerate(rows):
        row.update(configuration=0, index=k)
    first = {"methods": {"ref": {"rtol": 1e-7}, "dop853": {}, "split0": {"method": "splitting"}},
             "yardstick": [0.2], "rows": rows}
    other = {"methods": {"ref": {"rtol": 1e-7}, "split0": {"method": "splitting"}},
             "seed": 2015, "yardstick": [0.2],
             "rows": [{k: v for k, v in row.items() if k != "dop853"} for row in rows]}
    paths = [tmp_path / "first.json", tmp_path / "other.json"]
    for path, data in zip(paths, (first, other)):
        path.write_text(json.dumps(data))
    merged, methods = kernel_report.merge(paths)
    assert len(merged) == 2 * len(rows) and len(methods) == 3
    text = kernel_report.table(merged, methods)
    line = next(x for x in text.splitlines() if "splitting beyond" in x)
    assert f"| {2 * len(rows)} (" in line and "| not flown |" in line
