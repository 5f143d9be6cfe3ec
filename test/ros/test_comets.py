"""Every campaign comet is a simulator parameter, from the one specification:
a `meteorot run` with the same seed and comet as a one-configuration
campaign integrates the same meteoroids (bag-diff against the campaign
folder), for a preset and for explicit fields."""

from __future__ import annotations

import json
import sys

import pytest
import yaml

from ros_helpers import HERE, run_isolated
from meteorot_ros import cli

SEED, COUNT = 5, 3


@pytest.mark.parametrize("campaign_comet, simulator_sets", [
    ("tempel_tuttle", ["simulator.comet=tempel_tuttle"]),
    ({"radius": 2400.0, "mass": 5.8e13, "perihelion_au": 0.4},
     ["simulator.comet_radius=2400.0", "simulator.comet_mass=5.8e13",
      "simulator.perihelion_au=0.4"]),
], ids=["preset", "fields"])
def test_a_simulator_run_equals_the_one_configuration_campaign(
        campaign_comet, simulator_sets, tmp_path, ros_env, capsys):
    config = tmp_path / "campaign.yaml"
    config.write_text(yaml.safe_dump({
        "name": "one_comet", "seed": SEED, "per_config": COUNT, "comet": campaign_comet,
        "meteoroid": {"density": 1600.0}, "gas_models": ["M2002-050"],
        "interactions": ["diffuse"], "sizes": [0.01],
        "shapes": {"sets": ["clay", "fragments", "gravel"]},
        "integrator": {"rtol": 1e-6}, "statistics": {"bootstrap": 20}}))
    assert cli.main(["campaign", str(config), "--out", str(tmp_path / "campaign"),
                     "--no-progress", "--no-report"]) == 0
    run = tmp_path / "run"
    run_isolated([sys.executable, HERE / "cli_main.py", "run", "--output", run,
                  "--count", COUNT, "--seed", SEED, "--no-plots", "--quiet", "--timeout", 220,
                  "--set=simulator.rtol=1e-6", "--set=simulator.workers=1",
                  "--set=simulator.sample_interval=0", "--set=statistics.n_bootstrap=20",
                  *[f"--set={s}" for s in simulator_sets]], ros_env, timeout=240)
    capsys.readouterr()
    status = cli.main(["bag-diff", str(tmp_path / "campaign"), str(run / "bag"), "--json"])
    diff = json.loads(capsys.readouterr().out)
    assert diff["meteoroids"]["matched"] == COUNT, diff["meteoroids"]
    assert diff["meteoroids"]["agree"], diff["meteoroids"]
    assert status == 0, diff
    # a default run's bag is on the simulation axis: its log times are
    # simulation seconds (never before a message's own stamp), not wall time
    from rosbags.highlevel import AnyReader
    with AnyReader([run / "bag"]) as reader:
        logs = [log for _, log, _ in reader.messages()]
        span = (reader.end_time - reader.start_time) * 1e-9
    assert max(logs) < 10**15 and span > 1000.0, span      # hours of sim, seconds of wall
    # the comet made a difference: not the default Encke's releases
    from meteorot_ros.ros.bag_states import final_states_from_bag
    from meteorot_ros.physics.comet import ENCKE
    states, _ = final_states_from_bag(run / "bag")
    assert len(states) == COUNT
    if campaign_comet == "tempel_tuttle":
        assert min(s.release_r_au for s in states) >= 0.976 > ENCKE.perihelion_au
    else:
        assert min(s.release_r_au for s in states) >= 0.4
