"""Campaigns: configuration, seeds, executors, checkpoint/resume, report.

The real-physics runs use a tiny shape library (3 sets x 2 rough icospheres
of 320 facets), 1 cm bodies, a loose tolerance and a 3 Rc outer boundary, so
that each ejection costs a fraction of a second; the machinery under test
(seeds, executors, part files, resume) is the same as for the full study.
"""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from scipy import stats

from meteorot_ros.population.campaign import plan_batches, run_campaign
from meteorot_ros.population.config import ID_STRIDE
from meteorot_ros.population.config_file import config_from_dict, load_config, parse_config
from meteorot_ros.population.meteoroid import draw_meteoroid
from meteorot_ros.population.results_store import RESULTS_DIR, ResultsStore
from meteorot_ros.physics.comet import ENCKE
from meteorot_ros.physics.gas import gas_model
from meteorot_ros.population.orbit import KeplerOrbit, ReleaseSampler

REPO = Path(__file__).resolve().parents[2]
CONFIG_DIR = REPO / "config"


@pytest.fixture(scope="session")
def small_raw(library, tmp_path_factory):
    """A small campaign mapping: 2 configurations x 6 meteoroids of 1 cm."""
    return {
        "name": "small", "seed": 11, "per_config": 6,
        "gas_models": ["M2002-050", "J1995-100"], "interactions": ["diffuse"],
        "sizes": [0.01], "shapes": {"directory": str(library)},
        "integrator": {"rtol": 1e-6, "outer_radius": 3.0},
        "statistics": {"bootstrap": 50},
        "table_cache": str(tmp_path_factory.mktemp("tables")),
    }


@pytest.fixture(scope="session")
def serial_run(small_raw, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    run = run_campaign(parse_config(small_raw), out, progress=False)
    return out, run


def _frame(out):
    return ResultsStore(out).read().drop(columns="wall_time")


# -- configuration -------------------------------------------------------------
@pytest.mark.parametrize("change, message", [
    ({"sizes": [0.01, -0.1]}, "sizes[1]: must be > 0.0, got -0.1"),
    ({"interactions": ["specular", "rough"]},
     "interactions[1]: unknown interaction 'rough' (choose from specular, diffuse)"),
    ({"gas_models": ["M2002-050", "X9"]}, "gas_models[1]: unknown gas model 'X9'"),
    ({"comet": {"radius": "big"}}, "comet.radius: must be a finite number, got 'big'"),
    ({"comet": {"perihelion_au": 3.0, "semi_major_axis_au": 2.0}}, "comet:"),
    ({"per_config": 0}, "per_config: must be > 0"),
    ({"seed": 1.5}, "seed: must be an integer"),
    ({"sizez": [1]}, "sizez: unknown key"),
    ({"integrator": {"rtoll": 1e-6}}, "integrator: unknown integrator setting 'rtoll'"),
    ({"integrator": {"rtol": -1.0}}, "integrator: integrator setting rtol"),
    ({"integrator": {"rtol": "1e-6"}}, "in YAML write a number with a decimal point"),
    ({"meteoroid": {"density": 0}}, "meteoroid.density: must be > 0.0"),
    ({"shadowing": "yes"}, "shadowing: must be true or false"),
    ({"gas_models": ["M2002-050", {"name": "J1995-100", "overrides": {"gamma": 3.0}}]},
     "gas_models[1]: gas model J1995-100: gamma"),
])
def test_config_validation_names_the_bad_value(small_raw, change, message):
    raw = {**small_raw, **change}
    with pytest.raises(ValueError) as info:
        parse_config(raw, "bad.yaml")
    assert str(info.value).startswith("bad.yaml: ")
    assert message in str(info.value)


def test_presets_and_reference_study():
    names = {"table1", "encke", "encke_small_nucleus", "tempel_tuttle"}
    assert names <= {p.stem for p in CONFIG_DIR.glob("*.yaml")}
    configs = {n: load_config(CONFIG_DIR / f"{n}.yaml") for n in names}
    t1 = configs["table1"]
    assert len(t1.configurations()) == 18
    assert [c.gas.name for c in t1.configurations()[::6]] == ["M2002-050", "M2002-002",
                                                                "J1995-100"]
    assert t1.interactions == ("specular", "diffuse") and t1.sizes == (0.001, 0.01, 0.1)
    assert (t1.comet.radius, t1.comet.mass, t1.density) == (3950.0, 9.2e13, 1600.0)
    small = configs["encke_small_nucleus"]
    assert (small.comet.radius, small.comet.mass, small.density) == (2400.0, 5.8e13, 2500.0)
    tt = configs["tempel_tuttle"]
    assert (tt.comet.radius, tt.comet.mass, tt.comet.perihelion_au,
            tt.comet.semi_major_axis_au, tt.density) == (1800.0, 1.2e13, 0.976, 10.33, 400.0)
    for c in configs.values():
        assert len(c.configurations()) == 18
        # the release sampler works on every preset's orbit for every gas model
        for g in c.gas_models:
            ReleaseSampler(KeplerOrbit.of(c.comet), g.build())
    # the config round-trips through campaign.json
    assert config_from_dict(json.loads(json.dumps(t1.as_dict()))).as_dict() == t1.as_dict()


def test_reference_study_draws_from_the_36_shapes():
    shapes = load_config(CONFIG_DIR / "table1.yaml").shape_paths()
    assert len(shapes) == 36
    assert sorted({s for s, _ in shapes}) == ["clay", "fragments", "gravel"]


# -- seeds --------------------------------------------------------------------------
def test_meteoroid_draws_are_seeded_per_meteoroid():
    sampler = ReleaseSampler(KeplerOrbit.of(ENCKE), gas_model("M2002-050"))
    a = draw_meteoroid(5, 3, 17, 36, sampler)
    assert a == draw_meteoroid(5, 3, 17, 36, sampler)
    assert a.meteoroid_id == 3 * ID_STRIDE + 17
    assert a != draw_meteoroid(5, 3, 18, 36, sampler)
    assert a != draw_meteoroid(5, 4, 17, 36, sampler)
    assert a != draw_meteoroid(6, 3, 17, 36, sampler)
    assert 0 <= a.seed < 2 ** 63
    assert abs(np.linalg.norm(a.attitude) - 1.0) < 1e-12
    # shapes uniform over the 36 (chi-square), releases production-weighted (KS)
    draws = [draw_meteoroid(1, 0, i, 36, sampler) for i in range(3600)]
    counts = np.bincount([d.shape_index for d in draws], minlength=36)
    assert stats.chisquare(counts).pvalue > 1e-3
    from meteorot_ros.population.orbit import energy_balance_cdf
    r = [d.r_au for d in draws]
    assert stats.kstest(r, lambda x: energy_balance_cdf(x, sampler.orbit, 3.0)).pvalue > 1e-3


def test_plan_batches_hand_computed(small_raw):
    config = parse_config(small_raw)
    done = {0: {2, 3, 4}}
    batches = plan_batches(config, 10, done, 3)
    got = [(b.configuration, b.start, b.stop) for b in batches]
    # round-robin: first runs of each configuration, then the second runs, ...
    assert got == [(0, 0, 2), (1, 0, 3), (0, 5, 8), (1, 3, 6), (0, 8, 10), (1, 6, 9),
                   (1, 9, 10)]
    covered = sorted((b.configuration, i) for b in batches for i in b.indices)
    assert covered == sorted({(0, i) for i in range(10)} - {(0, 2), (0, 3), (0, 4)}
                             | {(1, i) for i in range(10)})
    assert plan_batches(config, 6, {0: set(range(6)), 1: set(range(6))}, 3) == []


# -- real runs: executors, determinism -------------------------------------------------
def test_serial_campaign_results_and_report(serial_run):
    out, run = serial_run
    assert (run.total, run.simulated, run.already_done) == (12, 12, 0)
    raw = pd.read_parquet(out / RESULTS_DIR)        # the results file, as pandas reads it
    assert len(raw) == 12
    assert not raw.duplicated(["configuration", "index"]).any()
    assert set(raw["gas_model"]) == {"M2002-050", "J1995-100"}
    assert (raw["meteoroid_id"] == raw["configuration"] * ID_STRIDE + raw["index"]).all()
    assert (raw["release_r_au"] < 3.0).all() and (raw["release_r_au"] >= 0.33 - 1e-9).all()
    assert raw["outcome"].isin(["ejected", "fell_back", "no_liftoff"]).all()
    for name in ("summary.json", "table.md", "table.csv", "fit.csv", "deviations.csv",
                 "log_f_1cm.png", "tumbling_angle.png", "l_flow_angle.png",
                 "xi_vs_size.png"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["meteoroids"] == 12
    assert [c["gas_model"] for c in summary["configurations"]] == ["M2002-050", "J1995-100"]
    table = pd.read_csv(out / "table.csv")
    assert len(table) == 2 and "f_median_err" in table and "n_fell_back" in table
    assert "| M2002-050 | diffuse | 1 cm |" in (out / "table.md").read_text()


def test_campaign_json_records_the_code_of_every_run(small_raw, tmp_path):
    """Which code wrote to a folder: the package version, commit and kernel of
    each run, one entry per change of code (a resume by the same code adds none)."""
    from meteorot_ros.population.config import code_identity, kernel_versions
    config = parse_config({**small_raw, "gas_models": ["M2002-050"], "per_config": 1})
    run_campaign(config, tmp_path, progress=False, report=False)
    store = ResultsStore(tmp_path)
    manifest = store.read_manifest()
    (entry,) = manifest["code"]
    assert entry == {**code_identity(), "kernel": kernel_versions()}
    if (REPO / ".git").exists():
        head = subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
        assert entry["commit"] == head and isinstance(entry["modified"], bool)
    other = {**entry, "commit": "0" * 40, "package_version": "0.0.9"}
    manifest["code"] = [other]
    store.write_manifest(manifest)
    run_campaign(config, tmp_path, per_config=2, progress=False, report=False)
    run_campaign(config, tmp_path, per_config=2, progress=False, report=False)
    assert store.read_manifest()["code"] == [other, entry]


def test_two_processes_equal_serial_bit_for_bit(serial_run, small_raw, tmp_path):
    out, _ = serial_run
    run = run_campaign(parse_config(small_raw), tmp_path, workers=2, batch_size=2,
                          progress=False, report=False)
    assert run.executor == "processes" and run.simulated == 12
    pd.testing.assert_frame_equal(_frame(tmp_path), _frame(out), check_exact=True)


def test_graded_splitting_campaign_is_the_same_on_one_or_two_workers(serial_run, small_raw,
                                                                     tmp_path):
    """The graded splitting (the splitting integrator from the surface): same seed,
    same results bit for bit, whatever the workers; and not the default's
    (DOP853 to 1.3 Rc) results."""
    raw = {**small_raw, "integrator": {**small_raw["integrator"], "method": "splitting",
                                       "surface_steps_per_rotation": 10.0,
                                       "steps_per_rotation": 4.0}}
    serial = run_campaign(parse_config(raw), tmp_path / "one", progress=False, report=False)
    pair = run_campaign(parse_config(raw), tmp_path / "two", workers=2, batch_size=2,
                        progress=False, report=False)
    assert serial.simulated == pair.simulated == 12 and pair.executor == "processes"
    one = _frame(tmp_path / "one")
    pd.testing.assert_frame_equal(_frame(tmp_path / "two"), one, check_exact=True)
    assert (one["outcome"] == "ejected").sum() >= 6
    default = _frame(serial_run[0])
    assert not np.array_equal(one["spin_frequency"], default["spin_frequency"])
    assert parse_config(raw).fingerprint()["integrator"]["surface_steps_per_rotation"] == 10.0


def test_dask_local_cluster_equals_serial_bit_for_bit(serial_run, small_raw, tmp_path):
    from distributed import LocalCluster
    out, _ = serial_run
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        run = run_campaign(parse_config(small_raw), tmp_path,
                              scheduler=cluster.scheduler_address, batch_size=5,
                              progress=False, report=False)
    assert run.executor == "dask" and run.simulated == 12
    pd.testing.assert_frame_equal(_frame(tmp_path), _frame(out), check_exact=True)


# -- checkpointing and resume ------------------------------------------------------------
@pytest.mark.parametrize("workers", [1, 2])
def test_resume_after_sigkill_equals_uninterrupted_run(serial_run, small_raw, tmp_path,
                                                        workers):
    out, _ = serial_run
    target = tmp_path / "killed"
    config_file = tmp_path / "small.yaml"
    config_file.write_text(yaml.safe_dump(small_raw))
    # the coordinator stores its third part and then holds (its workers fly on)
    # until the SIGKILL: killed mid-run by construction, however fast the
    # machine flies the other nine
    script = textwrap.dedent(f"""
        import signal
        from meteorot_ros.population.campaign import run_campaign
        from meteorot_ros.population.config_file import load_config
        from meteorot_ros.population.results_store import ResultsStore
        write_batch = ResultsStore.write_batch

        def write_then_hold(self, batch, rows):
            path = write_batch(self, batch, rows)
            if len(list(self.results.glob("part-*.parquet"))) >= 3:
                while True:
                    signal.pause()
            return path

        if __name__ == "__main__":
            ResultsStore.write_batch = write_then_hold
            run_campaign(load_config({str(config_file)!r}), {str(target)!r}, batch_size=1,
                         workers={workers}, progress=False)
    """)
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen([sys.executable, "-c", script], env=env, start_new_session=True)
    results = target / RESULTS_DIR
    deadline = time.monotonic() + 300          # bounds a hang, nothing else
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if results.is_dir() and len(list(results.glob("part-*.parquet"))) >= 3:
                break
            time.sleep(0.02)
        assert proc.poll() is None, "the campaign ended before it could be killed"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    parts = sorted(results.glob("part-*.parquet"))
    assert 3 <= len(parts) < 12
    for p in parts:                       # every part on disk is complete and readable
        assert len(pd.read_parquet(p)) == 1
    # a half-written temporary file, as a kill during a write leaves, is ignored and removed
    (results / ".tmp-part-c000-i0000099-0000100.parquet.1").write_bytes(b"PAR1 garbage")
    run = run_campaign(load_config(config_file), target, batch_size=1, progress=False)
    assert run.already_done == len(parts) and run.simulated == 12 - len(parts)
    assert not list(results.glob(".tmp-*"))
    raw = pd.read_parquet(results)
    assert len(raw) == 12 and not raw.duplicated(["configuration", "index"]).any()
    pd.testing.assert_frame_equal(_frame(target), _frame(out), check_exact=True)
    # a further call finds everything done and runs nothing
    again = run_campaign(load_config(config_file), target, progress=False, report=False)
    assert again.simulated == 0 and again.already_done == 12


def test_partial_run_then_more_per_config(serial_run, small_raw, tmp_path):
    out, _ = serial_run
    config = parse_config({**small_raw, "per_config": 3})
    first = run_campaign(config, tmp_path, batch_size=2, progress=False,
                            stop_after_batches=2)
    assert first.simulated == 4 and first.report == {}      # not complete: no report yet
    run_campaign(config, tmp_path, batch_size=2, progress=False, report=False)
    # growing per_config extends the same campaign; results equal the 6-per-config run
    grown = run_campaign(config, tmp_path, per_config=6, progress=False, report=False)
    assert grown.already_done == 6 and grown.simulated == 6
    pd.testing.assert_frame_equal(_frame(tmp_path), _frame(out), check_exact=True)


def test_compact_merges_contiguous_parts_and_the_folder_resumes_bit_for_bit(
        serial_run, small_raw, tmp_path, capsys):
    """`meteorot compact`: one part per run of contiguous indices, the same rows;
    a part left inside a merged one (a compaction killed before it removed the
    parts it covers) is not counted twice and the next compaction removes it;
    the compacted folder resumes to the uninterrupted run's results."""
    from meteorot_ros.cli import main
    out, _ = serial_run
    config = parse_config(small_raw)
    run_campaign(config, tmp_path, batch_size=1, progress=False, report=False,
                 stop_after_batches=8)
    store = ResultsStore(tmp_path)
    (store.results / store.batches()[1].filename).unlink()       # a gap, as out of order
    before = store.read()
    names = [b.filename for b in store.batches()]
    assert len(names) == 7
    assert main(["compact", str(tmp_path)]) == 0
    assert "7 meteoroids, 7 part files -> 3" in capsys.readouterr().out
    runs = [(b.configuration, b.start, b.stop) for b in store.batches()]
    assert len(runs) == 3 and runs[0] == (0, 0, 1)
    pd.testing.assert_frame_equal(store.read(), before, check_exact=True)
    merged = store.batches()[1]
    leftover = tmp_path / "leftover"
    leftover.mkdir()
    one = before[(before["configuration"] == merged.configuration)
                 & (before["index"] == merged.start)]
    one.to_parquet(store.results / f"part-c{merged.configuration:03d}-i{merged.start:07d}-"
                                   f"{merged.start + 1:07d}.parquet", index=False)
    assert len(store.batches()) == 3
    pd.testing.assert_frame_equal(store.read(), before, check_exact=True)
    assert store.compact() == (4, 3)
    with store.lock():                        # never beside a running campaign
        assert main(["compact", str(tmp_path)]) == 2
    assert "another campaign is writing" in capsys.readouterr().err
    resumed = run_campaign(config, tmp_path, progress=False, report=False)
    assert resumed.already_done == 7 and resumed.simulated == 5
    pd.testing.assert_frame_equal(_frame(tmp_path), _frame(out), check_exact=True)
    assert main(["compact", str(tmp_path / "leftover")]) == 2      # not a campaign folder


def test_kernel_comparison_on_the_same_draws(serial_run, small_raw, tmp_path):
    """A campaign against its own summary differs by 0 sigma everywhere; against a
    prefix of itself it compares the same first draws (summarised anew), and the
    last column is the whole folder's."""
    from meteorot_ros.population import report
    from meteorot_ros.population.kernel_comparison import compare
    out, _ = serial_run
    own = json.loads((out / "summary.json").read_text())
    lines, sigmas = compare(own, out)
    assert len(lines) == 2 + 2 and all(v == 0.0 for vs in sigmas.values() for v in vs)
    config, _, results = report.load_campaign(out)
    first = report.campaign_summaries(results[results["index"] < 3], config)[0].as_dict()
    lines, sigmas = compare({**own, "configurations": [first, *own["configurations"][1:]]},
                            out, prefix=3)
    assert sigmas["f_median"][0] == 0.0 and lines[2].endswith(
        f"({own['configurations'][0]['n_ejected']}) |")
    with pytest.raises(ValueError, match="not in the older summary"):
        compare({**own, "configurations": own["configurations"][:1]}, out)


def test_a_report_of_an_unfinished_campaign_keeps_only_complete_prefixes(small_raw, tmp_path):
    """Batches finish out of order, so the rows past a missing batch are those
    that finished early (cheap flights): the report keeps each configuration's
    rows up to its first missing index, and says what it left out."""
    from meteorot_ros.population.report import complete_prefix, load_campaign
    run_campaign(parse_config(small_raw), tmp_path, batch_size=2, progress=False, report=False)
    parts = sorted(p.name for p in (tmp_path / RESULTS_DIR).iterdir())
    assert "part-c000-i0000002-0000004.parquet" in parts and len(parts) == 6
    (tmp_path / RESULTS_DIR / "part-c000-i0000002-0000004.parquet").unlink()
    with pytest.warns(UserWarning, match=r"configuration 0: 2 left out, first missing index 2"):
        _, _, frame = load_campaign(tmp_path)
    assert sorted(frame.loc[frame["configuration"] == 0, "index"]) == [0, 1]
    assert sorted(frame.loc[frame["configuration"] == 1, "index"]) == list(range(6))
    # a finished campaign is returned whole, without a warning
    whole = ResultsStore(tmp_path).read()
    whole = whole[whole["configuration"] == 1]
    assert complete_prefix(whole)[0].equals(whole.reset_index(drop=True))
    assert complete_prefix(whole)[1] == {}


def test_refuses_a_different_campaign_in_the_same_folder(serial_run, small_raw):
    out, _ = serial_run
    with pytest.raises(ValueError, match=r"different configuration \(seed differ\)"):
        run_campaign(parse_config({**small_raw, "seed": 12}), out, progress=False)


def test_release_measure_is_read_checked_and_fingerprinted(serial_run, small_raw, tmp_path):
    """`release_measure` (time | true_anomaly) changes where meteoroids are
    released, so it is in the fingerprint and a resume with the other one is
    refused naming it; an unknown one is refused where it is read."""
    out, _ = serial_run
    default = parse_config(small_raw)
    paper = parse_config({**small_raw, "release_measure": "true_anomaly"})
    assert default.release_measure == "time" and paper.release_measure == "true_anomaly"
    assert default.fingerprint()["release_measure"] == "time"
    assert paper.fingerprint()["release_measure"] == "true_anomaly"
    assert config_from_dict(paper.as_dict()).release_measure == "true_anomaly"
    with pytest.raises(ValueError, match=r"\(release_measure differ\): "
                                         r'release_measure: "time" -> "true_anomaly"'):
        run_campaign(paper, out, progress=False)
    with pytest.raises(ValueError, match=r"release_measure: unknown release measure 'orbit' "
                                         r"\(choose from time, true_anomaly\)"):
        parse_config({**small_raw, "release_measure": "orbit"})
    # the paper's measure releases closer to the Sun, so faster meteoroids
    run = run_campaign(parse_config({**small_raw, "release_measure": "true_anomaly",
                                     "per_config": 6}), tmp_path, progress=False, report=False)
    assert run.simulated == 12
    near = pd.read_parquet(tmp_path / RESULTS_DIR)
    far = pd.read_parquet(out / RESULTS_DIR)
    assert set(near.columns) == set(far.columns)
    assert not np.array_equal(np.sort(near["release_r_au"]), np.sort(far["release_r_au"]))


def test_refuses_to_extend_results_of_another_kernel(serial_run, small_raw, tmp_path):
    """Results made by another physics kernel are never mixed with new ones."""
    out, _ = serial_run
    config = parse_config({**small_raw, "per_config": 2})
    run_campaign(config, tmp_path, progress=False, report=False)
    store = ResultsStore(tmp_path)
    manifest = store.read_manifest()
    assert manifest["fingerprint"]["kernel"]["dynamics"] >= 2
    manifest["fingerprint"]["kernel"] = {"dynamics": 1, "direction_table": 2}
    store.write_manifest(manifest)
    with pytest.raises(ValueError, match=r"made by physics kernel .*'dynamics': 1"):
        run_campaign(config, tmp_path, per_config=3, progress=False, report=False)
    del manifest["fingerprint"]["kernel"]          # a campaign of the first release
    store.write_manifest(manifest)
    with pytest.raises(ValueError, match=r"made by physics kernel"):
        run_campaign(config, tmp_path, per_config=3, progress=False, report=False)


def _patch_default_rtol(monkeypatch, rtol):
    """Change IntegratorSettings' default rtol, as an upgrade of the package would."""
    from meteorot_ros.physics.ejection import IntegratorSettings
    names = [f.name for f in dataclasses.fields(IntegratorSettings)]
    defaults = list(IntegratorSettings.__init__.__defaults__)
    assert len(defaults) == len(names)            # every field has a default
    defaults[names.index("rtol")] = rtol
    monkeypatch.setattr(IntegratorSettings.__init__, "__defaults__", tuple(defaults))
    assert IntegratorSettings().rtol == rtol


def test_fingerprint_holds_the_resolved_integrator_settings(small_raw, monkeypatch):
    """A changed default changes the fingerprint, though the file overrides nothing."""
    from meteorot_ros.physics.ejection import IntegratorSettings
    from meteorot_ros.population.config import fingerprint_digest
    config = parse_config({**small_raw, "integrator": {}})
    before = config.fingerprint()
    assert before["integrator"] == IntegratorSettings().resolved()
    assert set(before["integrator"]) == {"rtol", "outer_radius", "max_steps", "max_time",
                                         "initial_step", "table_resolution",
                                         "principal_tolerance", "method",
                                         "splitting_radius", "steps_per_rotation",
                                         "surface_steps_per_rotation"}
    assert before["kernel"].keys() == {"dynamics", "direction_table"}
    default = IntegratorSettings().rtol
    _patch_default_rtol(monkeypatch, default / 10)
    after = config.fingerprint()
    assert after["integrator"]["rtol"] == default / 10
    assert after != before and fingerprint_digest(after) != fingerprint_digest(before)
    # an explicit override pins the value: the default no longer matters
    pinned = parse_config({**small_raw, "integrator": {"rtol": default}}).fingerprint()
    monkeypatch.undo()
    assert pinned == parse_config({**small_raw, "integrator": {"rtol": default}}).fingerprint()


def test_resume_after_a_changed_default_is_refused(small_raw, tmp_path, monkeypatch):
    """Results made with one default rtol are never extended with another's."""
    from meteorot_ros.physics.ejection import IntegratorSettings
    raw = {**small_raw, "gas_models": ["M2002-050"], "per_config": 1,
           "integrator": {"outer_radius": 3.0}}            # rtol: the default
    run_campaign(parse_config(raw), tmp_path, progress=False, report=False)
    manifest = ResultsStore(tmp_path).read_manifest()
    default = IntegratorSettings().rtol
    assert manifest["fingerprint"]["integrator"]["rtol"] == default
    assert manifest["fingerprint"]["integrator"]["outer_radius"] == 3.0
    assert len(manifest["fingerprint_sha256"]) == 16
    _patch_default_rtol(monkeypatch, 1e-7)
    with pytest.raises(ValueError) as info:
        run_campaign(parse_config(raw), tmp_path, per_config=2, progress=False, report=False)
    message = str(info.value)
    assert "different configuration (integrator differ)" in message
    assert f"integrator.rtol: {default!r} -> 1e-07" in message
    assert "outer_radius" not in message                  # only what differs is named
    monkeypatch.undo()
    # a folder whose campaign.json recorded only the overrides (before this fix)
    manifest["fingerprint"]["integrator"] = {"outer_radius": 3.0}
    ResultsStore(tmp_path).write_manifest(manifest)
    with pytest.raises(ValueError, match=r"integrator.rtol: not recorded -> .*records only "
                                         r"the integrator settings its file overrode"):
        run_campaign(parse_config(raw), tmp_path, per_config=2, progress=False, report=False)
    assert len(ResultsStore(tmp_path).read()) == 1            # nothing was added


def test_lock_refuses_a_second_writer(tmp_path):
    store = ResultsStore(tmp_path)
    with store.lock():
        with pytest.raises(ValueError, match="another campaign is writing"):
            with ResultsStore(tmp_path).lock():
                pass


def test_progress_bar_shows_rate_and_eta(small_raw, tmp_path, capsys):
    config = parse_config({**small_raw, "gas_models": ["M2002-050"], "per_config": 2})
    run_campaign(config, tmp_path, batch_size=1, progress=True, report=False)
    err = capsys.readouterr().err
    assert "2/2" in err and "<00:00" in err                      # elapsed<remaining (ETA)
    assert "meteoroid/s" in err or "s/meteoroid" in err          # the rate


# -- report and CLI ------------------------------------------------------------------------
def test_report_regenerates_and_compares_with_a_reference(serial_run, small_raw, tmp_path,
                                                          capsys):
    import argparse

    from meteorot_ros.cli import campaign as cli_campaign
    from meteorot_ros.cli import report as cli_report
    out, _ = serial_run
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    cli_campaign.register(sub)
    cli_report.register(sub)
    # a second campaign (another seed) through the CLI, compared with the first's fit
    config_file = tmp_path / "other.yaml"
    config_file.write_text(yaml.safe_dump({**small_raw, "name": "other", "seed": 99,
                                           "reference": str(out)}))
    target = tmp_path / "other"
    args = parser.parse_args(["campaign", str(config_file), "--per-config", "3", "--out",
                              str(target), "--no-progress"])
    assert args.func(args) == 0
    before = (target / "summary.json").read_text()
    os.remove(target / "table.csv")
    args = parser.parse_args(["report", str(target)])
    assert args.func(args) == 0
    printed = capsys.readouterr().out
    assert (target / "table.csv").is_file()
    assert (target / "summary.json").read_text() == before        # regenerated identically
    summary = json.loads(before)
    assert summary["reference"]["source"] == str(out)
    assert len(summary["reference"]["deviations"]) == 2
    assert "Deviation of median f from the fit of " + str(out) in printed
    assert "| M2002-050 | diffuse | 1 cm |" in printed
    # a folder that is not a campaign: one clear error
    with pytest.raises(ValueError, match="not a campaign folder"):
        cli_report.run(parser.parse_args(["report", str(tmp_path)]))


def test_format_value_error_hand_computed():
    from meteorot_ros.population.report import format_value_error
    assert format_value_error(12.345, 0.123) == "12.35 ± 0.12"
    # 1234.5 is exact in binary and Python's format rounds half to even: 1234, never 1235
    assert format_value_error(1234.5, 56.0) == "1234 ± 56"
    assert format_value_error(1235.5, 56.0) == "1236 ± 56"
    assert format_value_error(0.0123456, 0.00012) == "0.01235 ± 0.00012"
    assert format_value_error(1.5e-7, 2e-8) == "(1.50 ± 0.20)e-07"
    assert format_value_error(float("nan"), 1.0) == "-"
    assert format_value_error(3.14159, float("nan")) == "3.14"


def test_cli_errors_are_one_line(tmp_path, capsys, small_raw):
    from meteorot_ros.cli import main
    assert main(["campaign", str(tmp_path / "missing.yaml"), "--no-progress"]) == 2
    assert "no such file" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({**small_raw, "sizes": [0.01, "big"]}))
    assert main(["campaign", str(bad), "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "sizes[1]: must be a finite number, got 'big'" in err
    assert main(["report", str(tmp_path)]) == 2
    assert "not a campaign folder" in capsys.readouterr().err


def test_full_disk_during_a_campaign_loses_nothing_and_resumes(serial_run, small_raw,
                                                               tmp_path, monkeypatch):
    """Part files share a budget of bytes (a short write, then ENOSPC): the
    error is one line, every part written before stays, and after space is
    freed the campaign resumes with nothing lost or doubled."""
    import builtins
    import errno as errno_mod
    out, _ = serial_run
    part_size = max(p.stat().st_size for p in (out / RESULTS_DIR).glob("part-*.parquet"))
    budget = {"free": 3 * part_size + part_size // 2}    # three parts, then a short write

    class Full:
        def __init__(self, handle):
            self._handle = handle

        def write(self, data):
            n = min(len(data), budget["free"])
            if n == 0 and len(data):
                raise OSError(errno_mod.ENOSPC, os.strerror(errno_mod.ENOSPC))
            budget["free"] -= n
            return self._handle.write(bytes(memoryview(data).cast("B")[:n]))

        def __getattr__(self, name):
            return getattr(self._handle, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self._handle.close()

    def limited_open(path, mode="r", *args, **kwargs):
        handle = builtins.open(path, mode, *args, **kwargs)
        return Full(handle) if "w" in mode and ".tmp-part-" in str(path) else handle

    from meteorot_ros.population import results_store
    monkeypatch.setattr(results_store, "open", limited_open, raising=False)
    target = tmp_path / "full"
    config = parse_config(small_raw)
    with pytest.raises(OSError) as caught:
        run_campaign(config, target, batch_size=1, progress=False)
    line = str(caught.value)
    assert caught.value.errno == errno_mod.ENOSPC and "\n" not in line
    assert "No space left on device" in line and "cannot write campaign results" in line
    assert "part file(s) already written are kept" in line and "run the campaign again" in line
    results = target / RESULTS_DIR
    parts = sorted(results.glob("part-*.parquet"))
    assert len(parts) == 3, parts
    assert not list(results.glob(".tmp-*"))
    for p in parts:
        assert len(pd.read_parquet(p)) == 1
    monkeypatch.undo()                          # space freed
    run = run_campaign(parse_config(small_raw), target, batch_size=1, progress=False)
    assert run.already_done == 3 and run.simulated == 12 - 3
    raw = pd.read_parquet(results)
    assert len(raw) == 12 and not raw.duplicated(["configuration", "index"]).any()
    pd.testing.assert_frame_equal(_frame(target), _frame(out), check_exact=True)
