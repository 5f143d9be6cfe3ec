"""`meteorot eject`: one meteoroid from the surface to 25 Rc, every section-7 field."""

from __future__ import annotations

import json
import math

import numpy as np

from meteorot_ros.physics.ejection import Release, eject, random_attitude
from meteorot_ros.physics.final_state import FinalState
from . import CommandError
from .options import check_options
from .physics_options import NODE_OPTIONS, add_physics_options, body_from, comet_from, \
    gas_model_from, settings_from

UNITS = {
    "size": "m", "density": "kg m^-3", "mass": "kg", "inertia_1": "kg m^2",
    "inertia_2": "kg m^2", "inertia_3": "kg m^2", "release_r_au": "AU",
    "release_true_anomaly": "deg", "wall_time": "s", "flight_time": "s", "final_z": "m",
    "ejection_velocity": "m/s", "spin_frequency": "Hz", "l_flow_angle": "deg",
    "rotational_energy": "J", "dynamic_inertia": "kg m^2", "tumbling_angle": "deg",
    "tensile_stress": "Pa",
}


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "eject", help="integrate one ejection and print its final spin state",
        description="Integrate one meteoroid from the nucleus surface to 25 nucleus radii "
                    "and print every quantity of its final spin state.")
    add_physics_options(parser)
    parser.add_argument("--seed", type=int, default=0,
                        help="seed of the random initial attitude (default %(default)s)")
    parser.add_argument("--json", action="store_true", help="machine-readable output")
    parser.set_defaults(func=run)


def run(args) -> int:
    check_options(args, (*NODE_OPTIONS, ("--seed", "seed", "seed")))
    if not math.isfinite(args.r_au):
        raise CommandError(f"--r-au must be finite, got {args.r_au!r}")
    gas = gas_model_from(args)
    gas.check_release_distance(args.r_au)
    comet = comet_from(args)
    settings = settings_from(args)
    body = body_from(args)
    attitude = random_attitude(np.random.default_rng(args.seed))
    from meteorot_ros.physics.drag import DirectionTable
    from meteorot_ros.resources import table_search_folders
    table = DirectionTable.for_body(body, not args.no_shadowing,
                                    resolution=settings.table_resolution,
                                    search=table_search_folders())     # shipped, cached or built
    state = eject(body, comet, gas, args.interaction, Release(args.r_au), attitude,
                  shadowing=not args.no_shadowing, settings=settings, seed=args.seed,
                  table=table)
    if args.json:
        print(json.dumps(state.as_row(), indent=2))
    else:
        print(format_state(state))
    return 0


def format_state(state: FinalState) -> str:
    lines = []
    for name, value in state.as_row().items():
        unit = UNITS.get(name, "")
        if isinstance(value, float):
            text = f"{value:.6g}"
        else:
            text = str(value)
        lines.append(f"{name:22s} {text} {unit}".rstrip())
    return "\n".join(lines)
