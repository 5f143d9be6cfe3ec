"""`meteorot run` says what it does: a progress bar per stage (issue 13, item 8)."""

from meteorot_ros.cli.progress import Progress, prepare_tables
from meteorot_ros.population.tables import needed_shapes


def default_simulator_parameters(**changes):
    from meteorot_ros.ros.simulator_node import PARAMETERS
    values = {name: default for name, (default, _) in PARAMETERS.items()}
    values.update(changes)
    return values


def test_the_tables_stage_finds_the_shipped_tables_of_the_default_run(capsys):
    sim = default_simulator_parameters(count=30, seed=1, size=0.01)
    counts = prepare_tables(sim)
    shapes = len(needed_shapes(1, int(sim["configuration"]), 0, 30, 36))
    assert counts == {"shipped": shapes, "cached": 0, "built": 0}
    out = capsys.readouterr().out
    assert "direction tables" in out and f"{shapes}/{shapes}" in out, out
    assert f"direction tables of {shapes} shapes ready after" in out, out
    assert f"{shapes} shipped" in out, out


def test_the_simulation_stage_counts_meteoroids_and_outcomes(capsys):
    progress = Progress(3, quiet=False)
    for outcome in ("ejected", "ejected", "fell_back"):
        progress.record(outcome)
    progress.finish()
    out = capsys.readouterr().out
    assert "simulating" in out and "3/3" in out and "ejected 2" in out, out


def test_quiet_prints_nothing(capsys):
    progress = Progress(2, quiet=True)
    progress.record("ejected")
    progress.finish()
    assert capsys.readouterr().out == ""
