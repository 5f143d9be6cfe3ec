"""Command-line options shared by the commands that build one ejection.

Turning the parsed options into core objects happens here once: the comet,
the gas model, the body (a mesh file, or the project's generated rock when
no shape is given) and the integrator settings. NODE_OPTIONS names, for
`options.check_options`, the options that set what a simulator parameter
sets, so that their ranges are the node's.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from meteorot_ros.physics.body import MESH_SUFFIXES, Body, body_from_mesh, load_body
from meteorot_ros.physics.comet import ENCKE, Comet
from meteorot_ros.physics.drag import INTERACTIONS
from meteorot_ros.physics.ejection import METHODS, IntegratorSettings
from meteorot_ros.physics.gas import GAS_MODEL_NAMES, GasModel, gas_model
from meteorot_ros.shape_library.reference_bodies import perturbed_icosphere_mesh

from . import CommandError

DEFAULT_SHAPE_NAME = "perturbed_icosphere"
# (option, attribute, simulator parameter): the options whose range is the node's
NODE_OPTIONS = (
    ("--size", "size", "size"),
    ("--density", "density", "density"),
    ("--gas-model", "gas_model", "gas_model"),
    ("--interaction", "interaction", "interaction"),
    ("--rtol", "rtol", "rtol"),
    ("--method", "method", "method"),
    ("--comet-radius", "comet_radius", "comet_radius"),
    ("--comet-mass", "comet_mass", "comet_mass"),
)


def add_physics_options(parser: argparse.ArgumentParser, *, size_default=0.01) -> None:
    parser.add_argument("--shape", metavar="PATH|NAME",
                        help="meteoroid mesh file (STL/OBJ/PLY), or the name of a shape in the "
                             "library (e.g. clay_03); default: the project's generated "
                             "irregular rock (perturbed icosphere, 5,120 facets)")
    parser.add_argument("--shapes", metavar="DIR", type=Path, default=None,
                        help="shape library to look NAME up in: a folder whose subfolders are "
                             "sets of STL/OBJ/PLY meshes (default: the shipped shapes/)")
    parser.add_argument("--size", type=float, default=size_default, metavar="D",
                        help="equal-volume diameter D [m] (default %(default)s)")
    parser.add_argument("--density", type=float, default=1600.0,
                        help="bulk density [kg m^-3] (default %(default)s)")
    parser.add_argument("--gas-model", default="M2002-050", metavar="NAME",
                        help=f"gas ejection model: {', '.join(GAS_MODEL_NAMES)} "
                             f"(default %(default)s)")
    parser.add_argument("--interaction", default="diffuse", metavar="LAW",
                        help=f"gas-surface interaction: {', '.join(INTERACTIONS)} "
                             f"(default %(default)s)")
    parser.add_argument("--r-au", type=float, default=1.0, metavar="R",
                        help="heliocentric distance at release [AU] (default %(default)s)")
    parser.add_argument("--no-shadowing", action="store_true",
                        help="switch self-shadowing off (every facet facing the flow gets gas)")
    parser.add_argument("--rtol", type=float, default=IntegratorSettings.rtol,
                        help="relative tolerance of DOP853 (inside 1.3 Rc with the splitting; "
                             "with rk4 its step-doubling tolerance; default %(default)s)")
    parser.add_argument("--method", default=IntegratorSettings.method, choices=METHODS,
                        help="integrator: splitting (DOP853 to 1.3 Rc, then the splitting "
                             "integrator, 5 steps per rotation), averaging (the splitting "
                             "from the surface, 20 steps per rotation inside 1.3 Rc, and the "
                             "rotation-averaged slow equations wherever the torque is "
                             "weak: docs/studies/averaging.md), dop853 all the way, or rk4 "
                             "(classical RK4 with step doubling, nothing projected: the "
                             "paper's kind; docs/studies/shortfall.md) (default %(default)s)")
    parser.add_argument("--no-local-extrapolation", dest="local_extrapolation",
                        action="store_false",
                        help="rk4: keep the two half steps as they are instead of correcting "
                             "them by their difference from the full step / 15")
    parser.add_argument("--comet-radius", type=float, default=ENCKE.radius,
                        help="nucleus radius Rc [m] (default: 2P/Encke, %(default)s)")
    parser.add_argument("--comet-mass", type=float, default=ENCKE.mass,
                        help="nucleus mass Mc [kg] (default: 2P/Encke, %(default)s)")


def comet_from(args) -> Comet:
    return Comet(name=ENCKE.name, radius=args.comet_radius, mass=args.comet_mass,
                 perihelion_au=ENCKE.perihelion_au,
                 semi_major_axis_au=ENCKE.semi_major_axis_au)


def gas_model_from(args) -> GasModel:
    return gas_model(args.gas_model)          # gas.check_gas_model validates the name


def body_from(args) -> Body:
    if args.shape:
        path = Path(args.shape)
        if path.suffix.lower() in MESH_SUFFIXES or path.exists():       # a mesh file
            return load_body(path, args.size, args.density)
        return load_body(library_shape(args.shape, args.shapes), args.size, args.density)
    return body_from_mesh(perturbed_icosphere_mesh(), args.size, args.density,
                          name=DEFAULT_SHAPE_NAME, shape_set="generated",
                          source="meteorot_ros.shape_library.reference_bodies.perturbed_icosphere_mesh")


def settings_from(args) -> IntegratorSettings:
    return IntegratorSettings.from_overrides({
        "rtol": args.rtol, "method": getattr(args, "method", IntegratorSettings.method),
        "local_extrapolation": getattr(args, "local_extrapolation", True)})


def library_shape(name: str, directory) -> Path:
    """The mesh called `name` (file stem, or set/stem) in a shape library."""
    from meteorot_ros.shape_library.sets import shape_sets
    sets = shape_sets(directory)
    wanted_set, _, stem = name.rpartition("/")
    for set_name, paths in sets.items():
        for path in paths:
            if path.stem == stem and wanted_set in ("", set_name):
                return path
    known = ", ".join(p.stem for paths in sets.values() for p in paths[:2])
    raise CommandError(f"no shape {name!r} in the library (for example: {known}, ...)")
