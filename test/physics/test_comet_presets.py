"""The one comet specification: presets, campaign files and the simulator's
parameters (physics.comet, population.config_file, ros.parameters)."""

from __future__ import annotations

from pathlib import Path

import pytest

from meteorot_ros.physics.comet import COMET_PRESETS, ENCKE, Comet, comet_from_spec
from meteorot_ros.population.config_file import load_config, parse_config
from meteorot_ros.ros import parameters

CONFIG_DIR = Path(__file__).resolve().parents[2] / "config"


@pytest.mark.parametrize("preset, config", [("encke", "encke.yaml"),
                                            ("encke_small_nucleus", "encke_small_nucleus.yaml"),
                                            ("tempel_tuttle", "tempel_tuttle.yaml"),
                                            ("encke", "table1.yaml")])
def test_every_comet_of_the_shipped_campaigns_is_a_preset(preset, config):
    assert load_config(CONFIG_DIR / config).comet == COMET_PRESETS[preset]


def _campaign(comet) -> Comet:
    return parse_config({"name": "c", "seed": 1, "per_config": 1, "comet": comet,
                         "gas_models": ["M2002-050"], "interactions": ["diffuse"],
                         "sizes": [0.01]}, "c.yaml").comet


def test_a_campaign_names_a_preset_or_overrides_one():
    assert _campaign("tempel_tuttle") == COMET_PRESETS["tempel_tuttle"]
    assert _campaign("2P/Encke") == ENCKE
    assert _campaign({"radius": 2400.0}) == Comet(radius=2400.0)
    got = _campaign({"preset": "tempel_tuttle", "mass": 2.0e13})
    assert (got.name, got.radius, got.mass) == ("55P/Tempel-Tuttle", 1800.0, 2.0e13)
    with pytest.raises(ValueError, match="c.yaml: comet: unknown comet preset 'halley'"):
        _campaign("halley")
    with pytest.raises(ValueError, match="perihelion_au 3.0 must be below"):
        _campaign({"perihelion_au": 3.0})


def test_the_simulator_s_comet_is_its_preset_with_the_fields_given():
    values = parameters.defaults("simulator")
    assert parameters.comet(values) == ENCKE
    values.update(comet="tempel_tuttle", comet_radius=900.0)
    assert parameters.comet(values) == comet_from_spec("tempel_tuttle", radius=900.0)
    assert parameters.check_parameters({"simulator": {"comet": "encke_small_nucleus"}})
    with pytest.raises(ValueError, match=r"simulator.comet: 'halley' is not a known value "
                                         r"\(allowed: one of encke, encke_small_nucleus, "
                                         r"tempel_tuttle\)"):
        parameters.check_parameters({"simulator": {"comet": "halley"}})
    with pytest.raises(ValueError, match=r"simulator.comet / comet_radius .*semi_major_axis_au"
                                         r".*must be below.*perihelion_au=12.0"):
        parameters.check_parameters({"simulator": {"perihelion_au": 12.0}})
