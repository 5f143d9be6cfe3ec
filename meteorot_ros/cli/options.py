"""Command-line values checked against the nodes' parameter specification.

An option that sets what a node parameter sets (a size, a density, a
tolerance, a seed, a number of workers or of bootstrap resamples) takes
that parameter's kind and inclusive range from the one specification the
nodes use, `meteorot_ros.ros.parameters` (ROS-free), so that a command
refuses what `meteorot run --set simulator.NAME=...` refuses, with one line
naming the option, the value and what is allowed.
"""

from __future__ import annotations

from . import CommandError


def check_option(flag: str, value, parameter: str, node: str = "simulator"):
    """`value` of option `flag` as the node parameter `node.parameter` reads
    it; CommandError naming the option, the value and the allowed range."""
    from meteorot_ros.ros.parameters import NODES, coerce
    spec = NODES[node][parameter]
    try:
        return coerce(node, spec, value)
    except ValueError as exc:
        prefix = f"parameter {node}.{parameter}: "
        why = str(exc)[len(prefix):] if str(exc).startswith(prefix) else \
            f"{value!r} is refused (allowed: {spec.allowed()})"
        raise CommandError(f"{flag} {why} (parameter {node}.{parameter})") from None


def check_options(args, options) -> None:
    """`check_option` on each (flag, attribute of args, parameter[, node]) whose
    value is not None."""
    for flag, attribute, parameter, *node in options:
        value = getattr(args, attribute)
        if value is not None:
            check_option(flag, value, parameter, *node)
