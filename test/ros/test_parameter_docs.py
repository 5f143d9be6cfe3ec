"""docs/reference/ros-interface.md's parameter tables are the declared descriptors,
and the shipped parameter files hold the declared defaults."""

from __future__ import annotations

import pytest
import yaml

from ros_helpers import ROOT
from meteorot_ros.ros import parameter_docs, parameters


def test_the_docs_hold_exactly_the_generated_tables():
    """`python -m meteorot_ros.ros.parameter_docs --write` has been run."""
    text = parameter_docs.DOCS.read_text()
    assert parameter_docs.documented(text) == parameter_docs.tables(), (
        "docs/reference/ros-interface.md: regenerate the parameter tables with "
        "`python -m meteorot_ros.ros.parameter_docs --write`")


def _docs_rows() -> dict:
    """{node: {name: row cells}} parsed from the docs' generated tables."""
    rows, node = {}, None
    for line in parameter_docs.documented(parameter_docs.DOCS.read_text()).splitlines():
        if line.endswith(":") and not line.startswith("|"):
            node = line[:-1] if line[:-1] in parameters.NODES else "builtin"
        elif line.startswith("| ") and not line.startswith(("| name ", "|---")):
            cells = [c.strip() for c in line.strip("|").split("|")]
            rows.setdefault(node, {})[cells[0]] = cells
    return rows


def test_every_docs_row_is_the_declared_descriptor():
    """Name, type, default, range and description of each row against the
    ParameterDescriptor the node declares (simulator_node / statistics_node
    PARAMETERS), not against the specification they are both built from."""
    pytest.importorskip("rcl_interfaces")
    from rcl_interfaces.msg import ParameterType
    from meteorot_ros.ros import simulator_node, statistics_node
    types = {ParameterType.PARAMETER_DOUBLE: "double",
             ParameterType.PARAMETER_INTEGER: "integer",
             ParameterType.PARAMETER_STRING: "string", ParameterType.PARAMETER_BOOL: "bool",
             ParameterType.PARAMETER_STRING_ARRAY: "string_array"}
    rows = _docs_rows()
    for node, module in (("simulator", simulator_node), ("statistics", statistics_node)):
        assert list(rows[node]) == list(module.PARAMETERS), node
        for name, (default, descriptor) in module.PARAMETERS.items():
            _, kind, doc_default, allowed, description = rows[node][name]
            assert kind == types[descriptor.type], name
            assert doc_default == parameter_docs._value(default), name
            ranges = list(descriptor.integer_range) + list(descriptor.floating_point_range)
            if ranges:
                (r,) = ranges
                assert allowed == f"{parameter_docs._value(r.from_value)} .. " \
                                  f"{parameter_docs._value(r.to_value)}", name
            elif "(one of: " in descriptor.description:
                assert descriptor.description.endswith(f"(one of: {allowed})"), name
            else:
                assert allowed == "", name
            declared = descriptor.description.split(" (one of: ")[0]
            suffix = "" if descriptor.read_only else " (may be set while the node runs)"
            assert description == declared + suffix, name
    assert list(rows["builtin"]) == list(parameters.BUILTIN)


@pytest.mark.parametrize("node", ["simulator", "statistics"])
def test_the_shipped_config_files_hold_the_declared_defaults(node):
    """config/<node>.yaml lists every declared parameter with its declared
    default: 'default' in the docs is one value, whichever way a node starts."""
    data = yaml.safe_load((ROOT / "config" / f"{node}.yaml").read_text())
    (values,) = [section["ros__parameters"] for key, section in data.items()
                 if key.rstrip("/").split("/")[-1] == node]
    checked = parameters.check_parameters({node: values})[node]
    assert set(values) == set(parameters.NODES[node]), node
    assert checked == parameters.defaults(node)


def test_the_simulator_method_is_the_integrators():
    """simulator.method offers the integrator's methods, and defaults to its default."""
    from meteorot_ros.physics.ejection import METHODS, IntegratorSettings
    declared = parameters.SIMULATOR["method"]
    assert set(declared.choices) == set(METHODS)
    assert declared.default == IntegratorSettings.method
    defaults = {name: p.default for name, p in parameters.SIMULATOR.items()}
    assert parameters.integrator_settings(defaults)["method"] == IntegratorSettings.method
    with pytest.raises(ValueError, match="method.*'rk45'"):
        parameters.check_simulator({**defaults, "method": "rk45"})
