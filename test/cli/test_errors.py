"""Bad input is one line and exit 2; a fault of the code keeps its traceback, exit 1.

Each area's error class, raised by a real command on real bad input, ends
the command with status 2 and one line that names the value. An exception
of any other kind -- here a plain ValueError, a KeyError and an OSError on a
path the command line does not name, raised inside the core as a bug would
raise them -- is not taken for bad input: the traceback is printed and the
status is 1. Every option that sets what a node parameter sets takes its
range from the nodes' specification (meteorot_ros.ros.parameters): the
expected text of each refusal is read from that specification.
"""

import errno
import importlib
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml

from meteorot_ros import cli
from meteorot_ros.ros.parameters import NODES

REPO = Path(__file__).resolve().parents[2]


def meteorot(*args, cwd=REPO):
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.run([sys.executable, "-m", "meteorot_ros.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=300, env=env, cwd=cwd)


def _one_line_exit_2(status, err, command, *named):
    assert status == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(f"meteorot {command}: error: "), lines[0]
    for text in named:
        assert text in lines[0], (text, lines[0])
    return lines[0]


def test_eject_refuses_a_size_beyond_the_node_range_in_one_line():
    """1e308 once flew (26 numpy RuntimeWarnings, a NaN mass, outcome failed, exit 0)."""
    result = meteorot("eject", "--size", "1e308")
    allowed = NODES["simulator"]["size"].allowed()
    _one_line_exit_2(result.returncode, result.stderr, "eject", "--size", "1e+308",
                     "out of range", allowed)
    assert "[1e-05, 10.0]" in allowed
    assert result.stdout == "" and "RuntimeWarning" not in result.stderr


# (argv, node, parameter, the value as the refusal names it)
RANGES = [
    (["eject", "--size", "0"], "simulator", "size", "0.0"),
    (["eject", "--density", "1e9"], "simulator", "density", "1000000000.0"),
    (["eject", "--rtol", "0.5"], "simulator", "rtol", "0.5"),
    (["eject", "--comet-radius", "1e7"], "simulator", "comet_radius", "10000000.0"),
    (["eject", "--comet-mass", "1e30"], "simulator", "comet_mass", "1e+30"),
    (["eject", "--seed", "-1"], "simulator", "seed", "-1"),
    (["eject", "--gas-model", "M2003-050"], "simulator", "gas_model", "'M2003-050'"),
    (["estimate", "--size", "1e308", "--xi", "1e-3", "--v-ej", "3"], "simulator", "size",
     "1e+308"),
    (["estimate", "--size", "0.01", "--density", "0.5", "--xi", "1e-3", "--v-ej", "3"],
     "simulator", "density", "0.5"),
    (["estimate", "--size", "0.01", "--xi", "1e-3", "--gas-model", "X", "--interaction",
      "sticky"], "simulator", "gas_model", "'X'"),
    (["campaign", "encke", "--workers", "0"], "simulator", "workers", "0"),
    (["stats", "no-such.bag", "--n-bootstrap", "-1"], "statistics", "n_bootstrap", "-1"),
    (["stats", "no-such.bag", "--bootstrap-seed", "-3"], "statistics", "bootstrap_seed", "-3"),
    (["bag-diff", "a", "b", "--n-bootstrap", "2000000"], "statistics", "n_bootstrap",
     "2000000"),
    (["shapes", "measure", "--out", "x.jsonl", "--workers", "0"], "simulator", "workers", "0"),
    (["tables", "build", "--out", "x", "--workers", "300"], "simulator", "workers", "300"),
]


@pytest.mark.parametrize("argv, node, parameter, value", RANGES,
                         ids=[f"{a[0]}-{p}" for a, _, p, _ in RANGES])
def test_every_command_takes_its_ranges_from_the_node_specification(
        argv, node, parameter, value, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    status = cli.main(argv)
    spec = NODES[node][parameter]
    _one_line_exit_2(status, capsys.readouterr().err, argv[0], value, spec.allowed(),
                     f"parameter {node}.{parameter}")
    assert list(tmp_path.iterdir()) == []            # refused before anything was written


@pytest.mark.parametrize("change, key, value, parameter", [
    ({"sizes": [0.01, 1e-6]}, "sizes[1]", "1e-06", "size"),
    ({"meteoroid": {"density": 1e6}}, "meteoroid.density", "1000000.0", "density"),
    ({"comet": {"radius": 2e6}}, "comet.radius", "2000000.0", "comet_radius"),
], ids=["size", "density", "comet_radius"])
def test_a_campaign_file_value_outside_the_node_range_is_refused(tmp_path, capsys, change, key,
                                                                  value, parameter):
    """The file's own check passes these (any positive number); the node's range does not."""
    config = tmp_path / "odd.yaml"
    config.write_text(yaml.safe_dump({"name": "odd", "sizes": [0.01], "gas_models": ["M2002-050"],
                                      "interactions": ["diffuse"], **change}))
    status = cli.main(["campaign", str(config), "--out", str(tmp_path / "out"), "--no-progress"])
    _one_line_exit_2(status, capsys.readouterr().err, "campaign", f"{config}: {key} {value}",
                     NODES["simulator"][parameter].allowed())
    assert not (tmp_path / "out").exists()


def test_each_area_error_is_one_line_and_exit_2(tmp_path):
    """A real refusal of each area, from a real `meteorot` process."""
    empty = tmp_path / "empty"
    empty.mkdir()
    not_a_bag = tmp_path / "notes.mcap"
    not_a_bag.write_text("not a bag")
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    cases = [
        (("bench", "--count", "0"), "bench", ["--count must be >= 1, got 0"]),   # CommandError
        (("eject", "--r-au", "3.0"), "eject", ["r = 3.0 AU", "sublimation"]),  # PhysicsInputError
        (("eject", "--shape", tmp_path / "rock.ply"), "eject", ["rock.ply", "no such file"]),
        (("report", empty), "report", ["not a campaign folder"]),              # CampaignError
        (("stats", not_a_bag), "stats", ["notes.mcap"]),                       # BagError
        (("bag-diff", empty, not_a_bag), "bag-diff", []),                      # BagDiffInputError
        # an OSError on a path the command line names (its parent is a file)
        (("tables", "build", "--out", a_file / "tables"), "tables", ["a_file/tables"]),
    ]
    for argv, command, named in cases:
        result = meteorot(*argv)
        _one_line_exit_2(result.returncode, result.stderr, command, *named)


FAULT = textwrap.dedent("""
    import errno, sys
    from meteorot_ros import cli
    from meteorot_ros.population import results_store

    def fault(self, *args, **kwargs):
        raise {exception}

    results_store.ResultsStore.read_manifest = fault
    sys.exit(cli.main(["compact", sys.argv[1]]))
""")


@pytest.mark.parametrize("exception", [
    "ValueError('an internal fault')",
    "KeyError('an internal fault')",
    "OSError(errno.EIO, 'an internal fault', '/elsewhere/part.parquet')",
], ids=["ValueError", "KeyError", "OSError"])
def test_any_other_exception_keeps_its_traceback_and_exits_1(exception, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    result = subprocess.run([sys.executable, "-c", FAULT.format(exception=exception),
                             str(tmp_path)], capture_output=True, text=True, env=env,
                            timeout=120)
    assert result.returncode == 1, result.stderr
    assert "Traceback (most recent call last)" in result.stderr
    assert "an internal fault" in result.stderr and "in fault" in result.stderr
    assert "meteorot compact: error" not in result.stderr


def test_the_error_classes_are_the_types_callers_catch():
    """Every class the CLI takes for bad input exists and is a ValueError or an
    OSError, so callers that catch those keep working."""
    for module, name in cli.USER_ERRORS:
        cls = getattr(importlib.import_module(module), name)
        assert issubclass(cls, (ValueError, OSError)), (module, name)
    assert set(cli.user_error_types()) >= {
        getattr(importlib.import_module(m), n) for m, n in cli.USER_ERRORS}


def test_an_oserror_is_the_users_only_on_a_path_the_command_line_names(tmp_path):
    named = OSError(errno.ENOTDIR, "Not a directory", str(tmp_path / "out" / "x.png"))
    assert cli.on_a_named_path(named, ["stats", "bag", "--plots", str(tmp_path / "out")])
    assert cli.on_a_named_path(named, [f"--plots={tmp_path / 'out'}"])
    assert not cli.on_a_named_path(named, ["stats", "bag", "--plots", str(tmp_path / "o")])
    assert not cli.on_a_named_path(OSError(errno.EIO, "I/O error"), [str(tmp_path)])


def test_no_share_directory_is_one_line(monkeypatch, tmp_path, capsys):
    from meteorot_ros import resources
    monkeypatch.setattr(resources, "_source_root", lambda: None)
    monkeypatch.setattr(resources, "installed_share_candidates", lambda: [tmp_path / "share"])
    monkeypatch.setattr(resources, "_ament_share", lambda: (None, "AMENT_PREFIX_PATH is not set"))
    status = cli.main(["campaign", "no-such-campaign", "--no-progress"])
    _one_line_exit_2(status, capsys.readouterr().err, "campaign",
                     "cannot find the meteorot_ros share directory", "AMENT_PREFIX_PATH")
