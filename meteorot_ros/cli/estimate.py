"""`meteorot estimate`: the analytic quick estimator (physics spec section 8)."""

from __future__ import annotations

import json
import math

from meteorot_ros.physics import analytic
from meteorot_ros.physics.comet import ENCKE, Comet
from meteorot_ros.physics.gas import gas_model

from . import CommandError
from .options import check_options


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "estimate", help="analytic spin estimate for a sphere",
        description="Closed-form ejection speed and spin frequency of a sphere of size D "
                    "with asymmetry parameter xi. Give --v-ej, or --gas-model and --r-au "
                    "to compute the speed from the gas force.")
    parser.add_argument("--size", type=float, required=True, metavar="D", help="D [m]")
    parser.add_argument("--xi", type=float, required=True, help="asymmetry parameter xi")
    parser.add_argument("--v-ej", type=float, help="ejection speed at 25 Rc [m/s]")
    parser.add_argument("--gas-model", help="gas model, to compute v_ej (with --r-au)")
    parser.add_argument("--r-au", type=float, default=1.0, help="heliocentric distance [AU]")
    parser.add_argument("--interaction", default="diffuse", help="specular or diffuse")
    parser.add_argument("--density", type=float, default=1600.0, help="[kg m^-3]")
    parser.add_argument("--outer-radius", type=float, default=25.0, help="in nucleus radii")
    parser.add_argument("--json", action="store_true", help="machine-readable output")
    parser.set_defaults(func=run)


def run(args) -> int:
    check_options(args, (("--size", "size", "size"), ("--density", "density", "density"),
                         ("--gas-model", "gas_model", "gas_model"),
                         ("--interaction", "interaction", "interaction")))
    for name in ("xi", "outer_radius", "r_au"):
        value = getattr(args, name)
        if not math.isfinite(value) or value <= 0:
            raise CommandError(f"--{name.replace('_', '-')} must be positive and finite, "
                               f"got {value!r}")
    comet: Comet = ENCKE
    z = args.outer_radius * comet.radius
    mass = analytic.sphere_mass(args.size, args.density)
    if args.v_ej is not None:
        if not math.isfinite(args.v_ej) or args.v_ej <= 0:
            raise CommandError(f"--v-ej must be positive and finite, got {args.v_ej!r}")
        speed = args.v_ej
        factor = analytic.gravity_factor_from_speed(speed, comet, z)
        force_constant = math.nan
    elif args.gas_model:
        gas = gas_model(args.gas_model)
        force_constant = analytic.gas_force_constant(args.size, comet, gas, args.r_au,
                                                     args.interaction)
        speed = analytic.ejection_speed(force_constant, mass, comet, z)
        if math.isnan(speed):
            raise CommandError(f"a sphere of D = {args.size!r} m cannot lift off at r = "
                               f"{args.r_au!r} AU with {args.gas_model}: gravity wins")
        factor = analytic.gravity_factor(force_constant, mass, comet)
    else:
        raise CommandError("give --v-ej, or --gas-model (and --r-au) to compute it")
    frequency = analytic.spin_frequency(args.xi, speed, args.size, factor)
    result = {"size": args.size, "xi": args.xi, "mass": mass, "ejection_velocity": speed,
              "gas_force_constant": force_constant, "gravity_factor": factor,
              "spin_frequency": frequency,
              "tensile_stress": math.pi ** 2 / 2 * args.density * args.size ** 2 * frequency ** 2}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for key, value in result.items():
            print(f"{key:20s} {value:.6g}")
    return 0
